//! Figures as PNG and SVG with no system libraries (plotters' bitmap and SVG
//! backends, text through ab_glyph with the bundled DejaVu Sans, see
//! `DejaVuSans-LICENSE.txt`).
//!
//! Contract: a [`Figure`] is plain data (axes, log flags, series of points with
//! optional error bars, drawn as markers or solid, dashed or dotted lines);
//! [`Figure::save`] writes
//! `<stem>.png` and `<stem>.svg` atomically and the data as `<stem>.csv` beside
//! them (columns `series,x,y,err`). Non-finite points, and non-positive ones on a
//! log axis, are dropped from the drawing (never from the CSV); a figure with
//! nothing drawable still renders its axes. A log axis spanning more than
//! `MAX_LOG_SPAN` = 10⁶⁰ (corrupt or overflowed input) is an error, not a hang.
//! Log-axis ticks and the legend's place are chosen in `layout.rs` (labels on
//! axes shorter than a decade; the legend inside where it hides no point, else
//! in a panel beside the plot).

mod layout;

use crate::error::{Error, Result};
use crate::io::atomic::{write_atomic, write_atomic_with};
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The bundled font is valid; a failure here would be a build defect.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// Markers (with error bars when given).
    Points,
    /// A polyline.
    Line,
    /// A dashed polyline (fits, predictions).
    Dashed,
    /// A dotted polyline (a second fit beside a dashed one).
    Dotted,
}

/// A legend sample, relative to its anchor ([`Style::sample`]).
#[derive(Clone, Copy)]
struct Sample {
    /// Four segments along the row, in pixels from the anchor.
    segments: [(i32, i32); 4],
    /// A filled marker's centre and radius.
    marker: ((i32, i32), i32),
}

impl Style {
    /// The legend's sample: a marker for points (the segments collapsed under
    /// it); for lines no marker (radius 0, at the line's first pixel) and the
    /// line style across 18 px: solid (contiguous), two dashes, or four dots.
    fn sample(self) -> Sample {
        let segments = match self {
            Style::Points => [(9, 9); 4],
            Style::Line => [(0, 5), (5, 10), (10, 14), (14, 18)],
            Style::Dashed => [(0, 7), (11, 18), (11, 18), (11, 18)],
            Style::Dotted => [(0, 2), (5, 7), (10, 12), (15, 17)],
        };
        let marker = if self == Style::Points {
            ((9, 0), 4)
        } else {
            ((0, 0), 0)
        };
        Sample { segments, marker }
    }
}

/// Where the legend goes ([`Figure::legend`]).
#[derive(Clone, Debug, PartialEq)]
enum Legend {
    /// Inside the plot area, at this place.
    Inside(plotters::chart::SeriesLabelPosition),
    /// In a panel of this width right of the plot.
    Outside(u32),
}

/// Size of the figure without an outside legend.
const SIZE: (u32, u32) = (900, 620);

/// One data series.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
    /// Standard errors of `y` (same length as `points`), if any.
    pub errors: Option<Vec<f64>>,
    /// Drawing style.
    pub style: Style,
    /// Palette index (default: the series' position), so a fit can share its data's colour.
    pub color: Option<usize>,
}

impl Series {
    /// A series drawn as markers.
    pub fn points(
        label: impl Into<String>,
        points: Vec<(f64, f64)>,
        errors: Option<Vec<f64>>,
    ) -> Self {
        Self {
            label: label.into(),
            points,
            errors,
            style: Style::Points,
            color: None,
        }
    }

    /// A series drawn as a line.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>, style: Style) -> Self {
        Self {
            label: label.into(),
            points,
            errors: None,
            style,
            color: None,
        }
    }

    /// The same series drawn in palette colour `k`.
    pub fn colored(mut self, k: usize) -> Self {
        self.color = Some(k);
        self
    }
}

/// A 2D plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Title above the plot.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The series, drawn in order.
    pub series: Vec<Series>,
}

