//! FIRE 2.0 (Guénolé, Nöhring, Vaid, Houllé, Xie, Prakash, Bitzek, Comput. Mater.
//! Sci. 175, 109584 (2020)) with semi-implicit Euler steps and unit masses.
//!
//! Contract:
//! - Parameters (fixed): `N_delay = 5`, `f_inc = 1.1`, `f_dec = 0.5`, `α₀ = 0.1`,
//!   `f_α = 0.99`, `Δt_max = 10 Δt₀`, `Δt_min = 0.02 Δt₀`, initial delay on (no
//!   `Δt` decrease during the first `N_delay` steps); tunable: `Δt₀`
//!   ([`Fire::dt0`], default 0.1). `N_delay` and `α₀` are the original FIRE's
//!   (Bitzek, Koskinen, Gähler, Moseler, Gumbsch, PRL 97, 170201 (2006)), not
//!   FIRE 2.0's Table 1 nor LAMMPS's `min_style fire` defaults (`delaystep 20`,
//!   `alpha0 0.25`): the algorithm is FIRE 2.0, its parameters predate it, and
//!   they stay because every reference configuration (`jamflow init`) was
//!   quenched with them.
//! - The step bound: semi-implicit Euler with unit masses is stable for
//!   `Δt < 2/√λ_max`, `λ_max` the Hessian's largest eigenvalue. For the harmonic
//!   disks the radial pair stiffness is `2ε/σ_ij²` (ε = 1): at most 2 (two
//!   small disks, σ = 1), of which a small disk has at most 6 (sum ≤ 12); a
//!   large disk has at most ≈ 8 small neighbours of stiffness 2/1.2² = 1.39
//!   (sum ≤ 11.1); the tangential terms `−|f|/r` are negative. Gershgorin then
//!   gives `λ_max ≤ 2·12 = 24`, so `Δt_max < 2/√24 = 0.408` is stable for these
//!   packings (overlaps of a few per cent): [`STABLE_DT0`] = 0.04
//!   (`Δt_max` = 0.4).
//!   The default `Δt₀ = 0.1` (`Δt_max` = 1, ASE's default) lets FIRE run past
//!   the bound, which at φ = 0.836 costs it most of its evaluations: a QS step
//!   at N = 1024 (golden/qs, 20 steps of 5·10⁻⁵) took 15 156 evaluations with
//!   `Δt₀` = 0.1 (and 15 149 with 0.2), 4998 with 0.06, 862 with 0.05, 991 with
//!   0.04 and 1256 with 0.03 (CG: 777); at φ = 0.80 553, 235, 229, 241 and 254
//!   (CG: 140). The QS protocol uses [`STABLE_DT0`]; `jamflow init` keeps 0.1.
//! - One iteration: evaluate `F`, check the stop criteria, then with the power
//!   `P = F·v`: if `P > 0` (after `N_delay` consecutive such steps) `Δt ← min(f_inc Δt,
//!   Δt_max)`, `α ← f_α α`; otherwise `Δt ← max(f_dec Δt, Δt_min)`, `α ← α₀`, the
//!   positions move back by `Δt v/2` and `v ← 0`. Then `v ← v + Δt F`,
//!   `v ← (1−α) v + α |v| F/|F|`, `x ← x + Δt v`.
//! - Stop criteria (see [`crate::minimize`]): `E = 0` exactly, `‖F‖ < ftol` in
//!   [`Fire::force_norm`] (default [`ForceNorm::Max`], `ftol = 10⁻¹²`), the rounding
//!   floor ([`Stop::RoundingFloor`]), evaluation and iteration limits. FIRE has no
//!   energy tolerance. One evaluation per iteration (and the floor rule's samples).
//! - [`Fire::minimize`] works on a [`System`] and wraps the positions into the box
//!   after every move (bit-identical to jamflow's original particle-wise FIRE);
//!   [`Fire::minimize_objective`] works on any [`Objective`] and never touches `x`
//!   except through the FIRE moves (the QS protocol uses it on unwrapped
//!   coordinates to read off displacements).

use super::{
    all_finite, dot2, max_pair_norm, Criteria, DiskObjective, FloorWatch, ForceNorm, Objective,
};
use super::{Outcome, Stop};
use crate::error::{Error, Result};
use crate::neighbors::NeighborList;
use crate::potential::Harmonic;
use crate::system::System;

