//! Claims about the zoo. Seeds 1000-1049 are held out for the evaluation
//! and never drawn here.

use super::*;

#[test]
#[ignore = "diagnostic: prints the drawn creatures of seeds 0..N (N from ZOO_SEEDS, default 12)"]
fn print_zoo() {
    let n: u64 = std::env::var("ZOO_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12);
    for seed in 0..n.min(1000) {
        let started = std::time::Instant::now();
        let spec = ZooSpec::draw(seed);
        println!("{spec}\n  ({:.2} s)\n", started.elapsed().as_secs_f64());
    }
}
