//! Observables of one QS trajectory (DESIGN §2), from the per-step `Δ_i` and LF
//! pair sets of [`super::step`].
//!
//! Contract (`A = L²`, `N` particles, one value per observed step, error bars by
//! the Flyvbjerg–Petersen blocking of [`crate::observe::BlockAverage`] over the
//! per-step values):
//! - Start-up transient: the steps numbered `k ≤ n_t`
//!   ([`QsObserveConfig::transient_steps`], from a strain `S` by
//!   [`transient_steps`]: the steps whose accumulated strain since the run's start,
//!   `k|γ₀|`, is `≤ S`) enter no observable below; they are still counted in the
//!   run's bookkeeping (`steps`, stop reasons, `unconverged_steps`, force
//!   evaluations, iterations, `max_energy`), which covers every step. The
//!   summary gives `transient_steps` and `steps_observed`.
//! - `P(Δ_y)`: histogram of every `Δ_{i,y}` of every observed step
//!   ([`crate::observe::Histogram`], default `[−50, 50)` in bins of 0.1, with
//!   under/overflow counts).
//! - `⟨Δ_y²⟩`, `⟨|Δ|²⟩`: particle and step averages; `delta_y_rms = √⟨Δ_y²⟩` with
//!   the propagated error `err/(2√⟨Δ_y²⟩)`.
//! - `η_QS(ν) = ζ (N/A) ⟨|Δ|^(1+ν)⟩` (2D vector `Δ`) and the y-only variant
//!   `ζ (N/A) ⟨|Δ_y|^(1+ν)⟩`, for every `ν` in [`QsObserveConfig::nus`]
//!   (default 2/3, 1, 4/3). Any other `ν` from stored `Δ` with [`eta_qs`]. The
//!   blocking curve of each (`eta_qs_blocking`, [`crate::observe::blocking_curve`],
//!   errors scaled like the mean) shows whether the error has reached its plateau.
//! - `η_QS,LF = (ζ/A) ⟨Σ_{pairs in S}(r̂_ij·(Δ_i − Δ_j + y_ij x̂))²⟩` with `S` the
//!   [`super::LfPairs`] choice of the run (`eta_qs_lf`, with the mean size of `S`,
//!   `lf_pairs_per_step`), and the same over the pairs of `S` that overlap after
//!   the affine move (`eta_qs_lf_contacts`: the pairs the MD LF model damps; equal
//!   to `eta_qs_lf` when `S` is the overlap set).
//! - `Z = 2·contacts/N` after the affine move and after the minimisation.
//! - `jammed_steps`: observed steps whose minimised state has `E > 0` (the
//!   packing jammed: such a step's `Δ` includes plastic rearrangements and grows
//!   as `1/γ₀`, so a few of them can dominate `η_QS`; below jamming it is 0).

