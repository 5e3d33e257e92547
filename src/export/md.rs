//! The MD deck (mapping in [`super`]): granular hooke pair (exact), `fix nve`,
//! `fix deform … remap v flip yes`, drag through `fix addforce` with atom-style
//! variables or LF damping in the pair, thermo and dump output.

use super::{num, type_pairs, MdExport};
use crate::dynamics::Dissipation;
use crate::error::Result;
use crate::system::System;
use std::fmt::Write as _;

/// The MD deck for `sys` (the data file it reads is written separately; its path
/// is the deck variable `data`, default `config.data`; outputs go to
/// `${out}.dump`, default `traj.dump`). `source` names the configuration in the
/// header comment.
pub fn md_deck(sys: &System, e: &MdExport, source: &str) -> Result<String> {
    e.validate()?;
    let pairs = type_pairs(sys)?;
    let p = &e.params;
    let (rate, dt) = (p.rate, p.dt);
    let (model, eta_n) = match p.dissipation {
        Dissipation::None => ("no dissipation (plain NVE)".to_string(), 0.0),
        Dissipation::Drag { zeta, nu } => {
            (format!("drag, zeta = {}, nu = {}", num(zeta), num(nu)), 0.0)
        }
        Dissipation::Lf { zeta } => (format!("LF pair damping, zeta = {}", num(zeta)), zeta),
    };
    let l = sys.cell.side();
    let mut s = String::new();
    let w = &mut s;
    super::deck_header(w, "sheared MD of harmonic soft disks", sys, source);
    let _ = writeln!(
        w,
        "# model: {model}; shear rate {}; dt {}; {} steps",
        num(rate),
        num(dt),
        e.steps
    );
    let _ = writeln!(w, "#");
    let _ = writeln!(
        w,
        "# Pair force, exact: pair granular hooke, F_n = k_n (sigma_IJ - r), k_n = 2/sigma_IJ^2,"
    );
    let _ = writeln!(
        w,
        "#   i.e. (2/sigma)(1 - r/sigma); eta_n = zeta (LF) or 0; no tangential force."
    );
    let _ = writeln!(
        w,
        "#   Granular reports no energy (pe = 0); the virial is exact."
    );
    let _ = writeln!(
        w,
        "# Integrator: velocity Verlet (fix nve); fix deform advances the tilt at the end of"
    );
    let _ = writeln!(
        w,
        "#   every step (forces use the previous tilt), flips it when |xy| > L/2, and remap v"
    );
    let _ = writeln!(
        w,
        "#   gives v_x -= rate*L to an atom wrapped across y = L (+= across y = 0)."
    );
    let _ = writeln!(
        w,
        "# Drag (fix addforce, atom-style variables at x(t+dt), v(t+dt/2)):"
    );
    let _ = writeln!(w, "#   F = -zeta c |c|^(nu-1), c = v - rate (y - ylo) x.");
    let _ = writeln!(
        w,
        "# Neighbour list: skin {}, considered every step, rebuilt when an atom moved more",
        num(p.skin)
    );
    let _ = writeln!(w, "#   than skin/2 (check yes): no pair is ever missed.");
    let _ = writeln!(
        w,
        "# Output: thermo every {} steps: c_pv[1] c_pv[2] c_pv[4] = virial pxx pyy pxy,",
        e.thermo_every
    );
    let _ = writeln!(w, "#   c_pt[4] = total pxy (peculiar kinetic part via temp/deform), f_avg[1..4] = their means");
    let _ = writeln!(
        w,
        "#   over the last {} steps; dump every {} steps: id type x y vx vy (lab frame).",
        e.thermo_every, e.dump_every
    );
    let _ = writeln!(
        w,
        "#   Shear stress sigma = -pxy. Between rebuilds atoms may sit slightly outside the box"
    );
    let _ = writeln!(
        w,
        "#   (unwrapped, velocity unshifted): the peculiar velocity v - rate*y x is continuous."
    );
    let _ = writeln!(
        w,
        "# Run: lmp -in in.jamflow   (or mpirun -np 4 lmp -in in.jamflow)"
    );
    let _ = writeln!(
        w,
        "#   optional: -var data FILE (default config.data), -var out PREFIX (default traj)"
    );
    let _ = writeln!(w);
    let _ = writeln!(w, "variable        data index config.data");
    let _ = writeln!(w, "variable        out index traj");
    let _ = writeln!(w, "units           lj");
    let _ = writeln!(w, "dimension       2");
    let _ = writeln!(w, "boundary        p p p");
    let _ = writeln!(w, "atom_style      sphere");
    let _ = writeln!(w, "comm_modify     vel yes");
    if sys.cell.tilt().abs() > 0.5 * l {
        // Never reached for jamflow-written files (folded tilt), kept for safety.
        let _ = writeln!(w, "box             tilt large");
    }
    let _ = writeln!(w, "read_data       ${{data}}");
    let _ = writeln!(w);
    let _ = writeln!(w, "pair_style      granular");
    for &(i, j, sigma) in &pairs {
        let kn = 2.0 / (sigma * sigma);
        let _ = writeln!(
            w,
            "pair_coeff      {i} {j} hooke {} {} tangential linear_nohistory 0.0 0.0 damping velocity",
            num(kn),
            num(eta_n)
        );
    }
    let _ = writeln!(w, "neighbor        {} bin", num(p.skin));
    let _ = writeln!(w, "neigh_modify    every 1 delay 0 check yes");
    let _ = writeln!(w, "timestep        {}", num(dt));
    let _ = writeln!(w);
    let _ = writeln!(w, "fix             integrate all nve");
    if rate != 0.0 {
        let _ = writeln!(
            w,
            "fix             shear all deform 1 xy erate {} remap v flip yes units box",
            num(rate)
        );
    }
    if let Dissipation::Drag { zeta, nu } = p.dissipation {
        let mz = num(-zeta);
        let _ = writeln!(w, "variable        cx atom vx-{}*(y-ylo)", paren(rate));
        if nu == 1.0 {
            let _ = writeln!(w, "variable        fx atom {mz}*v_cx");
            let _ = writeln!(w, "variable        fy atom {mz}*vy");
        } else {
            let half_exp = 0.5 * (nu - 1.0);
            let _ = writeln!(w, "variable        c2 atom v_cx*v_cx+vy*vy");
            // |c|^(ν−1) = (c²)^((ν−1)/2), 0 at c = 0 without evaluating 0^negative:
            // (c² + [c² = 0])^h · [c² > 0] (adding 0 and multiplying by 1 are exact;
            // LAMMPS 29 Sep 2021 has no `ternary()`).
            let _ = writeln!(
                w,
                "variable        p atom (v_c2+(v_c2==0.0))^({})*(v_c2>0.0)",
                num(half_exp)
            );
            let _ = writeln!(w, "variable        fx atom v_cx*({mz}*v_p)");
            let _ = writeln!(w, "variable        fy atom vy*({mz}*v_p)");
        }
        let _ = writeln!(w, "fix             drag all addforce v_fx v_fy 0.0");
    }
    let _ = writeln!(w, "fix             twod all enforce2d");
    let _ = writeln!(w);
    let k = e.thermo_every;
    let _ = writeln!(w, "compute         pv all pressure NULL virial");
    if rate != 0.0 {
        let _ = writeln!(w, "compute         tpec all temp/deform");
    } else {
        let _ = writeln!(w, "compute         tpec all temp");
    }
    let _ = writeln!(w, "compute         pt all pressure tpec");
    let _ = writeln!(
        w,
        "fix             avg all ave/time 1 {k} {k} c_pv[1] c_pv[2] c_pv[4] c_pt[4]"
    );
    let _ = writeln!(
        w,
        "thermo_style    custom step time xy c_pv[1] c_pv[2] c_pv[4] c_pt[4] f_avg[1] f_avg[2] f_avg[3] f_avg[4]"
    );
    let _ = writeln!(w, "thermo_modify   norm no format float %.17g");
    let _ = writeln!(w, "thermo          {k}");
    let _ = writeln!(
        w,
        "dump            traj all custom {} ${{out}}.dump id type x y vx vy",
        e.dump_every
    );
    let _ = writeln!(
        w,
        "dump_modify     traj sort id format float %.17g time yes"
    );
    let _ = writeln!(w);
    let _ = writeln!(w, "run             {}", e.steps);
    Ok(s)
}

