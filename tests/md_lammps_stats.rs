//! Long sheared-MD runs against LAMMPS: ⟨σ⟩ (η), ⟨Δ_y²⟩ and the distribution
//! P(Δ_y), and the η(φ) curve (golden/md/eta/, made by
//! `reference/md/regen_md.py`; N = 256, ζ = 0.1, dt = 0.05, strain 8 of which the
//! first 1 is discarded, drag ν = 1 and LF at φ = 0.78…0.82 and γ̇ = 3·10⁻⁴, plus
//! γ̇ = 10⁻⁴ and 10⁻³ at φ = 0.82; and LF on its own small-rate plateau, where
//! γ̇ = 3·10⁻⁴ is not: γ̇ = 3·10⁻⁶ at φ = 0.78…0.82, strain 1 of which the first
//! 0.3 is discarded, plus 10⁻⁶ at φ = 0.82; and LF damping across gaps below
//! 0.1 with the protocol of the first group, whose γ̇ = 3·10⁻⁴ is on its
//! plateau — 27 runs).
//!
//! jamflow reruns a case from the same initial state (the quenched packing with
//! the streaming profile, as the exported deck) with the same steps, sampling
//! frames and histogram binning, and the two runs are compared as samples:
//! - means (η = ⟨σ⟩/γ̇, ⟨Δ_y²⟩): `|a − b| ≤ 3 √(e_a² + e_b²)` with
//!   Flyvbjerg–Petersen blocking errors of the same series on both sides (window
//!   means of −P_xy over `thermo_every` steps, per-frame means of Δ_y²), the
//!   plateau searched down to 8 blocks ([`COMPARE_MIN_BLOCKS`]; jamflow's
//!   observer stops at 16). Two-sided significance 0.27 % per comparison. Why 8:
//!   LF at γ̇ = 10⁻⁶, φ = 0.82 is intermittent (Z ≈ 0.03, stress in rare
//!   collision bursts) with correlations over a strain of ≈ 0.1, longer than the
//!   16-block level reaches (0.044). Measured 2026-12-16: 14 jamflow runs of that
//!   case (rounding-level realisations: skins 0.2–0.5, two code versions; their
//!   contacts checked against the all-images sum every 20 steps) gave η =
//!   (5.8 … 13.9)·10⁻⁵, spread 2.5·10⁻⁵ between runs, while each run's 16-block
//!   error was 0.5–1.9·10⁻⁵ and LAMMPS's 2.1·10⁻⁵; LAMMPS's blocking curve still
//!   rises at 16 blocks and levels at 8 (1.3, 1.8, 2.2, 3.0, 3.3·10⁻⁵ at 64, 32,
//!   16, 8, 4 blocks). With 16 blocks one realisation (jamflow 7.2·10⁻⁵ against
//!   LAMMPS 14.0·10⁻⁵, inside the spread) failed at 3.1 σ. For the other cases
//!   the 8-block error is within the noise of the 16-block one.
//! - P(Δ_y): two-sample Kolmogorov–Smirnov on the binned CDFs (bin width 0.01,
//!   far below the spread of Δ_y), with effective sample sizes `n_eff = p(1−p)/e²`
//!   from the blocking error `e` of the per-frame fraction of |Δ_y| below the
//!   LAMMPS median (p ≈ ½): the particles of a frame and consecutive frames are
//!   correlated, so the raw count (frames × N) would overstate the significance.
//!   Rejected at p < 0.01. This n_eff is conservative: the indicator carries the
//!   collective fluctuations of the velocity amplitude, which are slower than those
//!   of the shape of P(Δ_y); observed p-values are close to 1. The test's power
//!   is shown on LAMMPS data alone: it tells φ = 0.81 from 0.82 and 0.78 from 0.80
//!   (p ≈ 1e−10 and 1e−8).
//!
//! The runs start from the same state and the dynamics is chaotic: they track
//! each other, then decorrelate after a strain of 0.02–0.9 (LF fastest) (the first window whose
//! stresses differ by more than 1 % is printed); the comparisons therefore hold
//! between partly correlated samples, which makes them conservative.
//!
//! `golden_eta_curve_is_consistent` (stored data only) checks the LAMMPS side:
//! the stored summaries equal a recomputation from the stored series, η grows with
//! φ (at γ̇ = 3·10⁻⁴), and the plateaus: at φ = 0.82, ν = 1 and LF across
//! gaps, η(10⁻⁴) and η(3·10⁻⁴) agree within errors, and contact LF's η(10⁻⁶)
//! and η(3·10⁻⁶) too.
//! `jamflow_matches_lammps_subset` reruns three cases on every `cargo test`
//! (≈ 20 s); `jamflow_matches_lammps_all` reruns all 27 behind
//! `cargo test --test md_lammps_stats -- --ignored` (5 min on 2 cores of an AMD
//! EPYC machine in the test profile, 84 s with `--release`; CI runs it).

