//! `jamflow reproduce --preset tiny` end to end (seconds): every figure as PNG,
//! SVG and CSV, the table in markdown and CSV, `report.md`; finite values; η/ζ
//! rising with φ; results bitwise independent of the number of worker threads;
//! a rerun skips finished jobs; an insta snapshot of the table guards the numbers;
//! jobs whose summaries carry warnings are listed in `report.md`; damaged job
//! outputs (another job's summary, no η, a negative η or η_QS, a short
//! histogram row, a histogram cut short or missing a row, an overflowing
//! error bar) and job directories left by an older plan (a QS job without the
//! transient, an MD job at another φ) stop the report with the file, the job and
//! the field named and the advice to remove the job directory, never a panic or
//! a hang; `report.md` states its definitions and both QS-LF pair sets;
//! a failing job stops the study with its name and leaves finished jobs intact;
//! an unfinished job (checkpoint, no `summary.json`: what an interrupted run
//! leaves) is resumed, not skipped, and ends bit for bit as an uninterrupted one;
//! `--report-only` reports a complete study exactly as the study did, and an
//! incomplete one from its finished jobs, listing the others; QS jobs with
//! unconverged steps are listed in `report.md` with their stop reasons;
//! `--lf-gap` reaches every LF job, the report and `study.json`, and a study
//! of one gap is not continued with another; a study directory whose name is
//! not UTF-8 runs like any other; the `jamflow init` command in a
//! starting configuration's title remakes it byte for byte.

