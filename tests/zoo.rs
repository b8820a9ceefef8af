//! The random creature zoo through the real CLI: `vocap synth --creature
//! zoo:SEED` writes a session on a stage fitted to the creature, its truth
//! (creature `zoo:SEED`, the drawn tips), and prints what it drew.

mod common;

use common::{s, vocap, vocap_ok};
use vocap::session::Session;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::truth::Truth;
use vocap::source::synthetic::zoo_eval::{ZooRun, aggregate, score_outputs};

#[test]
fn synth_draws_a_zoo_creature_writes_its_session_and_truth_and_describes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("zoo");
    let stdout = vocap_ok(&[
        "--quiet",
        "synth",
        "--creature",
        "zoo:7",
        "--frames",
        "3",
        "--cameras",
        "4",
        "--size",
        "160x120",
        "--out",
        s(&dir),
    ]);
    let truth = Truth::load(&tmp.path().join("zoo.truth.json")).unwrap();
    assert_eq!(truth.creature, "zoo:7");
    assert_eq!(truth.frames.len(), 3);
    let creature = Creature::new(CreatureKind::Zoo(7), 1.0).unwrap();
    let spec = creature.zoo_spec().expect("a zoo creature has a spec");
    assert_eq!(truth.tip_names, creature.tip_names());
    assert!((2..=12).contains(&truth.tip_names.len()));
    // The description: the creature, each limb by name with its kind.
    assert!(stdout.contains("zoo:7"), "{stdout}");
    for limb in spec.limbs() {
        assert!(
            stdout
                .lines()
                .any(|l| l.contains(&limb.name) && l.contains(limb.kind.name())),
            "{} missing from:\n{stdout}",
            limb.name
        );
    }
    // A session on the stage fitted to the creature, holding every frame.
    let session = Session::open(&dir).unwrap();
    assert_eq!(session.cameras().unwrap().len(), 4);
    let volume = session
        .manifest()
        .volume
        .expect("synthetic sessions state their volume");
    let fitted = vocap::source::synthetic::stage::StageConfig::default().fitted_to(&creature);
    assert_eq!(volume, fitted.volume);
    for frame in &truth.frames {
        for bone in &frame.bones {
            for (p, r) in [(bone.a, bone.radius_a), (bone.b, bone.radius_b)] {
                let inside = p
                    .iter()
                    .zip(volume.min.iter().zip(&volume.max))
                    .all(|(x, (lo, hi))| x - r >= lo - 1e-9 && x + r <= hi + 1e-9);
                assert!(inside, "{} leaves the volume", bone.name);
            }
        }
    }
    for cam in session.cameras().unwrap() {
        assert!(
            dir.join("frames")
                .join(&cam.name)
                .join("000002.png")
                .is_file()
        );
    }
}

#[test]
fn a_bad_zoo_seed_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let out = vocap(&[
        "synth",
        "--creature",
        "zoo:seventeen",
        "--frames",
        "1",
        "--out",
        s(&tmp.path().join("bad")),
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("zoo:seventeen") && stderr.contains("zoo:SEED"),
        "{stderr}"
    );
    assert!(!tmp.path().join("bad").exists());
}

/// The zoo's evaluation at CI size through the real CLI: six development
/// creatures (seeds 0-5, drawn for nobody), each `vocap synth` at 320x240
/// on the 20 cameras of the stage, 20 frames, then `vocap process`, scored
/// against the truth. The targets of the full-size evaluation (held-out
/// seeds at 640x480, 60 frames; `cargo run --release --example zoo`) are
/// asserted where this size reaches them today (identity, tip error, tip
/// nodes within a radius, node-to-axis mean); the tip count and K, which
/// miss their targets, are held to the figures reached (84.2% of frames,
/// K right on 5 of 6) so that a change that loses limbs fails.
#[test]
fn the_spine_of_six_zoo_creatures_at_ci_size() {
    let tmp = tempfile::tempdir().unwrap();
    let fps = 30.0;
    let mut runs = Vec::new();
    for seed in 0..6u64 {
        let name = format!("zoo:{seed}");
        let session = tmp.path().join(format!("z{seed}"));
        let out = tmp.path().join(format!("z{seed}-out"));
        vocap_ok(&[
            "--quiet",
            "synth",
            "--creature",
            &name,
            "--frames",
            "20",
            "--size",
            "320x240",
            "--out",
            s(&session),
        ]);
        vocap_ok(&["process", "-qq", s(&session), "--out", s(&out)]);
        let creature = Creature::new(CreatureKind::Zoo(seed), 1.0).unwrap();
        let score = score_outputs(&creature, &out, fps).unwrap();
        println!(
            "{name}: |E_t| right {}/{} K {}/{} identity {:.3} tip error {:.4} axis {:.3}",
            score.tip_count_right,
            score.frames,
            score.k,
            score.true_k,
            score.identity,
            score.tip_error,
            score.axis_mean
        );
        runs.push(ZooRun {
            creature: name,
            rig: "stage20".into(),
            cameras: 20,
            width: 320,
            height: 240,
            size: creature.rest_bounds().diagonal(),
            score,
            synth_s: 0.0,
            process_s: 0.0,
        });
        std::fs::remove_dir_all(&session).unwrap();
    }
    let a = aggregate(&runs, "stage20");
    for t in &a.targets {
        println!(
            "{} {:<45} {}",
            if t.pass { "PASS" } else { "MISS" },
            t.name,
            t.value
        );
    }
    assert!(a.identity >= 0.99, "identity {}", a.identity);
    assert!(a.tip_error <= 0.02, "tip error {}", a.tip_error);
    assert!(
        a.tips_within_radius >= 0.95,
        "tip nodes within a radius {}",
        a.tips_within_radius
    );
    assert!(a.axis_mean <= 0.2, "node-to-axis mean {}", a.axis_mean);
    assert!(
        a.tip_count >= 0.84,
        "|E_t| right on {} of the frames",
        a.tip_count
    );
    assert!(a.k_right >= 5, "K right on {} of 6", a.k_right);
}
