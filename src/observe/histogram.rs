//! Histograms of `Δ_y`: [`Histogram`] (fixed linear bins with under- and
//! overflow, the `p_delta_y.csv` format, written by [`Histogram::to_csv`] and
//! read back, every guarantee of the writer checked, by
//! [`Histogram::from_csv`]) and [`BlockedHistogram`], the same
//! histogram kept in blocks of consecutive samples so that a statistic of the
//! histogram (the shoulder of P(Δ_y)) can be given a jackknife error that
//! respects the correlation between samples.
//!
//! Contract of [`BlockedHistogram`]: values are added to the current block; a
//! sample (one call of [`BlockedHistogram::end_sample`], e.g. one observed MD
//! step with its N values) is the unit of blocking. A block closes after
//! `block_samples` samples (1 at first); when [`HISTOGRAM_BLOCKS`]·2 blocks are
//! closed, neighbours merge pairwise and `block_samples` doubles. A run of any
//! length, known in advance or not (streamed dumps), therefore ends with
//! between [`HISTOGRAM_BLOCKS`] and 2·[`HISTOGRAM_BLOCKS`] − 1 closed blocks of
//! equal length (once it has that many samples) and one open block of fewer
//! samples. The total histogram ([`BlockedHistogram::total`]) is the exact
//! integer sum of all blocks, open one included. Deterministic, and serialised
//! whole in checkpoints (resume is bit for bit).
//!
//! A run resumed from a checkpoint written before blocks existed (QS format
//! versions 4 and 5) has no blocks: [`BlockedHistogram::unblocked`] holds its
//! total, it stays unblocked (every later value goes to the one open block), and
//! [`BlockedHistogram::blocks`] is empty, so no jackknife error is claimed.

use serde::{Deserialize, Serialize};

/// The header of `p_delta_y.csv` ([`Histogram::to_csv`]).
const CSV_HEADER: &str = "delta_y_lo,delta_y_hi,delta_y,count,density";

/// Fixed linear binning of `[lo, hi)` into `bins` bins.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistogramSpec {
    pub lo: f64,
    pub hi: f64,
    pub bins: usize,
}

impl Default for HistogramSpec {
    /// `[−50, 50)` in 1000 bins of width 0.1.
    fn default() -> Self {
        Self {
            lo: -50.0,
            hi: 50.0,
            bins: 1000,
        }
    }
}

/// A histogram with under- and overflow counts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    pub spec: HistogramSpec,
    pub counts: Vec<u64>,
    pub under: u64,
    pub over: u64,
}

impl Histogram {
    /// An empty histogram (spec validated: finite, `lo < hi`, `bins ≥ 1`).
    pub fn new(spec: HistogramSpec) -> crate::Result<Self> {
        if !(spec.lo.is_finite() && spec.hi.is_finite() && spec.lo < spec.hi) || spec.bins == 0 {
            return Err(crate::Error::param(
                "histogram",
                format!("[{}, {}) in {} bins", spec.lo, spec.hi, spec.bins),
                "needs finite lo < hi and at least one bin",
            ));
        }
        Ok(Self {
            spec,
            counts: vec![0; spec.bins],
            under: 0,
            over: 0,
        })
    }

    /// Bin width.
    pub fn width(&self) -> f64 {
        (self.spec.hi - self.spec.lo) / self.spec.bins as f64
    }

    /// Adds one value.
    #[inline]
    pub fn add(&mut self, x: f64) {
        let s = self.spec;
        if x.is_nan() || x < s.lo {
            self.under += 1;
        } else if x >= s.hi {
            self.over += 1;
        } else {
            let k = (((x - s.lo) / (s.hi - s.lo)) * s.bins as f64) as usize;
            self.counts[k.min(s.bins - 1)] += 1;
        }
    }

