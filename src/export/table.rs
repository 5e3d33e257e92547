//! The `pair_style table linear N` file of the QS deck: the exact harmonic pair
//! energy and force sampled at nodes equally spaced in `r²`, one section per type
//! pair, and the error bound of LAMMPS's linear interpolation between them.
//!
//! Contract:
//! - Section `SIG{I}{J}` (`SIG_{I}_{J}` when a type exceeds 9) for every type pair
//!   `I ≤ J`, contact distance `σ = r_I + r_J`, header `N n RSQ r_lo σ` with
//!   `r_lo = rlo_frac·σ`; rows `k r_k E_k F_k` (`k = 1…n`) with
//!   `r_k² = r_lo² + (σ² − r_lo²)(k−1)/(n−1)` evaluated in exactly the order of
//!   `reference/qs/make_tables.py` (`((σ² − r_lo²)·(k−1))/(n−1)`, then
//!   `r_lo² +`), the last node set to `σ` exactly, `E = (1 − r/σ)²`,
//!   `F = (2/σ)(1 − r/σ)`. Same doubles as that script, so the two tables make
//!   LAMMPS compute the same numbers (floats here are written in shortest
//!   round-trip form, there with `%.17g`: both parse to the same doubles).
//! - With `pair_style table linear n`, an `RSQ` section of exactly `n` points and
//!   a cutoff equal to its outer end, LAMMPS (`PairTable::coeff`, `match = 1`)
//!   uses the file's values as its nodes without a spline and interpolates `E`
//!   and `F/r` linearly in `u = r²`. Per pair, with node spacing
//!   `h = (σ² − r_lo²)/(n − 1)`:
//!   `0 ≤ E_table − E ≤ h²/8 · max E''(u) = h²/(16 σ r_lo³)` (`E''(u) = 1/(2σr³)`),
//!   and `|F_table − F| ≤ r · h²/8 · max |(F/r)''(u)| = 3h²/(16 σ r_lo⁴)·(r/r_lo)`
//!   (`(F/r)(u) = (2/σ)(u^{−1/2} − 1/σ)`, second derivative `(3/(2σ)) u^{−5/2}`);
//!   [`TableSpec::energy_bound`] and [`TableSpec::force_bound`] give these numbers.
//!   Pairs closer than `r_lo` stop LAMMPS ("Pair distance < table inner cutoff").
//! - Size: `2 ≤ n ≤` [`MAX_N`] `= 10⁷` nodes per section and at most [`MAX_ROWS`]
//!   `= 3·10⁷` rows in the file (all sections), refused as parameter `table n`
//!   before anything is built. LAMMPS's own limit is far above (its table length
//!   is an `int`, 2³¹ − 1), but a row takes ~67 bytes of file and LAMMPS keeps
//!   ~8 doubles per node and pair (measured at n = 10⁷, 3 pairs: 2.0 GB file
//!   written in 33 s with 2.0 GB resident here; LAMMPS 1.9 GB resident and 45 s
//!   to read it and run one step), while the interpolation error at n = 10⁷
//!   (≤ 1.6·10⁻¹⁶ in E, ≤ 7.4·10⁻¹⁶/σ in F for r_lo = 0.8σ, ∝ 1/n²) is already
//!   down to ~20 ulps of E ≤ 0.04 and ~10 ulps of F ≤ 0.4/σ: larger tables cost
//!   gigabytes and buy next to nothing.

use crate::error::{Error, Result};
use std::fmt::Write as _;

/// Largest number of nodes per section: the interpolation error at 10⁷ nodes is
/// near double round-off, and the file already holds ~0.67 GB per type pair.
pub const MAX_N: usize = 10_000_000;

/// Largest number of rows in a table file (all sections): a bidisperse system
/// (3 type pairs) at [`MAX_N`], ~2 GB of file and of LAMMPS memory.
pub const MAX_ROWS: usize = 3 * MAX_N;

/// Bytes reserved per row of the table text (the longest row is 74 bytes).
const ROW_BYTES: usize = 80;

/// Resolution of the tabulated potential.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TableSpec {
    /// Number of nodes per section (`pair_style table linear n`), 2 ..= [`MAX_N`].
    pub n: usize,
    /// Inner end of each section as a fraction of σ, in (0, 1).
    pub rlo_frac: f64,
}

impl Default for TableSpec {
    /// `reference/qs/make_tables.py`'s defaults: 131072 nodes from 0.8σ to σ.
    fn default() -> Self {
        Self {
            n: 131_072,
            rlo_frac: 0.8,
        }
    }
}

