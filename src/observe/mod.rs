//! Observables of a sheared MD run: the per-step [`Sample`] (stress, pressure
//! tensor, dissipation Γ, energies, Z), streaming block averages with error bars,
//! the histogram of `Δ_y = c_y/γ̇`, and the steady-state [`Summary`] (η, ⟨σ⟩, ⟨Γ⟩,
//! Z, ⟨Δ_y²⟩, ⟨|Δ|^(1+ν)⟩, the energy ledger).
//!
//! Contract (DESIGN §2; `A = L²`, `m = 1`, `c_i = v_i − γ̇ y_i x̂`):
//! - Pressure tensor `P_ab = (1/A)[Σ_i c_ia c_ib + W_ab]`, `W_ab = Σ_pairs d_a f_b`
//!   with the LF dissipative pair forces included (LAMMPS's virial). Shear stress
//!   `σ = −P_xy = σ_el + σ_kin`, `σ_el = −W_xy/A`, `σ_kin = −(1/A) Σ c_x c_y`.
//! - A sample is taken at the end of a step: positions `x(t+dt)`, velocities
//!   `v(t+dt)`, the virial and energy of the force evaluation of that step (box of
//!   the previous step, `force_strain`), and the dissipative forces as applied
//!   (computed with `v(t+dt/2)`).
//! - Dissipated power per area, [`Sample::dissipation`] (Γ): the power of the
//!   dissipative forces *as applied* against the sampled relative velocities,
//!   drag `Γ = −(1/A) Σ_i c_i·F^d_i`, LF `Γ = −(1/A) Σ_pairs v_ij·f^d_ij`. With
//!   forces evaluated at the sampled velocities these are DESIGN's
//!   `(ζ/A) Σ|c_i|^(1+ν)` and `(ζ/A) Σ_damped (r̂·v_ij)²` (the pairs with gap below
//!   the LF gap, the contacts when it is 0); the formula values at
//!   the velocities the forces saw are [`Sample::dissipation_formula`]. The two
//!   differ by `O(dt)`. The applied power is the one that makes the discrete
//!   energy balance close at second order (see [`crate::dynamics::Ledger`]), and
//!   therefore the one with `⟨σ⟩γ̇ = ⟨Γ⟩` in steady state.
//! - Steady state: from the first step with `|γ − γ_start| ≥ transient_strain`
//!   on. Scalar observables are accumulated every step; the per-particle ones
//!   (`P(Δ_y)`, `⟨Δ_y²⟩`, `⟨|Δ|^(1+ν)⟩`, 2D `Δ = c/γ̇`) every `every` steps.
//! - Error bars ([`BlockAverage`]): Flyvbjerg–Petersen blocking, streamed. Level `k`
//!   holds the means of consecutive blocks of `2^k` values; its standard error is
//!   `s_k/√(n_k)`. The reported error is the largest over all levels with at least
//!   [`MIN_BLOCKS`] = 16 blocks (the plateau of a correlated series, taken
//!   conservatively; each level's estimate has a relative uncertainty
//!   `≈ 1/√(2(n_k−1)) ≤ 18 %`). With fewer than 16 values, level 0 alone
//!   (`NaN` below 2 values). The summary also lists the blocking curve of `σ`
//!   down to 4 blocks (`shear_stress_blocking`): an error still rising below 16
//!   blocks means the run is short for its correlation time and the error bar a
//!   lower bound (seen for LF near jamming, where single runs are dominated by
//!   rare collision bursts; `tests/md_lammps_stats.rs`). No automatic
//!   "converged" flag: the optimal-block rule of Wolff and Lee et al. (smallest
//!   `B = 2^k` with `B³ > 2n (s_k/s_0)⁴`, as in pyblock) was tried on jamflow's
//!   per-step σ and rejected. For ν = 1 at φ = 0.82, γ̇ = 3·10⁻⁴ (N = 256, strain
//!   7 averaged) it picks 14 blocks with the plateau's error (0.97×), but for
//!   the bursty LF run at γ̇ = 10⁻⁶ (strain 0.7 averaged) it picks 427 blocks
//!   with 0.38× the 16-block error while the curve still rises by 1.3× and 1.7×
//!   at 13 and 6 blocks: it would have certified the worst error bar.
//! - `P(Δ_y)`: fixed linear bins, by default 1000 bins of width 0.1 on
//!   `[−50, 50)`, with under- and overflow counts (a NaN counts as underflow); the
//!   density is `count/(total·width)` with `total` including the outliers. Not
//!   defined at `γ̇ = 0` (nothing is histogrammed). Kept in blocks of
//!   consecutive samples ([`BlockedHistogram`], one sample per observed step)
//!   for jackknife errors of statistics of P(Δ_y).
//! - Viscosity `η = ⟨σ⟩/γ̇^ν` (`ν` of the drag; 1 for LF), `η_err = σ_err/|γ̇|^ν`;
//!   for `γ̇ < 0`, `γ̇^ν ≡ −|γ̇|^ν`.

