//! Energy minimisation: FIRE 2.0 ([`Fire`]) and Polak–Ribière nonlinear conjugate
//! gradients ([`Cg`]) with a safeguarded Newton–secant line search
//! ([`linesearch`]), both generic over an [`Objective`] and run on the harmonic-disk
//! energy through [`DiskObjective`].
//!
//! Contract shared by both minimisers:
//! - An objective maps a flat coordinate vector `x ∈ ℝⁿ` to its value `E(x)` and
//!   writes the *force* `F = −∇E(x)` (not the gradient) into its second argument.
//!   A closure `FnMut(&[f64], &mut [f64]) -> f64` is an objective.
//! - Stop criteria are explicit ([`Criteria`]) and checked after every accepted
//!   move (for FIRE: every step; for CG: every line search), in this order:
//!   1. a non-finite energy or force: [`Stop::Diverged`];
//!   2. `E = 0` exactly ([`Criteria::zero_energy`], on by default): for the disk
//!      energy, no overlapping pair is left — below jamming this is the minimum.
//!      Judged on the target energy ([`Objective::target_energy`]): the QS
//!      protocol minimises the disk energy with radii inflated by a relative margin
//!      `ε` (default 10⁻⁹, [`DiskObjective::with_margin`]) and stops when the
//!      *true* energy is exactly zero; a run that ends otherwise continues on the
//!      true energy ([`Objective::drop_surrogate`]), so above jamming the result is
//!      a force-balanced state of the true energy;
//!   3. force tolerance `‖F‖ < ftol` in the norm [`Criteria::force_norm`]:
//!      [`ForceNorm::Two`] is the 2-norm of the global 2N-vector (LAMMPS's default
//!      `min_modify norm two`), [`ForceNorm::Max`] is `max_i |F_i|` over particles
//!      (Euclidean length of each particle's 2-vector; jamflow's historical FIRE
//!      criterion);
//!   4. energy tolerance (CG only, LAMMPS's rule):
//!      `|E_k − E_{k−1}| < etol · ½(|E_k| + |E_{k−1}| + 10⁻⁸)` between successive
//!      iterations; `etol = 0` disables it;
//!   5. evaluation limit: `evaluations ≥ max_evaluations`;
//!   6. iteration limit: `iterations ≥ max_iterations`.
//!
//!   CG can additionally end on [`Stop::LineSearchFailed`] (no decrease along the
//!   steepest-descent direction either). The reason is returned in [`Outcome`] and
//!   never swallowed: callers record it or reject the result.
//! - The rounding floor, [`Stop::RoundingFloor`]: an `ftol` below the rounding
//!   noise of the force itself cannot be met (the noise grows with N and the
//!   coordinates' magnitude). The noise is *measured*, not modelled: for an
//!   objective with an exact symmetry ([`Objective::force_noise`]; the disk
//!   energy is invariant under a uniform translation) `δF = F(x′) − F(x)` at
//!   the symmetric copy `x′` of `x` is pure rounding. It is sampled only when a
//!   run stalls: when a CG line search fails, and when `‖F‖` (criterion 3's
//!   norm) has set no new minimum for 1000 iterations (CG: line searches, FIRE:
//!   steps). If then the smallest `‖F‖` of the run
//!   is `≤ 10‖δF‖`, the run returns to that point and stops on
//!   [`Stop::RoundingFloor`]: the force is zero to within its own rounding, the
//!   point is a minimum to the precision the arithmetic allows. (At the floor
//!   the search steers by noise, and within the energy slack of the line search
//!   `‖F‖` can drift far above its best: N = 1024 at `ftol = 10⁻¹³` went from
//!   `1.4·10⁻¹³` to `4·10⁻⁸` in 2·10⁵ evaluations before this rule.) Otherwise
//!   it goes on (a failed line search then ends on [`Stop::LineSearchFailed`]).
//!   A stall far above the noise — a slow, ill-conditioned but productive
//!   minimisation — is never cut short. A sample and the return cost at most
//!   [`FLOOR_SAMPLE_EVALUATIONS`] + 1 evaluations (counted; none is taken when
//!   the budget has fewer left).
//! - Converged means [`Stop::ZeroEnergy`], [`Stop::ForceTolerance`],
//!   [`Stop::EnergyTolerance`] or [`Stop::RoundingFloor`] (see
//!   [`Stop::converged`]).
//!
//! Differences from LAMMPS (read, not copied: `min_cg.cpp`, `min_linesearch.cpp`):
//! LAMMPS normalises the energy per atom under `thermo_modify norm yes` (the `lj`
//! default), which changes what its `etol`, `EMACH` and `ZERO_ENERGY` thresholds
//! mean; jamflow always uses the total energy. LAMMPS counts `3N` degrees of freedom
//! in 2D (z is zeroed by `fix enforce2d`); jamflow counts `2N`, which sets the CG
//! restart period. LAMMPS has no `E = 0` criterion: at `E = 0` its line search ends
//! on "forces are zero".

