//! The comparison table: rows of (quantity, jamflow's estimate, the paper's
//! value, the deviation), their formatting as markdown and CSV, ratios of
//! estimates, and the rows of a power-law fit.
//!
//! Contract: a row's deviation is (jamflow − paper)/paper in percent and, where
//! jamflow has a finite non-zero error, in units of it; a quantity that cannot
//! be computed shows "—" (no estimate) or says why in its label (a fit that
//! cannot be made); values below 10⁻² print in scientific notation.

use super::{Est, Report, Row, PHI_C};
use crate::fit::{fit_fixed, fit_free, PowerLaw};
use std::fmt::Write as _;

/// `a/b`, the relative errors of both added in quadrature.
pub fn ratio(a: Est, b: Est) -> Est {
    let v = a.value / b.value;
    Est {
        value: v,
        err: v.abs() * ((a.err / a.value).powi(2) + (b.err / b.value).powi(2)).sqrt(),
    }
}

/// Whether `v` is shown in scientific notation (non-zero and below 10⁻², where
/// four decimals would hide it).
/// four decimals would hide it).
fn small(v: f64) -> bool {
    v != 0.0 && v.abs() < 1e-2
}

fn fmt(e: Option<Est>) -> String {
    match e {
        Some(e) if !e.value.is_finite() => "n/a (not finite)".into(),
        Some(e) if small(e.value) && e.err.is_finite() => {
            format!("{:.3e} ± {:.1e}", e.value, e.err)
        }
        Some(e) if small(e.value) => format!("{:.3e}", e.value),
        Some(e) if e.err.is_finite() => format!("{:.4} ± {:.2}", e.value, e.err),
        Some(e) => format!("{:.4}", e.value),
        None => "—".into(),
    }
}

/// A value in a row's label: three decimals, or three significant digits when small.
pub fn fmt_value(v: f64) -> String {
    if small(v) {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
    }
}

fn deviation(e: Option<Est>, paper: Option<f64>) -> String {
    match (e, paper) {
        (Some(e), Some(p)) if e.value.is_finite() => {
            let rel = (e.value - p) / p * 100.0;
            if e.err.is_finite() && e.err > 0.0 {
                format!("{:+.0} % ({:+.1} σ)", rel, (e.value - p) / e.err)
            } else {
                format!("{rel:+.0} %")
            }
        }
        _ => "—".into(),
    }
}

pub fn row(quantity: &str, e: Option<Est>, paper: &str, paper_value: Option<f64>) -> Row {
    Row {
        quantity: quantity.into(),
        jamflow: e,
        paper: paper.into(),
        deviation: deviation(e, paper_value),
    }
}

/// The fits of one data set: φ_c fixed at [`PHI_C`] and φ_c free (`None` where
/// the fit cannot be made; its row says why).
pub struct Fits {
    pub fixed: Option<PowerLaw>,
    pub free: Option<PowerLaw>,
}

/// Why a fit cannot be made, for its row's label (e.g. too few points, η ≤ 0).
pub fn fit_failure(e: &crate::Error) -> String {
    match e {
        crate::Error::InvalidParameter { value, reason, .. } => {
            format!("n/a: {reason}, got {value}")
        }
        other => format!("n/a: {other}"),
    }
}

/// Pushes the φ_c-fixed and φ_c-free rows of a power-law fit (a fit that cannot
/// be made says why in its row) and returns both fits.
pub fn fit_row(
    rows: &mut Vec<Row>,
    what: &str,
    phis: &[f64],
    ys: &[Est],
    paper: &str,
    pv: Option<f64>,
) -> Fits {
    let y: Vec<f64> = ys.iter().map(|e| e.value).collect();
    let s: Vec<f64> = ys
        .iter()
        .map(|e| {
            if e.err.is_finite() && e.err > 0.0 {
                e.err
            } else {
                0.05 * e.value.abs()
            }
        })
        .collect();
    let fixed = fit_fixed(phis, &y, &s, PHI_C);
    let free = fit_free(phis, &y, &s);
    let alpha = |f: &PowerLaw| Est {
        value: f.alpha,
        err: f.alpha_err,
    };
    rows.push(row(
        &match &fixed {
            Ok(_) => format!("{what} (φ_c = {PHI_C} fixed)"),
            Err(e) => format!("{what} (φ_c = {PHI_C} fixed; {})", fit_failure(e)),
        },
        fixed.as_ref().ok().map(alpha),
        paper,
        pv,
    ));
    rows.push(row(
        &format!(
            "{what} (φ_c free: {})",
            match &free {
                Ok(f) => format!("{:.4} ± {:.4}", f.phi_c, f.phi_c_err),
                Err(e) => fit_failure(e),
            }
        ),
        free.as_ref().ok().map(alpha),
        paper,
        pv,
    ));
    Fits {
        fixed: fixed.ok(),
        free: free.ok(),
    }
}

/// The table as markdown.
pub fn table_markdown(rep: &Report) -> String {
    let mut s = String::from("| quantity | jamflow | paper | deviation |\n|---|---|---|---|\n");
    for r in &rep.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            r.quantity,
            fmt(r.jamflow),
            r.paper,
            r.deviation
        );
    }
    s
}

/// The table as CSV.
pub fn table_csv(rep: &Report) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    let _ = w.write_record(["quantity", "value", "error", "paper", "deviation"]);
    for r in &rep.rows {
        let (v, e) = r.jamflow.map_or((String::new(), String::new()), |e| {
            (format!("{:?}", e.value), format!("{:?}", e.err))
        });
        let _ = w.write_record([r.quantity.as_str(), &v, &e, &r.paper, &r.deviation]);
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(value: f64, err: f64) -> Option<Est> {
        Some(Est { value, err })
    }

    #[test]
    fn values_print_with_their_errors_and_small_ones_in_scientific_notation() {
        assert_eq!(fmt(e(1.23456, 0.0432)), "1.2346 ± 0.04");
        assert_eq!(fmt(e(3.585e-3, 2.6e-3)), "3.585e-3 ± 2.6e-3");
        assert_eq!(fmt(e(0.18, f64::NAN)), "0.1800");
        assert_eq!(fmt(e(f64::INFINITY, 1.0)), "n/a (not finite)");
        assert_eq!(fmt(None), "—");
        assert_eq!(fmt_value(0.1234), "0.123");
        assert_eq!(fmt_value(5.39e-4), "5.39e-4");
    }

    #[test]
    fn deviation_is_relative_and_in_units_of_the_error() {
        assert_eq!(deviation(e(1.1, 0.05), Some(1.0)), "+10 % (+2.0 σ)");
        assert_eq!(deviation(e(0.9, f64::NAN), Some(1.0)), "-10 %");
        assert_eq!(deviation(e(0.9, 0.0), Some(1.0)), "-10 %");
        assert_eq!(deviation(e(0.9, 0.1), None), "—");
        assert_eq!(deviation(None, Some(1.0)), "—");
    }

    #[test]
    fn ratio_adds_relative_errors_in_quadrature() {
        let r = ratio(
            Est {
                value: 6.0,
                err: 0.3,
            },
            Est {
                value: 2.0,
                err: 0.2,
            },
        );
        assert_eq!(r.value, 3.0);
        let want = 3.0 * (0.05f64.powi(2) + 0.1f64.powi(2)).sqrt();
        assert!((r.err - want).abs() < 1e-15, "{r:?}");
    }
}
