//! The coordination rows at the plan's `flow_phi`: Z = 2·(overlapping pairs)/N
//! for every MD model at its Fig. 1 rate (mean over the steady state), for QS
//! after the minimisation (0 below jamming by construction) and after the
//! affine move (`z_affine`), and the fraction of QS steps ending jammed
//! (E > 0 after the minimisation: a count, shown without an error bar).

use super::jobs::{est, Study};
use super::table::row;
use super::{Est, Row};
use crate::reproduce::Model;
use serde_json::Value;

/// Pushes the Z rows and the jammed fraction.
pub fn rows(st: &Study, qs_flow: Option<&Value>, rows: &mut Vec<Row>) -> anyhow::Result<()> {
    let plan = st.plan;
    let fphi = plan.flow_phi;
    for model in [
        Model::Drag(2.0 / 3.0),
        Model::Drag(1.0),
        Model::Drag(4.0 / 3.0),
        Model::Lf,
    ] {
        let rate = plan.rate(model);
        let s = st.md(fphi, model, plan.zeta, rate)?;
        rows.push(row(
            &format!("Z, MD {}, φ = {fphi}, γ̇ = {rate:e}", model.label()),
            s.and_then(|s| est(&s, "z")),
            "≲ 4 … < 1 (model-dependent)",
            None,
        ));
    }
    rows.push(row(
        &format!("Z, QS after the minimisation (0 below jamming), φ = {fphi}"),
        qs_flow.and_then(|v| est(v, "z")),
        "differs from MD",
        None,
    ));
    rows.push(row(
        &format!("Z, QS after the affine move, φ = {fphi}"),
        qs_flow.and_then(|v| est(v, "z_affine")),
        "— (not quoted)",
        None,
    ));
    rows.push(row(
        &format!("fraction of QS steps ending jammed (E > 0), φ = {fphi}"),
        qs_flow.and_then(|v| {
            let jammed = v.get("jammed_steps")?.as_f64()?;
            let observed = v.get("steps_observed")?.as_f64()?;
            // A count, not an estimate: no error bar (NaN prints none).
            (observed > 0.0).then(|| Est {
                value: jammed / observed,
                err: f64::NAN,
            })
        }),
        "0 (QS below jamming)",
        None,
    ));
    Ok(())
}