pub mod cg;
pub mod disk;
pub mod fire;
mod frozen;
pub mod linesearch;

pub use cg::Cg;
pub use disk::DiskObjective;
pub use fire::{Fire, PROGRESS_EVERY, STABLE_DT0};
pub use linesearch::LineSearch;

/// Why a minimisation stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Stop {
    /// The energy is exactly zero (no overlaps).
    ZeroEnergy,
    /// `‖F‖ < ftol` in the chosen norm.
    ForceTolerance,
    /// The relative energy change of one CG iteration fell below `etol`.
    EnergyTolerance,
    /// The evaluation limit was reached without meeting a criterion.
    MaxEvaluations,
    /// The iteration limit was reached without meeting a criterion.
    MaxIterations,
    /// The CG line search found no lower energy, even along steepest descent.
    LineSearchFailed,
    /// The run stalled with `‖F‖` within its measured rounding noise (module doc).
    RoundingFloor,
    /// A non-finite energy or force appeared.
    Diverged,
}

impl Stop {
    /// Whether the stop means the minimum was reached.
    pub fn converged(self) -> bool {
        matches!(
            self,
            Stop::ZeroEnergy | Stop::ForceTolerance | Stop::EnergyTolerance | Stop::RoundingFloor
        )
    }

    /// A stable snake_case name (CSV and JSON output).
    pub fn as_str(self) -> &'static str {
        match self {
            Stop::ZeroEnergy => "zero_energy",
            Stop::ForceTolerance => "force_tolerance",
            Stop::EnergyTolerance => "energy_tolerance",
            Stop::MaxEvaluations => "max_evaluations",
            Stop::MaxIterations => "max_iterations",
            Stop::LineSearchFailed => "line_search_failed",
            Stop::RoundingFloor => "rounding_floor",
            Stop::Diverged => "diverged",
        }
    }

    /// Every variant, in declaration order.
    pub const ALL: [Stop; 8] = [
        Stop::ZeroEnergy,
        Stop::ForceTolerance,
        Stop::EnergyTolerance,
        Stop::MaxEvaluations,
        Stop::MaxIterations,
        Stop::LineSearchFailed,
        Stop::RoundingFloor,
        Stop::Diverged,
    ];
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The norm a force tolerance is measured in (module doc, criterion 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ForceNorm {
    /// `‖F‖₂ = (Σ_k F_k²)^½` over all `2N` components (LAMMPS `norm two`).
    Two,
    /// `max_i |F_i|`, `|F_i|` the Euclidean length of particle `i`'s force.
    Max,
}

/// Explicit stop criteria (module doc for their order and meaning).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Criteria {
    /// Stop when `E = 0` exactly.
    pub zero_energy: bool,
    /// Force tolerance (`0` disables).
    pub ftol: f64,
    /// Norm of the force tolerance.
    pub force_norm: ForceNorm,
    /// Relative energy tolerance of CG (`0` disables; FIRE ignores it).
    pub etol: f64,
    /// Iteration limit.
    pub max_iterations: u64,
    /// Limit on objective evaluations.
    pub max_evaluations: u64,
}

impl Criteria {
    /// Validates the tolerances.
    pub fn validate(&self) -> crate::Result<()> {
        use crate::Error;
        if !(self.ftol.is_finite() && self.ftol >= 0.0) {
            return Err(Error::param("ftol", self.ftol, "must be finite and ≥ 0"));
        }
        if !(self.etol.is_finite() && self.etol >= 0.0) {
            return Err(Error::param("etol", self.etol, "must be finite and ≥ 0"));
        }
        // The first evaluation is always made (it decides E = 0 and the force
        // tolerance), so a limit of 0 would silently act as 1.
        if self.max_evaluations == 0 {
            return Err(Error::param("max_evaluations", 0, "must be ≥ 1"));
        }
        if self.max_iterations == 0 {
            return Err(Error::param("max_iterations", 0, "must be ≥ 1"));
        }
        Ok(())
    }