mod histogram;
pub use histogram::{BlockedHistogram, Histogram, HistogramSpec, HISTOGRAM_BLOCKS};

use crate::dynamics::{Dissipation, Md};
use nalgebra::Matrix2;
use serde::{Deserialize, Serialize};

/// One sampled state (raw sums; the derived observables are methods).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Step number.
    pub step: u64,
    /// Time `step·dt`.
    pub time: f64,
    /// Accumulated strain of the box after the step.
    pub strain: f64,
    /// Strain of the box the step's forces were evaluated in.
    pub force_strain: f64,
    /// Number of particles.
    pub n: usize,
    /// Area `A = L²`.
    pub area: f64,
    /// Shear rate γ̇.
    pub rate: f64,
    /// Potential energy `U`.
    pub energy: f64,
    /// Peculiar kinetic energy `K_pec = Σ ½|c_i|²`.
    pub kinetic: f64,
    /// Virial `[W_xx, W_xy, W_yy]` (conservative + LF dissipative pair forces).
    pub virial: [f64; 3],
    /// LF dissipative part of `W_xy`.
    pub virial_diss_xy: f64,
    /// Kinetic tensor `[Σ c_x², Σ c_x c_y, Σ c_y²]`.
    pub kinetic_tensor: [f64; 3],
    /// Γ: power of the applied dissipative forces per area (module doc).
    pub dissipation: f64,
    /// DESIGN's Γ formula at the velocities the dissipative forces saw.
    pub dissipation_formula: f64,
    /// Overlapping pairs.
    pub contacts: u64,
    /// LF: pairs the damping acted on (surface gap below the LF gap; the
    /// contacts when it is 0); 0 for the other models.
    pub damped_pairs: u64,
    /// Largest `1 − r/σ`.
    pub max_overlap: f64,
}

impl Sample {
    /// Elastic (virial) shear stress `σ_el = −W_xy/A`.
    pub fn sigma_el(&self) -> f64 {
        -self.virial[1] / self.area
    }
    /// LF dissipative part of `σ_el`.
    pub fn sigma_diss(&self) -> f64 {
        -self.virial_diss_xy / self.area
    }
    /// Kinetic shear stress `σ_kin = −(1/A) Σ c_x c_y`.
    pub fn sigma_kin(&self) -> f64 {
        -self.kinetic_tensor[1] / self.area
    }
    /// Total shear stress `σ = σ_el + σ_kin`.
    pub fn sigma(&self) -> f64 {
        self.sigma_el() + self.sigma_kin()
    }
    /// Pressure tensor `P = (K + W)/A` (kinetic with peculiar velocities).
    pub fn pressure(&self) -> Matrix2<f64> {
        let (k, w) = (self.kinetic_tensor, self.virial);
        Matrix2::new(k[0] + w[0], k[1] + w[1], k[1] + w[1], k[2] + w[2]) / self.area
    }
    /// Virial part of the pressure tensor `W/A`.
    pub fn pressure_virial(&self) -> Matrix2<f64> {
        let w = self.virial;
        Matrix2::new(w[0], w[1], w[1], w[2]) / self.area
    }
    /// Coordination `Z = 2·contacts/N`.
    pub fn z(&self) -> f64 {
        2.0 * self.contacts as f64 / self.n as f64
    }
    /// `K_pec + U`.
    pub fn total_energy(&self) -> f64 {
        self.kinetic + self.energy
    }
}

/// Minimum number of blocks for a blocking level to enter the error estimate.
pub const MIN_BLOCKS: u64 = 16;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct Level {
    /// First half of a pending block pair.
    carry: Option<f64>,
    count: u64,
    mean: f64,
    m2: f64,
}

