//! Fig. 1 and its rows: η/ζ against φ for every model (MD ν = 1, MD LF, QS
//! ν = 1, QS LF over both pair sets), the power-law fits (φ_c fixed at
//! [`PHI_C`] and free) drawn on the figure and given as α rows, the plateau
//! check of MD at the largest φ, and η_QS,LF/η_MD,LF for both QS pair sets.
//!
//! Contract: η/ζ is MD `eta/ζ`, QS `eta_qs["1"]/ζ`, `eta_qs_lf/ζ` and
//! `eta_qs_lf_contacts/ζ`; only finished jobs enter a curve or a fit.

use super::jobs::{available, est, of, Study};
use super::table::{fit_row, fmt_value, ratio, row};
use super::{Est, Row, PHI_C};
use crate::plot::{Figure, Series, Style};
use crate::reproduce::Model;
use serde_json::Value;

/// One model's η/ζ per φ of the plan (`None` for an unfinished job).
pub type Curve = (String, Vec<Option<Est>>);

/// The curves of Fig. 1 in their order — MD ν = 1, MD LF, QS ν = 1, QS LF,
/// QS LF (contacts) — and the QS summaries per φ they were read from.
pub fn curves(st: &Study) -> anyhow::Result<(Vec<Curve>, Vec<Option<Value>>)> {
    let plan = st.plan;
    let zeta = plan.zeta;
    let scale = |e: Est| Est {
        value: e.value / zeta,
        err: e.err / zeta,
    };
    let mut curves: Vec<Curve> = Vec::new();
    for model in [Model::Drag(1.0), Model::Lf] {
        let v = plan
            .phis
            .iter()
            .map(|&p| {
                let s = st.md(p, model, zeta, plan.rate(model))?;
                of(s.as_ref(), "eta", |v| est(v, "eta").map(scale))
            })
            .collect::<anyhow::Result<_>>()?;
        curves.push((format!("MD {}", model.label()), v));
    }
    let qs_sums: Vec<Option<Value>> = plan
        .phis
        .iter()
        .map(|&p| st.qs(p))
        .collect::<anyhow::Result<_>>()?;
    let qs_eta = |s: &Value| s.get("eta_qs").and_then(|m| est(m, "1")).map(scale);
    curves.push((
        "QS ν = 1".into(),
        qs_sums
            .iter()
            .map(|s| of(s.as_ref(), "eta_qs[1]", qs_eta))
            .collect::<anyhow::Result<_>>()?,
    ));
    for (label, key) in [
        ("QS LF", "eta_qs_lf"),
        ("QS LF (contacts)", "eta_qs_lf_contacts"),
    ] {
        curves.push((
            label.into(),
            qs_sums
                .iter()
                .map(|s| of(s.as_ref(), key, |v| est(v, key).map(scale)))
                .collect::<anyhow::Result<_>>()?,
        ));
    }
    Ok((curves, qs_sums))
}

