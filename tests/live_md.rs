//! Live MD/QS differential tests: rerun LAMMPS on decks exported by the current
//! `jamflow export-lammps` (needs `lmp`: `$JAMFLOW_LMP` or on `PATH`; without it
//! the tests print `SKIPPED: …`, or fail when `CI` is set).
//!
//! - `live_trajectory_case`: exports each trajectory case of golden/md/ (ν = 1,
//!   2/3, 4/3, LF and LF across gaps) afresh (the deck must equal the stored one, comments
//!   aside), runs LAMMPS (≈ 0.5 s each),
//!   requires the fresh dump and thermo to equal the stored ones to 1e−12 (tool
//!   drift; in practice bit for bit), and compares jamflow with the fresh output
//!   under the chaos bound of `tests/md_lammps.rs`.
//! - `live_flip_remap_kick`: the same for the flip/remap-v case: the LAMMPS kick is
//!   still there (a fixed LAMMPS shows up as drift).
//! - `live_qs_deck`: an exported QS deck runs; the energy after the affine step
//!   equals jamflow's exact energy within the table's interpolation bound (and lies
//!   above it, the interpolant of a convex function), and the minimisation lowers
//!   it. With Python + numpy available, `reference/qs/make_tables.py` (the
//!   hand-written QS deck's table) gives the same node values as the exporter.

mod common;
#[path = "common/md_ref.rs"]
mod md_ref;

use jamflow::export::table::TableSpec;
use jamflow::io::data::read_data;
use jamflow::potential::{evaluate, Harmonic, Pairs};
use md_ref::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn lmp_or_skip(test: &str) -> Option<PathBuf> {
    match common::find_lmp() {
        Ok(p) => Some(p),
        Err(e) => {
            common::missing_tools(test, &[e]);
            None
        }
    }
}

fn jamflow(args: &[&std::ffi::OsStr]) {
    common::run_ok(Command::new(env!("CARGO_BIN_EXE_jamflow")).args(args));
}

fn run_lmp(lmp: &Path, dir: &Path) -> String {
    run_deck(lmp, dir, &["-var", "out", "lammps"])
}

/// Runs `in.jamflow` in `dir` with the extra arguments `extra` (e.g. `-var`s)
/// and returns its log.
fn run_deck(lmp: &Path, dir: &Path, extra: &[&str]) -> String {
    common::run_ok(
        Command::new(lmp)
            .current_dir(dir)
            .args(["-in", "in.jamflow"])
            .args(extra)
            .args(["-log", "log.lammps", "-nocite", "-screen", "none"]),
    );
    std::fs::read_to_string(dir.join("log.lammps")).unwrap()
}

/// Deck lines that are commands (comments and blank lines dropped).
fn commands(deck: &str) -> Vec<&str> {
    deck.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect()
}

/// Exports a stored trajectory case with the current CLI and reruns LAMMPS;
/// returns the case with the fresh frames and thermo.
fn rerun_case(lmp: &Path, case: &str, tmp: &Path) -> (TrajCase, TrajCase) {
    let gdir = common::repo_root().join("golden/md").join(case);
    let stored = load_traj(&gdir);
    let prov: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(gdir.join("provenance.json")).unwrap())
            .unwrap();
    let inp = &prov["input"];
    let deck = tmp.join(case);
    let model = inp["model"].as_str().unwrap();
    let mut args: Vec<String> = vec![
        "export-lammps".into(),
        gdir.join("input.data").to_string_lossy().into_owned(),
        "md".into(),
        format!("--rate={:?}", inp["rate"].as_f64().unwrap()),
        "--zeta".into(),
        format!("{:?}", inp["zeta"].as_f64().unwrap()),
    ];
    match model {
        "lf" => args.push("--lf".into()),
        m if m.starts_with("lf-gap=") => args.extend([
            "--lf".into(),
            "--lf-gap".into(),
            m["lf-gap=".len()..].into(),
        ]),
        m => args.extend(["--nu".into(), m.trim_start_matches("nu=").into()]),
    }
    for (flag, key) in [
        ("--dt", "dt"),
        ("--steps", "steps"),
        ("--dump-every", "dump_every"),
        ("--thermo-every", "thermo_every"),
    ] {
        let v = &inp[key];
        args.extend([
            flag.into(),
            v.as_u64()
                .map_or_else(|| format!("{:?}", v.as_f64().unwrap()), |u| u.to_string()),
        ]);
    }
    args.extend([
        "--init-velocity".into(),
        "keep".into(),
        "-o".into(),
        deck.to_string_lossy().into_owned(),
    ]);
    let os: Vec<&std::ffi::OsStr> = args.iter().map(|s| s.as_ref()).collect();
    jamflow(&os);
    let fresh_deck = std::fs::read_to_string(deck.join("in.jamflow")).unwrap();
    let stored_deck = std::fs::read_to_string(gdir.join("in.jamflow")).unwrap();
    assert_eq!(
        commands(&fresh_deck),
        commands(&stored_deck),
        "{case}: the exporter's deck changed; regenerate golden/md (python3 reference/md/regen_md.py)"
    );
    let log = run_lmp(lmp, &deck);
    let (header, rows) = read_thermo(&log);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (cx, cy, cxy, ct) = (
        col("c_pv[1]"),
        col("c_pv[2]"),
        col("c_pv[4]"),
        col("c_pt[4]"),
    );
    let fresh = TrajCase {
        name: format!("{case} (live)"),
        start: stored.start.clone(),
        params: stored.params,
        thermo_every: stored.thermo_every,
        frames: read_frames(&deck.join("lammps.dump")),
        thermo: rows
            .iter()
            .map(|r| [r[0], r[cx], r[cy], r[cxy], r[ct]])
            .collect(),
    };
    (stored, fresh)
}

