//! `jamflow bench-forces FILE.data [--replicate K] [--evaluations M] [--skin S]`:
//! single-thread wall time of a neighbour-list build and of one force evaluation
//! (energy, forces, virial, contacts) on a configuration, as one JSON object. The
//! side-by-side script `benches/lammps_side_by_side.sh` runs it next to LAMMPS on
//! the same configuration; criterion benches (`cargo bench`) are the regression
//! guard. A `--replicate K` whose `N·K²` disks would not fit in the memory
//! available is refused before the replica is built ([`super::check_memory`],
//! estimate [`bytes_per_disk`]); `--evaluations 0` is refused.

use crate::io::data::read_data;
use crate::neighbors::{Method, NeighborList};
use crate::potential::{evaluate, Harmonic};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `jamflow bench-forces`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// LAMMPS data file.
    pub file: PathBuf,
    /// Replicate the configuration K×K times first (as LAMMPS `replicate K K 1`).
    #[arg(long, default_value_t = 1)]
    pub replicate: usize,
    /// Number of timed force evaluations (and list builds).
    #[arg(long, default_value_t = 100)]
    pub evaluations: usize,
    /// Verlet skin of the list whose build is timed.
    #[arg(long, default_value_t = 0.3)]
    pub skin: f64,
}

/// Timings in seconds.
#[derive(Debug, Serialize)]
pub struct BenchReport {
    pub n: usize,
    pub evaluations: usize,
    pub seconds_per_build: f64,
    pub seconds_per_evaluation: f64,
    pub pairs_in_list: usize,
    pub contacts: usize,
    pub energy: f64,
}

/// Fixed working memory of `bench-forces` per disk of the replica, an upper
/// estimate: system (positions, velocities, radii, types), cell list, the
/// list's reference positions, the forces of two evaluations. Measured with
/// `/usr/bin/time -f %M` on the replicas of an N = 64, φ = 0.84 `init`
/// configuration at the default skin 0.3: 122 MB resident at K = 128
/// (1.05·10⁶ disks), 473 MB at K = 256 (4.19·10⁶), i.e. 114 B per disk, of
/// which ≈ 26 B are the pair list (3.3 listed pairs of 8 B per disk) and
/// ≈ 88 B the rest (2026-12-22).
pub const BYTES_PER_DISK: f64 = 160.0;

/// Bytes per listed pair (`[u32; 2]`, doubled for the growth of the list's
/// vector).
pub const BYTES_PER_PAIR: f64 = 16.0;

/// Estimated working memory per disk of a replica of `sys` with `disks` disks
/// and a Verlet list of skin `skin`: [`BYTES_PER_DISK`] plus [`BYTES_PER_PAIR`]
/// for each of the `½ π (2 r_max + skin)² N/L²` pairs per disk the list holds
/// at most (every pair within the list's reach, at the file's number density;
/// never more than `disks`). The pair term matters for large skins: `--skin
/// 10` lists ≈ 140 pairs per disk. A skin that is not finite and ≥ 0 adds
/// nothing here: the neighbour list refuses it.
pub fn bytes_per_disk(sys: &crate::System, skin: f64, disks: f64) -> f64 {
    let reach = 2.0 * sys.max_radius() + skin;
    let density = sys.len() as f64 / (sys.cell.side() * sys.cell.side());
    let pairs = if skin.is_finite() && skin >= 0.0 {
        (0.5 * std::f64::consts::PI * reach * reach * density).min(disks)
    } else {
        0.0
    };
    BYTES_PER_DISK + BYTES_PER_PAIR * pairs
}

/// Runs `jamflow bench-forces`.
pub fn run(a: &BenchArgs) -> anyhow::Result<()> {
    if a.evaluations == 0 {
        anyhow::bail!("--evaluations must be ≥ 1");
    }
    let (sys, _) = read_data(&a.file)?;
    let k = a.replicate as f64;
    let disks = sys.len() as f64 * k * k;
    super::check_memory(
        "--replicate",
        a.replicate,
        disks,
        bytes_per_disk(&sys, a.skin, disks),
    )?;
    let sys = sys.replicate(a.replicate)?;
    let mut list = NeighborList::new(&sys, Method::Verlet { skin: a.skin })?;
    let t = Instant::now();
    for _ in 0..a.evaluations {
        list.rebuild(&sys)?;
    }
    let build = t.elapsed().as_secs_f64() / a.evaluations as f64;
    let pot = Harmonic::default();
    let mut ev = evaluate(&sys, list.pairs(), pot, false);
    let t = Instant::now();
    for _ in 0..a.evaluations {
        ev = evaluate(&sys, list.pairs(), pot, false);
        std::hint::black_box(&ev);
    }
    let eval = t.elapsed().as_secs_f64() / a.evaluations as f64;
    let pairs_in_list = match list.pairs() {
        crate::potential::Pairs::MinImage(p) => p.len(),
        crate::potential::Pairs::AllImages => 0,
    };
    let r = BenchReport {
        n: sys.len(),
        evaluations: a.evaluations,
        seconds_per_build: build,
        seconds_per_evaluation: eval,
        pairs_in_list,
        contacts: ev.contacts,
        energy: ev.energy,
    };
    super::print_stdout(&serde_json::to_string(&r)?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_estimate_covers_the_measurement_and_grows_with_the_skin() {
        let sys = crate::System::bidisperse(64, 0.84, 1).unwrap();
        let many = 1e6;
        // Measured: 114 B per disk at the default skin.
        let at_default = bytes_per_disk(&sys, 0.3, many);
        assert!((114.0..300.0).contains(&at_default), "{at_default}");
        assert!(bytes_per_disk(&sys, 10.0, many) > 10.0 * at_default);
        // Never more pairs per disk than disks; bad skins add nothing.
        assert_eq!(bytes_per_disk(&sys, 1e300, 64.0), 160.0 + 16.0 * 64.0);
        for bad in [f64::NAN, -1.0, f64::INFINITY] {
            assert_eq!(bytes_per_disk(&sys, bad, many), 160.0);
        }
    }
}
