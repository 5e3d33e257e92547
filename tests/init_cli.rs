//! `jamflow init` end to end: its default quench (CG on the fast path) ends at
//! `E = 0` exactly below jamming and in force balance above it; `--minimizer
//! fire` (how the reference configurations were made) reaches force balance but
//! leaves rounding-level overlaps below jamming. Checked through `jamflow forces
//! --json`, the same reading of the file any user gets.

mod common;

use std::path::Path;
use std::process::Command;

/// `jamflow init --n N --phi PHI --seed 3 [EXTRA…] -o PATH`, then `forces --json`.
fn init_then_forces(dir: &Path, n: &str, phi: &str, extra: &[&str]) -> serde_json::Value {
    let path = dir.join(format!("n{n}_phi{phi}{}.data", extra.join("")));
    common::run_ok(
        Command::new(env!("CARGO_BIN_EXE_jamflow"))
            .args(["init", "--n", n, "--phi", phi, "--seed", "3"])
            .args(extra)
            .arg("-o")
            .arg(&path),
    );
    let out = common::run_ok(
        Command::new(env!("CARGO_BIN_EXE_jamflow"))
            .arg("forces")
            .arg(&path)
            .arg("--json"),
    );
    serde_json::from_str(&out).expect("forces --json is JSON")
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is a number"))
}

/// Largest component of any force in the `forces` list.
fn max_force(v: &serde_json::Value) -> f64 {
    v["forces"]
        .as_array()
        .expect("forces array")
        .iter()
        .flat_map(|r| [num(r, "fx").abs(), num(r, "fy").abs()])
        .fold(0.0, f64::max)
}

#[test]
fn the_default_quench_is_overlap_free_below_jamming() {
    let tmp = tempfile::tempdir().unwrap();
    for phi in ["0.5", "0.8", "0.83"] {
        let v = init_then_forces(tmp.path(), "256", phi, &[]);
        assert_eq!(num(&v, "energy"), 0.0, "φ = {phi}: E = 0 exactly");
        assert_eq!(v["contacts"].as_u64(), Some(0), "φ = {phi}: no contacts");
        assert_eq!(max_force(&v), 0.0, "φ = {phi}: no force");
    }
}

#[test]
fn fire_below_jamming_leaves_only_rounding_level_overlaps() {
    let tmp = tempfile::tempdir().unwrap();
    let v = init_then_forces(tmp.path(), "256", "0.8", &["--minimizer", "fire"]);
    let e = num(&v, "energy");
    // FIRE stops on max|F| < 1e-12: overlaps of that order, E of its square.
    assert!((0.0..1e-18).contains(&e), "E = {e:e}");
    assert!(max_force(&v) < 1e-12, "max |F| = {:e}", max_force(&v));
}

#[test]
fn both_quenches_reach_force_balance_above_jamming() {
    let tmp = tempfile::tempdir().unwrap();
    for extra in [&[][..], &["--minimizer", "fire"][..]] {
        let v = init_then_forces(tmp.path(), "256", "0.86", extra);
        let (e, f) = (num(&v, "energy"), max_force(&v));
        // Jammed: finite energy and Z above the isostatic 4 (rattlers lower the
        // mean, never below ≈ 3.5 at this φ), every force balanced to the
        // quench's tolerance on max_i |F_i| (1e-12; components are ≤ norms).
        assert!(e > 1e-4, "{extra:?}: E = {e:e}");
        assert!(num(&v, "z") > 3.5, "{extra:?}: Z = {}", num(&v, "z"));
        assert!(f < 1e-12, "{extra:?}: max |F| = {f:e}");
    }
}
