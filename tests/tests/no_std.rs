//! The `no_std` build against the `std` build: the binary of
//! `tests/no-std` (the runtime without `std`: `libm`'s float functions, no
//! clarabel, no clock), built with `panic = "abort"`, must run its closed
//! loop without allocating after the solvers exist and give the same
//! records as the same loop here, on the runtime with `std`.

use ocp_no_std::{Line, STEPS};
use std::path::Path;
use std::process::Command;

/// `libm` and the platform's C library may differ in the last bit of a
/// sine or a square root. The states keep such a difference below 1e-10;
/// the turning rate, while the soft obstacle row is active, takes it up to
/// about 1e-9 (interior-point Newton systems near a degenerate active set
/// are ill-conditioned). A wrong function or method would differ by far
/// more than this bound.
const TOLERANCE: f64 = 1e-7;

fn no_std_output() -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // Its own target folder: the outer `cargo test` may hold the lock of
    // the workspace's.
    let target = root.join("target").join("no-std-check");
    let status = Command::new(&cargo)
        .current_dir(root)
        .args(["build", "--locked", "-p", "ocp-no-std", "--profile", "embedded", "--features", "binary", "--target-dir"])
        .arg(&target)
        .status()
        .expect("cargo runs");
    assert!(status.success(), "the no_std binary does not build");
    let out = Command::new(target.join("embedded").join("ocp-no-std")).output().expect("the no_std binary runs");
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(out.status.success(), "the no_std binary failed:\n{text}");
    text
}

fn numbers(line: &str) -> Vec<f64> {
    line.split(' ').filter_map(|w| w.parse().ok()).collect()
}

#[test]
fn the_no_std_binary_runs_the_std_builds_closed_loop_without_allocating() {
    let mut expected = Vec::new();
    ocp_no_std::run(|k, r| expected.push(Line(k, r).to_string())).unwrap();
    let text = no_std_output();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), STEPS + 1, "{text}");
    let mut worst: f64 = 0.0;
    for (got, want) in lines.iter().zip(&expected) {
        let (g, w) = (numbers(got), numbers(want));
        assert_eq!(g.len(), w.len(), "{got}\n{want}");
        for (a, b) in g.iter().zip(&w) {
            let d = (a - b).abs() / (1.0 + b.abs());
            worst = worst.max(d);
            assert!(d <= TOLERANCE, "no_std {got}\n   std {want}");
        }
    }
    println!("largest relative difference, no_std against std: {worst:.1e}");
    let summary = lines[STEPS];
    assert!(summary.ends_with("allocations in the steps 0"), "{summary}");
}
