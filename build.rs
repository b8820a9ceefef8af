//! Build-time check of the optional features' system libraries.
//!
//! The `opencv` feature binds the system OpenCV 4.x through libclang, and
//! the `v4l` feature generates the V4L2 bindings with bindgen (libclang and
//! the kernel's `linux/videodev2.h`). Without those packages the bindings'
//! own build scripts fail with a panic that names no package; this check
//! names them. (Cargo does not promise to run it before the bindings'
//! scripts, so the README lists the packages too.) Only on
//! Linux, where the package names are known; `VOCAP_SKIP_SYSTEM_CHECK=1`
//! turns it off (libraries installed somewhere the check does not look;
//! `LIBCLANG_PATH`, `OPENCV_INCLUDE_PATHS` and `OPENCV_LINK_LIBS` are
//! honoured as the bindings honour them).

use std::env;
use std::path::{Path, PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    for var in [
        "VOCAP_SKIP_SYSTEM_CHECK",
        "LIBCLANG_PATH",
        "OPENCV_INCLUDE_PATHS",
        "OPENCV_LINK_LIBS",
    ] {
        println!("cargo:rerun-if-env-changed={var}");
    }
    let opencv = env::var_os("CARGO_FEATURE_OPENCV").is_some();
    let v4l = env::var_os("CARGO_FEATURE_V4L").is_some();
    if !(opencv || v4l)
        || env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("linux")
        || env::var("VOCAP_SKIP_SYSTEM_CHECK").is_ok_and(|v| v == "1")
    {
        return;
    }
    let mut missing: Vec<(&str, &str, &str)> = Vec::new();
    if !has_libclang() {
        let feature = if opencv { "opencv" } else { "v4l" };
        missing.push((feature, "libclang (libclang.so)", "libclang-dev"));
    }
    if opencv {
        if !on_path("clang") {
            missing.push(("opencv", "the clang compiler", "clang"));
        }
        if env::var_os("OPENCV_INCLUDE_PATHS").is_none()
            && !exists_any(&[
                "/usr/include/opencv4/opencv2/core.hpp",
                "/usr/local/include/opencv4/opencv2/core.hpp",
            ])
        {
            missing.push((
                "opencv",
                "OpenCV 4 headers (opencv2/core.hpp)",
                "libopencv-dev",
            ));
        }
    }
    if v4l && !exists_any(&["/usr/include/linux/videodev2.h"]) {
        missing.push(("v4l", "linux/videodev2.h", "linux-libc-dev"));
    }
    if missing.is_empty() {
        return;
    }
    let mut packages: Vec<&str> = missing.iter().map(|m| m.2).collect();
    packages.dedup();
    eprintln!("error: the cargo features you asked for need system packages that are missing:");
    for (feature, what, package) in &missing {
        eprintln!("  feature `{feature}`: {what}, from the package `{package}`");
    }
    eprintln!(
        "install them (Debian / Ubuntu):\n\n    sudo apt-get install {}\n",
        packages.join(" ")
    );
    eprintln!(
        "or build without the feature (the default build needs none); \
         VOCAP_SKIP_SYSTEM_CHECK=1 skips this check"
    );
    std::process::exit(1);
}

/// Whether a libclang shared library is where clang-sys looks for it:
/// `LIBCLANG_PATH` when set, else the usual system directories.
fn has_libclang() -> bool {
    let dirs: Vec<PathBuf> = match env::var_os("LIBCLANG_PATH") {
        Some(p) => env::split_paths(&p).collect(),
        None => {
            let mut d: Vec<PathBuf> = [
                "/usr/lib",
                "/usr/lib64",
                "/usr/local/lib",
                "/usr/lib/x86_64-linux-gnu",
                "/usr/lib/aarch64-linux-gnu",
            ]
            .iter()
            .map(PathBuf::from)
            .collect();
            for root in ["/usr/lib", "/usr/local/opt"] {
                if let Ok(entries) = std::fs::read_dir(root) {
                    for e in entries.flatten() {
                        if e.file_name().to_string_lossy().starts_with("llvm") {
                            d.push(e.path().join("lib"));
                        }
                    }
                }
            }
            d
        }
    };
    dirs.iter().any(|d| {
        d.is_file() && is_libclang(d)
            || std::fs::read_dir(d)
                .map(|entries| entries.flatten().any(|e| is_libclang(&e.path())))
                .unwrap_or(false)
    })
}

fn is_libclang(p: &Path) -> bool {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .is_some_and(|n| {
            n.starts_with("libclang") && !n.starts_with("libclang-cpp") && n.contains(".so")
        })
}

fn exists_any(paths: &[&str]) -> bool {
    paths.iter().any(|p| Path::new(p).is_file())
}

fn on_path(program: &str) -> bool {
    env::var_os("PATH").is_some_and(|p| env::split_paths(&p).any(|d| d.join(program).is_file()))
}