#[path = "common/md_ref.rs"]
mod md_ref;

use jamflow::dynamics::{set_streaming_velocities, Md, MdParams};
use jamflow::io::data::read_data;
use jamflow::observe::{HistogramSpec, ObserveConfig, Observer};
use md_ref::*;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

fn eta_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("golden/md/eta")
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .unwrap()
}

/// A stored long run.
struct EtaCase {
    name: String,
    dir: PathBuf,
    summary: serde_json::Value,
    data: PathBuf,
    model: String,
    phi: f64,
    rate: f64,
    zeta: f64,
    dt: f64,
    steps: u64,
    steady: u64,
    dump_every: u64,
    thermo_every: u64,
    transient: f64,
    spec: HistogramSpec,
    /// `(step, pxy_virial_mean, pxy_total_mean)` windows.
    windows: Vec<(u64, f64, f64)>,
    /// `(step, mean Δ_y², fraction |Δ_y| < median)`.
    frames: Vec<(u64, f64, f64)>,
    counts: Vec<u64>,
    under: u64,
    over: u64,
}

fn load(dir: &Path) -> EtaCase {
    let s = json(&dir.join("summary.json"));
    let prov = json(&dir.join("provenance.json"));
    let f = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("summary.{k}"));
    let csv = |name: &str| -> Vec<Vec<String>> {
        std::fs::read_to_string(dir.join(name))
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .skip(1)
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect()
    };
    let h = &s["histogram"];
    let spec = HistogramSpec {
        lo: h["lo"].as_f64().unwrap(),
        hi: h["hi"].as_f64().unwrap(),
        bins: h["bins"].as_u64().unwrap() as usize,
    };
    let mut counts = vec![0u64; spec.bins];
    for r in csv("hist.csv") {
        counts[r[0].parse::<usize>().unwrap()] = r[1].parse().unwrap();
    }
    let data_name = prov["sha256"]
        .as_object()
        .unwrap()
        .keys()
        .find(|k| k.ends_with(".data"))
        .unwrap()
        .clone();
    EtaCase {
        name: dir.file_name().unwrap().to_string_lossy().into_owned(),
        dir: dir.to_path_buf(),
        data: eta_root().join("inputs").join(data_name),
        model: s["model"].as_str().unwrap().to_string(),
        phi: f("phi"),
        rate: f("rate"),
        zeta: f("zeta"),
        dt: f("dt"),
        steps: f("steps") as u64,
        steady: f("steady_from_step") as u64,
        dump_every: f("dump_every") as u64,
        thermo_every: f("thermo_every") as u64,
        transient: f("transient"),
        spec,
        windows: csv("sigma.csv")
            .iter()
            .map(|r| {
                (
                    r[0].parse().unwrap(),
                    r[1].parse().unwrap(),
                    r[2].parse().unwrap(),
                )
            })
            .collect(),
        frames: csv("frames.csv")
            .iter()
            .map(|r| {
                (
                    r[0].parse().unwrap(),
                    r[1].parse().unwrap(),
                    r[2].parse().unwrap(),
                )
            })
            .collect(),
        counts,
        under: h["under"].as_u64().unwrap(),
        over: h["over"].as_u64().unwrap(),
        summary: s,
    }
}

