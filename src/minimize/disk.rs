//! The harmonic-disk energy as an [`Objective`] on the flat coordinates
//! `x = (x_1, y_1, x_2, y_2, …)`, in two interchangeable implementations.
//!
//! Contract:
//! - Both evaluate `E = Σ ε(1 − r_ij/σ_ij)²` and `F = −∇E` exactly (DESIGN §1) at the
//!   positions *as given*: `x` is never wrapped (the minimum image, the cell binning
//!   in fractional coordinates and the Verlet displacement check are exact for
//!   unwrapped positions). The box does not change during a minimisation.
//! - [`DiskObjective::reference`]: copies `x` into the system, keeps the
//!   [`NeighborList`] valid and calls [`crate::potential::evaluate_into`]. This is
//!   what the particle-wise [`super::Fire::minimize`] uses (bit-identical to
//!   jamflow's original FIRE).
//! - [`DiskObjective::new`] (the fast path, used by CG and the QS protocol): at
//!   construction, and again whenever a particle has moved by half the skin since,
//!   it takes the pairs `(i, j)` within `σ_ij + skin` from a fresh
//!   [`CellList`] and freezes the lattice
//!   image of each, `s_ij = (r_i − r_j) − d_ij` with `d_ij` the minimum image of
//!   [`crate::ShearBox::separation`]; then `d_ij = x_i − x_j − s_ij` needs no
//!   rounding. Exact for the same reason as the Verlet list (no pair outside
//!   `σ + skin` can enter `σ` before a rebuild). Boxes too small for a cell list
//!   (brute force over all images) use the reference path.
//!   The pass over the frozen pairs is `minimize/frozen.rs` (4-wide AVX2 when the
//!   CPU has it, bit-identical to its scalar form). The two paths agree to
//!   rounding (tested).
//! - [`Objective::curvature`] is the exact second directional derivative at the
//!   last evaluated point, over the pairs that overlap there:
//!   `hᵀ∇²E h = Σ_contacts [a (r̂·u)² + b |u|²]`, `u = h_i − h_j`,
//!   `a = E''(r) − E'(r)/r`, `b = E'(r)/r`, `E'(r) = −(2ε/σ)(1 − r/σ)`,
//!   `E''(r) = 2ε/σ²` (at `r = 0`: `a = 0`, `b = 2ε/σ²`, the limit along `u`).
//!   It ignores pairs that would come into contact along `h`; the line search
//!   checks with real evaluations.
//! - A NaN position makes the energy NaN on the fast path (the minimiser stops on
//!   [`super::Stop::Diverged`]).
//! - A neighbour-list failure (impossible while the box is fixed) makes the energy
//!   NaN (the minimiser stops on [`super::Stop::Diverged`]) and is returned by
//!   [`DiskObjective::finish`].

use super::frozen::{curvature, pair_loop, Contact, Frame, PairEnergy};
use super::{max_pair_distance, Objective};
use crate::dynamics::verlet::interleave;
use crate::error::{Error, Result};
use crate::geometry::Vec2;
use crate::neighbors::{CellList, Method, NeighborList};
use crate::potential::{evaluate_into, Evaluation, Harmonic};
use crate::system::System;

/// Pairs with frozen images (the fast path).
#[derive(Default)]
struct Frozen {
    skin: f64,
    /// Relative radius inflation ε of the surrogate (0: the true energy).
    margin: f64,
    ij: Vec<[u32; 2]>,
    /// `(s_x, s_y, σ', 1/σ', σ, 1/σ)` per pair, `σ' = (1 + ε)σ`.
    geo: Vec<[f64; 6]>,
    /// True energy `Σ (1 − r/σ)²` at the last evaluation.
    true_energy: f64,
    /// Positions at the last freeze.
    x_ref: Vec<f64>,
    /// `max_k |x_ref,k| + skin/2`: bounds every coordinate until the next freeze
    /// ([`Objective::energy_resolution`]).
    x_max: f64,
    /// The pairs in (surrogate) contact at the last evaluation, with
    /// `(a, b, r̂_x, r̂_y)` ([`Objective::curvature`]).
    contacts: Vec<Contact>,
    rebuilds: u64,
    /// Whether the pairs were frozen for the current margin (the first
    /// evaluation freezes them, at its own positions).
    valid: bool,
}