use jamflow::reproduce::{report_only, run_study, Kind, Plan, Preset};
use std::path::Path;

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn tiny_study_is_complete_deterministic_and_resumable() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let rep = run_study(&Plan::new(Preset::Tiny), a.path(), 1, 1).unwrap();
    run_study(&Plan::new(Preset::Tiny), b.path(), 2, 1).unwrap();

    // Files and columns.
    assert!(rep.figures.len() >= 7, "{:?}", rep.figures);
    for stem in &rep.figures {
        for ext in ["png", "svg", "csv"] {
            let p = a.path().join(format!("{stem}.{ext}"));
            assert!(
                p.metadata().map(|m| m.len() > 100).unwrap_or(false),
                "{} missing or empty",
                p.display()
            );
        }
        let csv = read(&a.path().join(format!("{stem}.csv")));
        assert_eq!(csv.lines().next(), Some("series,x,y,err"));
        assert!(csv.lines().count() > 2, "{stem}.csv has data");
    }
    for f in ["table.md", "table.csv", "report.md"] {
        assert!(a.path().join(f).exists(), "{f}");
    }
    let table_csv = read(&a.path().join("table.csv"));
    assert!(table_csv.starts_with("quantity,value,error,paper,deviation"));

    // Finite values everywhere in the table rows that have a value.
    for r in &rep.rows {
        if let Some(e) = r.jamflow {
            assert!(e.value.is_finite(), "{}: {}", r.quantity, e.value);
        }
    }
    // η/ζ rises with φ (MD ν = 1 and QS ν = 1).
    let fig1 = read(&a.path().join("fig1_eta_phi.csv"));
    for series in ["\"MD ν = 1\"", "\"QS ν = 1\""] {
        let ys: Vec<f64> = fig1
            .lines()
            .filter(|l| l.starts_with(&format!("{series},")))
            .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
            .collect();
        assert_eq!(ys.len(), Plan::new(Preset::Tiny).phis.len());
        assert!(ys.windows(2).all(|w| w[1] > w[0]), "{series}: {ys:?}");
    }

    // Bitwise independent of --jobs.
    for f in [
        "table.md",
        "table.csv",
        "fig1_eta_phi.csv",
        "fig2a_flow_curves.csv",
        "fig3_pdelta_phi0820.csv",
    ] {
        assert_eq!(
            read(&a.path().join(f)),
            read(&b.path().join(f)),
            "{f} differs between 1 and 2 workers"
        );
    }

    // A rerun skips every finished job and gives the same table.
    let before = std::fs::metadata(a.path().join("jobs/qs_phi0.7800/summary.json"))
        .unwrap()
        .modified()
        .unwrap();
    run_study(&Plan::new(Preset::Tiny), a.path(), 2, 1).unwrap();
    let after = std::fs::metadata(a.path().join("jobs/qs_phi0.7800/summary.json"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after, "finished job was rerun");
    assert!(!read(&a.path().join("report.md")).contains("## Warnings"));

    // Each starting configuration's title names the `jamflow init` command
    // that makes it: that command writes the same file below the title.
    for name in ["phi_0.8000.data", "phi_0.8200_r1.data"] {
        let cfg = read(&a.path().join("configs").join(name));
        let (title, body) = cfg.split_once('\n').unwrap();
        let cmd = title
            .split_once("reproduce: ")
            .and_then(|(_, r)| r.split_once(';'))
            .map(|(c, _)| c)
            .unwrap_or_else(|| panic!("{name}: no init command in {title:?}"));
        let out = a.path().join("by_hand.data");
        let st = std::process::Command::new(env!("CARGO_BIN_EXE_jamflow"))
            .args(cmd.split_whitespace())
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{cmd}: {}",
            String::from_utf8_lossy(&st.stderr)
        );
        let by_hand = read(&out);
        assert_eq!(
            by_hand.split_once('\n').unwrap().1,
            body,
            "{name} vs `{cmd}`"
        );
    }

    insta::assert_snapshot!("tiny_table", read(&a.path().join("table.md")));
    let report = read(&a.path().join("report.md"));
    for needle in [
        "## Definitions",
        "the pairs MD LF damps (`jamflow md --lf --lf-gap 0.1`)",
        "first 0.01 of strain (20 steps",
        "φ_c fixed at 0.843",
    ] {
        assert!(report.contains(needle), "report.md lacks `{needle}`");
    }
    let table = read(&a.path().join("table.md"));
    for needle in [
        "η_QS,LF / η_MD,LF, S = pairs with gap < 0.1",
        "η_QS,LF / η_MD,LF, S = pairs overlapping after the affine move",
        "Z, QS after the affine move",
        "collapse σ_MD / (η_QS(ν) γ̇^ν), ν = 4/3",
    ] {
        assert!(table.contains(needle), "table.md lacks `{needle}`");
    }

    // A job whose summary flags itself (an energy ledger that does not close)
    // is listed in the report.
    let job = a
        .path()
        .join("jobs/md_nu1_phi0.8000_zeta0.1_rate1e-2/summary.json");
    let mut v: serde_json::Value = serde_json::from_str(&read(&job)).unwrap();
    v["warnings"] = serde_json::json!(["the energy ledger does not close: test"]);
    std::fs::write(&job, serde_json::to_string(&v).unwrap()).unwrap();
    run_study(&Plan::new(Preset::Tiny), a.path(), 2, 1).unwrap();
    let report = read(&a.path().join("report.md"));
    assert!(
        report.contains("## Warnings")
            && report.contains(
                "- `md_nu1_phi0.8000_zeta0.1_rate1e-2`: the energy ledger does not close: test"
            ),
        "{report}"
    );
}

