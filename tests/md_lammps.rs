//! MD trajectories against LAMMPS (golden/md/, made by `reference/md/regen_md.py`
//! from decks exported by `jamflow export-lammps`; see reference/md/README.md).
//!
//! - `trajectories_match_lammps_within_the_chaos_bound`: five cases (drag
//!   ν = 2/3, 1, 4/3, LF in contacts and LF across gaps below 0.1, whose deck
//!   overlays `pair python` for the harmonic force and granular damping on
//!   radii enlarged by 0.05; N = 128, φ = 0.82, ζ = 0.1, γ̇ = 0.01, dt = 0.05,
//!   2000 steps from strain 0.3 to 1.3: one tilt flip, dozens of boundary
//!   crossings). jamflow's engine reruns every case from the stored initial state;
//!   each LAMMPS dump frame (every 100 steps) is compared with jamflow's
//!   configuration: positions through the minimum image of the step's force box,
//!   peculiar velocities `c = v − γ̇ y x̂` (continuous across the boundary, so the
//!   two codes may wrap at different steps). The dynamics is chaotic: a jamflow
//!   run whose initial x are moved by 1e−15 (one ulp) diverges from the
//!   unperturbed one exponentially, and the LAMMPS–jamflow deviation follows the
//!   same curve. Asserted per frame: deviation ≤ 100 × (the 1e−15 envelope so far)
//!   plus 1e−13, and ≤ 1e−8 wherever that envelope is below 1e−10 (a horizon that must
//!   include the flip). The growth rates are printed.
//! - `virial_along_trajectories_matches_lammps_thermo`: LAMMPS's virial pressure
//!   tensor every 10 steps against jamflow's samples, same chaos bound.
//! - `comparison_detects_a_model_error`: ζ changed by 1e−6 (relative) in jamflow
//!   violates the bound (the test can fail).
//! - `lammps_flip_remap_kick`: the flip/remap-v case. LAMMPS 29 Sep 2021 applies a
//!   pending tilt flip in `FixDeform::pre_exchange` with `Domain::remap`, which
//!   wraps an atom that left the box across y = L since the last neighbour rebuild
//!   without `remap v`'s `v_x −= γ̇L` (only `Domain::pbc` shifts velocities): that
//!   atom's peculiar velocity jumps by +γ̇L. jamflow has no jump. The test checks
//!   that the stored LAMMPS data show exactly that kick and nothing else.

mod common;
#[path = "common/md_ref.rs"]
mod md_ref;

use md_ref::*;

const TRAJ_CASES: &[&str] = &[
    "traj_nu0.667",
    "traj_nu1",
    "traj_nu1.333",
    "traj_lf",
    "traj_lfgap",
];

fn golden(case: &str) -> std::path::PathBuf {
    common::repo_root().join("golden/md").join(case)
}

#[test]
fn trajectories_match_lammps_within_the_chaos_bound() {
    let mut fails = Vec::new();
    for case in TRAJ_CASES {
        let c = load_traj(&golden(case));
        let cmp = compare(&c, c.params);
        fails.extend(check_case(&c, &cmp, true));
        // The initial frame is the stored input itself (LAMMPS read it back).
        assert!(
            cmp.dev[0].pos < 1e-13 && cmp.dev[0].pec < 1e-15,
            "{case}: frame 0 {:?}",
            cmp.dev[0]
        );
        // Enough boundary crossings to exercise the wrap and the velocity shift.
        let cr = cmp.run.crossings;
        assert!(cr.x >= 20 && cr.y >= 4, "{case}: too few crossings {cr:?}");
    }
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}

#[test]
fn virial_along_trajectories_matches_lammps_thermo() {
    let mut fails = Vec::new();
    for case in TRAJ_CASES {
        let c = load_traj(&golden(case));
        let cmp = compare(&c, c.params);
        let area = c.start.cell.area();
        let scale = c
            .thermo
            .iter()
            .map(|r| r[1].abs().max(r[2].abs()))
            .fold(0.0, f64::max);
        let mut envelope = 0.0f64;
        let mut worst = (0.0f64, 0u64);
        assert_eq!(c.thermo.len(), cmp.run.thermo.len(), "{case}: thermo rows");
        for ((r, s), p) in c
            .thermo
            .iter()
            .zip(&cmp.run.thermo)
            .zip(&cmp.perturbed.thermo)
        {
            assert_eq!(r[0] as u64, s.step);
            let pj = s.pressure_virial();
            let pp = p.pressure_virial();
            let jam = [pj[(0, 0)], pj[(1, 1)], pj[(0, 1)]];
            let per = [pp[(0, 0)], pp[(1, 1)], pp[(0, 1)]];
            let tot = s.pressure()[(0, 1)];
            let tot_p = p.pressure()[(0, 1)];
            let mut d = (r[4] - tot).abs();
            let mut e = (tot_p - tot).abs();
            for k in 0..3 {
                d = d.max((r[k + 1] - jam[k]).abs());
                e = e.max((per[k] - jam[k]).abs());
            }
            envelope = envelope.max(e);
            let bound = CHAOS_FACTOR * envelope + 1e-12 * scale;
            if d > worst.0 {
                worst = (d, s.step);
            }
            if !(d <= bound) {
                fails.push(format!(
                    "{case} step {}: pressure differs by {d:.3e} > {bound:.3e} (scale {scale:.3e}, area {area})",
                    s.step
                ));
            }
        }
        println!(
            "{case}: virial pressure (pxx pyy pxy) and total pxy every {} steps: worst |ΔP| = {:.3e} at step {} (|P| ≤ {scale:.3e}); final 1e-15 self envelope {envelope:.3e}",
            c.thermo_every, worst.0, worst.1
        );
    }
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}

