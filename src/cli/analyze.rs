//! `jamflow analyze DUMP… --mode md|qs [--rate R] [--dt DT] [--zeta Z] [--nu NU… | --lf]
//! [--data CONFIG.data] [--transient-frames K] [--lf-gap H] -o DIR`: the observables
//! of LAMMPS text dumps through jamflow's own observer code ([`crate::analyze`]).
//! MD frames are of the drag model (`--nu`, default 1) or, with `--lf`, of the LF
//! pair damping (`jamflow md --lf`; needs radii).
//!
//! Outputs in `DIR` (created if missing), only after every frame was read:
//! `summary.json` (the keys of `jamflow md` / `jamflow qs`
//! summaries where they coincide, plus `analyze`: files, frames, rate source,
//! validity bounds), `p_delta_y.csv` ([`crate::observe::Histogram::to_csv`], the
//! format of jamflow's own runs) and `p_delta_y_blocks.csv` (the same histogram
//! in blocks of consecutive frames, [`crate::observe::BlockedHistogram`]). They
//! land together ([`crate::io::atomic::write_atomic_all`]): all three are
//! written and synced as temporaries first, so a failed write (a full disk)
//! leaves `DIR` as it was, and a directory this run created is removed again;
//! `summary.json` is renamed last, so it is present only with the other two
//! complete. A malformed or truncated dump is an error naming
//! the file, line and frame, with a non-zero exit status and nothing written.
//! `DIR` must not hold a `jamflow md` or `jamflow qs` run, finished or not (one
//! of [`crate::checkpoint::RUN_FILES`], or a `summary.json` without the
//! `analyze` object): refused before any input is read. An earlier `analyze`'s
//! outputs in `DIR` are replaced.
//! Options the mode would ignore (`--lf-gap` in MD without `--lf`; `--rate`,
//! `--dt`, `--lf` in QS), `--lf` together with `--nu`, and an MD viscosity scale `|γ̇|^ν` that is
//! not a normal float are refused before anything is written. The one-line
//! report on stderr never prints NaN: without radii it says that η and Z need
//! them. The progress bar (bytes read) is drawn
//! only when stderr is a terminal.

use crate::analyze::{analyze, Mode, Options, Particles};
use crate::error::Error;
use crate::io::atomic::{remove_stale_temporaries, write_atomic_all};
use crate::io::data::read_data;
use crate::qs::LfPairs;
use anyhow::Context;
use indicatif::ProgressBar;
use std::path::{Path, PathBuf};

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
    /// Shear rate γ̇ (MD; default: inferred from the tilt change and the time
    /// step). When the tilt changes, a given rate must agree with the inferred
    /// one (relative 1e-6); it alone sets γ̇ for a single frame or an unchanging tilt.
    #[arg(long, allow_hyphen_values = true)]
    pub rate: Option<f64>,
    /// Time step (MD): needed when the dumps have no `ITEM: TIME`; otherwise
    /// checked against it.
    #[arg(long)]
    pub dt: Option<f64>,
    /// Friction coefficient ζ (MD: Γ and, with --lf, the damping forces; QS: η_QS).
    /// Default 1, with a warning: a dump does not record ζ, and Γ, the LF damping
    /// stress and η_QS are proportional to it.
    #[arg(long)]
    pub zeta: Option<f64>,
    /// MD: the drag exponent ν (default 1); QS: the exponents of η_QS(ν)
    /// (default 2/3,1,4/3). Comma-separated or repeated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub nu: Vec<f64>,
    /// MD: the frames are of the LF model (pairwise normal damping of contacts,
    /// or across gaps below --lf-gap, as `jamflow md --lf`) instead of drag:
    /// Γ = (ζ/A) Σ_damped (r̂·v_ij)² and
    /// the dissipative pair virial in σ and η, with the Lees–Edwards corrected
    /// v_ij, at the dumped velocities. Needs radii; excludes --nu.
    #[arg(long, conflicts_with = "nu")]
    pub lf: bool,
    /// LAMMPS data file with the radii (and types) by atom id, when the dump has no
    /// `radius` column (needed for Z, energies and stress in MD; always in QS).
    /// With a `radius` column it is checked against the dump (atom count, types,
    /// radii per id to relative 1e-5) and a mismatch refused.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Frames dropped at the start of the trajectory.
    #[arg(long, default_value_t = 0)]
    pub transient_frames: usize,
    /// QS: LF pair set = pairs within this gap after the affine move (default:
    /// overlapping pairs). MD with --lf: the frames' LF damping gap, as
    /// `jamflow md --lf --lf-gap H` (default 0: contacts only).
    #[arg(long)]
    pub lf_gap: Option<f64>,
    /// Output directory (created if missing); not a `jamflow md`/`qs` run's.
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
        o.zeta = self.zeta.unwrap_or(DEFAULT_ZETA);
        if !self.nu.is_empty() {
            o.nus = self.nu.clone();
        }
        o.lf = self.lf;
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

