//! MD dumps (drag, LF, LF across gaps) against the run that wrote them:
//! `jamflow md`'s outputs and the engine's own samples (module doc of `main.rs`).

use super::*;

#[test]
fn md_dumps_agree_with_jamflow_md_and_its_observer() {
    let run = md_run();
    let dir = &run.dir;
    let dump = dir.join("traj.dump");
    write_dump(&dump, &run.frames, &run.steps, Some(0.05));

    // The jamflow md binary on the same data file: the same trajectory.
    let mdout = dir.join("md");
    ok(&jamflow(&[
        "md",
        run.data.to_str().unwrap(),
        "--rate",
        &RATE.to_string(),
        "--zeta",
        &ZETA.to_string(),
        "--nu",
        "1",
        "--strain",
        &STRAIN.to_string(),
        "--sample-every",
        &EVERY.to_string(),
        "--dump-every",
        &EVERY.to_string(),
        "-o",
        mdout.to_str().unwrap(),
    ]));
    let md_summary = read_json(&mdout.join("summary.json"));
    // Its own trajectory dump is exactly the frames of the in-process run.
    assert!(
        std::fs::read(mdout.join("traj.dump")).unwrap() == std::fs::read(&dump).unwrap(),
        "jamflow md --dump-every wrote other frames than the run's"
    );

    // analyze through the CLI, the rate inferred from the tilt (dt = 0.05).
    let an = dir.join("an");
    ok(&jamflow(&[
        "analyze",
        dump.to_str().unwrap(),
        "--mode",
        "md",
        "--zeta",
        &ZETA.to_string(),
        "--transient-frames",
        "1",
        "-o",
        an.to_str().unwrap(),
    ]));
    let a = read_json(&an.join("summary.json"));
    assert_eq!(
        std::fs::read_to_string(an.join("p_delta_y.csv")).unwrap(),
        std::fs::read_to_string(mdout.join("p_delta_y.csv")).unwrap(),
        "P(Δ_y) differs from jamflow md's"
    );
    assert_eq!(a["analyze"]["rate_source"], "inferred");
    close("inferred rate", a["rate"].as_f64().unwrap(), RATE, 1e-9);
    close(
        "final strain",
        a["strain"].as_f64().unwrap(),
        run.md.strain(),
        1e-9,
    );
    assert_eq!(
        a["steady_samples"].as_u64().unwrap(),
        run.steps.len() as u64 - 1
    );
    assert_eq!(a["analyze"]["radii"], "dump column radius");
    for k in ["delta_y2", "delta_pow", "delta2"] {
        let (m1, e1) = est(&a, k);
        let (m2, e2) = est(&md_summary, k);
        close(k, m1, m2, 1e-12);
        close(&format!("{k} error"), e1, e2, 1e-9);
    }
    for k in ["n", "model", "zeta", "nu", "histogram_outliers"] {
        assert_eq!(a[k], md_summary[k], "{k}");
    }
    close(
        "phi",
        a["phi"].as_f64().unwrap(),
        md_summary["phi"].as_f64().unwrap(),
        1e-14,
    );
    // The observer in process saw the same Δ.
    let obs = run.observer.summary(&run.md);
    close(
        "observer <Δ_y²>",
        est(&a, "delta_y2").0,
        obs.delta_y2.mean,
        1e-12,
    );

    // Per-frame quantities against jamflow's own samples at the dumped steps.
    let r = &run.refs;
    for (key, b) in [
        ("shear_stress_el", &r.sigma_el),
        ("shear_stress_kin", &r.sigma_kin),
        ("e_pot", &r.e_pot),
        ("k_pec", &r.k_pec),
    ] {
        let (m, e) = est(&a, key);
        close(key, m, b.mean(), 1e-10);
        close(&format!("{key} error"), e, b.error(), 1e-6);
    }
    close("z", a["z"].as_f64().unwrap(), r.z.mean(), 1e-12);
    let sigma = r.sigma_el.mean() + r.sigma_kin.mean();
    close("eta", a["eta"].as_f64().unwrap(), sigma / RATE, 1e-10);
    // Γ = (ζ/A)Σ|c|² at the dumped velocities = 2ζK/A.
    let area = run.frames[0].cell.area();
    close(
        "dissipation",
        a["dissipation"].as_f64().unwrap(),
        2.0 * ZETA * r.k_pec.mean() / area,
        1e-10,
    );
    // η sampled every 10 steps vs every step: the same within errors.
    let (e1, de1) = (a["eta"].as_f64().unwrap(), a["eta_err"].as_f64().unwrap());
    let (e2, de2) = (obs.eta, obs.eta_err);
    assert!(
        (e1 - e2).abs() < 3.0 * (de1 * de1 + de2 * de2).sqrt(),
        "eta {e1} ± {de1} vs every-step {e2} ± {de2}"
    );
    for k in ["ledger", "list_builds"] {
        assert!(a.get(k).is_none(), "{k} cannot come from a dump");
    }

    // With the setup frame (step 0): its forces are evaluated in its own box,
    // as the run's setup did, so it agrees with the run's step-0 sample too.
    let mut o = md_options();
    o.transient_frames = 0;
    let all = analyze(std::slice::from_ref(&dump), &o, None, &mut |_| {}).unwrap();
    let r = &run.with_setup;
    for (key, b) in [
        ("shear_stress_el", &r.sigma_el),
        ("shear_stress_kin", &r.sigma_kin),
        ("e_pot", &r.e_pot),
        ("k_pec", &r.k_pec),
    ] {
        close(
            &format!("{key} with step 0"),
            est(&all.summary, key).0,
            b.mean(),
            1e-10,
        );
    }
    close(
        "z with step 0",
        all.summary["z"].as_f64().unwrap(),
        r.z.mean(),
        1e-12,
    );

    // The library call gives the same document; --rate given gives the same Δ.
    let mut o = md_options();
    let lib = analyze(std::slice::from_ref(&dump), &o, None, &mut |_| {}).unwrap();
    assert_eq!(lib.summary, a);
    o.rate = Some(RATE);
    let given = analyze(std::slice::from_ref(&dump), &o, None, &mut |_| {}).unwrap();
    assert_eq!(given.histogram(), lib.histogram());
    close(
        "<Δ_y²> with --rate",
        est(&given.summary, "delta_y2").0,
        est(&a, "delta_y2").0,
        1e-9,
    );

    // Styles: image flags + shuffled rows; unwrapped xu yu; radii from a data file.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let parts = Particles::from_system(&read_data(&run.data).unwrap().0, &run.data);
    for st in [
        Style {
            unwrapped: false,
            image_flags: true,
            shuffle: true,
            velocities: true,
            radius: false,
        },
        Style {
            unwrapped: true,
            image_flags: false,
            shuffle: true,
            velocities: true,
            radius: true,
        },
    ] {
        let mut s = String::new();
        for (f, &k) in run.frames.iter().zip(&run.steps) {
            custom_frame(&mut s, f, k, st, &mut rng);
        }
        let p = dir.join("styled.dump");
        std::fs::write(&p, s).unwrap();
        let pr = if st.radius { None } else { Some(&parts) };
        let b = analyze(&[p], &md_options(), pr, &mut |_| {}).unwrap();
        assert_eq!(b.histogram(), lib.histogram(), "{st:?}: P(Δ_y)");
        for k in [
            "delta_y2",
            "delta_pow",
            "delta2",
            "shear_stress_el",
            "shear_stress_kin",
            "e_pot",
            "k_pec",
        ] {
            close(
                &format!("{st:?} {k}"),
                est(&b.summary, k).0,
                est(&lib.summary, k).0,
                1e-9,
            );
        }
        assert_eq!(b.summary["z"], lib.summary["z"], "{st:?}: Z");
        close(
            "strain",
            b.summary["strain"].as_f64().unwrap(),
            run.md.strain(),
            1e-9,
        );
    }

    // Two files, the second repeating the boundary frame.
    let cut = run.frames.len() / 2;
    let (p1, p2) = (dir.join("part1.dump"), dir.join("part2.dump"));
    write_dump(&p1, &run.frames[..=cut], &run.steps[..=cut], Some(0.05));
    write_dump(&p2, &run.frames[cut..], &run.steps[cut..], Some(0.05));
    let two = analyze(&[p1.clone(), p2.clone()], &md_options(), None, &mut |_| {}).unwrap();
    assert_eq!(two.provenance.repeated_frames_skipped, 1);
    let strip = |v: &Value| {
        let mut v = v.clone();
        v.as_object_mut().unwrap().remove("analyze");
        v
    };
    assert_eq!(strip(&two.summary), strip(&lib.summary));
    // Out of order: the error names the file, line 1 and frame 1.
    let e = analyze(&[p2.clone(), p1.clone()], &md_options(), None, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("{}:1:", p1.display())) && e.contains("frame 1") && e.contains("order"),
        "{e}"
    );
    // Without radii: no Z, no stress, no η; Δ statistics all the same.
    let mut s = String::new();
    let st = Style {
        unwrapped: false,
        image_flags: false,
        shuffle: false,
        velocities: true,
        radius: false,
    };
    for (f, &k) in run.frames.iter().zip(&run.steps) {
        custom_frame(&mut s, f, k, st, &mut rng);
    }
    let p = dir.join("noradius.dump");
    std::fs::write(&p, s).unwrap();
    let b = analyze(&[p], &md_options(), None, &mut |_| {}).unwrap();
    for k in ["z", "eta", "shear_stress_el", "e_pot"] {
        assert!(b.summary.get(k).is_none(), "{k} needs radii");
    }
    assert_eq!(b.histogram(), lib.histogram());
}

