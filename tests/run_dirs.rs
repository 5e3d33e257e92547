//! The rules of run directories (`md`, `qs`, `flowcurve`, `reproduce`): what a
//! resume must agree with, what a fresh run refuses to overwrite and what it
//! clears (a blown-up run's `last_good.data` and dump), how damaged
//! checkpoints are caught, how a resume treats a time series that is behind or
//! ahead of its checkpoint (the states a kill can leave) or has a damaged row
//! (edited, a field inserted: refused naming line and column), which parameters are
//! refused before anything is written because the results could only be garbage
//! (inf/NaN, a friction update that diverges) and which are warned about (an
//! overshooting friction update, a steady window too short for error bars), and
//! how `md` treats a stdout it cannot write.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn jamflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .args(args)
        .output()
        .expect("the jamflow binary runs")
}

fn ok(args: &[&str]) {
    let o = jamflow(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Asserts a clean failure (no panic) whose stderr contains every `needle`.
fn fails_with(args: &[&str], needles: &[&str]) {
    let o = jamflow(args);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} succeeded; stderr: {e}");
    assert_ne!(o.status.code(), Some(101), "panicked: {e}");
    for n in needles {
        assert!(e.contains(n), "{args:?}: stderr lacks `{n}`: {e}");
    }
}

fn config(dir: &Path, name: &str, seed: &str) -> PathBuf {
    let p = dir.join(name);
    ok(&[
        "init",
        "--n",
        "32",
        "--phi",
        "0.8",
        "--seed",
        seed,
        "-o",
        p.to_str().unwrap(),
    ]);
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `base` then `extra`, owned.
fn owned(base: &[&str], extra: &[&str]) -> Vec<String> {
    base.iter().chain(extra).map(|x| x.to_string()).collect()
}

/// `md` on `cfg` into `out` (strain 0.05 at γ̇ = 10⁻³: 1000 steps) plus `extra`;
/// [`STRAIN`] and [`NU`] index the values of `--strain` and `--nu`.
fn md(cfg: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let base = [
        "md",
        s(cfg),
        "--rate",
        "1e-3",
        "--zeta",
        "1",
        "--nu",
        "1",
        "--strain",
        "0.05",
        "--checkpoint-every",
        "200",
        "-o",
        s(out),
    ];
    owned(&base, extra)
}

const NU: usize = 7;
const STRAIN: usize = 9;

/// `args` with `--strain` set to `strain`.
fn with_strain(mut args: Vec<String>, strain: &str) -> Vec<String> {
    args[STRAIN] = strain.into();
    args
}

fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn md_resume_refuses_other_settings_and_another_configuration() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let other = config(d.path(), "b.data", "2");
    let out = d.path().join("run");
    ok(&refs(&md(&cfg, &out, &[])));
    let summary = std::fs::read(out.join("summary.json")).unwrap();
    for (a, needle) in [
        (
            md(&cfg, &out, &["--resume", "--transient", "0.01"]),
            "run settings differ",
        ),
        (
            md(&cfg, &out, &["--resume", "--sample-every", "7"]),
            "sample_every: checkpoint 10, command line 7",
        ),
        (
            md(&cfg, &out, &["--resume", "--dump-every", "5"]),
            "dump_every: checkpoint 0, command line 5",
        ),
        (
            with_strain(md(&cfg, &out, &["--resume"]), "0.02"),
            "more than --strain",
        ),
    ] {
        fails_with(&refs(&a), &[needle, "checkpoint.bin"]);
    }
    fails_with(
        &refs(&md(&other, &out, &["--resume"])),
        &["another configuration file"],
    );
    assert_eq!(
        std::fs::read(out.join("summary.json")).unwrap(),
        summary,
        "a refused resume leaves the finished run as it was"
    );
    // Extending the run and a copy of the same configuration under another
    // name are fine.
    let copy = d.path().join("copy.data");
    std::fs::copy(&cfg, &copy).unwrap();
    ok(&refs(&with_strain(md(&copy, &out, &["--resume"]), "0.06")));
}

#[test]
fn a_fresh_run_does_not_overwrite_a_finished_one() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let out = d.path().join("run");
    ok(&refs(&md(&cfg, &out, &[])));
    let before = std::fs::read(out.join("timeseries.csv")).unwrap();
    fails_with(
        &refs(&md(&cfg, &out, &["--dt", "0.02"])),
        &["already holds a run", "--resume"],
    );
    assert_eq!(std::fs::read(out.join("timeseries.csv")).unwrap(), before);
    let qs_out = d.path().join("qs");
    let qs = |extra: &[&str]| {
        let mut a = vec!["qs", s(&cfg), "--steps", "5", "-o", s(&qs_out)];
        a.extend(extra);
        jamflow(&a)
    };
    assert!(qs(&[]).status.success());
    let o = qs(&[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("already holds a run"));
}

#[test]
fn a_damaged_checkpoint_is_refused_not_resumed() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let out = d.path().join("run");
    ok(&refs(&md(&cfg, &out, &[])));
    let qs_out = d.path().join("qs");
    ok(&["qs", s(&cfg), "--steps", "5", "-o", s(&qs_out)]);
    for (dir, resume) in [
        (&out, refs(&md(&cfg, &out, &["--resume"]))),
        (
            &qs_out,
            vec!["qs", s(&cfg), "--steps", "5", "--resume", "-o", s(&qs_out)],
        ),
    ] {
        let path = dir.join("checkpoint.bin");
        let good = std::fs::read(&path).unwrap();
        for at in [20, good.len() / 2, good.len() - 1] {
            let mut bad = good.clone();
            bad[at] ^= 0x10;
            std::fs::write(&path, &bad).unwrap();
            fails_with(&resume, &["checkpoint.bin", "checksum mismatch"]);
        }
        std::fs::write(&path, &good[..good.len() - 3]).unwrap();
        fails_with(&resume, &["checkpoint.bin"]);
        std::fs::write(&path, &good).unwrap();
        ok(&resume);
    }
}