    /// Total count including outliers.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum::<u64>() + self.under + self.over
    }

    /// Edges and centre `(lo, hi, centre)` of bin `k`, as [`Histogram::to_csv`]
    /// writes them (and [`Histogram::from_csv`] expects them).
    fn bin(&self, k: usize) -> (f64, f64, f64) {
        let w = self.width();
        let lo = self.spec.lo + k as f64 * w;
        (lo, lo + w, self.spec.lo + (k as f64 + 0.5) * w)
    }

    /// The P(Δ_y) file format shared by every jamflow run (`p_delta_y.csv`):
    /// the header `delta_y_lo,delta_y_hi,delta_y,count,density`, then those
    /// fields per bin (`delta_y` is the centre, density `count/(total·width)` with
    /// `total` including outliers; floats in shortest round-trip form), then
    /// `# underflow U overflow O total T`.
    pub fn to_csv(&self) -> String {
        use std::fmt::Write as _;
        let mut s = format!("{CSV_HEADER}\n");
        for (k, (_, c, p)) in self.rows().into_iter().enumerate() {
            let (lo, hi, x) = self.bin(k);
            let _ = writeln!(s, "{lo:?},{hi:?},{x:?},{c},{p:?}");
        }
        let _ = writeln!(
            s,
            "# underflow {} overflow {} total {}",
            self.under,
            self.over,
            self.total()
        );
        s
    }

    /// Reads back a `p_delta_y.csv` that [`Histogram::to_csv`] wrote for a
    /// histogram of `spec`, checking everything the writer guarantees: the
    /// header; exactly `spec.bins` rows of 5 fields, each a finite number;
    /// row `k`'s edges and centre those of bin `k` of `spec` (bit for bit: the
    /// writer prints them in shortest round-trip form); counts that are
    /// unsigned integers; the trailer `# underflow U overflow O total T` with
    /// `T` the sum of the counts, `U` and `O`; each density
    /// `count/(T·width)` as the writer computes it; nothing after the trailer.
    /// A file cut short, a row edited, removed or inserted, or a histogram of
    /// another binning is refused: an [`crate::Error::Parse`] naming `origin`,
    /// the line and the field.
    pub fn from_csv(
        text: &str,
        spec: HistogramSpec,
        origin: &std::path::Path,
    ) -> crate::Result<Self> {
        let mut h = Histogram::new(spec)?;
        let err = |line: usize, field: &str, reason: String| crate::Error::Parse {
            file: origin.to_path_buf(),
            line,
            field: field.to_string(),
            reason,
        };
        let mut lines = text.lines().enumerate().map(|(k, l)| (k + 1, l));
        match lines.next() {
            Some((_, l)) if l == CSV_HEADER => {}
            other => {
                return Err(err(
                    1,
                    "header",
                    format!("expected `{CSV_HEADER}`, found {:?}", other.map(|o| o.1)),
                ))
            }
        }
        let names: Vec<&str> = CSV_HEADER.split(',').collect();
        let mut densities = Vec::with_capacity(spec.bins);
        for k in 0..spec.bins {
            let Some((ln, l)) = lines.next().filter(|(_, l)| !l.starts_with('#')) else {
                return Err(err(
                    k + 2,
                    "delta_y",
                    format!(
                        "the file ends after {k} of its {} bins (the histogram [{}, {}) in {} \
                         bins of the run's writer): it is cut short",
                        spec.bins, spec.lo, spec.hi, spec.bins
                    ),
                ));
            };
            let f: Vec<&str> = l.split(',').map(str::trim).collect();
            if f.len() != names.len() {
                return Err(err(
                    ln,
                    "row",
                    format!("{} fields, the header has {}", f.len(), names.len()),
                ));
            }
            let mut v = [0.0; 5];
            for (c, (t, name)) in f.iter().zip(&names).enumerate() {
                v[c] = t
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| err(ln, name, format!("`{t}` is not a finite number")))?;
            }
            let want = h.bin(k);
            let edges = [
                (want.0, "lower edge"),
                (want.1, "upper edge"),
                (want.2, "centre"),
            ];
            for (c, (w, what)) in edges.into_iter().enumerate() {
                if v[c] != w {
                    return Err(err(
                        ln,
                        names[c],
                        format!(
                            "{} differs from {w:?}, the {what} of bin {} of {} of the run's \
                             histogram [{}, {}) (a row removed, inserted or edited, or \
                             another binning)",
                            f[c],
                            k + 1,
                            spec.bins,
                            spec.lo,
                            spec.hi
                        ),
                    ));
                }
            }
            h.counts[k] = f[3]
                .parse::<u64>()
                .map_err(|_| err(ln, "count", format!("`{}` is not a count", f[3])))?;
            densities.push((ln, v[4]));
        }
        let trailer = lines.next();
        let parsed = trailer.and_then(|(_, l)| {
            let t: Vec<&str> = l.split_whitespace().collect();
            match t[..] {
                ["#", "underflow", u, "overflow", o, "total", n] => Some((
                    u.parse::<u64>().ok()?,
                    o.parse::<u64>().ok()?,
                    n.parse::<u64>().ok()?,
                )),
                _ => None,
            }
        });
        let tl = spec.bins + 2;
        let Some((under, over, total)) = parsed else {
            return Err(err(
                tl,
                "trailer",
                format!(
                    "expected `# underflow U overflow O total T` after the {} bins, found {:?}",
                    spec.bins,
                    trailer.map(|t| t.1)
                ),
            ));
        };
        (h.under, h.over) = (under, over);
        if h.total() != total {
            return Err(err(
                tl,
                "total",
                format!(
                    "{total} is not the sum of the counts and outliers, {}",
                    h.total()
                ),
            ));
        }
        for ((ln, p), (_, _, want)) in densities.into_iter().zip(h.rows()) {
            if p != want {
                return Err(err(
                    ln,
                    "density",
                    format!("{p:?} is not count/(total·width) = {want:?}"),
                ));
            }
        }
        if let Some((ln, l)) = lines.next() {
            return Err(err(
                ln,
                "trailer",
                format!("unexpected `{l}` after the trailer"),
            ));
        }
        Ok(h)
    }

    /// `(bin centre, count, density)` rows; density `count/(total·width)`.
    pub fn rows(&self) -> Vec<(f64, u64, f64)> {
        let w = self.width();
        let t = self.total().max(1) as f64;
        self.counts
            .iter()
            .enumerate()
            .map(|(k, &c)| (self.bin(k).2, c, c as f64 / (t * w)))
            .collect()
    }
}

