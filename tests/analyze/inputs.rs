//! Dump inputs: rate inference from the tilts, the time step from
//! `ITEM: TIME`, and truncated or malformed dumps (errors naming file, frame and
//! line, no outputs).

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
    let v = analyze_md_ok(dir, &p, &["--dt", "0.05", "--rate", "0.003"], "given");
    assert_eq!(v["rate"].as_f64(), Some(0.003));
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
    // A rate that changes along the trajectory (frame 4) is refused when
    // inferred, and accepted when given (the given rate is the model's).
    let p = dir.join("changed.dump");
    std::fs::write(&p, dump_sheared_by(&[0.001, 0.001, 0.003])).unwrap();
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:46:", p.display()),
            "frame 4".into(),
            "since the previous frame differs from 1e-4 (first two frames)".into(),
        ],
    );
    analyze_md_ok(dir, &p, &["--dt", "0.05", "--rate", "0.002"], "changed");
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
