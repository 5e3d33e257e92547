//! The shoulder of P(Δ_y): where `ln P(|Δ_y|)` falls fastest (its inflection: the
//! edge where a shoulder drops off into the tail), located on slopes smoothed by
//! local regression, so that noise in single bins cannot move it.
//!
//! Contract:
//! - Input: histogram rows `(Δ_y, density, count)`. The counts are folded to
//!   `|Δ_y|` in bins of width [`WIDTH`] and kept up to the bin holding the 99th
//!   percentile of `|Δ_y|` (the sparse far tail carries no shape information);
//!   empty bins are dropped.
//! - Slope: at each `x₀` of a grid of step [`STEP`], the weighted least-squares
//!   line `ln c = a + s (x − x₀)` through the bins with `|x − x₀| ≤` [`HALF`]
//!   (weights `c`: the Poisson variance of `ln c` is `1/c`), with its variance
//!   `1/S_xx` scaled by `max(1, χ²/(m − 2))` (so its standard error by the square
//!   root; the counts come from correlated samples and scatter more than Poisson). The grid covers the `x₀` whose window lies
//!   inside `[0, x_max]` and holds at least 4 bins, from `x₀ = max(1, HALF)` on.
//! - The shoulder is the `x₀` of the most negative slope; its uncertainty is the
//!   half-width of the set of `x₀` whose slope is within one standard error of
//!   it (a broad, shallow extremum gives a large error bar: the data then do not
//!   locate a shoulder). `None` with fewer than 6 bins or no grid point.
//! - Jackknife over blocks of consecutive samples ([`jackknife`],
//!   `p_delta_y_blocks.csv`): with `B` closed blocks, `θ_b` is the shoulder of
//!   the total histogram without block `b`, and the error
//!   `√((B−1)/B Σ_b (θ_b − θ̄)²)`: the spread of the estimate between stretches
//!   of the run, which the width above (one trajectory's histogram) does not see.
//! - History: the first estimator took the extremum of a finite-difference second
//!   derivative of `ln P` bin by bin; it picked single noisy bins and jumped between
//!   4.25 and 8.75 when the data changed in the last digits.

use super::report::Est;

/// Bin width of the folded histogram.
pub const WIDTH: f64 = 0.5;
/// Step of the grid of slope positions.
pub const STEP: f64 = 0.05;
/// Half-width of the regression window.
pub const HALF: f64 = 1.5;

/// The shoulder of the histogram `h` (module doc).
pub fn shoulder(h: &[(f64, f64, f64)]) -> Option<Est> {
    let (x, y, w) = folded(h)?;
    let x_max = *x.last()? + 0.5 * WIDTH;
    let mut scan = Vec::new();
    let mut k = 0;
    loop {
        let x0 = HALF.max(1.0) + STEP * k as f64;
        if x0 + HALF > x_max {
            break;
        }
        if let Some(sl) = local_slope(&x, &y, &w, x0) {
            scan.push((x0, sl.0, sl.1));
        }
        k += 1;
    }
    let &(best, s_min, _) = scan.iter().min_by(|a, b| a.1.total_cmp(&b.1))?;
    let near = scan.iter().filter(|s| s.1 <= s_min + s.2);
    let (lo, hi) = near.fold((best, best), |(lo, hi), s| (lo.min(s.0), hi.max(s.0)));
    Some(Est {
        value: best,
        err: 0.5 * (hi - lo).max(STEP),
    })
}

/// The jackknife error of [`shoulder`] over `blocks` (module doc): each block is
/// its counts, aligned with the rows of `h` (which include every block).
/// Returns the error and the number of blocks; `None` with fewer than 2 blocks
/// or when a leave-one-out histogram has no shoulder.
pub fn jackknife(h: &[(f64, f64, f64)], blocks: &[Vec<f64>]) -> Option<(f64, usize)> {
    let b = blocks.len();
    if b < 2 || blocks.iter().any(|c| c.len() != h.len()) {
        return None;
    }
    let mut theta = Vec::with_capacity(b);
    for block in blocks {
        let without: Vec<(f64, f64, f64)> = h
            .iter()
            .zip(block)
            .map(|(&(x, _, c), &cb)| (x, f64::NAN, c - cb))
            .collect();
        theta.push(shoulder(&without)?.value);
    }
    let mean = theta.iter().sum::<f64>() / b as f64;
    let ss: f64 = theta.iter().map(|t| (t - mean).powi(2)).sum();
    Some((((b - 1) as f64 / b as f64 * ss).sqrt(), b))
}

/// Weighted least-squares slope of `y` on `x` over `|x − x₀| ≤ HALF`, and its
/// standard error (module doc); `None` with fewer than 4 points.
fn local_slope(x: &[f64], y: &[f64], w: &[f64], x0: f64) -> Option<(f64, f64)> {
    let idx: Vec<usize> = (0..x.len())
        .filter(|&k| (x[k] - x0).abs() <= HALF + 1e-9)
        .collect();
    if idx.len() < 4 {
        return None;
    }
    let sw: f64 = idx.iter().map(|&k| w[k]).sum();
    let xm = idx.iter().map(|&k| w[k] * x[k]).sum::<f64>() / sw;
    let ym = idx.iter().map(|&k| w[k] * y[k]).sum::<f64>() / sw;
    let sxx: f64 = idx.iter().map(|&k| w[k] * (x[k] - xm).powi(2)).sum();
    let sxy: f64 = idx.iter().map(|&k| w[k] * (x[k] - xm) * (y[k] - ym)).sum();
    let s = sxy / sxx;
    let chi2: f64 = idx
        .iter()
        .map(|&k| w[k] * (y[k] - ym - s * (x[k] - xm)).powi(2))
        .sum();
    let scale = (chi2 / (idx.len() - 2) as f64).max(1.0);
    let se = (scale / sxx).sqrt();
    (s.is_finite() && se.is_finite()).then_some((s, se))
}

