//! Observables of one QS trajectory (DESIGN §2), from the per-step `Δ_i` and LF
//! pair sets of [`super::step`].
//!
//! Contract (`A = L²`, `N` particles, one value per step, error bars by the
//! Flyvbjerg–Petersen blocking of [`crate::observe::BlockAverage`] over the
//! per-step values):
//! - `P(Δ_y)`: histogram of every `Δ_{i,y}` of every step
//!   ([`crate::observe::Histogram`], default `[−50, 50)` in bins of 0.1, with
//!   under/overflow counts).
//! - `⟨Δ_y²⟩`, `⟨|Δ|²⟩`: particle and step averages; `delta_y_rms = √⟨Δ_y²⟩` with
//!   the propagated error `err/(2√⟨Δ_y²⟩)`.
//! - `η_QS(ν) = ζ (N/A) ⟨|Δ|^(1+ν)⟩` (2D vector `Δ`) and the y-only variant
//!   `ζ (N/A) ⟨|Δ_y|^(1+ν)⟩`, for every `ν` in [`QsObserveConfig::nus`]
//!   (default 2/3, 1, 4/3). Any other `ν` from stored `Δ` with [`eta_qs`].
//! - `η_QS,LF = (ζ/A) ⟨Σ_{pairs in S}(r̂_ij·(Δ_i − Δ_j + y_ij x̂))²⟩` with `S` the
//!   [`super::LfPairs`] choice of the run.
//! - `Z = 2·contacts/N` after the affine move and after the minimisation.
//! - Steps are all used (no transient is dropped); the caller chooses the run.

use super::{StepRecord, StepResult};
use crate::geometry::Vec2;
use crate::minimize::Stop;
use crate::observe::{BlockAverage, Estimate, Histogram, HistogramSpec};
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
}

impl Default for QsObserveConfig {
    fn default() -> Self {
        Self {
            zeta: 1.0,
            nus: vec![2.0 / 3.0, 1.0, 4.0 / 3.0],
            histogram: HistogramSpec::default(),
        }
    }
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
    hist: Histogram,
    delta_y2: BlockAverage,
    delta2: BlockAverage,
    pow: Vec<BlockAverage>,
    pow_y: Vec<BlockAverage>,
    lf: BlockAverage,
    z_affine: BlockAverage,
    z: BlockAverage,
    energy: BlockAverage,
    evaluations: u64,
    iterations: u64,
    steps: u64,
    stops: BTreeMap<String, u64>,
    max_energy: f64,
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
            hist: Histogram::new(config.histogram)?,
            config,
            n,
            area,
            delta_y2: BlockAverage::new(),
            delta2: BlockAverage::new(),
            pow: vec![BlockAverage::new(); k],
            pow_y: vec![BlockAverage::new(); k],
            lf: BlockAverage::new(),
            z_affine: BlockAverage::new(),
            z: BlockAverage::new(),
            energy: BlockAverage::new(),
            evaluations: 0,
            iterations: 0,
            steps: 0,
            stops: BTreeMap::new(),
            max_energy: 0.0,
        })
    }

    /// Adds one step.
    pub fn observe(&mut self, r: &StepResult) {
        let rec = &r.record;
        let n = self.n as f64;
        for d in &r.delta {
            self.hist.add(d.y);
        }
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
        self.z_affine.push(2.0 * rec.contacts_affine as f64 / n);
        self.z.push(2.0 * rec.contacts as f64 / n);
        self.energy.push(rec.energy);
        self.max_energy = self.max_energy.max(rec.energy);
        self.evaluations += rec.evaluations;
        self.iterations += rec.iterations;
        self.steps += 1;
        *self.stops.entry(rec.stop.as_str().to_string()).or_insert(0) += 1;
    }

    /// The histogram of `Δ_y`.
    pub fn histogram(&self) -> &Histogram {
        &self.hist
    }

    /// Steps observed.
    pub fn steps(&self) -> u64 {
        self.steps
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
        for (k, &nu) in self.config.nus.iter().enumerate() {
            eta_qs.insert(nu_key(nu), est(&self.pow[k], scale));
            eta_qs_y.insert(nu_key(nu), est(&self.pow_y[k], scale));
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
            eta_qs,
            eta_qs_y,
            eta_qs_lf: est(&self.lf, zeta / self.area),
            delta_y2: dy2,
            delta2: Estimate::from(&self.delta2),
            delta_y_rms: Estimate {
                mean: rms,
                err: dy2.err / (2.0 * rms),
            },
            z_affine: Estimate::from(&self.z_affine),
            z: Estimate::from(&self.z),
            energy: Estimate::from(&self.energy),
            max_energy: self.max_energy,
            unconverged_steps: unconverged,
            stop_reasons: self.stops.clone(),
            force_evaluations: self.evaluations,
            force_evaluations_per_step: self.evaluations as f64 / self.steps.max(1) as f64,
            iterations: self.iterations,
            histogram_outliers: self.hist.under + self.hist.over,
        }
    }
}

/// The QS summary (`summary.json` of `jamflow qs`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QsSummary {
    pub n: usize,
    pub area: f64,
    pub zeta: f64,
    pub steps: u64,
    /// `η_QS(ν)` keyed by [`nu_key`].
    pub eta_qs: BTreeMap<String, Estimate>,
    /// y-only `η_QS(ν)`.
    pub eta_qs_y: BTreeMap<String, Estimate>,
    /// `η_QS,LF`.
    pub eta_qs_lf: Estimate,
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
    /// Largest energy after a minimisation.
    pub max_energy: f64,
    /// Steps whose minimisation did not converge.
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
pub const CSV_HEADER: &str = "step,strain,energy_affine,energy,iterations,evaluations,curvatures,stop,force_norm,max_force,max_overlap_affine,max_overlap,z_affine,z,delta_y2,delta2,delta_max,lf_pairs,lf_sum";

/// One per-step CSV row (floats in shortest round-trip form).
pub fn csv_row(r: &StepRecord, n: usize) -> String {
    let n = n as f64;
    format!(
        "{},{:?},{:?},{:?},{},{},{},{},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{},{:?}",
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
        r.lf_sum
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
}
