//! Power-law fits of critical divergences, `y = A (φ_c − φ)^(−α)`.
//!
//! Contract:
//! - Data are `(φ_k, y_k, s_k)` with `y_k > 0` and standard errors `s_k > 0`
//!   (use `s_k = y_k` times a constant for unweighted relative errors). Fits are
//!   weighted least squares in log space: residuals `(ln y_k − ln A + α ln(φ_c − φ_k)) / (s_k / y_k)`.
//! - [`fit_fixed`]: φ_c given; linear in `(ln A, α)`, solved exactly.
//! - [`fit_free`]: φ_c free (must exceed every φ_k); Levenberg–Marquardt on
//!   `(ln A, α, φ_c)` started from the best φ_c of a scan of [`fit_fixed`].
//! - Uncertainties: the square roots of the diagonal of `(JᵀJ)⁻¹` (J the Jacobian
//!   of the weighted residuals), multiplied by `√(χ²/dof)` when that exceeds 1
//!   (the data scatter more than their error bars say). With `dof = 0` the
//!   uncertainty is reported as infinite, never as zero.
//! - Invalid data (fewer points than parameters, non-positive `y` or `s`,
//!   `φ_k ≥ φ_c`, non-finite values) is an error, not a NaN fit.

use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Result of a power-law fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PowerLaw {
    /// Amplitude `A`.
    pub amplitude: f64,
    /// Exponent `α` (positive for a divergence).
    pub alpha: f64,
    /// Standard error of `α`.
    pub alpha_err: f64,
    /// Critical point `φ_c` (fixed or fitted).
    pub phi_c: f64,
    /// Standard error of `φ_c` (0 when fixed).
    pub phi_c_err: f64,
    /// `χ²` of the weighted log residuals.
    pub chi2: f64,
    /// Degrees of freedom `n − parameters`.
    pub dof: usize,
}

impl PowerLaw {
    /// The fitted curve at `φ`.
    pub fn eval(&self, phi: f64) -> f64 {
        self.amplitude * (self.phi_c - phi).powf(-self.alpha)
    }
}

fn check(phi: &[f64], y: &[f64], s: &[f64], params: usize) -> Result<()> {
    if phi.len() != y.len() || phi.len() != s.len() {
        return Err(Error::param(
            "fit data",
            phi.len(),
            "φ, y and errors must have equal lengths",
        ));
    }
    if phi.len() < params {
        return Err(Error::param(
            "fit data",
            phi.len(),
            format!("need at least {params} points"),
        ));
    }
    for k in 0..phi.len() {
        if !(phi[k].is_finite() && y[k].is_finite() && y[k] > 0.0 && s[k].is_finite() && s[k] > 0.0)
        {
            return Err(Error::param(
                "fit data",
                format!("(φ={}, y={}, s={})", phi[k], y[k], s[k]),
                "needs finite φ, y > 0 and error > 0",
            ));
        }
    }
    Ok(())
}

/// Scale of the error bars: `√(χ²/dof)` if above 1, else 1; infinite for dof = 0.
fn scatter(chi2: f64, dof: usize) -> f64 {
    if dof == 0 {
        f64::INFINITY
    } else {
        (chi2 / dof as f64).sqrt().max(1.0)
    }
}

/// Fit with φ_c fixed: weighted linear regression of `ln y` on `−ln(φ_c − φ)`.
pub fn fit_fixed(phi: &[f64], y: &[f64], s: &[f64], phi_c: f64) -> Result<PowerLaw> {
    check(phi, y, s, 2)?;
    if let Some(&bad) = phi.iter().find(|&&p| p >= phi_c) {
        return Err(Error::param(
            "phi",
            bad,
            format!("must be below φ_c = {phi_c}"),
        ));
    }
    // Model ln y = a + α x with x = −ln(φ_c − φ); the error of ln y is s/y.
    let u: Vec<f64> = phi.iter().map(|p| -(phi_c - p).ln()).collect();
    let v: Vec<f64> = y.iter().map(|y| y.ln()).collect();
    let inv: Vec<f64> = y.iter().zip(s).map(|(y, s)| y / s).collect();
    let l = line(&u, &v, &inv)?;
    Ok(PowerLaw {
        amplitude: l.intercept.exp(),
        alpha: l.slope,
        alpha_err: l.slope_var.sqrt() * scatter(l.chi2, l.dof),
        phi_c,
        phi_c_err: 0.0,
        chi2: l.chi2,
        dof: l.dof,
    })
}

