//! Live differential tests against LAMMPS and ASE, run when the tools are present
//! (`bash reference/setup.sh` installs them; see `tests/common/mod.rs` for how they
//! are found). Without them the tests print `SKIPPED: …` and return, or fail when
//! `CI` is set.
//!
//! - `live_decks_match_jamflow_and_golden`: reruns LAMMPS decks (a) and (b) and the
//!   ASE pair script on a subset of the golden inputs in a temporary directory,
//!   compares the fresh output with jamflow (the tolerances of
//!   `tests/golden_static.rs`) and with the stored golden values (tool drift:
//!   the same installation reproduces them to ≤ 1e−12 relative, in practice bit for
//!   bit); the regenerated table must have the recorded sha256.
//! - `live_readback_of_jamflow_files`: writes sheared configurations with jamflow
//!   (data file, text dump, extended XYZ); LAMMPS `read_data`s the data file and
//!   `read_dump`s the dump (`box yes`), printing its box and positions back; ASE
//!   reads the extended XYZ and the dump. Box and positions must agree with
//!   jamflow's (modulo lattice vectors), and ASE's overlapping pairs must be
//!   jamflow's contact set.

mod common;

use common::static_ref::{
    compare_case, compare_pair_distances, compare_pairs, json_f64, load_case, parse_ase_pairs,
    parse_energy, parse_granular, parse_keys, parse_local_pairs, Case, EPS,
};
use common::{run_ok, Tools};
use jamflow::geometry::Vec2;
use jamflow::io::data::write_data;
use jamflow::io::dump::write_frame;
use jamflow::io::xyz::write_extxyz_string;
use jamflow::potential::{evaluate, Harmonic, Pairs};
use jamflow::System;
use std::path::Path;
use std::process::Command;

/// Golden cases rerun live: tiny boxes, both tilt signs, huge and negative
/// strains, self-images, exact contacts.
const LIVE_CASES: &[&str] = &[
    "n2_phi0.90_strain0.3",
    "n4_phi0.90_strain-0.2",
    "n64_phi0.90_strain100000.25",
    "n256_phi0.88_strain-3.75",
    "hand_edges_tilt_plus_half",
    "hand_exact_contacts",
    "hand_self_image",
];

fn static_dir() -> std::path::PathBuf {
    common::repo_root().join("reference/static")
}

fn lmp(tools: &Tools, deck: &str, vars: &[(&str, &Path)], extra: &[(&str, String)]) -> String {
    let mut cmd = Command::new(&tools.lmp);
    cmd.arg("-in")
        .arg(static_dir().join(deck))
        .args(["-log", "none", "-nocite", "-screen", "none"]);
    for (k, v) in vars {
        cmd.arg("-var").arg(k).arg(v);
    }
    for (k, v) in extra {
        cmd.arg("-var").arg(k).arg(v);
    }
    run_ok(&mut cmd)
}

fn ase_report(
    tools: &Tools,
    file: &Path,
    format: &str,
    extra: &[&std::ffi::OsStr],
) -> serde_json::Value {
    let out = run_ok(
        Command::new(&tools.python)
            .arg(static_dir().join("ase_static.py"))
            .arg(file)
            .args(["--format", format, "--pairs"])
            .args(extra),
    );
    serde_json::from_str(&out).expect("ase_static.py prints JSON")
}