    /// The force norm of `f` in [`Criteria::force_norm`].
    pub fn norm(&self, f: &[f64]) -> f64 {
        match self.force_norm {
            ForceNorm::Two => dot2(f, f).sqrt(),
            ForceNorm::Max => max_pair_norm(f),
        }
    }

    /// Like [`Criteria::norm`], reusing `ff = F·F` for the 2-norm.
    pub(crate) fn norm_with(&self, f: &[f64], ff: f64) -> f64 {
        match self.force_norm {
            ForceNorm::Two => ff.sqrt(),
            ForceNorm::Max => max_pair_norm(f),
        }
    }
}

/// Outcome of a minimisation.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Outcome {
    /// Why it stopped.
    pub stop: Stop,
    /// Iterations taken (FIRE: MD steps; CG: line searches).
    pub iterations: u64,
    /// Objective (energy + force) evaluations.
    pub evaluations: u64,
    /// Final energy.
    pub energy: f64,
    /// Final `max_i |F_i|` (per-particle Euclidean length) of the force the
    /// minimiser saw last (a surrogate's, if it stopped on one).
    pub max_force: f64,
    /// Final `‖F‖₂` over all components (same force).
    pub force_norm: f64,
    /// Second directional derivatives requested by the line search (CG).
    pub curvatures: u64,
}

/// Something to minimise: `E(x)` and the force `F = −∇E(x)`.
pub trait Objective {
    /// Evaluates `E(x)` and writes `F = −∇E(x)` into `force` (same length as `x`).
    fn evaluate(&mut self, x: &[f64], force: &mut [f64]) -> f64;

    /// Second directional derivative `hᵀ ∇²E h` at the point of the last
    /// [`Objective::evaluate`] call, if the objective can supply it (the line search
    /// then starts with a Newton step). Default: not available.
    fn curvature(&mut self, _h: &[f64]) -> Option<f64> {
        None
    }

    /// The *target* energy at the last evaluated point, given the value `energy`
    /// that [`Objective::evaluate`] returned. They differ only for an objective that
    /// minimises a surrogate (see [`Objective::drop_surrogate`]). Default: `energy`.
    fn target_energy(&self, energy: f64) -> f64 {
        energy
    }

    /// Switches a surrogate off, so that [`Objective::evaluate`] returns the target
    /// itself from now on; returns whether there was one. Default: none.
    ///
    /// A minimiser first runs on the surrogate and stops there as soon as the
    /// target energy is exactly zero; if the surrogate run ends any other way it
    /// calls this and continues on the target (criterion 2 of the module doc is
    /// always judged on the target energy).
    fn drop_surrogate(&mut self) -> bool {
        false
    }

    /// A bound on the rounding error of the value [`Objective::evaluate`] returned
    /// at the last evaluated point (`energy`): two points whose exact energies are
    /// equal may evaluate up to twice this apart. The CG line search tolerates an
    /// energy rise of that size ([`linesearch`]), so that it steers by the slope
    /// once the true energy differences along a search are below rounding.
    /// Default: `0` (the search's relative slack `10⁻¹⁴|E|` alone).
    fn energy_resolution(&self, _energy: f64) -> f64 {
        0.0
    }

    /// A measured sample of the force's rounding noise at `x`, the point of the
    /// last [`Objective::evaluate`] call, whose force was `force`: writes
    /// `F(x′) − F(x)` into `delta` for a point `x′` where the *exact* force equals
    /// the one at `x` (a symmetric copy), and returns the evaluations it spent (at
    /// most [`FLOOR_SAMPLE_EVALUATIONS`]). It must leave the objective exactly as
    /// `x`'s evaluation left it (what follows is then bit for bit the same as
    /// without the sample). `None` (the default): no such symmetry, the
    /// rounding-floor rule is off (module doc).
    fn force_noise(&mut self, _x: &[f64], _force: &[f64], _delta: &mut [f64]) -> Option<u64> {
        None
    }
}

/// The most evaluations one rounding-noise sample ([`Objective::force_noise`])
/// may spend (the disk energy: one pair sum at the copy).
pub const FLOOR_SAMPLE_EVALUATIONS: u64 = 1;