impl Level {
    fn push(&mut self, x: f64) {
        // Welford.
        self.count += 1;
        let d = x - self.mean;
        self.mean += d / self.count as f64;
        self.m2 += d * (x - self.mean);
    }
    fn std_err(&self) -> f64 {
        if self.count < 2 {
            return f64::NAN;
        }
        let c = self.count as f64;
        (self.m2 / (c - 1.0) / c).sqrt()
    }
}

/// Streaming mean with a Flyvbjerg–Petersen blocking error (module doc).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BlockAverage {
    count: u64,
    sum: f64,
    levels: Vec<Level>,
}

impl BlockAverage {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one value of the series.
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        self.sum += x;
        let mut x = x;
        let mut k = 0;
        loop {
            if self.levels.len() == k {
                self.levels.push(Level::default());
            }
            let lev = &mut self.levels[k];
            lev.push(x);
            match lev.carry.take() {
                None => {
                    lev.carry = Some(x);
                    break;
                }
                Some(first) => {
                    x = 0.5 * (first + x);
                    k += 1;
                }
            }
        }
    }

    /// Number of values.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Mean (`NaN` when empty).
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.sum / self.count as f64
        }
    }

    /// Standard error of the mean by blocking (module doc).
    pub fn error(&self) -> f64 {
        let mut best = f64::NAN;
        for lev in self.levels.iter().filter(|l| l.count >= MIN_BLOCKS) {
            let e = lev.std_err();
            if best.is_nan() || e > best {
                best = e;
            }
        }
        if best.is_nan() {
            self.levels.first().map_or(f64::NAN, Level::std_err)
        } else {
            best
        }
    }

    /// `(block size, blocks, standard error)` of every level (diagnostics).
    pub fn levels(&self) -> Vec<(u64, u64, f64)> {
        self.levels
            .iter()
            .enumerate()
            .map(|(k, l)| (1u64 << k, l.count, l.std_err()))
            .collect()
    }
}

/// What to observe.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObserveConfig {
    /// Strain after which averages start (`|γ − γ_start| ≥ transient_strain`).
    pub transient_strain: f64,
    /// Per-particle observables every this many steps (≥ 1).
    pub every: u64,
    /// Binning of `P(Δ_y)`.
    pub histogram: HistogramSpec,
}

impl Default for ObserveConfig {
    fn default() -> Self {
        Self {
            transient_strain: 0.0,
            every: 10,
            histogram: HistogramSpec::default(),
        }
    }
}

/// Mean and error of one observable.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub mean: f64,
    pub err: f64,
}

impl From<&BlockAverage> for Estimate {
    fn from(b: &BlockAverage) -> Self {
        Self {
            mean: b.mean(),
            err: b.error(),
        }
    }
}

/// One level of a blocking curve: `blocks` consecutive block means of `block`
/// samples each, and the standard error of the mean they give.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlockLevel {
    pub block: u64,
    pub blocks: u64,
    pub err: f64,
}

/// Fewest blocks of a level listed in a blocking curve ([`blocking_curve`]).
pub const CURVE_MIN_BLOCKS: u64 = 4;

/// The levels of `b` with at least [`CURVE_MIN_BLOCKS`] blocks, finest first.
pub fn blocking_curve(b: &BlockAverage) -> Vec<BlockLevel> {
    b.levels()
        .into_iter()
        .filter(|&(_, blocks, _)| blocks >= CURVE_MIN_BLOCKS)
        .map(|(block, blocks, err)| BlockLevel { block, blocks, err })
        .collect()
}

/// Accumulates steady-state averages along a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observer {
    pub config: ObserveConfig,
    strain_start: f64,
    steady_from: Option<(u64, f64)>,
    last_step: u64,
    sigma: BlockAverage,
    sigma_el: BlockAverage,
    sigma_kin: BlockAverage,
    sigma_diss: BlockAverage,
    dissipation: BlockAverage,
    dissipation_formula: BlockAverage,
    z: BlockAverage,
    energy: BlockAverage,
    kinetic: BlockAverage,
    p_xx: BlockAverage,
    p_yy: BlockAverage,
    delta_y2: BlockAverage,
    delta_pow: BlockAverage,
    delta2: BlockAverage,
    hist: BlockedHistogram,
}