/// `p` with `.suffix` appended (case names contain dots, so no `with_extension`).
fn suffixed(p: &Path, suffix: &str) -> std::path::PathBuf {
    let mut s = p.as_os_str().to_owned();
    s.push(".");
    s.push(suffix);
    s.into()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Relative drift of fresh LAMMPS/ASE output against the golden case.
fn drift(golden: &Case, fresh: &Case) -> Result<String, String> {
    let (g, f) = (&golden.granular, &fresh.granular);
    let f_scale = g
        .force
        .iter()
        .map(|v| v.norm())
        .fold(f64::MIN_POSITIVE, f64::max);
    let df = g
        .force
        .iter()
        .zip(&f.force)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max)
        / f_scale;
    let p_scale =
        g.p.iter()
            .map(|x| x.abs())
            .fold(f64::MIN_POSITIVE, f64::max);
    let dp =
        g.p.iter()
            .zip(&f.p)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / p_scale;
    let de = (golden.table_energy - fresh.table_energy).abs()
        / golden.table_energy.abs().max(f64::MIN_POSITIVE);
    let same_contacts = g.contact == f.contact;
    let same_pairs = golden.ase.len() == fresh.ase.len()
        && golden.ase.iter().zip(&fresh.ase).all(|(a, b)| {
            a.id_i == b.id_i
                && a.id_j == b.id_j
                && a.shift == b.shift
                && (a.d - b.d).abs() <= 1e-12 * a.d
        });
    let line = format!(
        "drift vs golden: forces {df:.1e}, virial {dp:.1e}, table energy {de:.1e}, \
         contact/atom {}, ASE pairs {}",
        if same_contacts { "same" } else { "DIFFERENT" },
        if same_pairs { "same" } else { "DIFFERENT" }
    );
    if df <= 1e-12 && dp <= 1e-12 && de <= 1e-12 && same_contacts && same_pairs {
        Ok(line)
    } else {
        Err(line)
    }
}

#[test]
fn live_decks_match_jamflow_and_golden() {
    let Some(tools) = common::require_tools("live_decks_match_jamflow_and_golden") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let golden_root = common::repo_root().join("golden/static");
    let first = load_case(&golden_root.join(LIVE_CASES[0])).expect("golden case loads");
    let table_prov = &first.provenance["table"];
    let table = tmp.path().join("harmonic.table");
    let digest = run_ok(
        Command::new(&tools.python)
            .arg(static_dir().join("make_table.py"))
            .arg(&table)
            .args(["--n", &first.table.n.to_string()])
            .args(["--inner-fraction", &first.table.inner_fraction.to_string()]),
    );
    assert_eq!(
        digest.trim(),
        table_prov["sha256"].as_str().unwrap(),
        "make_table.py no longer reproduces the table recorded in the goldens"
    );
    let mut failures = Vec::new();
    for &name in LIVE_CASES {
        let golden = load_case(&golden_root.join(name)).expect("golden case loads");
        let data = golden.dir.join("input.data");
        let out_g = tmp.path().join(format!("{name}.granular"));
        let out_t = tmp.path().join(format!("{name}.table"));
        lmp(
            &tools,
            "in.granular.lmp",
            &[("data", &data), ("out", &out_g)],
            &[],
        );
        lmp(
            &tools,
            "in.table.lmp",
            &[("data", &data), ("out", &out_t), ("table", &table)],
            &[("ntab", golden.table.n.to_string())],
        );
        let ase = ase_report(&tools, &data, "data", &[]);
        let mut fresh = Case {
            name: name.to_string(),
            dir: golden.dir.clone(),
            sys: golden.sys.clone(),
            granular: parse_granular(
                &read(&suffixed(&out_g, "forces.dump")),
                &read(&suffixed(&out_g, "virial.txt")),
            )
            .expect("fresh granular output parses"),
            table_energy: parse_energy(&read(&suffixed(&out_t, "energy.txt")))
                .expect("fresh energy parses"),
            ase: parse_ase_pairs(&ase).expect("fresh ASE pairs parse"),
            table: golden.table,
            provenance: serde_json::Value::Null,
        };
        fresh.name = name.to_string();
        let rep = compare_case(
            name,
            &fresh.sys,
            &fresh.granular,
            fresh.table_energy,
            fresh.table,
            &fresh.ase,
            Vec2::zeros(),
            0.0,
        );
        println!("live {}", rep.summary);
        failures.extend(rep.failures);
        match drift(&golden, &fresh) {
            Ok(line) => println!("live {name:<30} {line}"),
            Err(line) => failures.push(format!("{name}: tool drift: {line}")),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// `|a − b|` modulo the lattice of `sys`.
fn lattice_distance(sys: &System, a: Vec2, b: Vec2) -> f64 {
    sys.cell.minimum_image(a - b).norm()
}

/// Positions `id x y …` (sorted by id) of a LAMMPS `write_dump` file.
fn dump_positions(text: &str) -> Vec<Vec2> {
    let atoms = text.split("ITEM: ATOMS").nth(1).expect("ATOMS section");
    let mut rows: Vec<(u32, Vec2)> = atoms
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let t: Vec<&str> = l.split_whitespace().collect();
            (
                t[0].parse().unwrap(),
                Vec2::new(t[2].parse().unwrap(), t[3].parse().unwrap()),
            )
        })
        .collect();
    rows.sort_by_key(|r| r.0);
    rows.into_iter().map(|r| r.1).collect()
}

fn json_vec2s(v: &serde_json::Value) -> Vec<Vec2> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| Vec2::new(json_f64(&p[0]).unwrap(), json_f64(&p[1]).unwrap()))
        .collect()
}

