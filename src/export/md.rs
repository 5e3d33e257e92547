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
/// header comment. Refuses what [`MdExport::validate`] and
/// [`MdExport::check_box`] refuse.
pub fn md_deck(sys: &System, e: &MdExport, source: &str) -> Result<String> {
    e.validate()?;
    e.check_box(sys)?;
    let pairs = type_pairs(sys)?;
    let p = &e.params;
    let mut s = String::new();
    let w = &mut s;
    header(w, sys, e, source);
    notes_forces_and_integrator(w, p.dissipation);
    notes_neighbours_and_output(w, e);
    settings(w, sys);
    match p.dissipation {
        Dissipation::Lf { zeta, gap } if gap > 0.0 => {
            gap_pair_block(w, &super::type_radii(sys)?, &pairs, zeta, gap)
        }
        d => pair_block(w, &pairs, pair_damping(d)),
    }
    super::deck_neighbor(w, p.skin);
    integrator_and_deformation(w, p.dt, p.rate);
    dissipation_fixes(w, p.rate, p.dissipation);
    super::deck_enforce2d(w, "twod");
    pressure_and_thermo(w, e.thermo_every, p.rate);
    dump_block(w, e.dump_every);
    let _ = writeln!(w, "run             {}", e.steps);
    Ok(s)
}

/// One line naming the dissipation model for the header: drag with its ζ and ν,
/// LF pair damping with its ζ, or plain NVE.
fn model_summary(d: Dissipation) -> String {
    match d {
        Dissipation::None => "no dissipation (plain NVE)".to_string(),
        Dissipation::Drag { zeta, nu } => format!("drag, zeta = {}, nu = {}", num(zeta), num(nu)),
        Dissipation::Lf { zeta, gap } if gap > 0.0 => format!(
            "LF pair damping of pairs with surface gap < {}, zeta = {}",
            num(gap),
            num(zeta)
        ),
        Dissipation::Lf { zeta, .. } => format!("LF pair damping, zeta = {}", num(zeta)),
    }
}

/// The granular pair's normal damping `η_n`: ζ for LF (the pair damping *is* the
/// dissipation), 0 for drag (applied by `fix addforce` instead) and plain NVE.
fn pair_damping(d: Dissipation) -> f64 {
    match d {
        Dissipation::Lf { zeta, .. } => zeta,
        Dissipation::None | Dissipation::Drag { .. } => 0.0,
    }
}

/// The header: what the deck is and the system ([`super::deck_header`]), then the
/// model, shear rate, time step and run length.
fn header(w: &mut String, sys: &System, e: &MdExport, source: &str) {
    let p = &e.params;
    super::deck_header(w, "sheared MD of harmonic soft disks", sys, source);
    let _ = writeln!(
        w,
        "# model: {}; shear rate {}; dt {}; {} steps",
        model_summary(p.dissipation),
        num(p.rate),
        num(p.dt),
        e.steps
    );
    let _ = writeln!(w, "#");
}

/// The deck's comments on the pair force (granular hooke, exact; no energy), the
/// integrator with `fix deform … remap v flip yes`, and the drag: the mapping of
/// [`pair_block`], [`integrator_and_deformation`] and [`drag_fix`] for the reader
/// of the deck.
fn notes_forces_and_integrator(w: &mut String, d: Dissipation) {
    let gap = d.pair_gap();
    if gap > 0.0 {
        let _ = writeln!(
            w,
            "# LF across gaps < {a}: the granular pair (radii enlarged by {a}/2 after read_data, masses",
            a = num(gap)
        );
        let _ = writeln!(
            w,
            "#   reset to 1) damps every pair with r < sigma_IJ + {}; the harmonic force comes from",
            num(gap)
        );
        let _ = writeln!(
            w,
            "#   pair python (jamflow_harmonic.py, exact formula, energies too) at r < sigma_IJ."
        );
    }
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
}

