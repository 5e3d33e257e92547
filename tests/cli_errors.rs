//! The CLI's contract on bad input: a message on stderr naming the file, line and
//! field (or the parameter), a non-zero exit status that is not a panic (Rust
//! panics exit with 101), and no output file left behind; sizes beyond the
//! memory (`bench-forces --replicate`, `flowcurve`'s rates) are refused before
//! anything is allocated, and huge or tiny values are printed readably. Also
//! checks that `init` + `forces --json` work end to end and that `forces`
//! output is deterministic.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn jamflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .args(args)
        .output()
        .expect("the jamflow binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a clean failure whose message contains every `needle`.
fn fails_with(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert!(
        !o.status.success(),
        "expected failure, got success; stderr: {e}"
    );
    assert_ne!(o.status.code(), Some(101), "panicked: {e}");
    assert!(!e.contains("panicked"), "panicked: {e}");
    for n in needles {
        assert!(e.contains(n), "stderr lacks `{n}`: {e}");
    }
}

fn good_file(dir: &Path) -> PathBuf {
    let p = dir.join("good.data");
    let o = jamflow(&[
        "init",
        "--n",
        "16",
        "--phi",
        "0.8",
        "--seed",
        "4",
        "-o",
        p.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "init failed: {}", stderr(&o));
    p
}

/// Writes `good` with line `line` (1-based) replaced and returns the path.
fn with_line(dir: &Path, good: &Path, name: &str, line: usize, text: &str) -> PathBuf {
    let src = std::fs::read_to_string(good).unwrap();
    let mut lines: Vec<String> = src.lines().map(str::to_string).collect();
    lines[line - 1] = text.to_string();
    let p = dir.join(name);
    std::fs::write(&p, lines.join("\n")).unwrap();
    p
}

fn first_atom_line(good: &Path) -> usize {
    let src = std::fs::read_to_string(good).unwrap();
    src.lines().position(|l| l.starts_with("Atoms")).unwrap() + 3
}

#[test]
fn init_then_forces_json_is_complete_and_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let p = good_file(dir.path());
    let a = jamflow(&["forces", p.to_str().unwrap(), "--json", "--strain", "0.05"]);
    let b = jamflow(&["forces", p.to_str().unwrap(), "--json", "--strain", "0.05"]);
    assert!(a.status.success(), "{}", stderr(&a));
    assert_eq!(a.stdout, b.stdout, "same input, same bytes");
    let v: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    for key in ["energy", "shear_stress", "contacts", "z"] {
        assert!(v[key].is_number(), "missing {key}");
    }
    for key in ["xx", "xy", "yy"] {
        assert!(v["pressure"][key].is_number(), "missing pressure.{key}");
    }
    let forces = v["forces"].as_array().unwrap();
    assert_eq!(forces.len(), 16);
    for (k, f) in forces.iter().enumerate() {
        assert_eq!(f["id"].as_u64(), Some(k as u64 + 1), "ordered by id");
    }
    assert_eq!(
        v["shear_stress"].as_f64().unwrap(),
        -v["pressure"]["xy"].as_f64().unwrap()
    );
}

/// `init --minimizer cg`: below jamming an exactly overlap-free state (the
/// surrogate margin), above it force balance; `forces` confirms both, and the
/// data file's title names the minimiser.
#[test]
fn init_with_cg_reaches_zero_energy_or_force_balance() {
    let dir = tempfile::tempdir().unwrap();
    for (phi, jammed) in [("0.8", false), ("0.88", true)] {
        let p = dir.path().join(format!("cg{phi}.data"));
        let o = jamflow(&[
            "init",
            "--n",
            "64",
            "--phi",
            phi,
            "--minimizer",
            "cg",
            "-o",
            p.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let title = std::fs::read_to_string(&p).unwrap();
        assert!(
            title.lines().next().unwrap().contains("CG iterations"),
            "{title}"
        );
        let f = jamflow(&["forces", p.to_str().unwrap(), "--json"]);
        assert!(f.status.success(), "{}", stderr(&f));
        let v: serde_json::Value = serde_json::from_slice(&f.stdout).unwrap();
        let e = v["energy"].as_f64().unwrap();
        let fmax = v["forces"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["fx"].as_f64().unwrap().hypot(f["fy"].as_f64().unwrap()))
            .fold(0.0, f64::max);
        if jammed {
            assert!(
                e > 1e-3 && fmax < 2e-12,
                "φ = {phi}: E = {e}, max |F| = {fmax:e}"
            );
        } else {
            assert_eq!((e, fmax), (0.0, 0.0), "φ = {phi}");
        }
    }
}

#[test]
fn init_rejects_bad_parameters_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.data");
    let o = out.to_str().unwrap();
    fails_with(
        &jamflow(&["init", "--n", "7", "--phi", "0.8", "-o", o]),
        &["`N` = 7", "even"],
    );
    fails_with(
        &jamflow(&["init", "--n", "8", "--phi", "0", "-o", o]),
        &["`phi`"],
    );
    fails_with(
        &jamflow(&["init", "--n", "8", "--phi", "-0.3", "-o", o]),
        &["phi"],
    );
    fails_with(
        &jamflow(&["init", "--n", "8", "--phi", "1.5", "-o", o]),
        &["`phi`", "(0, 1)"],
    );
    fails_with(
        &jamflow(&["init", "--n", "8", "--phi", "NaN", "-o", o]),
        &["`phi`", "finite"],
    );
    fails_with(
        &jamflow(&["init", "--n", "8", "--phi", "inf", "-o", o]),
        &["`phi`"],
    );
    fails_with(
        &jamflow(&["init", "--n", "8", "--phi", "0.8", "--frobnicate", "-o", o]),
        &["--frobnicate"],
    );
    fails_with(
        &jamflow(&["init", "--n", "eight", "--phi", "0.8", "-o", o]),
        &["--n"],
    );
    // Far too many disks: refused before any allocation (memory estimate, or the
    // 32-bit index limit where /proc/meminfo is not readable), not an abort.
    let huge = jamflow(&[
        "init",
        "--n",
        "18446744073709551614",
        "--phi",
        "0.8",
        "-o",
        o,
    ]);
    let msg = stderr(&huge);
    assert!(
        !huge.status.success() && huge.status.code() == Some(1),
        "{msg}"
    );
    assert!(
        msg.contains("--n") && (msg.contains("GiB") || msg.contains("32-bit")),
        "{msg}"
    );
    let missing_dir = dir.path().join("no/such/dir/x.data");
    fails_with(
        &jamflow(&[
            "init",
            "--n",
            "8",
            "--phi",
            "0.8",
            "-o",
            missing_dir.to_str().unwrap(),
        ]),
        &["no/such/dir"],
    );
    assert!(!out.exists(), "no output file after a failure");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(leftovers.is_empty(), "nothing left behind: {leftovers:?}");
}

#[test]
fn forces_reports_file_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let good = good_file(dir.path());
    let atom = first_atom_line(&good);
    let d = dir.path();
    let cases: Vec<(PathBuf, Vec<String>)> = vec![
        (
            with_line(
                d,
                &good,
                "neg.data",
                atom,
                "1 1 -1.0 1.9098593171027443 1.0 1.0 0.0",
            ),
            vec![format!("neg.data:{atom}"), "diameter".into()],
        ),
        (
            with_line(
                d,
                &good,
                "nan.data",
                atom,
                "1 1 1.0 1.9098593171027443 nan 1.0 0.0",
            ),
            vec![
                format!("nan.data:{atom}"),
                "`x`".into(),
                "not finite".into(),
            ],
        ),
        (
            with_line(
                d,
                &good,
                "inf.data",
                atom,
                "1 1 1.0 1.9098593171027443 1.0 inf 0.0",
            ),
            vec![format!("inf.data:{atom}"), "`y`".into()],
        ),
        (
            with_line(
                d,
                &good,
                "word.data",
                atom,
                "1 1 1.0 1.9098593171027443 one 1.0 0.0",
            ),
            vec![
                format!("word.data:{atom}"),
                "`one` is not a valid number".into(),
            ],
        ),
        (
            // So far outside the box that f64 cannot wrap it (it used to wrap to
            // a point outside the box, silently).
            with_line(
                d,
                &good,
                "far.data",
                atom,
                "1 1 1.0 1.9098593171027443 1.0 8.05e17 0.0",
            ),
            vec![
                format!("far.data:{atom}"),
                "`y`".into(),
                "box lengths".into(),
            ],
        ),
        (
            with_line(d, &good, "short.data", atom, "1 1 1.0"),
            vec![
                format!("short.data:{atom}"),
                "expected 7 or 10 fields".into(),
            ],
        ),
        (
            with_line(d, &good, "dup.data", atom, &{
                let src = std::fs::read_to_string(&good).unwrap();
                let second = src.lines().nth(atom).unwrap().to_string();
                second
            }),
            vec!["dup.data".into(), "duplicate id 2".into()],
        ),
        (
            with_line(d, &good, "mass.data", atom, "1 1 1.0 1.0 1.0 1.0 0.0"),
            vec![
                format!("mass.data:{atom}"),
                "density".into(),
                "unit masses".into(),
            ],
        ),
        (
            with_line(d, &good, "header.data", 3, "16 atomz"),
            vec!["header.data:3".into(), "header".into()],
        ),
    ];
    for (path, needles) in &cases {
        let o = jamflow(&["forces", path.to_str().unwrap(), "--json"]);
        let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
        fails_with(&o, &needles);
        assert!(
            o.stdout.is_empty(),
            "no partial output on stdout for {}",
            path.display()
        );
    }
    // Truncated in the middle of the Atoms section.
    let src = std::fs::read_to_string(&good).unwrap();
    let cut: Vec<&str> = src.lines().take(atom + 4).collect();
    let p = d.join("cut.data");
    std::fs::write(&p, cut.join("\n")).unwrap();
    fails_with(
        &jamflow(&["forces", p.to_str().unwrap()]),
        &["cut.data", "Atoms", "has 5 rows", "16 atoms"],
    );
    // Not a data file at all, empty file, binary garbage, missing file.
    std::fs::write(d.join("empty.data"), "").unwrap();
    fails_with(
        &jamflow(&["forces", d.join("empty.data").to_str().unwrap()]),
        &["empty.data"],
    );
    std::fs::write(d.join("bin.data"), [0xff, 0xfe, 0x00, 0x41]).unwrap();
    fails_with(
        &jamflow(&["forces", d.join("bin.data").to_str().unwrap()]),
        &["bin.data", "UTF-8"],
    );
    fails_with(
        &jamflow(&["forces", d.join("missing.data").to_str().unwrap()]),
        &["missing.data", "No such file"],
    );
    fails_with(
        &jamflow(&["forces", good.to_str().unwrap(), "--strain", "nan"]),
        &["--strain"],
    );
}

#[test]
fn strains_and_run_lengths_beyond_f64_are_refused_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    let good = good_file(dir.path());
    let g = good.to_str().unwrap();
    // An affine shear whose displacements f64 cannot resolve (every x would be
    // rounding noise): refused, naming the parameter and the bound.
    let o = jamflow(&["forces", g, "--json", "--strain", "1e300"]);
    fails_with(&o, &["--strain", "1e300", "must be ≤"]);
    assert!(o.stdout.is_empty(), "no partial output on stdout");
    let out = dir.path().join("qs_out");
    let o = jamflow(&[
        "qs",
        g,
        "--steps",
        "2",
        "--gamma0",
        "1e300",
        "-o",
        out.to_str().unwrap(),
    ]);
    // (Refused by the strain-step bound |γ₀| < ½, before the resolution rule.)
    fails_with(&o, &["gamma0", "1e300", "smaller than 0.5"]);
    assert!(!out.exists(), "qs wrote nothing");
    // A strain that would take more steps than the run can count exactly.
    let out = dir.path().join("md_out");
    let o = jamflow(&[
        "md",
        g,
        "--rate",
        "1e-4",
        "--zeta",
        "0.1",
        "--nu",
        "1",
        "--dt",
        "1e-300",
        "--strain",
        "0.001",
        "-o",
        out.to_str().unwrap(),
    ]);
    fails_with(&o, &["--strain", "steps", "2^53"]);
    assert!(!out.exists(), "md wrote nothing");
    // Moderate strains still work.
    let o = jamflow(&["forces", g, "--json", "--strain", "12.7"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_box_far_smaller_than_its_disks_is_refused_not_summed_for_hours() {
    // 16 disks in a box of side 10⁻⁵ (Σπr²/L² ≈ 10¹¹): the all-images pair sum
    // would run for hours; the reader refuses it at the box line instead.
    let dir = tempfile::tempdir().unwrap();
    let good = good_file(dir.path());
    let text = std::fs::read_to_string(&good).unwrap();
    let line_of = |kw: &str| text.lines().position(|l| l.ends_with(kw)).unwrap() + 1;
    let (xl, yl) = (line_of("xlo xhi"), line_of("ylo yhi"));
    let p = with_line(dir.path(), &good, "tmp.data", xl, "0.0 1e-5 xlo xhi");
    let p = with_line(dir.path(), &p, "tiny.data", yl, "0.0 1e-5 ylo yhi");
    let o = jamflow(&["forces", p.to_str().unwrap(), "--json"]);
    fails_with(
        &o,
        &[&format!("tiny.data:{xl}"), "packing fraction", "exceeds 4"],
    );
    assert!(o.stdout.is_empty(), "no partial output");
}

/// Output that cannot be written is an error, not a panic: `> /dev/full` fails
/// with a message; a closed pipe (`| head`) ends the output quietly.
#[test]
fn unwritable_standard_output_fails_cleanly_and_a_closed_pipe_is_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let good = good_file(dir.path());
    let good = good.to_str().unwrap();
    if let Some(o) = common::jamflow_to_dev_full(&["forces", good, "--json"]) {
        fails_with(&o, &["writing to standard output"]);
    }
    // A reader that closes its end before jamflow writes.
    let o = common::jamflow_to_closed_pipe(&["forces", good, "--json"]);
    let e = stderr(&o);
    assert!(
        o.status.success() && !e.contains("panicked"),
        "{:?}: {e}",
        o.status
    );
}

/// `bench-forces --replicate K` checks the memory of the `N·K²` replica before
/// building it (it used to abort in the allocation: "memory allocation of
/// 65536000000 bytes failed", exit status 134), with `init --n`'s check.
#[test]
fn bench_forces_refuses_a_replica_beyond_the_memory_available() {
    let dir = tempfile::tempdir().unwrap();
    let good = good_file(dir.path());
    let g = good.to_str().unwrap();
    // 16 × 16000² = 4.1·10⁹ disks (below the 32-bit limit): ≈ 800 GiB.
    let o = jamflow(&["bench-forces", g, "--replicate", "16000"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    if std::fs::read_to_string("/proc/meminfo").is_ok_and(|m| m.contains("MemAvailable")) {
        fails_with(
            &o,
            &[
                "`--replicate` = 16000",
                "4.096e9 disks need",
                "GiB",
                "available",
            ],
        );
    }
    assert!(o.stdout.is_empty(), "no report");
    // A replica that fits still runs.
    let o = jamflow(&["bench-forces", g, "--replicate", "2", "--evaluations", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["n"].as_u64(), Some(64));
}

/// `flowcurve` bounds the number of rates before planning any (10⁸ rates used
/// to be planned, several kB each, until the OOM killer stopped it), and a
/// negative `--rate-range` reaches the range check instead of clap's
/// "unexpected argument".
#[test]
fn flowcurve_bounds_the_rates_and_range_checks_negative_ones() {
    let dir = tempfile::tempdir().unwrap();
    let good = good_file(dir.path());
    let g = good.to_str().unwrap();
    let out = dir.path().join("fc");
    let o = out.to_str().unwrap();
    let run = |rates: &[&str]| {
        let mut args = vec!["flowcurve", g];
        args.extend_from_slice(rates);
        args.extend(["--zeta", "0.1", "--nu", "1", "--strain", "0.02", "-o", o]);
        jamflow(&args)
    };
    let t = std::time::Instant::now();
    fails_with(
        &run(&["--rate-range", "1e-3:1e-2:100000000"]),
        &["--rate-range", "100000000 shear rates, more than 1000"],
    );
    fails_with(
        &run(&["--rate-range", "1e-3:1e-2:18446744073709551615"]),
        &["more than 1000"],
    );
    assert!(t.elapsed().as_secs() < 10, "refused before planning");
    let many: Vec<String> = (1..=1001).map(|k| format!("{}", k as f64 * 1e-5)).collect();
    fails_with(
        &run(&["--rates", &many.join(",")]),
        &["--rates gives 1001 shear rates"],
    );
    for bad in ["-1e-2:1e-1:3", "1e-2:-1e-1:3"] {
        let r = run(&["--rate-range", bad]);
        fails_with(&r, &["--rate-range needs finite LO, HI > 0", bad]);
        assert!(
            !stderr(&r).contains("unexpected argument"),
            "{}",
            stderr(&r)
        );
    }
    assert!(!out.exists(), "nothing written");
}

/// Error messages and warnings print huge and tiny user values in exponent
/// form ([`jamflow::error::readable`]), not with hundreds of digits.
#[test]
fn huge_and_tiny_values_are_printed_readably() {
    let dir = tempfile::tempdir().unwrap();
    // 64 disks: a box large enough for the MD cell list.
    let good = dir.path().join("n64.data");
    let g = good.to_str().unwrap();
    let o = jamflow(&["init", "--n", "64", "--phi", "0.84", "-o", g]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("md");
    let o = out.to_str().unwrap();
    let md = |extra: &[&str]| {
        let mut args = vec!["md", g, "--rate", "1e-3"];
        args.extend_from_slice(extra);
        args.extend(["-o", o]);
        jamflow(&args)
    };
    let cases: [(&[&str], &[&str]); 5] = [
        (
            &["--zeta", "1e300", "--nu", "1", "--strain", "0.1"],
            &["ζ·dt = 5e298 (dt = 0.05)", "1/ζ = 1e-300"],
        ),
        (
            &[
                "--zeta", "0.1", "--nu", "1", "--skin", "1e300", "--strain", "0.1",
            ],
            &["with reach 1e300 (2·r_max"],
        ),
        (
            &[
                "--zeta", "0.1", "--lf", "--lf-gap", "1e300", "--strain", "0.1",
            ],
            &["with reach 1e300 (2·r_max"],
        ),
        (
            &["--zeta", "0.1", "--nu", "1", "--strain", "1e-300"],
            &["--strain 1e-300 is less than the strain of one step"],
        ),
        (
            &[
                "--zeta",
                "0.1",
                "--nu",
                "1",
                "--strain",
                "1e300",
                "--transient",
                "1e301",
            ],
            &["[0, 1e300), got 1e301"],
        ),
    ];
    for (args, needles) in cases {
        let r = md(args);
        fails_with(&r, needles);
        let e = stderr(&r);
        assert!(!e.contains("0000000000") && e.len() < 1000, "{args:?}: {e}");
        assert!(!out.exists(), "{args:?}: nothing written");
    }
    // A warning: a 10-step run at dt = 1e-298 warns about its short window and
    // its ledger, both with the values in exponent form.
    let r = md(&[
        "--zeta", "0.1", "--nu", "1", "--dt", "1e-298", "--strain", "1e-300",
    ]);
    let e = stderr(&r);
    assert!(r.status.success(), "{e}");
    assert!(
        e.contains("--strain 1e-300 with --transient 0 leaves too short a steady window")
            && e.contains("dt = 1e-298 is probably too large"),
        "{e}"
    );
    assert!(!e.contains("0000000000"), "{e}");
}

#[test]
fn negative_exponent_lists_reach_the_range_check() {
    let dir = tempfile::tempdir().unwrap();
    let good = good_file(dir.path());
    let out = dir.path().join("qs_out");
    // `-0.5,1` is a value, not a flag: refused by ν's range, naming it.
    let o = jamflow(&[
        "qs",
        good.to_str().unwrap(),
        "--steps",
        "2",
        "--nu",
        "-0.5,1",
        "-o",
        out.to_str().unwrap(),
    ]);
    fails_with(&o, &["`nu` = -0.5", "(0, 10]"]);
    assert!(!out.exists(), "qs wrote nothing");
}
