//! Dump inputs: rate inference from the tilts and a given rate checked against
//! them, the time step from `ITEM: TIME`, a data file checked against a
//! `radius` column, truncated or malformed dumps (errors naming file, frame and
//! line, no outputs); the output directory: a `jamflow md`/`qs` run's refused,
//! the outputs landing all or nothing.

use super::*;

/// A small MD dump of 4 frames of 6 atoms (9 header + 6 rows = 15 lines each),
/// 10 timesteps and a strain of 0.001 apart.
fn small_dump() -> String {
    dump_sheared_by(&[0.001; 3])
}

/// Frames of 6 atoms 10 timesteps apart, frame `k + 1` sheared by
/// `increments[k]` from frame `k`.
fn dump_sheared_by(increments: &[f64]) -> String {
    let mut sys = System::bidisperse(6, 0.5, 3).unwrap();
    for (k, v) in sys.vel.iter_mut().enumerate() {
        *v = Vec2::new(0.01 * k as f64, -0.02);
    }
    let mut s = String::new();
    write_frame(&mut s, &sys, 0, None);
    for (k, d) in increments.iter().enumerate() {
        sys.shear_affinely(*d);
        write_frame(&mut s, &sys, 10 * (k as u64 + 1), None);
    }
    s
}

#[test]
fn the_shear_rate_is_inferred_from_the_tilts_and_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let p = dir.join("small.dump");
    std::fs::write(&p, small_dump()).unwrap();
    // Inferred: strain per step over dt, 0.001 / (10 × 0.05); or given.
    let v = analyze_md_ok(dir, &p, &["--dt", "0.05"], "inferred");
    close("rate", v["rate"].as_f64().unwrap(), 0.002, 1e-9);
    assert_eq!(v["analyze"]["rate_source"], "inferred");
    let v = analyze_md_ok(dir, &p, &["--dt", "0.05", "--rate", "0.002"], "given");
    assert_eq!(v["rate"].as_f64(), Some(0.002));
    assert_eq!(v["analyze"]["rate_source"], "--rate");
    // One frame: nothing to infer from; --rate makes it analysable.
    let p = dir.join("one.dump");
    let one: String = small_dump()
        .lines()
        .take(15)
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&p, one).unwrap();
    expect_failure(
        dir,
        &p,
        &["a single frame: the shear rate cannot be inferred from the tilt; give --rate".into()],
    );
    analyze_md_ok(dir, &p, &["--dt", "0.05", "--rate", "0.002"], "one");
    // No strain between the first two frames: refused, naming frame 2 (line 16).
    let p = dir.join("still.dump");
    std::fs::write(&p, dump_sheared_by(&[0.0, 0.001, 0.001])).unwrap();
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:16:", p.display()),
            "no strain between the first two frames".into(),
        ],
    );
    // A rate that changes along the trajectory (frame 4) is refused, inferred
    // or given.
    let p = dir.join("changed.dump");
    std::fs::write(&p, dump_sheared_by(&[0.001, 0.001, 0.003])).unwrap();
    for args in [&["--dt", "0.05"][..], &["--dt", "0.05", "--rate", "0.002"]] {
        expect_failure_with(
            dir,
            &p,
            args,
            &[
                format!("{}:46:", p.display()),
                "frame 4".into(),
                "since the previous frame differs from 1e-4 (first two frames; relative tolerance 1e-6)".into(),
                "the shear rate changes along the trajectory".into(),
            ],
        );
    }
}