/// A number inside a variable formula, parenthesised when negative.
fn paren(x: f64) -> String {
    if x < 0.0 || (x == 0.0 && x.is_sign_negative()) {
        format!("({})", num(x))
    } else {
        num(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::MdParams;

    fn export(d: Dissipation, rate: f64) -> MdExport {
        MdExport {
            params: MdParams::new(0.05, rate, d),
            steps: 100,
            dump_every: 10,
            thermo_every: 5,
        }
    }

    #[test]
    fn drag_deck_has_the_mapping() {
        let s = System::bidisperse(8, 0.8, 1).unwrap();
        let d = md_deck(
            &s,
            &export(Dissipation::Drag { zeta: 0.1, nu: 1.0 }, 1e-3),
            "t",
        )
        .unwrap();
        for needle in [
            "pair_coeff      1 2 hooke 1.3888888888888888 0.0 tangential linear_nohistory 0.0 0.0 damping velocity",
            "fix             shear all deform 1 xy erate 0.001 remap v flip yes units box",
            "variable        cx atom vx-0.001*(y-ylo)",
            "variable        fx atom -0.1*v_cx",
            "neigh_modify    every 1 delay 0 check yes",
            "dump_modify     traj sort id format float %.17g time yes",
            "run             100",
        ] {
            assert!(d.contains(needle), "missing `{needle}` in\n{d}");
        }
        assert!(!d.contains("variable        p atom"), "ν = 1 without pow");
        assert!(!d.contains("box             tilt large"));
    }

    #[test]
    fn power_law_and_lf_and_nve() {
        let s = System::bidisperse(8, 0.8, 1).unwrap();
        let d = md_deck(
            &s,
            &export(
                Dissipation::Drag {
                    zeta: 0.1,
                    nu: 2.0 / 3.0,
                },
                -2e-3,
            ),
            "t",
        )
        .unwrap();
        assert!(
            d.contains("(v_c2+(v_c2==0.0))^(-0.16666666666666669)*(v_c2>0.0)"),
            "{d}"
        );
        assert!(d.contains("vx-(-0.002)*(y-ylo)"), "{d}");
        let d = md_deck(&s, &export(Dissipation::Lf { zeta: 0.1 }, 1e-3), "t").unwrap();
        assert!(
            d.contains("hooke 2.0 0.1 tangential") && !d.contains("\nfix             drag"),
            "{d}"
        );
        let d = md_deck(&s, &export(Dissipation::None, 0.0), "t").unwrap();
        assert!(
            !d.contains("\nfix             shear")
                && !d.contains("\nfix             drag")
                && d.contains("compute         tpec all temp\n")
        );
    }
}
