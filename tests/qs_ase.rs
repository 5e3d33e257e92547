//! ASE cross-check of the minimisers (reference/qs/ase_fire.py, golden/qs/ase_fire.json):
//! an independent harmonic-disk calculator (ASE's `primitive_neighbor_list` in tilted
//! periodic 2D cells) and `ase.optimize.FIRE` on N = 16–64 from random starts.
//!
//! - Start states: ASE's energy and forces equal jamflow's all-images oracle (10⁻¹²).
//! - End points: below jamming (φ ≤ 0.80) jamflow's CG and FIRE reach `E = 0`
//!   exactly; ASE's FIRE reaches `max|F_i| < 10⁻¹⁴` at `E ≤ 10⁻²⁴` (exactly 0 for
//!   N = 16) — recorded, and its end state evaluated by jamflow agrees. Above jamming
//!   (φ = 0.86, 0.90) both reach force balance (jamflow `‖F‖₂ < 10⁻¹¹`; ASE
//!   `max|F_i| < 10⁻¹¹`, confirmed by jamflow's evaluation of ASE's end state).
//! - Live: the script reruns two cases and reproduces the golden numbers.

mod common;

use jamflow::io::data::read_data;
use jamflow::minimize::{Cg, DiskObjective, Fire, ForceNorm, Stop};
use jamflow::potential::{evaluate, Evaluation, Harmonic, Pairs};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn oracle(path: &Path) -> (jamflow::System, Evaluation) {
    let (s, _) = read_data(path).unwrap();
    let ev = evaluate(&s, Pairs::AllImages, Harmonic::default(), false);
    (s, ev)
}

fn check_case(dir: &Path, name: &str, c: &Value) {
    let phi = c["phi"].as_f64().unwrap();
    let (start, ev) = oracle(&dir.join(c["start"].as_str().unwrap()));
    let e0 = c["start_energy"].as_f64().unwrap();
    assert!(
        (ev.energy - e0).abs() <= 1e-12 * e0.abs().max(1.0),
        "{name}: start E {} vs ASE {e0}",
        ev.energy
    );
    for (f, g) in ev.forces.iter().zip(c["start_forces"].as_array().unwrap()) {
        let g = g.as_array().unwrap();
        assert!(
            (f.x - g[0].as_f64().unwrap()).abs() < 1e-12
                && (f.y - g[1].as_f64().unwrap()).abs() < 1e-12
        );
    }
    let (_, end) = oracle(&dir.join(c["final"].as_str().unwrap()));
    let ea = c["final_energy"].as_f64().unwrap();
    assert!(
        (end.energy - ea).abs() <= 1e-12 * ea.max(1e-12),
        "{name}: ASE end E {ea} vs jamflow {}",
        end.energy
    );
    let fmax_j = end.forces.iter().map(|f| f.norm()).fold(0.0, f64::max);
    for minimizer in ["CG", "FIRE"] {
        let mut s = start.clone();
        let mut x = DiskObjective::flatten(&s);
        let out = {
            let mut obj = DiskObjective::new(&mut s, Harmonic::default(), 0.3)
                .unwrap()
                .with_margin(1e-9)
                .unwrap();
            match minimizer {
                "CG" => {
                    let mut c = Cg::default();
                    c.criteria.ftol = 1e-11;
                    c.minimize_objective(&mut obj, &mut x)
                }
                _ => Fire {
                    ftol: 1e-11,
                    force_norm: ForceNorm::Two,
                    ..Fire::default()
                }
                .minimize_objective(&mut obj, &mut x),
            }
            .unwrap()
        };
        DiskObjective::unflatten(&x, &mut s);
        s.wrap_all(0.0);
        let evj = evaluate(&s, Pairs::AllImages, Harmonic::default(), false);
        eprintln!(
            "{name}: jamflow {minimizer} {} after {} evaluations, E = {:e}; ASE FIRE {} steps, E = {ea:e}, max|F| = {:.2e} (jamflow on ASE's end: {fmax_j:.2e})",
            out.stop,
            out.evaluations,
            evj.energy,
            c["fire_steps"],
            c["final_fmax"].as_f64().unwrap()
        );
        if phi <= 0.80 {
            assert_eq!(out.stop, Stop::ZeroEnergy, "{name} {minimizer}: {out:?}");
            assert_eq!(evj.energy, 0.0);
            assert!(ea <= 1e-24, "{name}: ASE end E {ea}");
        } else {
            assert_eq!(
                out.stop,
                Stop::ForceTolerance,
                "{name} {minimizer}: {out:?}"
            );
            let f2: f64 = evj
                .forces
                .iter()
                .map(|f| f.norm_squared())
                .sum::<f64>()
                .sqrt();
            assert!(
                f2 < 1e-11 && evj.energy > 1e-4,
                "{name} {minimizer}: ‖F‖ {f2}, E {}",
                evj.energy
            );
            assert!(
                fmax_j < 1e-10 && ea > 1e-4,
                "{name}: ASE end point is not force-balanced"
            );
        }
    }
}

#[test]
fn golden_ase_fire_end_points() {
    let dir = common::repo_root().join("golden/qs");
    let g: Value =
        serde_json::from_slice(&std::fs::read(dir.join("ase_fire.json")).unwrap()).unwrap();
    let cases = g["cases"].as_object().unwrap();
    assert_eq!(cases.len(), 5);
    for (name, c) in cases {
        check_case(&dir, name, c);
    }
}

#[test]
fn live_ase_fire() {
    let python = match common::find_python_with_ase() {
        Ok(p) => p,
        Err(e) => return common::missing_tools("live_ase_fire", &[e]),
    };
    let root = common::repo_root();
    let golden: Value =
        serde_json::from_slice(&std::fs::read(root.join("golden/qs/ase_fire.json")).unwrap())
            .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    for case in ["n16_phi0.70", "n32_phi0.90"] {
        let json = tmp.path().join(format!("{case}.json"));
        common::run_ok(
            Command::new(&python)
                .arg(root.join("reference/qs/ase_fire.py"))
                .arg(tmp.path())
                .args(["--case", case, "--json"])
                .arg(&json),
        );
        let live: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        let (a, b) = (&live["cases"][case], &golden["cases"][case]);
        for k in ["start_sha256", "fire_steps"] {
            assert_eq!(a[k], b[k], "{case}: {k}");
        }
        let (ea, eb) = (
            a["final_energy"].as_f64().unwrap(),
            b["final_energy"].as_f64().unwrap(),
        );
        assert!(
            (ea - eb).abs() <= 1e-12 * eb.max(1e-12),
            "{case}: {ea} vs {eb}"
        );
        check_case(tmp.path(), case, a);
    }
}