/// A given `--rate` is checked against the tilts' (strain per step over dt),
/// on the first two frames and every later pair; it alone sets the rate of a
/// box whose tilt never changes.
#[test]
fn a_given_rate_is_checked_against_the_tilts() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let p = dir.join("small.dump");
    std::fs::write(&p, small_dump()).unwrap();
    // The tilts give 0.002: the opposite sign, another rate, or a wrong --dt
    // (rate × dt is what the tilts measure) are refused on frame 2 (line 16).
    for (rate, dt) in [("-0.002", "0.05"), ("0.01", "0.05"), ("0.002", "0.1")] {
        expect_failure_with(
            dir,
            &p,
            &["--dt", dt, "--rate", rate],
            &[
                format!("{}:16:", p.display()),
                "frame 2".into(),
                format!(
                    "--rate {:e} disagrees with the shear rate",
                    rate.parse::<f64>().unwrap()
                ),
                "strain per step 1e-4 between the first two frames".into(),
                "relative tolerance 1e-6".into(),
            ],
        );
    }
    // Agreement to rounding is accepted, and the given value is used.
    let v = analyze_md_ok(
        dir,
        &p,
        &["--dt", "0.05", "--rate", "0.0020000000001"],
        "near",
    );
    assert_eq!(v["rate"].as_f64(), Some(0.0020000000001));
    // An unsheared box (the tilt never changes): --rate alone.
    let p = dir.join("unsheared.dump");
    std::fs::write(&p, dump_sheared_by(&[0.0; 3])).unwrap();
    let v = analyze_md_ok(dir, &p, &["--dt", "0.05", "--rate", "0.002"], "unsheared");
    assert_eq!(v["rate"].as_f64(), Some(0.002));
    assert_eq!(v["analyze"]["rate_source"], "--rate");
    // No tilt change between the first two frames but later: refused at frame 3
    // (line 31), also with --rate.
    let p = dir.join("still.dump");
    std::fs::write(&p, dump_sheared_by(&[0.0, 0.001, 0.001])).unwrap();
    expect_failure_with(
        dir,
        &p,
        &["--dt", "0.05", "--rate", "0.002"],
        &[
            format!("{}:31:", p.display()),
            "frame 3".into(),
            "the tilt did not change between the first two frames".into(),
        ],
    );
}

/// Writes a data file of the `small_dump` particles, after `edit`.
fn small_data(path: &Path, edit: impl FnOnce(&mut System)) {
    let mut sys = System::bidisperse(6, 0.5, 3).unwrap();
    edit(&mut sys);
    write_data(path, &sys, "analyze test").unwrap();
}

/// `--data` with a dump that has a `radius` column: checked against it per id
/// (atom count, types, radii to relative 1e-5), a mismatch refused.
#[test]
fn a_data_file_is_checked_against_the_radius_column() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let p = dir.join("small.dump");
    std::fs::write(&p, small_dump()).unwrap();
    let data = dir.join("x.data");
    let d = data.to_str().unwrap();
    let kind = System::bidisperse(6, 0.5, 3).unwrap().kind[0];
    type Edit = fn(&mut System);
    let cases: [(Edit, String); 3] = [
        (
            |s| *s = System::bidisperse(8, 0.5, 3).unwrap(),
            format!("6 atoms, the data file {d} has 8"),
        ),
        (
            |s| s.kind[0] = 3 - s.kind[0],
            format!("atom id 1 has type {kind} in the dump but {}", 3 - kind),
        ),
        (|s| s.radius[3] *= 1.001, "atom id 4 has radius".into()),
    ];
    for (edit, needle) in cases {
        small_data(&data, edit);
        expect_failure_with(
            dir,
            &p,
            &["--dt", "0.05", "--data", d],
            &[format!("{}:1:", p.display()), "frame 1".into(), needle],
        );
    }
    // Agreeing to rounding: accepted, the column's radii used.
    small_data(&data, |s| s.radius[3] *= 1.0 + 1e-7);
    let with = analyze_md_ok(dir, &p, &["--dt", "0.05", "--data", d], "with");
    let without = analyze_md_ok(dir, &p, &["--dt", "0.05"], "without");
    assert_eq!(
        with["analyze"]["radii"],
        format!("dump column radius, checked against the data file {d}")
    );
    assert_eq!(with["e_pot"], without["e_pot"]);
}

/// Every file of `dir` (name → bytes).
fn contents(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let bytes = std::fs::read(e.path()).unwrap_or_default();
            (e.file_name().to_string_lossy().into_owned(), bytes)
        })
        .collect()
}