/// `‖F‖ ≤ FLOOR_FACTOR · ‖δF‖` is the rounding floor (module doc). `δF` is the
/// difference of two independent roundings, `√2` times one of them. Where the
/// minimisers stall, measured (2026-12-17, φ = 0.86): `‖F‖/‖δF‖` = 1.4–1.7
/// (CG, N = 1024), 1.4 (FIRE, N = 256), 4.5 (CG, N = 16384, where noisy
/// directions cannot resolve the softest modes); 10 leaves room above that.
const FLOOR_FACTOR: f64 = 10.0;

/// The stall detector of the rounding-floor rule (module doc), keeping the
/// point of the smallest `‖F‖` seen.
#[derive(Clone, Debug)]
pub(crate) struct FloorWatch {
    best: f64,
    x_best: Vec<f64>,
    since: u64,
}

/// Iterations without a new minimum of `‖F‖` that make a stall (module doc).
const PATIENCE: u64 = 1000;

impl FloorWatch {
    pub(crate) fn new() -> Self {
        Self {
            best: f64::INFINITY,
            x_best: Vec::new(),
            since: 0,
        }
    }

    /// Records `‖F‖` at the point `x` an iteration reached; true when no new
    /// minimum was set for [`PATIENCE`] iterations (the count then starts again).
    pub(crate) fn stalled(&mut self, norm: f64, x: &[f64]) -> bool {
        if norm < self.best {
            self.best = norm;
            self.x_best.clear();
            self.x_best.extend_from_slice(x);
            self.since = 0;
            return false;
        }
        self.since += 1;
        if self.since >= PATIENCE {
            self.since = 0;
            return true;
        }
        false
    }

    /// At a stall at `x` (the last evaluated point, force `f`, objective value
    /// `e`): samples the rounding noise `δF` there ([`Objective::force_noise`])
    /// and, when the smallest recorded norm is within `FLOOR_FACTOR ‖δF‖`, moves
    /// `x`, `f`, `e` to that point (re-evaluated: the objective's state is then
    /// that point's) and returns true. Without a sample (no symmetry, or at most
    /// [`FLOOR_SAMPLE_EVALUATIONS`] evaluations left below `crit.max_evaluations`)
    /// nothing changes. Evaluations spent are added to `evaluations`.
    pub(crate) fn settle<O: Objective>(
        &self,
        obj: &mut O,
        crit: &Criteria,
        x: &mut [f64],
        f: &mut [f64],
        e: &mut f64,
        evaluations: &mut u64,
    ) -> bool {
        if crit.max_evaluations.saturating_sub(*evaluations) <= FLOOR_SAMPLE_EVALUATIONS {
            return false;
        }
        let mut delta = vec![0.0; x.len()];
        let Some(spent) = obj.force_noise(x, f, &mut delta) else {
            return false;
        };
        *evaluations += spent;
        if !(self.best <= FLOOR_FACTOR * crit.norm(&delta)) {
            return false;
        }
        if self.x_best.len() == x.len() && self.x_best != x {
            x.copy_from_slice(&self.x_best);
            *e = obj.evaluate(x, f);
            *evaluations += 1;
        }
        true
    }
}

/// The rounding bound of [`Objective::energy_resolution`] for a pair energy
/// `E = Σ_c ε t_c²`, `t_c = 1 − r_c/σ_c`, over `n_c` contacts, with coordinates
/// (and image shifts) of magnitude at most `x_max` and `σ_c ≥ σ_min`:
///
/// each separation `d = x_i − x_j − s` is rounded by at most `u(2x_max + σ)`
/// (`u = 2⁻⁵³`), so `t` by at most `u(2x_max/σ_min + 4)` with the square root
/// and the division, and `ε t²` by `2εt` times that plus `2uεt²`; summing the
/// contacts one by one adds at most `n_c u E`. With `Σ_c t_c ≤ √(n_c E/ε)`
/// (Cauchy–Schwarz):
///
/// `δE ≤ u [2(2x_max/σ_min + 4)√(ε n_c E) + (n_c + 2) E]`.
pub fn pair_energy_resolution(
    energy: f64,
    eps: f64,
    n_c: usize,
    x_max: f64,
    sigma_min: f64,
) -> f64 {
    let u = f64::EPSILON / 2.0;
    let n = n_c as f64;
    let e = energy.abs();
    u * (2.0 * (2.0 * x_max / sigma_min + 4.0) * (eps * n * e).sqrt() + (n + 2.0) * e)
}