impl Histogram {
    /// Adds the counts of `other` (same spec).
    fn merge(&mut self, other: &Histogram) {
        debug_assert_eq!(self.spec, other.spec);
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
        self.under += other.under;
        self.over += other.over;
    }
}

/// Closed blocks kept at most (module doc): between this and twice this.
pub const HISTOGRAM_BLOCKS: usize = 8;

/// A [`Histogram`] in blocks of consecutive samples (module doc).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlockedHistogram {
    closed: Vec<Histogram>,
    block_samples: u64,
    open: Histogram,
    open_samples: u64,
    /// No blocks are kept (module doc: resumed from a checkpoint without them).
    unblocked: bool,
}

impl BlockedHistogram {
    /// Empty, with the spec validated ([`Histogram::new`]).
    pub fn new(spec: HistogramSpec) -> crate::Result<Self> {
        Ok(Self {
            closed: Vec::new(),
            block_samples: 1,
            open: Histogram::new(spec)?,
            open_samples: 0,
            unblocked: false,
        })
    }

    /// A histogram without blocks holding `total` (module doc).
    pub fn unblocked(total: Histogram) -> Self {
        Self {
            closed: Vec::new(),
            block_samples: 1,
            open: total,
            open_samples: 0,
            unblocked: true,
        }
    }

    /// Adds one value to the current sample.
    #[inline]
    pub fn add(&mut self, x: f64) {
        self.open.add(x);
    }

