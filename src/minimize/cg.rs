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

    /// One minimisation under `crit` (module doc): the criteria at the start
    /// point, then iterations `k = 1, 2, …` of the limits, the line search along
    /// `h_{k−1}` to `x_k`, the stop checks at `x_k` and the PR+ update to `h_k`.
    #[inline(always)]
    fn run_once<O: Objective>(&self, obj: &mut O, x: &mut Vec<f64>, crit: &Criteria) -> Outcome {
        let n = x.len();
        let mut f = vec![0.0; n];
        let mut counts = Counts::default();
        let e = obj.evaluate(x, &mut f);
        counts.evaluations += 1;
        let ff = dot4(&f, &f);
        let norm = crit.norm_with(&f, ff);
        if let Some(stop) = stop_at_point(obj, crit, e, ff, norm) {
            return outcome(stop, obj.target_energy(e), &f, 0, &counts);
        }
        let mut run = Run::new(x, f, e, ff, norm, counts);
        loop {
            if let Some(stop) = limit_reached(crit, run.iterations, run.counts.evaluations) {
                return run.finish(obj, stop);
            }
            run.iterations += 1;
            let e_prev = run.e;
            let end = run.search(&self.line, obj, x, crit);
            let norm = run.measure(crit);
            let stop = match end {
                End::Failed => Some(run.stop_after_failure(obj, x, crit, norm)),
                End::Moved => run.stop_after_move(obj, x, crit, e_prev, norm),
            };
            if let Some(stop) = stop {
                return run.finish(obj, stop);
            }
            run.dir.update(&run.f, run.ff, run.iterations, n as u64);
        }
    }
}

/// The state of one [`Cg::run_once`] past its start point: the current point's
/// force and energy, the search direction, the rounding-floor watch, the line
/// search's memory and buffers, and the counters. The point `x` itself stays
/// with the caller (the line search swaps it with its trial buffer).
struct Run {
    /// `F_k` at the current point `x_k`.
    f: Vec<f64>,
    /// `E(x_k)`, the objective's value (the surrogate's while it has one).
    e: f64,
    /// `F_k·F_k` ([`dot4`]); a NaN or ±∞ component of `F_k` makes it non-finite.
    ff: f64,
    /// The direction of the next line search.
    dir: Direction,
    /// The stall detector of the rounding-floor rule ([`crate::minimize`]).
    watch: FloorWatch,
    /// The line search's initial-step memory.
    mem: Memory,
    /// The line search's trial buffers.
    buf: Buffers,
    /// Evaluations and curvatures so far.
    counts: Counts,
    /// Iterations (line searches) begun.
    iterations: u64,
}

impl Run {
    /// The run at its start point `x_0` (force `f`, energy `e`, `ff = F_0·F_0`,
    /// `norm = ‖F_0‖`), which met no criterion: `h_0 = F_0`
    /// ([`Direction::steepest_descent`]), and `‖F_0‖` is the floor watch's first
    /// entry.
    #[inline(always)]
    fn new(x: &[f64], f: Vec<f64>, e: f64, ff: f64, norm: f64, counts: Counts) -> Self {
        let dir = Direction::steepest_descent(&f, ff);
        let mut watch = FloorWatch::new();
        watch.stalled(norm, x);
        Self {
            buf: Buffers::new(x.len()),
            mem: Memory::default(),
            f,
            e,
            ff,
            dir,
            watch,
            counts,
            iterations: 0,
        }
    }

    /// The [`Outcome`] for `stop` at the current point: the target energy
    /// ([`Objective::target_energy`]) and the norms of the force last seen.
    #[inline(always)]
    fn finish<O: Objective>(&self, obj: &O, stop: Stop) -> Outcome {
        outcome(
            stop,
            obj.target_energy(self.e),
            &self.f,
            self.iterations,
            &self.counts,
        )
    }

    /// Sets `ff = F·F` ([`dot4`]) at the current point and returns `‖F‖` in
    /// `crit`'s norm ([`Criteria::norm_with`]: `√ff` for the 2-norm), computed
    /// once per point.
    #[inline(always)]
    fn measure(&mut self, crit: &Criteria) -> f64 {
        self.ff = dot4(&self.f, &self.f);
        crit.norm_with(&self.f, self.ff)
    }

