//! The P(Δ_y) figures and the shoulder rows: Fig. 2b–c (P(Δ_y) at the plan's
//! `flow_phi`, ν = 1, for every flow rate at ζ and at the small ζ, with the QS
//! histogram), Fig. 3 (P(Δ_y) per model — ν = 2/3, 1, 4/3, LF and QS — at each
//! of the plan's `fig3_phis`), and the shoulder of P(Δ_y) at `flow_phi` for QS
//! and for MD ν = 1 at each of the plan's `shoulder_rates`
//! ([`super::super::shoulder`], the one definition): of one run, and the mean
//! over the plan's independent replicas of each of those jobs ([`replica_row`]).
//!
//! Contract: histograms of finished jobs only, points with positive density
//! only (log axes).

use super::jobs::Study;
use super::table::row;
use super::{Est, Row};
use crate::plot::{Figure, Series, Style};
use crate::reproduce::shoulder::{jackknife, shoulder};
use crate::reproduce::{Kind, Model};

/// Histogram points with positive density (for a log axis).
fn positive(h: &[(f64, f64, f64)]) -> Vec<(f64, f64)> {
    h.iter().filter(|p| p.1 > 0.0).map(|p| (p.0, p.1)).collect()
}

/// Fig. 2b and 2c, in that order.
pub fn fig2bc(st: &Study) -> anyhow::Result<Vec<Figure>> {
    let plan = st.plan;
    let fphi = plan.flow_phi;
    let mut figs = Vec::new();
    for (tag, z) in [("b", plan.zeta), ("c", plan.zeta_small)] {
        let mut f = Figure {
            title: format!("Fig. 2{tag}: P(Δ_y) at φ = {fphi}, ν = 1, ζ = {z}"),
            x_label: "Δ_y = c_y/γ̇".into(),
            y_label: "P(Δ_y)".into(),
            log_x: false,
            log_y: true,
            series: Vec::new(),
        };
        for &r in &plan.flow_rates {
            let kind = Kind::Md {
                phi: fphi,
                model: Model::Drag(1.0),
                zeta: z,
                rate: r,
            };
            if let Some(h) = st.histogram(&kind)? {
                f.series.push(Series::line(
                    format!("γ̇ = {r:e}"),
                    positive(&h),
                    Style::Line,
                ));
            }
        }
        if let Some(h) = st.histogram(&Kind::Qs { phi: fphi })? {
            f.series
                .push(Series::line("QS", positive(&h), Style::Dashed));
        }
        figs.push(f);
    }
    Ok(figs)
}

/// Fig. 3, one figure per φ of `fig3_phis`.
pub fn fig3(st: &Study) -> anyhow::Result<Vec<(f64, Figure)>> {
    let plan = st.plan;
    let mut figs = Vec::new();
    for &phi in &plan.fig3_phis {
        let mut f = Figure {
            title: format!(
                "Fig. 3: P(Δ_y) at φ = {phi} (MD γ̇ = {}, ζ = {}, {})",
                super::rates_label(plan),
                plan.zeta,
                super::lf_gap_label(plan)
            ),
            x_label: "Δ_y".into(),
            y_label: "P(Δ_y)".into(),
            log_x: false,
            log_y: true,
            series: Vec::new(),
        };
        for model in [
            Model::Drag(2.0 / 3.0),
            Model::Drag(1.0),
            Model::Drag(4.0 / 3.0),
            Model::Lf,
        ] {
            let kind = Kind::Md {
                phi,
                model,
                zeta: plan.zeta,
                rate: plan.rate(model),
            };
            if let Some(h) = st.histogram(&kind)? {
                f.series.push(Series::line(
                    format!("MD {}", model.label()),
                    positive(&h),
                    Style::Line,
                ));
            }
        }
        if let Some(h) = st.histogram(&Kind::Qs { phi })? {
            f.series
                .push(Series::line("QS", positive(&h), Style::Dashed));
        }
        figs.push((phi, f));
    }
    Ok(figs)
}