    /// Ends the current sample (module doc: blocks close and merge here).
    pub fn end_sample(&mut self) {
        if self.unblocked {
            return;
        }
        self.open_samples += 1;
        if self.open_samples < self.block_samples {
            return;
        }
        let empty = Histogram::new(self.open.spec).expect("a validated spec");
        self.closed.push(std::mem::replace(&mut self.open, empty));
        self.open_samples = 0;
        if self.closed.len() == 2 * HISTOGRAM_BLOCKS {
            let pairs = std::mem::take(&mut self.closed);
            for pair in pairs.chunks(2) {
                let mut h = pair[0].clone();
                h.merge(&pair[1]);
                self.closed.push(h);
            }
            self.block_samples *= 2;
        }
    }

    /// The histogram of every value added.
    pub fn total(&self) -> Histogram {
        let mut t = self.open.clone();
        for h in &self.closed {
            t.merge(h);
        }
        t
    }

    /// The closed blocks, in order, each of [`BlockedHistogram::block_samples`] samples.
    pub fn blocks(&self) -> &[Histogram] {
        &self.closed
    }

    /// Samples per closed block.
    pub fn block_samples(&self) -> u64 {
        self.block_samples
    }

    /// Writes [`BlockedHistogram::files`] into `dir`, each atomically.
    pub fn write_files(&self, dir: &std::path::Path) -> crate::Result<()> {
        for (name, text) in self.files() {
            crate::io::atomic::write_atomic(&dir.join(name), text.as_bytes())?;
        }
        Ok(())
    }