/// A weighted straight line `v = a + b u` ([`line`]).
struct Line {
    intercept: f64,
    slope: f64,
    /// The formal variance of `b`, `Σw / (Σw Σwu² − (Σwu)²)`, from the errors alone.
    slope_var: f64,
    chi2: f64,
    dof: usize,
}

/// Weighted least squares of `v_k = a + b u_k` with inverse errors `q_k = 1/e_k`
/// (weights `w = q²`), solved exactly; `χ² = Σ (q (v − a − b u))²`, `dof = n − 2`.
fn line(u: &[f64], v: &[f64], q: &[f64]) -> Result<Line> {
    let (mut sw, mut su, mut sv, mut suu, mut suv) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..u.len() {
        let w = q[k].powi(2);
        sw += w;
        su += w * u[k];
        sv += w * v[k];
        suu += w * u[k] * u[k];
        suv += w * u[k] * v[k];
    }
    let det = sw * suu - su * su;
    if det <= 1e-12 * sw * suu {
        return Err(Error::param(
            "fit data",
            "all abscissae equal",
            "needs at least two distinct points",
        ));
    }
    let slope = (sw * suv - su * sv) / det;
    let intercept = (sv - slope * su) / sw;
    let chi2 = (0..u.len())
        .map(|k| ((v[k] - intercept - slope * u[k]) * q[k]).powi(2))
        .sum();
    Ok(Line {
        intercept,
        slope,
        slope_var: sw / det,
        chi2,
        dof: u.len() - 2,
    })
}

/// The exponent of a power-law relation `y = c x^s` between two measured
/// quantities (e.g. η against √⟨Δ_y²⟩ over φ, where α = β(1+ν) predicts
/// `s = 1+ν` without reference to φ_c) ([`fit_log_slope`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Slope {
    pub slope: f64,
    /// Standard error of `slope`, from the scatter of the points about the line.
    pub slope_err: f64,
    /// `χ²` with the effective-variance weights.
    pub chi2: f64,
    /// `n − 2`.
    pub dof: usize,
}

/// Fits `ln y = ln c + s ln x` to points `(x_k ± sx_k, y_k ± sy_k)`.
///
/// Weights: the effective variance at the expected slope `s0`,
/// `σ_k² = (sy_k/y_k)² + s0² (sx_k/x_k)²`, which sets only the points'
/// relative weights. Error: the formal error of the weighted line times
/// `√(χ²/dof)`, up or down: x and y of one point come from one run, so their
/// errors are correlated, which the formal error (treating them as
/// independent) ignores; the scatter of the points about the line, which are
/// independent runs, measures the error directly. Needs `n ≥ 3` (dof ≥ 1),
/// positive finite x, y and errors.
pub fn fit_log_slope(x: &[f64], sx: &[f64], y: &[f64], sy: &[f64], s0: f64) -> Result<Slope> {
    if x.len() != sx.len() || !s0.is_finite() {
        return Err(Error::param(
            "fit data",
            x.len(),
            "x and its errors must have equal lengths, s0 finite",
        ));
    }
    check(x, y, sy, 3)?;
    check(y, x, sx, 3)?;
    let u: Vec<f64> = x.iter().map(|x| x.ln()).collect();
    let v: Vec<f64> = y.iter().map(|y| y.ln()).collect();
    let inv: Vec<f64> = (0..x.len())
        .map(|k| {
            ((sy[k] / y[k]).powi(2) + (s0 * sx[k] / x[k]).powi(2))
                .sqrt()
                .recip()
        })
        .collect();
    let l = line(&u, &v, &inv)?;
    Ok(Slope {
        slope: l.slope,
        slope_err: (l.slope_var * l.chi2 / l.dof as f64).sqrt(),
        chi2: l.chi2,
        dof: l.dof,
    })
}

/// Weighted residuals and Jacobian for parameters `(ln A, α, φ_c)`.
fn residuals(phi: &[f64], y: &[f64], s: &[f64], p: &Vector3<f64>) -> (DVector<f64>, DMatrix<f64>) {
    let n = phi.len();
    let mut r = DVector::zeros(n);
    let mut j = DMatrix::zeros(n, 3);
    for k in 0..n {
        let w = y[k] / s[k];
        let gap = p[2] - phi[k];
        r[k] = w * (y[k].ln() - p[0] + p[1] * gap.ln());
        j[(k, 0)] = -w;
        j[(k, 1)] = w * gap.ln();
        j[(k, 2)] = w * p[1] / gap;
    }
    (r, j)
}

