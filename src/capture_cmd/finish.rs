//! What `vocap capture` prints and writes while and after it captures:
//! the progress line, the final offline Spine of a session and the wand
//! calibration solved at stop.

use anyhow::{Context, Result};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use vocap::calib::solve::WandOptions;
use vocap::live::LiveStatus;
use vocap::live::calibrate::WandCapture;
use vocap::live::online_spine::OnlineSpine;

/// The progress line printed every 2 s while capturing.
pub(super) fn progress_line(status: &LiveStatus) -> String {
    format!(
        "  {:>6.1} s  {} frame sets, {} processed, {:.1}/s, queue {}/{}, p95 end-to-end {}",
        status.uptime_s,
        status.frame_sets,
        status.frames_processed,
        status.throughput_fps,
        status.queue.depth,
        status.queue.capacity,
        status
            .latency_ms
            .end_to_end
            .map(|p| format!("{:.0} ms", p.p95))
            .unwrap_or_else(|| "-".into())
    )
}

/// Where the final Spine of a recording in `dir` goes: `dir-out` beside it.
pub(super) fn sibling_out(dir: &Path) -> PathBuf {
    let mut name = dir.file_name().unwrap_or_default().to_os_string();
    name.push("-out");
    dir.with_file_name(name)
}

/// Compute the session's final offline Spine and write it under `out`;
/// what was written (or why not) as JSON.
pub(super) fn final_spine(online: &OnlineSpine, out: &Path) -> Value {
    let skeletons = online.take_session();
    if skeletons.is_empty() {
        return json!({ "dir": out.display().to_string(), "error": "no skeletons in this session" });
    }
    match online.write_final(&skeletons, out) {
        Ok(built) => json!({
            "dir": out.display().to_string(),
            "frames": built.spine.frame_indices.len(),
            "k": built.spine.tip_limbs().len(),
            "limbs": built.spine.limbs.len(),
        }),
        Err(e) => {
            tracing::warn!("final Spine into {}: {e}", out.display());
            json!({ "dir": out.display().to_string(), "error": e.to_string() })
        }
    }
}

/// What [`final_spine`] wrote, as one line for the capture summary.
pub(super) fn spine_line(done: &Value) -> String {
    let dir = done["dir"].as_str().unwrap_or("?");
    match done["error"].as_str() {
        Some(e) => format!("none written to {dir}: {e}"),
        None => format!(
            "K = {} limb tips, {} limbs in G, {} frames, in {dir} (`vocap export {dir} --format bvh`)",
            done["k"], done["limbs"], done["frames"]
        ),
    }
}

/// Solve the wand calibration from what was captured and write it.
pub(super) fn calibrate_at_stop(wand: &WandCapture, out: &Path) -> Result<()> {
    let live = wand.summary();
    println!(
        "wand capture: {} frame sets, {} with the wand in 2+ cameras{}",
        live.frames,
        live.usable_frames,
        live.alarm
            .as_ref()
            .map(|a| format!("; {a}"))
            .unwrap_or_default()
    );
    let solution = wand
        .solve(&WandOptions::default())
        .context("solving the wand calibration")?;
    let report = wand.write(&solution, out)?;
    print!("{}", solution.report.table());
    println!("  calibration        {}", out.display());
    println!("  report             {}", report.display());
    Ok(())
}