    /// The files of the histogram, name and content: `p_delta_y.csv` (the total,
    /// [`Histogram::to_csv`]) and `p_delta_y_blocks.csv`
    /// ([`BlockedHistogram::to_blocks_csv`]), the one rule for every run and
    /// analysis.
    pub fn files(&self) -> [(&'static str, String); 2] {
        [
            ("p_delta_y.csv", self.total().to_csv()),
            ("p_delta_y_blocks.csv", self.to_blocks_csv()),
        ]
    }

    /// `p_delta_y_blocks.csv`: `delta_y,count_1,…,count_B` per bin (bin centres
    /// as in [`Histogram::to_csv`]; the closed blocks in order), then
    /// `# blocks B samples_per_block S open_samples O`. The open block is not
    /// listed (the total histogram in `p_delta_y.csv` includes it).
    pub fn to_blocks_csv(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::from("delta_y");
        for b in 1..=self.closed.len() {
            let _ = write!(s, ",count_{b}");
        }
        s.push('\n');
        for k in 0..self.open.spec.bins {
            let _ = write!(s, "{:?}", self.open.bin(k).2);
            for h in &self.closed {
                let _ = write!(s, ",{}", h.counts[k]);
            }
            s.push('\n');
        }
        let _ = writeln!(
            s,
            "# blocks {} samples_per_block {} open_samples {}",
            self.closed.len(),
            self.block_samples,
            self.open_samples
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> HistogramSpec {
        HistogramSpec {
            lo: 0.0,
            hi: 10.0,
            bins: 10,
        }
    }

    #[test]
    fn the_csv_reads_back_exactly_and_damage_is_refused_at_its_line() {
        let mut h = Histogram::new(HistogramSpec::default()).unwrap();
        for k in 0..5000u64 {
            h.add(((k * 7919) % 1201) as f64 / 10.0 - 60.0);
        }
        h.add(f64::NAN);
        assert!(h.under > 0 && h.over > 0);
        let csv = h.to_csv();
        let origin = std::path::Path::new("p.csv");
        let spec = HistogramSpec::default();
        assert_eq!(Histogram::from_csv(&csv, spec, origin).unwrap(), h);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 1 + 1000 + 1);
        let edited = |k: usize, text: &str| {
            let mut l = lines.clone();
            l[k] = text;
            l.join("\n") + "\n"
        };
        let refused = |text: &str, needles: &[&str]| {
            let e = Histogram::from_csv(text, spec, origin)
                .unwrap_err()
                .to_string();
            for n in needles {
                assert!(e.contains(n), "{n:?} not in {e}");
            }
        };
        // Cut short (the first 50 lines), a row removed, a row inserted.
        refused(
            &(lines[..50].join("\n") + "\n"),
            &["p.csv:51", "49 of its 1000 bins"],
        );
        // (Line k + 1 holds bin k, numbered from 1.)
        let mut l = lines.clone();
        l.remove(300);
        refused(
            &l.join("\n"),
            &["p.csv:301", "delta_y_lo", "lower edge of bin 300 of 1000"],
        );
        let mut l = lines.clone();
        l.insert(300, lines[300]);
        refused(&l.join("\n"), &["p.csv:302", "delta_y_lo", "of bin 301 of"]);
        // An edited count, density, edge; a short row; another binning.
        let row = lines[520];
        let f: Vec<&str> = row.split(',').collect();
        let count: u64 = f[3].parse().unwrap();
        let bumped = format!("{},{},{},{},{}", f[0], f[1], f[2], count + 1, f[4]);
        refused(&edited(520, &bumped), &["p.csv:1002", "total"]);
        let density = format!("{},{},{},{},0.5", f[0], f[1], f[2], f[3]);
        refused(&edited(520, &density), &["p.csv:521", "density"]);
        let edge = format!("{},{},{},{},{}", f[0], f[1], "1.0", f[3], f[4]);
        refused(
            &edited(520, &edge),
            &["p.csv:521", "field `delta_y`", "centre of bin 520"],
        );
        refused(
            &edited(520, "1,2"),
            &["p.csv:521", "2 fields, the header has 5"],
        );
        refused(
            &edited(520, "a,b,c,d,e"),
            &["p.csv:521", "`a` is not a finite number"],
        );
        let other = HistogramSpec { bins: 500, ..spec };
        let e = Histogram::from_csv(&csv, other, origin)
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.csv:2") && e.contains("delta_y_hi"), "{e}");
        refused(&(csv.clone() + "x\n"), &["p.csv:1003", "after the trailer"]);
        refused(&csv.replacen("delta_y_lo", "lo", 1), &["p.csv:1", "header"]);
    }

    #[test]
    fn blocks_merge_pairwise_and_sum_to_the_total() {
        let mut b = BlockedHistogram::new(spec()).unwrap();
        let mut plain = Histogram::new(spec()).unwrap();
        for sample in 0..1000u64 {
            for j in 0..3 {
                let x = ((sample * 7 + j * 3) % 12) as f64 - 0.5;
                b.add(x);
                plain.add(x);
            }
            b.end_sample();
            let n = b.blocks().len();
            if sample + 1 >= HISTOGRAM_BLOCKS as u64 {
                assert!((HISTOGRAM_BLOCKS..2 * HISTOGRAM_BLOCKS).contains(&n), "{n}");
            }
            let closed = n as u64 * b.block_samples();
            assert!(closed <= sample + 1 && sample + 1 - closed < b.block_samples());
        }
        assert_eq!(b.total(), plain);
        // 1000 samples: blocks of 64 (15 closed = 960 samples, 40 open).
        assert_eq!(b.block_samples(), 64);
        assert_eq!(b.blocks().len(), 15);
        for h in b.blocks() {
            assert_eq!(h.total(), 3 * 64);
        }
        let csv = b.to_blocks_csv();
        assert!(csv.starts_with("delta_y,count_1,"));
        assert!(csv.ends_with("# blocks 15 samples_per_block 64 open_samples 40\n"));
        assert_eq!(csv.lines().count(), 1 + 10 + 1);
        // Unblocked (an old checkpoint's total): values still count, no blocks.
        let mut u = BlockedHistogram::unblocked(plain.clone());
        u.add(1.5);
        u.end_sample();
        plain.add(1.5);
        assert_eq!(u.total(), plain);
        assert!(u.blocks().is_empty());
    }
}
