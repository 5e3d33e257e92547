//! Differential tests of the QS protocol against LAMMPS (`min_style cg`,
//! `min_modify line forcezero`, `pair_style table linear 131072`; golden/qs/ from
//! reference/qs/regen_qs.py) and a live LAMMPS rerun of a small case.
//!
//! What is compared (QS trajectories depend on the minimiser, DESIGN §1, so by
//! statistics, not positions), over the same 300 steps of γ₀ = 5·10⁻⁵ from the same
//! N = 1024 configurations at φ = 0.80 and 0.836:
//! - energies: every jamflow step ends at `E = 0` exactly (independent evaluation of
//!   the wrapped state); LAMMPS ends every step on "force tolerance" with a table
//!   energy `< 10⁻¹²`, and the *exact* energy of its end states (recomputed by the
//!   regen script) is tiny but not zero — recorded, printed, bounded by 10⁻²⁰;
//! - `⟨Δ_y²⟩`, `⟨|Δ|^(1+ν)⟩`, `⟨|Δ_y|^(1+ν)⟩` (ν = 2/3, 1, 4/3; `η_QS = ζ(N/A)` times
//!   these) agree within 3 combined standard errors, each error from the means of 6
//!   contiguous blocks of 50 steps (the series are correlated over tens of steps; 6
//!   blocks is the conservative end of the blocking analysis); the LF sum of
//!   `η_QS,LF` is only bounded (ratio within 1.5, see `compare`);
//! - `P(Δ_y)`: two-sample Kolmogorov–Smirnov statistic `D` of the pooled `Δ_y`
//!   (binned on jamflow's histogram grid, width 0.1) with a block-permutation
//!   p-value: 10 blocks of 30 steps per code, every split of the 20 blocks into two
//!   groups of 10 enumerated; significance level α = 0.01 (fail when p < 0.01).

mod common;

use jamflow::geometry::Vec2;
use jamflow::io::data::read_data;
use jamflow::minimize::Stop;
use jamflow::observe::{Histogram, HistogramSpec};
use jamflow::potential::{evaluate, Harmonic, Pairs};
use jamflow::qs::{step, QsParams};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

const NUS: [(f64, &str); 3] = [
    (2.0 / 3.0, "0.6667"),
    (1.0, "1.0000"),
    (4.0 / 3.0, "1.3333"),
];
const ALPHA: f64 = 0.01;

