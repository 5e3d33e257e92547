//! LAMMPS's golden MD dumps analysed against LAMMPS's own thermo output.

use super::*;

/// LAMMPS's golden MD runs (golden/md/, LAMMPS 29 Sep 2021): `analyze` of its
/// own dumps reproduces its own thermo output. Drag (ν = 1): the virial and the
/// total `P_xy` at every dumped step (setup frame included), as means over the
/// 21 frames. LF: the setup frame alone, where granular damping saw the dumped
/// velocities, so its virial includes the dissipative pair forces exactly.
#[test]
fn lammps_golden_dumps_reproduce_lammps_thermo() {
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("golden/md");
    let thermo = |case: &str| -> Vec<(u64, f64, f64)> {
        let text = std::fs::read_to_string(golden.join(case).join("lammps_thermo.csv")).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("step,xy,pxx_virial,pyy_virial,pxy_virial,pxy_total")
        );
        lines
            .map(|l| {
                let v: Vec<&str> = l.split(',').collect();
                (
                    v[0].parse().unwrap(),
                    v[4].parse().unwrap(),
                    v[5].parse().unwrap(),
                )
            })
            .collect()
    };
    let parts = |case: &str| {
        let p = golden.join(case).join("input.data");
        Particles::from_system(&read_data(&p).unwrap().0, &p)
    };
    // Drag, every frame.
    let case = "traj_nu1";
    let mut o = Options::new(Mode::Md);
    o.zeta = 0.1;
    let dump = golden.join(case).join("lammps.dump");
    let a = analyze(&[dump], &o, Some(&parts(case)), &mut |_| {}).unwrap();
    // The time step from LAMMPS's ITEM: TIME, the rate from the tilts.
    assert_eq!(a.summary["analyze"]["dt_source"], "ITEM: TIME");
    let dt = a.summary["analyze"]["dt"].as_f64().unwrap();
    assert!((dt - 0.05).abs() < 1e-12, "dt {dt}");
    let rate = a.summary["rate"].as_f64().unwrap();
    assert!((rate - 0.01).abs() < 1e-9 * 0.01, "rate {rate}");
    // The run's rate given: LAMMPS's tilts pass the check against it.
    let mut given = o.clone();
    given.rate = Some(0.01);
    let dump = golden.join(case).join("lammps.dump");
    let g = analyze(&[dump], &given, Some(&parts(case)), &mut |_| {}).unwrap();
    assert_eq!(g.summary["analyze"]["rate_source"], "--rate");
    let rows: Vec<_> = thermo(case)
        .into_iter()
        .filter(|r| r.0 % 100 == 0)
        .collect();
    assert_eq!(
        a.summary["steady_samples"].as_u64(),
        Some(rows.len() as u64)
    );
    let n = rows.len() as f64;
    let scale = rows.iter().map(|r| r.1.abs()).fold(0.0, f64::max);
    let pxy_virial = rows.iter().map(|r| r.1).sum::<f64>() / n;
    let pxy_total = rows.iter().map(|r| r.2).sum::<f64>() / n;
    let d = (est(&a.summary, "shear_stress_el").0 + pxy_virial).abs();
    assert!(d < 1e-12 * scale, "{case}: σ_el vs pxy_virial: {d:e}");
    let d = (a.summary["shear_stress"].as_f64().unwrap() + pxy_total).abs();
    assert!(d < 1e-12 * scale, "{case}: σ vs pxy_total: {d:e}");

    // LF, the setup frame (its 11 + 128 lines) with the run's rate and time
    // step (one frame's ITEM: TIME does not give it).
    let case = "traj_lf";
    let text = std::fs::read_to_string(golden.join(case).join("lammps.dump")).unwrap();
    let first: String = text
        .lines()
        .take(11 + 128)
        .map(|l| format!("{l}\n"))
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("setup.dump");
    std::fs::write(&p, first).unwrap();
    let mut o = Options::new(Mode::Md);
    o.zeta = 0.1;
    o.lf = true;
    o.rate = Some(0.01);
    o.dt = Some(0.05);
    let a = analyze(&[p], &o, Some(&parts(case)), &mut |_| {}).unwrap();
    let (step, pv, pt) = thermo(case)[0];
    assert_eq!(
        (step, a.summary["analyze"]["first_timestep"].as_u64()),
        (0, Some(0))
    );
    let sd = est(&a.summary, "shear_stress_diss").0;
    assert!(
        sd.abs() > 1e-2 * pv.abs(),
        "the damping is part of it: {sd:e}"
    );
    let d = (est(&a.summary, "shear_stress_el").0 + pv).abs();
    assert!(
        d < 1e-12 * pv.abs(),
        "{case}: σ_el vs pxy_virial at step 0: {d:e}"
    );
    let d = (a.summary["shear_stress"].as_f64().unwrap() + pt).abs();
    assert!(
        d < 1e-12 * pt.abs(),
        "{case}: σ vs pxy_total at step 0: {d:e}"
    );
}
