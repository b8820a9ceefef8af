//! The Spine stage through its files: per-frame skeletons written as
//! docs/FORMATS.md `skeletons/<i>.json` (what `vocap process` writes), read back,
//! integrated into a Spine, written as `spine.json` and read back, then
//! scored against the synthetic truth. The `vocap process` wiring of the
//! Spine is the pipeline's; this checks the stage and its file contract.

use vocap::skeleton::Skeleton;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::spine::synthetic::{TruthSkeletonOptions, score_spine, truth_skeleton};
use vocap::spine::{SpineConfig, build_spine, read_spine_json, write_spine_json};

const FPS: f64 = 30.0;

/// Write `frames` truth skeletons of `kind` as `dir/skeletons/<i>.json`,
/// skipping the frames in `missing` (no mesh), and read them back.
fn skeleton_files(
    dir: &std::path::Path,
    kind: CreatureKind,
    frames: usize,
    missing: &[usize],
) -> Vec<Skeleton> {
    let creature = Creature::new(kind, 1.0).unwrap();
    let sk = dir.join("skeletons");
    std::fs::create_dir_all(&sk).unwrap();
    for f in (0..frames).filter(|f| !missing.contains(f)) {
        let t = truth_skeleton(
            &creature.pose(f as f64 / FPS),
            f,
            &TruthSkeletonOptions::noisy(7),
        );
        let path = sk.join(format!("{f:06}.json"));
        std::fs::write(&path, serde_json::to_string(&t.skeleton).unwrap()).unwrap();
    }
    let mut paths: Vec<_> = std::fs::read_dir(&sk)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    paths.sort();
    paths
        .iter()
        .map(|p| serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap())
        .collect()
}

#[test]
fn skeleton_files_become_a_spine_json_that_reads_back_and_matches_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let missing = [17, 18, 40];
    let skeletons = skeleton_files(dir.path(), CreatureKind::Biped, 90, &missing);
    assert_eq!(skeletons.len(), 87);
    let out = build_spine(&skeletons, FPS, "m", &SpineConfig::default()).unwrap();
    let path = dir.path().join("spine.json");
    write_spine_json(&path, &out.spine).unwrap();
    let spine = read_spine_json(&path).unwrap();
    assert_eq!(spine, out.spine);
    // The frames without a skeleton are not in the Spine.
    assert!(missing.iter().all(|f| !spine.frame_indices.contains(f)));
    assert_eq!(spine.frame_indices.len(), 87);
    // Against the truth of the frames it has.
    let creature = Creature::new(CreatureKind::Biped, 1.0).unwrap();
    let poses: Vec<_> = spine
        .frame_indices
        .iter()
        .map(|&f| creature.pose(f as f64 / FPS))
        .collect();
    let s = score_spine(&spine, &poses, creature.rest_bounds().diagonal(), None);
    assert_eq!(
        s.tip_limbs, 5,
        "the biped has five limbs, tucked arms included"
    );
    assert!(s.distinct && s.identity_consistency >= 0.99, "{s:?}");
    assert!(s.mean_tip_error <= 0.02, "{s:?}");
}

#[test]
fn a_skeleton_file_with_a_bad_index_is_refused_naming_its_frame() {
    let dir = tempfile::tempdir().unwrap();
    let mut skeletons = skeleton_files(dir.path(), CreatureKind::Starfish, 5, &[]);
    skeletons[3].edges.push([0, 100_000]);
    let e = build_spine(&skeletons, FPS, "m", &SpineConfig::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 3") && e.contains("100000"), "{e}");
}
