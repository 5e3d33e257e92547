//! Fig. 2a and the collapse rows: flow curves σ(γ̇) at the plan's `flow_phi`
//! for ν = 2/3, 1, 4/3 at ζ and ν = 1 at the small ζ, with the QS predictions
//! σ = η_QS(ν) γ̇^ν as lines; and σ_MD/(η_QS(ν) γ̇^ν) = η_MD/η_QS(ν) at the
//! smallest flow rate (the paper's central claim: ≈ 1 on the small-rate plateau).
//!
//! Contract: the QS line of a curve at ζ' is η_QS(ν) ζ'/ζ (η_QS ∝ ζ, and the QS
//! job runs at ζ); points of unfinished jobs are left out.

use super::jobs::{est, of, Study};
use super::table::{ratio, row};
use super::Row;
use crate::plot::{Figure, Series, Style};
use crate::qs::observe::nu_key;
use crate::reproduce::Model;
use serde_json::Value;

/// Fig. 2a.
pub fn fig2a(st: &Study, qs_flow: Option<&Value>) -> anyhow::Result<Figure> {
    let plan = st.plan;
    let (fphi, zeta) = (plan.flow_phi, plan.zeta);
    let mut fig = Figure {
        title: format!("Fig. 2a: flow curves at φ = {fphi} (lines: QS σ = η_QS(ν) γ̇^ν)"),
        x_label: "γ̇".into(),
        y_label: "σ".into(),
        log_x: true,
        log_y: true,
        series: Vec::new(),
    };
    let flows = [
        (Model::Drag(2.0 / 3.0), zeta),
        (Model::Drag(1.0), zeta),
        (Model::Drag(4.0 / 3.0), zeta),
        (Model::Drag(1.0), plan.zeta_small),
    ];
    let (lo, hi) = (
        plan.flow_rates[0],
        plan.flow_rates[plan.flow_rates.len() - 1],
    );
    for (ci, (model, z)) in flows.into_iter().enumerate() {
        let mut pts = Vec::new();
        let mut errs = Vec::new();
        for &r in &plan.flow_rates {
            let s = st.md(fphi, model, z, r)?;
            if let Some(e) = of(s.as_ref(), "shear_stress", |v| est(v, "shear_stress"))? {
                pts.push((r, e.value));
                errs.push(e.err);
            }
        }
        let label = format!("MD {}, ζ = {z}", model.label());
        fig.series
            .push(Series::points(label.clone(), pts, Some(errs)).colored(ci));
        let key = nu_key(model.nu());
        let eta_qs = qs_flow.and_then(|v| v.get("eta_qs"));
        if let Some(eq) = eta_qs.and_then(|m| est(m, &key)) {
            let nu = model.nu();
            let eta = eq.value * z / zeta;
            let grid: Vec<(f64, f64)> = (0..30)
                .map(|k| lo * (hi / lo).powf(k as f64 / 29.0))
                .map(|r| (r, eta * r.powf(nu)))
                .collect();
            fig.series.push(
                Series::line(
                    format!("QS {}, ζ = {z}", model.label()),
                    grid,
                    Style::Dashed,
                )
                .colored(ci),
            );
        }
    }
    Ok(fig)
}

/// The collapse rows, ν = 2/3, 1, 4/3 at ζ.
pub fn collapse_rows(
    st: &Study,
    qs_flow: Option<&Value>,
    rows: &mut Vec<Row>,
) -> anyhow::Result<()> {
    let plan = st.plan;
    let fphi = plan.flow_phi;
    let slow = plan
        .flow_rates
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    for nu in [2.0 / 3.0, 1.0, 4.0 / 3.0] {
        let model = Model::Drag(nu);
        let md_eta = st
            .md(fphi, model, plan.zeta, slow)?
            .and_then(|s| est(&s, "eta"));
        let qs_eta = qs_flow
            .and_then(|v| v.get("eta_qs"))
            .and_then(|m| est(m, &nu_key(nu)));
        rows.push(row(
            &format!(
                "collapse σ_MD / (η_QS(ν) γ̇^ν), {}, φ = {fphi}, γ̇ = {slow:e}",
                model.label()
            ),
            md_eta.zip(qs_eta).map(|(a, b)| ratio(a, b)),
            "1 (on the small-rate plateau)",
            Some(1.0),
        ));
    }
    Ok(())
}