#[test]
fn runs_whose_results_would_be_inf_or_nan_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let out = d.path().join("x");
    // A strain below one step (γ̇ dt = 5e-5).
    let a = with_strain(md(&cfg, &out, &[]), "1e-9");
    fails_with(&refs(&a), &["less than the strain of one step"]);
    let mut a = md(&cfg, &out, &[]);
    a[NU] = "1e300".into();
    fails_with(&refs(&a), &["nu", "(0, 10]"]);
    fails_with(
        &[
            "qs",
            s(&cfg),
            "--steps",
            "3",
            "--gamma0",
            "1e-300",
            "-o",
            s(&out),
        ],
        &["gamma0", "1e-12"],
    );
    fails_with(
        &[
            "qs",
            s(&cfg),
            "--steps",
            "3",
            "--nu",
            "1e300",
            "-o",
            s(&out),
        ],
        &["nu", "(0, 10]"],
    );
    fails_with(
        &[
            "qs",
            s(&cfg),
            "--steps",
            "3",
            "--max-evaluations",
            "0",
            "-o",
            s(&out),
        ],
        &["max_evaluations", "≥ 1"],
    );
    // The LF damping gap: only with --lf, finite and ≥ 0.
    fails_with(
        &refs(&md(&cfg, &out, &["--lf-gap", "0.1"])),
        &["--lf-gap", "needs --lf"],
    );
    let lf = |gap: &str| {
        let mut a = md(&cfg, &out, &["--lf", "--lf-gap", gap]);
        a.drain(NU - 1..=NU); // no --nu with --lf
        a
    };
    fails_with(&refs(&lf("-0.1")), &["lf_gap", "-0.1", "≥ 0"]);
    fails_with(&refs(&lf("inf")), &["lf_gap", "finite"]);
    assert!(!out.exists(), "a refused run writes nothing");
}

/// `flowcurve` on `cfg` at `rates` (drag ν = 1, ζ = 1) into `out`, plus `extra`.
fn flowcurve(cfg: &Path, rates: &str, strain: &str, out: &Path, extra: &[&str]) -> Vec<String> {
    let base = [
        "flowcurve",
        s(cfg),
        "--rates",
        rates,
        "--zeta",
        "1",
        "--nu",
        "1",
        "--strain",
        strain,
        "-o",
        s(out),
    ];
    owned(&base, extra)
}

