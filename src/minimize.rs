//! Energy minimisation: FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584
//! (2020)) with semi-implicit Euler steps, on the harmonic-disk energy.
//!
//! Contract:
//! - Stop criteria, checked after every force evaluation, in this order:
//!   1. `E = 0` exactly (no overlapping pair: below jamming this is the minimum);
//!   2. force tolerance on the max-norm: `max_i |F_i| < ftol`;
//!   3. iteration limit.
//!
//!   The reason comes back as [`Stop`]; a non-finite energy or force is
//!   [`Stop::Diverged`]. Nothing is swallowed: callers record or reject the reason.
//! - Parameters (FIRE 2.0 defaults): `N_delay = 5`, `f_inc = 1.1`, `f_dec = 0.5`,
//!   `α₀ = 0.1`, `f_α = 0.99`, `Δt_max = 10 Δt₀`, `Δt_min = 0.02 Δt₀`, initial delay
//!   on; on an uphill step (`P = F·v ≤ 0`) positions move back by `Δt v/2` and
//!   `v = 0`. Unit masses.
//! - Positions are wrapped into the box after every move; the neighbour list is
//!   kept valid by [`NeighborList::update`].

use crate::error::{Error, Result};
use crate::geometry::Vec2;
use crate::neighbors::NeighborList;
use crate::potential::{evaluate, Evaluation, Harmonic};
use crate::system::System;

/// Why a minimisation stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Stop {
    /// The energy is exactly zero (no overlaps).
    ZeroEnergy,
    /// `max_i |F_i| < ftol`.
    ForceTolerance,
    /// The iteration limit was reached without meeting a criterion.
    MaxIterations,
    /// A non-finite energy or force appeared.
    Diverged,
}

impl Stop {
    /// Whether the stop means the minimum was reached.
    pub fn converged(self) -> bool {
        matches!(self, Stop::ZeroEnergy | Stop::ForceTolerance)
    }
}

/// FIRE parameters (see the module doc for the defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fire {
    /// Initial time step Δt₀.
    pub dt0: f64,
    /// Force tolerance on `max_i |F_i|`.
    pub ftol: f64,
    /// Iteration limit.
    pub max_iterations: u64,
}

impl Default for Fire {
    fn default() -> Self {
        Self {
            dt0: 0.1,
            ftol: 1e-12,
            max_iterations: 1_000_000,
        }
    }
}

/// Outcome of a minimisation.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Outcome {
    /// Why it stopped.
    pub stop: Stop,
    /// Iterations (= MD steps) taken.
    pub iterations: u64,
    /// Force evaluations.
    pub evaluations: u64,
    /// Final energy.
    pub energy: f64,
    /// Final `max_i |F_i|`.
    pub max_force: f64,
}

fn max_force(ev: &Evaluation) -> f64 {
    ev.forces
        .iter()
        .map(|f| f.norm_squared())
        .fold(0.0, f64::max)
        .sqrt()
}

fn finite(ev: &Evaluation) -> bool {
    ev.energy.is_finite() && ev.forces.iter().all(|f| f.x.is_finite() && f.y.is_finite())
}

impl Fire {
    /// Validates the parameters.
    pub fn validate(&self) -> Result<()> {
        if !(self.dt0.is_finite() && self.dt0 > 0.0) {
            return Err(Error::param("dt0", self.dt0, "must be finite and positive"));
        }
        if !(self.ftol.is_finite() && self.ftol >= 0.0) {
            return Err(Error::param("ftol", self.ftol, "must be finite and ≥ 0"));
        }
        Ok(())
    }

    /// Minimises the energy of `sys` in place (velocities untouched).
    pub fn minimize(
        &self,
        sys: &mut System,
        list: &mut NeighborList,
        pot: Harmonic,
    ) -> Result<Outcome> {
        self.validate()?;
        const N_DELAY: u64 = 5;
        const F_INC: f64 = 1.1;
        const F_DEC: f64 = 0.5;
        const ALPHA0: f64 = 0.1;
        const F_ALPHA: f64 = 0.99;
        let (dt_max, dt_min) = (10.0 * self.dt0, 0.02 * self.dt0);
        let n = sys.len();
        let mut v = vec![Vec2::zeros(); n];
        let mut dt = self.dt0;
        let mut alpha = ALPHA0;
        let mut n_pos = 0u64;
        let mut evaluations = 0u64;
        let mut iteration = 0u64;
        loop {
            list.update(sys)?;
            let ev = evaluate(sys, list.pairs(), pot, false);
            evaluations += 1;
            let fmax = max_force(&ev);
            let outcome = |stop| Outcome {
                stop,
                iterations: iteration,
                evaluations,
                energy: ev.energy,
                max_force: fmax,
            };
            if !finite(&ev) {
                return Ok(outcome(Stop::Diverged));
            }
            if ev.energy == 0.0 {
                return Ok(outcome(Stop::ZeroEnergy));
            }
            if fmax < self.ftol {
                return Ok(outcome(Stop::ForceTolerance));
            }
            if iteration >= self.max_iterations {
                return Ok(outcome(Stop::MaxIterations));
            }
            iteration += 1;
            let power: f64 = ev.forces.iter().zip(&v).map(|(f, v)| f.dot(v)).sum();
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
                for (r, vi) in sys.pos.iter_mut().zip(&mut v) {
                    *r -= *vi * (0.5 * dt);
                    *vi = Vec2::zeros();
                }
            }
            // Semi-implicit Euler, then the FIRE mixing v ← (1−α)v + α|v| F̂.
            for (vi, f) in v.iter_mut().zip(&ev.forces) {
                *vi += f * dt;
            }
            let vnorm = v.iter().map(|x| x.norm_squared()).sum::<f64>().sqrt();
            let fnorm = ev
                .forces
                .iter()
                .map(|x| x.norm_squared())
                .sum::<f64>()
                .sqrt();
            if fnorm > 0.0 {
                let mix = alpha * vnorm / fnorm;
                for (vi, f) in v.iter_mut().zip(&ev.forces) {
                    *vi = *vi * (1.0 - alpha) + f * mix;
                }
            }
            for (r, vi) in sys.pos.iter_mut().zip(&v) {
                *r += vi * dt;
            }
            sys.wrap_all(0.0);
        }
    }
}
