//! `jamflow export-lammps`: the bundle it writes (deck, data file, README, table),
//! its refusal of bad parameters by the rules of `md` and `qs` (a clear message,
//! exit status 1 or 2, never a panic, nothing written), and a failed write that
//! leaves the output directory as it was. No LAMMPS needed; `tests/live_md.rs`
//! runs the decks.

use jamflow::io::data::read_data;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn jamflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .args(args)
        .output()
        .expect("the jamflow binary runs")
}

fn config(dir: &Path, phi: &str) -> PathBuf {
    let p = dir.join(format!("c{phi}.data"));
    let o = jamflow(&[
        "init",
        "--n",
        "32",
        "--phi",
        phi,
        "--seed",
        "2",
        "-o",
        p.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    p
}

/// `jamflow export-lammps CFG KIND ARGS… -o OUT`, asserted to succeed.
fn export(cfg: &Path, kind: &str, args: &[&str], out: &Path) {
    let mut all = vec!["export-lammps", cfg.to_str().unwrap(), kind];
    all.extend_from_slice(args);
    all.extend(["-o", out.to_str().unwrap()]);
    let o = jamflow(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn md_bundle_has_deck_data_and_readme() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), "0.8");
    let out = tmp.path().join("md");
    export(
        &cfg,
        "md",
        &[
            "--rate",
            "2e-3",
            "--zeta",
            "0.1",
            "--nu",
            "1.3333333333333333",
            "--steps",
            "500",
        ],
        &out,
    );
    let deck = read(&out.join("in.jamflow"));
    for needle in [
        "fix             shear all deform 1 xy erate 0.002 remap v flip yes units box",
        "variable        p atom (v_c2+(v_c2==0.0))^(0.16666666666666663)*(v_c2>0.0)",
        "fix             drag all addforce v_fx v_fy 0.0",
        "dump            traj all custom 5 ${out}.dump id type x y vx vy",
        "thermo          5",
        "run             500",
    ] {
        assert!(deck.contains(needle), "deck lacks `{needle}`:\n{deck}");
    }
    let readme = read(&out.join("README.md"));
    for needle in [
        "lmp -in in.jamflow",
        "mpirun -np 4 lmp -in in.jamflow",
        "Exact",
        "pe` is 0",
        "pre_exchange",
    ] {
        assert!(
            readme.contains(needle),
            "README lacks `{needle}`:\n{readme}"
        );
    }
    // Default: the streaming profile, like `jamflow md`.
    let (sys, extras) = read_data(&out.join("config.data")).unwrap();
    assert!(extras.had_velocities);
    for (r, v) in sys.pos.iter().zip(&sys.vel) {
        assert_eq!(v.x, 2e-3 * r.y);
        assert_eq!(v.y, 0.0);
    }
    let (orig, _) = read_data(&cfg).unwrap();
    assert_eq!(sys.pos, orig.pos);
    assert_eq!(sys.cell, orig.cell);
    // No temporary files left behind.
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
}

#[test]
fn lf_nve_and_qs_bundles() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), "0.86");
    let lf = tmp.path().join("lf");
    export(
        &cfg,
        "md",
        &[
            "--rate",
            "1e-3",
            "--zeta",
            "0.5",
            "--lf",
            "--steps",
            "10",
            "--init-velocity",
            "keep",
        ],
        &lf,
    );
    let deck = read(&lf.join("in.jamflow"));
    assert!(
        deck.contains("hooke 1.3888888888888888 0.5 tangential")
            && !deck.contains("fix             drag")
    );
    let (sys, _) = read_data(&lf.join("config.data")).unwrap();
    assert!(
        sys.vel.iter().all(|v| v.x == 0.0 && v.y == 0.0),
        "--init-velocity keep"
    );
    assert!(
        !lf.join("jamflow_harmonic.py").exists(),
        "contact LF needs no pair python"
    );

    // LF across gaps below 0.1: enlarged granular radii, pair python for the
    // harmonic force, and its module in the bundle (run by tests/live_md.rs).
    let gap = tmp.path().join("lfgap");
    export(
        &cfg,
        "md",
        &[
            "--rate", "1e-3", "--zeta", "0.5", "--lf", "--lf-gap", "0.1", "--steps", "10",
        ],
        &gap,
    );
    let deck = read(&gap.join("in.jamflow"));
    for line in [
        "set             type 1 diameter 1.1",
        "set             type 2 diameter 1.5",
        "set             group all mass 1.0",
        "pair_style      hybrid/overlay python 1.4 granular",
        "pair_coeff      * * python jamflow_harmonic.Harmonic 1.0 1.4",
        "pair_coeff      1 2 granular hooke 0.0 0.5 tangential",
    ] {
        assert!(deck.contains(line), "missing `{line}` in\n{deck}");
    }
    assert!(read(&gap.join("jamflow_harmonic.py")).contains("class Harmonic"));
    assert!(read(&gap.join("README.md")).contains("surface gap r − σ_ij < 0.1"));
    let nve = tmp.path().join("nve");
    export(&cfg, "md", &["--rate", "0", "--nve", "--steps", "10"], &nve);
    let deck = read(&nve.join("in.jamflow"));
    assert!(
        !deck.contains("fix             shear")
            && !deck.contains("fix             drag")
            && deck.contains("hooke 2.0 0.0 tangential")
    );

    let qs = tmp.path().join("qs");
    export(
        &cfg,
        "qs",
        &["--steps", "4", "--linesearch", "quadratic"],
        &qs,
    );
    let deck = read(&qs.join("in.jamflow"));
    assert!(
        deck.contains("min_modify      line quadratic dmax 0.1")
            && deck.contains("box             tilt large")
    );
    let table = read(&qs.join("harmonic.table"));
    assert!(
        table.contains("SIG22\nN 131072 RSQ 1.1199999999999999 1.4\n"),
        "table header"
    );
    assert_eq!(
        table
            .lines()
            .filter(|l| l.starts_with(char::is_numeric))
            .count(),
        3 * 131_072
    );
    let readme = read(&qs.join("README.md"));
    assert!(
        readme.contains("Approximate") && readme.contains("h²/(16 σ r_lo³)"),
        "{readme}"
    );
}