#[test]
fn a_flow_curve_with_a_failed_rate_writes_no_combined_table() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let out = d.path().join("fc");
    // γ̇ = 5 with dt = 0.05 (strain 0.25 per step; 80 steps, enough to average)
    // blows up at its first step; 10⁻¹ finishes.
    fails_with(
        &refs(&flowcurve(&cfg, "1e-1,5", "20", &out, &[])),
        &["1 of 2 rates failed", "rate 5e0"],
    );
    assert!(out.join("rate_1e-1/summary.json").exists());
    assert!(!out.join("flowcurve.csv").exists());
    let fc2 = d.path().join("fc2");
    fails_with(
        &refs(&flowcurve(
            &cfg,
            "1e-3",
            "0.05",
            &fc2,
            &["--threads", "100000"],
        )),
        &["--threads must lie in 1..=256"],
    );
    assert!(
        !fc2.exists(),
        "a refused flow curve created {}",
        fc2.display()
    );
    // Every rate refused at its start (an LF gap too wide for N = 32): no
    // directory is left behind.
    let fc3 = d.path().join("fc3");
    let mut lf = flowcurve(&cfg, "1e-3,1e-2", "0.05", &fc3, &["--lf", "--lf-gap", "5"]);
    lf.drain(6..8); // no --nu with --lf
    fails_with(&refs(&lf), &["2 of 2 rates failed", "box too small"]);
    assert!(!fc3.exists(), "a failed flow curve left {}", fc3.display());
}

#[test]
fn a_study_directory_keeps_its_preset_seed_and_lf_gap() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("study");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(
        out.join("study.json"),
        "{\"preset\": \"tiny\", \"seed\": 1}\n",
    )
    .unwrap();
    fails_with(
        &[
            "reproduce",
            "--preset",
            "tiny",
            "--seed",
            "2",
            "-o",
            s(&out),
        ],
        &["--preset tiny --seed 1", "another directory"],
    );
    fails_with(
        &["reproduce", "--preset", "quick", "-o", s(&out)],
        &["--preset tiny --seed 1"],
    );
    // study.json without an LF gap: written before --lf-gap, run with 0.1.
    fails_with(
        &[
            "reproduce",
            "--preset",
            "tiny",
            "--lf-gap",
            "0.2",
            "-o",
            s(&out),
        ],
        &["--preset tiny --seed 1 --lf-gap 0.1", "--lf-gap 0.2"],
    );
    for bad in ["--lf-gap=-1", "--lf-gap=nan", "--lf-gap=inf"] {
        fails_with(
            &["reproduce", "--preset", "tiny", bad, "-o", s(&out)],
            &["--lf-gap", "finite and >= 0"],
        );
    }
    // A gap too wide for the tiny boxes (N = 64: L ≈ 9.5 at φ = 0.82) is refused
    // before anything is written, naming a job and the cell test that fails.
    let wide = d.path().join("wide");
    fails_with(
        &[
            "reproduce",
            "--preset",
            "tiny",
            "--lf-gap=2",
            "-o",
            s(&wide),
        ],
        &[
            "--lf-gap = 2 is too large for the tiny preset",
            "md_lf_",
            "box too small",
            "3×3 are needed",
        ],
    );
    assert!(!wide.exists(), "a refused study wrote {}", wide.display());
    // -o naming a file.
    let file = d.path().join("a_file");
    std::fs::write(&file, "keep me\n").unwrap();
    fails_with(
        &["reproduce", "--preset", "tiny", "-o", s(&file)],
        &["a_file exists and is not a directory"],
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me\n");
    let legacy = d.path().join("legacy");
    std::fs::create_dir_all(legacy.join("configs")).unwrap();
    fails_with(
        &["reproduce", "--preset", "tiny", "-o", s(&legacy)],
        &["without a study.json"],
    );
    fails_with(
        &[
            "reproduce",
            "--preset",
            "tiny",
            "--jobs",
            "100000",
            "-o",
            s(&d.path().join("j")),
        ],
        &["--jobs must lie in 1..=256"],
    );
}