/// Mean of `f` over `samples`.
fn mean_of(samples: &[Sample], f: impl Fn(&Sample) -> f64) -> f64 {
    samples.iter().map(f).sum::<f64>() / samples.len() as f64
}

#[test]
fn md_lf_dumps_agree_with_jamflow_md_lf_samples() {
    lf_dumps_agree_with_the_run(0.0);
}

#[test]
fn md_lf_gap_dumps_agree_with_jamflow_md_lf_gap_samples() {
    lf_dumps_agree_with_the_run(0.1);
}

/// `md --lf [--lf-gap GAP]` dumps through `analyze --mode md --lf [--lf-gap
/// GAP]` against the run's own samples.
fn lf_dumps_agree_with_the_run(gap: f64) {
    // N = 128 above jamming (contacts from the start), pre-sheared to 0.45 so
    // that the run flips the tilt (contacts across y = L with the Lees–Edwards
    // velocity jump), every step dumped and sampled.
    const RATE_LF: f64 = 1e-2;
    const ZETA_LF: f64 = 0.5;
    const STEPS: u64 = 300;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (start, data) = sheared_start(dir, (128, 0.85, 3), 0.45);
    let strain = STEPS as f64 * RATE_LF * 0.05;
    let mdout = dir.join("md");
    let gap_s = gap.to_string();
    ok(&jamflow(&[
        "md",
        data.to_str().unwrap(),
        "--rate",
        &RATE_LF.to_string(),
        "--zeta",
        &ZETA_LF.to_string(),
        "--lf",
        "--lf-gap",
        &gap_s,
        "--strain",
        &strain.to_string(),
        "--sample-every",
        "1",
        "--dump-every",
        "1",
        "-o",
        mdout.to_str().unwrap(),
    ]));
    let dump = mdout.join("traj.dump");

    // The in-process twin (the same code and parameters; its frames are the
    // binary's dump byte for byte): the run's own sample of every step, and the
    // engine's evaluation of the dumped state itself (`Md::sample_at`: forces in
    // the step's force box, the dissipative ones at the dumped velocities v(t+dt)
    // instead of the run's v(t+dt/2)).
    let (mut sys, _) = read_data(&data).unwrap();
    set_streaming_velocities(&mut sys, RATE_LF, None);
    let params = MdParams::new(0.05, RATE_LF, Dissipation::Lf { zeta: ZETA_LF, gap });
    let mut md = Md::new(sys, params).unwrap();
    let (mut text, mut run, mut at) = (String::new(), Vec::new(), Vec::new());
    loop {
        let smp = *md.sample();
        let frame = md.system();
        write_frame(
            &mut text,
            &frame,
            md.step_count(),
            Some(md.step_count() as f64 * 0.05),
        );
        let mut box_of_forces = frame;
        box_of_forces.cell.set_strain(smp.force_strain);
        at.push(Md::sample_at(box_of_forces, params).unwrap());
        run.push(smp);
        if md.step_count() == STEPS {
            break;
        }
        md.step().unwrap();
    }
    assert!(
        std::fs::read(&dump).unwrap() == text.as_bytes(),
        "jamflow md --lf --dump-every 1 wrote other frames than the run's"
    );
    assert!(
        start.cell.flips() != md.system().cell.flips(),
        "the run must flip the tilt"
    );
    assert_eq!(run.len() as u64, STEPS + 1);
    // At the setup frame the run's forces saw the dumped velocities: the same state.
    for (k, (a, b)) in [
        ("virial_xy", (at[0].virial[1], run[0].virial[1])),
        (
            "virial_diss_xy",
            (at[0].virial_diss_xy, run[0].virial_diss_xy),
        ),
        ("dissipation", (at[0].dissipation, run[0].dissipation)),
    ] {
        close(&format!("step 0 {k}"), a, b, 1e-12);
    }
    // The applied power and the formula coincide at the velocities the forces saw.
    for s in &at {
        close(
            "Γ applied vs formula",
            s.dissipation,
            s.dissipation_formula,
            1e-12,
        );
    }

    // analyze --lf of the binary's dump, every frame (the setup frame included).
    let an = dir.join("an");
    ok(&jamflow(&[
        "analyze",
        dump.to_str().unwrap(),
        "--mode",
        "md",
        "--lf",
        "--lf-gap",
        &gap_s,
        "--zeta",
        &ZETA_LF.to_string(),
        "-o",
        an.to_str().unwrap(),
    ]));
    let a = read_json(&an.join("summary.json"));
    assert_eq!(a["model"], "lf");
    assert_eq!(a["lf_gap"].as_f64(), Some(gap));
    assert_eq!(a["nu"].as_f64(), Some(1.0));
    assert_eq!(a["steady_samples"].as_u64(), Some(STEPS + 1));
    close("inferred rate", a["rate"].as_f64().unwrap(), RATE_LF, 1e-9);
    // The run's own samples, to rounding: everything but the dissipative forces.
    let cons = |s: &Sample| s.sigma_el() - s.sigma_diss();
    close(
        "conservative σ_el",
        est(&a, "shear_stress_el").0 - est(&a, "shear_stress_diss").0,
        mean_of(&run, cons),
        1e-10,
    );
    for (key, f) in [
        ("shear_stress_kin", Sample::sigma_kin as fn(&Sample) -> f64),
        ("e_pot", |s: &Sample| s.energy),
        ("k_pec", |s: &Sample| s.kinetic),
    ] {
        close(key, est(&a, key).0, mean_of(&run, f), 1e-10);
    }
    close(
        "z",
        a["z"].as_f64().unwrap(),
        mean_of(&run, Sample::z),
        1e-12,
    );
    // The dissipative parts: the engine's evaluation of the same dumped states.
    let sigma = |(r, s): (&Sample, &Sample)| cons(r) + s.sigma_diss() + r.sigma_kin();
    let pairs = || run.iter().zip(&at);
    let want_sigma = pairs().map(sigma).sum::<f64>() / run.len() as f64;
    close(
        "shear_stress",
        a["shear_stress"].as_f64().unwrap(),
        want_sigma,
        1e-10,
    );
    close(
        "eta",
        a["eta"].as_f64().unwrap(),
        want_sigma / RATE_LF,
        1e-10,
    );
    close(
        "shear_stress_diss",
        est(&a, "shear_stress_diss").0,
        mean_of(&at, Sample::sigma_diss),
        1e-10,
    );
    close(
        "dissipation",
        a["dissipation"].as_f64().unwrap(),
        mean_of(&at, |s| s.dissipation),
        1e-10,
    );
    close(
        "dissipation_formula",
        est(&a, "dissipation_formula").0,
        mean_of(&at, |s| s.dissipation_formula),
        1e-10,
    );
    // Against the run's half-step values: equal in the mean up to O(dt) (the
    // drag analysis of the same dump, the old behaviour, is far off).
    let gamma_run = mean_of(&run, |s| s.dissipation);
    let gamma = a["dissipation"].as_f64().unwrap();
    let diss_run = mean_of(&run, Sample::sigma_diss);
    let diss = est(&a, "shear_stress_diss").0;
    eprintln!(
        "LF analyze vs the run's samples: Γ {gamma:e} vs {gamma_run:e} (rel {:.2e}), σ_diss {diss:e} vs {diss_run:e} (rel {:.2e})",
        rel(gamma, gamma_run),
        rel(diss, diss_run)
    );
    assert!(rel(gamma, gamma_run) < 0.1 && rel(diss, diss_run) < 0.1);
    let mut drag = Options::new(Mode::Md);
    drag.zeta = ZETA_LF;
    let d = analyze(std::slice::from_ref(&dump), &drag, None, &mut |_| {}).unwrap();
    assert!(
        rel(d.summary["dissipation"].as_f64().unwrap(), gamma_run) > 0.5,
        "drag Γ of an LF run"
    );
    // The library call gives the same document.
    let mut o = Options::new(Mode::Md);
    o.zeta = ZETA_LF;
    o.lf = true;
    o.lf_pairs = if gap > 0.0 {
        LfPairs::Gap(gap)
    } else {
        LfPairs::Overlap
    };
    let lib = analyze(std::slice::from_ref(&dump), &o, None, &mut |_| {}).unwrap();
    assert_eq!(lib.summary, a);

    // --lf with --nu is a usage error; so is --lf in QS mode. Nothing is written.
    for extra in [&["--mode", "md", "--nu", "1"][..], &["--mode", "qs"][..]] {
        let out = dir.join("refused");
        let mut args = vec!["analyze", dump.to_str().unwrap(), "--lf", "-o"];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        let o = jamflow(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{extra:?} must be refused");
        assert!(err.contains("--lf"), "{err}");
        assert!(!out.exists());
    }
}