/// Tool drift: fresh LAMMPS output against the stored one.
fn drift(stored: &TrajCase, fresh: &TrajCase) -> f64 {
    assert_eq!(stored.frames.len(), fresh.frames.len(), "frame count");
    let mut worst = 0.0f64;
    for (a, b) in stored.frames.iter().zip(&fresh.frames) {
        assert_eq!(a.timestep, b.timestep);
        assert_eq!(a.id, b.id);
        for k in 0..a.pos.len() {
            let (va, vb) = (a.vel.as_ref().unwrap()[k], b.vel.as_ref().unwrap()[k]);
            worst = worst
                .max((a.pos[k] - b.pos[k]).norm() / a.side)
                .max((va - vb).norm() / va.norm().max(1e-300));
        }
        worst = worst.max((a.tilt - b.tilt).abs() / a.side);
    }
    for (a, b) in stored.thermo.iter().zip(&fresh.thermo) {
        for k in 1..5 {
            worst = worst.max((a[k] - b[k]).abs() / a[k].abs().max(1e-300));
        }
    }
    worst
}

#[test]
fn live_trajectory_case() {
    let Some(lmp) = lmp_or_skip("live_trajectory_case") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let mut fails = Vec::new();
    // Every dissipation model's deck mapping: ν = 1 (`fix addforce` with a linear
    // variable), ν = 2/3 and 4/3 (the `pow` variables), LF (granular damping),
    // LF across gaps (pair python + granular damping on enlarged radii).
    for case in [
        "traj_nu1",
        "traj_nu0.667",
        "traj_nu1.333",
        "traj_lf",
        "traj_lfgap",
    ] {
        let (stored, fresh) = rerun_case(&lmp, case, tmp.path());
        let d = drift(&stored, &fresh);
        println!("{case}: fresh LAMMPS vs stored: largest relative difference {d:.1e}");
        if !(d <= 1e-12) {
            fails.push(format!(
                "LAMMPS output drifted from golden/md/{case} by {d:.1e}"
            ));
        }
        let cmp = compare(&fresh, fresh.params);
        fails.extend(check_case(&fresh, &cmp, true));
    }
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}

#[test]
fn live_flip_remap_kick() {
    let Some(lmp) = lmp_or_skip("live_flip_remap_kick") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let (stored, fresh) = rerun_case(&lmp, "flip_remap_bug", tmp.path());
    let d = drift(&stored, &fresh);
    println!("flip_remap_bug: fresh LAMMPS vs stored: largest relative difference {d:.1e}");
    assert!(
        d <= 1e-12,
        "LAMMPS output drifted from golden/md/flip_remap_bug by {d:.1e} (a LAMMPS without the flip/remap-v kick would show here)"
    );
}

