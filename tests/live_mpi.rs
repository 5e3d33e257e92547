//! Live: one exported MD deck under MPI, analysed by `jamflow analyze`, against
//! `jamflow md` on the same data file (needs `lmp` — `$JAMFLOW_LMP` or on `PATH` —
//! and `mpirun` — `$JAMFLOW_MPIRUN` or on `PATH`, both from Debian's `lammps`
//! package; without them the test prints `SKIPPED: …`, or fails when `CI` is set).
//!
//! The run: `jamflow init` N = 256 at φ = 0.80, `export-lammps … md --rate 1e-3
//! --zeta 0.1 --nu 1 --steps 20000 --dump-every 50` (strain 1, 401 frames), run with
//! `mpirun --allow-run-as-root --oversubscribe -np 1` and `-np 2`; `jamflow analyze`
//! of both dumps (rate inferred from the tilt, radii from the data file, the first
//! 80 frames = strain 0.2 dropped); `jamflow md` with the same parameters
//! (`--transient 0.2 --sample-every 50`).
//!
//! Checks:
//! 1. Exact: the elastic stress `analyze` computes from positions and radii equals
//!    LAMMPS's own `compute pressure NULL virial` (thermo `c_pv[4]`), and the total
//!    (with the kinetic part from `c = v − γ̇(y − y_lo)x̂`) equals `compute pressure`
//!    with `temp/deform` (`c_pt[4]`), both averaged over the same steps, to 10⁻⁹
//!    relative; the inferred rate is 10⁻³ to 10⁻⁹.
//! 2. Statistical, for `⟨Δ_y²⟩` and `η` between -np 1, -np 2 and jamflow (three
//!    pairs): `|a − b| ≤ 3 √(err_a² + err_b²)` with the blocking errors of each
//!    summary. The three runs start from one state and stay close for long (the
//!    -np 1 and -np 2 positions differ by ≈ 5·10⁻² after the 20000 steps; jamflow
//!    follows LAMMPS's operation order), so they are positively correlated and
//!    this passes by a wide margin: it catches systematic errors (rate, box,
//!    transient, units), not underestimated error bars.
//! 3. Two-sample Kolmogorov–Smirnov test of the `P(Δ_y)` histograms, -np 1 vs -np 2
//!    (and -np 1 vs jamflow), at significance α = 0.01: `D = max |F₁ − F₂|` over
//!    the bin edges must be below `c(α) √((n₁ + n₂)/(n₁ n₂))`, `c(0.01) = 1.628`,
//!    with effective sample sizes `n = Var(Δ_y²)/err(⟨Δ_y²⟩)²` (the per-value
//!    variance from the histogram's moments, the error of the mean from blocking:
//!    the number of independent values the correlated data are worth), at most the
//!    number of values.

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const RATE: f64 = 1e-3;
const STEPS: u64 = 20_000;
const DUMP_EVERY: u64 = 50;
const TRANSIENT_FRAMES: u64 = 80;

fn mpirun() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("JAMFLOW_MPIRUN").filter(|p| !p.is_empty()) {
        return Ok(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join("mpirun"))
        .find(|p| p.is_file())
        .ok_or_else(|| "`mpirun` is not on PATH (Debian: openmpi-bin, pulled in by lammps) and JAMFLOW_MPIRUN is not set".into())
}