impl Observer {
    /// An observer for a run whose strain is now `strain_start`.
    pub fn new(config: ObserveConfig, strain_start: f64) -> crate::Result<Self> {
        if config.every == 0 {
            return Err(crate::Error::param(
                "every",
                0,
                "the sampling interval must be ≥ 1",
            ));
        }
        if !(config.transient_strain >= 0.0 && config.transient_strain.is_finite()) {
            return Err(crate::Error::param(
                "transient_strain",
                config.transient_strain,
                "must be finite and ≥ 0",
            ));
        }
        Ok(Self {
            config,
            strain_start,
            steady_from: None,
            last_step: 0,
            sigma: BlockAverage::new(),
            sigma_el: BlockAverage::new(),
            sigma_kin: BlockAverage::new(),
            sigma_diss: BlockAverage::new(),
            dissipation: BlockAverage::new(),
            dissipation_formula: BlockAverage::new(),
            z: BlockAverage::new(),
            energy: BlockAverage::new(),
            kinetic: BlockAverage::new(),
            p_xx: BlockAverage::new(),
            p_yy: BlockAverage::new(),
            delta_y2: BlockAverage::new(),
            delta_pow: BlockAverage::new(),
            delta2: BlockAverage::new(),
            hist: BlockedHistogram::new(config.histogram)?,
        })
    }

    /// Whether the steady-state averaging has started.
    pub fn steady(&self) -> bool {
        self.steady_from.is_some()
    }

    /// The histogram of `Δ_y`.
    pub fn histogram(&self) -> Histogram {
        self.hist.total()
    }

    /// The histogram of `Δ_y` in blocks of consecutive samples (for the
    /// jackknife error of a statistic of P(Δ_y); `p_delta_y_blocks.csv`).
    pub fn blocked_histogram(&self) -> &BlockedHistogram {
        &self.hist
    }

    /// Records the current state of `md` (call after every step).
    pub fn observe(&mut self, md: &Md) {
        let nu = md.params().dissipation.nu();
        self.observe_state(md.sample(), nu, md.peculiar_velocities());
    }

    /// Records one state given by its [`Sample`], the drag exponent `nu` and the
    /// peculiar velocities `c_i` (the part of [`Observer::observe`] that needs no
    /// integrator; `jamflow analyze` feeds it states read from dumps).
    pub fn observe_state(
        &mut self,
        s: &Sample,
        nu: f64,
        peculiar: impl IntoIterator<Item = crate::geometry::Vec2>,
    ) {
        self.last_step = s.step;
        if self.steady_from.is_none() {
            if (s.strain - self.strain_start).abs() >= self.config.transient_strain {
                self.steady_from = Some((s.step, s.strain));
            } else {
                return;
            }
        }
        self.sigma.push(s.sigma());
        self.sigma_el.push(s.sigma_el());
        self.sigma_kin.push(s.sigma_kin());
        self.sigma_diss.push(s.sigma_diss());
        self.dissipation.push(s.dissipation);
        self.dissipation_formula.push(s.dissipation_formula);
        self.z.push(s.z());
        self.energy.push(s.energy);
        self.kinetic.push(s.kinetic);
        let p = s.pressure();
        self.p_xx.push(p[(0, 0)]);
        self.p_yy.push(p[(1, 1)]);
        let rate = s.rate;
        if rate != 0.0 && s.step.is_multiple_of(self.config.every) {
            let inv = 1.0 / rate;
            let (mut sy2, mut spow, mut s2) = (0.0, 0.0, 0.0);
            // |Δ|^(1+ν) = |Δ|² · |Δ|^(ν−1), the factor by `power_factors` (no
            // power function at ν = 1), in blocks of BLOCK particles.
            const BLOCK: usize = 64;
            let (mut d2s, mut fs) = ([0.0f64; BLOCK], [0.0f64; BLOCK]);
            let flush = |d2s: &[f64], fs: &mut [f64], spow: &mut f64| {
                if nu == 1.0 {
                    *spow += d2s.iter().sum::<f64>();
                } else {
                    fs.copy_from_slice(d2s);
                    crate::dynamics::power_factors(nu, fs);
                    *spow += d2s.iter().zip(fs.iter()).map(|(a, b)| a * b).sum::<f64>();
                }
            };
            let mut k = 0;
            for c in peculiar {
                let d = c * inv;
                self.hist.add(d.y);
                sy2 += d.y * d.y;
                let d2 = d.norm_squared();
                s2 += d2;
                d2s[k] = d2;
                k += 1;
                if k == BLOCK {
                    flush(&d2s, &mut fs, &mut spow);
                    k = 0;
                }
            }
            flush(&d2s[..k], &mut fs[..k], &mut spow);
            self.hist.end_sample();
            let n = s.n as f64;
            self.delta_y2.push(sy2 / n);
            self.delta_pow.push(spow / n);
            self.delta2.push(s2 / n);
        }
    }

