//! The CG line search: a safeguarded Newton–secant search for a zero of the
//! directional derivative `g(α) = dE(x + αh)/dα = −F(x + αh)·h`.
//!
//! Why not LAMMPS's default: its `quadratic` search stops on "linesearch alpha is
//! zero" once energy differences reach rounding (`EMACH = 10⁻⁸`), i.e. it stalls
//! near zero energy. Like LAMMPS's `forcezero`, this search uses the energy only to
//! forbid increases and steers by `g`, which stays accurate down to `E = 0`.
//!
//! Contract (`E₀`, `g₀ < 0` at `α = 0`; every trial is one objective evaluation):
//! - Cap: no coordinate moves by more than `dmax` in one search,
//!   `α_max = dmax / max_k |h_k|` (LAMMPS's `dmax`, default 0.1).
//! - First trial: the Newton step `α₁ = −g₀/κ` with the exact curvature
//!   `κ = hᵀ∇²E h` when the objective supplies it and `κ > 0` (exact for a
//!   quadratic); otherwise `α₁ = α_prev g_prev/g₀` from the previous search
//!   (Nocedal–Wright eq. 3.60), and on the very first search
//!   `α₁ = min(0.1 |E₀|/|g₀|, ½ α_max)` (LAMMPS `forcezero`'s guess). Always
//!   `α₁ ≤ α_max`.
//! - No rise: `E(α) ≤ E₀ + s` with the slack `s = max(10⁻¹⁴|E₀|, 2δE₀)`, `δE₀` the
//!   objective's rounding bound at `x` ([`Objective::energy_resolution`]). Near a
//!   jammed minimum the exact decrease along a search, `≈ ½|F|²/κ`, falls below
//!   the rounding of `E` (for N = 1024 disks at `|F| ≈ 10⁻⁹`: `10⁻¹⁹` against
//!   `10⁻¹⁷`), and a strict test would then reject good steps at random; within the
//!   slack the search steers by `g` alone. (LAMMPS's `forcezero` allows a fixed
//!   rise of `ZERO_ENERGY = 10⁻¹²` between successive trials, per atom under
//!   `thermo_modify norm yes`: far looser at these energies.)
//! - Acceptance of a trial `α`: target energy exactly 0 (when the zero-energy
//!   criterion is on), or no rise together with `|g(α)| ≤ grad_tol·|g₀|`
//!   (default `grad_tol = 0.1`, LAMMPS's `GRAD_TOL`), or `α = α_max` with
//!   `g(α) < 0` and no rise (the allowed step is used up, as in LAMMPS).
//! - Bracketing: a trial with `g > 0` or a rise becomes the upper end
//!   `α_hi`, one with `g < 0` and no increase the lower end `α_lo`. With a sign change
//!   the next trial is the secant root `α_lo + (α_hi − α_lo)(−g_lo)/(g_hi − g_lo)`,
//!   kept 1 % of the bracket away from its ends; after an energy increase without a
//!   sign change it is `α_lo + 0.1(α_hi − α_lo)` (LAMMPS's `ALPHA_FACT`). Without an
//!   upper end the search extrapolates by the secant through the last two lower
//!   points, limited to `[1.5 α, 4 α]` (LAMMPS's `LIMIT_BOOST = 4`) and `α_max`.
//! - Failure: after [`LineSearch::max_trials`] trials or when the bracket is
//!   narrower than `10⁻¹⁴·max(1, max|x|)` in coordinates, the search settles on
//!   `α_lo` if it found one (`α_lo > 0`: no rise and `g < 0` there; re-evaluating
//!   there, one more evaluation) and fails otherwise, restoring `x`.

use super::{dot4, max_abs, Objective};

/// Relative energy slack of the no-rise test.
const RELATIVE_SLACK: f64 = 1e-14;

/// Line-search parameters (module doc).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LineSearch {
    /// Accept when `|g(α)| ≤ grad_tol·|g(0)|`.
    pub grad_tol: f64,
    /// Largest move of any coordinate in one search.
    pub dmax: f64,
    /// Trial limit per search.
    pub max_trials: u32,
    /// Start with the Newton step when the objective supplies a curvature.
    pub newton: bool,
}

impl Default for LineSearch {
    fn default() -> Self {
        Self {
            grad_tol: 0.1,
            dmax: 0.1,
            max_trials: 40,
            newton: true,
        }
    }
}

/// Memory carried from one search to the next (initial-step heuristic).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Memory {
    prev: Option<(f64, f64)>,
}

/// Working buffers of one CG run.
pub(crate) struct Buffers {
    /// Trial point and its force.
    pub xt: Vec<f64>,
    pub ft: Vec<f64>,
    /// Best lower bracket point.
    pub xb: Vec<f64>,
}

impl Buffers {
    pub fn new(n: usize) -> Self {
        Self {
            xt: vec![0.0; n],
            ft: vec![0.0; n],
            xb: vec![0.0; n],
        }
    }
}

/// How a search ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum End {
    /// Moved to a new point (`x`, `f`, energy updated).
    Moved,
    /// No lower energy found; `x`, `f` unchanged.
    Failed,
}

/// Counters shared with the minimiser.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Counts {
    pub evaluations: u64,
    pub curvatures: u64,
}