/// Exit status 1 or 2, a message containing every needle, no panic, nothing written.
fn refuses(args: &[&str], needles: &[&str], out: &Path) {
    let o = jamflow(args);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "accepted {args:?}");
    assert!(
        matches!(o.status.code(), Some(1) | Some(2)),
        "status {:?}: {e}",
        o.status
    );
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "stderr lacks `{n}` for {args:?}: {e}");
    }
    assert!(!out.exists(), "{} was created for {args:?}", out.display());
}

/// `export-lammps HEAD… EXTRA… TAIL… -o OUT` as owned arguments.
fn export_args(head: &[&str], extra: &[&str], tail: &[&str], out: &str) -> Vec<String> {
    let mut v = vec!["export-lammps"];
    v.extend_from_slice(head);
    v.extend_from_slice(extra);
    v.extend_from_slice(tail);
    v.extend(["-o", out]);
    v.into_iter().map(String::from).collect()
}

#[test]
fn bad_parameters_are_refused_before_writing() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), "0.8");
    let c = cfg.to_str().unwrap();
    let out = tmp.path().join("never");
    let o = out.to_str().unwrap();
    let md = |extra: &[&str]| export_args(&[c, "md"], extra, &[], o);
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            md(&[
                "--rate", "1e-3", "--zeta", "0.1", "--nu", "1", "--steps", "0",
            ]),
            vec!["steps"],
        ),
        (
            md(&[
                "--rate",
                "1e-3",
                "--zeta",
                "0.1",
                "--nu",
                "1",
                "--steps",
                "10",
                "--dt=-0.1",
            ]),
            vec!["dt"],
        ),
        (
            md(&[
                "--rate", "1e-3", "--zeta", "0.1", "--nu", "0", "--steps", "10",
            ]),
            vec!["nu"],
        ),
        (
            md(&["--rate", "1e-3", "--zeta=-1", "--lf", "--steps", "10"]),
            vec!["zeta"],
        ),
        (
            md(&["--rate", "NaN", "--zeta", "0.1", "--lf", "--steps", "10"]),
            vec!["rate"],
        ),
        (
            md(&["--rate", "1e-3", "--zeta", "0.1", "--nve", "--steps", "10"]),
            vec!["--nve takes no --zeta"],
        ),
        (
            md(&["--rate", "1e-3", "--nu", "1", "--steps", "10"]),
            vec!["--zeta"],
        ),
        (
            md(&["--rate", "1e-3", "--zeta", "0.1", "--steps", "10"]),
            vec!["--nu"],
        ),
        (
            md(&[
                "--rate", "1e-3", "--zeta", "0.1", "--nu", "1", "--lf", "--steps", "10",
            ]),
            vec!["--lf"],
        ),
        (
            md(&[
                "--rate", "1e-3", "--zeta", "0.1", "--nu", "1", "--lf-gap", "0.1", "--steps", "10",
            ]),
            vec!["--lf-gap", "--lf"],
        ),
        (
            md(&[
                "--rate",
                "1e-3",
                "--zeta",
                "0.1",
                "--nu",
                "1",
                "--steps",
                "10",
                "--dump-every",
                "0",
            ]),
            vec!["dump_every"],
        ),
        (
            [
                "export-lammps",
                c,
                "qs",
                "--steps",
                "3",
                "--gamma0",
                "0",
                "-o",
                o,
            ]
            .iter()
            .map(|s| s.to_string())
            .collect(),
            vec!["gamma0"],
        ),
        (
            [
                "export-lammps",
                c,
                "qs",
                "--steps",
                "3",
                "--table-rlo",
                "1.5",
                "-o",
                o,
            ]
            .iter()
            .map(|s| s.to_string())
            .collect(),
            vec!["rlo_frac"],
        ),
        (
            [
                "export-lammps",
                c,
                "qs",
                "--steps",
                "3",
                "--table-n",
                "1",
                "-o",
                o,
            ]
            .iter()
            .map(|s| s.to_string())
            .collect(),
            vec!["table n"],
        ),
        (
            [
                "export-lammps",
                "/nonexistent/x.data",
                "qs",
                "--steps",
                "3",
                "-o",
                o,
            ]
            .iter()
            .map(|s| s.to_string())
            .collect(),
            vec!["/nonexistent/x.data"],
        ),
    ];
    for (args, needles) in cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        refuses(&a, &needles, &out);
    }
}

