//! Energy ledger of sheared MD (DESIGN §3): `W_shear − D = Δ(K_pec + U)` up to the
//! integrator's error, with the measured convergence order; the steady-state
//! relation `⟨σ⟩γ̇ = ⟨Γ⟩` (also through the paired series `σγ̇ − Γ`, whose error
//! bar accounts for the correlation of the two); NVE energy conservation.
//!
//! What is measured (printed with `--nocapture`):
//! - residual/W at the default dt = 0.05 over t = 50 (drag ν = 1, ν = 2/3, LF);
//! - the order p of `|residual| ∝ dt^p`, a least-squares slope over
//!   dt = 0.05/2^k, k = 0…3, at fixed physical time. The ledger books the power of
//!   the dissipative forces as applied, which makes it second order although the
//!   LAMMPS step is first order in dissipative trajectories (see
//!   `jamflow::dynamics` and `Ledger`): p ≥ 1.8 is asserted. The same ledger with
//!   DESIGN's Γ formula at the sampled velocities is first order (asserted in
//!   [0.8, 1.3]): that is the integrator's own order for friction;
//! - an over-stiff friction, ν = 1 with ζ dt = 1.5 (the update relaxes a velocity
//!   by −0.5 per step): the ledger still closes (it books the power as applied),
//!   so it cannot flag such a run; the parameter check does
//!   (`MdParams::warnings`, and ζ dt ≥ 2 is refused);
//! - NVE over T = 4000, drift = the slope of a least-squares line through E(t)
//!   times T, fluctuation = the rms about that line: with a fixed contact network
//!   the drift is round-off (< 0.02 of the fluctuation) and the fluctuation scales
//!   as dt² (order ≥ 1.9); with ~10⁴ contact changes there is a systematic drift
//!   (the pair force has a kink at r = σ), which vanishes as dt → 0 at order ≥ 1.8
//!   (measured ≈ 2.1) — so it is the integrator's error, not an inconsistency
//!   between forces and energy — and the fluctuation over T = 400 scales as dt²
//!   (order ≥ 1.8).