/// `-o` into a `jamflow md` or `jamflow qs` run directory (finished, or with
/// only its streamed series) is refused before anything is written; an earlier
/// `analyze` output directory is replaced.
#[test]
fn a_run_directory_is_refused_as_output() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let data = dir.join("a.data");
    write_data(&data, &quenched(64, 0.84, 1), "analyze test").unwrap();
    let d = data.to_str().unwrap();
    let (md, qs) = (dir.join("md"), dir.join("qs"));
    ok(&jamflow(&[
        "md",
        d,
        "--rate",
        "1e-2",
        "--zeta",
        "0.1",
        "--nu",
        "1",
        "--strain",
        "0.02",
        "--dump-every",
        "10",
        "-o",
        md.to_str().unwrap(),
    ]));
    ok(&jamflow(&[
        "qs",
        d,
        "--steps",
        "3",
        "--dump-every",
        "1",
        "-o",
        qs.to_str().unwrap(),
    ]));
    let md_dump = md.join("traj.dump");
    let qs_dump = qs.join("traj.dump");
    let analyze_into = |out: &Path, mode: &str| {
        let dump = if mode == "md" { &md_dump } else { &qs_dump };
        jamflow(&[
            "analyze",
            dump.to_str().unwrap(),
            "--mode",
            mode,
            "--zeta",
            "0.1",
            "--data",
            d,
            "-o",
            out.to_str().unwrap(),
        ])
    };
    let refused = |out: &Path, mode: &str, held: &str| {
        let before = contents(out);
        let o = analyze_into(out, mode);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "must fail: {err}");
        assert!(
            err.contains("nothing written")
                && err.contains(&format!("holds a jamflow md or qs run ({held})")),
            "{err}"
        );
        assert!(
            contents(out) == before,
            "{}: the run's files changed",
            out.display()
        );
    };
    refused(&md, "md", "checkpoint.bin");
    refused(&qs, "qs", "checkpoint.bin");
    // A run killed before its first checkpoint: its streamed series marks it.
    for (run, series, mode) in [(&md, "timeseries.csv", "md"), (&qs, "steps.csv", "qs")] {
        std::fs::remove_file(run.join("checkpoint.bin")).unwrap();
        std::fs::remove_file(run.join("summary.json")).unwrap();
        refused(run, mode, series);
    }
    // A summary.json that analyze did not write.
    let other = dir.join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("summary.json"), "{\"eta\": 1.0}\n").unwrap();
    refused(&other, "md", "a summary.json that analyze did not write");
    // analyze's own earlier output is replaced.
    let out = dir.join("out");
    ok(&analyze_into(&out, "md"));
    assert_eq!(
        read_json(&out.join("summary.json"))["analyze"]["mode"],
        "md"
    );
    ok(&analyze_into(&out, "qs"));
    assert_eq!(
        read_json(&out.join("summary.json"))["analyze"]["mode"],
        "qs"
    );
}

/// A write that fails (here: `summary.json` cannot be replaced, being a
/// directory) leaves none of the outputs, nor a temporary.
#[test]
fn the_outputs_land_all_or_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let p = dir.join("small.dump");
    std::fs::write(&p, small_dump()).unwrap();
    let out = dir.join("out");
    std::fs::create_dir_all(out.join("summary.json")).unwrap();
    let o = analyze_md(dir, &p, &["--dt", "0.05"], "out");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "must fail: {err}");
    assert!(
        err.contains(&format!("writing the outputs to {} failed", out.display())),
        "{err}"
    );
    let left: Vec<String> = contents(&out).into_keys().collect();
    assert_eq!(left, ["summary.json"], "only the directory that was there");
}

/// Writes `lines` to `path` with token `col` (space-separated) of line `row`
/// (0-based; atom 4's row of frame 2 in the test below) replaced by `value`.
fn write_with_token(path: &Path, lines: &[&str], row: usize, col: usize, value: &str) {
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let mut tok: Vec<&str> = lines[row].split(' ').collect();
    assert_eq!(tok[0], "4", "test setup: the row of atom 4");
    tok[col] = value;
    out[row] = tok.join(" ");
    std::fs::write(path, out.join("\n") + "\n").unwrap();
}