fn all_cases() -> Vec<EtaCase> {
    let mut v: Vec<EtaCase> = std::fs::read_dir(eta_root())
        .expect("golden/md/eta exists (python3 reference/md/regen_md.py)")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("summary.json").exists())
        .map(|e| load(&e.path()))
        .collect();
    v.sort_by(|a, b| a.name.cmp(&b.name));
    v
}

/// LAMMPS's steady-state estimates from the stored series: (η, err), (⟨Δ_y²⟩, err),
/// (indicator p, err).
fn lammps_estimates(c: &EtaCase) -> [(f64, f64); 3] {
    let sig: Vec<f64> = c
        .windows
        .iter()
        .filter(|w| w.0 + 1 >= c.steady + c.thermo_every)
        .map(|w| -w.2)
        .collect();
    let (m, e) = block_mean(&sig);
    let d2: Vec<f64> = c.frames.iter().map(|f| f.1).collect();
    let ind: Vec<f64> = c.frames.iter().map(|f| f.2).collect();
    [(m / c.rate, e / c.rate), block_mean(&d2), block_mean(&ind)]
}

/// Binned CDF at the bin edges (outliers included in the total).
fn cdf(counts: &[u64], under: u64, over: u64) -> Vec<f64> {
    let total = (counts.iter().sum::<u64>() + under + over) as f64;
    let mut acc = under as f64;
    let mut out = Vec::with_capacity(counts.len() + 1);
    out.push(acc / total);
    for &c in counts {
        acc += c as f64;
        out.push(acc / total);
    }
    out
}

/// Fewest blocks at which the mean comparisons look for the blocking plateau
/// (module doc: the intermittent LF runs near jamming need it).
const COMPARE_MIN_BLOCKS: u64 = 8;

/// (η, err) and (⟨Δ_y²⟩, err) of a run from its steady windows of `σ` (the
/// windows ending after the steady start) and its per-frame `⟨Δ_y²⟩`, blocking
/// plateau searched down to [`COMPARE_MIN_BLOCKS`]: the same rule for both codes.
fn compare_estimates(c: &EtaCase, sigma: &[(u64, f64)], d2: &[f64]) -> [(f64, f64); 2] {
    let sig: Vec<f64> = sigma
        .iter()
        .filter(|w| w.0 + 1 >= c.steady + c.thermo_every)
        .map(|w| w.1)
        .collect();
    let (m, e) = block_mean_to(&sig, COMPARE_MIN_BLOCKS);
    [
        (m / c.rate, e / c.rate),
        block_mean_to(d2, COMPARE_MIN_BLOCKS),
    ]
}

/// [`compare_estimates`] of the stored LAMMPS run.
fn lammps_compare_estimates(c: &EtaCase) -> [(f64, f64); 2] {
    let sig: Vec<(u64, f64)> = c.windows.iter().map(|w| (w.0, -w.2)).collect();
    let d2: Vec<f64> = c.frames.iter().map(|f| f.1).collect();
    compare_estimates(c, &sig, &d2)
}

/// What jamflow's rerun gives.
struct JamflowRun {
    /// The observer's η and ⟨Δ_y²⟩ (16-block errors), printed beside the compared ones.
    eta: (f64, f64),
    delta_y2: (f64, f64),
    /// Per-frame mean `Δ_y²` of the steady frames (the LAMMPS frames' definition).
    frames_d2: Vec<f64>,
    indicator: (f64, f64),
    counts: Vec<u64>,
    under: u64,
    over: u64,
    /// jamflow's window means of −P_xy (total), same windows as LAMMPS's.
    windows: Vec<(u64, f64)>,
    seconds: f64,
}