/// Byte-identical files `names` in `a` and `b`.
fn same_files(a: &Path, b: &Path, names: &[&str]) {
    for f in names {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

const OUTPUTS: [&str; 5] = [
    "timeseries.csv",
    "p_delta_y.csv",
    "final.data",
    "summary.json",
    "traj.dump",
];

#[test]
fn a_time_series_ahead_of_its_checkpoint_is_cut_back_and_ends_as_an_uninterrupted_run() {
    // The state a kill between the time series' sync and the checkpoint's
    // rename leaves (or any kill after the rows of later steps were flushed):
    // rows, a torn last row and frames past the checkpoint.
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let (full, cut) = (d.path().join("full"), d.path().join("cut"));
    let dump = ["--dump-every", "100"];
    ok(&refs(&md(&cfg, &full, &dump)));
    // A finished run of 600 steps: its checkpoint is at step 600.
    ok(&refs(&with_strain(md(&cfg, &cut, &dump), "0.03")));
    let ckpt600 = std::fs::read(cut.join("checkpoint.bin")).unwrap();
    // The same run continued to the end, then put back at step 600.
    ok(&refs(&md(&cfg, &cut, &[&dump[..], &["--resume"]].concat())));
    std::fs::write(cut.join("checkpoint.bin"), &ckpt600).unwrap();
    std::fs::remove_file(cut.join("summary.json")).unwrap();
    let mut ts = std::fs::OpenOptions::new()
        .append(true)
        .open(cut.join("timeseries.csv"))
        .unwrap();
    std::io::Write::write_all(&mut ts, b"1010,0.505,5.05e-4,0.00").unwrap();
    drop(ts);
    let series = std::fs::read_to_string(cut.join("timeseries.csv")).unwrap();
    assert!(
        series.contains("\n1000,"),
        "rows past the checkpoint are on disk"
    );
    ok(&refs(&md(&cfg, &cut, &[&dump[..], &["--resume"]].concat())));
    same_files(&full, &cut, &OUTPUTS);
}

#[test]
fn a_time_series_behind_its_checkpoint_is_refused_naming_the_missing_row() {
    // The state the old order (checkpoint first, time series second) left when
    // killed in between: the checkpoint at step 610, the rows up to step 300.
    // Resuming would have left a silent gap 300 → 620 in the series.
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let out = d.path().join("run");
    // Checkpoints every 200 steps and at the end: 300 steps, then 610.
    let run = |strain: &str, extra: &[&str]| with_strain(md(&cfg, &out, extra), strain);
    ok(&refs(&run("0.015", &[])));
    let rows300 = std::fs::read(out.join("timeseries.csv")).unwrap();
    ok(&refs(&run("0.0305", &["--resume"])));
    std::fs::write(out.join("timeseries.csv"), &rows300).unwrap();
    std::fs::remove_file(out.join("summary.json")).unwrap();
    let before = std::fs::read(out.join("checkpoint.bin")).unwrap();
    fails_with(
        &refs(&run("0.05", &["--resume"])),
        &[
            "timeseries.csv:33",
            "row 32",
            "ends inside or before the row of step 310",
            "cannot resume",
            "step 610",
        ],
    );
    // A gap inside the file is named the same way.
    let text = String::from_utf8(rows300).unwrap();
    let gap: String = text
        .lines()
        .filter(|l| !l.starts_with("150,"))
        .map(|l| l.to_string() + "\n")
        .collect();
    std::fs::write(out.join("timeseries.csv"), gap + "310,x\n").unwrap();
    fails_with(
        &refs(&run("0.05", &["--resume"])),
        &["expected the row of step 150, found `160,"],
    );
    assert_eq!(
        std::fs::read(out.join("checkpoint.bin")).unwrap(),
        before,
        "a refused resume leaves the checkpoint as it was"
    );
}

#[test]
fn a_steady_window_too_short_for_error_bars_is_warned_about() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let warned = |a: Vec<String>, dir: &Path, needles: &[&str]| {
        let o = jamflow(&refs(&a));
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{e}");
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
        let w = s["warnings"].to_string();
        for n in needles {
            assert!(e.contains(n) && w.contains(n), "`{n}` not in {e} / {w}");
        }
    };
    // The audit's case: 2000 steps of which 2 or 3 steady (η_err null).
    let x = d.path().join("x");
    let a = with_strain(md(&cfg, &x, &["--transient", "0.0999"]), "0.1");
    warned(
        a,
        &x,
        &["too short a steady window", "at least 2 steps", "32 needed"],
    );
    // 1000 steps averaged, but one sample of the per-particle observables.
    let y = d.path().join("y");
    warned(
        md(&cfg, &y, &["--sample-every", "600"]),
        &y,
        &["1 samples of the per-particle", "--sample-every 600"],
    );
    // A 1-step run (as the benchmark scripts time): warned about its window,
    // and not about an energy ledger that books no step.
    let w = d.path().join("w");
    let one = with_strain(md(&cfg, &w, &[]), "5e-5");
    warned(one, &w, &["too short a steady window"]);
    let s = std::fs::read_to_string(w.join("summary.json")).unwrap();
    assert!(!s.contains("energy ledger does not close"), "{s}");
    let out = d.path().join("z");
    // At least 1000 − ⌈0.0483/5e-5⌉ = 34 steady steps are enough.
    ok(&refs(&md(&cfg, &out, &["--transient", "0.0483"])));
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert!(
        s["steady_samples"].as_u64().unwrap() >= 32,
        "{}",
        s["steady_samples"]
    );
    assert!(s["eta_err"].is_number() && s["delta_y2"]["err"].is_number());
}

#[test]
fn an_unstable_friction_update_is_refused_and_an_overshooting_one_warned() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let out = d.path().join("x");
    let zeta = |z: &str, out: &Path, extra: &[&str]| {
        let mut a = md(&cfg, out, extra);
        a[5] = z.into();
        a
    };
    // ν = 1, dt = 0.05: ζ dt = 2 diverges.
    fails_with(
        &refs(&zeta("40", &out, &[])),
        &["zeta", "ζ·dt = 2", "dt < 2/ζ"],
    );
    // LF: ζ dt = 1 makes a single contact's update diverge.
    let mut lf = zeta("20", &out, &[]);
    lf.splice(NU - 1..=NU, ["--lf".to_string()]);
    fails_with(&refs(&lf), &["zeta", "ζ·dt = 1", "LF"]);
    assert!(!out.exists(), "a refused run writes nothing");
    // ζ dt = 1.5: stable, the ledger closes, but the friction over-corrects
    // (a velocity change is reversed every step): warned on stderr and in
    // summary.json.
    let o = jamflow(&refs(&zeta("30", &out, &[])));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning") && err.contains("reverses its sign"),
        "{err}"
    );
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let w = s["warnings"].as_array().unwrap();
    assert!(
        w.len() == 1 && w[0].as_str().unwrap().contains("ζ·dt = 1.5"),
        "{w:?}"
    );
    // ν = 1/2, ζ = 1: the drag's 2-cycle at c₂ = 0.025² is Δ = 0.625 at γ̇ = 10⁻³.
    let half = d.path().join("half");
    let mut a = md(&cfg, &half, &[]);
    a[NU] = "0.5".into();
    let o = jamflow(&refs(&a));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("2-cycle") && err.contains("Δ = c₂/|γ̇| = 0.625"),
        "{err}"
    );
}