/// Runs `analyze DUMP --mode md ARGS -o DIR/NAME`.
fn analyze_md(dir: &Path, dump: &Path, args: &[&str], name: &str) -> std::process::Output {
    let out = dir.join(name);
    let mut argv = vec!["analyze", dump.to_str().unwrap(), "--mode", "md"];
    argv.extend_from_slice(args);
    argv.extend(["-o", out.to_str().unwrap()]);
    jamflow(&argv)
}

/// [`analyze_md`] succeeds; its summary.json.
fn analyze_md_ok(dir: &Path, dump: &Path, args: &[&str], name: &str) -> Value {
    ok(&analyze_md(dir, dump, args, name));
    read_json(&dir.join(name).join("summary.json"))
}

/// `analyze --mode md --dt 0.05` of `dump` fails naming every needle.
fn expect_failure(dir: &Path, dump: &Path, needles: &[String]) {
    expect_failure_with(dir, dump, &["--dt", "0.05"], needles)
}

fn expect_failure_with(dir: &Path, dump: &Path, args: &[&str], needles: &[String]) {
    let out = dir.join("out");
    let o = analyze_md(dir, dump, args, "out");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "must fail: {err}");
    for n in needles {
        assert!(err.contains(n.as_str()), "`{n}` missing in: {err}");
    }
    assert!(!out.exists(), "no output may be written");
}

#[test]
fn truncated_and_malformed_dumps_name_file_frame_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let text = small_dump();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 60);

    // Truncated inside the atom rows of frame 3 (lines 31..45): 40 lines kept.
    let p = dir.join("cut.dump");
    let cut: String = lines[..40].iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(&p, cut).unwrap();
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:40:", p.display()),
            "frame 3".into(),
            "truncated".into(),
        ],
    );

    // A malformed velocity in frame 2, row of atom 4 (line 15 + 9 + 4 = 28).
    let p = dir.join("bad.dump");
    write_with_token(&p, &lines, 27, 5, "0.0.3"); // vx
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:28:", p.display()),
            "frame 2".into(),
            "vx".into(),
            "0.0.3".into(),
        ],
    );

    // One byte that is not UTF-8 in the same row: named with its line and frame.
    let p = dir.join("bad8.dump");
    let mut bytes = Vec::new();
    for (k, l) in lines.iter().enumerate() {
        bytes.extend_from_slice(l.as_bytes());
        if k == 27 {
            bytes.push(0xff);
        }
        bytes.push(b'\n');
    }
    std::fs::write(&p, bytes).unwrap();
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:28:", p.display()),
            "frame 2".into(),
            "invalid UTF-8".into(),
        ],
    );

    // A coordinate so far outside the box that f64 cannot wrap it (frame 2,
    // atom 4): refused, naming the frame (by the line of its `ITEM: TIMESTEP`).
    let p = dir.join("far.dump");
    write_with_token(&p, &lines, 27, 3, "8e17"); // y (columns: id type x y z vx vy vz radius)
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:16:", p.display()),
            "frame 2".into(),
            "position y".into(),
            "box lengths".into(),
        ],
    );

    // A frame whose atom count differs (frame 4 has an atom fewer): named by the
    // line of its `ITEM: TIMESTEP`.
    let p = dir.join("short.dump");
    let mut s: Vec<String> = lines[..45].iter().map(|l| l.to_string()).collect();
    s.extend(lines[45..].iter().map(|l| l.to_string()));
    s[48] = "5".into(); // NUMBER OF ATOMS of frame 4
    s.remove(59);
    std::fs::write(&p, s.join("\n") + "\n").unwrap();
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:46:", p.display()),
            "frame 4".into(),
            "5 atoms".into(),
        ],
    );

    // A valid dump passes (and the rate is inferred from --dt).
    let p = dir.join("good.dump");
    std::fs::write(&p, &text).unwrap();
    let v = analyze_md_ok(dir, &p, &["--dt", "0.05"], "good");
    close(
        "rate",
        v["rate"].as_f64().unwrap(),
        0.001 / (10.0 * 0.05),
        1e-9,
    );
    assert_eq!(v["analyze"]["dt_source"], "--dt");

    // Without ITEM: TIME and without --dt the time step is unknown: refused
    // (not guessed), naming the first frame — also when --rate is given.
    for args in [&[][..], &["--rate", "0.002"][..]] {
        expect_failure_with(
            dir,
            &p,
            args,
            &[
                format!("{}:1:", p.display()),
                "no ITEM: TIME".into(),
                "--dt".into(),
            ],
        );
    }
}

