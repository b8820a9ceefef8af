//! The random creature zoo through the real CLI: `vocap synth --creature
//! zoo:SEED` writes a session on a stage fitted to the creature, its truth
//! (creature `zoo:SEED`, the drawn tips), and prints what it drew.

mod common;

use common::{s, vocap, vocap_ok};
use vocap::session::Session;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::truth::Truth;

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
                for k in 0..3 {
                    assert!(
                        p[k] - r >= volume.min[k] - 1e-9 && p[k] + r <= volume.max[k] + 1e-9,
                        "{} leaves the volume",
                        bone.name
                    );
                }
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
