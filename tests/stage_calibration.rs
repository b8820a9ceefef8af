//! `calibration/stage20_synthetic.toml` is exactly the built-in stage.

use vocap::session::Calibration;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

#[test]
fn the_example_calibration_is_the_default_stage() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/stage20_synthetic.toml");
    let file = Calibration::load(&path).unwrap();
    let stage = stage_cameras(&StageConfig::default()).unwrap();
    assert_eq!(file.cameras.len(), 20);
    for (a, b) in file.cameras.iter().zip(&stage) {
        assert_eq!(a.name, b.name);
        assert_eq!((a.width, a.height), (b.width, b.height));
        assert!((a.matrix - b.matrix).abs().max() < 1e-12, "{}", a.name);
        assert!(
            (a.pose.translation - b.pose.translation).norm() < 1e-12,
            "{}",
            a.name
        );
        assert!(
            (a.pose.rotation.matrix() - b.pose.rotation.matrix())
                .abs()
                .max()
                < 1e-12,
            "{}",
            a.name
        );
        let (ka, kb) = (a.lens.coefficients(), b.lens.coefficients());
        assert!(
            ka.iter().zip(kb).all(|(x, y)| (x - y).abs() < 1e-15),
            "{}",
            a.name
        );
    }
}