fn jamflow(args: &[&str]) -> String {
    let mut c = Command::new(env!("CARGO_BIN_EXE_jamflow"));
    c.args(args);
    let out = c.output().expect("run jamflow");
    assert!(
        out.status.success(),
        "jamflow {args:?} failed\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn est(v: &Value, key: &str) -> (f64, f64) {
    let e = &v[key];
    match e.as_f64() {
        Some(m) => (m, v[format!("{key}_err")].as_f64().unwrap()),
        None => (e["mean"].as_f64().unwrap(), e["err"].as_f64().unwrap()),
    }
}

/// `(bin centre, count)` rows and the total (outliers included) of a
/// `p_delta_y.csv`.
fn histogram(p: &Path) -> (Vec<(f64, u64)>, u64, u64) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut rows = Vec::new();
    let (mut under, mut total) = (0, 0);
    for line in text.lines().skip(1) {
        if let Some(rest) = line.strip_prefix("# underflow ") {
            let t: Vec<&str> = rest.split_whitespace().collect();
            under = t[0].parse().unwrap();
            total = t[4].parse().unwrap();
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        rows.push((f[2].parse().unwrap(), f[3].parse().unwrap()));
    }
    (rows, under, total)
}

/// `max |F₁ − F₂|` over the upper bin edges.
fn ks_distance(a: &(Vec<(f64, u64)>, u64, u64), b: &(Vec<(f64, u64)>, u64, u64)) -> f64 {
    let (mut ca, mut cb) = (a.1 as f64, b.1 as f64);
    let mut d: f64 = 0.0;
    for (ra, rb) in a.0.iter().zip(&b.0) {
        ca += ra.1 as f64;
        cb += rb.1 as f64;
        d = d.max((ca / a.2 as f64 - cb / b.2 as f64).abs());
    }
    d
}

/// Effective number of independent values: `Var(Δ_y²)/err²`, at most the total.
fn n_eff(h: &(Vec<(f64, u64)>, u64, u64), err: f64) -> f64 {
    let t = h.2 as f64;
    let m2: f64 = h.0.iter().map(|(x, c)| x * x * *c as f64).sum::<f64>() / t;
    let m4: f64 = h.0.iter().map(|(x, c)| x.powi(4) * *c as f64).sum::<f64>() / t;
    ((m4 - m2 * m2) / (err * err)).min(t)
}

/// Means of `−c_pv[4]` (virial σ_el) and `−c_pt[4]` (total σ, kinetic part with
/// the peculiar velocities of `compute temp/deform`) over the thermo rows at the
/// steps `from, from + every, …`, and their number.
fn lammps_sigma(log: &str, from: u64, every: u64) -> (f64, f64, usize) {
    let mut on = false;
    let (mut el, mut tot, mut n) = (0.0, 0.0, 0);
    for line in log.lines() {
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.first() == Some(&"Step") {
            assert_eq!(
                (t[5], t[6]),
                ("c_pv[4]", "c_pt[4]"),
                "thermo columns changed: {line}"
            );
            on = true;
            continue;
        }
        if on {
            if t.first() == Some(&"Loop") {
                break;
            }
            let Ok(step) = t[0].parse::<u64>() else {
                continue;
            };
            if step >= from && step % every == 0 {
                el -= t[5].parse::<f64>().unwrap();
                tot -= t[6].parse::<f64>().unwrap();
                n += 1;
            }
        }
    }
    (el / n as f64, tot / n as f64, n)
}

#[test]
fn mpi_lammps_and_jamflow_agree_statistically() {
    let test = "live_mpi::mpi_lammps_and_jamflow_agree_statistically";
    let (lmp, mpirun) = match (common::find_lmp(), mpirun()) {
        (Ok(l), Ok(m)) => (l, m),
        (l, m) => {
            let problems: Vec<String> = [l.err(), m.err()].into_iter().flatten().collect();
            common::missing_tools(test, &problems);
            return;
        }
    };
    let t0 = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let p = |name: &str| dir.join(name).to_string_lossy().into_owned();
    jamflow(&[
        "init",
        "--n",
        "256",
        "--phi",
        "0.80",
        "--seed",
        "7",
        "-o",
        &p("start.data"),
    ]);
    let deck = dir.join("deck");
    jamflow(&[
        "export-lammps",
        &p("start.data"),
        "md",
        "--rate",
        &RATE.to_string(),
        "--zeta",
        "0.1",
        "--nu",
        "1",
        "--steps",
        &STEPS.to_string(),
        "--dump-every",
        &DUMP_EVERY.to_string(),
        "-o",
        deck.to_str().unwrap(),
    ]);
    let data = deck.join("config.data");
    let mut timings = Vec::new();
    for np in [1, 2] {
        let t = Instant::now();
        common::run_ok(Command::new(&mpirun).current_dir(&deck).args([
            "--allow-run-as-root".as_ref(),
            "--oversubscribe".as_ref(),
            "-np".as_ref(),
            np.to_string().as_ref(),
            lmp.as_os_str(),
            "-in".as_ref(),
            "in.jamflow".as_ref(),
            "-var".as_ref(),
            "out".as_ref(),
            format!("np{np}").as_ref(),
            "-log".as_ref(),
            format!("log.np{np}").as_ref(),
            "-nocite".as_ref(),
            "-screen".as_ref(),
            "none".as_ref(),
        ]
            as [&std::ffi::OsStr; 15]));
        timings.push((format!("lammps -np {np}"), t.elapsed().as_secs_f64()));
        let t = Instant::now();
        jamflow(&[
            "analyze",
            deck.join(format!("np{np}.dump")).to_str().unwrap(),
            "--mode",
            "md",
            "--data",
            data.to_str().unwrap(),
            "--zeta",
            "0.1",
            "--nu",
            "1",
            "--transient-frames",
            &TRANSIENT_FRAMES.to_string(),
            "-o",
            &p(&format!("an{np}")),
        ]);
        timings.push((format!("analyze np{np}"), t.elapsed().as_secs_f64()));
    }
    let t = Instant::now();
    let strain = RATE * 0.05 * STEPS as f64;
    let transient = RATE * 0.05 * (TRANSIENT_FRAMES * DUMP_EVERY) as f64;
    jamflow(&[
        "md",
        data.to_str().unwrap(),
        "--rate",
        &RATE.to_string(),
        "--zeta",
        "0.1",
        "--nu",
        "1",
        "--strain",
        &strain.to_string(),
        "--transient",
        &transient.to_string(),
        "--sample-every",
        &DUMP_EVERY.to_string(),
        "-o",
        &p("jf"),
    ]);
    timings.push(("jamflow md".into(), t.elapsed().as_secs_f64()));

    let runs: Vec<(&str, Value, PathBuf)> = [("np1", "an1"), ("np2", "an2"), ("jamflow", "jf")]
        .into_iter()
        .map(|(name, d)| {
            (
                name,
                read_json(&dir.join(d).join("summary.json")),
                dir.join(d),
            )
        })
        .collect();
    let mut report = String::new();
    for (name, s, _) in &runs {
        let (d, de) = est(s, "delta_y2");
        let (e, ee) = est(s, "eta");
        report += &format!(
            "{name:>8}: <Δ_y²> = {d:.5} ± {de:.5}, eta = {e:.5} ± {ee:.5}, Z = {:.4}, samples {}\n",
            s["z"].as_f64().unwrap(),
            s["steady_samples"]
        );
    }

    // 1. Exact checks against LAMMPS's own numbers.
    for np in [1, 2] {
        let s = &runs[np - 1].1;
        let r = s["rate"].as_f64().unwrap();
        assert!((r - RATE).abs() < 1e-9 * RATE, "inferred rate {r}");
        let log = std::fs::read_to_string(deck.join(format!("log.np{np}"))).unwrap();
        let (lmp_el, lmp_total, rows) =
            lammps_sigma(&log, TRANSIENT_FRAMES * DUMP_EVERY, DUMP_EVERY);
        assert_eq!(rows as u64, STEPS / DUMP_EVERY - TRANSIENT_FRAMES + 1);
        let el = est(s, "shear_stress_el").0;
        let total = est(s, "shear_stress").0;
        let (d_el, d_total) = (
            ((el - lmp_el) / lmp_el).abs(),
            ((total - lmp_total) / lmp_total).abs(),
        );
        report += &format!(
            "np{np}: from the dump sigma_el = {el:.12e}, sigma = {total:.12e}; LAMMPS thermo {lmp_el:.12e}, {lmp_total:.12e} (rel {d_el:.1e}, {d_total:.1e})\n"
        );
        assert!(
            d_el <= 1e-9 && d_total <= 1e-9,
            "stress from the dump vs LAMMPS's pressure computes\n{report}"
        );
    }

    // 2. ⟨Δ_y²⟩ and η within 3 combined standard errors.
    let mut failures = Vec::new();
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        for key in ["delta_y2", "eta"] {
            let (a, ea) = est(&runs[i].1, key);
            let (b, eb) = est(&runs[j].1, key);
            let z = (a - b).abs() / (ea * ea + eb * eb).sqrt();
            report += &format!(
                "{key} {} vs {}: {z:.2} combined errors\n",
                runs[i].0, runs[j].0
            );
            if !(z <= 3.0) {
                failures.push(format!("{key}: {} vs {}: {z:.2} σ", runs[i].0, runs[j].0));
            }
        }
    }

    // 3. KS two-sample test of P(Δ_y), α = 0.01.
    let hists: Vec<_> = runs
        .iter()
        .map(|(_, _, d)| histogram(&d.join("p_delta_y.csv")))
        .collect();
    for (i, j) in [(0, 1), (0, 2)] {
        let d = ks_distance(&hists[i], &hists[j]);
        let ni = n_eff(&hists[i], est(&runs[i].1, "delta_y2").1);
        let nj = n_eff(&hists[j], est(&runs[j].1, "delta_y2").1);
        let crit = 1.628 * ((ni + nj) / (ni * nj)).sqrt();
        report += &format!(
            "KS {} vs {}: D = {d:.4}, n_eff = {ni:.0}, {nj:.0} (of {} values), D_crit(α=0.01) = {crit:.4}\n",
            runs[i].0, runs[j].0, hists[i].2
        );
        if !(d < crit) {
            failures.push(format!(
                "KS {} vs {}: D = {d} ≥ {crit}",
                runs[i].0, runs[j].0
            ));
        }
    }
    let total = t0.elapsed().as_secs_f64();
    for (what, s) in &timings {
        report += &format!("{what}: {s:.2} s\n");
    }
    report += &format!("total: {total:.2} s\n");
    eprintln!("{report}");
    assert!(failures.is_empty(), "{failures:?}\n{report}");
}