    /// The steady-state summary for the run of `md`.
    pub fn summary(&self, md: &Md) -> Summary {
        let p = md.params();
        let s = md.sample();
        let led = md.ledger();
        self.summary_of(&RunFacts {
            n: s.n,
            phi: md.packing_fraction(),
            rate: p.rate,
            dt: p.dt,
            dissipation: p.dissipation,
            steps: s.step,
            strain: s.strain,
            list_builds: md.list_builds(),
            ledger: LedgerSummary {
                from_step: led.from_step(),
                work: led.work(),
                dissipated: led.dissipated(),
                delta_energy: led.delta_energy(),
                residual: led.residual(),
                relative_residual: led.residual() / led.work().abs(),
                dissipated_formula: led.dissipated_formula(),
                residual_formula: led.residual_formula(),
            },
        })
    }

    /// The steady-state summary from the averages and the run-level `facts`
    /// ([`Observer::summary`] takes them from an [`Md`]; `jamflow analyze` from
    /// dump frames).
    pub fn summary_of(&self, facts: &RunFacts) -> Summary {
        let nu = facts.dissipation.nu();
        let rate = facts.rate;
        let scale = rate.signum() * rate.abs().powf(nu);
        let sigma = Estimate::from(&self.sigma);
        let gamma = Estimate::from(&self.dissipation);
        let (steady_step, steady_strain) = self.steady_from.unwrap_or((u64::MAX, f64::NAN));
        Summary {
            n: facts.n,
            phi: facts.phi,
            rate,
            dt: facts.dt,
            model: match facts.dissipation {
                Dissipation::None => "none",
                Dissipation::Drag { .. } => "drag",
                Dissipation::Lf { .. } => "lf",
            }
            .to_string(),
            zeta: facts.dissipation.zeta(),
            nu,
            lf_gap: match facts.dissipation {
                Dissipation::Lf { gap, .. } => Some(gap),
                _ => None,
            },
            steps: facts.steps,
            strain: facts.strain,
            steady_from_step: (steady_step != u64::MAX).then_some(steady_step),
            steady_from_strain: steady_strain,
            steady_samples: self.sigma.count(),
            eta: sigma.mean / scale,
            eta_err: sigma.err / scale.abs(),
            shear_stress: sigma.mean,
            shear_stress_err: sigma.err,
            shear_stress_blocking: blocking_curve(&self.sigma),
            shear_stress_el: (&self.sigma_el).into(),
            shear_stress_kin: (&self.sigma_kin).into(),
            shear_stress_diss: (&self.sigma_diss).into(),
            dissipation: gamma.mean,
            dissipation_err: gamma.err,
            dissipation_formula: (&self.dissipation_formula).into(),
            stress_power: sigma.mean * rate,
            stress_power_err: sigma.err * rate.abs(),
            z: self.z.mean(),
            z_err: self.z.error(),
            e_pot: (&self.energy).into(),
            k_pec: (&self.kinetic).into(),
            p_xx: (&self.p_xx).into(),
            p_yy: (&self.p_yy).into(),
            delta_y2: (&self.delta_y2).into(),
            delta_pow: (&self.delta_pow).into(),
            delta2: (&self.delta2).into(),
            histogram_outliers: {
                let t = self.hist.total();
                t.under + t.over
            },
            list_builds: facts.list_builds,
            ledger: facts.ledger.clone(),
        }
    }
}