/// Fig. 1, linear in φ and log–log against φ_c − φ, with both fits of every
/// curve drawn in its colour (φ_c fixed dashed, free dotted); pushes the α rows.
pub fn fig1(st: &Study, curves: &[Curve], rows: &mut Vec<Row>) -> (Figure, Figure) {
    let plan = st.plan;
    let mut fig1 = Figure {
        title: format!(
            "Fig. 1: η/ζ vs φ (N = {}, ζ = {}, MD γ̇ = {}, {})",
            plan.n,
            plan.zeta,
            super::rates_label(plan),
            super::lf_gap_label(plan)
        ),
        x_label: "φ".into(),
        y_label: "η/ζ".into(),
        log_x: false,
        log_y: true,
        series: Vec::new(),
    };
    let mut fig1b = Figure {
        title: format!(
            "Fig. 1 (log–log): η/ζ vs φ_c − φ, φ_c = {PHI_C} ({})",
            super::lf_gap_label(plan)
        ),
        x_label: "φ_c − φ".into(),
        y_label: "η/ζ".into(),
        log_x: true,
        log_y: true,
        series: Vec::new(),
    };
    let paper_alpha = [
        ("MD ν = 1", Some(2.2)),
        ("MD LF", None),
        ("QS ν = 1", Some(2.2)),
        ("QS LF", None),
        ("QS LF (contacts)", None),
    ];
    let (lo, hi) = (plan.phis[0], plan.phis[plan.phis.len() - 1]);
    let grid: Vec<f64> = (0..50).map(|k| lo + (hi - lo) * k as f64 / 49.0).collect();
    for (ci, ((label, all_ys), (_, pv))) in curves.iter().zip(paper_alpha).enumerate() {
        let (phis, ys) = available(&plan.phis, all_ys);
        let pts: Vec<(f64, f64)> = phis.iter().zip(&ys).map(|(&p, e)| (p, e.value)).collect();
        let errs: Vec<f64> = ys.iter().map(|e| e.err).collect();
        fig1.series
            .push(Series::points(label.clone(), pts.clone(), Some(errs.clone())).colored(ci));
        fig1b.series.push(
            Series::points(
                label.clone(),
                pts.iter().map(|&(p, y)| (PHI_C - p, y)).collect(),
                Some(errs),
            )
            .colored(ci),
        );
        let paper = if pv.is_some() {
            "≈ 2.2"
        } else {
            "— (not quoted)"
        };
        let fits = fit_row(rows, &format!("α, {label}"), &phis, &ys, paper, pv);
        for (fit, style, what) in [
            (fits.fixed, Style::Dashed, format!("φ_c = {PHI_C} fixed")),
            (
                fits.free,
                Style::Dotted,
                fits.free
                    .map(|f| format!("φ_c = {:.3} free", f.phi_c))
                    .unwrap_or_default(),
            ),
        ] {
            let Some(f) = fit else { continue };
            let name = format!("{label} fit, {what}: α = {:.2}", f.alpha);
            fig1.series.push(
                Series::line(
                    name.clone(),
                    grid.iter().map(|&p| (p, f.eval(p))).collect(),
                    style,
                )
                .colored(ci),
            );
            fig1b.series.push(
                Series::line(
                    name,
                    grid.iter().map(|&p| (PHI_C - p, f.eval(p))).collect(),
                    style,
                )
                .colored(ci),
            );
        }
    }
    (fig1, fig1b)
}

/// The plateau check at the largest φ: η at the model's rate over η at its
/// plateau-check rate, for MD ν = 1 and MD LF (1 on the small-rate plateau).
pub fn plateau_rows(st: &Study, rows: &mut Vec<Row>) -> anyhow::Result<()> {
    let plan = st.plan;
    let top = *plan.phis.last().expect("phis");
    for model in [Model::Drag(1.0), Model::Lf] {
        let reg = plan.regime(model);
        let a = st
            .md(top, model, plan.zeta, reg.rate)?
            .and_then(|s| est(&s, "eta"));
        let b = st
            .md(top, model, plan.zeta, reg.plateau_rate)?
            .and_then(|s| est(&s, "eta"));
        rows.push(row(
            &format!(
                "plateau check, MD {}: η(γ̇ = {:e}) / η(γ̇ = {:e}) at φ = {top}",
                model.label(),
                reg.rate,
                reg.plateau_rate
            ),
            a.zip(b).map(|(a, b)| ratio(a, b)),
            "1 on the plateau",
            Some(1.0),
        ));
    }
    Ok(())
}

/// η_QS,LF/η_MD,LF for both QS pair sets (curves 3 and 4 over curve 1 of
/// [`curves`]): the mean over the φ where both finished, and each φ's value;
/// `gap` is the study's LF gap (`Plan::lf_gap`).
pub fn lf_ratio_rows(curves: &[Curve], gap: f64, rows: &mut Vec<Row>) {
    for (ci, set) in [
        (
            3,
            format!("S = pairs with gap < {gap} after the affine move (the MD LF model's pairs)"),
        ),
        (4, "S = pairs overlapping after the affine move".to_string()),
    ] {
        let lf_ratios: Vec<Est> = curves[ci]
            .1
            .iter()
            .zip(&curves[1].1)
            .filter_map(|(q, m)| Some(ratio((*q)?, (*m)?)))
            .collect();
        let k = lf_ratios.len() as f64;
        let mean = lf_ratios.iter().map(|e| e.value).sum::<f64>() / k;
        let err = (lf_ratios.iter().map(|e| e.err * e.err).sum::<f64>()).sqrt() / k;
        let each: Vec<String> = lf_ratios.iter().map(|e| fmt_value(e.value)).collect();
        rows.push(row(
            &format!(
                "η_QS,LF / η_MD,LF, {set} (mean over φ of Fig. 1; per φ: {})",
                if each.is_empty() {
                    "—".to_string()
                } else {
                    each.join(", ")
                }
            ),
            (!lf_ratios.is_empty()).then_some(Est { value: mean, err }),
            "≈ 1.5",
            Some(1.5),
        ));
    }
}