#[test]
fn qs_export_refuses_pairs_inside_the_table() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("deep.data");
    // An affinely sheared jammed packing (not re-quenched): deep overlaps.
    let o = jamflow(&[
        "init",
        "--n",
        "32",
        "--phi",
        "0.9",
        "--seed",
        "2",
        "--strain",
        "0.4",
        "-o",
        p.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let out = tmp.path().join("qs");
    refuses(
        &[
            "export-lammps",
            p.to_str().unwrap(),
            "qs",
            "--steps",
            "2",
            "-o",
            out.to_str().unwrap(),
        ],
        &["inner end", "lower rlo_frac"],
        &out,
    );
}

/// `export-lammps` applies `jamflow md`'s and `jamflow qs`'s rules and refuses
/// the values that made meaningless decks (`erate 1e300`, `neighbor 1e300
/// bin`, `set type 1 diameter 1e300`, all written with exit status 0 before),
/// naming the parameter; negative values reach the range checks instead of
/// clap's "unexpected argument '-1' found". An LF gap that jamflow's own cell
/// list cannot hold in this box but LAMMPS can is still exported, and the
/// README says so.
#[test]
fn export_uses_the_run_commands_rules() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), "0.8");
    let c = cfg.to_str().unwrap();
    let out = tmp.path().join("never");
    let o = out.to_str().unwrap();
    let md = |extra: &[&str]| export_args(&[c, "md"], extra, &["--steps", "10"], o);
    let qs = |extra: &[&str]| export_args(&[c, "qs", "--steps", "2"], extra, &[], o);
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            md(&["--rate", "1e300", "--zeta", "0.1", "--nu", "1"]),
            vec!["`rate` = 1e300", "|rate|·dt = 5e298", "below 0.5"],
        ),
        (
            md(&["--rate", "-20", "--zeta", "0.1", "--nu", "1"]),
            vec!["`rate` = -20", "below 0.5"],
        ),
        (
            md(&[
                "--rate", "1e-3", "--zeta", "0.1", "--nu", "1", "--skin", "1e300",
            ]),
            vec!["`skin` = 1e300", "must not exceed the box side"],
        ),
        (
            md(&[
                "--rate", "1e-3", "--zeta", "0.1", "--lf", "--lf-gap", "1e300",
            ]),
            vec!["`lf_gap` = 1e300", "below L/2"],
        ),
        (
            md(&["--rate", "1e-200", "--zeta", "0.1", "--nu", "2"]),
            vec!["viscosity scale", "not a normal float"],
        ),
        // Negative values: parsed, then refused by the range checks.
        (
            md(&["--rate", "1e-3", "--zeta", "-1", "--nu", "1"]),
            vec!["`zeta` = -1", "≥ 0"],
        ),
        (
            md(&[
                "--rate", "1e-3", "--zeta", "0.1", "--nu", "1", "--skin", "-1",
            ]),
            vec!["`skin` = -1", "≥ 0"],
        ),
        (
            md(&["--rate", "1e-3", "--zeta", "0.1", "--lf", "--lf-gap", "-1"]),
            vec!["`lf_gap` = -1", "≥ 0"],
        ),
        (
            md(&[
                "--rate", "1e-3", "--zeta", "0.1", "--nu", "1", "--dt", "-0.1",
            ]),
            vec!["`dt` = -0.1"],
        ),
        (qs(&["--ftol", "-1"]), vec!["`ftol` = -1", "≥ 0"]),
        (qs(&["--etol", "-1"]), vec!["`etol` = -1", "≥ 0"]),
        (
            qs(&["--table-rlo", "-0.5"]),
            vec!["`table rlo_frac` = -0.5", "(0, 1)"],
        ),
        // `jamflow qs`'s strain-step rule, printed readably.
        (
            qs(&["--gamma0", "1e-13"]),
            vec!["`gamma0` = 1e-13", "≥ 1e-12"],
        ),
        (
            qs(&["--gamma0", "-0.5"]),
            vec!["`gamma0` = -0.5", "smaller than 0.5"],
        ),
    ];
    for (args, needles) in cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        refuses(&a, &needles, &out);
        let e = String::from_utf8_lossy(&jamflow(&a).stderr).into_owned();
        assert!(!e.contains("unexpected argument"), "{a:?}: {e}");
    }
    // N = 32 at φ = 0.8: L ≈ 6.8, so σ_max + gap < L/2 allows gaps up to ≈ 2.0,
    // while `jamflow md`'s cell list stops near 0.3: gap 1.5 is exported (with
    // the README's note) and refused by `jamflow md`.
    let gap = tmp.path().join("gap");
    export(
        &cfg,
        "md",
        &[
            "--rate", "1e-3", "--zeta", "0.1", "--lf", "--lf-gap", "1.5", "--steps", "10",
        ],
        &gap,
    );
    assert!(read(&gap.join("in.jamflow")).contains("set             type 1 diameter 2.5"));
    let readme = read(&gap.join("README.md"));
    assert!(
        readme.contains("Beyond jamflow in this box")
            && readme.contains("gives 1×2 cells; 3×3 are needed"),
        "{readme}"
    );
    let run = tmp.path().join("run");
    let o = jamflow(&[
        "md",
        c,
        "--rate",
        "1e-3",
        "--zeta",
        "0.1",
        "--lf",
        "--lf-gap",
        "1.5",
        "--strain",
        "0.01",
        "-o",
        run.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("box too small"));
    // Within jamflow's reach the README has no such note.
    let near = tmp.path().join("near");
    export(
        &cfg,
        "md",
        &[
            "--rate", "1e-3", "--zeta", "0.1", "--lf", "--lf-gap", "0.1", "--steps", "10",
        ],
        &near,
    );
    assert!(!read(&near.join("README.md")).contains("Beyond jamflow"));
}