fn golden(name: &str) -> Value {
    let p = common::repo_root().join("golden/qs").join(name);
    serde_json::from_slice(&std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .unwrap()
}

fn series(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Mean and standard error from `blocks` contiguous block means.
fn block_stats(x: &[f64], blocks: usize) -> (f64, f64) {
    let b = x.len() / blocks;
    let means: Vec<f64> = (0..blocks)
        .map(|k| x[k * b..(k + 1) * b].iter().sum::<f64>() / b as f64)
        .collect();
    let m = means.iter().sum::<f64>() / blocks as f64;
    let var = means.iter().map(|y| (y - m).powi(2)).sum::<f64>() / (blocks - 1) as f64;
    (m, (var / blocks as f64).sqrt())
}

/// Per-step statistics of one QS trajectory.
#[derive(Default)]
struct Traj {
    delta_y2: Vec<f64>,
    pow: Vec<Vec<f64>>,
    pow_y: Vec<Vec<f64>>,
    lf: Vec<f64>,
    /// Histograms of Δ_y per block.
    hist: Vec<Vec<u64>>,
}

fn spec() -> HistogramSpec {
    HistogramSpec {
        lo: -50.0,
        hi: 50.0,
        bins: 1000,
    }
}

fn jamflow_run(config: &Path, steps: u64, blocks: usize) -> (Traj, Vec<jamflow::qs::StepRecord>) {
    let (mut sys, _) = read_data(config).unwrap();
    let p = QsParams::default();
    let mut t = Traj {
        pow: vec![Vec::new(); 3],
        pow_y: vec![Vec::new(); 3],
        ..Traj::default()
    };
    let per_block = steps as usize / blocks;
    let mut hists: Vec<Histogram> = (0..blocks)
        .map(|_| Histogram::new(spec()).unwrap())
        .collect();
    let mut recs = Vec::new();
    for k in 1..=steps {
        let r = step(&mut sys, &p, k).unwrap();
        let n = r.delta.len() as f64;
        t.delta_y2.push(r.record.delta_y2);
        for (q, (nu, _)) in NUS.iter().enumerate() {
            t.pow[q].push(
                r.delta
                    .iter()
                    .map(|d| d.norm_squared().powf(0.5 * (1.0 + nu)))
                    .sum::<f64>()
                    / n,
            );
            t.pow_y[q].push(
                r.delta
                    .iter()
                    .map(|d| d.y.abs().powf(1.0 + nu))
                    .sum::<f64>()
                    / n,
            );
        }
        t.lf.push(r.record.lf_sum);
        let b = ((k as usize - 1) / per_block).min(blocks - 1);
        for d in &r.delta {
            hists[b].add(d.y);
        }
        recs.push(r.record);
    }
    t.hist = hists.into_iter().map(|h| h.counts).collect();
    (t, recs)
}

fn lammps_traj(g: &Value) -> Traj {
    let ps = &g["per_step"];
    let bins = g["hist"]["bins"].as_u64().unwrap() as usize;
    Traj {
        delta_y2: series(&ps["delta_y2"]),
        pow: NUS.iter().map(|(_, k)| series(&g["pow"][k])).collect(),
        pow_y: NUS.iter().map(|(_, k)| series(&g["pow_y"][k])).collect(),
        lf: series(&ps["lf_sum"]),
        hist: g["hist"]["counts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                let mut h = vec![0u64; bins];
                for (k, v) in m.as_object().unwrap() {
                    h[k.parse::<usize>().unwrap()] = v.as_u64().unwrap();
                }
                h
            })
            .collect(),
    }
}

/// KS statistic between two summed groups of block histograms.
fn ks(blocks: &[&Vec<u64>], group: &[bool]) -> f64 {
    let bins = blocks[0].len();
    let (mut a, mut b) = (vec![0u64; bins], vec![0u64; bins]);
    for (h, &g) in blocks.iter().zip(group) {
        let t = if g { &mut a } else { &mut b };
        for (x, y) in t.iter_mut().zip(h.iter()) {
            *x += y;
        }
    }
    let (na, nb) = (a.iter().sum::<u64>() as f64, b.iter().sum::<u64>() as f64);
    let (mut ca, mut cb, mut d) = (0.0, 0.0, 0.0f64);
    for (x, y) in a.iter().zip(&b) {
        ca += *x as f64 / na;
        cb += *y as f64 / nb;
        d = d.max((ca - cb).abs());
    }
    d
}

/// `(D, p)` of the block-permutation KS test (module doc).
fn ks_permutation(x: &[Vec<u64>], y: &[Vec<u64>]) -> (f64, f64) {
    let blocks: Vec<&Vec<u64>> = x.iter().chain(y.iter()).collect();
    let m = blocks.len();
    let k = x.len();
    let observed: Vec<bool> = (0..m).map(|i| i < k).collect();
    let d0 = ks(&blocks, &observed);
    let (mut total, mut extreme) = (0u64, 0u64);
    // Every subset of size k containing block 0 (the complement gives the same D).
    for mask in 0u32..(1 << m) {
        if mask & 1 == 0 || mask.count_ones() as usize != k {
            continue;
        }
        let g: Vec<bool> = (0..m).map(|i| mask >> i & 1 == 1).collect();
        total += 1;
        if ks(&blocks, &g) >= d0 - 1e-12 {
            extreme += 1;
        }
    }
    (d0, extreme as f64 / total as f64)
}

fn compare(name: &str, config: &str) {
    let g = golden(&format!("lammps_{name}.json"));
    let steps = g["steps"].as_u64().unwrap();
    let cfg = common::repo_root().join("golden/qs").join(config);
    let (jt, recs) = jamflow_run(&cfg, steps, 10);
    let lt = lammps_traj(&g);
    // Energies.
    assert!(
        recs.iter()
            .all(|r| r.stop == Stop::ZeroEnergy && r.energy == 0.0),
        "{name}: jamflow E ≠ 0"
    );
    let ps = &g["per_step"];
    let stops = ps["stop"].as_array().unwrap();
    let e_table = series(&ps["energy_table"]);
    let e_exact = series(&ps["energy_exact"]);
    let lmax = e_exact.iter().cloned().fold(0.0, f64::max);
    let lzero = e_exact.iter().filter(|e| **e == 0.0).count();
    eprintln!(
        "{name}: LAMMPS stops {:?}…, max table E {:.3e}, exact E of its end states: max {:.3e}, {} of {} exactly 0; jamflow: {} of {} steps at E = 0 exactly",
        stops[0],
        e_table.iter().cloned().fold(0.0, f64::max),
        lmax,
        lzero,
        steps,
        recs.len(),
        steps
    );
    assert!(
        stops.iter().all(|s| s == "force tolerance"),
        "{name}: LAMMPS did not converge every step"
    );
    assert!(e_table.iter().all(|e| *e < 1e-12) && lmax < 1e-20);
    let evals: f64 = recs.iter().map(|r| r.evaluations as f64).sum::<f64>() / steps as f64;
    let levals = series(&ps["evaluations"]).iter().sum::<f64>() / steps as f64;
    eprintln!(
        "{name}: force evaluations per step: jamflow CG {evals:.0}, LAMMPS forcezero {levals:.0}"
    );
    // Moments within 3 combined standard errors.
    let check = |what: &str, a: &[f64], b: &[f64]| {
        let (ma, ea) = block_stats(a, 6);
        let (mb, eb) = block_stats(b, 6);
        let z = (ma - mb).abs() / (ea * ea + eb * eb).sqrt();
        eprintln!(
            "{name}: {what}: jamflow {ma:.5} ± {ea:.5}, LAMMPS {mb:.5} ± {eb:.5}, |Δ|/σ = {z:.2}"
        );
        assert!(
            z <= 3.0,
            "{name}: {what} differs by {z:.2} combined standard errors"
        );
    };
    check("<Δ_y²>", &jt.delta_y2, &lt.delta_y2);
    for (q, (_, key)) in NUS.iter().enumerate() {
        check(&format!("<|Δ|^(1+ν)>, ν = {key}"), &jt.pow[q], &lt.pow[q]);
        check(
            &format!("<|Δ_y|^(1+ν)>, ν = {key}"),
            &jt.pow_y[q],
            &lt.pow_y[q],
        );
    }
    // The LF sum is recorded and only bounded (factor 1.5), not tested at 3σ: below
    // jamming the zero-energy minimum is degenerate and the sum is dominated by the
    // ~30 pairs per step of S that open by ≳ γ₀σ, whose opening depends on the
    // minimiser's *path*. Measured from the same LAMMPS states at φ = 0.80: 2.66
    // (jamflow CG), 2.14 (CG without the Newton first step), 1.96 (FIRE), ≈ 2.06
    // (overdamped gradient flow), 1.65 (LAMMPS CG forcezero), while Δ_y² moves by
    // ≤ 3 %. Pair sets and formula are identical (recomputed to 1e-15); the end
    // criterion (margin, overshoot past E = 0) changes it by < 1e-6. Hence jamflow
    // 2.27–2.33 ± 0.10 (it moves with rounding-level changes of the CG path) vs
    // LAMMPS 1.74 ± 0.13 (3.3–3.6σ) at φ = 0.80; at φ = 0.836 the paths
    // agree within ≈ 4 %.
    let (mj, ej) = block_stats(&jt.lf, 6);
    let (ml, el) = block_stats(&lt.lf, 6);
    eprintln!(
        "{name}: LF sum: jamflow {mj:.5} ± {ej:.5}, LAMMPS {ml:.5} ± {el:.5}, ratio {:.3}",
        mj / ml
    );
    assert!(
        mj / ml < 1.5 && ml / mj < 1.5,
        "{name}: LF sums {mj} vs {ml}"
    );
    let (d, p) = ks_permutation(&jt.hist, &lt.hist);
    eprintln!(
        "{name}: P(Δ_y) two-sample KS D = {d:.4}, block-permutation p = {p:.4} (α = {ALPHA})"
    );
    assert!(
        p >= ALPHA,
        "{name}: P(Δ_y) differs (KS D = {d}, p = {p} < {ALPHA})"
    );
}

#[test]
fn golden_lammps_phi080() {
    compare("n1024_phi0.80_forcezero", "n1024_phi0.80_seed1.data");
}

#[test]
fn golden_lammps_phi0836() {
    compare("n1024_phi0.836_forcezero", "n1024_phi0.836_seed1.data");
}

#[test]
fn golden_lammps_quadratic_line_search_stalls() {
    // Recorded, not compared: LAMMPS's default line search ends most steps on
    // "linesearch alpha is zero" far from the minimum.
    for (name, min_stalls) in [
        ("n1024_phi0.80_quadratic", 150),
        ("n1024_phi0.836_quadratic", 150),
    ] {
        let g = golden(&format!("lammps_{name}.json"));
        let stops = g["per_step"]["stop"].as_array().unwrap();
        let stalls = stops
            .iter()
            .filter(|s| *s == "linesearch alpha is zero")
            .count();
        let e = series(&g["per_step"]["energy_exact"]);
        let mut sorted = e.clone();
        sorted.sort_by(f64::total_cmp);
        eprintln!(
            "{name}: {stalls} of {} steps end on 'linesearch alpha is zero'; median exact E {:.3e}",
            stops.len(),
            sorted[sorted.len() / 2]
        );
        assert!(stalls >= min_stalls);
    }
}

fn read_dump(path: &Path) -> Vec<Vec2> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().skip_while(|l| !l.starts_with("ITEM: ATOMS"));
    lines.next();
    let mut rows: Vec<(usize, Vec2)> = lines
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            (v[0] as usize, Vec2::new(v[1], v[2]))
        })
        .collect();
    rows.sort_by_key(|r| r.0);
    rows.into_iter().map(|r| r.1).collect()
}