use jamflow::dynamics::{set_streaming_velocities, Dissipation, Md, MdParams};
use jamflow::minimize::Fire;
use jamflow::observe::{BlockAverage, ObserveConfig, Observer};
use jamflow::{System, Vec2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn quenched(n: usize, phi: f64, seed: u64) -> System {
    let mut sys = System::bidisperse(n, phi, seed).unwrap();
    jamflow::quench::quench(&mut sys, &Fire::default()).unwrap();
    sys
}

/// Least-squares slope of log|y| against log x.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.abs().ln()).collect();
    let n = lx.len() as f64;
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

const RATE: f64 = 1e-2;
const TIME: f64 = 50.0;

/// `(dt, residual, residual_formula, work)` for dt = 0.05/2^k, k = 0…3.
fn ledger_series(diss: Dissipation) -> Vec<(f64, f64, f64, f64)> {
    let mut sys = quenched(128, 0.80, 3);
    set_streaming_velocities(&mut sys, RATE, None);
    (0..4)
        .map(|k| {
            let dt = 0.05 / 2f64.powi(k);
            let steps = (TIME / dt).round() as u64;
            let mut md = Md::new(sys.clone(), MdParams::new(dt, RATE, diss)).unwrap();
            md.run(steps, |_| Ok(())).unwrap();
            let l = md.ledger();
            println!(
                "{diss:?} dt = {dt:.5}: W = {:.5e}, D = {:.5e}, ΔE = {:.5e}, residual = {:.3e} (residual/W = {:.2e}), formula-Γ residual = {:.3e}",
                l.work(),
                l.dissipated(),
                l.delta_energy(),
                l.residual(),
                l.residual() / l.work(),
                l.residual_formula()
            );
            (dt, l.residual(), l.residual_formula(), l.work())
        })
        .collect()
}

fn check_ledger(diss: Dissipation, max_relative_at_default_dt: f64) {
    let s = ledger_series(diss);
    let (_, r0, _, w0) = s[0];
    assert!(w0 > 0.0, "positive shear work");
    assert!(
        (r0 / w0).abs() < max_relative_at_default_dt,
        "{diss:?}: residual/W = {:.2e} at dt = 0.05 exceeds {max_relative_at_default_dt:e}",
        r0 / w0
    );
    let dts: Vec<f64> = s.iter().map(|t| t.0).collect();
    let res: Vec<f64> = s.iter().map(|t| t.1).collect();
    let resf: Vec<f64> = s.iter().map(|t| t.2).collect();
    let p = slope(&dts, &res);
    let pf = slope(&dts, &resf);
    println!("{diss:?}: measured ledger order p = {p:.3}; with the formula Γ p = {pf:.3}");
    assert!(p >= 1.8, "{diss:?}: ledger residual order {p:.3} < 1.8");
    assert!(
        (0.8..=1.3).contains(&pf),
        "{diss:?}: formula-Γ ledger order {pf:.3} not ≈ 1"
    );
}

#[test]
fn ledger_drag_linear_is_second_order() {
    check_ledger(Dissipation::Drag { zeta: 0.1, nu: 1.0 }, 1e-3);
}

#[test]
fn ledger_drag_two_thirds_is_second_order() {
    check_ledger(
        Dissipation::Drag {
            zeta: 0.1,
            nu: 2.0 / 3.0,
        },
        1e-3,
    );
}

#[test]
fn ledger_lf_is_second_order() {
    check_ledger(Dissipation::lf(0.1), 2e-3);
}

#[test]
fn ledger_lf_across_gaps_is_second_order() {
    // The damping switches on as a pair's gap falls below 0.1: a force that
    // jumps, booked as applied, so the ledger stays closed to the same order.
    check_ledger(
        Dissipation::Lf {
            zeta: 0.1,
            gap: 0.1,
        },
        2e-3,
    );
}

#[test]
fn steady_state_stress_power_equals_dissipation() {
    for diss in [
        Dissipation::Drag { zeta: 1.0, nu: 1.0 },
        Dissipation::lf(1.0),
        Dissipation::Lf {
            zeta: 1.0,
            gap: 0.1,
        },
    ] {
        let mut sys = quenched(128, 0.82, 8);
        set_streaming_velocities(&mut sys, RATE, None);
        let mut md = Md::new(sys, MdParams::new(0.05, RATE, diss)).unwrap();
        let cfg = ObserveConfig {
            transient_strain: 1.0,
            every: 10,
            ..Default::default()
        };
        let mut obs = Observer::new(cfg, md.strain()).unwrap();
        let steps = (6.0 / (RATE * 0.05)) as u64; // strain 6, the first 1 discarded
                                                  // The paired series σγ̇ − Γ of the same samples (= d(K + U)/dt / A at
                                                  // each sample): the two move together, so the error of the paired mean is
                                                  // smaller than the separate error bars combined as if independent
                                                  // (measured 0.48× for drag, 0.66× for LF; what remains is the fast,
                                                  // sampled fluctuation of the power) and tests the balance more sharply.
        let start = md.strain();
        let mut paired = BlockAverage::new();
        md.run(steps, |m| {
            obs.observe(m);
            let smp = m.sample();
            if smp.step % 10 == 0 && smp.strain - start > 1.0 {
                paired.push(smp.sigma() * RATE - smp.dissipation);
            }
            Ok(())
        })
        .unwrap();
        let s = obs.summary(&md);
        let err = (s.stress_power_err.powi(2) + s.dissipation_err.powi(2)).sqrt();
        let diff = s.stress_power - s.dissipation;
        println!(
            "{diss:?}: ⟨σ⟩γ̇ = {:.5e} ± {:.1e}, ⟨Γ⟩ = {:.5e} ± {:.1e}, difference {:.2e}; formula Γ {:.5e}; Z = {:.2}; η = {:.4} ± {:.4}",
            s.stress_power, s.stress_power_err, s.dissipation, s.dissipation_err, diff, s.dissipation_formula.mean, s.z, s.eta, s.eta_err
        );
        assert!(s.dissipation > 0.0 && s.stress_power > 0.0);
        assert!(
            diff.abs() < 2.0 * err,
            "{diss:?}: ⟨σ⟩γ̇ − ⟨Γ⟩ = {diff:e} beyond 2σ = {:e}",
            2.0 * err
        );
        assert!(s.eta.is_finite() && s.eta_err.is_finite() && s.eta_err > 0.0);
        let (d, de) = (paired.mean(), paired.error());
        println!(
            "{diss:?}: paired ⟨σγ̇ − Γ⟩ = {d:.2e} ± {de:.1e} ({:.1}% of ⟨Γ⟩; the separate error bars combine to {err:.1e})",
            100.0 * d / s.dissipation
        );
        assert!(
            de > 0.0 && de < err,
            "{diss:?}: paired error {de:e} vs {err:e}"
        );
        assert!(
            d.abs() < 2.0 * de,
            "{diss:?}: paired ⟨σγ̇ − Γ⟩ = {d:e} beyond 2σ = {:e}",
            2.0 * de
        );
    }
}

#[test]
fn an_over_stiff_friction_closes_the_ledger_and_is_caught_by_the_parameter_check() {
    let mut sys = quenched(128, 0.80, 3);
    set_streaming_velocities(&mut sys, RATE, None);
    let p = MdParams::new(
        0.05,
        RATE,
        Dissipation::Drag {
            zeta: 30.0,
            nu: 1.0,
        },
    );
    let mut md = Md::new(sys, p).unwrap();
    md.run((TIME / 0.05) as u64, |_| Ok(())).unwrap();
    let l = md.ledger();
    let r = l.residual() / l.work();
    println!("ζ dt = 1.5: W = {:.5e}, residual/W = {r:.2e}", l.work());
    assert!(r.abs() < 1e-3, "residual/W = {r:e}");
    let w = p.warnings();
    assert!(w.len() == 1 && w[0].contains("over-corrects"), "{w:?}");
    let unstable = MdParams::new(
        0.05,
        RATE,
        Dissipation::Drag {
            zeta: 40.0,
            nu: 1.0,
        },
    );
    assert!(unstable.validate().is_err() && Md::new(quenched(16, 0.8, 1), unstable).is_err());
}

/// One NVE run of `time` at `dt`: `(rms of E about its linear trend, drift of the
/// trend over the run, number of steps at which the contact count changed)`.
fn nve_run(sys: &System, dt: f64, time: f64) -> (f64, f64, usize) {
    let steps = (time / dt).round() as u64;
    let mut md = Md::new(sys.clone(), MdParams::new(dt, 0.0, Dissipation::None)).unwrap();
    let (mut ts, mut es) = (Vec::new(), Vec::new());
    let (mut last, mut changes) = (md.sample().contacts, 0);
    md.run(steps, |m| {
        let s = m.sample();
        ts.push(m.step_count() as f64 * dt);
        es.push(s.total_energy());
        changes += (s.contacts != last) as usize;
        last = s.contacts;
        Ok(())
    })
    .unwrap();
    // Least-squares line E(t) = a + b t; drift = b·T, fluctuation = rms residual.
    let n = es.len() as f64;
    let (mt, me) = (ts.iter().sum::<f64>() / n, es.iter().sum::<f64>() / n);
    let sxx: f64 = ts.iter().map(|t| (t - mt).powi(2)).sum();
    let b = ts
        .iter()
        .zip(&es)
        .map(|(t, e)| (t - mt) * (e - me))
        .sum::<f64>()
        / sxx;
    let rms = (ts
        .iter()
        .zip(&es)
        .map(|(t, e)| (e - me - b * (t - mt)).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    println!(
        "NVE N = {}, dt = {dt:.4}, T = {time}: E = {me:.6e}, rms fluctuation {rms:.3e}, drift over T {:.3e} (drift/rms {:.3}), contact-count changes {changes}",
        sys.pos.len(),
        b * time,
        (b * time).abs() / rms
    );
    (rms, b * time, changes)
}

/// A jammed state (φ = 0.9, 155 contacts among 64 disks) with random velocities of
/// amplitude `amp` (E = K + U, here K_pec = K).
fn vibrating(amp: f64) -> System {
    let mut sys = quenched(64, 0.90, 4);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for v in &mut sys.vel {
        *v = Vec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * amp;
    }
    sys
}

const NVE_TIME: f64 = 4000.0;

#[test]
fn nve_without_contact_changes_has_bounded_dt_squared_error_and_no_drift() {
    // Small vibrations: no contact opens or closes, the potential is smooth along
    // the trajectory and velocity Verlet is symplectic: the energy error is a
    // bounded O(dt²) oscillation (measured order 2.0), the drift is round-off
    // (measured |drift|/rms ≤ 0.002 over T = 4000, i.e. ~1e-13 relative).
    let sys = vibrating(5e-4);
    let runs: Vec<(f64, (f64, f64, usize))> = (0..3)
        .map(|k| 0.05 / 2f64.powi(k))
        .map(|dt| (dt, nve_run(&sys, dt, NVE_TIME)))
        .collect();
    for &(dt, (rms, drift, changes)) in &runs {
        assert_eq!(changes, 0, "dt = {dt}: the contact network changed");
        assert!(
            drift.abs() < 0.02 * rms,
            "dt = {dt}: drift {drift:e} is not small against the fluctuation {rms:e}"
        );
    }
    let dts: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let rms: Vec<f64> = runs.iter().map(|r| r.1 .0).collect();
    let p = slope(&dts, &rms);
    println!("NVE, fixed contacts: order of the energy fluctuation p = {p:.3}");
    assert!(p >= 1.9, "NVE fluctuation order {p:.3} < 1.9");
}

#[test]
fn nve_with_contact_changes_drifts_only_at_the_integrator_order() {
    // Larger vibrations: ~10⁴ contact openings/closings. The pair force is
    // continuous but its derivative jumps at r = σ, so the shadow-Hamiltonian
    // argument that bounds the error of velocity Verlet no longer holds: each
    // crossing of a contact within a step leaves a small energy error, and their
    // sum is a systematic drift (measured −1.4e-4 over T = 4000 at dt = 0.05, ~1e-3
    // relative, ten times the fluctuation). It is a discretisation error, not a
    // force/energy mismatch: it vanishes as dt → 0 at order ≈ 2 (measured 2.1–2.2;
    // a mismatch would not shrink with dt). LAMMPS's velocity Verlet has the same
    // property (same update, trajectories equal to 1e-8; tests/md_lammps.rs).
    let sys = vibrating(0.05);
    let runs: Vec<(f64, (f64, f64, usize))> = (0..3)
        .map(|k| 0.05 / 2f64.powi(k))
        .map(|dt| (dt, nve_run(&sys, dt, NVE_TIME)))
        .collect();
    let e = jamflow::potential::evaluate(
        &sys,
        jamflow::potential::Pairs::AllImages,
        jamflow::potential::Harmonic::default(),
        false,
    )
    .energy;
    for &(dt, (rms, drift, changes)) in &runs {
        assert!(
            changes > 10_000,
            "dt = {dt}: only {changes} contact changes"
        );
        assert!(
            drift.abs() < 2e-3 * e,
            "dt = {dt}: drift {drift:e} beyond 2e-3 of the potential energy {e:e}"
        );
        assert!(rms > 0.0);
    }
    let dts: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let drifts: Vec<f64> = runs.iter().map(|r| r.1 .1).collect();
    let pd = slope(&dts, &drifts);
    // Over T = 4000 the residual about the line holds the random-walk part of the
    // kink errors too; the O(dt²) oscillation is measured over a short window.
    let short: Vec<f64> = dts.iter().map(|&dt| nve_run(&sys, dt, 400.0).0).collect();
    let pf = slope(&dts, &short);
    println!("NVE, changing contacts: order of the drift {pd:.3}; of the fluctuation over T = 400 {pf:.3}");
    assert!(
        pd >= 1.8,
        "NVE drift order {pd:.3} < 1.8: the drift does not vanish with dt"
    );
    assert!(pf >= 1.8, "NVE fluctuation order {pf:.3} < 1.8");
}