/// FIRE parameters and stop criteria (the fixed ones are the module doc's).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fire {
    /// Initial time step Δt₀.
    pub dt0: f64,
    /// Force tolerance (norm: [`Fire::force_norm`]).
    pub ftol: f64,
    /// Iteration limit.
    pub max_iterations: u64,
    /// Norm of the force tolerance.
    pub force_norm: ForceNorm,
    /// Evaluation limit.
    pub max_evaluations: u64,
}

impl Default for Fire {
    fn default() -> Self {
        Self {
            dt0: 0.1,
            ftol: 1e-12,
            max_iterations: 1_000_000,
            force_norm: ForceNorm::Max,
            max_evaluations: u64::MAX,
        }
    }
}

/// `Δt₀` whose `Δt_max = 10 Δt₀` stays below the stability bound of the
/// harmonic disks (module doc): the QS protocol's FIRE.
pub const STABLE_DT0: f64 = 0.04;

/// Moves between two calls of the progress callback of [`Fire::minimize_reporting`].
pub const PROGRESS_EVERY: u64 = 256;

const N_DELAY: u64 = 5;
const F_INC: f64 = 1.1;
const F_DEC: f64 = 0.5;
const ALPHA0: f64 = 0.1;
const F_ALPHA: f64 = 0.99;

impl Fire {
    /// The stop criteria these parameters stand for.
    pub fn criteria(&self) -> Criteria {
        Criteria {
            zero_energy: true,
            ftol: self.ftol,
            force_norm: self.force_norm,
            etol: 0.0,
            max_iterations: self.max_iterations,
            max_evaluations: self.max_evaluations,
        }
    }

    /// Validates the parameters.
    pub fn validate(&self) -> Result<()> {
        if !(self.dt0.is_finite() && self.dt0 > 0.0) {
            return Err(Error::param("dt0", self.dt0, "must be finite and positive"));
        }
        self.criteria().validate()
    }

    /// Minimises the energy of `sys` in place (positions wrapped after every move,
    /// velocities untouched).
    pub fn minimize(
        &self,
        sys: &mut System,
        list: &mut NeighborList,
        pot: Harmonic,
    ) -> Result<Outcome> {
        self.minimize_reporting(sys, list, pot, &mut |_| {})
    }

    /// [`Fire::minimize`], calling `progress(iterations so far)` every
    /// [`PROGRESS_EVERY`] moves (for a progress display; it sees nothing else, so
    /// the result is the same bit for bit).
    pub fn minimize_reporting(
        &self,
        sys: &mut System,
        list: &mut NeighborList,
        pot: Harmonic,
        progress: &mut dyn FnMut(u64),
    ) -> Result<Outcome> {
        self.validate()?;
        let cell = sys.cell;
        let mut x = DiskObjective::flatten(sys);
        let mut obj = DiskObjective::reference(sys, list, pot);
        let mut moves = 0u64;
        let out = self.run(&mut obj, &mut x, |x| {
            moves += 1;
            if moves.is_multiple_of(PROGRESS_EVERY) {
                progress(moves);
            }
            for c in x.chunks_exact_mut(2) {
                let mut r = crate::Vec2::new(c[0], c[1]);
                cell.wrap_position(&mut r);
                c[0] = r.x;
                c[1] = r.y;
            }
        });
        obj.finish()?;
        DiskObjective::unflatten(&x, sys);
        Ok(out)
    }

    /// Minimises any objective from `x` (updated in place): on its surrogate first,
    /// if it has one, then on the target unless that reached exactly zero.
    pub fn minimize_objective<O: Objective>(&self, obj: &mut O, x: &mut [f64]) -> Result<Outcome> {
        self.validate()?;
        let first = self.run(obj, x, |_| {});
        if matches!(first.stop, Stop::ZeroEnergy | Stop::Diverged) || !obj.drop_surrogate() {
            return Ok(first);
        }
        let mut rest = *self;
        rest.max_iterations = rest.max_iterations.saturating_sub(first.iterations);
        rest.max_evaluations = rest.max_evaluations.saturating_sub(first.evaluations);
        let mut out = rest.run(obj, x, |_| {});
        out.iterations += first.iterations;
        out.evaluations += first.evaluations;
        Ok(out)
    }