#[test]
fn live_lammps_small_qs_run() {
    let Some(tools) = common::require_tools("live_lammps_small_qs_run") else {
        return;
    };
    let root = common::repo_root();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // A quenched N = 256 configuration at φ = 0.80.
    let mut sys = jamflow::System::bidisperse(256, 0.80, 9).unwrap();
    jamflow::quench::quench(&mut sys, &jamflow::minimize::Fire::default()).unwrap();
    let cfg = dir.join("start.data");
    jamflow::io::data::write_data(&cfg, &sys, "live qs").unwrap();
    let table = dir.join("harm.table");
    common::run_ok(
        Command::new(&tools.python)
            .arg(root.join("reference/qs/make_tables.py"))
            .arg(&table)
            .args(["--n", "131072", "--rlo-frac", "0.8"]),
    );
    let steps = 20u64;
    let gamma0 = 5e-5;
    let out: PathBuf = dir.join("d");
    let log = dir.join("log.lammps");
    common::run_ok(
        Command::new(&tools.lmp)
            .arg("-in")
            .arg(root.join("reference/qs/in.qs.lmp"))
            .args([
                "-var",
                "data",
                cfg.to_str().unwrap(),
                "-var",
                "table",
                table.to_str().unwrap(),
                "-var",
                "ntab",
                "131072",
                "-var",
                "gamma0",
                "5e-5",
                "-var",
                "nsteps",
                &steps.to_string(),
                "-var",
                "line",
                "forcezero",
                "-var",
                "etol",
                "0.0",
                "-var",
                "ftol",
                "1e-12",
                "-var",
                "maxiter",
                "100000",
                "-var",
                "maxeval",
                "1000000",
                "-var",
                "out",
                out.to_str().unwrap(),
                "-log",
                log.to_str().unwrap(),
                "-screen",
                "none",
            ]),
    );
    let text = std::fs::read_to_string(&log).unwrap();
    let stops: Vec<&str> = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("Stopping criterion = "))
        .collect();
    assert_eq!(stops.len(), steps as usize);
    assert!(stops.iter().all(|s| *s == "force tolerance"), "{stops:?}");
    // Exact energies of LAMMPS's end states (jamflow's pair sum on its positions),
    // and LAMMPS's Δ statistics.
    let mut l_dy2 = 0.0;
    let mut l_emax: f64 = 0.0;
    let mut probe = sys.clone();
    for s in 1..=steps {
        let a = read_dump(&dir.join(format!("d.pre.{s}")));
        let b = read_dump(&dir.join(format!("d.post.{s}")));
        l_dy2 += a
            .iter()
            .zip(&b)
            .map(|(p, q)| ((q.y - p.y) / gamma0).powi(2))
            .sum::<f64>()
            / a.len() as f64;
        probe.cell.set_strain(s as f64 * gamma0);
        probe.pos = b.clone();
        probe.wrap_all(0.0);
        l_emax = l_emax.max(evaluate(&probe, Pairs::AllImages, Harmonic::default(), false).energy);
    }
    l_dy2 /= steps as f64;
    let (jt, recs) = jamflow_run(&cfg, steps, 2);
    let j_dy2 = jt.delta_y2.iter().sum::<f64>() / steps as f64;
    let j_evals = recs.iter().map(|r| r.evaluations).sum::<u64>() as f64 / steps as f64;
    eprintln!(
        "live: LAMMPS exact end-state E max {l_emax:.3e}; jamflow {} of {steps} steps at E = 0; <Δ_y²> jamflow {j_dy2:.4} vs LAMMPS {l_dy2:.4}; jamflow {j_evals:.0} evaluations/step",
        recs.iter().filter(|r| r.energy == 0.0).count()
    );
    assert!(recs
        .iter()
        .all(|r| r.stop == Stop::ZeroEnergy && r.energy == 0.0));
    assert!(l_emax < 1e-20);
    assert!(
        (j_dy2 / l_dy2 - 1.0).abs() < 0.5,
        "<Δ_y²>: {j_dy2} vs {l_dy2}"
    );
}