fn run_case(c: &EtaCase) -> JamflowRun {
    let t0 = std::time::Instant::now();
    let (mut sys, _) = read_data(&c.data).unwrap();
    set_streaming_velocities(&mut sys, c.rate, None);
    let params = MdParams::new(c.dt, c.rate, dissipation(&c.model, c.zeta));
    let mut md = Md::new(sys, params).unwrap();
    let mut obs = Observer::new(
        ObserveConfig {
            transient_strain: c.transient,
            every: c.dump_every,
            histogram: c.spec,
        },
        md.strain(),
    )
    .unwrap();
    let median = c.summary["median_abs_delta_y"].as_f64().unwrap();
    let mut ind = Vec::new();
    let mut frames_d2 = Vec::new();
    let mut windows = Vec::new();
    let mut acc = 0.0;
    let n = md.system().len() as f64;
    for _ in 0..c.steps {
        md.step().unwrap();
        obs.observe(&md);
        let s = md.sample();
        acc += s.sigma();
        if s.step.is_multiple_of(c.thermo_every) {
            windows.push((s.step, acc / c.thermo_every as f64));
            acc = 0.0;
        }
        if s.step >= c.steady && s.step.is_multiple_of(c.dump_every) {
            let below = md
                .peculiar_velocities()
                .filter(|v| (v.y / c.rate).abs() < median)
                .count();
            ind.push(below as f64 / n);
            let d2: f64 = md
                .peculiar_velocities()
                .map(|v| (v.y / c.rate).powi(2))
                .sum();
            frames_d2.push(d2 / n);
        }
    }
    assert!(obs.steady());
    let sum = obs.summary(&md);
    let h = obs.histogram();
    JamflowRun {
        eta: (sum.eta, sum.eta_err),
        delta_y2: (sum.delta_y2.mean, sum.delta_y2.err),
        frames_d2,
        indicator: block_mean(&ind),
        counts: h.counts.clone(),
        under: h.under,
        over: h.over,
        windows,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

/// Compares one case; returns failures.
fn compare_case(c: &EtaCase, j: &JamflowRun) -> Vec<String> {
    let mut fails = Vec::new();
    let [_, _, ind_l] = lammps_estimates(c);
    let [eta_l, d2_l] = lammps_compare_estimates(c);
    let [eta_j, d2_j] = compare_estimates(c, &j.windows, &j.frames_d2);
    let z = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() / (a.1 * a.1 + b.1 * b.1).sqrt();
    let ze = z(eta_l, eta_j);
    let zd = z(d2_l, d2_j);
    let d = cdf(&c.counts, c.under, c.over)
        .iter()
        .zip(cdf(&j.counts, j.under, j.over))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let neff = |p: (f64, f64)| p.0 * (1.0 - p.0) / (p.1 * p.1);
    let (nl, nj) = (neff(ind_l), neff(j.indicator));
    let pks = ks_pvalue(d, nl, nj);
    let raw = c.counts.iter().sum::<u64>() as f64;
    // First window where the two runs' stresses differ by more than 1 % of ⟨σ⟩.
    let decor = c
        .windows
        .iter()
        .zip(&j.windows)
        .find(|(a, b)| (-a.2 - b.1).abs() > 0.01 * eta_l.0 * c.rate)
        .map(|(a, _)| a.0 as f64 * c.rate * c.dt);
    println!(
        "{}: η LAMMPS {:.4e} ± {:.2e}, jamflow {:.4e} ± {:.2e} (z = {ze:.2}; jamflow's observer: ± {:.2e}); ⟨Δ_y²⟩ {:.4} ± {:.4} vs {:.4} ± {:.4} (z = {zd:.2}; observer {:.4} ± {:.4}); KS D = {d:.4}, n_eff {nl:.0} / {nj:.0} (of {raw:.0} samples), p = {pks:.3}; runs decorrelate (1 % in σ) at strain {}; jamflow {:.1} s",
        c.name,
        eta_l.0,
        eta_l.1,
        eta_j.0,
        eta_j.1,
        j.eta.1,
        d2_l.0,
        d2_l.1,
        d2_j.0,
        d2_j.1,
        j.delta_y2.0,
        j.delta_y2.1,
        decor.map_or("never".into(), |s| format!("{s:.2}")),
        j.seconds
    );
    if !(ze <= 3.0) {
        fails.push(format!("{}: η differs by {ze:.2} σ", c.name));
    }
    if !(zd <= 3.0) {
        fails.push(format!("{}: ⟨Δ_y²⟩ differs by {zd:.2} σ", c.name));
    }
    if !(pks >= 0.01) {
        fails.push(format!(
            "{}: KS rejects equal P(Δ_y): D = {d:.4}, p = {pks:.2e}",
            c.name
        ));
    }
    let outl = (j.under + j.over) as f64 / raw;
    if !(outl < 1e-3) {
        fails.push(format!(
            "{}: {outl:.1e} of jamflow's Δ_y outside the histogram",
            c.name
        ));
    }
    fails
}

#[test]
fn golden_eta_curve_is_consistent() {
    let cases = all_cases();
    assert_eq!(cases.len(), 27, "27 long runs in golden/md/eta");
    let mut fails = Vec::new();
    for c in &cases {
        let [eta, d2, _] = lammps_estimates(c);
        let s = &c.summary;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
        if !(close(eta.0, s["eta"].as_f64().unwrap())
            && close(eta.1, s["eta_err"].as_f64().unwrap())
            && close(d2.0, s["delta_y2"].as_f64().unwrap()))
        {
            fails.push(format!(
                "{}: summary.json disagrees with the stored series",
                c.name
            ));
        }
        let total = c.counts.iter().sum::<u64>() + c.under + c.over;
        assert_eq!(
            total,
            c.frames.len() as u64 * 256,
            "{}: histogram total",
            c.name
        );
        assert!(c.dir.join("in.jamflow").exists());
    }
    let curve = |model: &str, rate: f64| -> Vec<(f64, f64, f64)> {
        cases
            .iter()
            .filter(|c| c.model == model && c.rate == rate)
            .map(|c| {
                let [e, ..] = lammps_estimates(c);
                (c.phi, e.0, e.1)
            })
            .collect()
    };
    // LAMMPS's η at φ = 0.82 and one rate.
    let at = |model: &str, rate: f64| {
        let c = cases
            .iter()
            .find(|c| c.model == model && c.rate == rate && c.phi == 0.82)
            .unwrap_or_else(|| panic!("{model} at φ = 0.82, γ̇ = {rate:e}"));
        let [e, ..] = lammps_estimates(c);
        e
    };
    // |a − b| in combined standard errors.
    let z = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() / (a.1 * a.1 + b.1 * b.1).sqrt();
    let show = |pts: &[(f64, f64, f64)]| {
        pts.iter()
            .map(|p| format!("φ {:.2}: {:.4e} ± {:.1e}", p.0, p.1, p.2))
            .collect::<Vec<_>>()
            .join(", ")
    };
    for (model, label) in [
        ("nu=1", "drag ν = 1"),
        ("lf", "LF"),
        ("lf-gap=0.1", "LF across gaps < 0.1"),
    ] {
        let pts = curve(model, 3e-4);
        println!("LAMMPS η(φ), {label}, γ̇ = 3e-4: {}", show(&pts));
        assert!(pts.len() >= 4);
        for w in pts.windows(2) {
            if !(w[1].1 > w[0].1) {
                fails.push(format!(
                    "{label}: η not increasing from φ = {} to {}",
                    w[0].0, w[1].0
                ));
            }
        }
        let (lo, mid, hi) = (at(model, 1e-4), at(model, 3e-4), at(model, 1e-3));
        let zp = z(lo, mid);
        println!(
            "LAMMPS plateau check, {label}, φ = 0.82: η(1e-4) = {:.5} ± {:.5}, η(3e-4) = {:.5} ± {:.5}, η(1e-3) = {:.5} ± {:.5}; |η(1e-4) − η(3e-4)| = {zp:.2} σ",
            lo.0, lo.1, mid.0, mid.1, hi.0, hi.1
        );
        // Contact LF is inertial at these rates (σ ∝ γ̇²); the others are Newtonian.
        if model != "lf" && !(zp <= 3.0) {
            fails.push(format!(
                "{label} at φ = 0.82: γ̇ = 3e-4 is off the plateau ({zp:.2} σ from γ̇ = 1e-4)"
            ));
        }
    }
    // LF on its own small-rate plateau: the η(φ) curve at γ̇ = 3e-6 and the check
    // that 1e-6 gives the same η at the highest φ.
    let lf = curve("lf", 3e-6);
    println!("LAMMPS η(φ), LF, γ̇ = 3e-6: {}", show(&lf));
    assert!(lf.len() >= 4, "LF plateau curve: {} φ", lf.len());
    for w in lf.windows(2) {
        if !(w[1].1 > w[0].1) {
            fails.push(format!(
                "LF at 3e-6: η not increasing from φ = {} to {}",
                w[0].0, w[1].0
            ));
        }
    }
    let (lo, mid) = (at("lf", 1e-6), at("lf", 3e-6));
    let zp = z(lo, mid);
    println!(
        "LAMMPS plateau check, LF, φ = 0.82: η(1e-6) = {:.3e} ± {:.1e}, η(3e-6) = {:.3e} ± {:.1e}; {zp:.2} σ",
        lo.0, lo.1, mid.0, mid.1
    );
    if !(zp <= 3.0) {
        fails.push(format!(
            "LF at φ = 0.82: γ̇ = 3e-6 is off the plateau ({zp:.2} σ from γ̇ = 1e-6)"
        ));
    }
    // Power of the KS test as used here: the LAMMPS distributions of neighbouring
    // packing fractions (ν = 1, γ̇ = 3e-4) must be told apart.
    for (a, b) in [(0.81, 0.82), (0.78, 0.80)] {
        let get = |phi: f64| {
            cases
                .iter()
                .find(|c| c.model == "nu=1" && c.rate == 3e-4 && c.phi == phi)
                .unwrap()
        };
        let (ca, cb) = (get(a), get(b));
        let d = cdf(&ca.counts, ca.under, ca.over)
            .iter()
            .zip(cdf(&cb.counts, cb.under, cb.over))
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let neff = |c: &EtaCase| {
            let [.., p] = lammps_estimates(c);
            p.0 * (1.0 - p.0) / (p.1 * p.1)
        };
        let p = ks_pvalue(d, neff(ca), neff(cb));
        println!("KS power: LAMMPS P(Δ_y) at φ = {a} vs {b} (ν = 1): D = {d:.4}, p = {p:.2e}");
        if !(p < 0.01) {
            fails.push(format!(
                "KS cannot tell φ = {a} from {b} (p = {p:.2e}): the test has no power"
            ));
        }
    }
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}

fn check(cases: Vec<EtaCase>) {
    let results: Vec<(EtaCase, JamflowRun)> = cases
        .into_par_iter()
        .map(|c| {
            let j = run_case(&c);
            (c, j)
        })
        .collect();
    let mut fails = Vec::new();
    for (c, j) in &results {
        fails.extend(compare_case(c, j));
    }
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}

/// Three cases on every run: the highest φ with drag ν = 1 and with LF across
/// gaps, and the lowest with contact LF.
#[test]
fn jamflow_matches_lammps_subset() {
    let cases: Vec<EtaCase> = all_cases()
        .into_iter()
        .filter(|c| {
            c.rate == 3e-4
                && (((c.model == "nu=1" || c.model == "lf-gap=0.1") && c.phi == 0.82)
                    || (c.model == "lf" && c.phi == 0.78))
        })
        .collect();
    assert_eq!(cases.len(), 3);
    check(cases);
}

/// All 27 cases: ignored by a plain `cargo test` (reported as ignored, not as
/// passed); `.ci/run` runs it with `cargo test --test md_lammps_stats -- --ignored`.
#[test]
#[ignore = "expensive: reruns 27 long MD runs (minutes); run with -- --ignored (CI does)"]
fn jamflow_matches_lammps_all() {
    check(all_cases());
}
