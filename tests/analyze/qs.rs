//! QS frames against the `QsObserver` of the run that wrote them.

use super::*;

#[test]
fn qs_frames_agree_with_the_qs_observer_through_a_flip() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (mut sys, data) = sheared_start(dir, (64, 0.84, 4), 0.49);
    let params = QsParams {
        gamma0: 1e-3,
        ..QsParams::default()
    };
    let cfg = QsObserveConfig {
        zeta: 0.1,
        ..QsObserveConfig::default()
    };
    let mut obs = QsObserver::new(cfg, sys.len(), sys.cell.area()).unwrap();
    let mut frames = vec![sys.clone()];
    let steps = 25u64;
    for k in 1..=steps {
        let r = step(&mut sys, &params, k).unwrap();
        obs.observe(&r);
        frames.push(sys.clone());
    }
    assert!(
        frames[0].cell.flips() != sys.cell.flips(),
        "the run must flip"
    );
    let want = serde_json::to_value(obs.summary()).unwrap();
    assert!(est(&want, "eta_qs_lf").0 > 0.0 && est(&want, "z").0 > 3.0);
    assert!(est(&want, "delta_y2").0 > 0.1);
    // `jamflow qs --dump-every 1` writes exactly these frames (timestep = step).
    let qsout = dir.join("qs");
    ok(&jamflow(&[
        "qs",
        data.to_str().unwrap(),
        "--steps",
        &steps.to_string(),
        "--gamma0",
        "1e-3",
        "--zeta",
        "0.1",
        "--dump-every",
        "1",
        "-o",
        qsout.to_str().unwrap(),
    ]));
    let own = dir.join("own.dump");
    write_dump(&own, &frames, &(0..=steps).collect::<Vec<_>>(), None);
    assert!(
        std::fs::read(qsout.join("traj.dump")).unwrap() == std::fs::read(&own).unwrap(),
        "jamflow qs --dump-every 1 wrote other frames than the run's"
    );
    // Timesteps as a LAMMPS minimisation leaves them (non-decreasing).
    let ts: Vec<u64> = (0..=steps).map(|k| 7 * k).collect();

    let dump = dir.join("qs.dump");
    write_dump(&dump, &frames, &ts, None);
    let out = dir.join("an");
    ok(&jamflow(&[
        "analyze",
        dump.to_str().unwrap(),
        "--mode",
        "qs",
        "--zeta",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]));
    let got = read_json(&out.join("summary.json"));
    let check = |got: &Value, tol: f64| {
        assert_eq!(got["steps"], want["steps"]);
        for key in ["eta_qs", "eta_qs_y"] {
            for nu in ["0.6667", "1", "1.3333"] {
                let (a, b) = (&got[key][nu], &want[key][nu]);
                close(
                    &format!("{key}[{nu}]"),
                    a["mean"].as_f64().unwrap(),
                    b["mean"].as_f64().unwrap(),
                    tol,
                );
                close(
                    &format!("{key}[{nu}] err"),
                    a["err"].as_f64().unwrap(),
                    b["err"].as_f64().unwrap(),
                    1e3 * tol,
                );
            }
        }
        for key in ["eta_qs_lf", "delta_y2", "delta2", "delta_y_rms"] {
            close(key, est(got, key).0, est(&want, key).0, tol);
        }
        for key in ["z_affine", "z"] {
            assert_eq!(got[key]["mean"], want[key]["mean"], "{key}");
        }
        close("energy", est(got, "energy").0, est(&want, "energy").0, 1e-9);
        for key in ["n", "area", "zeta", "histogram_outliers"] {
            assert_eq!(got[key], want[key], "{key}");
        }
        close("gamma0", got["gamma0"].as_f64().unwrap(), 1e-3, 1e-9);
        close(
            "strain",
            got["strain"].as_f64().unwrap(),
            sys.cell.strain(),
            1e-9,
        );
        assert!(got.get("stop_reasons").is_none());
    };
    check(&got, 1e-9);
    let hist_ref = obs.histogram();
    let csv = std::fs::read_to_string(out.join("p_delta_y.csv")).unwrap();
    assert_eq!(csv, hist_ref.to_csv(), "P(Δ_y) of the QS run");

    // Unwrapped xu yu with random images, shuffled rows, radii from the data file.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut s = String::new();
    let st = Style {
        unwrapped: true,
        image_flags: false,
        shuffle: true,
        velocities: false,
        radius: false,
    };
    for (f, &k) in frames.iter().zip(&ts) {
        custom_frame(&mut s, f, k, st, &mut rng);
    }
    let p = dir.join("qs_unwrapped.dump");
    std::fs::write(&p, s).unwrap();
    let parts = Particles::from_system(&read_data(&data).unwrap().0, &data);
    let mut o = Options::new(Mode::Qs);
    o.zeta = 0.1;
    let u = analyze(std::slice::from_ref(&p), &o, Some(&parts), &mut |_| {}).unwrap();
    check(&u.summary, 1e-9);
    assert_eq!(u.summary["analyze"]["coordinates"], "xu yu");
    // No radii: a clear error.
    let e = analyze(&[p], &o, None, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("needs radii") && e.contains("frame 1"), "{e}");
    // Transient frames: the first step used is between frames K+1 and K+2.
    o.transient_frames = 5;
    let t = analyze(&[dump], &o, None, &mut |_| {}).unwrap();
    assert_eq!(t.summary["steps"].as_u64().unwrap(), steps - 5);
}