impl LineSearch {
    /// Validates the parameters.
    pub fn validate(&self) -> crate::Result<()> {
        use crate::Error;
        if !(self.grad_tol > 0.0 && self.grad_tol < 1.0) {
            return Err(Error::param(
                "grad_tol",
                self.grad_tol,
                "must lie in (0, 1)",
            ));
        }
        if !(self.dmax.is_finite() && self.dmax > 0.0) {
            return Err(Error::param(
                "dmax",
                self.dmax,
                "must be finite and positive",
            ));
        }
        if self.max_trials == 0 {
            return Err(Error::param("max_trials", 0, "must be ≥ 1"));
        }
        Ok(())
    }

    /// Searches along `h` from `x` (energy `*e`, force `f`, slope `g0 = −F·h`,
    /// `hmax = max_k |h_k|`). On [`End::Moved`], `x`, `f`, `*e` hold the accepted
    /// point, which is the objective's last evaluated point. `budget` caps the
    /// evaluations of this search.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)] // into the AVX2 build of CG (Cg::run)
    pub(crate) fn search<O: Objective>(
        &self,
        obj: &mut O,
        x: &mut Vec<f64>,
        f: &mut Vec<f64>,
        e: &mut f64,
        h: &[f64],
        g0: f64,
        hmax: f64,
        zero_energy: bool,
        mem: &mut Memory,
        buf: &mut Buffers,
        counts: &mut Counts,
        budget: u64,
    ) -> End {
        let e0 = *e;
        if !(g0 < 0.0) || hmax == 0.0 || budget == 0 {
            return End::Failed;
        }
        let alpha_max = self.dmax / hmax;
        let slack = (RELATIVE_SLACK * e0.abs()).max(2.0 * obj.energy_resolution(e0));
        let mut alpha = f64::NAN;
        if self.newton {
            if let Some(k) = obj.curvature(h) {
                counts.curvatures += 1;
                if k > 0.0 {
                    alpha = -g0 / k;
                }
            }
        }
        if !(alpha > 0.0 && alpha.is_finite()) {
            alpha = match mem.prev {
                Some((a, g)) => a * g / g0,
                None => (0.1 * e0.abs() / -g0).min(0.5 * alpha_max),
            };
        }
        if !(alpha > 0.0 && alpha.is_finite()) {
            alpha = 0.5 * alpha_max;
        }
        alpha = alpha.min(alpha_max);

        let (mut lo_a, mut lo_g) = (0.0, g0);
        let mut hi: Option<(f64, f64)> = None; // (α, g); g NaN after a non-finite trial
        let mut used = 0u64;
        let mut trials = 0u32;
        loop {
            for ((xt, x0), hk) in buf.xt.iter_mut().zip(x.iter()).zip(h) {
                *xt = x0 + alpha * hk;
            }
            let et = obj.evaluate(&buf.xt, &mut buf.ft);
            counts.evaluations += 1;
            used += 1;
            trials += 1;
            // A non-finite force component makes the slope non-finite.
            let gt = -dot4(&buf.ft, h);
            let finite = et.is_finite() && gt.is_finite();
            let no_rise = finite && et <= e0 + slack;
            let accept = finite
                && ((zero_energy && obj.target_energy(et) == 0.0)
                    || (no_rise && gt.abs() <= self.grad_tol * -g0)
                    || (alpha >= alpha_max && gt < 0.0 && no_rise));
            if accept {
                std::mem::swap(x, &mut buf.xt);
                std::mem::swap(f, &mut buf.ft);
                *e = et;
                mem.prev = Some((alpha, g0));
                return End::Moved;
            }
            let prev_lo = (lo_a, lo_g);
            if no_rise && gt < 0.0 {
                lo_a = alpha;
                lo_g = gt;
                buf.xb.copy_from_slice(&buf.xt);
            } else {
                hi = Some((alpha, gt));
            }
            // Next trial.
            alpha = match hi {
                Some((ha, hg)) => {
                    let w = ha - lo_a;
                    if hg > 0.0 {
                        let s = lo_a + w * (-lo_g) / (hg - lo_g);
                        s.clamp(lo_a + 0.01 * w, ha - 0.01 * w)
                    } else {
                        lo_a + 0.1 * w
                    }
                }
                None => {
                    let (pa, pg) = prev_lo;
                    let mut s = if lo_g > pg {
                        lo_a + (lo_a - pa) * (-lo_g) / (lo_g - pg)
                    } else {
                        4.0 * lo_a
                    };
                    s = s.clamp(1.5 * lo_a, 4.0 * lo_a);
                    s.min(alpha_max)
                }
            };
            let narrow = match hi {
                Some((ha, _)) => (ha - lo_a) * hmax <= 1e-14 * max_abs(x).max(1.0),
                None => false,
            };
            if narrow || trials >= self.max_trials || used >= budget || !(alpha > lo_a) {
                if lo_a > 0.0 {
                    // Settle on the best lower point; re-evaluate there so that the
                    // objective's state (contacts, curvature) matches the point.
                    std::mem::swap(x, &mut buf.xb);
                    let en = obj.evaluate(x, f);
                    counts.evaluations += 1;
                    *e = en;
                    mem.prev = Some((lo_a, g0));
                    return End::Moved;
                }
                // Restore the objective's state at x.
                let en = obj.evaluate(x, f);
                counts.evaluations += 1;
                *e = en;
                return End::Failed;
            }
        }
    }
}
