//! `jamflow export-lammps CONFIG.data (md --rate R (--zeta Z (--nu NU | --lf) | --nve)
//! [--dt DT] --steps K [--dump-every K] | qs --steps K [--gamma0 G]
//! [--linesearch quadratic|forcezero]) -o DIR`: writes a LAMMPS deck
//! (`in.jamflow`), the data file (`config.data`), the pair table (QS,
//! `harmonic.table`) and a README into DIR, all or nothing
//! ([`crate::export::write_bundle`]: a failed write, e.g. a full disk, leaves
//! DIR as it was; other files in an existing DIR are kept); see
//! [`crate::export`] for the mapping.
//!
//! Like `jamflow md`, an MD export starts by default from the streaming profile
//! `v = γ̇ y x̂` (`--init-velocity keep` keeps the file's velocities), so the two
//! commands simulate the same run. Bad parameters are rejected before anything is
//! written, by `jamflow md`'s and `jamflow qs`'s own rules plus the deck's
//! ([`MdExport::validate`]: a step strain `|γ̇| dt < ½`; [`MdExport::check_box`]:
//! `σ_max + LF gap < L/2` and a skin of at most the box side `L`, looser than
//! what jamflow's own cell list holds in the box;
//! [`QsExport::validate`]). Negative numbers are parsed as values (`--zeta -1`,
//! `--skin -1`, `--ftol -1`), so the range checks name them. Among the refusals
//! is every count or interval above LAMMPS's `int`
//! (2³¹ − 1: `--steps`, `--dump-every`, `--thermo-every`, `--maxiter`,
//! `--maxeval`) and tables above `--table-n 10000000`
//! ([`crate::export::table::MAX_N`]); the MD cadence defaults derived from
//! `--steps` never exceed it, so they are in range whenever `--steps` is.

use crate::cli::md::{InitVelocity, LfArgs};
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
    #[command(allow_negative_numbers = true)]
    Md(MdExportArgs),
    /// Quasistatic shear (affine step + CG minimisation per step).
    #[command(allow_negative_numbers = true)]
    Qs(QsExportArgs),
}