impl<F: FnMut(&[f64], &mut [f64]) -> f64> Objective for F {
    fn evaluate(&mut self, x: &[f64], force: &mut [f64]) -> f64 {
        self(x, force)
    }
}

/// `Σ_k a_k b_k`, summed per coordinate pair `(a_{2i} b_{2i} + a_{2i+1} b_{2i+1})`
/// in particle order — the same rounding as `Σ_i a_i·b_i` over 2-vectors, which
/// keeps the flat minimisers bit-identical to the particle-wise ones.
#[inline]
pub(crate) fn dot2(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let mut s = 0.0;
    let mut ca = a.chunks_exact(2);
    let mut cb = b.chunks_exact(2);
    for (x, y) in (&mut ca).zip(&mut cb) {
        s += x[0] * y[0] + x[1] * y[1];
    }
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s += x * y;
    }
    s
}

/// `Σ_k a_k b_k` with four partial sums (faster; rounding differs from [`dot2`]).
#[inline]
pub(crate) fn dot4(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let mut s = [0.0; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        t += x * y;
    }
    t
}

/// `max_i (a_{2i}² + a_{2i+1}²)^½` (a trailing odd component counts alone).
#[inline]
pub(crate) fn max_pair_norm(a: &[f64]) -> f64 {
    let mut m = [0.0f64; 2];
    let mut c = a.chunks_exact(4);
    for x in &mut c {
        for k in 0..2 {
            let v = x[2 * k] * x[2 * k] + x[2 * k + 1] * x[2 * k + 1];
            m[k] = if v > m[k] { v } else { m[k] };
        }
    }
    let mut t = m[0].max(m[1]);
    let mut r = c.remainder().chunks_exact(2);
    for x in &mut r {
        t = t.max(x[0] * x[0] + x[1] * x[1]);
    }
    for x in r.remainder() {
        t = t.max(x * x);
    }
    t.sqrt()
}

/// `max_i |a_i − b_i|` over the 2-vectors `(a_{2i}, a_{2i+1})`, over two
/// independent lanes (a trailing odd component counts alone); NaN if any
/// component of `a` or `b` is NaN.
#[inline]
pub(crate) fn max_pair_distance(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let mut m = [0.0f64; 2];
    // |d|² is NaN iff a component of d is (squares are never −∞): an OR of
    // compares, no loop-carried add.
    let mut nan = false;
    let (mut ca, mut cb) = (a.chunks_exact(4), b.chunks_exact(4));
    for (x, y) in (&mut ca).zip(&mut cb) {
        for k in 0..2 {
            let (dx, dy) = (x[2 * k] - y[2 * k], x[2 * k + 1] - y[2 * k + 1]);
            let v = dx * dx + dy * dy;
            nan |= v.is_nan();
            m[k] = if v > m[k] { v } else { m[k] };
        }
    }
    let mut t = m[0].max(m[1]);
    for (x, y) in ca.remainder().chunks(2).zip(cb.remainder().chunks(2)) {
        let v: f64 = x.iter().zip(y).map(|(p, q)| (p - q) * (p - q)).sum();
        nan |= v.is_nan();
        t = t.max(v);
    }
    if nan {
        f64::NAN
    } else {
        t.sqrt()
    }
}

/// `max_k |a_k|` (NaN components are ignored, as by `f64::max`), over four
/// independent lanes.
#[inline]
pub(crate) fn max_abs(a: &[f64]) -> f64 {
    let mut m = [0.0f64; 4];
    let mut c = a.chunks_exact(4);
    for x in &mut c {
        for k in 0..4 {
            let v = x[k].abs();
            m[k] = if v > m[k] { v } else { m[k] };
        }
    }
    let mut t = m[0].max(m[1]).max(m[2].max(m[3]));
    for x in c.remainder() {
        t = t.max(x.abs());
    }
    t
}

