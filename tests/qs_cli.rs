//! `jamflow qs` end to end: outputs, summary keys, and checkpoint/resume bit for bit
//! ("2n steps" == "n steps, resume, n more" in every output but `timing.json`),
//! also with a `--transient` (checkpoints inside it; `tests/interrupt.rs` resumes
//! inside one); the transient's steps stay in `steps.csv` and the summary's
//! averages are those of the later rows; a `--transient` that would leave no
//! step, or is negative, or differs on `--resume`, is refused. `steps.csv` is
//! streamed: a resume cuts back rows (and a torn row) past its checkpoint and ends
//! byte-identical to an uninterrupted run, and refuses a table that lacks a row up
//! to the checkpoint, naming the file, line and step, leaving the run as it was.
//! An `--lf-gap` the box cannot hold is refused before anything is written.

use jamflow::io::data::write_data;
use jamflow::minimize::Fire;
use jamflow::quench::quench;
use jamflow::system::System;
use std::path::Path;
use std::process::Command;

fn config(dir: &Path, n: usize, phi: f64, seed: u64) -> std::path::PathBuf {
    let mut s = System::bidisperse(n, phi, seed).unwrap();
    quench(&mut s, &Fire::default()).unwrap();
    let p = dir.join(format!("n{n}_phi{phi}.data"));
    write_data(&p, &s, "qs_cli test").unwrap();
    p
}

fn qs(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .arg("qs")
        .args(args)
        .output()
        .expect("run jamflow");
    out
}

const OUTPUTS: [&str; 5] = [
    "steps.csv",
    "p_delta_y.csv",
    "summary.json",
    "final.data",
    "checkpoint.bin",
];

#[test]
fn resume_is_bitwise_and_summary_has_the_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), 64, 0.82, 3);
    let cfg = cfg.to_str().unwrap();
    // CG with a transient of 10 steps (checkpoints at steps 5 and 10 inside it,
    // the resume two steps after it), FIRE without.
    for (minimizer, transient) in [("cg", "0.005"), ("fire", "0")] {
        let a = tmp.path().join(format!("a_{minimizer}"));
        let b = tmp.path().join(format!("b_{minimizer}"));
        let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
        let common = [
            "--minimizer",
            minimizer,
            "--zeta",
            "0.1",
            "--gamma0",
            "5e-4",
            "--transient",
            transient,
        ];
        let o = qs(&[&[cfg, "--steps", "24", "-o", a][..], &common].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let o = qs(&[
            &[cfg, "--steps", "12", "--checkpoint-every", "5", "-o", b][..],
            &common,
        ]
        .concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let o = qs(&[&[cfg, "--steps", "24", "--resume", "-o", b][..], &common].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for f in OUTPUTS {
            let (x, y) = (
                std::fs::read(Path::new(a).join(f)).unwrap(),
                std::fs::read(Path::new(b).join(f)).unwrap(),
            );
            assert!(
                x == y,
                "{minimizer}: {f} differs between a straight and a resumed run"
            );
        }
        let csv = std::fs::read_to_string(Path::new(a).join("steps.csv")).unwrap();
        assert_eq!(csv.lines().count(), 25);
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(Path::new(a).join("summary.json")).unwrap())
                .unwrap();
        for nu in ["0.6667", "1", "1.3333"] {
            let e = &s["eta_qs"][nu];
            assert!(
                e["mean"].as_f64().unwrap() > 0.0 && e["err"].as_f64().unwrap() >= 0.0,
                "{s}"
            );
        }
        for k in ["eta_qs_lf", "delta_y_rms"] {
            assert!(s[k]["mean"].as_f64().unwrap() > 0.0, "{k}: {s}");
        }
        assert_eq!(s["unconverged_steps"].as_u64(), Some(0), "{s}");
        assert_eq!(s["steps"].as_u64(), Some(24));
        let skip = if minimizer == "cg" { 10 } else { 0 };
        assert_eq!(s["transient"].as_f64(), Some(transient.parse().unwrap()));
        assert_eq!(s["transient_steps"].as_u64(), Some(skip));
        assert_eq!(s["steps_observed"].as_u64(), Some(24 - skip));
        // The averages are those of the steps.csv rows after the transient.
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
        let rows: Vec<Vec<f64>> = csv
            .lines()
            .skip(1 + skip as usize)
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .map(|(k, x)| {
                        if k == col("stop") {
                            0.0
                        } else {
                            x.parse().unwrap()
                        }
                    })
                    .collect()
            })
            .collect();
        assert_eq!(rows.len() as u64, 24 - skip);
        assert_eq!(rows[0][col("step")], (skip + 1) as f64);
        let mean = |name: &str| {
            let c = col(name);
            rows.iter().map(|r| r[c]).sum::<f64>() / rows.len() as f64
        };
        let area = s["area"].as_f64().unwrap();
        for (key, value) in [
            ("delta2", mean("delta2")),
            ("delta_y2", mean("delta_y2")),
            ("z_affine", mean("z_affine")),
            ("eta_qs_lf", 0.1 / area * mean("lf_sum")),
            ("eta_qs_lf_contacts", 0.1 / area * mean("lf_contact_sum")),
            ("lf_pairs_per_step", mean("lf_pairs")),
        ] {
            let got = s[key]["mean"].as_f64().unwrap();
            assert!(
                (got - value).abs() <= 1e-12 * value.abs(),
                "{minimizer}: {key} = {got}, the later rows give {value}"
            );
        }
        // The contact pairs are a subset of the gap set, and there are some:
        // the affine move creates overlaps even below jamming.
        assert!(rows
            .iter()
            .all(|r| r[col("lf_contact_pairs")] <= r[col("lf_pairs")]));
        assert!(mean("lf_contact_pairs") > 0.0 && mean("lf_contact_sum") > 0.0);
        let curve = s["eta_qs_blocking"]["1"].as_array().unwrap();
        assert_eq!(curve[0]["block"].as_u64(), Some(1));
        assert_eq!(curve[0]["blocks"].as_u64(), Some(24 - skip));
        assert!(s["force_evaluations"].as_u64().unwrap() >= 24);
        assert!(
            s["stop_reasons"]["zero_energy"].as_u64().unwrap() > 0,
            "{s}"
        );
        // η_QS(1) = ζ (N/A) ⟨|Δ|²⟩ exactly.
        let (n, area) = (s["n"].as_f64().unwrap(), s["area"].as_f64().unwrap());
        let eta1 = s["eta_qs"]["1"]["mean"].as_f64().unwrap();
        let d2 = s["delta2"]["mean"].as_f64().unwrap();
        assert!((eta1 - 0.1 * n / area * d2).abs() <= 1e-12 * eta1);
        // P(Δ_y) is normalised.
        let h = std::fs::read_to_string(Path::new(a).join("p_delta_y.csv")).unwrap();
        let (mut norm, mut w) = (0.0, 0.0);
        for line in h.lines().skip(1).filter(|l| !l.starts_with('#')) {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            w = v[1] - v[0];
            norm += v[4] * w; // columns: lo, hi, centre, count, density
        }
        assert!(w > 0.0 && (norm - 1.0).abs() < 1e-9, "∫P = {norm}");
    }
}

