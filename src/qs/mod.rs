//! Quasistatic shear (DESIGN §1 "Quasistatic"): affine strain steps, each followed
//! by an energy minimisation, with the per-step record and the non-affine
//! displacements `Δ_i` that the QS observables ([`observe`]) are built from.
//!
//! Contract:
//! - One step ([`step`]): `System::shear_affinely(γ₀)` (tilt `+= γ₀L`, folded;
//!   `x_i += γ₀ y_i`, wrapped; a `γ₀` too large for f64 to resolve the move is
//!   refused, [`System::check_affine_strain`]), then minimise with [`Minimizer`] (CG by default, as
//!   in the paper; FIRE 2.0 as an option). The neighbour list is built afresh at the
//!   start of every step, so a step depends on the configuration only (which makes
//!   checkpoint/resume bit-for-bit).
//! - Below jamming the minimum is `E = 0` exactly. The minimiser works on the disk
//!   energy with radii inflated by `1 + ε` ([`QsParams::margin`], default 10⁻⁹)
//!   and stops as soon as the *true* energy is exactly zero — a strictly tighter
//!   end point than any force tolerance. If that does not happen (above jamming) it
//!   continues on the true energy to force balance. The margin moves the end point
//!   by `O(εσ)`, i.e. `Δ` by `O(εσ/γ₀) ≲ 3·10⁻⁵` (and halves the cost of a step
//!   at φ = 0.836 compared with `ε = 0` and `‖F‖₂ < 10⁻¹²`).
//! - The energy, force norms, contacts and largest overlap after the step are
//!   those of an independent evaluation ([`crate::potential::evaluate_into`]) of
//!   the final, wrapped configuration, not the minimiser's own numbers.
//! - The minimiser runs on *unwrapped* flat coordinates starting from the wrapped
//!   affine positions `x⁰`; its displacement `x − x⁰` is therefore the exact
//!   displacement during minimisation. Since the affine move is `γ₀ y_i,before x̂`,
//!   `Δ_i = (r_i,after − r_i,before)/γ₀ − y_i,before x̂ = (x_i − x⁰_i)/γ₀` exactly.
//!   The positions are wrapped into the box afterwards.
//! - Per-step record ([`StepRecord`]): energies after the affine move and after the
//!   minimisation, iterations, force evaluations, curvature requests, the stop
//!   reason, final force norms, the largest overlap and the contacts after the affine
//!   move and after the minimisation, the per-step `Δ` statistics, and the LF sum
//!   over the run's pair set `S` ([`LfPairs`]) and over its contacts (the pairs of
//!   `S` overlapping after the affine move, `r_ij < σ_ij`: the pairs MD LF damps),
//!   both from one pass over `S` ([`lf_sums`]).
//! - A step whose minimisation did not converge is recorded with its [`Stop`] and
//!   counted ([`observe::QsSummary::unconverged_steps`]); it is never dropped.
//!   Only a diverged minimisation (non-finite energy) is an error.

pub mod observe;

use crate::error::{Error, Result};
use crate::geometry::Vec2;
use crate::minimize::{Cg, DiskObjective, Fire, ForceNorm, Objective, Outcome, Stop};
use crate::neighbors::{CellList, Method, NeighborList};
use crate::potential::{
    evaluate_into, for_each_image_pair, unit_separation, Evaluation, Harmonic, Pairs,
};
use crate::system::System;
use serde::{Deserialize, Serialize};

/// Default strain step of the paper, `γ₀ = 5·10⁻⁵`.
pub const DEFAULT_GAMMA0: f64 = 5e-5;

/// Default surrogate margin ε (relative radius inflation during minimisation).
pub const DEFAULT_MARGIN: f64 = 1e-9;

/// The minimiser of a QS step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Minimizer {
    /// Polak–Ribière CG with the Newton–secant line search.
    Cg(Cg),
    /// FIRE 2.0.
    Fire(Fire),
}

impl Minimizer {
    /// CG with the QS defaults ([`Cg::default`]: `E = 0` or `‖F‖₂ < 10⁻¹²`).
    pub fn cg() -> Self {
        Minimizer::Cg(Cg::default())
    }