fn json_cell(v: &serde_json::Value) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for (r, row) in v.as_array().unwrap().iter().enumerate() {
        for (k, x) in row.as_array().unwrap().iter().enumerate() {
            c[r][k] = json_f64(x).unwrap();
        }
    }
    c
}

#[test]
fn live_readback_of_jamflow_files() {
    let Some(tools) = common::require_tools("live_readback_of_jamflow_files") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    // Positive and negative tilt, tilt exactly −L/2 (γ = ½), a huge strain, a tiny box.
    for (k, &(n, phi, seed, strain)) in [
        (64usize, 0.85, 11u64, 0.37),
        (64, 0.85, 12, -0.23),
        (16, 0.84, 13, 0.5),
        (64, 0.88, 14, 1e6 + 0.25),
        (4, 0.9, 15, -0.41),
    ]
    .iter()
    .enumerate()
    {
        let mut sys = System::bidisperse(n, phi, seed).unwrap();
        sys.shear_affinely(strain);
        let (l, t) = (sys.cell.side(), sys.cell.tilt());
        let dr = 4.0 * EPS * (l + t.abs());
        let tag = format!("case {k} (N = {n}, γ = {strain}, L = {l}, t = {t})");
        let data = tmp.path().join(format!("c{k}.data"));
        let dump = tmp.path().join(format!("c{k}.dump"));
        let xyz = tmp.path().join(format!("c{k}.extxyz"));
        write_data(
            &data,
            &sys,
            "LAMMPS data file (jamflow live_static read-back)",
        )
        .unwrap();
        let mut frame = String::new();
        write_frame(&mut frame, &sys, 0, Some(0.25)); // timed, as `jamflow md` writes
        std::fs::write(&dump, frame).unwrap();
        std::fs::write(&xyz, write_extxyz_string(&sys)).unwrap();
        let ev = evaluate(&sys, Pairs::AllImages, Harmonic::default(), true);

        // LAMMPS: read_data, then read_dump ... box yes.
        let out = tmp.path().join(format!("c{k}"));
        lmp(
            &tools,
            "in.readback.lmp",
            &[("data", &data), ("dump", &dump), ("out", &out)],
            &[],
        );
        for (stage, ext) in [("read_data", "data"), ("read_dump", "dump")] {
            let b = parse_keys(&read(&suffixed(&out, &format!("{ext}.box")))).unwrap();
            let tol = if stage == "read_data" { 0.0 } else { dr };
            let want = [
                ("xlo", 0.0),
                ("xhi", l),
                ("ylo", 0.0),
                ("yhi", l),
                ("xy", t),
            ];
            for (key, w) in want {
                if !((b[key] - w).abs() <= tol) {
                    failures.push(format!(
                        "{tag}: LAMMPS {stage} box {key} = {} (jamflow {w}, tol {tol:e})",
                        b[key]
                    ));
                }
            }
            let pos = dump_positions(&read(&suffixed(&out, &format!("{ext}.dump"))));
            assert_eq!(pos.len(), n, "{tag}: LAMMPS {stage} atoms");
            let worst = (0..n)
                .map(|i| lattice_distance(&sys, pos[i], sys.pos[i]))
                .fold(0.0, f64::max);
            println!(
                "{tag}: LAMMPS {stage}: positions within {worst:.1e} of jamflow's (mod lattice)"
            );
            if !(worst <= dr) {
                failures.push(format!(
                    "{tag}: LAMMPS {stage} positions differ by {worst:e} > {dr:e} (mod lattice)"
                ));
            }
        }

        // LAMMPS's contact pairs of the state it read from the dump.
        let lmp_pairs = parse_local_pairs(&read(&suffixed(&out, "pairs")))
            .map_err(|e| format!("{tag}: LAMMPS pairs file: {e}"))
            .unwrap();
        match compare_pair_distances(&sys, &ev, &lmp_pairs) {
            Ok(w) => println!(
                "{tag}: LAMMPS pair/local: the same {} contact pairs, distances within {w:.1e}",
                lmp_pairs.len()
            ),
            Err(e) => failures.push(format!("{tag}: LAMMPS contact pairs: {e}")),
        }
        if lmp_pairs.len() != ev.contacts as usize {
            failures.push(format!(
                "{tag}: LAMMPS lists {} contacts, jamflow {}",
                lmp_pairs.len(),
                ev.contacts
            ));
        }

        // ASE: extended XYZ (exact) and the text dump (radii from the data file).
        let x = ase_report(&tools, &xyz, "extxyz", &[]);
        let cell = json_cell(&x["cell"]);
        if cell != [[l, 0.0, 0.0], [t, l, 0.0], [0.0, 0.0, 1.0]] {
            failures.push(format!("{tag}: ASE extxyz cell {cell:?}"));
        }
        let pos = json_vec2s(&x["positions"]);
        if pos != sys.pos {
            failures.push(format!("{tag}: ASE extxyz positions differ from jamflow's"));
        }
        let radii: Vec<f64> = x["radii"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| json_f64(r).unwrap())
            .collect();
        if radii != sys.radius {
            failures.push(format!("{tag}: ASE extxyz radii differ"));
        }
        match compare_pairs(&sys, &ev, &parse_ase_pairs(&x).unwrap()) {
            Ok(_) => {}
            Err(e) => failures.push(format!("{tag}: ASE (extxyz) pairs: {e}")),
        }

        let d = ase_report(
            &tools,
            &dump,
            "lammps-dump-text",
            &[std::ffi::OsStr::new("--radii-from"), data.as_os_str()],
        );
        let cell = json_cell(&d["cell"]);
        let want = [[l, 0.0, 0.0], [t, l, 0.0], [0.0, 0.0, 1.0]];
        let cell_dev = (0..3)
            .flat_map(|r| (0..3).map(move |c| (r, c)))
            .map(|(r, c)| (cell[r][c] - want[r][c]).abs())
            .fold(0.0, f64::max);
        if !(cell_dev <= dr) {
            failures.push(format!("{tag}: ASE dump cell {cell:?} (jamflow {want:?})"));
        }
        let pos = json_vec2s(&d["positions"]);
        let worst = (0..n)
            .map(|i| lattice_distance(&sys, pos[i], sys.pos[i]))
            .fold(0.0, f64::max);
        if !(worst <= dr) {
            failures.push(format!("{tag}: ASE dump positions differ by {worst:e}"));
        }
        match compare_pairs(&sys, &ev, &parse_ase_pairs(&d).unwrap()) {
            Ok(_) => {}
            Err(e) => failures.push(format!("{tag}: ASE (dump) pairs: {e}")),
        }
        println!(
            "{tag}: ASE extxyz exact, dump cell within {cell_dev:.1e}, positions within {worst:.1e}; \
             {} contacts = ASE's",
            ev.contacts
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