/// The reference path's neighbour list: the caller's, or one of our own.
enum ListSlot<'a> {
    None,
    Borrowed(&'a mut NeighborList),
    Owned(NeighborList),
}

impl ListSlot<'_> {
    fn get(&mut self) -> Option<&mut NeighborList> {
        match self {
            ListSlot::None => None,
            ListSlot::Borrowed(l) => Some(l),
            ListSlot::Owned(l) => Some(l),
        }
    }
}

/// The disk energy of a system (module doc).
pub struct DiskObjective<'a> {
    sys: &'a mut System,
    list: ListSlot<'a>,
    pot: Harmonic,
    ev: Evaluation,
    fast: Option<Frozen>,
    /// Reference path with a margin: the true radii (the system's are inflated
    /// while the surrogate is active, and restored by `drop_surrogate` or `Drop`).
    true_radius: Option<Vec<f64>>,
    /// Reference path with a margin: true energy at the last evaluation.
    ref_true_energy: f64,
    error: Option<Error>,
}

impl Drop for DiskObjective<'_> {
    fn drop(&mut self) {
        if let Some(r) = self.true_radius.take() {
            self.sys.radius = r;
        }
    }
}

impl<'a> DiskObjective<'a> {
    /// The fast path with Verlet skin `skin` (module doc), starting at `sys.pos`.
    /// In a box too small for a cell list it falls back to the reference path with
    /// an all-images list of its own.
    pub fn new(sys: &'a mut System, pot: Harmonic, skin: f64) -> Result<Self> {
        if !(skin.is_finite() && skin > 0.0) {
            return Err(Error::param("skin", skin, "must be finite and positive"));
        }
        let reach = 2.0 * sys.max_radius() + skin;
        if CellList::grid(sys.cell.side(), reach).is_err() {
            let list = NeighborList::new(sys, Method::Brute)?;
            return Ok(Self::with_list(sys, ListSlot::Owned(list), pot));
        }
        let mut o = Self::with_list(sys, ListSlot::None, pot);
        o.fast = Some(Frozen {
            skin,
            ..Frozen::default()
        });
        Ok(o)
    }

    /// The reference path (module doc) through the caller's neighbour list, which
    /// must be valid for `sys`.
    pub fn reference(sys: &'a mut System, list: &'a mut NeighborList, pot: Harmonic) -> Self {
        Self::with_list(sys, ListSlot::Borrowed(list), pot)
    }

    fn with_list(sys: &'a mut System, list: ListSlot<'a>, pot: Harmonic) -> Self {
        Self {
            sys,
            list,
            pot,
            ev: Evaluation::default(),
            fast: None,
            true_radius: None,
            ref_true_energy: 0.0,
            error: None,
        }
    }

