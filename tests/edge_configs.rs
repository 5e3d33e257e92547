//! Configurations at the edges of the model, read from files by the commands:
//! a box f64 cannot resolve (its side ≫ 4.5·10⁶ diameters: before, its area
//! overflowed, so φ = 0 and NaN ledgers with exit 0) is refused by every
//! command that reads a configuration, naming the file, line and field, with
//! nothing written; a single disk (no shear work, W = 0) runs, and its result
//! line and `summary.json` say so instead of printing `residual/W = NaN`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn jamflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .args(args)
        .output()
        .expect("the jamflow binary runs")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `init --n 64 --phi 0.84 --seed 1` into `dir/a.data`, with its text.
fn config(dir: &Path) -> (PathBuf, String) {
    let p = dir.join("a.data");
    let o = jamflow(&[
        "init",
        "--n",
        "64",
        "--phi",
        "0.84",
        "--seed",
        "1",
        "-o",
        s(&p),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&p).unwrap();
    (p, text)
}

#[test]
fn a_box_f64_cannot_resolve_is_refused_by_every_reader_at_its_line() {
    let d = tempfile::tempdir().unwrap();
    let (_, text) = config(d.path());
    // `sed 's/^0.0 L \([xy]\)lo/0.0 1e160 \1lo/'`.
    let line = text.lines().position(|l| l.ends_with(" xlo xhi")).unwrap() + 1;
    let big: String = text
        .lines()
        .map(|l| {
            let t: Vec<&str> = l.split(' ').collect();
            if t.len() == 4 && (t[2] == "xlo" || t[2] == "ylo") {
                format!("0.0 1e160 {} {}\n", t[2], t[3])
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let path = d.path().join("big.data");
    std::fs::write(&path, big).unwrap();
    let out = d.path().join("out");
    let p = s(&path);
    let o = s(&out);
    for args in [
        &[
            "md", p, "--rate", "1e-2", "--zeta", "0.1", "--nu", "1", "--strain", "0.1", "-o", o,
        ][..],
        &["qs", p, "--steps", "3", "-o", o],
        &["forces", p, "--json"],
        &[
            "flowcurve",
            p,
            "--rates",
            "1e-2",
            "--zeta",
            "0.1",
            "--nu",
            "1",
            "--strain",
            "0.1",
            "-o",
            o,
        ],
        &["export-lammps", p, "qs", "--steps", "3", "-o", o],
    ] {
        let r = jamflow(args);
        let e = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{args:?} succeeded: {e}");
        assert_ne!(r.status.code(), Some(101), "panicked: {e}");
        for n in [
            &format!("big.data:{line}: field `xlo xhi`")[..],
            "box of side 1e160",
            "exceeds 4.504e6",
        ] {
            assert!(e.contains(n), "{args:?}: stderr lacks `{n}`: {e}");
        }
        assert!(String::from_utf8_lossy(&r.stdout).is_empty(), "{args:?}");
        assert!(!out.exists(), "{args:?}: a refused run writes nothing");
    }
}

#[test]
fn a_single_disk_reports_its_ledger_without_a_ratio() {
    let d = tempfile::tempdir().unwrap();
    let (_, text) = config(d.path());
    // Atom 1 alone (`64 atoms` → `1 atoms`, the other rows dropped).
    let mut section = "";
    let one: String = text
        .lines()
        .filter_map(|l| {
            if l.starts_with("Atoms") || l.starts_with("Velocities") {
                section = "rows";
            }
            let id = l.split(' ').next().and_then(|t| t.parse::<u32>().ok());
            match (section, id) {
                ("rows", Some(id)) if id > 1 => None,
                _ if l == "64 atoms" => Some("1 atoms\n".to_string()),
                _ => Some(format!("{l}\n")),
            }
        })
        .collect();
    let path = d.path().join("n1.data");
    std::fs::write(&path, one).unwrap();
    let out = d.path().join("run");
    let r = jamflow(&[
        "md",
        s(&path),
        "--rate",
        "1e-2",
        "--zeta",
        "0.1",
        "--nu",
        "1",
        "--strain",
        "0.1",
        "-o",
        s(&out),
    ]);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&r.stdout),
        String::from_utf8_lossy(&r.stderr),
    );
    assert!(r.status.success(), "{stderr}");
    assert!(
        !stdout.contains("NaN") && !stderr.contains("NaN"),
        "{stdout}{stderr}"
    );
    assert!(
        stdout.contains("ledger residual = 0.00e0 (no shear work: W = 0)"),
        "{stdout}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["n"], 1);
    assert_eq!(v["ledger"]["work"], 0.0);
    assert_eq!(v["ledger"]["residual"], 0.0);
    // The ratio is undefined: `null`, documented, and no warning about it.
    assert!(v["ledger"]["relative_residual"].is_null(), "{v}");
    assert_eq!(v["warnings"], serde_json::json!([]));
}