#[test]
fn md_reports_a_stdout_it_cannot_write_and_ends_quietly_on_a_closed_pipe() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    if let Some(o) = common::jamflow_to_dev_full(&refs(&md(&cfg, &d.path().join("a"), &[]))) {
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains("jamflow: error:") && err.contains("writing to standard output"),
            "{err}"
        );
        assert!(
            d.path().join("a/summary.json").exists(),
            "the run itself finished"
        );
    }
    // The reader is gone before the result line is written.
    let o = common::jamflow_to_closed_pipe(&refs(&md(&cfg, &d.path().join("b"), &[])));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_resume_refuses_a_damaged_kept_row_naming_its_line_and_column() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let out = d.path().join("run");
    // A finished run of 300 steps (its checkpoint at step 300), then extended.
    let run = |strain: &str, extra: &[&str]| with_strain(md(&cfg, &out, extra), strain);
    ok(&refs(&run("0.015", &[])));
    let series = out.join("timeseries.csv");
    let good = std::fs::read_to_string(&series).unwrap();
    let ckpt = std::fs::read(out.join("checkpoint.bin")).unwrap();
    let edit = |line: usize, f: &dyn Fn(&str) -> String| -> String {
        let mut l: Vec<String> = good.lines().map(str::to_string).collect();
        l[line - 1] = f(&l[line - 1]);
        l.join("\n") + "\n"
    };
    // `sed '3s/0\.[0-9]/X/'`: the first `0.d` of the row of step 10.
    let x = edit(3, &|l| {
        let at = l
            .match_indices("0.")
            .find(|(i, _)| l[i + 2..].starts_with(|c: char| c.is_ascii_digit()))
            .unwrap()
            .0;
        format!("{}X{}", &l[..at], &l[at + 3..])
    });
    // A `nan` field inserted into the row of step 20.
    let nan = edit(4, &|l| {
        let mut f: Vec<&str> = l.split(',').collect();
        f.insert(5, "nan");
        f.join(",")
    });
    for (damaged, needles) in [
        (
            &x,
            &["timeseries.csv:3: field `time`", "row 2", "step 10", "`X`"][..],
        ),
        (
            &nan,
            &["timeseries.csv:4", "row 3", "21 fields, the header has 20"],
        ),
    ] {
        std::fs::write(&series, damaged).unwrap();
        fails_with(&refs(&run("0.03", &["--resume"])), needles);
        assert_eq!(&std::fs::read_to_string(&series).unwrap(), damaged);
        assert_eq!(std::fs::read(out.join("checkpoint.bin")).unwrap(), ckpt);
        assert!(
            out.join("summary.json").exists(),
            "a refused resume changes nothing"
        );
    }
    std::fs::write(&series, &good).unwrap();
    ok(&refs(&run("0.03", &["--resume"])));

    // QS's steps.csv: a stop reason it does not write.
    let qs_out = d.path().join("qs");
    let qs = |steps: &str, extra: &[&str]| {
        let mut a = vec!["qs", s(&cfg), "--steps", steps, "-o", s(&qs_out)];
        a.extend(extra);
        a.iter().map(|x| x.to_string()).collect::<Vec<_>>()
    };
    ok(&refs(&qs("5", &[])));
    let steps = qs_out.join("steps.csv");
    let good = std::fs::read_to_string(&steps).unwrap();
    let mut l: Vec<String> = good.lines().map(str::to_string).collect();
    let f: Vec<&str> = l[3].split(',').collect();
    let stop = f[7].to_string();
    l[3] = l[3].replacen(&stop, &stop.replace('_', "-"), 1);
    std::fs::write(&steps, l.join("\n") + "\n").unwrap();
    fails_with(
        &refs(&qs("8", &["--resume"])),
        &[
            "steps.csv:4: field `stop`",
            "row 3",
            "step 3",
            "names the writer uses",
        ],
    );
    std::fs::write(&steps, &good).unwrap();
    ok(&refs(&qs("8", &["--resume"])));
}