/// A summary value for the console: `fmt` of the number, `n/a` when the key is
/// missing or not a finite number (serde writes NaN as `null`).
fn show(v: &serde_json::Value, fmt: impl Fn(f64) -> String) -> String {
    match v.as_f64() {
        Some(x) if x.is_finite() => fmt(x),
        _ => "n/a".into(),
    }
}

/// The one-line report on stderr. Never prints NaN: a quantity that needs radii is
/// replaced by the reason when the frames had none (MD without `--data` or a
/// `radius` column), any other missing value by `n/a`.
fn console_line(an: &crate::analyze::Analysis, output: &std::path::Path) -> String {
    let s = &an.summary;
    let p = &an.provenance;
    let sci = |k: &serde_json::Value| show(k, |x| format!("{x:e}"));
    let est = |k: &str, d: usize| {
        let (m, e) = match (&s[k]["mean"], &s[k]["err"]) {
            (serde_json::Value::Null, _) => (&s[k], &s[format!("{k}_err").as_str()]),
            me => me,
        };
        format!(
            "{} ± {}",
            show(m, |x| format!("{x:.d$e}")),
            show(e, |x| format!("{x:.2e}"))
        )
    };
    match p.mode {
        Mode::Md => {
            let radius_part = if s.get("eta").is_none() && s.get("z").is_none() {
                "eta, Z: not computed (they need radii: give --data CONFIG.data or dump the `radius` column)".to_string()
            } else {
                format!(
                    "eta = {}, Z = {}",
                    est("eta", 6),
                    show(&s["z"], |x| format!("{x:.3}"))
                )
            };
            format!(
                "jamflow analyze: {} frames ({} averaged), rate = {}, <Δ_y²> = {}, {radius_part}, wrote {}",
                p.frames,
                p.samples,
                sci(&s["rate"]),
                est("delta_y2", 6),
                output.display()
            )
        }
        Mode::Qs => format!(
            "jamflow analyze: {} frames, {} QS steps, gamma0 = {}, <Δ_y²>^½ = {}, eta_QS,LF = {}, Z = {}, wrote {}",
            p.frames,
            p.samples,
            sci(&s["gamma0"]),
            show(&s["delta_y_rms"]["mean"], |x| format!("{x:.4}")),
            show(&s["eta_qs_lf"]["mean"], |x| format!("{x:.6e}")),
            show(&s["z"]["mean"], |x| format!("{x:.3}")),
            output.display()
        ),
    }
}

/// ζ when `--zeta` is not given.
const DEFAULT_ZETA: f64 = 1.0;

/// Refuses an output directory that holds a `jamflow md` or `jamflow qs` run,
/// finished or not: one of [`crate::checkpoint::RUN_FILES`], or a `summary.json`
/// that `analyze` did not write (no `analyze` object: a finished run's, or
/// another program's).
fn check_output_dir(dir: &Path) -> crate::error::Result<()> {
    let summary = dir.join("summary.json");
    let ours = || {
        std::fs::read_to_string(&summary)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|v| v.get("analyze").is_some_and(|a| a.is_object()))
    };
    let held = match crate::checkpoint::run_file_in(dir) {
        Some(f) => f,
        None if summary.is_file() && !ours() => "a summary.json that analyze did not write",
        None => return Ok(()),
    };
    Err(Error::param(
        "-o",
        dir.display(),
        format!(
            "holds a jamflow md or qs run ({held}), whose summary.json and P(Δ_y) files \
             analyze would overwrite: write to another directory (analyze replaces only \
             its own earlier outputs)"
        ),
    ))
}

/// Writes `files` (name, content) into `dir` as one output
/// ([`write_atomic_all`]: all staged before the first lands, the last one last;
/// on a failure the directories it created are removed again), after clearing
/// a killed writer's temporaries there.
fn write_outputs(dir: &Path, files: &[(&str, &[u8])]) -> anyhow::Result<()> {
    let r = remove_stale_temporaries(dir).and_then(|()| write_atomic_all(dir, files).map(drop));
    r.with_context(|| {
        format!(
            "jamflow analyze: writing the outputs to {} failed",
            dir.display()
        )
    })
}