    /// FIRE 2.0 with the same criterion as [`Minimizer::cg`] (`E = 0` or
    /// `‖F‖₂ < 10⁻¹²`, 10⁶ evaluations at most) and the stable initial step
    /// [`crate::minimize::STABLE_DT0`] (15× fewer evaluations than `Δt₀ = 0.1`
    /// at φ = 0.836, N = 1024).
    pub fn fire() -> Self {
        Minimizer::Fire(Fire {
            dt0: crate::minimize::STABLE_DT0,
            ftol: 1e-12,
            force_norm: ForceNorm::Two,
            max_evaluations: 1_000_000,
            max_iterations: 1_000_000,
        })
    }

    /// `"cg"` or `"fire"`.
    pub fn name(&self) -> &'static str {
        match self {
            Minimizer::Cg(_) => "cg",
            Minimizer::Fire(_) => "fire",
        }
    }

    /// Minimises `obj` from `x`.
    pub fn minimize<O: Objective>(&self, obj: &mut O, x: &mut [f64]) -> Result<Outcome> {
        match self {
            Minimizer::Cg(cg) => cg.minimize_objective(obj, x),
            Minimizer::Fire(fire) => fire.minimize_objective(obj, x),
        }
    }
}

/// Which pairs enter the LF prediction `η_QS,LF` (DESIGN §2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum LfPairs {
    /// Pairs overlapping after the affine move, `r_ij < σ_ij` (the default).
    Overlap,
    /// Pairs with `r_ij < σ_ij + h` after the affine move (`h ≥ 0`; `Gap(0)` is
    /// [`LfPairs::Overlap`]).
    Gap(f64),
}

impl LfPairs {
    /// The gap `h` (0 for [`LfPairs::Overlap`]).
    pub fn gap(&self) -> f64 {
        match *self {
            LfPairs::Overlap => 0.0,
            LfPairs::Gap(h) => h,
        }
    }

    /// Refuses a gap that is not finite and ≥ 0 (the box's bound is
    /// [`check_lf_gap`]).
    pub fn validate(&self) -> Result<()> {
        let h = self.gap();
        if !(h.is_finite() && h >= 0.0) {
            return Err(Error::param("LF gap", h, "must be finite and ≥ 0"));
        }
        Ok(())
    }
}

/// Parameters of a QS run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QsParams {
    /// Strain step γ₀.
    pub gamma0: f64,
    /// Minimiser and its stop criteria.
    pub minimizer: Minimizer,
    /// Skin of the minimiser's frozen pair list (rebuilt when a particle has moved
    /// by half of it; QS displacements per step are `≲ 10⁻²`).
    pub skin: f64,
    /// Pair set of the LF prediction.
    pub lf_pairs: LfPairs,
    /// Relative radius margin ε of the minimiser's surrogate energy: the
    /// minimisation stops as soon as the *true* energy is exactly zero, and
    /// continues on the true energy if that does not happen
    /// ([`crate::minimize`], criterion 2). 0 minimises the true energy throughout.
    pub margin: f64,
}

impl Default for QsParams {
    fn default() -> Self {
        Self {
            gamma0: DEFAULT_GAMMA0,
            minimizer: Minimizer::cg(),
            skin: 0.05,
            lf_pairs: LfPairs::Overlap,
            margin: DEFAULT_MARGIN,
        }
    }
}

/// Smallest `|γ₀|` ([`QsParams::validate`], [`check_gamma0`]).
pub const MIN_GAMMA0: f64 = 1e-12;

/// The rule of a QS strain step, shared by `jamflow qs` ([`QsParams::validate`])
/// and the QS export ([`crate::export::QsExport::validate`]): finite with
/// `|γ₀| ≥` [`MIN_GAMMA0`] and `|γ₀| <` [`crate::dynamics::MAX_STEP_STRAIN`].
pub fn check_gamma0(gamma0: f64) -> Result<()> {
    if !(gamma0.is_finite() && gamma0.abs() >= MIN_GAMMA0) {
        return Err(Error::param(
            "gamma0",
            gamma0,
            format!(
                "must be finite with |γ₀| ≥ {MIN_GAMMA0:e}: a smaller affine step is \
                 within ≈ 10⁴ rounding units of the positions, and Δ = δ/γ₀ would be \
                 rounding noise (or overflow)"
            ),
        ));
    }
    if !(gamma0.abs() < crate::dynamics::MAX_STEP_STRAIN) {
        return Err(Error::param(
            "gamma0",
            gamma0,
            format!(
                "the strain step must be smaller than {} in magnitude: one step would \
                 shear the box by half its side or more",
                crate::dynamics::MAX_STEP_STRAIN
            ),
        ));
    }
    Ok(())
}

