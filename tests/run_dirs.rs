//! The rules of run directories (`md`, `qs`, `flowcurve`, `reproduce`): what a
//! resume must agree with, what a fresh run refuses to overwrite, how damaged
//! checkpoints are caught, and which parameters are refused before anything is
//! written because the results could only be garbage (inf/NaN).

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
    // γ̇ = 10 with dt = 0.05 (strain 0.5 per step) blows up; 10⁻³ finishes.
    fails_with(
        &refs(&flowcurve(&cfg, "1e-3,10", "1", &out, &[])),
        &["1 of 2 rates failed"],
    );
    assert!(out.join("rate_1e-3/summary.json").exists());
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
}

#[test]
fn a_study_directory_keeps_its_preset_and_seed() {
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
