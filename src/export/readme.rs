//! The README of an exported bundle: how to run it, what it computes, what is
//! exact and what is approximate, and (MD) whether `jamflow md` itself could run
//! the same parameters in this box: the export allows LF gaps and skins that
//! jamflow's cell list cannot hold ([`super::MdExport::check_box`]).

use super::max_bound;
use super::{num, type_pairs, Export, DATA_FILE, DECK_FILE, PYTHON_PAIR_FILE, TABLE_FILE};
use crate::dynamics::Dissipation;
use crate::error::Result;
use crate::system::System;
use std::fmt::Write as _;

/// README text for a bundle of `sys` exported as `export`.
pub fn readme_text(sys: &System, export: &Export, source: &str) -> Result<String> {
    let pairs = type_pairs(sys)?;
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "# LAMMPS deck exported by jamflow {}\n",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        w,
        "Configuration: {} (N = {}, L = {}, φ = {}, strain {}).\n",
        source,
        sys.len(),
        num(sys.cell.side()),
        num(sys.packing_fraction()),
        num(sys.cell.strain())
    );
    let _ = writeln!(
        w,
        "Files: `{DECK_FILE}` (the deck), `{DATA_FILE}` (atom_style sphere data \
        file with velocities; masses 1 through the density column){}.\n",
        if matches!(export, Export::Qs(_)) {
            format!(", `{TABLE_FILE}` (the pair table)")
        } else {
            String::new()
        }
    );
    let _ = writeln!(w, "## Running\n");
    let _ = writeln!(
        w,
        "```sh\nlmp -in {DECK_FILE}                 # serial\nmpirun -np 4 lmp \
        -in {DECK_FILE}    # parallel (same physics; the rounding, hence a \
        chaotic trajectory, differs)\n```\n"
    );
    let _ = writeln!(
        w,
        "Run it in this directory (file names are relative), or override them: \
        `-var data FILE`, `-var out PREFIX`{}. Tested with LAMMPS 29 Sep 2021 \
        (Debian `lmp`); needs the GRANULAR package (MD; with LF across gaps also \
        the PYTHON package, for `pair python`) or the table pair style (QS, in \
        the core).\n",
        if matches!(export, Export::Qs(_)) {
            ", `-var table FILE`"
        } else {
            ""
        }
    );
    match export {
        Export::Md(e) => {
            let p = &e.params;
            let model = match p.dissipation {
                Dissipation::None => "no dissipation (NVE)".to_string(),
                Dissipation::Drag { zeta, nu } => format!(
                    "drag F = −ζ c |c|^(ν−1) with ζ = {}, ν = {}, c = v − γ̇ (y − y_lo) x̂",
                    num(zeta),
                    num(nu)
                ),
                Dissipation::Lf { zeta, gap } if gap > 0.0 => format!(
                    "LF pair damping f = −ζ (v_ij·n̂) n̂ on the pairs with surface gap r − \
                        σ_ij < {}, ζ = {}",
                    num(gap),
                    num(zeta)
                ),
                Dissipation::Lf { zeta, .. } => format!(
                    "LF pair damping f = −ζ (v_ij·n̂) n̂ on overlapping pairs, ζ = {}",
                    num(zeta)
                ),
            };
            let _ = writeln!(w, "## What it computes\n");
            let _ = writeln!(
                w,
                "Sheared MD, {} steps of dt = {} at shear rate γ̇ = {} (strain {}), \
                {model}. Velocity Verlet (`fix nve`), `fix deform 1 xy erate γ̇ remap v \
                flip yes units box`, neighbour skin {} checked every step.\n",
                e.steps,
                num(p.dt),
                num(p.rate),
                num(p.rate * p.dt * e.steps as f64),
                num(p.skin)
            );
            let _ = writeln!(
                w,
                "Outputs: the log (`log.lammps` by default) has a thermo line every {} \
                steps: `step time xy`, the virial pressure `c_pv[1] c_pv[2] c_pv[4]` \
                (P_xx, P_yy, P_xy), the total `c_pt[4]` (kinetic part with peculiar \
                velocities, `compute temp/deform`), and `f_avg[1..4]`, the same four \
                averaged over the preceding {} steps. Shear stress σ = −P_xy; η = \
                ⟨σ⟩/γ̇^ν. `traj.dump` (every {} steps, step 0 included): `id type x y vx \
                vy`, lab-frame velocities, sorted by id, `%.17g`.\n",
                e.thermo_every, e.thermo_every, e.dump_every
            );
            let _ = writeln!(
                w,
                "LAMMPS wraps atoms into the box only at neighbour rebuilds: in the dump \
                an atom may sit slightly outside the box with its velocity not yet \
                shifted by ∓γ̇L; the peculiar velocity `v − γ̇ y x̂` is continuous, so \
                use it (or the minimum image) when comparing.\n"
            );
            let _ = writeln!(w, "## Exact and approximate\n");
            let gap = p.dissipation.pair_gap();
            if gap > 0.0 {
                let _ = writeln!(
                    w,
                    "- Exact: the harmonic force F = (2/σ)(1 − r/σ) for r < σ_IJ ({}), from \
                    `pair_style python` with `{PYTHON_PAIR_FILE}` (this directory must be \
                    the working directory, or on `PYTHONPATH`), energies included; the LF \
                    damping of every pair with surface gap r − σ_IJ < {}: the granular pair \
                    (`hooke 0 ζ`, `damping velocity`) on radii enlarged by {}/2 after \
                    `read_data` (`set … diameter`; masses reset to 1); the virial. The \
                    damping edge r = σ_IJ + a may differ from jamflow's in the last bit.",
                    pairs
                        .iter()
                        .map(|&(i, j, sg)| format!("{i}–{j}: σ = {}", num(sg)))
                        .collect::<Vec<_>>()
                        .join("; "),
                    num(gap),
                    num(gap)
                );
                let _ = writeln!(
                    w,
                    "- Slow: `pair python` calls Python for every pair and step (≈ 1 s for \
                    128 atoms × 2000 steps); for large N replace it with a fine `pair_style \
                    table` of the same force (tabulated, approximate)."
                );
            } else {
                let _ = writeln!(
                    w,
                    "- Exact: the harmonic force, `pair granular hooke` with k_n = 2/σ_IJ² \
                    per type pair ({}), i.e. F = (2/σ)(1 − r/σ); the LF damping (η_n = ζ, \
                    `damping velocity`); the drag (atom-style variables, same formula and \
                    operation order as jamflow); the virial.",
                    pairs
                        .iter()
                        .map(|&(i, j, sg)| format!(
                            "{i}–{j}: σ = {}, k_n = {}",
                            num(sg),
                            num(2.0 / (sg * sg))
                        ))
                        .collect::<Vec<_>>()
                        .join("; ")
                );
                let _ = writeln!(
                    w,
                    "- Not reported: the potential energy (granular gives none; `pe` is 0)."
                );
            }
            let reach = 2.0 * sys.max_radius() + gap + p.skin;
            if let Err(crate::Error::BoxTooSmall { reason, .. }) =
                crate::neighbors::CellList::grid(sys.cell.side(), reach)
            {
                let _ = writeln!(
                    w,
                    "- Beyond jamflow in this box: `jamflow md` cannot run these parameters on \
                    this configuration, its cell list refuses it ({reason}). LAMMPS sums over \
                    every periodic image and needs no such grid; the export only requires \
                    σ_max + LF gap < L/2 (each damped pair through one image, jamflow's model) \
                    and a skin of at most L. To compare with jamflow, \
                    use a larger N (or a replicated configuration) or a smaller gap or skin."
                );
            }
            let _ = writeln!(
                w,
                "- Known LAMMPS 29 Sep 2021 behaviour: on the step that applies a tilt \
                flip, `FixDeform::pre_exchange` remaps atoms into the flipped box with \
                `Domain::remap`, which wraps an atom that has left the box across y = 0 \
                or y = L since the last rebuild *without* the `remap v` velocity shift \
                (only `Domain::pbc` applies it): such an atom keeps a spurious peculiar \
                velocity ±γ̇L. It needs an atom outside the box at that step; the \
                jamflow engine has no such jump."
            );
        }
        Export::Qs(e) => {
            let t = &e.table;
            let _ = writeln!(w, "## What it computes\n");
            let _ = writeln!(
                w,
                "Quasistatic shear, {} steps of γ0 = {}: per step `change_box all xy \
                delta γ0·L remap units box` (affine), `run 0 post no`, then `minimize {} \
                {} {} {}` with `min_style cg`, `min_modify line {} dmax {}`. When a step \
                takes |xy| above L/2 the tilt is flipped at once (`change_box all xy \
                delta ∓L units box`, no remap; `box tilt large` lets the intermediate \
                box exist, LAMMPS warns \"Triclinic box skew is large\"). `change_box` \
                keeps the image flags, so after a flip the unwrapped `xu` of an atom \
                with a non-zero y image jumps by a lattice vector: compare the pre and \
                post dumps of one step.\n",
                e.steps,
                num(e.gamma0),
                num(e.etol),
                num(e.ftol),
                e.maxiter,
                e.maxeval,
                e.line.keyword(),
                num(e.dmax)
            );
            let _ = writeln!(
                w,
                "Outputs: `QSPRE s E` (after the affine step) and `QSPOST s E fnorm` \
                (after the minimisation) lines in the log (E total, not per atom, \
                `%.17g`); dumps `qs.pre.s`, `qs.post.s`: `id xu yu` (unwrapped), sorted \
                by id.\n"
            );
            let _ = writeln!(w, "## Exact and approximate\n");
            let _ = writeln!(
                w,
                "- Approximate: energies and forces. `pair_style table linear {}` on \
                `{TABLE_FILE}`: nodes equally spaced in r² from r_lo = {}σ to σ, with \
                the exact E = (1 − r/σ)² and F = (2/σ)(1 − r/σ) at the nodes (used as \
                they are, no spline: section length = N, RSQ, outer end = cutoff). \
                Between nodes LAMMPS interpolates E and F/r linearly in r², so per pair \
                0 ≤ E_table − E ≤ h²/(16 σ r_lo³) and |F_table − F| ≤ 3h²/(16 σ \
                r_lo⁴)·(σ/r_lo), h = (σ² − r_lo²)/(N − 1): here at most {:.2e} in energy \
                and {:.2e} in force per pair. A pair in the last bin below σ (overlap \
                below h/(2σ²) = {:.1e}) has a table energy of order h²/σ⁴ instead of its \
                exact value. Pairs closer than r_lo stop LAMMPS.",
                t.n,
                num(t.rlo_frac),
                max_bound(&pairs, |sg| t.energy_bound(sg)),
                max_bound(&pairs, |sg| t.force_bound(sg)),
                max_bound(&pairs, |sg| t.spacing(sg) / (2.0 * sg * sg))
            );
            let _ = writeln!(
                w,
                "- The minimum reached depends on the minimiser below jamming (many \
                zero-energy states): compare QS runs between codes by statistics, not \
                positions."
            );
            let _ = writeln!(
                w,
                "- LAMMPS's default `quadratic` line search stalls near zero energy \
                (\"linesearch alpha is zero\"); `forcezero` converges but costs many \
                force evaluations."
            );
        }
    }
    Ok(s)
}