#[test]
fn comparison_detects_a_model_error() {
    let c = load_traj(&golden("traj_nu1"));
    let mut wrong = c.params;
    if let jamflow::dynamics::Dissipation::Drag { zeta, nu } = wrong.dissipation {
        wrong.dissipation = jamflow::dynamics::Dissipation::Drag {
            zeta: zeta * (1.0 + 1e-6),
            nu,
        };
    }
    let right = compare(&c, c.params);
    let at: Vec<u64> = c.frames.iter().map(|f| f.timestep).collect();
    let run = run_jamflow(&c.start, wrong, &at, c.thermo_every);
    let bad = Comparison {
        dev: c
            .frames
            .iter()
            .zip(&run.snaps)
            .map(|(f, s)| deviation(f, &s.sys, c.params.rate, &s.force_box))
            .collect(),
        selfdev: right.selfdev.clone(),
        run,
        perturbed: right.perturbed,
    };
    let fails = check_case(&c, &bad, false);
    println!(
        "ζ(1 + 1e-6): {} frames fail, first: {:?}",
        fails.len(),
        fails.first()
    );
    assert!(!fails.is_empty(), "a 1e-6 error in ζ went undetected");
}

#[test]
fn lammps_flip_remap_kick() {
    let dir = golden("flip_remap_bug");
    let prov: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("provenance.json")).unwrap())
            .unwrap();
    let moved = prov["input"]["moved_atom_id"].as_u64().unwrap() as usize;
    let c = load_traj(&dir);
    let cmp = compare(&c, c.params);
    let rate = c.params.rate;
    let l = c.start.cell.side();
    let kick = rate * l;
    // Steps: 1 the atom crosses y = L (LAMMPS keeps it outside, unwrapped);
    // LAMMPS applies the flip on the step after the tilt passes L/2.
    let mut flip_frame = None;
    for (k, (f, d)) in c.frames.iter().zip(&cmp.dev).enumerate() {
        let j = f.id.iter().position(|&i| i as usize == moved).unwrap();
        let (rl, vl) = (f.pos[j], f.vel.as_ref().unwrap()[j]);
        let s = &cmp.run.snaps[k];
        let cl = vl - jamflow::ShearBox::streaming(rate, rl.y);
        let cj = s.sys.vel[moved - 1] - jamflow::ShearBox::streaming(rate, s.sys.pos[moved - 1].y);
        println!(
            "step {}: LAMMPS tilt {:+.6}, atom {moved} y_L = {:.6} (L = {l:.6}), c_x LAMMPS {:+.6e} jamflow {:+.6e}; max |Δc| {:.3e}",
            f.timestep,
            f.tilt,
            rl.y,
            cl.x,
            cj.x,
            d.pec
        );
        if flip_frame.is_none() && (cl.x - cj.x) > 0.5 * kick {
            flip_frame = Some(k);
        }
    }
    let k = flip_frame.expect("the stored LAMMPS run shows no flip kick: has LAMMPS changed?");
    let f = &c.frames[k];
    let prev = &c.frames[k - 1];
    assert!(
        prev.tilt > 0.0 && f.tilt < 0.0,
        "the kick is on the flip step (tilt {} → {})",
        prev.tilt,
        f.tilt
    );
    assert!(
        cmp.dev[k - 1].outside_y >= 1,
        "the atom sat outside the box before the flip"
    );
    assert!(
        cmp.dev[k - 1].pec < 1e-12,
        "agreement before the flip: {:?}",
        cmp.dev[k - 1]
    );
    let j = f.id.iter().position(|&i| i as usize == moved).unwrap();
    let (rl, vl) = (f.pos[j], f.vel.as_ref().unwrap()[j]);
    let s = &cmp.run.snaps[k];
    let cl = vl - jamflow::ShearBox::streaming(rate, rl.y);
    let cj = s.sys.vel[moved - 1] - jamflow::ShearBox::streaming(rate, s.sys.pos[moved - 1].y);
    // The kick is γ̇L, reduced by the linear drag of the same step's second half
    // kick (the remap happens before the forces): γ̇L (1 − ζ dt/2).
    let zeta = c.params.dissipation.zeta();
    let want = kick * (1.0 - 0.5 * zeta * c.params.dt);
    println!(
        "kick on the flip step (step {}): {:.9e}, γ̇L (1 − ζ dt/2) = {want:.9e}",
        f.timestep,
        cl.x - cj.x
    );
    assert!(
        ((cl.x - cj.x) - want).abs() < 1e-6 * kick,
        "kick {} vs γ̇L (1 − ζ dt/2) = {want}",
        cl.x - cj.x
    );
    // Every other particle still agrees (the kicked one pushes its neighbours
    // only from the next step on).
    for (m, &id) in f.id.iter().enumerate() {
        if id as usize == moved {
            continue;
        }
        let i = id as usize - 1;
        let c_l = f.vel.as_ref().unwrap()[m] - jamflow::ShearBox::streaming(rate, f.pos[m].y);
        let c_j = s.sys.vel[i] - jamflow::ShearBox::streaming(rate, s.sys.pos[i].y);
        assert!(
            (c_l - c_j).norm() < 1e-12,
            "id {id} differs on the flip step"
        );
    }
    assert!(
        (rl.y - s.sys.pos[moved - 1].y).abs() < 1e-12,
        "same wrapped position"
    );
}