    fn run<O: Objective>(
        &self,
        obj: &mut O,
        x: &mut [f64],
        mut after_move: impl FnMut(&mut [f64]),
    ) -> Outcome {
        let crit = self.criteria();
        let (dt_max, dt_min) = (10.0 * self.dt0, 0.02 * self.dt0);
        let n = x.len();
        let mut v = vec![0.0; n];
        let mut f = vec![0.0; n];
        let mut dt = self.dt0;
        let mut alpha = ALPHA0;
        let mut n_pos = 0u64;
        let mut evaluations = 0u64;
        let mut iteration = 0u64;
        let mut watch = FloorWatch::new();
        loop {
            let value = obj.evaluate(x, &mut f);
            let energy = obj.target_energy(value);
            evaluations += 1;
            let fnorm = dot2(&f, &f).sqrt();
            let outcome = |stop, energy, f: &[f64], evaluations| Outcome {
                stop,
                iterations: iteration,
                evaluations,
                energy,
                max_force: max_pair_norm(f),
                force_norm: dot2(f, f).sqrt(),
                curvatures: 0,
            };
            if !(value.is_finite() && energy.is_finite() && all_finite(&f)) {
                return outcome(Stop::Diverged, energy, &f, evaluations);
            }
            if crit.zero_energy && energy == 0.0 {
                return outcome(Stop::ZeroEnergy, energy, &f, evaluations);
            }
            let norm = crit.norm(&f);
            if norm < crit.ftol {
                return outcome(Stop::ForceTolerance, energy, &f, evaluations);
            }
            if evaluations >= crit.max_evaluations {
                return outcome(Stop::MaxEvaluations, energy, &f, evaluations);
            }
            if iteration >= crit.max_iterations {
                return outcome(Stop::MaxIterations, energy, &f, evaluations);
            }
            if watch.stalled(norm, x) {
                let (mut spent, mut e) = (evaluations, value);
                if watch.settle(obj, &crit, x, &mut f, &mut e, &mut spent) {
                    return outcome(Stop::RoundingFloor, obj.target_energy(e), &f, spent);
                }
                evaluations = spent;
            }
            iteration += 1;
            let power = dot2(&f, &v);
            if power > 0.0 {
                n_pos += 1;
                if n_pos > N_DELAY {
                    dt = (dt * F_INC).min(dt_max);
                    alpha *= F_ALPHA;
                }
            } else {
                n_pos = 0;
                if iteration > N_DELAY {
                    dt = (dt * F_DEC).max(dt_min);
                    alpha = ALPHA0;
                }
                for (xk, vk) in x.iter_mut().zip(&mut v) {
                    *xk -= *vk * (0.5 * dt);
                    *vk = 0.0;
                }
            }
            // Semi-implicit Euler, then the FIRE mixing v ← (1−α)v + α|v| F̂.
            for (vk, fk) in v.iter_mut().zip(&f) {
                *vk += fk * dt;
            }
            let vnorm = dot2(&v, &v).sqrt();
            if fnorm > 0.0 {
                let mix = alpha * vnorm / fnorm;
                for (vk, fk) in v.iter_mut().zip(&f) {
                    *vk = *vk * (1.0 - alpha) + fk * mix;
                }
            }
            for (xk, vk) in x.iter_mut().zip(&v) {
                *xk += vk * dt;
            }
            after_move(x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimises_a_quadratic_closure() {
        let c = [1.0, 4.0, 0.5];
        let mut obj = |x: &[f64], f: &mut [f64]| {
            let mut e = 0.0;
            for k in 0..3 {
                e += 0.5 * c[k] * (x[k] - 1.0).powi(2);
                f[k] = -c[k] * (x[k] - 1.0);
            }
            e
        };
        let fire = Fire {
            ftol: 1e-10,
            force_norm: ForceNorm::Two,
            ..Fire::default()
        };
        let mut x = vec![0.0, 3.0, -2.0];
        let out = fire.minimize_objective(&mut obj, &mut x).unwrap();
        assert_eq!(out.stop, Stop::ForceTolerance, "{out:?}");
        assert!(x.iter().all(|&xk| (xk - 1.0).abs() < 1e-9), "{x:?}");
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(Fire {
            dt0: 0.0,
            ..Fire::default()
        }
        .validate()
        .is_err());
        assert!(Fire {
            ftol: f64::NAN,
            ..Fire::default()
        }
        .validate()
        .is_err());
    }
}