/// `(x, ln c, c)` of the folded, truncated histogram (module doc).
fn folded(h: &[(f64, f64, f64)]) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let nb = 400;
    let mut c = vec![0.0; nb];
    for &(x, _, n) in h {
        let k = (x.abs() / WIDTH) as usize;
        if k < nb && n.is_finite() && n > 0.0 {
            c[k] += n;
        }
    }
    let total: f64 = c.iter().sum();
    let mut acc = 0.0;
    let mut last = nb;
    for (k, &n) in c.iter().enumerate() {
        acc += n;
        if acc >= 0.99 * total {
            last = k;
            break;
        }
    }
    let keep: Vec<usize> = (0..=last.min(nb - 1)).filter(|&k| c[k] > 0.0).collect();
    if total <= 0.0 || keep.len() < 6 {
        return None;
    }
    let x = keep.iter().map(|&k| (k as f64 + 0.5) * WIDTH).collect();
    let y = keep.iter().map(|&k| c[k].ln()).collect();
    let w = keep.iter().map(|&k| c[k]).collect();
    Some((x, y, w))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A histogram of `|Δ|`-symmetric counts from `f(|x|)` on bins of 0.1.
    fn hist(f: impl Fn(f64) -> f64) -> Vec<(f64, f64, f64)> {
        (-400..400)
            .map(|k| {
                let x = (k as f64 + 0.5) * 0.1;
                let c = f(x.abs()).round();
                (x, c, c)
            })
            .collect()
    }

    /// `ln c = ln A − b x` up to `x₁`, then `b₂` up to `x₂`, then `b` again: a
    /// steeper stretch (the drop of a shoulder) between `x₁` and `x₂`.
    fn drop(x: f64, x1: f64, x2: f64, b: f64, b2: f64) -> f64 {
        let steep = (x.min(x2) - x1).max(0.0);
        1e6 * (-b * (x - steep) - b2 * steep).exp()
    }

    #[test]
    fn finds_the_steepest_stretch_of_ln_p() {
        let h = hist(|x| drop(x, 3.0, 6.0, 0.3, 1.0));
        let s = shoulder(&h).unwrap();
        assert!((s.value - 4.5).abs() <= 0.3, "{s:?}");
        assert!(s.err > 0.0 && s.err < 1.5, "{s:?}");
    }

    #[test]
    fn is_stable_against_last_digit_changes_of_the_counts() {
        let base = |x: f64| drop(x, 4.0, 6.5, 0.4, 1.2);
        let a = shoulder(&hist(base)).unwrap();
        let b = shoulder(&hist(|x| base(x) * (1.0 + 1e-3 * (7.0 * x).sin()))).unwrap();
        assert!((a.value - b.value).abs() <= 2.0 * STEP, "{a:?} vs {b:?}");
        assert!((a.value - 5.25).abs() <= 0.3, "{a:?}");
    }

    #[test]
    fn a_plain_exponential_gives_a_wide_error_bar() {
        let s = shoulder(&hist(|x| 1e6 * (-0.5 * x).exp())).unwrap();
        assert!(s.err > 2.0, "{s:?}");
    }

    #[test]
    fn jackknife_sees_blocks_that_disagree_and_not_blocks_that_agree() {
        // Eight blocks of one shape: every leave-one-out shoulder is the same.
        let shape = |x: f64| drop(x, 3.0, 6.0, 0.3, 1.0);
        let same: Vec<Vec<f64>> = (0..8)
            .map(|_| hist(|x| shape(x) / 8.0).iter().map(|r| r.2).collect())
            .collect();
        let total: Vec<(f64, f64, f64)> = hist(|x| (shape(x) / 8.0).round() * 8.0);
        let (err, b) = jackknife(&total, &same).unwrap();
        assert_eq!(b, 8);
        assert!(err < 1e-12, "{err}");
        // Blocks whose drops sit at 3–6 and 5–8 alternately: a spread.
        let other = |x: f64| drop(x, 5.0, 8.0, 0.3, 1.0);
        let mixed: Vec<Vec<f64>> = (0..8)
            .map(|k| {
                let f = if k % 2 == 0 { shape } else { other };
                hist(|x| f(x) / 8.0).iter().map(|r| r.2).collect()
            })
            .collect();
        let total: Vec<(f64, f64, f64)> = (0..800)
            .map(|k| {
                let c: f64 = mixed.iter().map(|m| m[k]).sum();
                ((k as f64 - 400.0 + 0.5) * 0.1, c, c)
            })
            .collect();
        let (err, _) = jackknife(&total, &mixed).unwrap();
        assert!(err > 0.1, "{err}");
        // Too few blocks, or misaligned ones: no error claimed.
        assert_eq!(jackknife(&total, &mixed[..1]), None);
        assert_eq!(jackknife(&total[1..], &mixed), None);
    }

    #[test]
    fn no_shoulder_without_data() {
        assert_eq!(shoulder(&[]), None);
        assert_eq!(shoulder(&hist(|_| 0.0)), None);
    }
}