    /// The line search of an iteration along `h_{k−1}` from `x_{k−1}`
    /// ([`LineSearch`]) within the evaluations left; if it fails along a
    /// conjugate direction (`h ≠ F`), one retry along steepest descent
    /// ([`Direction::reset_to_force`]: `h = F`, `g(0) = −F·F`) within what is
    /// left then (LAMMPS gives up at once). On [`End::Moved`] `x`, `f`, `e` are
    /// those of `x_k`; on [`End::Failed`] still those of `x_{k−1}` (after any
    /// trial the search re-evaluates there, so the objective's state is
    /// `x_{k−1}`'s).
    #[inline(always)]
    fn search<O: Objective>(
        &mut self,
        line: &LineSearch,
        obj: &mut O,
        x: &mut Vec<f64>,
        crit: &Criteria,
    ) -> End {
        let budget = crit.max_evaluations - self.counts.evaluations;
        let end = self.search_along(line, obj, x, crit.zero_energy, budget);
        if end == End::Failed && self.dir.h != self.f {
            self.dir.reset_to_force(&self.f);
            let budget = crit.max_evaluations.saturating_sub(self.counts.evaluations);
            return self.search_along(line, obj, x, crit.zero_energy, budget);
        }
        end
    }

    /// One [`LineSearch::search`] along `h` of [`Run::dir`] (slope `g(0)`,
    /// `max_k |h_k|` from it) with at most `budget` evaluations.
    #[inline(always)]
    fn search_along<O: Objective>(
        &mut self,
        line: &LineSearch,
        obj: &mut O,
        x: &mut Vec<f64>,
        zero_energy: bool,
        budget: u64,
    ) -> End {
        line.search(
            obj,
            x,
            &mut self.f,
            &mut self.e,
            &self.dir.h,
            self.dir.g0,
            self.dir.hmax,
            zero_energy,
            &mut self.mem,
            &mut self.buf,
            &mut self.counts,
            budget,
        )
    }

    /// [`FloorWatch::settle`] on the run's force, energy and evaluation count:
    /// whether the run's smallest `‖F‖` lies within the rounding noise (then
    /// `x`, `f`, `e` are moved to that point).
    #[inline(always)]
    fn settle<O: Objective>(&mut self, obj: &mut O, crit: &Criteria, x: &mut [f64]) -> bool {
        self.watch.settle(
            obj,
            crit,
            x,
            &mut self.f,
            &mut self.e,
            &mut self.counts.evaluations,
        )
    }

    /// The stop after a failed search (along both directions; the run is still
    /// at `x_{k−1}`, `norm = ‖F‖` there), in this order: [`Stop::MaxEvaluations`]
    /// when the budget is used up; criteria 1–3 ([`stop_at_point`]) if met;
    /// [`Stop::RoundingFloor`] when the floor watch finds the run's smallest
    /// `‖F‖` within 10× the measured rounding noise ([`FloorWatch::settle`],
    /// which then moves `x`, `f`, `e` to that point); otherwise
    /// [`Stop::LineSearchFailed`].
    #[inline(always)]
    fn stop_after_failure<O: Objective>(
        &mut self,
        obj: &mut O,
        x: &mut [f64],
        crit: &Criteria,
        norm: f64,
    ) -> Stop {
        if self.counts.evaluations >= crit.max_evaluations {
            Stop::MaxEvaluations
        } else if let Some(s) = stop_at_point(obj, crit, self.e, self.ff, norm) {
            s
        } else if self.settle(obj, crit, x) {
            Stop::RoundingFloor
        } else {
            Stop::LineSearchFailed
        }
    }

    /// The stop, if any, after a search moved to `x_k` (`norm = ‖F_k‖`,
    /// `e_prev = E_{k−1}`), in this order: criteria 1–3 ([`stop_at_point`]);
    /// [`Stop::RoundingFloor`] at a stall (no new minimum of `‖F‖` for the
    /// watch's patience, [`FloorWatch::stalled`]) within the rounding noise
    /// ([`FloorWatch::settle`]); criterion 4 ([`energy_tolerance_met`]).
    #[inline(always)]
    fn stop_after_move<O: Objective>(
        &mut self,
        obj: &mut O,
        x: &mut [f64],
        crit: &Criteria,
        e_prev: f64,
        norm: f64,
    ) -> Option<Stop> {
        if let Some(stop) = stop_at_point(obj, crit, self.e, self.ff, norm) {
            return Some(stop);
        }
        if self.watch.stalled(norm, x) && self.settle(obj, crit, x) {
            return Some(Stop::RoundingFloor);
        }
        if energy_tolerance_met(crit, self.e, e_prev) {
            return Some(Stop::EnergyTolerance);
        }
        None
    }
}