/// Names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A failed write leaves the output directory as it was: no partial bundle
/// (a full disk used to leave `in.jamflow` alone). Simulated without root by a
/// directory in place of `README.md`, and by a file-size limit (`ulimit -f`,
/// SIGXFSZ ignored: writes past it fail with EFBIG as on a full disk) that the
/// QS pair table (≈ 26 MB) exceeds.
#[test]
fn a_failed_export_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), "0.8");
    let c = cfg.to_str().unwrap();

    // An existing directory with a user's file and a directory named README.md.
    let dir = tmp.path().join("taken");
    std::fs::create_dir_all(dir.join("README.md")).unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let o = jamflow(&[
        "export-lammps",
        c,
        "qs",
        "--steps",
        "2",
        "-o",
        dir.to_str().unwrap(),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("README.md") && e.contains("directory"), "{e}");
    assert_eq!(
        names(&dir),
        ["README.md", "notes.txt"],
        "no bundle file written"
    );

    let sh = Path::new("/bin/sh");
    if !sh.exists() {
        eprintln!("skipped the file-size-limit case: no /bin/sh");
        return;
    }
    let limited = |args: &[&str]| {
        // 2000 blocks (≥ 1 MB whatever the block size): the deck, data file and
        // README fit, the table does not.
        let mut cmd = Command::new(sh);
        cmd.arg("-c")
            .arg("ulimit -f 2000 && trap '' XFSZ && exec \"$0\" \"$@\"")
            .arg(env!("CARGO_BIN_EXE_jamflow"))
            .args(args);
        cmd.output().unwrap()
    };
    // Into a new directory: it is not created.
    let fresh = tmp.path().join("new/bundle");
    let o = limited(&[
        "export-lammps",
        c,
        "qs",
        "--steps",
        "2",
        "-o",
        fresh.to_str().unwrap(),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("harmonic.table"), "{e}");
    assert!(!tmp.path().join("new").exists(), "no directory left: {e}");
    // Over an earlier bundle: it stays as it was, byte for byte.
    let old = tmp.path().join("old");
    export(
        &cfg,
        "md",
        &[
            "--rate", "1e-3", "--zeta", "0.1", "--nu", "1", "--steps", "10",
        ],
        &old,
    );
    let before: Vec<(String, Vec<u8>)> = names(&old)
        .into_iter()
        .map(|n| {
            let b = std::fs::read(old.join(&n)).unwrap();
            (n, b)
        })
        .collect();
    let o = limited(&[
        "export-lammps",
        c,
        "qs",
        "--steps",
        "2",
        "-o",
        old.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let after: Vec<(String, Vec<u8>)> = names(&old)
        .into_iter()
        .map(|n| {
            let b = std::fs::read(old.join(&n)).unwrap();
            (n, b)
        })
        .collect();
    assert_eq!(before, after, "the earlier bundle is untouched");
}