/// `-o dir` plus `args` succeeds.
fn qs_ok(dir: &Path, args: &[&str]) {
    let o = qs(&[args, &["-o", dir.to_str().unwrap()]].concat());
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_steps_table_ahead_of_its_checkpoint_is_cut_back_and_ends_as_an_uninterrupted_run() {
    // The state a kill between the rows' sync and the checkpoint's rename
    // leaves (or any kill after later rows were flushed): rows, a torn last row
    // and frames past the checkpoint.
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), 32, 0.82, 7);
    let cfg = cfg.to_str().unwrap();
    let (full, cut) = (tmp.path().join("full"), tmp.path().join("cut"));
    let run = |steps: &'static str, extra: &[&'static str]| -> Vec<&str> {
        [&[cfg, "--steps", steps, "--dump-every", "4"][..], extra].concat()
    };
    qs_ok(&full, &run("30", &[]));
    // A finished run of 12 steps: its checkpoint is at step 12.
    qs_ok(&cut, &run("12", &["--checkpoint-every", "5"]));
    let ckpt12 = std::fs::read(cut.join("checkpoint.bin")).unwrap();
    // The same run continued to the end, then put back at step 12.
    qs_ok(&cut, &run("30", &["--resume"]));
    std::fs::write(cut.join("checkpoint.bin"), &ckpt12).unwrap();
    std::fs::remove_file(cut.join("summary.json")).unwrap();
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(cut.join("steps.csv"))
        .unwrap();
    std::io::Write::write_all(&mut f, b"31,0.00155,1.2e-").unwrap();
    drop(f);
    let steps = std::fs::read_to_string(cut.join("steps.csv")).unwrap();
    assert!(
        steps.contains("\n30,"),
        "rows past the checkpoint are on disk"
    );
    qs_ok(&cut, &run("30", &["--resume"]));
    for f in OUTPUTS.iter().chain(&["traj.dump"]) {
        assert!(
            std::fs::read(full.join(f)).unwrap() == std::fs::read(cut.join(f)).unwrap(),
            "{f} differs from the uninterrupted run's"
        );
    }
}