/// The viscosity scale `|γ̇|^ν` of `η = σ/|γ̇|^ν`, refused when it is not a normal
/// float (underflow to 0 or a subnormal, overflow to ∞): η would be ±∞, NaN or
/// rounding noise. `source` says where the rate came from.
/// The one rule for `jamflow md` (checked before the run) and `jamflow analyze`
/// ([`Observer::summary_of`] divides by this scale).
pub fn viscosity_scale(rate: f64, nu: f64, source: &str) -> crate::Result<f64> {
    let scale = rate.abs().powf(nu);
    if scale.is_normal() {
        Ok(scale)
    } else {
        Err(crate::Error::param(
            "nu",
            nu,
            format!(
                "with rate {rate:e} ({source}) the viscosity scale |γ̇|^ν = {scale:e} is not a normal float (underflow or overflow), so η = σ/|γ̇|^ν is meaningless"
            ),
        ))
    }
}

/// Run-level facts of a [`Summary`] that do not come from the averages (what
/// [`Observer::summary`] reads from an [`Md`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RunFacts {
    pub n: usize,
    pub phi: f64,
    pub rate: f64,
    pub dt: f64,
    pub dissipation: Dissipation,
    pub steps: u64,
    pub strain: f64,
    pub list_builds: u64,
    pub ledger: LedgerSummary,
}

/// The energy ledger in a summary (see [`crate::dynamics::Ledger`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LedgerSummary {
    /// First step of the ledger (`None` before it is anchored).
    pub from_step: Option<u64>,
    /// `W_shear = ∫ γ̇ A σ dt` (trapezoid).
    pub work: f64,
    /// `D = ∫ A Γ dt` (trapezoid, applied power).
    pub dissipated: f64,
    /// `Δ(K_pec + U)`.
    pub delta_energy: f64,
    /// `W − D − Δ(K_pec + U)`.
    pub residual: f64,
    /// `residual/|W|`; NaN (`null` in `summary.json`) without shear work,
    /// `W = 0` (e.g. a single disk, or disks that never touch: σ = 0), where it
    /// is undefined and `residual` is the check.
    pub relative_residual: f64,
    /// `D` with the formula Γ (first order in dt; diagnostic).
    pub dissipated_formula: f64,
    /// The residual with the formula Γ.
    pub residual_formula: f64,
}

