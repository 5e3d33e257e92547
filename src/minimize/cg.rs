//! Nonlinear conjugate gradients, Polak–Ribière with LAMMPS's rules (`min_style cg`,
//! read in `min_cg.cpp`, not copied), on any [`Objective`].
//!
//! Contract (`F_k = −∇E(x_k)`, direction `h_k`):
//! - Start: `h_0 = F_0`. Iteration `k ≥ 1`: line search along `h_{k−1}`
//!   ([`LineSearch`]), check the stop criteria ([`crate::minimize`]: `E = 0`,
//!   `‖F‖ < ftol`, `etol`, evaluation and iteration limits), then
//!   `β_k = max(0, (F_k·F_k − F_k·F_{k−1}) / (F_{k−1}·F_{k−1}))` (PR+),
//!   `β_k = 0` when `k mod n = 0` (restart every `n = dim x` iterations, LAMMPS's
//!   `nlimit`; LAMMPS tests `(k + 1) mod n`, one iteration earlier, which would
//!   spoil the `n`-step termination on a quadratic, and uses `n = 3N` in 2D),
//!   `h_k = F_k + β_k h_{k−1}`, and `h_k = F_k` whenever `F_k·h_k ≤ 0` (not a
//!   descent direction).
//! - The criteria are also checked once at the start (a minimum stays put: zero
//!   iterations, one evaluation).
//! - A failed line search along a conjugate direction is retried once along
//!   `h = F` (LAMMPS gives up at once); if that fails too the run ends on
//!   [`Stop::LineSearchFailed`] (or [`Stop::MaxEvaluations`] when the budget ran
//!   out) at the last accepted point.
//! - `ftol` below the rounding floor of `‖F‖` (which grows with N and the box:
//!   ≈ 2·10⁻¹² at N = 16384, φ = 0.86, above the default 10⁻¹²) cannot be met;
//!   such a run ends on [`Stop::RoundingFloor`] at its best point once it stalls
//!   within 10× the measured rounding noise ([`crate::minimize`], the rounding
//!   floor). Without that rule it kept moving at the floor until its evaluation
//!   limit, where `‖F‖` could have drifted far above its best (the line search
//!   tolerates energy rises within the rounding of `E`); a stall rule without
//!   the noise test ended productive ill-conditioned QS steps too (one at
//!   N = 1024 stopped at ‖F‖ = 7·10⁻⁷ instead of reaching E = 0).
//! - Defaults: `ftol = 10⁻¹²` on [`ForceNorm::Two`] (LAMMPS's norm), `etol = 0`,
//!   `E = 0` on, limits 10⁶ iterations and 10⁶ evaluations (a transiently jammed
//!   QS step at N = 1024 near φ_J has needed 2.5·10⁵ iterations to reach E = 0).

use super::linesearch::{Buffers, Counts, End, Memory};
use super::{
    dot2, dot4, max_abs, max_pair_norm, new_direction, Criteria, DiskObjective, FloorWatch,
    ForceNorm, LineSearch,
};
use super::{Objective, Outcome, Stop};
use crate::error::Result;
use crate::neighbors::NeighborList;
use crate::potential::Harmonic;
use crate::system::System;

/// Polak–Ribière conjugate gradients.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Cg {
    /// Stop criteria.
    pub criteria: Criteria,
    /// Line search.
    pub line: LineSearch,
}

impl Default for Cg {
    fn default() -> Self {
        Self {
            criteria: Criteria {
                zero_energy: true,
                ftol: 1e-12,
                force_norm: ForceNorm::Two,
                etol: 0.0,
                max_iterations: 1_000_000,
                max_evaluations: 1_000_000,
            },
            line: LineSearch::default(),
        }
    }
}

/// Energy relative tolerance floor of LAMMPS (`EPS_ENERGY`).
const EPS_ENERGY: f64 = 1e-8;

impl Cg {
    /// Validates the parameters.
    pub fn validate(&self) -> Result<()> {
        self.criteria.validate()?;
        self.line.validate()
    }

    /// Minimises any objective from `x` (updated in place).
    pub fn minimize_objective<O: Objective>(&self, obj: &mut O, x: &mut [f64]) -> Result<Outcome> {
        self.validate()?;
        let mut xv = x.to_vec();
        let out = self.run(obj, &mut xv);
        x.copy_from_slice(&xv);
        Ok(out)
    }

