//! Layout decisions of a [`super::Figure`] that plotters leaves to its caller:
//! the ticks of a logarithmic axis and the corner of the legend.
//!
//! Contract:
//! - [`log_ticks`]: the labelled ticks of a log axis over `[lo, hi]` are the
//!   powers of ten inside it when there are at least two; otherwise the 1–2–5
//!   multiples of powers of ten when there are at least three; otherwise every
//!   integer multiple 1…9 (so an axis spanning less than a decade, as φ_c − φ
//!   in Fig. 1, still has several labels). The light grid is always every
//!   multiple 1…9.
//! - [`legend_corner`]: the place along the plot area's edges (four corners,
//!   then the middles of the four sides) where the legend box, sized from its
//!   labels, covers the fewest of the figure's drawn points (markers, and
//!   lines sampled along their segments); ties go to the first in the order
//!   upper right, upper left, lower right, lower left, middle right, middle
//!   left, upper middle, lower middle. Where every place covers a point the
//!   figure puts its legend in a panel right of the plot
//!   ([`legend_width`] wide) instead.

use plotters::chart::SeriesLabelPosition;

/// Labelled (bold) and light tick values of a log axis over `[lo, hi]`
/// (`0 < lo < hi`; module doc).
pub fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let inside = |m: &[u32]| -> Vec<f64> {
        let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        let mut v = Vec::new();
        for k in k0..=k1 {
            for &m in m {
                let x = f64::from(m) * 10f64.powi(k);
                if x >= lo * (1.0 - 1e-12) && x <= hi * (1.0 + 1e-12) {
                    v.push(x);
                }
            }
        }
        v
    };
    let all: Vec<u32> = (1..=9).collect();
    let mut bold = inside(&[1]);
    if bold.len() < 2 {
        bold = inside(&[1, 2, 5]);
    }
    if bold.len() < 3 {
        bold = inside(&all);
    }
    (bold, inside(&all))
}

/// Plot-area size in pixels the legend box is measured against (the 900 × 620
/// figure less its caption, label areas and margins).
const AREA: (f64, f64) = (800.0, 510.0);
/// Legend geometry in pixels: width per label character, the sample and
/// padding beside the text, height per row and padding.
const CHAR_W: f64 = 6.0;
const SAMPLE_W: f64 = 40.0;
pub const ROW_H: f64 = 16.5;
const PAD_H: f64 = 12.0;
/// The legend's distance from the plot area's edges.
const MARGIN: f64 = 10.0;

/// Width in pixels of a legend panel for `labels` (sample, label, padding).
pub fn legend_width(labels: &[&str]) -> u32 {
    (widest(labels) * CHAR_W + SAMPLE_W).ceil() as u32
}

fn widest(labels: &[&str]) -> f64 {
    labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64
}