/// Fit with φ_c free (Levenberg–Marquardt from the best fixed-φ_c scan point).
pub fn fit_free(phi: &[f64], y: &[f64], s: &[f64]) -> Result<PowerLaw> {
    // Three parameters: with three points the fit is exact (dof = 0) and says
    // nothing about its own error.
    check(phi, y, s, 4)?;
    let top = phi.iter().copied().fold(f64::MIN, f64::max);
    // Scan φ_c ∈ (top, top + 0.2] on a log grid of gaps for a starting point.
    let mut best: Option<PowerLaw> = None;
    for k in 0..200 {
        let gap = 1e-4 * (2000.0f64).powf(k as f64 / 199.0);
        let f = fit_fixed(phi, y, s, top + gap)?;
        if best.is_none_or(|b| f.chi2 < b.chi2) {
            best = Some(f);
        }
    }
    let start = best.expect("the scan has points");
    let mut p = Vector3::new(start.amplitude.ln(), start.alpha, start.phi_c);
    let chi2_of = |p: &Vector3<f64>| residuals(phi, y, s, p).0.norm_squared();
    let mut chi2 = chi2_of(&p);
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let (r, j) = residuals(phi, y, s, &p);
        let jtj: Matrix3<f64> = (j.transpose() * &j).fixed_view::<3, 3>(0, 0).into();
        let g: Vector3<f64> = (j.transpose() * &r).fixed_view::<3, 1>(0, 0).into();
        let mut a = jtj;
        for d in 0..3 {
            a[(d, d)] *= 1.0 + lambda;
        }
        let Some(step) = a.lu().solve(&(-g)) else {
            break;
        };
        let mut q = p + step;
        if q[2] <= top {
            q[2] = 0.5 * (p[2] + top); // stay above every data point
        }
        let c = chi2_of(&q);
        if c < chi2 {
            let converged = (chi2 - c) <= 1e-14 * chi2.max(1e-300);
            p = q;
            chi2 = c;
            lambda = (lambda * 0.3).max(1e-12);
            if converged {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    let (_, j) = residuals(phi, y, s, &p);
    let jtj: Matrix3<f64> = (j.transpose() * &j).fixed_view::<3, 3>(0, 0).into();
    let dof = phi.len() - 3;
    let cov = jtj
        .try_inverse()
        .unwrap_or_else(|| Matrix3::from_element(f64::INFINITY));
    let scale = scatter(chi2, dof);
    Ok(PowerLaw {
        amplitude: p[0].exp(),
        alpha: p[1],
        alpha_err: cov[(1, 1)].abs().sqrt() * scale,
        phi_c: p[2],
        phi_c_err: cov[(2, 2)].abs().sqrt() * scale,
        chi2,
        dof,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// A standard normal deviate (Box–Muller), for synthetic noise.
    fn gauss(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn synthetic(alpha: f64, phi_c: f64, noise: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let phi: Vec<f64> = (0..noise.len()).map(|k| 0.78 + 0.01 * k as f64).collect();
        let y: Vec<f64> = phi
            .iter()
            .zip(noise)
            .map(|(p, e)| 3.0 * (phi_c - p).powf(-alpha) * (1.0 + e))
            .collect();
        let s: Vec<f64> = y.iter().map(|v| 0.02 * v).collect();
        (phi, y, s)
    }

    #[test]
    fn fixed_fit_recovers_exact_power_law() {
        let (phi, y, s) = synthetic(2.2, 0.843, &[0.0; 5]);
        let f = fit_fixed(&phi, &y, &s, 0.843).unwrap();
        assert!((f.alpha - 2.2).abs() < 1e-12, "{f:?}");
        assert!((f.amplitude - 3.0).abs() < 1e-10);
        assert!(f.chi2 < 1e-20);
        assert!(f.alpha_err > 0.0 && f.alpha_err.is_finite());
    }

    #[test]
    fn free_fit_recovers_exponent_and_critical_point() {
        let (phi, y, s) = synthetic(2.2, 0.843, &[0.0; 6]);
        let f = fit_free(&phi, &y, &s).unwrap();
        assert!((f.alpha - 2.2).abs() < 1e-6, "{f:?}");
        assert!((f.phi_c - 0.843).abs() < 1e-7, "{f:?}");
        let noisy = [0.01, -0.015, 0.02, -0.01, 0.005, -0.02];
        let (phi, y, s) = synthetic(2.2, 0.843, &noisy);
        let f = fit_free(&phi, &y, &s).unwrap();
        assert!((f.alpha - 2.2).abs() < 3.0 * f.alpha_err + 0.05, "{f:?}");
    }

    #[test]
    fn fixed_fit_error_matches_the_spread_of_refits() {
        // Gaussian noise of 2 % (the stated errors) on ln y: the reported α
        // error must match the standard deviation of α over many draws.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let alphas: Vec<(f64, f64)> = (0..4000)
            .map(|_| {
                let noise: Vec<f64> = (0..5).map(|_| 0.02 * gauss(&mut rng)).collect();
                let (phi, y, _) = synthetic(2.2, 0.843, &noise);
                let s: Vec<f64> = y.iter().map(|v| 0.02 * v).collect();
                let f = fit_fixed(&phi, &y, &s, 0.843).unwrap();
                (f.alpha, f.alpha_err / scatter(f.chi2, f.dof))
            })
            .collect();
        let n = alphas.len() as f64;
        let mean = alphas.iter().map(|a| a.0).sum::<f64>() / n;
        let sd = (alphas.iter().map(|a| (a.0 - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let formal = alphas[0].1;
        println!("α: mean {mean:.5}, spread {sd:.5}, formal error {formal:.5}");
        assert!((mean - 2.2).abs() < 4.0 * sd / n.sqrt(), "biased: {mean}");
        assert!(
            (sd / formal - 1.0).abs() < 0.05,
            "spread {sd} vs formal {formal}"
        );
    }

    #[test]
    fn log_slope_recovers_an_exact_relation_and_its_error_is_the_scatter() {
        // y = 2 x^1.7 exactly, with large (correlated) stated errors: slope
        // exact, error ≈ 0 — the stated errors do not inflate it.
        let x = [1.0, 1.5, 2.2, 3.1, 4.0];
        let y: Vec<f64> = x.iter().map(|x: &f64| 2.0 * x.powf(1.7)).collect();
        let sx: Vec<f64> = x.iter().map(|x| 0.2 * x).collect();
        let sy: Vec<f64> = y.iter().map(|y| 0.3 * y).collect();
        let f = fit_log_slope(&x, &sx, &y, &sy, 1.7).unwrap();
        assert!((f.slope - 1.7).abs() < 1e-12, "{f:?}");
        assert!(f.slope_err < 1e-10, "{f:?}");
        assert_eq!(f.dof, 3);
        // Independent scatter of 3 % in ln y: the error estimate is unbiased in
        // the mean of its square (the Monte-Carlo spread of the slopes).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let fits: Vec<Slope> = (0..4000)
            .map(|_| {
                let yn: Vec<f64> = y
                    .iter()
                    .map(|y| y * (0.03 * gauss(&mut rng)).exp())
                    .collect();
                fit_log_slope(&x, &sx, &yn, &sy, 1.7).unwrap()
            })
            .collect();
        let n = fits.len() as f64;
        let mean = fits.iter().map(|f| f.slope).sum::<f64>() / n;
        let var = fits.iter().map(|f| (f.slope - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let mean_err2 = fits.iter().map(|f| f.slope_err.powi(2)).sum::<f64>() / n;
        println!("slope spread² {var:.3e}, mean reported err² {mean_err2:.3e}");
        assert!(
            (mean - 1.7).abs() < 4.0 * (var / n).sqrt(),
            "biased: {mean}"
        );
        assert!((mean_err2 / var - 1.0).abs() < 0.1, "{mean_err2} vs {var}");
        // Too few points, or bad values, are errors.
        assert!(fit_log_slope(&x[..2], &sx[..2], &y[..2], &sy[..2], 1.7).is_err());
        assert!(fit_log_slope(&x, &sx, &y, &sy, f64::NAN).is_err());
        let mut bad = x;
        bad[1] = -1.0;
        assert!(fit_log_slope(&bad, &sx, &y, &sy, 1.7).is_err());
    }

    #[test]
    fn bad_data_is_an_error() {
        assert!(fit_fixed(&[0.8, 0.85], &[1.0, 2.0], &[0.1, 0.1], 0.843).is_err());
        assert!(fit_fixed(&[0.8, 0.81], &[1.0, -2.0], &[0.1, 0.1], 0.843).is_err());
        assert!(fit_free(&[0.8, 0.81], &[1.0, 2.0], &[0.1, 0.1]).is_err());
        assert!(fit_fixed(&[0.8, 0.81], &[1.0, f64::NAN], &[0.1, 0.1], 0.843).is_err());
    }
}