#[test]
fn live_qs_deck() {
    let Some(lmp) = lmp_or_skip("live_qs_deck") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("jammed.data");
    let (p, out) = (cfg.as_os_str(), tmp.path().join("qs"));
    jamflow(&[
        "init".as_ref(),
        "--n".as_ref(),
        "64".as_ref(),
        "--phi".as_ref(),
        "0.86".as_ref(),
        "--seed".as_ref(),
        "3".as_ref(),
        "-o".as_ref(),
        p,
    ]);
    jamflow(&[
        "export-lammps".as_ref(),
        p,
        "qs".as_ref(),
        "--steps".as_ref(),
        "2".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    let log = run_deck(&lmp, &out, &[]);
    let grab = |tag: &str| -> Vec<Vec<f64>> {
        log.lines()
            .filter(|l| l.starts_with(tag))
            .map(|l| {
                l.split_whitespace()
                    .skip(1)
                    .map(|x| x.parse().unwrap())
                    .collect()
            })
            .collect()
    };
    let (pre, post) = (grab("QSPRE "), grab("QSPOST "));
    assert_eq!((pre.len(), post.len()), (2, 2), "QS lines in\n{log}");
    // jamflow's exact energy after the first affine step.
    let (mut sys, _) = read_data(&cfg).unwrap();
    sys.shear_affinely(jamflow::qs::DEFAULT_GAMMA0);
    let ev = evaluate(&sys, Pairs::AllImages, Harmonic::default(), true);
    let spec = TableSpec::default();
    let mut bound = 0.0;
    for c in ev.contact_list.as_ref().unwrap() {
        let sigma = sys.radius[c.i as usize] + sys.radius[c.j as usize];
        bound += spec.energy_bound(sigma);
    }
    let rounding = 1e-13 * ev.energy + 64.0 * 1e-16;
    let de = pre[0][1] - ev.energy;
    println!(
        "QS step 1: LAMMPS table energy {:.17e}, jamflow exact {:.17e}, difference {de:.3e}, bound {bound:.3e} ({} contacts); after CG {:.6e} (fnorm {:.2e})",
        pre[0][1], ev.energy, ev.contacts, post[0][1], post[0][2]
    );
    assert!(
        de >= -rounding && de <= bound + rounding,
        "table energy outside [0, bound]"
    );
    for k in 0..2 {
        assert!(
            post[k][1] <= pre[k][1],
            "minimisation raised the energy at step {}",
            k + 1
        );
    }
    let lines = std::fs::read_to_string(out.join("qs.post.2")).unwrap();
    assert_eq!(lines.lines().count(), 9 + 64, "post dump of step 2");

    // Same table values as reference/qs/make_tables.py (needs numpy).
    let py = std::env::var("JAMFLOW_PYTHON")
        .ok()
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| common::repo_root().join(".venv/bin/python"));
    let hand = tmp.path().join("hand.table");
    let ok = Command::new(&py)
        .arg(common::repo_root().join("reference/qs/make_tables.py"))
        .arg(&hand)
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        common::missing_tools(
            "live_qs_deck (table comparison)",
            &[format!(
                "{} cannot run reference/qs/make_tables.py (numpy)",
                py.display()
            )],
        );
        return;
    }
    let values = |p: &Path| -> Vec<Vec<f64>> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| l.starts_with(char::is_numeric))
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect()
    };
    let (a, b) = (values(&hand), values(&out.join("harmonic.table")));
    assert_eq!(a.len(), b.len());
    assert!(
        a == b,
        "exported table values differ from reference/qs/make_tables.py"
    );
}

/// The exported QS deck through a tilt flip, read back by `jamflow analyze`:
/// 8 steps of γ0 = 0.15 from strain 0 take `xy` past `L/2` at step 4, where the
/// deck flips the tilt by `−L`; the analysis of the 8 post-minimisation dumps
/// must unfold that into 7 steps of γ0 (from the tilts) and strain 1.2.
#[test]
fn live_qs_deck_through_a_flip_and_analyze() {
    let Some(lmp) = lmp_or_skip("live_qs_deck_through_a_flip_and_analyze") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("jammed.data");
    let out = tmp.path().join("qs");
    let (c, o) = (cfg.to_str().unwrap(), out.to_str().unwrap());
    let run = |args: &[&str]| {
        let a: Vec<&std::ffi::OsStr> = args.iter().map(|x| x.as_ref()).collect();
        jamflow(&a);
    };
    run(&["init", "--n", "64", "--phi", "0.86", "--seed", "3", "-o", c]);
    run(&[
        "export-lammps",
        c,
        "qs",
        "--steps",
        "8",
        "--gamma0",
        "0.15",
        "-o",
        o,
    ]);
    run_deck(&lmp, &out, &[]);
    // The tilt of each post dump (line 6: xlo_bound xhi_bound xy).
    let posts: Vec<PathBuf> = (1..=8).map(|k| out.join(format!("qs.post.{k}"))).collect();
    let tilts: Vec<f64> = posts
        .iter()
        .map(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            let line = text.lines().nth(5).unwrap().to_string();
            line.split_whitespace().nth(2).unwrap().parse().unwrap()
        })
        .collect();
    let flips = tilts.windows(2).filter(|w| w[1] < w[0]).count();
    assert_eq!(
        flips, 1,
        "one flip expected in the post dumps' tilts {tilts:?}"
    );
    let an = tmp.path().join("an");
    let mut args = vec!["analyze"];
    let names: Vec<String> = posts.iter().map(|p| p.display().to_string()).collect();
    args.extend(names.iter().map(String::as_str));
    let data = out.join("config.data").display().to_string();
    args.extend(["--mode", "qs", "--data", &data, "-o", an.to_str().unwrap()]);
    run(&args);
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(an.join("summary.json")).unwrap()).unwrap();
    let num = |v: &serde_json::Value| v.as_f64().unwrap();
    let prov = &doc["analyze"];
    println!(
        "QS deck through a flip (tilts {tilts:?}): analyze gives {} steps, γ0 in [{}, {}], strain {}, √⟨Δ_y²⟩ = {}",
        doc["steps"], prov["gamma0_min"], prov["gamma0_max"], doc["strain"], doc["delta_y_rms"]["mean"]
    );
    assert_eq!(doc["steps"].as_u64(), Some(7));
    for g in [num(&prov["gamma0_min"]), num(&prov["gamma0_max"])] {
        assert!((g - 0.15).abs() < 1e-12, "γ0 {g}");
    }
    assert!((num(&doc["strain"]) - 1.2).abs() < 1e-12);
    let rms = num(&doc["delta_y_rms"]["mean"]);
    assert!(rms.is_finite() && rms > 0.0);
}