#[test]
fn a_run_clears_the_state_a_blown_up_run_left_in_its_directory() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), "a.data", "1");
    let out = d.path().join("run");
    // γ̇ = 9.9 blows up at once (no checkpoint; 10, a step strain of ½, is
    // refused before the run), γ̇ = 3 at step 17 (after the checkpoint of step
    // 10).
    let blowup = |rate: &str, strain: &str, out: &Path, extra: &[&str]| {
        let base = [
            "md",
            s(&cfg),
            "--rate",
            rate,
            "--zeta",
            "1",
            "--nu",
            "1",
            "--strain",
            strain,
            "--checkpoint-every",
            "10",
            "--dump-every",
            "5",
            "-o",
            s(out),
        ];
        owned(&base, extra)
    };
    fails_with(&refs(&blowup("9.9", "50", &out, &[])), &["last_good.data"]);
    for f in ["last_good.data", "timeseries.csv", "traj.dump"] {
        assert!(out.join(f).exists(), "{f}");
    }
    assert!(!out.join("checkpoint.bin").exists());
    // A fresh run (without a dump) leaves only its own outputs.
    ok(&refs(&md(&cfg, &out, &[])));
    assert!(out.join("summary.json").exists());
    for f in ["last_good.data", "traj.dump"] {
        assert!(
            !out.join(f).exists(),
            "stale {f} left beside the new results"
        );
    }
    // A run that starts from the blow-up's last good state, in its directory,
    // keeps its input.
    let again = d.path().join("again");
    fails_with(
        &refs(&blowup("9.9", "50", &again, &[])),
        &["last_good.data"],
    );
    let input = again.join("last_good.data");
    let bytes = std::fs::read(&input).unwrap();
    ok(&refs(&md(&input, &again, &[])));
    assert_eq!(std::fs::read(&input).unwrap(), bytes);
    // A resume that ends before the blow-up's step removes its state too.
    let late = d.path().join("late");
    fails_with(&refs(&blowup("3", "50", &late, &[])), &["step 17"]);
    assert!(late.join("last_good.data").exists() && late.join("checkpoint.bin").exists());
    ok(&refs(&blowup("3", "2.1", &late, &["--resume"])));
    assert!(late.join("summary.json").exists());
    assert!(!late.join("last_good.data").exists());
}