impl QsParams {
    /// Validates the parameters (the strain step by [`check_gamma0`]).
    pub fn validate(&self) -> Result<()> {
        check_gamma0(self.gamma0)?;
        if !(self.skin.is_finite() && self.skin > 0.0) {
            return Err(Error::param("skin", self.skin, "must be finite and > 0"));
        }
        if !(self.margin.is_finite() && (0.0..1e-3).contains(&self.margin)) {
            return Err(Error::param("margin", self.margin, "must lie in [0, 1e-3)"));
        }
        self.lf_pairs.validate()?;
        match &self.minimizer {
            Minimizer::Cg(c) => c.validate(),
            Minimizer::Fire(f) => f.validate(),
        }
    }
}

/// What one QS step did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Step number (1-based).
    pub step: u64,
    /// Accumulated strain after the step.
    pub strain: f64,
    /// Energy after the affine move.
    pub energy_affine: f64,
    /// Energy after the minimisation (independent evaluation, module doc).
    pub energy: f64,
    /// Minimiser iterations.
    pub iterations: u64,
    /// Force (energy + force) evaluations of the minimiser.
    pub evaluations: u64,
    /// Curvature requests of the CG line search.
    pub curvatures: u64,
    /// Why the minimisation stopped.
    pub stop: Stop,
    /// Final `‖F‖₂`.
    pub force_norm: f64,
    /// Final `max_i |F_i|`.
    pub max_force: f64,
    /// Largest overlap `1 − r/σ` after the affine move.
    pub max_overlap_affine: f64,
    /// Largest overlap after the minimisation.
    pub max_overlap: f64,
    /// Overlapping pairs after the affine move.
    pub contacts_affine: u64,
    /// Overlapping pairs after the minimisation.
    pub contacts: u64,
    /// `(1/N) Σ_i Δ_{i,y}²`.
    pub delta_y2: f64,
    /// `(1/N) Σ_i |Δ_i|²`.
    pub delta2: f64,
    /// `max_i |Δ_i|`.
    pub delta_max: f64,
    /// Pairs in the LF set `S`.
    pub lf_pairs: u64,
    /// `Σ_{pairs in S} (r̂_ij·(Δ_i − Δ_j + y_ij x̂))²`.
    pub lf_sum: f64,
    /// Pairs of `S` overlapping after the affine move (`r_ij < σ_ij`).
    pub lf_contact_pairs: u64,
    /// The same sum over those pairs only.
    pub lf_contact_sum: f64,
}

/// A pair of the LF set: indices and the affine-configuration separation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LfPair {
    pub i: u32,
    pub j: u32,
    /// `r_i − r_j` (minimum image) after the affine move.
    pub d: Vec2,
    /// Whether the pair overlaps after the affine move (`|d| < σ_ij = r_i + r_j`).
    pub contact: bool,
}

impl StepRecord {
    /// Assembles a step's record from the state after the affine move
    /// (`(energy, contacts, max overlap)`), the evaluation after the minimisation,
    /// the non-affine velocities `delta`, the LF pair set and the minimiser's
    /// outcome (the one place that defines the per-step statistics; `jamflow
    /// analyze` builds its records from LAMMPS dumps through it).
    pub fn new(
        step: u64,
        strain: f64,
        affine: (f64, u64, f64),
        after: &Evaluation,
        delta: &[Vec2],
        lf: &[LfPair],
        out: &Outcome,
    ) -> Self {
        let (mut f2, mut fmax2) = (0.0, 0.0f64);
        for f in &after.forces {
            let a = f.norm_squared();
            f2 += a;
            fmax2 = fmax2.max(a);
        }
        let n = delta.len().max(1) as f64;
        let (mut sy2, mut s2, mut dmax) = (0.0, 0.0, 0.0f64);
        for d in delta {
            sy2 += d.y * d.y;
            let d2 = d.norm_squared();
            s2 += d2;
            dmax = dmax.max(d2);
        }
        let (energy_affine, contacts_affine, max_overlap_affine) = affine;
        let lf_all = lf_sums(lf, delta);
        StepRecord {
            step,
            strain,
            energy_affine,
            energy: after.energy,
            iterations: out.iterations,
            evaluations: out.evaluations,
            curvatures: out.curvatures,
            stop: out.stop,
            force_norm: f2.sqrt(),
            max_force: fmax2.sqrt(),
            max_overlap_affine,
            max_overlap: after.max_overlap,
            contacts_affine,
            contacts: after.contacts as u64,
            delta_y2: sy2 / n,
            delta2: s2 / n,
            delta_max: dmax.sqrt(),
            lf_pairs: lf.len() as u64,
            lf_sum: lf_all.all,
            lf_contact_pairs: lf_all.contact_pairs,
            lf_contact_sum: lf_all.contacts,
        }
    }
}