#[test]
fn a_steps_table_behind_its_checkpoint_is_refused_naming_the_missing_row() {
    // A checkpoint at step 20 with the rows up to step 12 only: resuming would
    // leave a silent gap 12 → 21 in steps.csv.
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), 32, 0.82, 7);
    let cfg = cfg.to_str().unwrap();
    let out = tmp.path().join("run");
    qs_ok(&out, &[cfg, "--steps", "12"]);
    let rows12 = std::fs::read_to_string(out.join("steps.csv")).unwrap();
    qs_ok(&out, &[cfg, "--steps", "20", "--resume"]);
    std::fs::write(out.join("steps.csv"), &rows12).unwrap();
    let before: Vec<Vec<u8>> = ["checkpoint.bin", "summary.json"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    let refused = |needles: &[&str]| {
        let o = qs(&[
            cfg,
            "--steps",
            "30",
            "--resume",
            "-o",
            out.to_str().unwrap(),
        ]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "resumed: {e}");
        assert_ne!(o.status.code(), Some(101), "panicked: {e}");
        for n in needles {
            assert!(e.contains(n), "stderr lacks `{n}`: {e}");
        }
    };
    refused(&[
        "steps.csv:14",
        "row 13",
        "ends inside or before the row of step 13",
        "cannot resume",
        "step 20",
    ]);
    // A gap inside the table is named the same way.
    let gap: String = rows12
        .lines()
        .filter(|l| !l.starts_with("5,"))
        .map(|l| l.to_string() + "\n")
        .collect();
    std::fs::write(out.join("steps.csv"), gap).unwrap();
    refused(&["steps.csv:6", "expected the row of step 5, found `6,"]);
    // A refused resume leaves the run as it was, finished at step 20.
    for (f, b) in ["checkpoint.bin", "summary.json"].iter().zip(&before) {
        assert!(&std::fs::read(out.join(f)).unwrap() == b, "{f} changed");
    }
}

#[test]
fn resume_refuses_other_parameters_or_configuration() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), 32, 0.80, 4);
    let other = config(tmp.path(), 32, 0.81, 5);
    let (cfg, other) = (cfg.to_str().unwrap(), other.to_str().unwrap());
    let d = tmp.path().join("run");
    let d = d.to_str().unwrap();
    assert!(qs(&[cfg, "--steps", "3", "-o", d]).status.success());
    let o = qs(&[cfg, "--steps", "6", "--resume", "--gamma0", "1e-4", "-o", d]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("other parameters")
            && e.contains("params.gamma0: checkpoint 0.00005, command line 0.0001"),
        "{e}"
    );
    let o = qs(&[
        cfg,
        "--steps",
        "6",
        "--resume",
        "--transient",
        "1e-4",
        "-o",
        d,
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("other parameters")
            && e.contains("transient: checkpoint 0.0, command line 0.0001"),
        "{e}"
    );
    let o = qs(&[other, "--steps", "6", "--resume", "-o", d]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("another configuration"));
    // A transient that leaves no step to average, or a negative one: refused
    // before anything is written.
    for (t, needle) in [
        ("1.5e-4", "covers 3 steps"),
        ("-0.1", "must be finite and ≥ 0"),
        ("nan", "must be finite and ≥ 0"),
    ] {
        let fresh = tmp.path().join("t");
        let o = qs(&[
            cfg,
            "--steps",
            "3",
            "--transient",
            t,
            "-o",
            fresh.to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(needle), "--transient {t}: {e}");
        assert!(!fresh.exists(), "nothing written for --transient {t}");
    }
    let o = qs(&[cfg, "--steps", "3", "--gamma0", "0", "-o", d]);
    assert!(!o.status.success());
    let fresh = tmp.path().join("zero");
    let o = qs(&[cfg, "--steps", "0", "-o", fresh.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--steps must be ≥ 1"));
    assert!(!fresh.exists(), "nothing written for --steps 0");
    std::fs::write(Path::new(d).join("checkpoint.bin"), b"garbage").unwrap();
    let o = qs(&[cfg, "--steps", "6", "--resume", "-o", d]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("magic"));
}

#[test]
fn execute_advances_a_given_progress_bar_by_steps() {
    use clap::Parser;
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        qs: jamflow::cli::qs::QsArgs,
    }
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), 16, 0.80, 6);
    let out = tmp.path().join("run");
    let bar = indicatif::ProgressBar::hidden();
    let run = |steps: &str, resume: bool| {
        let mut args = vec![
            "qs".to_string(),
            cfg.display().to_string(),
            format!("--steps={steps}"),
            "--gamma0=5e-4".into(),
            format!("--output={}", out.display()),
        ];
        if resume {
            args.push("--resume".into());
        }
        jamflow::cli::qs::execute(&Cli::parse_from(args).qs, Some(&bar)).unwrap();
    };
    run("4", false);
    assert_eq!((bar.position(), bar.length()), (4, Some(4)));
    // A resumed run starts the bar at the checkpoint's step.
    run("7", true);
    assert_eq!((bar.position(), bar.length()), (7, Some(7)));
}

#[test]
fn an_lf_gap_the_box_cannot_hold_is_refused_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), 64, 0.82, 3);
    let out = tmp.path().join("run");
    // N = 64 at φ = 0.82: L = 9.52, so gaps below 9.52/√1.25/3 − 1.4 = 1.4398.
    for gap in ["1.5", "1e3", "1e300"] {
        let o = qs(&[
            cfg.to_str().unwrap(),
            "--steps",
            "1",
            "--lf-gap",
            gap,
            "-o",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "--lf-gap {gap} accepted");
        assert!(
            err.contains("--lf-gap") && err.contains("holds LF gaps below 1.4398"),
            "--lf-gap {gap}: {err}"
        );
        assert!(!out.exists(), "--lf-gap {gap} left {}", out.display());
    }
    let o = qs(&[
        cfg.to_str().unwrap(),
        "--steps",
        "1",
        "--lf-gap",
        "1.4",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
