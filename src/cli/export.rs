//! `jamflow export-lammps CONFIG.data (md --rate R (--zeta Z (--nu NU | --lf) | --nve)
//! [--dt DT] --steps K [--dump-every K] | qs --steps K [--gamma0 G]
//! [--linesearch quadratic|forcezero]) -o DIR`: writes a LAMMPS deck
//! (`in.jamflow`), the data file (`config.data`), the pair table (QS,
//! `harmonic.table`) and a README into DIR, every file atomically; see
//! [`crate::export`] for the mapping.
//!
//! Like `jamflow md`, an MD export starts by default from the streaming profile
//! `v = γ̇ y x̂` (`--init-velocity keep` keeps the file's velocities), so the two
//! commands simulate the same run. Bad parameters are rejected before anything is
//! written.

use crate::cli::md::InitVelocity;
use crate::dynamics::{set_streaming_velocities, Dissipation, MdParams};
use crate::export::{table::TableSpec, write_bundle, Export, LineSearch, MdExport, QsExport};
use crate::io::data::read_data;
use anyhow::{bail, Context};
use std::path::PathBuf;

/// Arguments of `jamflow export-lammps`.
#[derive(Debug, Clone, clap::Args)]
pub struct ExportArgs {
    /// LAMMPS data file (atom_style sphere) with the configuration.
    pub config: PathBuf,
    #[command(subcommand)]
    pub protocol: Protocol,
}

/// What to export.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum Protocol {
    /// Sheared MD (drag, LF or plain NVE).
    Md(MdExportArgs),
    /// Quasistatic shear (affine step + CG minimisation per step).
    Qs(QsExportArgs),
}

/// `export-lammps … md`.
#[derive(Debug, Clone, clap::Args)]
#[command(group(clap::ArgGroup::new("model").required(true).args(["nu", "lf", "nve"])))]
pub struct MdExportArgs {
    /// Shear rate γ̇ (0: no deformation).
    #[arg(long, allow_hyphen_values = true)]
    pub rate: f64,
    /// Friction coefficient ζ ≥ 0 (drag or LF).
    #[arg(long)]
    pub zeta: Option<f64>,
    /// Drag exponent ν > 0: F = −ζ c |c|^(ν−1).
    #[arg(long)]
    pub nu: Option<f64>,
    /// Pairwise normal damping of contacts (LF) instead of drag.
    #[arg(long)]
    pub lf: bool,
    /// No dissipation (plain NVE when the rate is 0).
    #[arg(long)]
    pub nve: bool,
    /// Time step.
    #[arg(long, default_value_t = 0.05)]
    pub dt: f64,
    /// Number of steps.
    #[arg(long)]
    pub steps: u64,
    /// Dump every K steps (default: steps/100, at least 1).
    #[arg(long)]
    pub dump_every: Option<u64>,
    /// Thermo output every K steps (default: 10, at most the dump interval).
    #[arg(long)]
    pub thermo_every: Option<u64>,
    /// Verlet skin.
    #[arg(long, default_value_t = 0.3)]
    pub skin: f64,
    /// Initial velocities written to the data file.
    #[arg(long, value_enum, default_value_t = InitVelocity::Streaming)]
    pub init_velocity: InitVelocity,
    /// Output directory (created if missing).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// LAMMPS line search (`min_modify line`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LineSearchArg {
    Quadratic,
    Forcezero,
}

/// `export-lammps … qs`.
#[derive(Debug, Clone, clap::Args)]
pub struct QsExportArgs {
    /// Number of QS steps.
    #[arg(long)]
    pub steps: u64,
    /// Strain step γ0.
    #[arg(long, default_value_t = crate::qs::DEFAULT_GAMMA0, allow_hyphen_values = true)]
    pub gamma0: f64,
    /// Line search of LAMMPS's CG.
    #[arg(long, value_enum, default_value_t = LineSearchArg::Forcezero)]
    pub linesearch: LineSearchArg,
    /// `minimize` force tolerance (2-norm of the force vector).
    #[arg(long, default_value_t = 1e-12)]
    pub ftol: f64,
    /// `minimize` relative energy tolerance.
    #[arg(long, default_value_t = 0.0)]
    pub etol: f64,
    /// `minimize` maximum iterations per step.
    #[arg(long, default_value_t = 100_000)]
    pub maxiter: u64,
    /// `minimize` maximum force evaluations per step.
    #[arg(long, default_value_t = 1_000_000)]
    pub maxeval: u64,
    /// Nodes of the pair table (per type pair).
    #[arg(long, default_value_t = TableSpec::default().n)]
    pub table_n: usize,
    /// Inner end of the pair table, as a fraction of σ.
    #[arg(long, default_value_t = TableSpec::default().rlo_frac)]
    pub table_rlo: f64,
    /// Output directory (created if missing).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// Runs `jamflow export-lammps`.
pub fn run(a: &ExportArgs) -> anyhow::Result<()> {
    let (mut sys, _) = read_data(&a.config)?;
    let source = a.config.display().to_string();
    let (export, dir) = match &a.protocol {
        Protocol::Md(m) => {
            let dissipation = match (m.nu, m.lf, m.nve, m.zeta) {
                (Some(nu), false, false, Some(zeta)) => Dissipation::Drag { zeta, nu },
                (None, true, false, Some(zeta)) => Dissipation::Lf { zeta },
                (None, false, true, None) => Dissipation::None,
                (None, false, true, Some(_)) => bail!("--nve takes no --zeta"),
                (_, _, _, None) => bail!("--nu and --lf need --zeta Z"),
                _ => bail!("give exactly one of --nu NU, --lf and --nve"),
            };
            let mut params = MdParams::new(m.dt, m.rate, dissipation);
            params.skin = m.skin;
            let dump_every = m.dump_every.unwrap_or((m.steps / 100).max(1));
            let thermo_every = m.thermo_every.unwrap_or(10.min(dump_every).max(1));
            let e = MdExport {
                params,
                steps: m.steps,
                dump_every,
                thermo_every,
            };
            e.validate()?;
            if m.init_velocity == InitVelocity::Streaming {
                set_streaming_velocities(&mut sys, m.rate, None);
            }
            (Export::Md(e), &m.output)
        }
        Protocol::Qs(q) => {
            let e = QsExport {
                gamma0: q.gamma0,
                steps: q.steps,
                line: match q.linesearch {
                    LineSearchArg::Quadratic => LineSearch::Quadratic,
                    LineSearchArg::Forcezero => LineSearch::Forcezero,
                },
                etol: q.etol,
                ftol: q.ftol,
                maxiter: q.maxiter,
                maxeval: q.maxeval,
                dmax: 0.1,
                table: TableSpec {
                    n: q.table_n,
                    rlo_frac: q.table_rlo,
                },
            };
            e.validate()?;
            (Export::Qs(e), &q.output)
        }
    };
    let written = write_bundle(dir, &sys, &source, &export)
        .with_context(|| format!("exporting {} to {}", source, dir.display()))?;
    for p in &written {
        eprintln!("jamflow export-lammps: wrote {}", p.display());
    }
    eprintln!(
        "jamflow export-lammps: run it with `cd {} && lmp -in in.jamflow`",
        dir.display()
    );
    Ok(())
}
