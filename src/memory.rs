//! Allocator settings for a long-running pipeline.
//!
//! Every frame's stages allocate and free the same large buffers (the
//! skeleton's per-tip level sets alone take ~7 MB a tip). glibc serves
//! blocks over its mmap threshold (128 KiB to start) with fresh mappings
//! and returns them on free, so each frame pays the kernel's page faults
//! again: on this project's 2-core virtual machines about a third of a
//! 100k-triangle skeleton's time (`examples/skeleton_speed`: 10 runs,
//! 24,868 minor faults and 88 ms fastest, against 7,340 and 65 ms with
//! freed memory kept). [`retain_freed_memory`] keeps it: blocks up to the
//! largest threshold glibc allows come from the heap, and freed memory is
//! not trimmed back to the kernel, so the resident size stays at the peak
//! of a frame rather than following every frame.

/// Keep freed heap memory for reuse instead of returning it to the kernel
/// (glibc `mallopt`: mmap threshold 32 MiB, its maximum on 64-bit; trim
/// threshold 1 GiB). Call once at the start of a process (the `vocap`
/// binary, the benchmarks); a no-op on other C libraries. Returns whether
/// both settings were taken.
pub fn retain_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only changes the allocator's parameters; it is
        // safe to call at any time from any thread.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn glibc_takes_the_settings() {
        let taken = super::retain_freed_memory();
        if cfg!(all(target_os = "linux", target_env = "gnu")) {
            assert!(taken, "mallopt refused the thresholds");
        }
    }
}