    /// Runs `run` on the fast path of `sys` ([`DiskObjective::new`] with `skin`,
    /// then [`DiskObjective::with_margin`] with `margin`) and ends it with
    /// [`DiskObjective::finish`]: an error of `run` first, then a neighbour-list
    /// error.
    pub fn run_fast<T>(
        sys: &mut System,
        pot: Harmonic,
        skin: f64,
        margin: f64,
        run: impl FnOnce(&mut DiskObjective<'_>) -> Result<T>,
    ) -> Result<T> {
        let mut obj = DiskObjective::new(sys, pot, skin)?.with_margin(margin)?;
        let out = run(&mut obj)?;
        obj.finish()?;
        Ok(out)
    }

    /// The positions of `sys` as a flat vector.
    pub fn flatten(sys: &System) -> Vec<f64> {
        sys.pos.iter().flat_map(|r| [r.x, r.y]).collect()
    }

    /// Copies a flat vector into the positions of `sys` (no wrapping).
    pub fn unflatten(x: &[f64], sys: &mut System) {
        for (r, c) in sys.pos.iter_mut().zip(x.chunks_exact(2)) {
            *r = Vec2::new(c[0], c[1]);
        }
    }

    /// Whether the fast path is in use.
    pub fn is_fast(&self) -> bool {
        self.fast.is_some()
    }

    /// Rebuilds of the frozen pair list after the first one.
    pub fn rebuilds(&self) -> u64 {
        self.fast.as_ref().map_or(0, |f| f.rebuilds)
    }

    /// Ends the minimisation (restoring the true radii if a reference-path surrogate
    /// was active): the neighbour-list error, if one occurred. The
    /// system holds the last evaluated positions (unwrapped) on the reference path
    /// and the positions of the last freeze on the fast path: callers copy the
    /// minimiser's `x` back themselves.
    pub fn finish(mut self) -> Result<()> {
        match self.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Freezes the Verlet pairs and their images at `x`. Order: the pairs in
    /// (surrogate) contact at `x` first, then the others, each group interleaved
    /// pair by pair from distant parts of the cell order
    /// ([`crate::dynamics::verlet::interleave`]): the branch on contact is then
    /// predictable and consecutive force updates rarely touch the same particle.
    fn freeze(&mut self, fr: &mut Frozen, x: &[f64]) -> Result<()> {
        Self::unflatten(x, self.sys);
        // Candidates within σ' + skin = σ + (skin + ε σ) ≤ σ + (skin + 2 ε r_max).
        let extra = fr.skin + fr.margin * 2.0 * self.sys.max_radius();
        let reach = 2.0 * self.sys.max_radius() + extra;
        let cells = CellList::build(self.sys, reach)?;
        let mut cand = Vec::new();
        cells.pairs_into(self.sys, extra, &mut cand);
        let mut rows = Vec::with_capacity(cand.len());
        let (mut near, mut far) = (Vec::new(), Vec::new());
        for (p, &[i, j]) in cand.iter().enumerate() {
            let (iu, ju) = (i as usize, j as usize);
            let (ri, rj) = (self.sys.pos[iu], self.sys.pos[ju]);
            let (d, _) = self.sys.cell.separation(ri, rj);
            let s = (ri - rj) - d;
            let sigma = self.sys.radius[iu] + self.sys.radius[ju];
            let sp = sigma * (1.0 + fr.margin);
            rows.push([s.x, s.y, sp, 1.0 / sp, sigma, 1.0 / sigma]);
            if d.norm_squared() < sp * sp {
                &mut near
            } else {
                &mut far
            }
            .push(p as u32);
        }
        let mut order = Vec::with_capacity(cand.len());
        interleave(&near, 1, &mut order, &mut Vec::new());
        interleave(&far, 1, &mut order, &mut Vec::new());
        fr.ij.clear();
        fr.geo.clear();
        for &p in &order {
            fr.ij.push(cand[p as usize]);
            fr.geo.push(rows[p as usize]);
        }
        fr.x_ref.clear();
        fr.x_ref.extend_from_slice(x);
        fr.x_max = super::max_abs(x) + 0.5 * fr.skin;
        Ok(())
    }

    fn evaluate_fast(&mut self, mut fr: Frozen, x: &[f64], force: &mut [f64]) -> (Frozen, f64) {
        // Validity of the frozen list: 2·max_i |x_i − x_i,ref| < skin. A NaN
        // position (the distance is then NaN, or it is seen at a freeze) makes
        // the energy and forces NaN.
        let dist = if fr.valid {
            max_pair_distance(x, &fr.x_ref)
        } else {
            f64::INFINITY
        };
        if !(2.0 * dist < fr.skin) {
            if dist.is_nan() || x.iter().any(|v| v.is_nan()) {
                force.fill(f64::NAN);
                return (fr, f64::NAN);
            }
            if let Err(e) = self.freeze(&mut fr, x) {
                self.error.get_or_insert(e);
                force.fill(f64::NAN);
                return (fr, f64::NAN);
            }
            if fr.valid {
                fr.rebuilds += 1;
            }
            fr.valid = true;
        }
        let surrogate = fr.margin > 0.0;
        let frame = Frame {
            ij: &fr.ij,
            geo: &fr.geo,
            x,
            eps: self.pot.epsilon,
            surrogate,
        };
        let PairEnergy {
            energy,
            true_energy,
        } = pair_loop(&frame, force, &mut fr.contacts);
        fr.true_energy = if surrogate { true_energy } else { energy };
        (fr, energy)
    }

    /// The surrogate with radii inflated by the relative margin `ε ≥ 0` (module doc
    /// of [`crate::minimize`], criterion 2). On the reference path the system's radii
    /// are inflated while the surrogate is active and restored afterwards.
    pub fn with_margin(mut self, margin: f64) -> Result<Self> {
        if !(margin.is_finite() && (0.0..1e-3).contains(&margin)) {
            return Err(Error::param("margin", margin, "must lie in [0, 1e-3)"));
        }
        if margin == 0.0 {
            return Ok(self);
        }
        if let Some(fr) = self.fast.as_mut() {
            // Frozen again (with the inflated radii) at the next evaluation.
            fr.margin = margin;
            fr.valid = false;
        } else if self.true_radius.is_none() {
            let r = self.sys.radius.clone();
            for x in &mut self.sys.radius {
                *x *= 1.0 + margin;
            }
            self.true_radius = Some(r);
            if let Some(list) = self.list.get() {
                list.rebuild(self.sys)?;
            }
        }
        Ok(self)
    }
}

impl Objective for DiskObjective<'_> {
    fn target_energy(&self, energy: f64) -> f64 {
        match &self.fast {
            Some(fr) if fr.margin > 0.0 => fr.true_energy,
            _ if self.true_radius.is_some() => self.ref_true_energy,
            _ => energy,
        }
    }

    fn drop_surrogate(&mut self) -> bool {
        if let Some(r) = self.true_radius.take() {
            self.sys.radius = r;
            if let Some(list) = self.list.get() {
                if let Err(e) = list.rebuild(self.sys) {
                    self.error.get_or_insert(e);
                }
            }
            return true;
        }
        let Some(mut fr) = self.fast.take() else {
            return false;
        };
        let had = fr.margin > 0.0;
        if had {
            fr.margin = 0.0;
            for g in &mut fr.geo {
                g[2] = g[4];
                g[3] = g[5];
            }
        }
        self.fast = Some(fr);
        had
    }

    fn evaluate(&mut self, x: &[f64], force: &mut [f64]) -> f64 {
        if let Some(fr) = self.fast.take() {
            let (fr, e) = self.evaluate_fast(fr, x, force);
            self.fast = Some(fr);
            return e;
        }
        Self::unflatten(x, self.sys);
        let Some(list) = self.list.get() else {
            unreachable!("a DiskObjective has either a frozen list or a neighbour list")
        };
        if let Err(e) = list.update(self.sys) {
            self.error.get_or_insert(e);
            force.fill(f64::NAN);
            return f64::NAN;
        }
        evaluate_into(self.sys, list.pairs(), self.pot, true, &mut self.ev);
        for (c, f) in force.chunks_exact_mut(2).zip(&self.ev.forces) {
            c[0] = f.x;
            c[1] = f.y;
        }
        if let Some(r) = &self.true_radius {
            // True energy over the (inflated) contacts, a superset of the true ones.
            let mut e = 0.0;
            for c in self.ev.contact_list.as_deref().unwrap_or(&[]) {
                let sigma = r[c.i as usize] + r[c.j as usize];
                let r2 = c.d.norm_squared();
                if r2 < sigma * sigma {
                    let t = 1.0 - r2.sqrt() / sigma;
                    e += self.pot.epsilon * t * t;
                }
            }
            self.ref_true_energy = e;
        }
        self.ev.energy
    }

    /// [`super::pair_energy_resolution`] over the contacts of the last evaluation;
    /// coordinates are bounded by the freeze's `x_max` on the fast path and by
    /// `max |r| + 2L` (positions and the minimum-image shift) on the reference path.
    fn energy_resolution(&self, energy: f64) -> f64 {
        let sigma_min = 2.0 * self.sys.min_radius();
        let (n_c, x_max) = match &self.fast {
            Some(fr) => (fr.contacts.len(), fr.x_max),
            None => {
                let r = self.sys.pos.iter().map(|p| p.x.abs().max(p.y.abs()));
                (
                    self.ev.contacts,
                    r.fold(0.0, f64::max) + 2.0 * self.sys.cell.side(),
                )
            }
        };
        super::pair_energy_resolution(energy, self.pot.epsilon, n_c, x_max, sigma_min)
    }

    /// The disk energy is invariant under a uniform translation, so the copy is
    /// `x′ = x + t` for every particle, `t = (0.006, 0.008)·σ_max`: the low bits of
    /// every coordinate change and with them the rounding of every separation.
    /// One pair sum at `x′` over the *current* pairs (frozen, or the neighbour
    /// list's: a translation moves no particle relative to another, so they stay
    /// exact) into scratch storage: nothing of the objective's state changes, so
    /// a run that samples goes on bit for bit as one that does not.
    fn force_noise(&mut self, x: &[f64], force: &[f64], delta: &mut [f64]) -> Option<u64> {
        let s = 2.0 * self.sys.max_radius();
        let t = [0.006 * s, 0.008 * s];
        let shifted: Vec<f64> = x.iter().enumerate().map(|(k, v)| v + t[k % 2]).collect();
        if let Some(fr) = &self.fast {
            let frame = Frame {
                ij: &fr.ij,
                geo: &fr.geo,
                x: &shifted,
                eps: self.pot.epsilon,
                surrogate: fr.margin > 0.0,
            };
            pair_loop(&frame, delta, &mut Vec::new());
        } else {
            let list = self.list.get()?;
            Self::unflatten(&shifted, self.sys);
            let mut ev = Evaluation::default();
            evaluate_into(self.sys, list.pairs(), self.pot, false, &mut ev);
            Self::unflatten(x, self.sys);
            for (c, f) in delta.chunks_exact_mut(2).zip(&ev.forces) {
                c[0] = f.x;
                c[1] = f.y;
            }
        }
        for (d, f) in delta.iter_mut().zip(force) {
            *d -= f;
        }
        Some(super::FLOOR_SAMPLE_EVALUATIONS)
    }

    fn curvature(&mut self, h: &[f64]) -> Option<f64> {
        let eps = self.pot.epsilon;
        let mut k = 0.0;
        if let Some(fr) = &self.fast {
            return Some(curvature(&fr.contacts, h));
        }
        let contacts = self.ev.contact_list.as_ref()?;
        for c in contacts {
            let (i, j) = (c.i as usize, c.j as usize);
            if i == j {
                continue;
            }
            let u = Vec2::new(h[2 * i] - h[2 * j], h[2 * i + 1] - h[2 * j + 1]);
            let sigma = self.sys.radius[i] + self.sys.radius[j];
            let r = c.d.norm();
            let u2 = u.norm_squared();
            let e2 = 2.0 * eps / (sigma * sigma);
            if r > 0.0 {
                let ru = c.d.dot(&u) / r;
                let b = -(2.0 * eps / sigma) * (1.0 - r / sigma) / r;
                k += (e2 - b) * ru * ru + b * u2;
            } else {
                k += e2 * u2;
            }
        }
        Some(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> System {
        let mut sys = System::bidisperse(256, 0.9, 3).unwrap();
        sys.shear_affinely(0.37);
        sys
    }

    #[test]
    fn a_nan_position_makes_the_fast_energy_nan() {
        let mut sys = sample();
        let mut x = DiskObjective::flatten(&sys);
        let mut obj = DiskObjective::new(&mut sys, Harmonic::default(), 0.3).unwrap();
        assert!(obj.is_fast());
        let mut f = vec![0.0; x.len()];
        assert!(obj.evaluate(&x, &mut f).is_finite());
        x[17] = f64::NAN;
        assert!(obj.evaluate(&x, &mut f).is_nan());
    }

    #[test]
    fn fast_and_reference_paths_agree_and_curvature_matches_fd() {
        let sys0 = sample();
        let x0 = DiskObjective::flatten(&sys0);
        let n = x0.len();
        // A displacement that moves particles across the box edges and forces a
        // rebuild of the frozen list (|move| up to 0.4 > skin/2).
        let h: Vec<f64> = (0..n)
            .map(|k| ((k * 7919) % 13) as f64 / 13.0 - 0.5)
            .collect();
        let (mut s1, mut s2) = (sys0.clone(), sys0.clone());
        let mut l2 = NeighborList::new(&s2, Method::Verlet { skin: 0.3 }).unwrap();
        let mut fast = DiskObjective::new(&mut s1, Harmonic::default(), 0.3).unwrap();
        let mut refr = DiskObjective::reference(&mut s2, &mut l2, Harmonic::default());
        assert!(fast.is_fast());
        for &a in &[0.0, 1e-3, 0.05, 0.8] {
            let x: Vec<f64> = x0.iter().zip(&h).map(|(x, h)| x + a * h).collect();
            let (mut f1, mut f2) = (vec![0.0; n], vec![0.0; n]);
            let e1 = fast.evaluate(&x, &mut f1);
            let e2 = refr.evaluate(&x, &mut f2);
            assert!((e1 - e2).abs() <= 1e-12 * e2.abs(), "α {a}: {e1} vs {e2}");
            for (p, q) in f1.iter().zip(&f2) {
                assert!((p - q).abs() <= 1e-11, "α {a}: force {p} vs {q}");
            }
            let (k1, k2) = (fast.curvature(&h).unwrap(), refr.curvature(&h).unwrap());
            assert!((k1 - k2).abs() <= 1e-10 * k2.abs(), "α {a}: {k1} vs {k2}");
        }
        assert!(fast.rebuilds() >= 1);
        // Curvature by central differences of the directional derivative at x0.
        let mut f = vec![0.0; n];
        fast.evaluate(&x0, &mut f);
        let k = fast.curvature(&h).unwrap();
        let step = 1e-7;
        let mut slope = |a: f64| {
            let x: Vec<f64> = x0.iter().zip(&h).map(|(x, h)| x + a * h).collect();
            let mut g = vec![0.0; n];
            fast.evaluate(&x, &mut g);
            -g.iter().zip(&h).map(|(g, h)| g * h).sum::<f64>()
        };
        let fd = (slope(step) - slope(-step)) / (2.0 * step);
        assert!((fd - k).abs() < 1e-4 * k.abs().max(1.0), "fd {fd} vs {k}");
    }

    /// A rigid translation leaves `E` unchanged in exact arithmetic; the evaluated
    /// energies of translated copies must stay within twice the rounding bound of
    /// [`Objective::energy_resolution`] on both paths, and the bound must not be
    /// vacuous (it is compared with the observed spread).
    #[test]
    fn energy_resolution_bounds_the_rounding_of_translated_copies() {
        let sys0 = sample();
        let x0 = DiskObjective::flatten(&sys0);
        let n = x0.len();
        let (mut s1, mut s2) = (sys0.clone(), sys0.clone());
        let mut l2 = NeighborList::new(&s2, Method::Verlet { skin: 0.3 }).unwrap();
        let mut fast = DiskObjective::new(&mut s1, Harmonic::default(), 0.3).unwrap();
        let mut refr = DiskObjective::reference(&mut s2, &mut l2, Harmonic::default());
        let mut f = vec![0.0; n];
        for obj in [&mut fast as &mut dyn Objective, &mut refr] {
            let e0 = obj.evaluate(&x0, &mut f);
            let bound = obj.energy_resolution(e0);
            assert!(bound > 0.0 && bound < 1e-12 * e0, "{bound} vs E = {e0}");
            let mut spread = 0.0f64;
            for k in 1..200 {
                let c = (k as f64 * 0.618_033_988_749_895).fract() * 0.1;
                let x: Vec<f64> = x0.iter().map(|v| v + c).collect();
                let e = obj.evaluate(&x, &mut f);
                spread = spread.max((e - e0).abs());
            }
            assert!(spread <= 2.0 * bound, "spread {spread} > 2 × {bound}");
            assert!(spread > 0.0, "the translations changed no rounding");
            println!("E = {e0:e}: spread {spread:e}, bound {bound:e}");
        }
    }

    /// [`Objective::force_noise`] on both paths, with and without the surrogate:
    /// the sample is rounding-sized and not zero (a jammed, sheared packing), and
    /// it leaves the objective untouched: the next evaluation, the curvature and
    /// the target energy are bit for bit those of an objective that never sampled.
    #[test]
    fn force_noise_is_rounding_sized_and_changes_nothing() {
        let sys0 = sample();
        let x0 = DiskObjective::flatten(&sys0);
        let n = x0.len();
        // A later point near the freeze/rebuild threshold (moves up to ≈ 0.14).
        let y: Vec<f64> = x0
            .iter()
            .enumerate()
            .map(|(k, v)| v + 0.28 * (((k * 7919) % 13) as f64 / 13.0 - 0.5))
            .collect();
        let h: Vec<f64> = (0..n).map(|k| ((k * 31) % 7) as f64 - 3.0).collect();
        for (fast, margin) in [(true, 0.0), (true, 1e-9), (false, 0.0), (false, 1e-9)] {
            let run = |sample: bool| {
                let mut s = sys0.clone();
                let mut l = NeighborList::new(&s, Method::Verlet { skin: 0.3 }).unwrap();
                let obj = if fast {
                    DiskObjective::new(&mut s, Harmonic::default(), 0.3).unwrap()
                } else {
                    DiskObjective::reference(&mut s, &mut l, Harmonic::default())
                };
                let mut obj = obj.with_margin(margin).unwrap();
                assert_eq!(obj.is_fast(), fast);
                let mut f = vec![0.0; n];
                obj.evaluate(&x0, &mut f);
                let mut noise = f64::NAN;
                if sample {
                    let mut d = vec![0.0; n];
                    assert_eq!(obj.force_noise(&x0, &f, &mut d), Some(1));
                    noise = d.iter().map(|v| v * v).sum::<f64>().sqrt();
                }
                let k0 = obj.curvature(&h).unwrap();
                let mut g = vec![0.0; n];
                let e = obj.evaluate(&y, &mut g);
                let out = (
                    e.to_bits(),
                    obj.target_energy(e).to_bits(),
                    g.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    k0.to_bits(),
                    obj.curvature(&h).unwrap().to_bits(),
                    obj.rebuilds(),
                );
                (out, noise)
            };
            let ((with, noise), (without, _)) = (run(true), run(false));
            assert!(
                with == without,
                "fast {fast}, margin {margin}: state changed"
            );
            assert!(
                noise > 0.0 && noise < 1e-12,
                "fast {fast}, margin {margin}: ‖δF‖ = {noise:e}"
            );
        }
    }
}