impl TableSpec {
    /// Checks `2 ≤ n ≤ MAX_N` and `0 < rlo_frac < 1`.
    pub fn validate(&self) -> Result<()> {
        if self.n < 2 {
            return Err(Error::param("table n", self.n, "needs at least 2 nodes"));
        }
        if self.n > MAX_N {
            return Err(Error::param(
                "table n",
                self.n,
                format!(
                    "at most {MAX_N} nodes per section: there the interpolation error is already \
                     near double round-off, and the table file holds ~0.67 GB per type pair \
                     (LAMMPS needs as much memory)"
                ),
            ));
        }
        if !(self.rlo_frac > 0.0 && self.rlo_frac < 1.0) {
            return Err(Error::param(
                "table rlo_frac",
                self.rlo_frac,
                "the inner end r_lo/σ must lie in (0, 1)",
            ));
        }
        Ok(())
    }

    /// Checks that a table of `npairs` sections has at most [`MAX_ROWS`] rows.
    pub fn validate_rows(&self, npairs: usize) -> Result<()> {
        let rows = npairs.saturating_mul(self.n);
        if rows > MAX_ROWS {
            return Err(Error::param(
                "table n",
                self.n,
                format!(
                    "{npairs} type pairs x {} nodes = {rows} table rows, more than {MAX_ROWS} \
                     (~2 GB of file and of LAMMPS memory); use at most {} nodes",
                    self.n,
                    MAX_ROWS / npairs.max(1)
                ),
            ));
        }
        Ok(())
    }

    /// Node spacing in `r²` for contact distance `sigma`.
    pub fn spacing(&self, sigma: f64) -> f64 {
        let rlo = self.rlo_frac * sigma;
        (sigma * sigma - rlo * rlo) / (self.n - 1) as f64
    }

    /// Largest interpolation error of the pair energy, `h²/(16 σ r_lo³)`.
    pub fn energy_bound(&self, sigma: f64) -> f64 {
        let h = self.spacing(sigma);
        let rlo = self.rlo_frac * sigma;
        h * h / (16.0 * sigma * rlo.powi(3))
    }

    /// Largest interpolation error of the pair force magnitude (at `r ≤ σ`),
    /// `3h²/(16 σ r_lo⁴)·(σ/r_lo)`.
    pub fn force_bound(&self, sigma: f64) -> f64 {
        let h = self.spacing(sigma);
        let rlo = self.rlo_frac * sigma;
        3.0 * h * h / (16.0 * sigma * rlo.powi(4)) * (sigma / rlo)
    }
}

/// Section keyword for the type pair `(i, j)`, `i ≤ j`.
pub fn section_name(i: u32, j: u32) -> String {
    if i <= 9 && j <= 9 {
        format!("SIG{i}{j}")
    } else {
        format!("SIG_{i}_{j}")
    }
}

