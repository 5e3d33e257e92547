//! `jamflow export-lammps`: the bundle it writes (deck, data file, README, table)
//! and its refusal of bad parameters (a clear message, exit status 1 or 2, never
//! a panic, nothing written). No LAMMPS needed; `tests/live_md.rs` runs the decks.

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

#[test]
fn bad_parameters_are_refused_before_writing() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), "0.8");
    let c = cfg.to_str().unwrap();
    let out = tmp.path().join("never");
    let o = out.to_str().unwrap();
    let md = |extra: &[&'static str]| -> Vec<String> {
        let mut v: Vec<String> = ["export-lammps", c, "md"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v.extend(["-o".to_string(), o.to_string()]);
        v
    };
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