/// A step's record and its non-affine displacements.
#[derive(Clone, Debug, PartialEq)]
pub struct StepResult {
    pub record: StepRecord,
    /// `Δ_i` per particle.
    pub delta: Vec<Vec2>,
    /// The LF pair set of the step.
    pub lf: Vec<LfPair>,
}

/// Refuses an LF gap `h > 0` that the box of `sys` cannot hold: the pairs with
/// surface gap below `h` are found through a cell list of reach `2 r_max + h`,
/// which needs 3×3 cells ([`CellList::grid`], the rule `jamflow md --lf-gap`
/// follows with its skin added). Without the bound a gap of the box's size or
/// more would make the pair set every image of every pair (a gap of 10³ in an
/// N = 64 box: 7·10⁷ pairs, gigabytes; 10³⁰⁰: an overflowing image count).
/// `h = 0` ([`LfPairs::Overlap`]) is always accepted (tiny boxes then use the
/// all-images pass, as the pair sum does).
pub fn check_lf_gap(sys: &System, sel: LfPairs) -> Result<()> {
    sel.validate()?;
    let h = sel.gap();
    if h == 0.0 {
        return Ok(());
    }
    let (side, d_max) = (sys.cell.side(), 2.0 * sys.max_radius());
    CellList::grid(side, d_max + h).map(|_| ()).map_err(|_| {
        // The largest reach with 3×3 cells: a third of the narrower width.
        let h_max = side / 1.25f64.sqrt() / 3.0 - d_max;
        Error::param(
            "LF gap",
            h,
            format!(
                "the box (side L = {side}, largest diameter {d_max}) holds LF gaps below \
                 {h_max:.4} only (a cell list of reach 2 r_max + gap needs 3×3 cells)"
            ),
        )
    })
}

/// The LF pair set `S` at the current configuration (module doc of [`LfPairs`]),
/// each pair flagged as a contact when `|d| < σ_ij` (one neighbour pass gives
/// both `S` and its contacts). Refuses a gap the box cannot hold
/// ([`check_lf_gap`]).
pub fn lf_pair_set(sys: &System, sel: LfPairs) -> Result<Vec<LfPair>> {
    check_lf_gap(sys, sel)?;
    let h = sel.gap();
    let mut out = Vec::new();
    let list = NeighborList::new(sys, Method::Auto { skin: h })?;
    match list.pairs() {
        Pairs::MinImage(pairs) => {
            let cell = sys.cell;
            for &[i, j] in pairs {
                let (iu, ju) = (i as usize, j as usize);
                let d = cell.minimum_image(sys.pos[iu] - sys.pos[ju]);
                let sigma = sys.radius[iu] + sys.radius[ju];
                let (d2, cut) = (d.norm_squared(), sigma + h);
                if d2 < cut * cut {
                    out.push(LfPair {
                        i,
                        j,
                        d,
                        contact: d2 < sigma * sigma,
                    });
                }
            }
        }
        Pairs::AllImages => for_each_image_pair(sys, h, |i, j, d| {
            let sigma = sys.radius[i] + sys.radius[j];
            let (d2, cut) = (d.norm_squared(), sigma + h);
            if i != j && d2 < cut * cut {
                out.push(LfPair {
                    i: i as u32,
                    j: j as u32,
                    d,
                    contact: d2 < sigma * sigma,
                });
            }
        }),
    }
    Ok(out)
}

