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
//! - Converged means [`Stop::ZeroEnergy`], [`Stop::ForceTolerance`] or
//!   [`Stop::EnergyTolerance`] (see [`Stop::converged`]).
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
pub use fire::Fire;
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
    /// A non-finite energy or force appeared.
    Diverged,
}

impl Stop {
    /// Whether the stop means the minimum was reached.
    pub fn converged(self) -> bool {
        matches!(
            self,
            Stop::ZeroEnergy | Stop::ForceTolerance | Stop::EnergyTolerance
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
            Stop::Diverged => "diverged",
        }
    }

    /// Every variant, in declaration order.
    pub const ALL: [Stop; 7] = [
        Stop::ZeroEnergy,
        Stop::ForceTolerance,
        Stop::EnergyTolerance,
        Stop::MaxEvaluations,
        Stop::MaxIterations,
        Stop::LineSearchFailed,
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

    #[test]
    fn stop_names_are_distinct() {
        let names: std::collections::HashSet<_> = Stop::ALL.iter().map(|s| s.as_str()).collect();
        assert_eq!(names.len(), Stop::ALL.len());
        assert!(Stop::ZeroEnergy.converged() && !Stop::MaxIterations.converged());
    }
}