/// The search direction and what the line search and the PR+ update need of
/// it.
struct Direction {
    /// `h`, the direction of the next line search.
    h: Vec<f64>,
    /// `F_{k−1}`, the force at the point where `h` was built.
    g: Vec<f64>,
    /// `F_{k−1}·F_{k−1}`.
    gg: f64,
    /// The slope `g(0) = −F·h` along `h` at its point.
    g0: f64,
    /// `max_k |h_k|` (the line search's step cap).
    hmax: f64,
}

impl Direction {
    /// `h_0 = F_0` at the start point (force `f`, `ff = F_0·F_0`): `F_{k−1} = F_0`,
    /// `g(0) = −ff`, `max_k |h_k| = max_k |F_k|`.
    #[inline(always)]
    fn steepest_descent(f: &[f64], ff: f64) -> Self {
        let h = f.to_vec();
        let hmax = max_abs(&h);
        Self {
            g: f.to_vec(),
            h,
            gg: ff,
            g0: -ff,
            hmax,
        }
    }

    /// Resets `h` to steepest descent at the force `f` (the retry of a failed
    /// search): `h = F`, `g(0) = −F·F` ([`dot4`]), `max_k |h_k| = max_k |F_k|`;
    /// `F_{k−1}` and its square are kept.
    #[inline(always)]
    fn reset_to_force(&mut self, f: &[f64]) {
        self.h.copy_from_slice(f);
        let fh = dot4(f, f);
        self.g0 = -fh;
        self.hmax = max_abs(&self.h);
    }

    /// The Polak–Ribière+ update after iteration `k` reached `x_k` (force
    /// `f = F_k`, `ff = F_k·F_k`, restart period `n = dim x`): `β_k`
    /// ([`pr_plus_beta`], `F_k·F_{k−1}` by [`dot4`]), then in one fused pass
    /// ([`new_direction`]) `F_{k−1} ← F_k`, `h_k = F_k + β_k h_{k−1}`, `F_k·h_k`
    /// and `max_k |h_k|`; reset to `h_k = F_k` (`F_k·h_k = ff`) when
    /// `F_k·h_k ≤ 0`, not a descent direction. Leaves `g(0) = −F_k·h_k`.
    #[inline(always)]
    fn update(&mut self, f: &[f64], ff: f64, k: u64, n: u64) {
        let fg = dot4(f, &self.g);
        let beta = pr_plus_beta(ff, fg, self.gg, k, n);
        self.gg = ff;
        let (mut fh, mut hm) = new_direction(&mut self.h, &mut self.g, f, beta);
        if fh <= 0.0 {
            self.h.copy_from_slice(&self.g);
            fh = ff;
            hm = max_abs(&self.h);
        }
        self.g0 = -fh;
        self.hmax = hm;
    }
}

/// The PR+ coefficient with the restart rule (module doc), from
/// `ff = F_k·F_k`, `fg = F_k·F_{k−1}`, `gg = F_{k−1}·F_{k−1}`:
/// `β_k = max(0, (ff − fg) / gg)` (a NaN quotient gives 0, as `f64::max`
/// does), and `β_k = 0` when `k mod n = 0`.
#[inline(always)]
fn pr_plus_beta(ff: f64, fg: f64, gg: f64, k: u64, n: u64) -> f64 {
    let beta = ((ff - fg) / gg).max(0.0);
    if k.is_multiple_of(n) {
        0.0
    } else {
        beta
    }
}

/// Criteria 1–3 of [`crate::minimize`] at a point of objective value `e`, with
/// `ff = F·F` and `norm = ‖F‖` in `crit`'s norm, in this order:
/// [`Stop::Diverged`] when `e` or `ff` is not finite (a NaN or ±∞ force
/// component makes `ff` non-finite); [`Stop::ZeroEnergy`] when the target
/// energy ([`Objective::target_energy`]) is exactly 0 and the criterion is on;
/// [`Stop::ForceTolerance`] when `norm < ftol`.
#[inline(always)]
fn stop_at_point<O: Objective>(
    obj: &O,
    crit: &Criteria,
    e: f64,
    ff: f64,
    norm: f64,
) -> Option<Stop> {
    if !(e.is_finite() && ff.is_finite()) {
        Some(Stop::Diverged)
    } else if crit.zero_energy && obj.target_energy(e) == 0.0 {
        Some(Stop::ZeroEnergy)
    } else if norm < crit.ftol {
        Some(Stop::ForceTolerance)
    } else {
        None
    }
}