#[test]
fn a_failing_job_stops_the_study_with_its_name_and_keeps_the_finished_ones() {
    let a = tempfile::tempdir().unwrap();
    // A malformed starting configuration at one φ of a study of this preset
    // and seed (configs that exist are reused).
    std::fs::create_dir_all(a.path().join("configs")).unwrap();
    std::fs::write(
        a.path().join("study.json"),
        "{\"preset\": \"tiny\", \"seed\": 1}\n",
    )
    .unwrap();
    std::fs::write(
        a.path().join("configs/phi_0.8200.data"),
        "not a data file\n",
    )
    .unwrap();
    let err = run_study(&Plan::new(Preset::Tiny), a.path(), 2, 1).unwrap_err();
    let msg = format!("{err:#}");
    assert!(msg.contains("phi0.8200"), "the error names the job: {msg}");
    assert!(msg.contains("phi_0.8200.data"), "and the file: {msg}");
    assert!(
        !a.path().join("table.md").exists(),
        "no report from a failed study"
    );
    // Jobs that finished before the failure stay complete and readable; the
    // study stopped before running everything.
    let mut done = 0;
    for e in std::fs::read_dir(a.path().join("jobs")).unwrap() {
        let s = e.unwrap().path().join("summary.json");
        if s.exists() {
            let v: serde_json::Value = serde_json::from_str(&read(&s)).unwrap();
            assert!(v.is_object(), "{}", s.display());
            done += 1;
        }
    }
    eprintln!("{done} jobs had finished before the failure stopped the study");
    assert!(done < Plan::new(Preset::Tiny).jobs().len());
}

#[test]
fn an_unfinished_job_is_resumed_bit_for_bit_not_skipped() {
    let a = tempfile::tempdir().unwrap();
    run_study(&Plan::new(Preset::Tiny), a.path(), 2, 1).unwrap();
    let plan = Plan::new(Preset::Tiny);
    let jobs = plan.jobs();
    let qs = jobs
        .iter()
        .find(|j| matches!(j.kind, Kind::Qs { .. }))
        .unwrap();
    let md = jobs
        .iter()
        .find(|j| matches!(j.kind, Kind::Md { .. }))
        .unwrap();
    let mut expected = Vec::new();
    for (job, files, cut) in [
        (
            qs,
            &["steps.csv", "p_delta_y.csv", "summary.json"][..],
            "--steps=",
        ),
        (md, &["timeseries.csv", "p_delta_y.csv"][..], "--strain="),
    ] {
        let jd = a.path().join("jobs").join(&job.name);
        for f in files {
            expected.push((jd.join(f), read(&jd.join(f))));
        }
        // The state an interrupted run leaves: the job's own command run to half
        // its length (checkpoint and state files), without summary.json.
        std::fs::remove_dir_all(&jd).unwrap();
        let args: Vec<std::ffi::OsString> = job
            .args(&plan, a.path())
            .into_iter()
            .map(|x| match x.to_str().and_then(|x| x.strip_prefix(cut)) {
                Some(v) if cut == "--steps=" => {
                    format!("{cut}{}", v.parse::<u64>().unwrap() / 2).into()
                }
                Some(v) => format!("{cut}{}", v.parse::<f64>().unwrap() / 2.0).into(),
                None => x,
            })
            .collect();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_jamflow"))
            .args(&args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::remove_file(jd.join("summary.json")).unwrap();
        assert!(jd.join("checkpoint.bin").exists());
    }
    run_study(&Plan::new(Preset::Tiny), a.path(), 2, 1).unwrap();
    for (path, before) in expected {
        assert_eq!(
            read(&path),
            before,
            "{} differs after the resume",
            path.display()
        );
    }
}

/// A study directory whose name is not UTF-8 (Linux file names are bytes):
/// every job gets its paths intact, the study ends as one in any other
/// directory (the same table), and `report.md` lists the commands lossily.
#[cfg(unix)]
#[test]
fn a_study_in_a_directory_whose_name_is_not_utf8_runs_like_any_other() {
    use std::os::unix::ffi::OsStrExt;
    let base = tempfile::tempdir().unwrap();
    let (plain, odd) = (
        base.path().join("rdir"),
        base.path().join(std::ffi::OsStr::from_bytes(b"rdir\xff")),
    );
    run_study(&Plan::new(Preset::Tiny), &plain, 2, 1).unwrap();
    run_study(&Plan::new(Preset::Tiny), &odd, 2, 1).unwrap();
    assert_eq!(read(&odd.join("table.md")), read(&plain.join("table.md")));
    for j in Plan::new(Preset::Tiny).jobs() {
        assert!(odd.join("jobs").join(&j.name).join("summary.json").exists());
    }
    assert!(read(&odd.join("report.md")).contains("rdir\u{FFFD}/configs/"));
    // The command line too, with nothing left behind by a failure.
    let cli = base.path().join(std::ffi::OsStr::from_bytes(b"cli\xfe"));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .args(["reproduce", "--preset", "tiny", "-o"])
        .arg(&cli)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read(&cli.join("table.md")), read(&plain.join("table.md")));
}

