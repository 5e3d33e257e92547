//! `jamflow init --n N --phi PHI --seed S -o FILE.data`: a seeded bidisperse
//! configuration, quenched to force balance with CG on the fast pair path
//! (default since 2026-12-22: `E = 0` exactly below jamming, 60–70× faster than
//! FIRE at large N) or with `--minimizer fire` (FIRE at Δt₀ = 0.1, with which
//! every reference configuration in `golden/` and every preset's packing was
//! made; below jamming it leaves rounding-level overlaps, `E ≈ 10⁻²¹`,
//! [`crate::quench`]), written atomically as a LAMMPS data file. Nothing is written unless
//! every step succeeded. `--strain` obeys the resolution rule of affine shears
//! ([`System::check_affine_strain`], as `forces --strain`): it is refused, before
//! the quench, when f64 cannot resolve its displacements in the generated box.
//! An `N` whose working memory exceeds the memory available is refused before
//! anything is allocated ([`super::check_memory`], ≈ 400 B per disk).

use crate::cli::qs::MinimizerArg;
use crate::error::Error;
use crate::io::data::write_data;
use crate::minimize::{Cg, Fire, ForceNorm};
use crate::quench::{quench_cg, quench_reporting};
use crate::system::System;
use anyhow::Context;
use std::path::PathBuf;

/// Arguments of `jamflow init`.
#[derive(Debug, clap::Args)]
pub struct InitArgs {
    /// Number of disks (even: N/2 of diameter 1, N/2 of diameter 1.4).
    #[arg(long)]
    pub n: usize,
    /// Packing fraction φ = Σπr²/L², in (0, 1).
    #[arg(long)]
    pub phi: f64,
    /// Seed of the ChaCha8 generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Quench force tolerance on max_i |F_i| (the quench also stops at E = 0 exactly).
    #[arg(long, default_value_t = 1e-12)]
    pub ftol: f64,
    /// Quench minimiser: CG on the fast pair path (the default: `E = 0` exactly
    /// below jamming; N = 1024 at φ = 0.84 in 1.1 s, FIRE 68 s; N = 16384 at
    /// φ = 0.86 6.3 s, FIRE 6 min 50 s) or FIRE at Δt₀ = 0.1 (same criteria;
    /// every reference configuration in golden/ was made with it, and
    /// reference/'s regeneration scripts pass it).
    #[arg(long, value_enum, default_value_t = MinimizerArg::Cg)]
    pub minimizer: MinimizerArg,
    /// Apply this affine shear strain after the quench (not re-quenched); refused
    /// when f64 cannot resolve its displacements in this box (`|strain|·L` above
    /// ≈ 4.5·10⁶ diameters).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub strain: f64,
    /// Output LAMMPS data file.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Runs `jamflow init`.
pub fn run(a: &InitArgs) -> anyhow::Result<()> {
    if !a.strain.is_finite() {
        return Err(Error::param("--strain", a.strain, "must be finite").into());
    }
    super::check_memory("--n", a.n, a.n as f64, BYTES_PER_DISK)?;
    let mut sys = System::bidisperse(a.n, a.phi, a.seed)?;
    // Before the quench, which changes neither the box nor the radii the bound
    // depends on: a shear whose displacements f64 cannot resolve is refused.
    sys.check_affine_strain("--strain", a.strain)?;
    let (out, name) = match a.minimizer {
        MinimizerArg::Fire => {
            let fire = Fire {
                ftol: a.ftol,
                ..Fire::default()
            };
            // FIRE at large N takes minutes (N = 16384 at φ = 0.836: 1.1·10⁵
            // iterations, ≈ 3 min): show that it is working.
            let spinner = super::progress::spinner("quench (FIRE)");
            let out = quench_reporting(&mut sys, &fire, &mut |k| spinner.set_position(k));
            spinner.finish_and_clear();
            (out, "FIRE steps")
        }
        MinimizerArg::Cg => {
            let mut cg = Cg::default();
            cg.criteria.ftol = a.ftol;
            cg.criteria.force_norm = ForceNorm::Max;
            (quench_cg(&mut sys, &cg), "CG iterations")
        }
    };
    let out = out.with_context(|| format!("quenching N = {} at φ = {}", a.n, a.phi))?;
    if a.strain != 0.0 {
        sys.shear_affinely(a.strain);
    }
    let title = format!(
        "LAMMPS data file (jamflow {}: init --n {} --phi {} --seed {}; quench {:?} after {} {name}, E = {:e})",
        env!("CARGO_PKG_VERSION"),
        a.n,
        a.phi,
        a.seed,
        out.stop,
        out.iterations,
        out.energy
    );
    write_data(&a.output, &sys, &title)?;
    eprintln!(
        "jamflow init: wrote {} (N = {}, φ = {}, L = {}, quench {:?}, {} iterations, E = {:e})",
        a.output.display(),
        a.n,
        sys.packing_fraction(),
        sys.cell.side(),
        out.stop,
        out.iterations,
        out.energy
    );
    Ok(())
}

/// Working memory of `init` per disk, an upper estimate (system, FIRE vectors,
/// cell and neighbour lists: peak resident 17 MB at N = 65536, ≈ 260 B per disk
/// with the binary, 2026-12-16).
const BYTES_PER_DISK: f64 = 400.0;

#[cfg(test)]
mod tests {
    use super::*;

    fn args(n: usize, strain: f64, output: PathBuf) -> InitArgs {
        InitArgs {
            n,
            phi: 0.8,
            seed: 1,
            ftol: 1e-12,
            minimizer: MinimizerArg::Fire,
            strain,
            output,
        }
    }

    #[test]
    fn strains_beyond_f64_resolution_are_refused_before_writing() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("x.data");
        // The bound of `System::check_affine_strain` in the generated box.
        let sys = System::bidisperse(32, 0.8, 1).unwrap();
        let limit = sys.resolved_extent() / sys.cell.side();
        for g in [1e300, -1e300, 1e17, 1e12, 1e7, 1.01 * limit, f64::NAN] {
            let e = run(&args(32, g, out.clone())).unwrap_err().to_string();
            assert!(e.contains("--strain"), "{g}: {e}");
            if g.is_finite() {
                assert!(e.contains(&format!("must be ≤ {limit:e}")), "{g}: {e}");
            }
            assert!(!out.exists(), "{g}: nothing written");
        }
        // Within the bound the configuration is written, at that strain.
        run(&args(8, 12.7, out.clone())).unwrap();
        let (back, extras) = crate::io::data::read_data(&out).unwrap();
        assert!(extras.strain_from_title && back.cell.strain() == 12.7);
    }
}
