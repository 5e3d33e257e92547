//! Histograms of `Δ_y`: [`Histogram`] (fixed linear bins with under- and
//! overflow, the `p_delta_y.csv` format) and [`BlockedHistogram`], the same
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

    /// The P(Δ_y) file format shared by every jamflow run (`p_delta_y.csv`):
    /// `delta_y_lo,delta_y_hi,delta_y,count,density` per bin (`delta_y` is the
    /// centre, density `count/(total·width)` with `total` including outliers),
    /// then `# underflow U overflow O total T`.
    pub fn to_csv(&self) -> String {
        use std::fmt::Write as _;
        let w = self.width();
        let mut s = String::from("delta_y_lo,delta_y_hi,delta_y,count,density\n");
        for (k, (x, c, p)) in self.rows().into_iter().enumerate() {
            let lo = self.spec.lo + k as f64 * w;
            let _ = writeln!(s, "{lo:?},{:?},{x:?},{c},{p:?}", lo + w);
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

    /// `(bin centre, count, density)` rows; density `count/(total·width)`.
    pub fn rows(&self) -> Vec<(f64, u64, f64)> {
        let w = self.width();
        let t = self.total().max(1) as f64;
        self.counts
            .iter()
            .enumerate()
            .map(|(k, &c)| (self.spec.lo + (k as f64 + 0.5) * w, c, c as f64 / (t * w)))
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
        let w = self.open.width();
        for k in 0..self.open.spec.bins {
            let _ = write!(s, "{:?}", self.open.spec.lo + (k as f64 + 0.5) * w);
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