/// The table file for the given `(i, j, σ_ij)` type pairs.
pub fn table_text(pairs: &[(u32, u32, f64)], spec: &TableSpec, provenance: &str) -> Result<String> {
    spec.validate()?;
    spec.validate_rows(pairs.len())?;
    let n = spec.n;
    let bytes = pairs.len() * n * ROW_BYTES + 256; // ≤ MAX_ROWS·80 + 256: no overflow
    let mut s = String::new();
    s.try_reserve(bytes).map_err(|_| {
        Error::param(
            "table n",
            n,
            format!("cannot allocate {bytes} bytes for the table text; lower it"),
        )
    })?;
    let _ = writeln!(
        s,
        "# jamflow harmonic disks: E = (1 - r/sigma)^2, F = (2/sigma)(1 - r/sigma); {}",
        provenance.replace(['\n', '\r'], " ")
    );
    let _ = writeln!(
        s,
        "# nodes equally spaced in r^2 from {} sigma to sigma, N = {n} (jamflow export-lammps)",
        crate::io::exact(spec.rlo_frac)
    );
    for &(i, j, sigma) in pairs {
        let rlo = spec.rlo_frac * sigma;
        let _ = writeln!(
            s,
            "\n{}\nN {n} RSQ {} {}\n",
            section_name(i, j),
            crate::io::exact(rlo),
            crate::io::exact(sigma)
        );
        let span = sigma * sigma - rlo * rlo;
        let denom = (n - 1) as f64;
        for k in 0..n {
            let rsq = rlo * rlo + span * k as f64 / denom;
            let r = if k == n - 1 { sigma } else { rsq.sqrt() };
            let x = 1.0 - r / sigma;
            let e = x * x;
            let f = 2.0 / sigma * x;
            let _ = writeln!(
                s,
                "{} {} {} {}",
                k + 1,
                crate::io::exact(r),
                crate::io::exact(e),
                crate::io::exact(f)
            );
        }
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodes_end_at_sigma_with_zero_energy() {
        let spec = TableSpec {
            n: 5,
            rlo_frac: 0.8,
        };
        let t = table_text(&[(1, 2, 1.2)], &spec, "test").unwrap();
        let rows: Vec<&str> = t
            .lines()
            .filter(|l| l.starts_with(char::is_numeric))
            .collect();
        assert_eq!(rows.len(), 5);
        assert_eq!(rows[4], "5 1.2 0.0 0.0");
        assert!(t.contains("SIG12\nN 5 RSQ 0.96 1.2"));
        let first: Vec<f64> = rows[0].split(' ').map(|x| x.parse().unwrap()).collect();
        assert_eq!(first[1], 0.96);
        assert!((first[2] - 0.04).abs() < 1e-15 && (first[3] - 2.0 / 1.2 * 0.2).abs() < 1e-15);
    }

    #[test]
    fn bound_is_sharp_for_linear_interpolation() {
        // Measured worst error of the linear interpolant in u on a coarse table
        // stays below the bound and above half of it.
        let spec = TableSpec {
            n: 65,
            rlo_frac: 0.8,
        };
        let sigma = 1.4;
        let rlo = 0.8 * sigma;
        let h = spec.spacing(sigma);
        let e = |u: f64| (1.0 - u.sqrt() / sigma).powi(2);
        let mut worst: f64 = 0.0;
        for k in 0..spec.n - 1 {
            let u0 = rlo * rlo + h * k as f64;
            for s in 1..10 {
                let t = s as f64 / 10.0;
                let lin = e(u0) + t * (e(u0 + h) - e(u0));
                worst = worst.max(lin - e(u0 + t * h));
            }
        }
        let b = spec.energy_bound(sigma);
        assert!(worst <= b && worst > 0.5 * b, "worst {worst} bound {b}");
    }

    #[test]
    fn rejects_bad_specs_and_names_sections() {
        assert!(TableSpec {
            n: 1,
            rlo_frac: 0.5
        }
        .validate()
        .is_err());
        assert!(TableSpec {
            n: 10,
            rlo_frac: 1.0
        }
        .validate()
        .is_err());
        assert!(TableSpec {
            n: 10,
            rlo_frac: f64::NAN
        }
        .validate()
        .is_err());
        assert_eq!(section_name(1, 2), "SIG12");
        assert_eq!(section_name(3, 12), "SIG_3_12");
    }

    #[test]
    fn size_is_bounded_before_anything_is_allocated() {
        let at = |n| TableSpec { n, rlo_frac: 0.8 };
        at(MAX_N).validate().unwrap();
        at(MAX_N).validate_rows(3).unwrap();
        for n in [MAX_N + 1, 100_000_000_000, usize::MAX] {
            let msg = at(n).validate().unwrap_err().to_string();
            assert!(
                msg.starts_with("invalid parameter `table n`") && msg.contains("at most 10000000"),
                "{msg}"
            );
            // table_text refuses it without reserving n rows (the old abort).
            let msg = table_text(&[(1, 1, 1.0), (1, 2, 1.2), (2, 2, 1.4)], &at(n), "t")
                .unwrap_err()
                .to_string();
            assert!(msg.contains("table n"), "{msg}");
        }
        // The row budget over all sections: 4 pairs at MAX_N is too much.
        let msg = at(MAX_N).validate_rows(4).unwrap_err().to_string();
        assert!(
            msg.contains("4 type pairs") && msg.contains("use at most 7500000 nodes"),
            "{msg}"
        );
        at(MAX_ROWS / 4).validate_rows(4).unwrap();
        let pairs: Vec<_> = (1..=4).map(|i| (i, i, 1.0)).collect();
        assert!(table_text(&pairs, &at(MAX_N), "t").is_err());
        // The interpolation error the bound is justified by (r_lo = 0.8σ).
        for sigma in [1.0, 1.4] {
            assert!(at(MAX_N).energy_bound(sigma) < 1.6e-16);
            assert!(at(MAX_N).force_bound(sigma) < 7.5e-16 / sigma);
        }
    }
}
