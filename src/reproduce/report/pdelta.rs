//! The P(Δ_y) figures and the shoulder rows: Fig. 2b–c (P(Δ_y) at the plan's
//! `flow_phi`, ν = 1, for every flow rate at ζ and at the small ζ, with the QS
//! histogram), Fig. 3 (P(Δ_y) per model — ν = 2/3, 1, 4/3, LF and QS — at each
//! of the plan's `fig3_phis`), and the shoulder of P(Δ_y) at `flow_phi` for QS
//! and for MD ν = 1 at the smallest flow rate ([`super::super::shoulder`], the
//! one definition).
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
                "Fig. 3: P(Δ_y) at φ = {phi} (MD γ̇ = {}, ζ = {})",
                super::rates_label(plan),
                plan.zeta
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

/// The shoulder rows: QS, then MD ν = 1 at the first flow rate. The error is
/// the width of the extremum and the jackknife over the job's blocks
/// ([`crate::reproduce::shoulder::jackknife`]) added in quadrature, both named
/// in the row (the width alone when the job has no blocks).
pub fn shoulder_rows(st: &Study, rows: &mut Vec<Row>) -> anyhow::Result<()> {
    let plan = st.plan;
    let fphi = plan.flow_phi;
    let md = Kind::Md {
        phi: fphi,
        model: Model::Drag(1.0),
        zeta: plan.zeta,
        rate: plan.flow_rates[0],
    };
    for (what, kind) in [
        ("QS".to_string(), Kind::Qs { phi: fphi }),
        (format!("MD ν = 1, γ̇ = {:e}", plan.flow_rates[0]), md),
    ] {
        let h = st.histogram(&kind)?;
        let blocks = st.blocks(&kind)?;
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
    }
    Ok(())
}
