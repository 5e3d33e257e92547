//! The β rows and the paper's relation α = β(1+ν).
//!
//! Contract:
//! - β: power-law fits of √⟨Δ_y²⟩ against φ (QS `delta_y_rms`; MD ν = 1
//!   `√delta_y2`), φ_c fixed at [`super::PHI_C`] and free.
//! - α for the QS predictions ν = 2/3 and 4/3 (`eta_qs[ν]/ζ`), beside the
//!   paper's β(1+ν).
//! - The relation, two ways: the quotient of the fitted exponents
//!   α/(β(1+ν)) (φ_c fixed; its error treats α and β as independent, which
//!   they are not: both come from the same runs), and the exponent of η
//!   against √⟨Δ_y²⟩ over φ, d ln η / d ln √⟨Δ_y²⟩ = α/β, divided by 1+ν
//!   ([`crate::fit::fit_log_slope`]: needs no φ_c, and its error comes from the
//!   scatter of the φ points about the line, so the correlation of η and ⟨Δ_y²⟩
//!   within one run does not inflate it). Both are 1 when α = β(1+ν).
//! - At ν = 1 the relation is close to automatic (η(1) and ⟨Δ²⟩ are one second
//!   moment: by definition for QS, by the steady-state power balance for MD);
//!   ν = 2/3 and 4/3 test it on other moments of P(Δ).

use super::jobs::{est, of, Study};
use super::table::{fit_failure, fit_row, ratio, row};
use super::viscosity::Curve;
use super::{Est, Row};
use crate::fit::fit_log_slope;
use crate::qs::observe::nu_key;
use crate::reproduce::Model;
use serde_json::Value;

/// One data set of the relation: its label, ν, η/ζ and √⟨Δ_y²⟩ per φ.
struct Relation {
    label: String,
    nu: f64,
    eta: Vec<Option<Est>>,
    rms: Vec<Option<Est>>,
    beta: Option<crate::fit::PowerLaw>,
}

/// Pushes the β rows, the α rows of the QS predictions ν = 2/3 and 4/3, and
/// both forms of the relation (module doc). `curves` and `qs_sums` are those
/// of [`super::viscosity::curves`].
pub fn rows(
    st: &Study,
    curves: &[Curve],
    qs_sums: &[Option<Value>],
    rows: &mut Vec<Row>,
) -> anyhow::Result<()> {
    let plan = st.plan;
    let qs_rms: Vec<Option<Est>> = qs_sums
        .iter()
        .map(|s| of(s.as_ref(), "delta_y_rms", |v| est(v, "delta_y_rms")))
        .collect::<anyhow::Result<_>>()?;
    let (phis, ys) = super::jobs::available(&plan.phis, &qs_rms);
    let beta_qs = fit_row(rows, "β, QS √⟨Δ_y²⟩", &phis, &ys, "≈ 1.1", Some(1.1)).fixed;
    let md_rms: Vec<Option<Est>> = plan
        .phis
        .iter()
        .map(|&p| {
            let s = st.md(p, Model::Drag(1.0), plan.zeta, plan.drag.rate)?;
            of(s.as_ref(), "delta_y2", |v| {
                let e = est(v, "delta_y2")?;
                let r = e.value.sqrt();
                Some(Est {
                    value: r,
                    err: 0.5 * e.err / r,
                })
            })
        })
        .collect::<anyhow::Result<_>>()?;
    let (phis, ys) = super::jobs::available(&plan.phis, &md_rms);
    let beta_md = fit_row(rows, "β, MD ν = 1 √⟨Δ_y²⟩", &phis, &ys, "≈ 1.1", Some(1.1)).fixed;

    let mut relations = vec![
        Relation {
            label: "α, QS ν = 1".into(),
            nu: 1.0,
            eta: curves[2].1.clone(),
            rms: qs_rms.clone(),
            beta: beta_qs,
        },
        Relation {
            label: "α, MD ν = 1".into(),
            nu: 1.0,
            eta: curves[0].1.clone(),
            rms: md_rms,
            beta: beta_md,
        },
    ];
    for nu in [2.0 / 3.0, 4.0 / 3.0] {
        let key = nu_key(nu);
        let label = format!("α, QS ν = {}", if nu < 1.0 { "2/3" } else { "4/3" });
        let eta: Vec<Option<Est>> = qs_sums
            .iter()
            .map(|s| {
                of(s.as_ref(), &format!("eta_qs[{key}]"), |v| {
                    v.get("eta_qs").and_then(|m| est(m, &key)).map(|e| Est {
                        value: e.value / plan.zeta,
                        err: e.err / plan.zeta,
                    })
                })
            })
            .collect::<anyhow::Result<_>>()?;
        let (phis, ys) = super::jobs::available(&plan.phis, &eta);
        let predicted = 1.1 * (1.0 + nu);
        fit_row(
            rows,
            &label,
            &phis,
            &ys,
            &format!("≈ {predicted:.1} (β(1+ν), β ≈ 1.1)"),
            Some(predicted),
        );
        relations.push(Relation {
            label,
            nu,
            eta,
            rms: qs_rms.clone(),
            beta: beta_qs,
        });
    }

    // The quotient of the φ_c-fixed exponents.
    let alpha_of = |rows: &[Row], label: &str| {
        rows.iter()
            .find(|r| r.quantity.starts_with(label) && r.quantity.contains("fixed"))
            .and_then(|r| r.jamflow)
    };
    for r in &relations {
        if let (Some(a), Some(b)) = (alpha_of(rows, &r.label), r.beta) {
            rows.push(row(
                &format!("{} / (β (1+ν)), φ_c fixed", r.label),
                Some(ratio(
                    a,
                    Est {
                        value: (1.0 + r.nu) * b.alpha,
                        err: (1.0 + r.nu) * b.alpha_err,
                    },
                )),
                "1 (α = β(1+ν))",
                Some(1.0),
            ));
        }
    }
    // The exponent of η against √⟨Δ_y²⟩, over the φ where both finished.
    for r in &relations {
        let pts: Vec<(Est, Est)> = r
            .rms
            .iter()
            .zip(&r.eta)
            .filter_map(|(x, y)| Some(((*x)?, (*y)?)))
            .collect();
        let col = |f: fn(&(Est, Est)) -> f64| pts.iter().map(f).collect::<Vec<f64>>();
        let fit = fit_log_slope(
            &col(|p| p.0.value),
            &col(|p| p.0.err),
            &col(|p| p.1.value),
            &col(|p| p.1.err),
            1.0 + r.nu,
        );
        let what = r.label.trim_start_matches("α, ");
        let quantity = format!(
            "d ln η / d ln √⟨Δ_y²⟩ / (1+ν), {what} (slope over φ, no φ_c; error from the scatter{})",
            match &fit {
                Ok(f) => format!(", {} dof", f.dof),
                Err(e) => format!("; {}", fit_failure(e)),
            }
        );
        rows.push(row(
            &quantity,
            fit.ok().map(|f| Est {
                value: f.slope / (1.0 + r.nu),
                err: f.slope_err / (1.0 + r.nu),
            }),
            "1 (α = β(1+ν))",
            Some(1.0),
        ));
    }
    Ok(())
}