/// Copies the directory tree `from` to `to`.
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}

#[test]
fn damaged_job_outputs_stop_the_report_with_the_file_named() {
    let base = tempfile::tempdir().unwrap();
    run_study(&Plan::new(Preset::Tiny), base.path(), 2, 1).unwrap();
    // Each case: a damage to the finished outputs, and what the error names.
    type Damage = fn(&Path);
    let cases: [(&str, Damage, &[&str]); 10] = [
        (
            "another job's summary",
            |d| {
                std::fs::copy(
                    d.join("jobs/md_lf_phi0.8200_zeta0.1_rate1e-2/summary.json"),
                    d.join("jobs/md_nu1_phi0.8200_zeta0.1_rate1e-2/summary.json"),
                )
                .map(|_| ())
                .unwrap()
            },
            &["md_nu1_phi0.8200_zeta0.1_rate1e-2/summary.json", "model"],
        ),
        (
            "no eta",
            |d| {
                let p = d.join("jobs/md_nu1_phi0.8200_zeta0.1_rate1e-2/summary.json");
                let mut v: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
                v["eta"] = serde_json::Value::Null;
                std::fs::write(&p, v.to_string()).unwrap();
            },
            &[
                "md_nu1_phi0.8200_zeta0.1_rate1e-2/summary.json",
                "no finite eta",
            ],
        ),
        (
            "a short histogram row",
            |d| {
                let p = d.join("jobs/md_nu1_phi0.8200_zeta0.1_rate1e-2/p_delta_y.csv");
                let t = std::fs::read_to_string(&p).unwrap();
                let mut lines: Vec<&str> = t.lines().collect();
                lines[4] = "1,2";
                std::fs::write(&p, lines.join("\n")).unwrap();
            },
            &["p_delta_y.csv:5", "2 fields, the header has 5", "remove"],
        ),
        (
            "a histogram cut to its first 50 lines",
            |d| {
                let p = d.join("jobs/md_lf_phi0.8000_zeta0.1_rate1e-2/p_delta_y.csv");
                let t = std::fs::read_to_string(&p).unwrap();
                let head: Vec<&str> = t.lines().take(50).collect();
                std::fs::write(&p, head.join("\n") + "\n").unwrap();
            },
            &[
                "md_lf_phi0.8000_zeta0.1_rate1e-2/p_delta_y.csv:51",
                "job md_lf_phi0.8000_zeta0.1_rate1e-2",
                "cut short",
                "remove",
            ],
        ),
        (
            "a histogram row removed",
            |d| {
                let p = d.join("jobs/md_lf_phi0.8000_zeta0.1_rate1e-2/p_delta_y.csv");
                let t = std::fs::read_to_string(&p).unwrap();
                let rows: Vec<&str> = t
                    .lines()
                    .enumerate()
                    .filter(|(k, _)| *k != 500)
                    .map(|(_, l)| l)
                    .collect();
                std::fs::write(&p, rows.join("\n") + "\n").unwrap();
            },
            &[
                "p_delta_y.csv:501: field `delta_y_lo`",
                "lower edge of bin 500 of 1000",
                "remove",
            ],
        ),
        (
            "a negative η",
            |d| {
                let p = d.join("jobs/md_nu1_phi0.8000_zeta0.1_rate1e-2/summary.json");
                let mut v: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
                v["eta"] = serde_json::json!(-5.0);
                std::fs::write(&p, v.to_string()).unwrap();
            },
            &[
                "md_nu1_phi0.8000_zeta0.1_rate1e-2/summary.json",
                "job md_nu1_phi0.8000_zeta0.1_rate1e-2",
                "eta = -5.0",
                "positive",
                "remove",
            ],
        ),
        (
            "a negative η_QS",
            |d| {
                let p = d.join("jobs/qs_phi0.8000/summary.json");
                let mut v: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
                v["eta_qs"]["1"]["mean"] = serde_json::json!(-0.1);
                std::fs::write(&p, v.to_string()).unwrap();
            },
            &[
                "qs_phi0.8000/summary.json",
                "job qs_phi0.8000",
                "eta_qs.1.mean = -0.1",
                "remove",
            ],
        ),
        (
            "an error bar of 1e308 on a log axis (plotters would not return)",
            |d| {
                let p = d.join("jobs/md_nu1_phi0.8200_zeta0.1_rate1e-1/summary.json");
                let mut v: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
                v["shear_stress_err"] = serde_json::json!(1e308);
                std::fs::write(&p, v.to_string()).unwrap();
            },
            &["log axis", "corrupt"],
        ),
        (
            "a QS job of an older plan (no transient)",
            |d| {
                let p = d.join("jobs/qs_phi0.8200/summary.json");
                let mut v: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
                v.as_object_mut().unwrap().remove("transient");
                std::fs::write(&p, v.to_string()).unwrap();
            },
            &[
                "qs_phi0.8200/summary.json",
                "job qs_phi0.8200",
                "transient = None",
                "remove",
            ],
        ),
        (
            "an MD job at another φ",
            |d| {
                let p = d.join("jobs/md_nu1_phi0.8000_zeta0.1_rate1e-2/summary.json");
                let mut v: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
                v["phi"] = serde_json::json!(0.81);
                std::fs::write(&p, v.to_string()).unwrap();
            },
            &[
                "job md_nu1_phi0.8000_zeta0.1_rate1e-2",
                "phi = Some(0.81)",
                "remove",
            ],
        ),
    ];
    for (what, damage, needles) in cases {
        let d = tempfile::tempdir().unwrap();
        copy_tree(base.path(), d.path());
        damage(d.path());
        let e = format!(
            "{:#}",
            run_study(&Plan::new(Preset::Tiny), d.path(), 2, 1).unwrap_err()
        );
        for n in needles {
            assert!(e.contains(n), "{what}: the error lacks `{n}`: {e}");
        }
    }
}