/// Steady-state summary of a run (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub n: usize,
    pub phi: f64,
    pub rate: f64,
    pub dt: f64,
    pub model: String,
    pub zeta: f64,
    pub nu: f64,
    /// LF: the largest surface gap of a damped pair (0: contacts only); absent
    /// for the other models.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lf_gap: Option<f64>,
    pub steps: u64,
    pub strain: f64,
    pub steady_from_step: Option<u64>,
    pub steady_from_strain: f64,
    pub steady_samples: u64,
    /// `η = ⟨σ⟩/γ̇^ν`.
    pub eta: f64,
    pub eta_err: f64,
    /// `⟨σ⟩` (total: elastic + kinetic).
    pub shear_stress: f64,
    pub shear_stress_err: f64,
    /// Blocking curve of `⟨σ⟩` ([`blocking_curve`]; module doc, error bars).
    #[serde(default)]
    pub shear_stress_blocking: Vec<BlockLevel>,
    pub shear_stress_el: Estimate,
    pub shear_stress_kin: Estimate,
    /// LF dissipative part of the elastic stress.
    pub shear_stress_diss: Estimate,
    /// `⟨Γ⟩` (applied power per area).
    pub dissipation: f64,
    pub dissipation_err: f64,
    pub dissipation_formula: Estimate,
    /// `⟨σ⟩ γ̇` (equals `⟨Γ⟩` in steady state).
    pub stress_power: f64,
    pub stress_power_err: f64,
    pub z: f64,
    pub z_err: f64,
    pub e_pot: Estimate,
    pub k_pec: Estimate,
    pub p_xx: Estimate,
    pub p_yy: Estimate,
    /// `⟨Δ_y²⟩` (per particle).
    pub delta_y2: Estimate,
    /// `⟨|Δ|^(1+ν)⟩` (2D Δ, per particle).
    pub delta_pow: Estimate,
    /// `⟨|Δ|²⟩` (2D, per particle).
    pub delta2: Estimate,
    pub histogram_outliers: u64,
    pub list_builds: u64,
    pub ledger: LedgerSummary,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec2;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn blocking_curve_lists_the_levels_down_to_four_blocks_and_the_error_is_their_plateau() {
        // An AR(1) series with correlation time ≈ 50 samples: the curve rises
        // over the first levels, and the reported error is the largest level
        // with ≥ MIN_BLOCKS blocks.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut b = BlockAverage::new();
        let mut x = 0.0;
        for _ in 0..8192 {
            x = 0.98 * x + (rng.random::<f64>() - 0.5);
            b.push(x);
        }
        let curve = blocking_curve(&b);
        assert_eq!(curve.first().map(|l| (l.block, l.blocks)), Some((1, 8192)));
        assert_eq!(curve.last().map(|l| (l.block, l.blocks)), Some((2048, 4)));
        assert!(curve
            .iter()
            .all(|l| l.blocks >= CURVE_MIN_BLOCKS && l.blocks * l.block == 8192));
        assert!(
            curve[5].err > 3.0 * curve[0].err,
            "correlated: the curve rises"
        );
        let plateau = curve
            .iter()
            .filter(|l| l.blocks >= MIN_BLOCKS)
            .map(|l| l.err)
            .fold(0.0, f64::max);
        assert_eq!(b.error(), plateau);
    }

    #[test]
    fn delta_moment_matches_the_closed_form_for_every_exponent() {
        // ⟨|Δ|^(1+ν)⟩ through power_factors (blocks of 64, a partial block here)
        // against the direct powf formula.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let rate = 1e-3;
        let c: Vec<Vec2> = (0..150)
            .map(|_| Vec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * 1e-2)
            .chain([Vec2::zeros()])
            .collect();
        let s = Sample {
            n: c.len(),
            rate,
            ..Sample::default()
        };
        for nu in [2.0 / 3.0, 1.0, 4.0 / 3.0, 0.5, 1.7] {
            let mut obs = Observer::new(ObserveConfig::default(), 0.0).unwrap();
            obs.observe_state(&s, nu, c.iter().copied());
            let want = c
                .iter()
                .map(|v| (v / rate).norm().powf(1.0 + nu))
                .sum::<f64>()
                / c.len() as f64;
            let got = obs.delta_pow.mean();
            assert!(
                (got - want).abs() <= 1e-13 * want,
                "ν = {nu}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn block_average_of_white_noise_matches_the_naive_error() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut b = BlockAverage::new();
        let n = 1 << 14;
        for _ in 0..n {
            b.push(rng.random::<f64>() - 0.5);
        }
        let naive = (1.0f64 / 12.0).sqrt() / (n as f64).sqrt();
        assert!(b.mean().abs() < 4.0 * naive);
        let e = b.error();
        assert!(e > 0.7 * naive && e < 1.4 * naive, "{e} vs {naive}");
    }

    #[test]
    fn block_average_sees_correlations() {
        // AR(1) with τ ≈ 50: the error must exceed the naive one by ≈ √(2τ) ≈ 10.
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let a: f64 = 0.98;
        let mut x = 0.0;
        let mut b = BlockAverage::new();
        let n = 1 << 17;
        for _ in 0..n {
            x = a * x + (rng.random::<f64>() - 0.5);
            b.push(x);
        }
        let var = (1.0 / 12.0) / (1.0 - a * a);
        let naive = (var / n as f64).sqrt();
        let want = naive * ((1.0 + a) / (1.0 - a)).sqrt();
        let e = b.error();
        assert!(e > 0.6 * want && e < 1.6 * want, "{e} vs {want}");
    }

    #[test]
    fn histogram_bins_and_outliers() {
        let mut h = Histogram::new(HistogramSpec {
            lo: -1.0,
            hi: 1.0,
            bins: 4,
        })
        .unwrap();
        for x in [-1.0, -0.51, -0.5, 0.0, 0.49, 0.999, 1.0, -3.0, f64::NAN] {
            h.add(x);
        }
        assert_eq!(h.counts, vec![2, 1, 2, 1]);
        assert_eq!((h.under, h.over), (2, 1));
        let integral: f64 = h.rows().iter().map(|r| r.2 * h.width()).sum();
        assert!((integral - 6.0 / 9.0).abs() < 1e-15);
        assert!(Histogram::new(HistogramSpec {
            lo: 1.0,
            hi: 1.0,
            bins: 3
        })
        .is_err());
    }
}