/// Runs `jamflow analyze`.
pub fn run(a: &AnalyzeArgs) -> anyhow::Result<()> {
    let opts = a.options();
    // Usage errors before any file is read.
    opts.validate()
        .context("jamflow analyze: nothing written")?;
    check_output_dir(&a.output).context("jamflow analyze: nothing written")?;
    if a.zeta.is_none() {
        eprintln!(
            "jamflow: warning: analyze: no --zeta given, ζ = {DEFAULT_ZETA} assumed (a dump does not record it; Γ, the LF damping stress and η_QS are proportional to ζ)"
        );
    }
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
    let mut json = serde_json::to_string_pretty(&an.summary)?;
    json.push('\n');
    let [(p, p_csv), (b, b_csv)] = an.blocked.files();
    write_outputs(
        &a.output,
        &[
            (p, p_csv.as_bytes()),
            (b, b_csv.as_bytes()),
            ("summary.json", json.as_bytes()),
        ],
    )?;
    eprintln!("{}", console_line(&an, &a.output));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::dump::write_frame;
    use crate::System;

    /// `analyze` of two MD frames, with the `radius` column or without it.
    fn md_analysis(radius: bool) -> crate::analyze::Analysis {
        let dir = tempfile::tempdir().unwrap();
        let mut s = System::bidisperse(16, 0.8, 4).unwrap();
        let mut text = String::new();
        write_frame(&mut text, &s, 0, Some(0.0));
        s.shear_affinely(1e-3);
        write_frame(&mut text, &s, 10, Some(0.5));
        if !radius {
            text = text
                .lines()
                .map(|l| match l.strip_suffix(" radius") {
                    Some(h) => format!("{h}\n"),
                    None if !l.starts_with("ITEM") && l.split(' ').count() == 9 => {
                        format!("{}\n", l.rsplit_once(' ').unwrap().0)
                    }
                    None => format!("{l}\n"),
                })
                .collect();
        }
        let p = dir.path().join("t.dump");
        std::fs::write(&p, text).unwrap();
        let o = crate::analyze::Options::new(Mode::Md);
        analyze(std::slice::from_ref(&p), &o, None, &mut |_| {}).unwrap()
    }

    #[test]
    fn console_line_never_prints_nan() {
        let out = std::path::Path::new("OUT");
        let an = md_analysis(false);
        assert_eq!(an.provenance.radii, "none");
        let line = console_line(&an, out);
        assert!(!line.contains("NaN"), "{line}");
        assert!(
            line.contains("eta, Z: not computed (they need radii: give --data"),
            "{line}"
        );
        let line = console_line(&md_analysis(true), out);
        assert!(!line.contains("NaN") && !line.contains("n/a"), "{line}");
        assert!(line.contains("eta = ") && line.contains("Z = "), "{line}");
    }

    #[test]
    fn a_failed_write_removes_the_directories_it_created() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("new").join("out");
        // The last file's temporary cannot be made (no directory `sub`).
        let e = write_outputs(&out, &[("a.csv", b"a"), ("sub/summary.json", b"{}")]).unwrap_err();
        assert!(format!("{e:#}").contains("writing the outputs to"), "{e:#}");
        assert!(
            !tmp.path().join("new").exists(),
            "created directories removed"
        );
        // An existing directory stays, with what it held.
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("keep.txt"), "k").unwrap();
        write_outputs(&out, &[("a.csv", b"a"), ("sub/summary.json", b"{}")]).unwrap_err();
        let names: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["keep.txt"]);
        write_outputs(&out, &[("a.csv", b"a"), ("summary.json", b"{}")]).unwrap();
        assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), b"{}");
    }

    #[test]
    fn lf_gap_in_md_mode_is_a_usage_error() {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            a: AnalyzeArgs,
        }
        let parse = |extra: &[&str]| {
            let mut v = vec!["jamflow", "x.dump", "-o", "out"];
            v.extend_from_slice(extra);
            Cli::parse_from(v).a
        };
        let e = run(&parse(&["--mode", "md", "--lf-gap", "0.1"])).unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("--lf-gap in MD mode is the damping gap"),
            "{msg}"
        );
        assert!(
            !msg.contains("x.dump"),
            "refused before any file is read: {msg}"
        );
        let e = run(&parse(&["--mode", "qs", "--rate", "1e-3"])).unwrap_err();
        assert!(format!("{e:#}").contains("--rate is only for MD mode"));
    }
}