/// `export-lammps … md`.
#[derive(Debug, Clone, clap::Args)]
#[command(group(clap::ArgGroup::new("model").required(true).args(["nu", "lf", "nve"])))]
pub struct MdExportArgs {
    /// Shear rate γ̇ (0: no deformation; |γ̇|·dt < ½).
    #[arg(long, allow_hyphen_values = true)]
    pub rate: f64,
    /// Friction coefficient ζ ≥ 0 (drag or LF).
    #[arg(long)]
    pub zeta: Option<f64>,
    /// Drag exponent ν > 0: F = −ζ c |c|^(ν−1).
    #[arg(long)]
    pub nu: Option<f64>,
    #[command(flatten)]
    pub lf: LfArgs,
    /// No dissipation (plain NVE when the rate is 0).
    #[arg(long)]
    pub nve: bool,
    /// Time step.
    #[arg(long, default_value_t = 0.05)]
    pub dt: f64,
    /// Number of steps, at most 2147483647 (LAMMPS's `run N` is an int).
    #[arg(long)]
    pub steps: u64,
    /// Dump every K steps (default: steps/100, at least 1; at most 2147483647).
    #[arg(long)]
    pub dump_every: Option<u64>,
    /// Thermo output every K steps (default: 10, at most the dump interval; at
    /// most 2147483647).
    #[arg(long)]
    pub thermo_every: Option<u64>,
    /// Verlet skin (≥ 0, at most the box side).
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
    /// Number of QS steps, at most 2147483647 (LAMMPS's `variable loop N` is an int).
    #[arg(long)]
    pub steps: u64,
    /// Strain step γ0 (1e-12 ≤ |γ0| < ½).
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
    /// `minimize` maximum iterations per step (a LAMMPS int: at most 2147483647).
    #[arg(long, default_value_t = 100_000)]
    pub maxiter: u64,
    /// `minimize` maximum force evaluations per step (a LAMMPS int: at most
    /// 2147483647).
    #[arg(long, default_value_t = 1_000_000)]
    pub maxeval: u64,
    /// Nodes of the pair table per type pair, 2 to 10000000 (10⁷).
    ///
    /// LAMMPS's `pair_style table linear N` takes an int, but the table is
    /// written as text, one ~67-byte row per node and type pair, and LAMMPS
    /// holds ~8 doubles per node and pair: 10⁷ nodes are already ~0.67 GB of
    /// file (and of LAMMPS memory) per type pair, 2 GB for a bidisperse system
    /// (measured: LAMMPS 29 Sep 2021 reads that in 45 s, 1.9 GB resident),
    /// while the interpolation error, ∝ 1/N², is then near double round-off
    /// (≤ 2e-16 in energy). Hence at most 10⁷ nodes, and at most 3·10⁷ rows
    /// over all type pairs.
    #[arg(long, default_value_t = TableSpec::default().n)]
    pub table_n: usize,
    /// Inner end of the pair table, as a fraction of σ.
    #[arg(long, default_value_t = TableSpec::default().rlo_frac)]
    pub table_rlo: f64,
    /// Output directory (created if missing).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// The dump and thermo intervals: the flags, or the defaults `max(steps/100, 1)`
/// and `max(min(10, dump), 1)`. A default never exceeds `max(steps, 1)`, so it is a
/// valid LAMMPS int whenever `steps` is ([`MdExport::validate`] checks `steps`
/// first and names it).
fn cadences(steps: u64, dump_every: Option<u64>, thermo_every: Option<u64>) -> (u64, u64) {
    let dump_every = dump_every.unwrap_or((steps / 100).max(1));
    let thermo_every = thermo_every.unwrap_or(10.min(dump_every).max(1));
    (dump_every, thermo_every)
}

/// Runs `jamflow export-lammps`.
pub fn run(a: &ExportArgs) -> anyhow::Result<()> {
    let (mut sys, _) = read_data(&a.config)?;
    let source = a.config.display().to_string();
    let (export, dir) = match &a.protocol {
        Protocol::Md(m) => {
            let dissipation = match (m.nu, m.lf.gap()?, m.nve, m.zeta) {
                (Some(nu), None, false, Some(zeta)) => Dissipation::Drag { zeta, nu },
                (None, Some(gap), false, Some(zeta)) => Dissipation::Lf { zeta, gap },
                (None, None, true, None) => Dissipation::None,
                (None, None, true, Some(_)) => bail!("--nve takes no --zeta"),
                (_, _, _, None) => bail!("--nu and --lf need --zeta Z"),
                _ => bail!("give exactly one of --nu NU, --lf and --nve"),
            };
            let mut params = MdParams::new(m.dt, m.rate, dissipation);
            params.skin = m.skin;
            let (dump_every, thermo_every) = cadences(m.steps, m.dump_every, m.thermo_every);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::LAMMPS_INT_MAX;

    fn md(steps: u64, dump: Option<u64>, thermo: Option<u64>) -> MdExport {
        let (dump_every, thermo_every) = cadences(steps, dump, thermo);
        MdExport {
            params: MdParams::new(0.05, 1e-3, Dissipation::Drag { zeta: 1.0, nu: 1.0 }),
            steps,
            dump_every,
            thermo_every,
        }
    }

    #[test]
    fn derived_cadences_are_valid_whenever_steps_is() {
        assert_eq!(cadences(10, None, None), (1, 1));
        assert_eq!(cadences(5000, None, None), (50, 10));
        assert_eq!(cadences(5000, Some(3), None), (3, 3));
        for steps in [1, 99, 100, 12345, LAMMPS_INT_MAX] {
            md(steps, None, None).validate().unwrap();
        }
        // Above the limit the error names `steps`, not the defaults derived from it.
        for steps in [LAMMPS_INT_MAX + 1, 100 * (LAMMPS_INT_MAX + 1), u64::MAX] {
            let msg = md(steps, None, None).validate().unwrap_err().to_string();
            assert!(
                msg.starts_with("invalid parameter `steps`") && msg.contains("`run N`"),
                "{msg}"
            );
        }
        let msg = md(10, Some(LAMMPS_INT_MAX + 1), None)
            .validate()
            .unwrap_err()
            .to_string();
        assert!(msg.contains("`dump_every`"), "{msg}");
        let msg = md(10, None, Some(LAMMPS_INT_MAX + 1))
            .validate()
            .unwrap_err()
            .to_string();
        assert!(msg.contains("`thermo_every`"), "{msg}");
    }
}