/// The shoulder rows, for each of [`crate::reproduce::Plan::shoulder_jobs`] (QS,
/// then MD ν = 1 at each shoulder rate): one run's shoulder, whose error is the
/// width of the extremum and the jackknife over the job's blocks
/// ([`crate::reproduce::shoulder::jackknife`]) added in quadrature, both named in
/// the row (the width alone when the job has no blocks); then [`replica_row`].
pub fn shoulder_rows(st: &Study, rows: &mut Vec<Row>) -> anyhow::Result<()> {
    let fphi = st.plan.flow_phi;
    for (kind, count) in st.plan.shoulder_jobs() {
        let what = match &kind {
            Kind::Md { model, rate, .. } => format!("MD {}, γ̇ = {rate:e}", model.label()),
            Kind::Qs { .. } => "QS".to_string(),
        };
        let h = st.histogram(&kind)?;
        let blocks = match &h {
            Some(h) => st.blocks(&kind, h)?,
            None => None,
        };
        let s = h.as_ref().and_then(|h| shoulder(h));
        let jk = h
            .as_ref()
            .zip(blocks.as_ref())
            .and_then(|(h, b)| jackknife(h, b));
        let (est, how) = match (s, jk) {
            (Some(s), Some((j, b))) => (
                Some(Est {
                    value: s.value,
                    err: s.err.hypot(j),
                }),
                format!(
                    "error: extremum width {:.2} ⊕ jackknife over {b} blocks {j:.2}",
                    s.err
                ),
            ),
            (s, _) if blocks.is_none() => (s, "error: extremum width; no blocks file".into()),
            (s, _) => (
                s,
                "error: extremum width; jackknife n/a: fewer than 2 blocks, or a histogram \
                 without one block has no shoulder"
                    .into(),
            ),
        };
        rows.push(row(
            &format!("shoulder of P(Δ_y), {what}, φ = {fphi} ({how})"),
            est,
            "≈ 4",
            Some(4.0),
        ));
        if count >= 2 {
            rows.push(replica_row(st, &kind, count, &what)?);
        }
    }
    Ok(())
}

/// The shoulder over `count` independent runs of `kind` (replicas from
/// independent starting configurations): the mean of the runs' shoulders `θ_k`
/// with error `s/√m`, `s` their standard deviation (`m − 1` in its
/// denominator) over the `m` runs that finished and have a shoulder. `s` is
/// the error of one run between realisations; the row names it beside the
/// values, to be compared with the single run's error of the row before. No
/// value with fewer than 2 such runs.
pub fn replica_row(st: &Study, kind: &Kind, count: u32, what: &str) -> anyhow::Result<Row> {
    let fphi = st.plan.flow_phi;
    let mut theta = Vec::new();
    let (mut unfinished, mut none) = (0, 0);
    for k in 0..count {
        match st.replica_histogram(kind, k)? {
            None => unfinished += 1,
            Some(h) => match shoulder(&h) {
                Some(s) => theta.push(s.value),
                None => none += 1,
            },
        }
    }
    let m = theta.len();
    let mut missing = String::new();
    if unfinished > 0 {
        missing.push_str(&format!("; {unfinished} unfinished"));
    }
    if none > 0 {
        missing.push_str(&format!("; {none} without a shoulder"));
    }
    let values: Vec<String> = theta.iter().map(|t| format!("{t:.2}")).collect();
    let (est, spread) = match mean_of_runs(&theta) {
        Some((e, sd)) => (Some(e), format!("; standard deviation {sd:.2}")),
        None => (None, String::new()),
    };
    Ok(row(
        &format!(
            "shoulder of P(Δ_y), {what}, φ = {fphi}, mean of {m} of {count} independent runs \
             (per run: {}{spread}{missing}; error: standard deviation / √{m})",
            values.join(", ")
        ),
        est,
        "≈ 4",
        Some(4.0),
    ))
}

/// The mean of independent estimates `θ_k` with its standard error `s/√m`, and
/// their standard deviation `s = √(Σ (θ_k − θ̄)² / (m − 1))`; `None` for `m < 2`.
fn mean_of_runs(theta: &[f64]) -> Option<(Est, f64)> {
    let m = theta.len();
    if m < 2 {
        return None;
    }
    let mean = theta.iter().sum::<f64>() / m as f64;
    let sd = (theta.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / (m - 1) as f64).sqrt();
    let err = sd / (m as f64).sqrt();
    Some((Est { value: mean, err }, sd))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_of_runs_is_the_sample_mean_with_its_standard_error() {
        assert!(mean_of_runs(&[]).is_none());
        assert!(mean_of_runs(&[5.8]).is_none());
        // The five MD realisations of the HISTORY: mean 5.8, sd 1.27.
        let (e, sd) = mean_of_runs(&[5.8, 4.3, 5.8, 5.3, 7.8]).unwrap();
        assert!((e.value - 5.8).abs() < 1e-12);
        let want_sd = (6.5f64 / 4.0).sqrt();
        assert!((sd - want_sd).abs() < 1e-12, "{sd}");
        assert!((e.err - want_sd / 5f64.sqrt()).abs() < 1e-12);
        let (e, sd) = mean_of_runs(&[2.0, 2.0]).unwrap();
        assert_eq!((e.value, e.err, sd), (2.0, 0.0, 0.0));
    }
}