/// The limits, checked before every iteration: [`Stop::MaxIterations`] when
/// `iterations ≥ max_iterations`, else [`Stop::MaxEvaluations`] when
/// `evaluations ≥ max_evaluations` (the iteration limit is tested first).
#[inline(always)]
fn limit_reached(crit: &Criteria, iterations: u64, evaluations: u64) -> Option<Stop> {
    if iterations >= crit.max_iterations {
        Some(Stop::MaxIterations)
    } else if evaluations >= crit.max_evaluations {
        Some(Stop::MaxEvaluations)
    } else {
        None
    }
}

/// Criterion 4, LAMMPS's energy tolerance between successive iterations:
/// `|E_k − E_{k−1}| < etol · ½(|E_k| + |E_{k−1}| + EPS_ENERGY)`, with
/// `e = E_k`, `e_prev = E_{k−1}`; `etol = 0` disables it.
#[inline(always)]
fn energy_tolerance_met(crit: &Criteria, e: f64, e_prev: f64) -> bool {
    crit.etol > 0.0 && (e - e_prev).abs() < crit.etol * 0.5 * (e.abs() + e_prev.abs() + EPS_ENERGY)
}

/// The [`Outcome`] of a run that stopped on `stop` with target energy `energy`
/// and last force `f` (its `max_i |F_i|` and `‖F‖₂`).
#[inline(always)]
fn outcome(stop: Stop, energy: f64, f: &[f64], iterations: u64, counts: &Counts) -> Outcome {
    Outcome {
        stop,
        iterations,
        evaluations: counts.evaluations,
        energy,
        max_force: max_pair_norm(f),
        force_norm: dot2(f, f).sqrt(),
        curvatures: counts.curvatures,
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
    fn pr_plus_beta_is_the_clamped_quotient_with_restarts() {
        // (ff − fg)/gg = (4 − 1)/2.
        assert_eq!(pr_plus_beta(4.0, 1.0, 2.0, 1, 4), 1.5);
        // A negative quotient is clamped to 0 (PR+).
        assert_eq!(pr_plus_beta(1.0, 3.0, 2.0, 1, 4), 0.0);
        // Restart every n iterations: k mod n = 0.
        assert_eq!(pr_plus_beta(4.0, 1.0, 2.0, 8, 4), 0.0);
        assert_eq!(pr_plus_beta(4.0, 1.0, 2.0, 9, 4), 1.5);
        // 0/0 is NaN, and max(NaN, 0) = 0.
        assert_eq!(pr_plus_beta(1.0, 1.0, 0.0, 1, 4), 0.0);
    }

    #[test]
    fn direction_update_takes_the_pr_plus_step_or_resets_to_the_force() {
        let f = [1.0, 0.0];
        // F_{k−1} = (−1, 0): β = (1 − (−1))/1 = 2.
        let old = |h: [f64; 2]| Direction {
            h: h.to_vec(),
            g: vec![-1.0, 0.0],
            gg: 1.0,
            g0: f64::NAN,
            hmax: f64::NAN,
        };
        // h_k = F + 2 h_{k−1} = (1, 2): a descent direction, kept.
        let mut d = old([0.0, 1.0]);
        d.update(&f, 1.0, 1, 2);
        assert_eq!((d.h.as_slice(), d.g.as_slice()), (&[1.0, 2.0][..], &f[..]));
        assert_eq!((d.gg, d.g0, d.hmax), (1.0, -1.0, 2.0));
        // h_k = F + 2 (−5, 0) = (−9, 0): F·h ≤ 0, reset to h_k = F.
        let mut d = old([-5.0, 0.0]);
        d.update(&f, 1.0, 1, 2);
        assert_eq!(d.h, f);
        assert_eq!((d.g0, d.hmax), (-1.0, 1.0));
        // k = n: restart, β = 0.
        let mut d = old([0.0, 1.0]);
        d.update(&f, 1.0, 2, 2);
        assert_eq!(d.h, f);
        // Start and the steepest-descent retry: h = F, g(0) = −F·F.
        let d = Direction::steepest_descent(&[3.0, -4.0], 25.0);
        assert_eq!(
            (d.h, d.g, d.gg, d.g0, d.hmax),
            (vec![3.0, -4.0], vec![3.0, -4.0], 25.0, -25.0, 4.0)
        );
        let mut d = old([0.0, 1.0]);
        d.reset_to_force(&[3.0, -4.0]);
        assert_eq!(
            (d.h, d.g, d.gg, d.g0, d.hmax),
            (vec![3.0, -4.0], vec![-1.0, 0.0], 1.0, -25.0, 4.0)
        );
    }

    #[test]
    fn stop_checks_come_in_the_documented_order() {
        let mut crit = Cg::default().criteria;
        crit.ftol = 1e-3;
        let quad = Quad;
        // Criteria 1–3: divergence first, then E = 0, then the force tolerance.
        let at = |crit: &Criteria, e, ff, norm| stop_at_point(&quad, crit, e, ff, norm);
        assert_eq!(at(&crit, f64::NAN, 0.0, 0.0), Some(Stop::Diverged));
        assert_eq!(at(&crit, 0.0, f64::INFINITY, 0.0), Some(Stop::Diverged));
        assert_eq!(at(&crit, 0.0, 0.0, 0.0), Some(Stop::ZeroEnergy));
        assert_eq!(at(&crit, 1.0, 0.0, 0.0), Some(Stop::ForceTolerance));
        assert_eq!(at(&crit, 1.0, 1.0, 1e-3), None, "strict: ‖F‖ < ftol");
        crit.zero_energy = false;
        assert_eq!(at(&crit, 0.0, 0.0, 0.0), Some(Stop::ForceTolerance));
        // The limits: iterations before evaluations.
        crit.max_iterations = 5;
        crit.max_evaluations = 10;
        assert_eq!(limit_reached(&crit, 5, 10), Some(Stop::MaxIterations));
        assert_eq!(limit_reached(&crit, 4, 10), Some(Stop::MaxEvaluations));
        assert_eq!(limit_reached(&crit, 4, 9), None);
        // Criterion 4: |ΔE| < etol · ½(|E_k| + |E_{k−1}| + 10⁻⁸), off at etol = 0.
        crit.etol = 1e-8;
        assert!(energy_tolerance_met(&crit, 1.0, 1.0 + 1e-9));
        assert!(!energy_tolerance_met(&crit, 1.0, 1.0 + 1e-7));
        assert!(energy_tolerance_met(&crit, 0.0, 0.0));
        crit.etol = 0.0;
        assert!(!energy_tolerance_met(&crit, 1.0, 1.0));
    }

    #[test]
    fn a_failed_conjugate_search_is_retried_along_the_force() {
        let crit = Cg::default().criteria;
        let mut x = vec![-2.0, 4.0];
        let mut f = vec![0.0; 2];
        let e = Quad.evaluate(&x, &mut f);
        let ff = dot4(&f, &f);
        let mut run = Run::new(
            &x,
            f.clone(),
            e,
            ff,
            crit.norm_with(&f, ff),
            Counts::default(),
        );
        // Not a descent direction: the search fails without an evaluation.
        run.dir.h = vec![1.0, 0.0];
        run.dir.g0 = 1.0;
        let end = run.search(&LineSearch::default(), &mut Quad, &mut x, &crit);
        assert_eq!(end, End::Moved);
        assert_eq!((run.dir.h.as_slice(), run.dir.g0), (f.as_slice(), -ff));
        assert_eq!(run.counts.evaluations, 1, "the retry's capped Newton step");
        assert!(run.e < e, "{} ≥ {e}", run.e);
    }

    #[test]
    fn runs_end_on_the_line_search_the_iteration_limit_and_etol() {
        // A force with nothing below it: every move from the start raises E.
        let start = [1.0, -2.0];
        let mut uphill = |x: &[f64], f: &mut [f64]| {
            f.copy_from_slice(x);
            if x == start {
                1.0
            } else {
                2.0
            }
        };
        let mut x = start.to_vec();
        let out = Cg::default()
            .minimize_objective(&mut uphill, &mut x)
            .unwrap();
        assert_eq!(
            (out.stop, out.iterations),
            (Stop::LineSearchFailed, 1),
            "{out:?}"
        );
        assert_eq!(x, [1.0, -2.0], "back at the start");

        // The quadratic from (−2, 4) with no force tolerance, under `set`.
        let quad_run = |set: fn(&mut Criteria)| {
            let mut cg = Cg::default();
            cg.criteria.ftol = 0.0;
            set(&mut cg.criteria);
            let out = cg.minimize_objective(&mut Quad, &mut [-2.0, 4.0]).unwrap();
            (out.stop, out.iterations)
        };
        assert_eq!(quad_run(|c| c.max_iterations = 1), (Stop::MaxIterations, 1));
        // E ≥ 1: |ΔE| < 1.9 · ½(E_0 + E_1) holds for any decrease to E_1 > 0.026 E_0.
        assert_eq!(quad_run(|c| c.etol = 1.9), (Stop::EnergyTolerance, 1));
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