/// The CG direction update in one pass: `g ← F`, `h ← F + β h`; returns `(F·h,
/// max_k |h_k|)`, summed and maximised over four lanes (the order of [`dot4`]).
#[inline(always)] // into the AVX2 build of CG (Cg::run)
pub(crate) fn new_direction(h: &mut [f64], g: &mut [f64], f: &[f64], beta: f64) -> (f64, f64) {
    assert!(h.len() == f.len() && g.len() == f.len());
    let (mut s, mut m) = ([0.0f64; 4], [0.0f64; 4]);
    let tail = f.len() - f.len() % 4;
    for ((h4, g4), f4) in h
        .chunks_exact_mut(4)
        .zip(g.chunks_exact_mut(4))
        .zip(f.chunks_exact(4))
    {
        for k in 0..4 {
            g4[k] = f4[k];
            let v = f4[k] + beta * h4[k];
            h4[k] = v;
            s[k] += f4[k] * v;
            let a = v.abs();
            m[k] = if a > m[k] { a } else { m[k] };
        }
    }
    let mut fh = (s[0] + s[1]) + (s[2] + s[3]);
    let mut hm = m[0].max(m[1]).max(m[2].max(m[3]));
    for k in tail..f.len() {
        g[k] = f[k];
        h[k] = f[k] + beta * h[k];
        fh += f[k] * h[k];
        hm = hm.max(h[k].abs());
    }
    (fh, hm)
}