/// The deck's comments on the neighbour list (skin, checked every step), the
/// thermo and dump output and how to read it (σ = −pxy; wrapped only at
/// rebuilds, so compare peculiar velocities), and how to run the deck: the
/// mapping of [`super::deck_neighbor`], [`pressure_and_thermo`] and
/// [`dump_block`] for the reader of the deck. Ends the header with a blank line.
fn notes_neighbours_and_output(w: &mut String, e: &MdExport) {
    let _ = writeln!(
        w,
        "# Neighbour list: skin {}, considered every step, rebuilt when an atom moved more",
        num(e.params.skin)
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
    super::deck_run_hint(w);
    let _ = writeln!(
        w,
        "#   optional: -var data FILE (default config.data), -var out PREFIX (default traj)"
    );
    let _ = writeln!(w);
}

/// The settings block ([`super::deck_settings`]) with the deck variables `data`
/// and `out`, and before `read_data`: `comm_modify vel yes` (ghost atoms carry
/// velocities: `pair granular` refuses to run without them, and the LF damping
/// of a pair across the boundary uses them, with the `γ̇L` shift of `remap v`),
/// and `box tilt large` only for a tilt beyond `L/2`.
fn settings(w: &mut String, sys: &System) {
    let mut before_read_data = vec!["comm_modify     vel yes"];
    if sys.cell.tilt().abs() > 0.5 * sys.cell.side() {
        // Never reached for jamflow-written files (folded tilt), kept for safety.
        before_read_data.push("box             tilt large");
    }
    super::deck_settings(
        w,
        &[("data", "config.data"), ("out", "traj")],
        &before_read_data,
    );
}

/// The conservative force, exact: `pair_style granular` with
/// `hooke k_n η_n`, `k_n = 2/σ_IJ²` for every type pair `(I, J, σ_IJ)` of
/// `pairs` (the 1–2 pair set explicitly), so `F_n = (2/σ)(1 − r/σ)` without
/// tabulation; `η_n` ([`pair_damping`]) with `damping velocity` is the LF
/// damping `−η_n (v_ij·n̂) n̂`; no tangential force.
fn pair_block(w: &mut String, pairs: &[(u32, u32, f64)], eta_n: f64) {
    let _ = writeln!(w, "pair_style      granular");
    for &(i, j, sigma) in pairs {
        let kn = 2.0 / (sigma * sigma);
        let _ = writeln!(
            w,
            "pair_coeff      {i} {j} hooke {} {} tangential linear_nohistory 0.0 0.0 damping velocity",
            num(kn),
            num(eta_n)
        );
    }
}

/// LF damping across surface gaps up to `a > 0`: the granular pair decides
/// "in contact" from the atom radii, so every radius is enlarged by `a/2` after
/// `read_data` (`set type I diameter d_I + a`, then `set group all mass 1.0`:
/// the masses stay 1), which makes the granular contact distance
/// `σ_IJ + a`; its `hooke 0 ζ … damping velocity` then gives exactly the
/// damping `−ζ (v_ij·n̂) n̂` of every pair with `r < σ_IJ + a`, and no
/// elastic force. The harmonic force, which must still act at `r < σ_IJ`, comes
/// from `pair_style python` with [`super::PYTHON_PAIR_FILE`] (exact formula,
/// energies too; one Python call per pair, so slow at large N), the true
/// diameters `d_I = 2 r_I` passed as its element names, both overlaid with
/// `hybrid/overlay`. Rounding: LAMMPS's contact test `r < r_I' + r_J'` with
/// `r_I' = (d_I + a)/2` may differ from jamflow's `r < σ_IJ + a` in the last
/// bit (a pair exactly at the damping edge).
fn gap_pair_block(w: &mut String, radii: &[f64], pairs: &[(u32, u32, f64)], zeta: f64, gap: f64) {
    let _ = writeln!(
        w,
        "# LF damping up to surface gap {a}: radii enlarged by {a}/2 for the granular pair only",
        a = num(gap)
    );
    for (k, &r) in radii.iter().enumerate() {
        let _ = writeln!(
            w,
            "set             type {} diameter {}",
            k + 1,
            num(2.0 * r + gap)
        );
    }
    let _ = writeln!(w, "set             group all mass 1.0");
    let sigma_max = super::max_bound(pairs, |s| s);
    let _ = writeln!(
        w,
        "pair_style      hybrid/overlay python {} granular",
        num(sigma_max)
    );
    let names: Vec<String> = radii.iter().map(|&r| num(2.0 * r)).collect();
    let module = super::PYTHON_PAIR_FILE.trim_end_matches(".py");
    let _ = writeln!(
        w,
        "pair_coeff      * * python {module}.Harmonic {}",
        names.join(" ")
    );
    for &(i, j, _) in pairs {
        let _ = writeln!(
            w,
            "pair_coeff      {i} {j} granular hooke 0.0 {} tangential linear_nohistory 0.0 0.0 damping velocity",
            num(zeta)
        );
    }
}

/// The time step and the integrator, velocity Verlet (`fix nve`, the engine's
/// order), then the shear: `fix deform 1 xy erate γ̇ remap v flip yes units box`
/// advances the tilt by `γ̇L·dt` at the end of every step, flips it when
/// `|xy| > L/2` and shifts `v_x` by `∓γ̇L` for atoms wrapped across `y`; no
/// deform at `γ̇ = 0`.
fn integrator_and_deformation(w: &mut String, dt: f64, rate: f64) {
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
}

/// The dissipation's own fixes: the drag of any ν through [`drag_fix`]; none
/// for LF (its damping is `η_n` of the pair, [`pair_damping`]) and none for
/// plain NVE.
fn dissipation_fixes(w: &mut String, rate: f64, d: Dissipation) {
    match d {
        Dissipation::Drag { zeta, nu } => drag_fix(w, rate, zeta, nu),
        Dissipation::Lf { .. } | Dissipation::None => {}
    }
}

/// The drag `F = −ζ c |c|^(ν−1)` on the peculiar velocity
/// `c = v − γ̇ (y − y_lo) x̂`: atom-style variables `cx`, `fx`, `fy` (evaluated
/// in `post_force`, at `x(t+dt)`, `v(t+dt/2)`, the engine's order) applied by
/// `fix addforce v_fx v_fy 0`; ν = 1 by [`linear_drag`], any other ν by
/// [`power_law_drag`].
fn drag_fix(w: &mut String, rate: f64, zeta: f64, nu: f64) {
    let mz = num(-zeta);
    let _ = writeln!(w, "variable        cx atom vx-{}*(y-ylo)", paren(rate));
    if nu == 1.0 {
        linear_drag(w, &mz);
    } else {
        power_law_drag(w, &mz, nu);
    }
    let _ = writeln!(w, "fix             drag all addforce v_fx v_fy 0.0");
}

/// ν = 1 without `pow`: `fx = −ζ c_x`, `fy = −ζ c_y` (`mz` is `−ζ` as written).
fn linear_drag(w: &mut String, mz: &str) {
    let _ = writeln!(w, "variable        fx atom {mz}*v_cx");
    let _ = writeln!(w, "variable        fy atom {mz}*vy");
}

/// ν ≠ 1: `p = |c|^(ν−1)` and `fx = c_x·(−ζ p)`, in the operation order of
/// [`crate::dynamics`], so both codes round alike given equal inputs (`mz` is
/// `−ζ` as written).
fn power_law_drag(w: &mut String, mz: &str, nu: f64) {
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

/// The stress output every `k` steps: the virial pressure `c_pv` (exact; the LF
/// damping enters it), the total pressure `c_pt` with the kinetic part of the
/// peculiar velocities (`temp/deform` when sheared, plain `temp` at `γ̇ = 0`),
/// and `f_avg`, their means over the preceding `k` steps (`fix ave/time 1 k k`);
/// thermo unnormalised at `%.17g`.
fn pressure_and_thermo(w: &mut String, k: u64, rate: f64) {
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
}

/// The trajectory: `id type x y vx vy` (lab frame) every `dump_every` steps to
/// `${out}.dump`, sorted by id, `%.17g`, with `ITEM: TIME` in every frame
/// (`jamflow analyze` takes the time step from it). Ends the output block with a
/// blank line.
fn dump_block(w: &mut String, dump_every: u64) {
    let _ = writeln!(
        w,
        "dump            traj all custom {} ${{out}}.dump id type x y vx vy",
        dump_every
    );
    let _ = writeln!(
        w,
        "dump_modify     traj sort id format float %.17g time yes"
    );
    let _ = writeln!(w);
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
        let d = md_deck(&s, &export(Dissipation::lf(0.1), 1e-3), "t").unwrap();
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