#[test]
fn report_only_reports_the_finished_jobs_and_lists_the_others() {
    let d = tempfile::tempdir().unwrap();
    let full = run_study(&Plan::new(Preset::Tiny), d.path(), 2, 1).unwrap();
    let table = read(&d.path().join("table.md"));
    // A complete study: the same table as the study's own report.
    let again = report_only(&Plan::new(Preset::Tiny), d.path(), 1).unwrap();
    assert!(again.unfinished.is_empty());
    assert_eq!(read(&d.path().join("table.md")), table);
    // One job unfinished (its summary.json gone): left out and listed.
    let job = "md_nu1_phi0.8200_zeta0.1_rate1e-2";
    std::fs::remove_file(d.path().join("jobs").join(job).join("summary.json")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .args(["reproduce", "--preset", "tiny", "--report-only", "-o"])
        .arg(d.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("partial: 1 unfinished"), "{err}");
    let report = read(&d.path().join("report.md"));
    assert!(
        report.contains("Partial report: 1 of") && report.contains(&format!("`{job}`")),
        "{report}"
    );
    let partial = report_only(&Plan::new(Preset::Tiny), d.path(), 1).unwrap();
    assert_eq!(partial.unfinished, vec![job.to_string()]);
    assert_eq!(
        partial.rows.len(),
        full.rows.len(),
        "every row stays, some with —"
    );
    assert_eq!(partial.figures, full.figures);
    assert_ne!(read(&d.path().join("table.md")), table);
    // A QS job whose summary reports unconverged steps is listed with its
    // stop reasons.
    let qs = Plan::new(Preset::Tiny)
        .jobs()
        .into_iter()
        .find(|j| matches!(j.kind, Kind::Qs { .. }))
        .unwrap();
    let p = d.path().join("jobs").join(&qs.name).join("summary.json");
    let mut v: serde_json::Value = serde_json::from_str(&read(&p)).unwrap();
    v["unconverged_steps"] = 2.into();
    v["stop_reasons"]["line_search_failed"] = 2.into();
    std::fs::write(&p, v.to_string()).unwrap();
    report_only(&Plan::new(Preset::Tiny), d.path(), 1).unwrap();
    let report = read(&d.path().join("report.md"));
    assert!(
        report.contains("## Unconverged QS steps")
            && report.contains(&format!("`{}`: 2 of", qs.name))
            && report.contains("line_search_failed 2")
            && !report.contains("zero_energy"),
        "{report}"
    );
    // Not a study, or a study of another seed: refused.
    let empty = tempfile::tempdir().unwrap();
    let e = report_only(&Plan::new(Preset::Tiny), empty.path(), 1).unwrap_err();
    assert!(format!("{e:#}").contains("no study"), "{e:#}");
    let e = report_only(&Plan::new(Preset::Tiny), d.path(), 2).unwrap_err();
    assert!(format!("{e:#}").contains("--seed 1"), "{e:#}");
}

#[test]
fn lf_gap_reaches_every_lf_job_the_report_and_study_json() {
    let d = tempfile::tempdir().unwrap();
    let plan = Plan::new(Preset::Tiny).with_lf_gap(0.2).unwrap();
    run_study(&plan, d.path(), 2, 1).unwrap();
    let key: serde_json::Value = serde_json::from_str(&read(&d.path().join("study.json"))).unwrap();
    assert_eq!(key["lf_gap"], 0.2, "{key}");
    let (mut md_lf, mut qs) = (0, 0);
    for job in plan.jobs() {
        let v: serde_json::Value = serde_json::from_str(&read(
            &d.path().join("jobs").join(&job.name).join("summary.json"),
        ))
        .unwrap();
        match job.kind {
            Kind::Md {
                model: jamflow::reproduce::Model::Lf,
                ..
            } => {
                assert_eq!(v["lf_gap"], 0.2, "{}", job.name);
                md_lf += 1;
            }
            Kind::Qs { .. } => {
                assert_eq!(v["params"]["lf_pairs"]["Gap"], 0.2, "{}", job.name);
                qs += 1;
            }
            Kind::Md { .. } => {}
        }
    }
    assert!(md_lf >= 3 && qs >= 3, "{md_lf} MD LF and {qs} QS jobs");
    let report = read(&d.path().join("report.md"));
    assert!(
        report.contains("surface gap r_ij − σ_ij < 0.2")
            && report.contains("`reproduce --lf-gap 0.2` (default 0.1)")
            && report.contains("`jamflow md --lf --lf-gap 0.2`")
            && read(&d.path().join("table.md")).contains("S = pairs with gap < 0.2"),
        "{report}"
    );
    for fig in [
        "fig1_eta_phi.svg",
        "fig1_eta_loglog.svg",
        "fig3_pdelta_phi0820.svg",
    ] {
        let svg = read(&d.path().join(fig));
        assert!(
            svg.contains("LF gap &lt; 0.2"),
            "{fig} names the gap in its title"
        );
    }
    // The same directory with the default gap, for a rerun or a report: refused.
    let e = report_only(&Plan::new(Preset::Tiny), d.path(), 1).unwrap_err();
    assert!(format!("{e:#}").contains("--lf-gap 0.2"), "{e:#}");
    let e = run_study(&Plan::new(Preset::Tiny), d.path(), 2, 1).unwrap_err();
    assert!(format!("{e:#}").contains("--lf-gap 0.2"), "{e:#}");
    report_only(&plan, d.path(), 1).unwrap();
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let e = Plan::new(Preset::Tiny).with_lf_gap(bad).unwrap_err();
        assert!(format!("{e}").contains("finite and >= 0"), "{e}");
    }
}