/// Whether every component is finite.
#[inline]
pub(crate) fn all_finite(a: &[f64]) -> bool {
    a.iter().all(|x| x.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairwise_dot_matches_vec2_rounding() {
        use crate::geometry::Vec2;
        let a: Vec<f64> = (0..10).map(|k| (k as f64 * 0.37).sin() * 1e3).collect();
        let b: Vec<f64> = (0..10).map(|k| (k as f64 * 1.1).cos() * 1e-3).collect();
        let va: Vec<Vec2> = a.chunks(2).map(|c| Vec2::new(c[0], c[1])).collect();
        let vb: Vec<Vec2> = b.chunks(2).map(|c| Vec2::new(c[0], c[1])).collect();
        let s: f64 = va.iter().zip(&vb).map(|(x, y)| x.dot(y)).sum();
        assert_eq!(dot2(&a, &b).to_bits(), s.to_bits());
        let m = va
            .iter()
            .map(|x| x.norm_squared())
            .fold(0.0, f64::max)
            .sqrt();
        assert_eq!(max_pair_norm(&a), m);
    }

    #[test]
    fn lane_reductions_match_the_plain_loops() {
        for n in [0usize, 1, 2, 3, 4, 5, 7, 8, 9, 2048, 2051] {
            let f: Vec<f64> = (0..n).map(|k| ((k * 37 % 11) as f64 - 5.0) * 0.3).collect();
            let h0: Vec<f64> = (0..n).map(|k| ((k * 13 % 7) as f64 - 3.0) * 0.7).collect();
            let beta = 0.37;
            let (mut h, mut g) = (h0.clone(), vec![0.0; n]);
            let (fh, hm) = new_direction(&mut h, &mut g, &f, beta);
            let want: Vec<f64> = f.iter().zip(&h0).map(|(f, h)| f + beta * h).collect();
            assert_eq!(h, want);
            assert_eq!(g, f);
            let dot: f64 = f.iter().zip(&want).map(|(a, b)| a * b).sum();
            assert!((fh - dot).abs() <= 1e-12 * (1.0 + dot.abs()), "n {n}");
            assert_eq!(hm, want.iter().fold(0.0f64, |m, x| m.max(x.abs())));
            assert_eq!(max_abs(&f), f.iter().fold(0.0f64, |m, x| m.max(x.abs())));
            let mut m: f64 = 0.0;
            for c in f.chunks(2) {
                m = m.max(c.iter().map(|x| x * x).sum());
            }
            assert_eq!(max_pair_norm(&f), m.sqrt(), "n {n}");
            let diff: Vec<f64> = f.iter().zip(&h0).map(|(a, b)| a - b).collect();
            assert_eq!(max_pair_distance(&f, &h0), max_pair_norm(&diff), "n {n}");
            if n > 0 {
                let mut g = f.clone();
                g[n - 1] = f64::NAN;
                assert!(max_pair_distance(&g, &h0).is_nan(), "n {n}");
            }
        }
    }

    /// `E = ½|x|²` with a deterministic rounding-like noise of size `1e-10` on
    /// every force component (a hash of the bits of `x` and a salt); the
    /// "symmetric copy" of [`Objective::force_noise`] is `x` itself with another
    /// salt. With `symmetric = false` it has no symmetry (the default `None`).
    struct Noisy {
        salt: u64,
        symmetric: bool,
    }

    impl Noisy {
        fn force(&self, x: &[f64], f: &mut [f64], salt: u64) -> f64 {
            let mut h = salt.wrapping_mul(0x9e37_79b9_7f4a_7c15);
            for v in x {
                h = (h ^ v.to_bits()).wrapping_mul(0x1000_0000_01b3);
            }
            let mut e = 0.0;
            for (k, (xk, fk)) in x.iter().zip(f.iter_mut()).enumerate() {
                let r = h.wrapping_add(k as u64).wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
                let noise = (r as f64 / (1u64 << 53) as f64 - 0.5) * 2e-10;
                *fk = -xk + noise;
                e += 0.5 * xk * xk;
            }
            e
        }
    }

    impl Objective for Noisy {
        fn evaluate(&mut self, x: &[f64], f: &mut [f64]) -> f64 {
            self.force(x, f, self.salt)
        }
        fn force_noise(&mut self, x: &[f64], f: &[f64], delta: &mut [f64]) -> Option<u64> {
            if !self.symmetric {
                return None;
            }
            self.force(x, delta, self.salt + 1);
            for (d, fk) in delta.iter_mut().zip(f) {
                *d -= fk;
            }
            Some(1)
        }
    }

    #[test]
    fn the_rounding_floor_stops_a_stalled_run_only_with_a_noise_sample() {
        let n = 64;
        let x0: Vec<f64> = (0..n).map(|k| ((k * 7 % 13) as f64 - 6.0) * 0.1).collect();
        let floor = 1e-10 * (n as f64 / 3.0).sqrt(); // ‖noise‖₂ of one evaluation
        let budget = 20_000;
        for symmetric in [true, false] {
            let mut cg = Cg::default();
            cg.criteria.ftol = 0.0;
            cg.criteria.max_evaluations = budget;
            cg.criteria.max_iterations = budget;
            let fire = Fire {
                ftol: 0.0,
                force_norm: ForceNorm::Two,
                max_evaluations: budget,
                max_iterations: budget,
                ..Fire::default()
            };
            for which in ["CG", "FIRE"] {
                let mut obj = Noisy { salt: 1, symmetric };
                let mut x = x0.clone();
                let out = match which {
                    "CG" => cg.minimize_objective(&mut obj, &mut x),
                    _ => fire.minimize_objective(&mut obj, &mut x),
                }
                .unwrap();
                eprintln!("{which}, symmetric {symmetric}: {out:?}");
                if symmetric {
                    assert_eq!(out.stop, Stop::RoundingFloor, "{which}: {out:?}");
                    assert!(out.evaluations < budget / 2, "{which}: {out:?}");
                    // It returned to its best point: within the rule's factor of
                    // the noise, and x agrees with the force it reports.
                    assert!(out.force_norm <= FLOOR_FACTOR * 2f64.sqrt() * floor);
                    let mut f = vec![0.0; n];
                    obj.evaluate(&x, &mut f);
                    assert_eq!(dot2(&f, &f).sqrt(), out.force_norm, "{which}");
                } else {
                    assert!(
                        matches!(
                            out.stop,
                            Stop::MaxEvaluations | Stop::MaxIterations | Stop::LineSearchFailed
                        ),
                        "{which}: {out:?}"
                    );
                }
            }
        }
        // A stall far above the noise is not cut short: the watch reports the
        // stall, the sample refuses it.
        let mut w = FloorWatch::new();
        let x = vec![1.0; 4];
        assert!(!w.stalled(1.0, &x));
        assert!((0..999).all(|_| !w.stalled(2.0, &x)));
        assert!(w.stalled(2.0, &x), "after PATIENCE iterations");
        let crit = Cg::default().criteria;
        let (mut xm, mut f, mut e, mut ev) = (x.clone(), vec![0.0; 4], 0.0, 0);
        let mut obj = Noisy {
            salt: 3,
            symmetric: true,
        };
        e = obj.evaluate(&xm, &mut f).max(e);
        assert!(!w.settle(&mut obj, &crit, &mut xm, &mut f, &mut e, &mut ev));
        assert_eq!((ev, xm), (1, x), "one sample spent, nothing moved");
    }

    #[test]
    fn stop_names_are_distinct() {
        let names: std::collections::HashSet<_> = Stop::ALL.iter().map(|s| s.as_str()).collect();
        assert_eq!(names.len(), Stop::ALL.len());
        assert!(Stop::ZeroEnergy.converged() && !Stop::MaxIterations.converged());
    }
}
