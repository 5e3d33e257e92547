//! `jamflow analyze DUMP… --mode md|qs [--rate R] [--dt DT] [--zeta Z] [--nu NU…]
//! [--data CONFIG.data] [--transient-frames K] [--lf-gap H] -o DIR`: the observables
//! of LAMMPS text dumps through jamflow's own observer code ([`crate::analyze`]).
//!
//! Outputs in `DIR` (created if missing), each written atomically, and only after
//! every frame was read: `summary.json` (the keys of `jamflow md` / `jamflow qs`
//! summaries where they coincide, plus `analyze`: files, frames, rate source,
//! validity bounds) and `p_delta_y.csv` ([`crate::observe::Histogram::to_csv`], the
//! format of jamflow's own runs). A malformed or truncated dump is an error naming
//! the file, line and frame, with a non-zero exit status and nothing written.
//! The progress bar (bytes read) is drawn only when stderr is a terminal.

use crate::analyze::{analyze, Mode, Options, Particles};
use crate::io::atomic::write_atomic;
use crate::io::data::read_data;
use crate::qs::LfPairs;
use anyhow::Context;
use indicatif::ProgressBar;
use std::path::PathBuf;

/// What the dump frames are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// MD trajectory: positions and lab-frame velocities (`vx vy`).
    Md,
    /// One frame per QS step (e.g. the `post` dumps of `export-lammps … qs`).
    Qs,
}

/// Arguments of `jamflow analyze`.
#[derive(Debug, Clone, clap::Args)]
pub struct AnalyzeArgs {
    /// LAMMPS text dumps, in trajectory order (several files: consecutive parts).
    #[arg(required = true)]
    pub dumps: Vec<PathBuf>,
    /// What the frames are.
    #[arg(long, value_enum)]
    pub mode: ModeArg,
    /// Shear rate γ̇ (MD; default: inferred from the tilt change and --dt).
    #[arg(long, allow_hyphen_values = true)]
    pub rate: Option<f64>,
    /// Time step for the rate inference (MD; default 0.05).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Friction coefficient ζ (MD: drag power Γ; QS: η_QS).
    #[arg(long, default_value_t = 1.0)]
    pub zeta: f64,
    /// MD: the drag exponent ν (default 1); QS: the exponents of η_QS(ν)
    /// (default 2/3,1,4/3). Comma-separated or repeated.
    #[arg(long, value_delimiter = ',')]
    pub nu: Vec<f64>,
    /// LAMMPS data file with the radii (and types) by atom id, when the dump has no
    /// `radius` column (needed for Z, energies and stress in MD; always in QS).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Frames dropped at the start of the trajectory.
    #[arg(long, default_value_t = 0)]
    pub transient_frames: usize,
    /// QS: LF pair set = pairs within this gap after the affine move (default:
    /// overlapping pairs).
    #[arg(long)]
    pub lf_gap: Option<f64>,
    /// Output directory (created if missing).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

impl AnalyzeArgs {
    /// The analysis options these arguments stand for.
    pub fn options(&self) -> Options {
        let mode = match self.mode {
            ModeArg::Md => Mode::Md,
            ModeArg::Qs => Mode::Qs,
        };
        let mut o = Options::new(mode);
        o.rate = self.rate;
        o.dt = self.dt;
        o.zeta = self.zeta;
        if !self.nu.is_empty() {
            o.nus = self.nu.clone();
        }
        o.transient_frames = self.transient_frames;
        o.lf_pairs = match self.lf_gap {
            None => LfPairs::Overlap,
            Some(h) => LfPairs::Gap(h),
        };
        o
    }
}

/// A byte-count progress bar on stderr, hidden when stderr is not a terminal.
fn progress_bar(len: u64) -> ProgressBar {
    super::progress::bar(
        len,
        "{prefix:>10} [{elapsed_precise}] {wide_bar} {bytes}/{total_bytes} (eta {eta})",
        "analyze",
    )
}

/// Runs `jamflow analyze`.
pub fn run(a: &AnalyzeArgs) -> anyhow::Result<()> {
    let opts = a.options();
    let particles = match &a.data {
        Some(p) => {
            let (sys, _) = read_data(p).with_context(|| format!("reading {}", p.display()))?;
            Some(Particles::from_system(&sys, p))
        }
        None => None,
    };
    let total: u64 = a
        .dumps
        .iter()
        .filter_map(|f| std::fs::metadata(f).ok())
        .map(|m| m.len())
        .sum();
    let bar = progress_bar(total);
    let result = analyze(&a.dumps, &opts, particles.as_ref(), &mut |b| {
        bar.set_position(b)
    });
    bar.finish_and_clear();
    let an = result.context("jamflow analyze: nothing written")?;
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("creating {}", a.output.display()))?;
    write_atomic(
        &a.output.join("p_delta_y.csv"),
        an.histogram.to_csv().as_bytes(),
    )?;
    let mut json = serde_json::to_string_pretty(&an.summary)?;
    json.push('\n');
    write_atomic(&a.output.join("summary.json"), json.as_bytes())?;
    let s = &an.summary;
    let num = |k: &str| s.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
    let p = &an.provenance;
    match p.mode {
        Mode::Md => eprintln!(
            "jamflow analyze: {} frames ({} averaged), rate = {:e}, <Δ_y²> = {:.6e} ± {:.2e}, eta = {:.6e} ± {:.2e}, Z = {:.3}, wrote {}",
            p.frames,
            p.samples,
            num("rate"),
            s["delta_y2"]["mean"].as_f64().unwrap_or(f64::NAN),
            s["delta_y2"]["err"].as_f64().unwrap_or(f64::NAN),
            num("eta"),
            num("eta_err"),
            num("z"),
            a.output.display()
        ),
        Mode::Qs => eprintln!(
            "jamflow analyze: {} frames, {} QS steps, gamma0 = {:e}, <Δ_y²>^½ = {:.4}, eta_QS,LF = {:.6e}, Z = {:.3}, wrote {}",
            p.frames,
            p.samples,
            num("gamma0"),
            s["delta_y_rms"]["mean"].as_f64().unwrap_or(f64::NAN),
            s["eta_qs_lf"]["mean"].as_f64().unwrap_or(f64::NAN),
            s["z"]["mean"].as_f64().unwrap_or(f64::NAN),
            a.output.display()
        ),
    }
    Ok(())
}