/// The LF sums of one step ([`lf_sums`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LfSums {
    /// Over every pair of `S`.
    pub all: f64,
    /// Over the pairs of `S` flagged [`LfPair::contact`].
    pub contacts: f64,
    /// How many pairs of `S` are flagged [`LfPair::contact`].
    pub contact_pairs: u64,
}

/// `Σ_{pairs} (r̂_ij·(Δ_i − Δ_j + y_ij x̂))²` over all `pairs` and over their
/// contacts, in one pass; `r̂` by [`unit_separation`] (`+x̂` at `r = 0`).
pub fn lf_sums(pairs: &[LfPair], delta: &[Vec2]) -> LfSums {
    let mut s = LfSums::default();
    for p in pairs {
        let rhat = unit_separation(p.d, p.d.norm());
        let w = delta[p.i as usize] - delta[p.j as usize] + Vec2::new(p.d.y, 0.0);
        let c = rhat.dot(&w);
        s.all += c * c;
        if p.contact {
            s.contacts += c * c;
            s.contact_pairs += 1;
        }
    }
    s
}

/// One QS step on `sys` (module doc); `index` is the step number to record.
pub fn step(sys: &mut System, params: &QsParams, index: u64) -> Result<StepResult> {
    let pot = Harmonic::default();
    let gamma0 = params.gamma0;
    sys.check_affine_strain("gamma0", gamma0)?;
    sys.shear_affinely(gamma0);
    let mut list = NeighborList::new(sys, Method::Auto { skin: params.skin })?;
    let mut ev = Evaluation::default();
    evaluate_into(sys, list.pairs(), pot, false, &mut ev);
    let (energy_affine, contacts_affine, max_overlap_affine) =
        (ev.energy, ev.contacts as u64, ev.max_overlap);
    let lf = lf_pair_set(sys, params.lf_pairs)?;

    let x0 = DiskObjective::flatten(sys);
    let mut x = x0.clone();
    let out = DiskObjective::run_fast(sys, pot, params.skin, params.margin, |obj| {
        params.minimizer.minimize(obj, &mut x)
    })?;
    if out.stop == Stop::Diverged {
        return Err(Error::Blowup(format!(
            "QS step {index}: the minimisation diverged (E = {:e})",
            out.energy
        )));
    }
    let inv = 1.0 / gamma0;
    let delta: Vec<Vec2> = x
        .chunks_exact(2)
        .zip(x0.chunks_exact(2))
        .map(|(a, b)| Vec2::new((a[0] - b[0]) * inv, (a[1] - b[1]) * inv))
        .collect();
    DiskObjective::unflatten(&x, sys);
    for r in &mut sys.pos {
        sys.cell.wrap_position(r);
    }
    list.rebuild(sys)?;
    evaluate_into(sys, list.pairs(), pot, false, &mut ev);
    let record = StepRecord::new(
        index,
        sys.cell.strain(),
        (energy_affine, contacts_affine, max_overlap_affine),
        &ev,
        &delta,
        &lf,
        &out,
    );
    Ok(StepResult { record, delta, lf })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delta_is_zero_for_a_dilute_system_and_lf_counts_the_affine_term() {
        // Two far-apart disks: no overlap, no motion, Δ = 0.
        let cell = crate::ShearBox::new(20.0, 0.0).unwrap();
        let mut sys = System::new(
            cell,
            vec![Vec2::new(2.0, 3.0), Vec2::new(10.0, 12.0)],
            vec![Vec2::zeros(); 2],
            vec![0.5, 0.7],
            vec![1, 2],
        )
        .unwrap();
        let p = QsParams::default();
        let r = step(&mut sys, &p, 1).unwrap();
        assert_eq!(r.record.stop, Stop::ZeroEnergy);
        assert!(r.delta.iter().all(|d| *d == Vec2::zeros()));
        assert_eq!(r.record.lf_pairs, 0);
        // The affine term alone: a pair at d = (0, 1) contributes (r̂·(y x̂))² = 0,
        // at d = (1, 1)/√2·1 it contributes (d_x d_y / r)². Only contacts enter
        // the contact sum.
        let mut pairs = [
            LfPair {
                i: 0,
                j: 1,
                d: Vec2::new(0.6, 0.8),
                contact: true,
            },
            LfPair {
                i: 1,
                j: 0,
                d: Vec2::new(0.8, 0.6),
                contact: false,
            },
        ];
        let s = lf_sums(&pairs, &[Vec2::zeros(), Vec2::zeros()]);
        assert!((s.contacts - (0.6f64 * 0.8).powi(2)).abs() < 1e-15);
        assert!((s.all - 2.0 * (0.6f64 * 0.8).powi(2)).abs() < 1e-15);
        assert_eq!(s.contact_pairs, 1);
        pairs[0].contact = false;
        assert_eq!(lf_sums(&pairs, &[Vec2::zeros(); 2]).contacts, 0.0);
    }

    #[test]
    fn the_gap_set_holds_the_overlap_set_as_its_contacts() {
        // Three disks in a row: 0–1 overlapping, 1–2 separated by a gap of 0.05,
        // 0–2 far apart.
        let cell = crate::ShearBox::new(20.0, 0.0).unwrap();
        let sys = System::new(
            cell,
            vec![
                Vec2::new(5.0, 5.0),
                Vec2::new(5.9, 5.0),
                Vec2::new(6.95, 5.0),
            ],
            vec![Vec2::zeros(); 3],
            vec![0.5, 0.5, 0.5],
            vec![1, 1, 1],
        )
        .unwrap();
        let key = |v: &[LfPair]| {
            let mut k: Vec<(u32, u32, bool)> = v
                .iter()
                .map(|p| (p.i.min(p.j), p.i.max(p.j), p.contact))
                .collect();
            k.sort_unstable();
            k
        };
        let overlap = lf_pair_set(&sys, LfPairs::Overlap).unwrap();
        let gap = lf_pair_set(&sys, LfPairs::Gap(0.1)).unwrap();
        assert_eq!(key(&overlap), vec![(0, 1, true)]);
        assert_eq!(key(&gap), vec![(0, 1, true), (1, 2, false)]);
    }

    #[test]
    fn a_gap_the_box_cannot_hold_is_refused_with_its_bound() {
        // L = 20, diameters 1: reach 1 + h needs 3 cells of 20/√1.25/3 = 5.963.
        let cell = crate::ShearBox::new(20.0, 0.0).unwrap();
        let sys = System::new(
            cell,
            vec![Vec2::new(5.0, 5.0), Vec2::new(5.9, 5.0)],
            vec![Vec2::zeros(); 2],
            vec![0.5, 0.5],
            vec![1, 1],
        )
        .unwrap();
        assert!(check_lf_gap(&sys, LfPairs::Gap(4.9)).is_ok());
        for h in [5.0, 1e3, 1e300] {
            let e = lf_pair_set(&sys, LfPairs::Gap(h)).unwrap_err().to_string();
            assert!(e.contains("holds LF gaps below 4.9628"), "{h}: {e}");
        }
        for h in [f64::NAN, f64::INFINITY, -1.0] {
            assert!(check_lf_gap(&sys, LfPairs::Gap(h)).is_err(), "{h}");
        }
        // Contacts only: any box, the all-images pass where cells do not fit.
        let tiny = System::new(
            crate::ShearBox::new(1.5, 0.0).unwrap(),
            vec![Vec2::new(0.2, 0.2), Vec2::new(1.0, 0.2)],
            vec![Vec2::zeros(); 2],
            vec![0.5, 0.5],
            vec![1, 1],
        )
        .unwrap();
        assert!(!lf_pair_set(&tiny, LfPairs::Overlap).unwrap().is_empty());
        assert!(lf_pair_set(&tiny, LfPairs::Gap(0.1)).is_err());
    }

    #[test]
    fn rejects_bad_parameters() {
        for gamma0 in [0.0, 0.5, -0.5, 1e300] {
            let p = QsParams {
                gamma0,
                ..QsParams::default()
            };
            assert!(p.validate().is_err(), "γ₀ = {gamma0}");
        }
        assert!(check_gamma0(-0.499).is_ok());
        let p = QsParams {
            lf_pairs: LfPairs::Gap(-0.1),
            ..QsParams::default()
        };
        assert!(p.validate().is_err());
    }
}