#[test]
fn the_time_step_comes_from_item_time_and_is_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // The frames of small_dump timed with dt = 0.02 (LAMMPS's `time yes`).
    let timed = |dt: f64, bad: Option<(u64, f64)>| -> String {
        let mut out = String::new();
        let mut k = 0u64;
        for frame in small_dump().split_inclusive("ITEM: TIMESTEP\n") {
            if frame.ends_with("ITEM: TIMESTEP\n") {
                let t = match bad {
                    Some((at, t)) if at == k => t,
                    _ => 10.0 * k as f64 * dt,
                };
                let head = frame.strip_suffix("ITEM: TIMESTEP\n").unwrap();
                out.push_str(&format!("{head}ITEM: TIME\n{t:?}\nITEM: TIMESTEP\n"));
                k += 1;
            } else {
                out.push_str(frame);
            }
        }
        out
    };
    let p = dir.join("timed.dump");
    std::fs::write(&p, timed(0.02, None)).unwrap();
    let v = analyze_md_ok(dir, &p, &[], "timed");
    close(
        "rate",
        v["rate"].as_f64().unwrap(),
        0.001 / (10.0 * 0.02),
        1e-9,
    );
    assert_eq!(v["analyze"]["dt_source"], "ITEM: TIME");
    close("dt", v["analyze"]["dt"].as_f64().unwrap(), 0.02, 1e-12);
    // A --dt that disagrees with the times is refused, naming frame 2 (line 18:
    // frames of 17 lines); one that agrees is accepted.
    expect_failure(
        dir,
        &p,
        &[format!("{}:18:", p.display()), "--dt 0.05 disagrees".into()],
    );
    let v = analyze_md_ok(dir, &p, &["--dt", "0.02"], "timed2");
    assert_eq!(v["analyze"]["dt_source"], "ITEM: TIME");
    // ζ is not in a dump either: without --zeta, ζ = 1 with a warning.
    for (zeta, warned) in [(None, true), (Some("0.1"), false)] {
        let out = dir.join("zeta");
        let args: Vec<&str> = zeta.map(|z| ["--zeta", z]).into_iter().flatten().collect();
        let o = analyze_md(dir, &p, &args, "zeta");
        ok(&o);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            err.contains("no --zeta given, ζ = 1 assumed"),
            warned,
            "{err}"
        );
        let z = read_json(&out.join("summary.json"))["zeta"].as_f64();
        assert_eq!(z, Some(zeta.map_or(1.0, |z| z.parse().unwrap())));
        std::fs::remove_dir_all(&out).unwrap();
    }
    // A time step that changes along the trajectory (frame 3's time) is refused.
    let p = dir.join("changed.dump");
    std::fs::write(&p, timed(0.02, Some((2, 0.5)))).unwrap();
    expect_failure_with(
        dir,
        &p,
        &[],
        &[
            format!("{}:35:", p.display()),
            "frame 3".into(),
            "time step changed".into(),
        ],
    );
    // Times in some frames only.
    let p = dir.join("mixed.dump");
    let t = timed(0.02, None);
    let cut = t.rfind("ITEM: TIME\n").unwrap();
    let mixed = format!(
        "{}{}",
        &t[..cut],
        &t[cut..].replacen("ITEM: TIME\n0.6\n", "", 1)
    );
    assert!(mixed.len() < t.len());
    std::fs::write(&p, mixed).unwrap();
    expect_failure_with(
        dir,
        &p,
        &[],
        &[
            "frame 4".into(),
            "has no ITEM: TIME and the first frame has one".into(),
        ],
    );
}