    /// Minimises the energy of `sys` in place through `list` (the reference pair
    /// sum, [`DiskObjective::reference`]); positions are wrapped into the box at the
    /// end only. The QS protocol uses the faster [`DiskObjective::new`].
    pub fn minimize(
        &self,
        sys: &mut System,
        list: &mut NeighborList,
        pot: Harmonic,
    ) -> Result<Outcome> {
        self.validate()?;
        let mut x = DiskObjective::flatten(sys);
        let mut obj = DiskObjective::reference(sys, list, pot);
        let out = self.run(&mut obj, &mut x);
        obj.finish()?;
        DiskObjective::unflatten(&x, sys);
        sys.wrap_all(0.0);
        Ok(out)
    }

    /// [`Cg::run_phases`], compiled for AVX2 when the CPU has it (the same code:
    /// Rust neither reassociates nor contracts to FMA, so the bits are those of
    /// the baseline build; the vector updates and reductions run 4 wide).
    fn run<O: Objective>(&self, obj: &mut O, x: &mut Vec<f64>) -> Outcome {
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2")]
            fn avx2<O: Objective>(cg: &Cg, obj: &mut O, x: &mut Vec<f64>) -> Outcome {
                cg.run_phases(obj, x)
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 is available (checked just above).
                return unsafe { avx2(self, obj, x) };
            }
        }
        self.run_phases(obj, x)
    }

    /// Surrogate phase, then (unless the target reached exactly zero) the target.
    #[inline(always)]
    fn run_phases<O: Objective>(&self, obj: &mut O, x: &mut Vec<f64>) -> Outcome {
        let first = self.run_once(obj, x, &self.criteria);
        if matches!(first.stop, Stop::ZeroEnergy | Stop::Diverged) || !obj.drop_surrogate() {
            return first;
        }
        let mut crit = self.criteria;
        crit.max_iterations = crit.max_iterations.saturating_sub(first.iterations);
        crit.max_evaluations = crit.max_evaluations.saturating_sub(first.evaluations);
        let mut out = self.run_once(obj, x, &crit);
        out.iterations += first.iterations;
        out.evaluations += first.evaluations;
        out.curvatures += first.curvatures;
        out
    }

    #[inline(always)]
    fn run_once<O: Objective>(&self, obj: &mut O, x: &mut Vec<f64>, crit: &Criteria) -> Outcome {
        let n = x.len();
        let mut f = vec![0.0; n];
        let mut buf = Buffers::new(n);
        let mut mem = Memory::default();
        let mut counts = Counts::default();
        let mut e = obj.evaluate(x, &mut f);
        counts.evaluations += 1;
        let mut iterations = 0u64;
        let outcome = |stop, e: f64, f: &[f64], it, c: &Counts| Outcome {
            stop,
            iterations: it,
            evaluations: c.evaluations,
            energy: e,
            max_force: max_pair_norm(f),
            force_norm: dot2(f, f).sqrt(),
            curvatures: c.curvatures,
        };
        // `ff = F·F` doubles as the finiteness test: a NaN or ±∞ component makes it
        // non-finite.
        // `norm` is `crit.norm_with(f, ff)`, computed once per point.
        let converged = |obj: &O, e: f64, ff: f64, norm: f64| -> Option<Stop> {
            if !(e.is_finite() && ff.is_finite()) {
                Some(Stop::Diverged)
            } else if crit.zero_energy && obj.target_energy(e) == 0.0 {
                Some(Stop::ZeroEnergy)
            } else if norm < crit.ftol {
                Some(Stop::ForceTolerance)
            } else {
                None
            }
        };
        let mut ff = dot4(&f, &f);
        let norm = crit.norm_with(&f, ff);
        if let Some(stop) = converged(obj, e, ff, norm) {
            return outcome(stop, obj.target_energy(e), &f, 0, &counts);
        }
        let mut h = f.clone();
        let mut g = f.clone();
        let mut gg = ff;
        let (mut g0, mut hmax) = (-ff, max_abs(&h));
        let mut watch = FloorWatch::new();
        watch.stalled(norm, x);
        loop {
            if iterations >= crit.max_iterations {
                return outcome(
                    Stop::MaxIterations,
                    obj.target_energy(e),
                    &f,
                    iterations,
                    &counts,
                );
            }
            if counts.evaluations >= crit.max_evaluations {
                return outcome(
                    Stop::MaxEvaluations,
                    obj.target_energy(e),
                    &f,
                    iterations,
                    &counts,
                );
            }
            iterations += 1;
            let e_prev = e;
            let budget = crit.max_evaluations - counts.evaluations;
            let mut end = self.line.search(
                obj,
                x,
                &mut f,
                &mut e,
                &h,
                g0,
                hmax,
                crit.zero_energy,
                &mut mem,
                &mut buf,
                &mut counts,
                budget,
            );
            if end == End::Failed && h != f {
                // Retry along steepest descent.
                h.copy_from_slice(&f);
                let fh = dot4(&f, &f);
                let budget = crit.max_evaluations.saturating_sub(counts.evaluations);
                end = self.line.search(
                    obj,
                    x,
                    &mut f,
                    &mut e,
                    &h,
                    -fh,
                    max_abs(&h),
                    crit.zero_energy,
                    &mut mem,
                    &mut buf,
                    &mut counts,
                    budget,
                );
            }
            ff = dot4(&f, &f);
            let norm = crit.norm_with(&f, ff);
            if end == End::Failed {
                let stop = if counts.evaluations >= crit.max_evaluations {
                    Stop::MaxEvaluations
                } else if let Some(s) = converged(obj, e, ff, norm) {
                    s
                } else if watch.settle(obj, crit, x, &mut f, &mut e, &mut counts.evaluations) {
                    Stop::RoundingFloor
                } else {
                    Stop::LineSearchFailed
                };
                return outcome(stop, obj.target_energy(e), &f, iterations, &counts);
            }
            if let Some(stop) = converged(obj, e, ff, norm) {
                return outcome(stop, obj.target_energy(e), &f, iterations, &counts);
            }
            if watch.stalled(norm, x)
                && watch.settle(obj, crit, x, &mut f, &mut e, &mut counts.evaluations)
            {
                return outcome(
                    Stop::RoundingFloor,
                    obj.target_energy(e),
                    &f,
                    iterations,
                    &counts,
                );
            }
            if crit.etol > 0.0
                && (e - e_prev).abs() < crit.etol * 0.5 * (e.abs() + e_prev.abs() + EPS_ENERGY)
            {
                return outcome(
                    Stop::EnergyTolerance,
                    obj.target_energy(e),
                    &f,
                    iterations,
                    &counts,
                );
            }
            // Polak–Ribière+ with restarts; one fused pass builds h_k = F_k + β h_{k−1}
            // and measures F_k·h_k and max |h_k|.
            let fg = dot4(&f, &g);
            let mut beta = ((ff - fg) / gg).max(0.0);
            if iterations.is_multiple_of(n as u64) {
                beta = 0.0;
            }
            gg = ff;
            let (mut fh, mut hm) = new_direction(&mut h, &mut g, &f, beta);
            if fh <= 0.0 {
                h.copy_from_slice(&g);
                fh = ff;
                hm = max_abs(&h);
            }
            g0 = -fh;
            hmax = hm;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `E = 1 + ½ (x − 1)ᵀ A (x − 1)`, `A = [[3, 1], [1, 2]]`, with its curvature.
    struct Quad;
    impl Objective for Quad {
        fn evaluate(&mut self, x: &[f64], f: &mut [f64]) -> f64 {
            let (a, b) = (x[0] - 1.0, x[1] - 1.0);
            f[0] = -(3.0 * a + b);
            f[1] = -(a + 2.0 * b);
            1.0 + 0.5 * (3.0 * a * a + 2.0 * a * b + 2.0 * b * b)
        }
        fn curvature(&mut self, h: &[f64]) -> Option<f64> {
            Some(3.0 * h[0] * h[0] + 2.0 * h[0] * h[1] + 2.0 * h[1] * h[1])
        }
    }

    #[test]
    fn two_dimensional_quadratic_in_two_iterations() {
        let mut cg = Cg::default();
        cg.criteria.ftol = 1e-13;
        cg.line.dmax = 10.0;
        let mut x = vec![-2.0, 4.0];
        let out = cg.minimize_objective(&mut Quad, &mut x).unwrap();
        assert_eq!(out.stop, Stop::ForceTolerance, "{out:?}");
        assert!(out.iterations <= 2, "{out:?}");
        assert_eq!(
            out.evaluations,
            1 + out.iterations,
            "one Newton step per search"
        );
        assert!(
            (x[0] - 1.0).abs() < 1e-14 && (x[1] - 1.0).abs() < 1e-14,
            "{x:?}"
        );
    }

    #[test]
    fn rejects_bad_parameters() {
        let mut cg = Cg::default();
        cg.line.grad_tol = 1.5;
        assert!(cg.validate().is_err());
        let mut cg = Cg::default();
        cg.criteria.etol = -1.0;
        assert!(cg.validate().is_err());
    }
}