/// Tick label: `1e-4`-style on log axes, shortest decimal otherwise.
fn tick(v: f64, log: bool) -> String {
    if log {
        let e = format!("{v:.0e}");
        if (e.parse::<f64>().unwrap_or(f64::NAN) - v).abs() <= 1e-9 * v.abs() {
            e
        } else {
            format!("{v:.1e}")
        }
    } else {
        let s = format!("{v:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Widest ratio of a log axis (plotters' tick search does not end on spans
/// like 10⁻³⁰⁰ … 10³⁰⁰; no figure of the study needs more than a few decades).
const MAX_LOG_SPAN: f64 = 1e60;

impl Figure {
    fn drawable(&self, x: f64, y: f64) -> bool {
        x.is_finite() && y.is_finite() && (!self.log_x || x > 0.0) && (!self.log_y || y > 0.0)
    }

    /// Axis range over all drawable points (with error bars), padded.
    fn range(&self, axis: usize) -> (f64, f64) {
        let log = if axis == 0 { self.log_x } else { self.log_y };
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for s in &self.series {
            for (k, &(x, y)) in s.points.iter().enumerate() {
                if !self.drawable(x, y) {
                    continue;
                }
                let v = if axis == 0 { x } else { y };
                let e = if axis == 1 {
                    s.errors.as_ref().map_or(0.0, |e| e[k].abs())
                } else {
                    0.0
                };
                let (a, b) = (v - e, v + e);
                let a = if log && a <= 0.0 { v } else { a };
                lo = lo.min(a);
                hi = hi.max(b);
            }
        }
        if !lo.is_finite() || !hi.is_finite() {
            return if log { (1.0, 10.0) } else { (0.0, 1.0) };
        }
        if log {
            let (l, h) = (lo.ln(), hi.ln());
            let pad = ((h - l) * 0.05).max(0.05);
            ((l - pad).exp(), (h + pad).exp())
        } else {
            let pad = ((hi - lo) * 0.05).max(1e-12 * hi.abs().max(1.0));
            (lo - pad, hi + pad)
        }
    }

    /// The legend's place: inside where it covers no drawn point
    /// ([`layout::legend_corner`]), else in a panel right of the plot, so that
    /// no data point is ever hidden.
    fn legend(&self) -> Legend {
        let labels: Vec<&str> = self.series.iter().map(|s| s.label.as_str()).collect();
        let points = self.normalized_points(self.range(0), self.range(1));
        match layout::legend_corner(&labels, &points) {
            (pos, 0) => Legend::Inside(pos),
            _ => Legend::Outside(layout::legend_width(&labels)),
        }
    }

    /// The drawn points in normalized plot coordinates `[0, 1]²` (markers, and
    /// lines sampled at 16 points per segment), for [`layout::legend_corner`].
    fn normalized_points(&self, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> Vec<(f64, f64)> {
        let axis = |log: bool, lo: f64, hi: f64| {
            let f = move |v: f64| if log { v.ln() } else { v };
            let (a, b) = (f(lo), f(hi));
            move |v: f64| (f(v) - a) / (b - a)
        };
        let (nx, ny) = (axis(self.log_x, x0, x1), axis(self.log_y, y0, y1));
        let mut out = Vec::new();
        for s in &self.series {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|&&(x, y)| self.drawable(x, y))
                .map(|&(x, y)| (nx(x), ny(y)))
                .collect();
            out.extend(&pts);
            if s.style != Style::Points {
                for w in pts.windows(2) {
                    for k in 1..16 {
                        let t = f64::from(k) / 16.0;
                        out.push((
                            w[0].0 + t * (w[1].0 - w[0].0),
                            w[0].1 + t * (w[1].1 - w[0].1),
                        ));
                    }
                }
            }
        }
        out
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, plotters::coord::Shift>,
        legend: Legend,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let fail =
            |e: &dyn std::fmt::Display| Error::Blowup(format!("plotting `{}`: {e}", self.title));
        root.fill(&WHITE).map_err(|e| fail(&e))?;
        let root = match &legend {
            Legend::Inside(_) => root,
            Legend::Outside(_) => {
                let (plot, panel) = root.split_horizontally(SIZE.0);
                self.draw_legend_panel(&panel).map_err(|e| fail(&e))?;
                plot
            }
        };
        let (x0, x1) = self.range(0);
        let (y0, y1) = self.range(1);
        for (log, lo, hi, axis) in [(self.log_x, x0, x1, "x"), (self.log_y, y0, y1, "y")] {
            if log && !(hi / lo <= MAX_LOG_SPAN) {
                return Err(fail(&format!(
                    "the {axis} values (with error bars) span {lo:e} … {hi:e}, more than \
                     {MAX_LOG_SPAN:e} on a log axis: some input is corrupt or overflowed"
                )));
            }
        }
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(&self.title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70);
        macro_rules! body {
            ($chart:expr) => {{
                let mut chart = $chart;
                let (lx, ly) = (self.log_x, self.log_y);
                let fx = move |v: &f64| tick(*v, lx);
                let fy = move |v: &f64| tick(*v, ly);
                chart
                    .configure_mesh()
                    .x_label_formatter(&fx)
                    .y_label_formatter(&fy)
                    .x_desc(self.x_label.as_str())
                    .y_desc(self.y_label.as_str())
                    .label_style(("sans-serif", 14))
                    .draw()
                    .map_err(|e| fail(&e))?;
                for (k, s) in self.series.iter().enumerate() {
                    let color = PALETTE[s.color.unwrap_or(k) % PALETTE.len()];
                    let pts: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .copied()
                        .filter(|&(x, y)| self.drawable(x, y))
                        .collect();
                    let anno = match s.style {
                        Style::Points => {
                            if let Some(err) = &s.errors {
                                let bars = s
                                    .points
                                    .iter()
                                    .zip(err)
                                    .filter(|((x, y), _)| self.drawable(*x, *y))
                                    .map(|(&(x, y), &e)| {
                                        let lo = if self.log_y && y - e <= 0.0 { y } else { y - e };
                                        ErrorBar::new_vertical(x, lo, y, y + e, color.filled(), 6)
                                    });
                                chart.draw_series(bars).map_err(|e| fail(&e))?;
                            }
                            chart
                                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                                .map_err(|e| fail(&e))?
                        }
                        Style::Line => chart
                            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                            .map_err(|e| fail(&e))?,
                        Style::Dashed => chart
                            .draw_series(DashedLineSeries::new(
                                pts.clone(),
                                8,
                                5,
                                color.stroke_width(2),
                            ))
                            .map_err(|e| fail(&e))?,
                        Style::Dotted => chart
                            .draw_series(DashedLineSeries::new(
                                pts.clone(),
                                2,
                                4,
                                color.stroke_width(2),
                            ))
                            .map_err(|e| fail(&e))?,
                    };
                    let Sample {
                        segments: seg,
                        marker: (at, r),
                    } = s.style.sample();
                    anno.label(s.label.as_str()).legend(move |(x, y)| {
                        let st = color.stroke_width(3);
                        let p = |k: usize| PathElement::new(vec![(seg[k].0, 0), (seg[k].1, 0)], st);
                        EmptyElement::at((x, y))
                            + p(0)
                            + p(1)
                            + p(2)
                            + p(3)
                            + Circle::new(at, r, color.filled())
                    });
                }
                if let Legend::Inside(corner) = &legend {
                    chart
                        .configure_series_labels()
                        .position(corner.clone())
                        .background_style(WHITE.mix(0.85))
                        .border_style(BLACK)
                        .label_font(("sans-serif", 13))
                        .draw()
                        .map_err(|e| fail(&e))?;
                }
            }};
        }
        let log_axis = |lo: f64, hi: f64| {
            let (bold, light) = layout::log_ticks(lo, hi);
            (lo..hi)
                .log_scale()
                .with_key_points(bold)
                .with_light_points(light)
        };
        match (self.log_x, self.log_y) {
            (false, false) => body!(builder
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| fail(&e))?),
            (true, false) => body!(builder
                .build_cartesian_2d(log_axis(x0, x1), y0..y1)
                .map_err(|e| fail(&e))?),
            (false, true) => body!(builder
                .build_cartesian_2d(x0..x1, log_axis(y0, y1))
                .map_err(|e| fail(&e))?),
            (true, true) => body!(builder
                .build_cartesian_2d(log_axis(x0, x1), log_axis(y0, y1))
                .map_err(|e| fail(&e))?),
        }
        root.present().map_err(|e| fail(&e))?;
        Ok(())
    }

    /// The legend as a column of rows in `panel` (right of the plot), from the
    /// height of the plot area's top: each row its sample and label.
    fn draw_legend_panel<DB: DrawingBackend>(
        &self,
        panel: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let (x, top, row) = (8, 52, layout::ROW_H as i32);
        for (k, s) in self.series.iter().enumerate() {
            let color = PALETTE[s.color.unwrap_or(k) % PALETTE.len()];
            let y = top + k as i32 * row;
            let Sample {
                segments: seg,
                marker: ((cx, cy), r),
            } = s.style.sample();
            for (a, b) in seg {
                panel.draw(&PathElement::new(
                    vec![(x + a, y), (x + b, y)],
                    color.stroke_width(3),
                ))?;
            }
            panel.draw(&Circle::new((x + cx, y + cy), r, color.filled()))?;
            let font = ("sans-serif", 13).into_font().color(&BLACK);
            let style = font.pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Left,
                plotters::style::text_anchor::VPos::Center,
            ));
            panel.draw(&Text::new(s.label.as_str(), (x + 26, y), style))?;
        }
        Ok(())
    }

    /// The figure's data as CSV (`series,x,y,err`).
    pub fn csv(&self) -> String {
        let mut out = String::from("series,x,y,err\n");
        for s in &self.series {
            for (k, &(x, y)) in s.points.iter().enumerate() {
                let e = s
                    .errors
                    .as_ref()
                    .map_or(String::new(), |e| format!("{:?}", e[k]));
                out.push_str(&format!(
                    "\"{}\",{x:?},{y:?},{e}\n",
                    s.label.replace('"', "'")
                ));
            }
        }
        out
    }

    /// Writes `<stem>.png`, `<stem>.svg` and `<stem>.csv` (extensions appended, so a
    /// stem may contain dots; each written atomically: the
    /// PNG is encoded into a temporary file in the same directory, then renamed).
    pub fn save(&self, stem: &Path) -> Result<()> {
        register_font();
        let legend = self.legend();
        let extra = match &legend {
            Legend::Inside(_) => 0,
            Legend::Outside(w) => *w,
        };
        let (w, h) = (SIZE.0 + extra, SIZE.1);
        let mut svg = String::new();
        self.draw(
            SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area(),
            legend.clone(),
        )?;
        let with = |ext: &str| {
            let mut p = stem.as_os_str().to_owned();
            p.push(format!(".{ext}"));
            std::path::PathBuf::from(p)
        };
        write_atomic_with(&with("png"), |tmp| {
            self.draw(
                BitMapBackend::new(tmp, (w, h)).into_drawing_area(),
                legend.clone(),
            )
        })?;
        write_atomic(&with("svg"), svg.as_bytes())?;
        write_atomic(&with("csv"), self.csv().as_bytes())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saves_png_svg_and_csv() {
        let dir = tempfile::tempdir().unwrap();
        let fig = Figure {
            title: "test η(φ)".into(),
            x_label: "φ".into(),
            y_label: "η/ζ".into(),
            log_x: false,
            log_y: true,
            series: vec![
                Series::points(
                    "data",
                    vec![(0.8, 10.0), (0.82, 30.0), (0.83, -1.0)],
                    Some(vec![1.0, 3.0, 0.5]),
                ),
                Series::line("fit", vec![(0.8, 9.0), (0.83, 60.0)], Style::Dashed),
                Series::line("free fit", vec![(0.8, 8.0), (0.83, 70.0)], Style::Dotted),
            ],
        };
        let stem = dir.path().join("fig1");
        fig.save(&stem).unwrap();
        let png = std::fs::read(stem.with_extension("png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert!(svg.contains("<svg") && svg.contains("fit"));
        let csv = std::fs::read_to_string(stem.with_extension("csv")).unwrap();
        assert_eq!(
            csv.lines().count(),
            1 + 3 + 2 + 2,
            "every point in the CSV, drawable or not"
        );
    }

    /// The legend moves out of the plot, widening the figure, only when every
    /// place inside would hide a drawn point.
    #[test]
    fn a_legend_that_would_hide_data_goes_beside_the_plot() {
        let dir = tempfile::tempdir().unwrap();
        let width = |fig: &Figure, name: &str| {
            let stem = dir.path().join(name);
            fig.save(&stem).unwrap();
            let png = std::fs::read(stem.with_extension("png")).unwrap();
            u32::from_be_bytes(png[16..20].try_into().unwrap())
        };
        let figure = |points: Vec<(f64, f64)>| Figure {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_x: false,
            log_y: false,
            series: vec![Series::points("data", points, None)],
        };
        let sparse = figure(vec![(0.0, 0.0), (1.0, 1.0)]);
        assert_eq!(
            sparse.legend(),
            Legend::Inside(plotters::chart::SeriesLabelPosition::UpperLeft)
        );
        assert_eq!(width(&sparse, "sparse"), SIZE.0);
        let grid = (0..400)
            .map(|k| (f64::from(k % 20), f64::from(k / 20)))
            .collect();
        let dense = figure(grid);
        assert!(matches!(dense.legend(), Legend::Outside(w) if w > 0));
        assert!(width(&dense, "dense") > SIZE.0);
    }
}