/// The legend corner for labels `labels` over points given in normalized plot
/// coordinates `(u, v)` ∈ [0, 1]² (`v` up; module doc), and how many points
/// the legend covers there.
pub fn legend_corner(labels: &[&str], points: &[(f64, f64)]) -> (SeriesLabelPosition, usize) {
    let w = (widest(labels) * CHAR_W + SAMPLE_W + MARGIN) / AREA.0;
    let h = (labels.len() as f64 * ROW_H + PAD_H + MARGIN) / AREA.1;
    let (right, top, mid_u, mid_v) = (1.0 - w, 1.0 - h, 0.5 - w / 2.0, 0.5 - h / 2.0);
    let corners = [
        (SeriesLabelPosition::UpperRight, right, top),
        (SeriesLabelPosition::UpperLeft, 0.0, top),
        (SeriesLabelPosition::LowerRight, right, 0.0),
        (SeriesLabelPosition::LowerLeft, 0.0, 0.0),
        (SeriesLabelPosition::MiddleRight, right, mid_v),
        (SeriesLabelPosition::MiddleLeft, 0.0, mid_v),
        (SeriesLabelPosition::UpperMiddle, mid_u, top),
        (SeriesLabelPosition::LowerMiddle, mid_u, 0.0),
    ];
    let covered = |u0: f64, v0: f64| {
        points
            .iter()
            .filter(|&&(u, v)| u >= u0 && u <= u0 + w && v >= v0 && v <= v0 + h)
            .count()
    };
    let mut best = (SeriesLabelPosition::UpperRight, usize::MAX);
    for (pos, u0, v0) in corners {
        let c = covered(u0, v0);
        if c < best.1 {
            best = (pos, c);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_label_short_axes_too() {
        // Four decades: the powers of ten.
        let (b, l) = log_ticks(5e-5, 0.2);
        assert_eq!(b.len(), 4);
        assert!((b[0] - 1e-4).abs() < 1e-18 && (b[3] - 0.1).abs() < 1e-15);
        assert!(l.len() > 30);
        // Fig. 1's φ_c − φ, 0.012 … 0.066: 1–2–5 gives only 0.02 and 0.05, so
        // every multiple, 0.02 … 0.06.
        let (b, _) = log_ticks(0.012, 0.066);
        assert_eq!(b.len(), 5);
        assert!((b[0] - 0.02).abs() < 1e-15 && (b[4] - 0.06).abs() < 1e-15);
        // A factor 28 with one power of ten inside (1): the 1–2–5 ticks.
        let (b, _) = log_ticks(0.11, 3.1);
        assert_eq!(b, vec![0.2, 0.5, 1.0, 2.0]);
        // Less than a factor 2.5: the integer multiples.
        let (b, _) = log_ticks(3.1, 6.2);
        assert_eq!(b, vec![4.0, 5.0, 6.0]);
        // The bounds themselves count.
        let (b, _) = log_ticks(1e-3, 1e-1);
        assert_eq!(b.len(), 3);
    }

    #[test]
    fn the_legend_goes_where_the_points_are_not() {
        let labels = ["a series", "another one"];
        // Points along the diagonal from lower left to upper right: the upper
        // left and lower right corners are free, upper left comes first.
        let diag: Vec<(f64, f64)> = (0..=100)
            .map(|k| (k as f64 / 100.0, k as f64 / 100.0))
            .collect();
        assert_eq!(
            legend_corner(&labels, &diag),
            (SeriesLabelPosition::UpperLeft, 0)
        );
        // The anti-diagonal (η falling with φ_c − φ): upper right.
        let anti: Vec<(f64, f64)> = diag.iter().map(|&(u, v)| (u, 1.0 - v)).collect();
        assert_eq!(
            legend_corner(&labels, &anti),
            (SeriesLabelPosition::UpperRight, 0)
        );
        // Points filling the top: a lower corner.
        let top: Vec<(f64, f64)> = (0..=100).map(|k| (k as f64 / 100.0, 0.95)).collect();
        assert_eq!(
            legend_corner(&labels, &top),
            (SeriesLabelPosition::LowerRight, 0)
        );
        // Every corner taken, the right side's middle free: middle right.
        let mut corners: Vec<(f64, f64)> = Vec::new();
        for &(u, v) in &[(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
            for k in 0..10 {
                let t = f64::from(k) * 0.01;
                corners.push(((u - t).abs(), (v - t).abs()));
            }
        }
        assert_eq!(
            legend_corner(&labels, &corners),
            (SeriesLabelPosition::MiddleRight, 0)
        );
        // Nothing drawn: upper right.
        assert_eq!(
            legend_corner(&labels, &[]),
            (SeriesLabelPosition::UpperRight, 0)
        );
        // Points everywhere: the best place still covers some.
        let grid: Vec<(f64, f64)> = (0..400)
            .map(|k| (f64::from(k % 20) / 19.0, f64::from(k / 20) / 19.0))
            .collect();
        assert!(legend_corner(&labels, &grid).1 > 0);
    }
}