use super::{StepRecord, StepResult};
use crate::geometry::Vec2;
use crate::io::appended::Column;
use crate::minimize::Stop;
use crate::observe::{
    blocking_curve, BlockAverage, BlockLevel, BlockedHistogram, Estimate, Histogram, HistogramSpec,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What to accumulate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QsObserveConfig {
    /// Friction coefficient ζ of the prediction.
    pub zeta: f64,
    /// Drag exponents ν of `η_QS(ν)`.
    pub nus: Vec<f64>,
    /// Binning of `P(Δ_y)`.
    pub histogram: HistogramSpec,
    /// Steps `k ≤ transient_steps` (numbered from 1 at the run's start) are the
    /// start-up transient and enter no observable (module doc; [`transient_steps`]).
    pub transient_steps: u64,
}

impl Default for QsObserveConfig {
    fn default() -> Self {
        Self {
            zeta: 1.0,
            nus: vec![2.0 / 3.0, 1.0, 4.0 / 3.0],
            histogram: HistogramSpec::default(),
            transient_steps: 0,
        }
    }
}

/// Slack, in steps, of [`transient_steps`] against the rounding of `S/|γ₀|`.
const TRANSIENT_SLACK: f64 = 1e-6;

/// The number of steps of a start-up transient of strain `s` at strain step
/// `gamma0`: the steps `k ≥ 1` with `k|γ₀| ≤ S`, i.e. `n_t = ⌊S/|γ₀| + 10⁻⁶⌋`
/// (the slack of 10⁻⁶ of a step keeps a transient that is a whole number of
/// steps whole under rounding: `S = 0.2`, `γ₀ = 5·10⁻⁵` is 4000 steps). The one
/// place of this rule (`jamflow qs --transient` and `reproduce`'s checks).
pub fn transient_steps(s: f64, gamma0: f64) -> crate::Result<u64> {
    if !(s.is_finite() && s >= 0.0) {
        return Err(crate::Error::param(
            "transient",
            s,
            "the transient strain must be finite and ≥ 0",
        ));
    }
    let g = gamma0.abs();
    if !(g.is_finite() && g > 0.0) {
        return Err(crate::Error::param(
            "gamma0",
            gamma0,
            "must be finite and non-zero",
        ));
    }
    let k = (s / g + TRANSIENT_SLACK).floor();
    if k >= u64::MAX as f64 {
        return Err(crate::Error::param(
            "transient",
            s,
            format!("is more than 2⁶⁴ steps of γ₀ = {gamma0:e}"),
        ));
    }
    Ok(k as u64)
}

/// `|v|^(1+ν)` from `|v|²` (no `powf` at ν = 1).
#[inline]
fn pow_from_sq(v2: f64, nu: f64) -> f64 {
    if nu == 1.0 {
        v2
    } else {
        v2.powf(0.5 * (1.0 + nu))
    }
}

/// `η_QS(ν) = ζ (N/A) ⟨|Δ|^(1+ν)⟩` over one set of `Δ` (2D vector, or the y
/// component only when `y_only`).
pub fn eta_qs(delta: &[Vec2], nu: f64, zeta: f64, area: f64, y_only: bool) -> f64 {
    let n = delta.len() as f64;
    let s: f64 = delta
        .iter()
        .map(|d| pow_from_sq(if y_only { d.y * d.y } else { d.norm_squared() }, nu))
        .sum();
    zeta * n / area * (s / n)
}

/// The key of `ν` in JSON maps: four decimals, trailing zeros dropped
/// (`"0.6667"`, `"1"`, `"1.3333"`).
pub fn nu_key(nu: f64) -> String {
    let s = format!("{nu:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// Streaming accumulator of the QS observables.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QsObserver {
    pub config: QsObserveConfig,
    n: usize,
    area: f64,
    hist: BlockedHistogram,
    delta_y2: BlockAverage,
    delta2: BlockAverage,
    pow: Vec<BlockAverage>,
    pow_y: Vec<BlockAverage>,
    lf: BlockAverage,
    lf_contacts: BlockAverage,
    lf_pairs: BlockAverage,
    z_affine: BlockAverage,
    z: BlockAverage,
    energy: BlockAverage,
    evaluations: u64,
    iterations: u64,
    steps: u64,
    observed: u64,
    jammed: u64,
    stops: BTreeMap<String, u64>,
    max_energy: f64,
}

/// A [`QsObserver`] of QS checkpoint format versions 4 and 5, before the
/// histogram was kept in blocks: the same fields in the same order, with the
/// total histogram (`cli::qs` reads such checkpoints). A frozen copy of that
/// layout, not a generic over the histogram type: a field added to
/// [`QsObserver`] later must not change what versions 4 and 5 decode as.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QsObserverV5 {
    pub config: QsObserveConfig,
    n: usize,
    area: f64,
    hist: Histogram,
    delta_y2: BlockAverage,
    delta2: BlockAverage,
    pow: Vec<BlockAverage>,
    pow_y: Vec<BlockAverage>,
    lf: BlockAverage,
    lf_contacts: BlockAverage,
    lf_pairs: BlockAverage,
    z_affine: BlockAverage,
    z: BlockAverage,
    energy: BlockAverage,
    evaluations: u64,
    iterations: u64,
    steps: u64,
    observed: u64,
    jammed: u64,
    stops: BTreeMap<String, u64>,
    max_energy: f64,
}

#[cfg(test)]
impl QsObserver {
    /// This observer as a version-5 checkpoint held it (the total histogram):
    /// for the tests of reading old checkpoints.
    pub fn to_v5(&self) -> QsObserverV5 {
        QsObserverV5 {
            config: self.config.clone(),
            n: self.n,
            area: self.area,
            hist: self.hist.total(),
            delta_y2: self.delta_y2.clone(),
            delta2: self.delta2.clone(),
            pow: self.pow.clone(),
            pow_y: self.pow_y.clone(),
            lf: self.lf.clone(),
            lf_contacts: self.lf_contacts.clone(),
            lf_pairs: self.lf_pairs.clone(),
            z_affine: self.z_affine.clone(),
            z: self.z.clone(),
            energy: self.energy.clone(),
            evaluations: self.evaluations,
            iterations: self.iterations,
            steps: self.steps,
            observed: self.observed,
            jammed: self.jammed,
            stops: self.stops.clone(),
            max_energy: self.max_energy,
        }
    }
}

impl From<QsObserverV5> for QsObserver {
    /// The same observer with an unblocked histogram (no jackknife blocks for
    /// the steps before the checkpoint, so none for the run).
    fn from(o: QsObserverV5) -> Self {
        Self {
            config: o.config,
            n: o.n,
            area: o.area,
            hist: BlockedHistogram::unblocked(o.hist),
            delta_y2: o.delta_y2,
            delta2: o.delta2,
            pow: o.pow,
            pow_y: o.pow_y,
            lf: o.lf,
            lf_contacts: o.lf_contacts,
            lf_pairs: o.lf_pairs,
            z_affine: o.z_affine,
            z: o.z,
            energy: o.energy,
            evaluations: o.evaluations,
            iterations: o.iterations,
            steps: o.steps,
            observed: o.observed,
            jammed: o.jammed,
            stops: o.stops,
            max_energy: o.max_energy,
        }
    }
}

impl QsObserver {
    /// An observer for `n` particles in area `area`.
    pub fn new(config: QsObserveConfig, n: usize, area: f64) -> crate::Result<Self> {
        if !(config.zeta.is_finite() && config.zeta >= 0.0) {
            return Err(crate::Error::param(
                "zeta",
                config.zeta,
                "must be finite and ≥ 0",
            ));
        }
        for &nu in &config.nus {
            crate::dynamics::check_nu(nu)?;
        }
        let k = config.nus.len();
        Ok(Self {
            hist: BlockedHistogram::new(config.histogram)?,
            config,
            n,
            area,
            delta_y2: BlockAverage::new(),
            delta2: BlockAverage::new(),
            pow: vec![BlockAverage::new(); k],
            pow_y: vec![BlockAverage::new(); k],
            lf: BlockAverage::new(),
            lf_contacts: BlockAverage::new(),
            lf_pairs: BlockAverage::new(),
            z_affine: BlockAverage::new(),
            z: BlockAverage::new(),
            energy: BlockAverage::new(),
            evaluations: 0,
            iterations: 0,
            steps: 0,
            observed: 0,
            jammed: 0,
            stops: BTreeMap::new(),
            max_energy: 0.0,
        })
    }

    /// Adds one step: to the bookkeeping always, to the observables unless it is
    /// in the transient (`record.step ≤ transient_steps`, module doc).
    pub fn observe(&mut self, r: &StepResult) {
        let rec = &r.record;
        self.max_energy = self.max_energy.max(rec.energy);
        self.evaluations += rec.evaluations;
        self.iterations += rec.iterations;
        self.steps += 1;
        *self.stops.entry(rec.stop.as_str().to_string()).or_insert(0) += 1;
        if rec.step <= self.config.transient_steps {
            return;
        }
        self.observed += 1;
        self.jammed += u64::from(rec.energy > 0.0);
        let n = self.n as f64;
        for d in &r.delta {
            self.hist.add(d.y);
        }
        self.hist.end_sample();
        for (k, &nu) in self.config.nus.iter().enumerate() {
            let (mut s, mut sy) = (0.0, 0.0);
            for d in &r.delta {
                s += pow_from_sq(d.norm_squared(), nu);
                sy += pow_from_sq(d.y * d.y, nu);
            }
            self.pow[k].push(s / n);
            self.pow_y[k].push(sy / n);
        }
        self.delta_y2.push(rec.delta_y2);
        self.delta2.push(rec.delta2);
        self.lf.push(rec.lf_sum);
        self.lf_contacts.push(rec.lf_contact_sum);
        self.lf_pairs.push(rec.lf_pairs as f64);
        self.z_affine.push(2.0 * rec.contacts_affine as f64 / n);
        self.z.push(2.0 * rec.contacts as f64 / n);
        self.energy.push(rec.energy);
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

    /// Steps seen (transient included).
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Steps that entered the observables (after the transient).
    pub fn steps_observed(&self) -> u64 {
        self.observed
    }

    /// The summary of everything observed so far.
    pub fn summary(&self) -> QsSummary {
        let zeta = self.config.zeta;
        let scale = zeta * self.n as f64 / self.area;
        let est = |b: &BlockAverage, s: f64| {
            let e = Estimate::from(b);
            Estimate {
                mean: e.mean * s,
                err: e.err * s,
            }
        };
        let mut eta_qs = BTreeMap::new();
        let mut eta_qs_y = BTreeMap::new();
        let mut eta_qs_blocking = BTreeMap::new();
        for (k, &nu) in self.config.nus.iter().enumerate() {
            eta_qs.insert(nu_key(nu), est(&self.pow[k], scale));
            eta_qs_y.insert(nu_key(nu), est(&self.pow_y[k], scale));
            let curve = blocking_curve(&self.pow[k])
                .into_iter()
                .map(|l| BlockLevel {
                    err: l.err * scale,
                    ..l
                })
                .collect();
            eta_qs_blocking.insert(nu_key(nu), curve);
        }
        let dy2 = Estimate::from(&self.delta_y2);
        let rms = dy2.mean.sqrt();
        let unconverged = self
            .stops
            .iter()
            .filter(|(k, _)| {
                !Stop::ALL
                    .iter()
                    .any(|s| s.as_str() == k.as_str() && s.converged())
            })
            .map(|(_, v)| v)
            .sum();
        QsSummary {
            n: self.n,
            area: self.area,
            zeta,
            steps: self.steps,
            transient_steps: self.config.transient_steps,
            steps_observed: self.observed,
            eta_qs,
            eta_qs_y,
            eta_qs_blocking,
            eta_qs_lf: est(&self.lf, zeta / self.area),
            eta_qs_lf_contacts: est(&self.lf_contacts, zeta / self.area),
            lf_pairs_per_step: Estimate::from(&self.lf_pairs),
            delta_y2: dy2,
            delta2: Estimate::from(&self.delta2),
            delta_y_rms: Estimate {
                mean: rms,
                err: dy2.err / (2.0 * rms),
            },
            z_affine: Estimate::from(&self.z_affine),
            z: Estimate::from(&self.z),
            energy: Estimate::from(&self.energy),
            jammed_steps: self.jammed,
            max_energy: self.max_energy,
            unconverged_steps: unconverged,
            stop_reasons: self.stops.clone(),
            force_evaluations: self.evaluations,
            force_evaluations_per_step: self.evaluations as f64 / self.steps.max(1) as f64,
            iterations: self.iterations,
            histogram_outliers: {
                let t = self.hist.total();
                t.under + t.over
            },
        }
    }
}

/// The QS summary (`summary.json` of `jamflow qs`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QsSummary {
    pub n: usize,
    pub area: f64,
    pub zeta: f64,
    /// Steps of the run (transient included).
    pub steps: u64,
    /// Steps of the start-up transient, left out of the observables.
    pub transient_steps: u64,
    /// Steps averaged (after the transient).
    pub steps_observed: u64,
    /// `η_QS(ν)` keyed by [`nu_key`].
    pub eta_qs: BTreeMap<String, Estimate>,
    /// y-only `η_QS(ν)`.
    pub eta_qs_y: BTreeMap<String, Estimate>,
    /// Blocking curve of each `η_QS(ν)` ([`crate::observe::blocking_curve`]).
    pub eta_qs_blocking: BTreeMap<String, Vec<BlockLevel>>,
    /// `η_QS,LF` over the run's pair set `S`.
    pub eta_qs_lf: Estimate,
    /// `η_QS,LF` over the pairs of `S` overlapping after the affine move.
    pub eta_qs_lf_contacts: Estimate,
    /// Mean number of pairs in `S` per step.
    pub lf_pairs_per_step: Estimate,
    /// `⟨Δ_y²⟩`.
    pub delta_y2: Estimate,
    /// `⟨|Δ|²⟩`.
    pub delta2: Estimate,
    /// `√⟨Δ_y²⟩`.
    pub delta_y_rms: Estimate,
    /// `Z` after the affine move.
    pub z_affine: Estimate,
    /// `Z` after the minimisation.
    pub z: Estimate,
    /// Energy after the minimisation.
    pub energy: Estimate,
    /// Observed steps whose minimised state has `E > 0` (jammed; module doc).
    pub jammed_steps: u64,
    /// Largest energy after a minimisation.
    pub max_energy: f64,
    /// Steps whose minimisation did not converge (transient included).
    pub unconverged_steps: u64,
    /// Count of every stop reason.
    pub stop_reasons: BTreeMap<String, u64>,
    /// Total force evaluations.
    pub force_evaluations: u64,
    /// Mean force evaluations per step.
    pub force_evaluations_per_step: f64,
    /// Total minimiser iterations.
    pub iterations: u64,
    /// `Δ_y` values outside the histogram range.
    pub histogram_outliers: u64,
}

/// Per-step CSV header of [`csv_row`].
pub const CSV_HEADER: &str = "step,strain,energy_affine,energy,iterations,evaluations,curvatures,stop,force_norm,max_force,max_overlap_affine,max_overlap,z_affine,z,delta_y2,delta2,delta_max,lf_pairs,lf_sum,lf_contact_pairs,lf_contact_sum";

/// What each column of [`CSV_HEADER`] holds, as [`csv_row`] prints it (a
/// resume checks every kept row of `steps.csv` against them,
/// [`crate::io::appended`]).
pub const CSV_COLUMNS: [Column; 21] = {
    use Column::{Count as C, Float as F};
    let stop = Column::Name(|t| Stop::ALL.iter().any(|s| s.as_str() == t));
    [
        C, F, F, F, C, C, C, stop, F, F, F, F, F, F, F, F, F, C, F, C, F,
    ]
};

/// One per-step CSV row (floats in shortest round-trip form).
pub fn csv_row(r: &StepRecord, n: usize) -> String {
    let n = n as f64;
    format!(
        "{},{:?},{:?},{:?},{},{},{},{},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{},{:?},{},{:?}",
        r.step,
        r.strain,
        r.energy_affine,
        r.energy,
        r.iterations,
        r.evaluations,
        r.curvatures,
        r.stop.as_str(),
        r.force_norm,
        r.max_force,
        r.max_overlap_affine,
        r.max_overlap,
        2.0 * r.contacts_affine as f64 / n,
        2.0 * r.contacts as f64 / n,
        r.delta_y2,
        r.delta2,
        r.delta_max,
        r.lf_pairs,
        r.lf_sum,
        r.lf_contact_pairs,
        r.lf_contact_sum
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nu_keys() {
        assert_eq!(nu_key(2.0 / 3.0), "0.6667");
        assert_eq!(nu_key(1.0), "1");
        assert_eq!(nu_key(4.0 / 3.0), "1.3333");
        assert_eq!(nu_key(0.5), "0.5");
    }

    #[test]
    fn eta_of_known_deltas() {
        let d = [Vec2::new(3.0, 4.0), Vec2::new(0.0, 0.0)];
        // ⟨|Δ|²⟩ = 12.5, N/A = 2/10.
        assert!((eta_qs(&d, 1.0, 0.1, 10.0, false) - 0.1 * 0.2 * 12.5).abs() < 1e-15);
        assert!((eta_qs(&d, 1.0, 0.1, 10.0, true) - 0.1 * 0.2 * 8.0).abs() < 1e-15);
        let e = eta_qs(&d, 0.5, 1.0, 2.0, false);
        assert!((e - 5f64.powf(1.5) / 2.0).abs() < 1e-12);
    }

    #[test]
    fn transient_steps_are_the_steps_within_the_strain() {
        assert_eq!(transient_steps(0.0, 5e-5).unwrap(), 0);
        // Whole numbers of steps stay whole whatever the rounding of S/γ₀.
        assert_eq!(transient_steps(0.2, 5e-5).unwrap(), 4000);
        assert_eq!(transient_steps(1.0, 5e-5).unwrap(), 20_000);
        assert_eq!(transient_steps(0.01, 5e-4).unwrap(), 20);
        assert_eq!(transient_steps(0.01, -5e-4).unwrap(), 20);
        // Otherwise the steps with k|γ₀| ≤ S.
        assert_eq!(transient_steps(0.01049, 5e-4).unwrap(), 20);
        assert_eq!(transient_steps(0.01051, 5e-4).unwrap(), 21);
        assert!(transient_steps(-0.1, 5e-4).is_err());
        assert!(transient_steps(f64::NAN, 5e-4).is_err());
        assert!(transient_steps(0.1, 0.0).is_err());
        assert!(transient_steps(1e300, 1e-12).is_err());
    }

    /// A step with made-up `Δ`, LF sums and bookkeeping (`k` = step number).
    fn fake_step(k: u64, n: usize) -> StepResult {
        let delta: Vec<Vec2> = (0..n)
            .map(|i| {
                let t = (k * 31 + i as u64 * 7) as f64;
                Vec2::new((0.37 * t).sin() * 3.0, (0.11 * t).cos() * (k as f64))
            })
            .collect();
        let nf = n as f64;
        let record = StepRecord {
            step: k,
            strain: k as f64 * 1e-3,
            energy_affine: 1e-6 * k as f64,
            energy: if k.is_multiple_of(3) { 1e-9 } else { 0.0 },
            iterations: k,
            evaluations: 10 * k,
            curvatures: 0,
            stop: if k == 2 {
                Stop::MaxEvaluations
            } else {
                Stop::ZeroEnergy
            },
            force_norm: 0.0,
            max_force: 0.0,
            max_overlap_affine: 0.0,
            max_overlap: 0.0,
            contacts_affine: k % 5,
            contacts: k % 2,
            delta_y2: delta.iter().map(|d| d.y * d.y).sum::<f64>() / nf,
            delta2: delta.iter().map(|d| d.norm_squared()).sum::<f64>() / nf,
            delta_max: 0.0,
            lf_pairs: 3 + k % 4,
            lf_sum: 2.0 + (k as f64).sqrt(),
            lf_contact_pairs: k % 3,
            lf_contact_sum: 0.5 * (k as f64).ln(),
        };
        StepResult {
            record,
            delta,
            lf: Vec::new(),
        }
    }

    #[test]
    fn transient_steps_enter_only_the_bookkeeping() {
        let (n, area, t, total) = (8, 10.0, 6, 40);
        let cfg = QsObserveConfig {
            zeta: 0.1,
            histogram: HistogramSpec {
                lo: -5.0,
                hi: 5.0,
                bins: 20,
            },
            ..QsObserveConfig::default()
        };
        let mut with = QsObserver::new(
            QsObserveConfig {
                transient_steps: t,
                ..cfg.clone()
            },
            n,
            area,
        )
        .unwrap();
        let mut later = QsObserver::new(cfg, n, area).unwrap();
        for k in 1..=total {
            let r = fake_step(k, n);
            with.observe(&r);
            if k > t {
                later.observe(&r);
            }
        }
        let (a, b) = (with.summary(), later.summary());
        assert_eq!((a.steps, a.transient_steps, a.steps_observed), (40, 6, 34));
        assert_eq!(with.histogram(), later.histogram());
        // Every observable is that of the observer fed the later steps only …
        let observables = |s: &QsSummary| {
            (
                s.eta_qs.clone(),
                s.eta_qs_y.clone(),
                s.eta_qs_blocking.clone(),
                s.eta_qs_lf,
                s.eta_qs_lf_contacts,
                s.lf_pairs_per_step,
                (s.delta_y2, s.delta2, s.delta_y_rms),
                (s.z_affine, s.z, s.energy),
                s.histogram_outliers,
            )
        };
        assert_eq!(observables(&a), observables(&b));
        assert!(!a.eta_qs_blocking["1"].is_empty());
        // … and the bookkeeping covers the transient (step 2 did not converge).
        assert_eq!(a.unconverged_steps, 1);
        assert_eq!(b.unconverged_steps, 0);
        assert_eq!(
            a.force_evaluations,
            (1..=total).map(|k| 10 * k).sum::<u64>()
        );
        // η_QS,LF from the per-step sums of the observed steps.
        let mean = (t + 1..=total)
            .map(|k| fake_step(k, n).record.lf_contact_sum)
            .sum::<f64>()
            / (total - t) as f64;
        assert!((a.eta_qs_lf_contacts.mean - 0.1 / area * mean).abs() < 1e-15);
    }
}
