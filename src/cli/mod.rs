//! The `jamflow` command line: one subcommand per file. Every subcommand returns
//! an error (printed by `main` with its chain, exit status 1; 130 for a run
//! stopped by a signal, [`crate::interrupt`]) instead of panicking; clap rejects
//! unknown flags with exit status 2. A command whose memory grows with a
//! parameter (`init --n`, `bench-forces --replicate`) refuses, naming it, a
//! size that would not fit in the memory available ([`check_memory`]) instead
//! of aborting in the allocation.

use anyhow::Context;
use clap::{Parser, Subcommand};

pub mod analyze;
pub mod bench;
pub mod export;
pub mod flowcurve;
pub mod forces;
pub mod init;
pub mod md;
pub mod progress;
pub mod qs;
pub mod reproduce;

/// Most worker threads a command accepts (`--threads`, `--jobs`): far above any
/// useful count on one machine, low enough that starting them is instant.
pub const MAX_THREADS: usize = 256;

/// Writes `text` and a newline to standard output, flushed. A closed pipe
/// (`jamflow forces … | head`) ends the output quietly, as Unix filters do; any
/// other write error (e.g. a full disk behind `> file`) is returned, so the
/// command fails with a message instead of `println!`'s panic.
pub fn print_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(e).context("writing to standard output")
        }
        _ => Ok(()),
    }
}

/// Refuses a command whose working memory, estimated as `disks ×
/// bytes_per_disk`, exceeds the memory available now (Linux `MemAvailable`; no
/// check where that is not readable), instead of letting the allocation abort
/// the process. `flag` and `value` name the parameter that sets the size
/// (`init --n`, `bench-forces --replicate`); each command measures its own
/// per-disk estimate.
pub fn check_memory(
    flag: &'static str,
    value: impl std::fmt::Display,
    disks: f64,
    bytes_per_disk: f64,
) -> anyhow::Result<()> {
    let Ok(info) = std::fs::read_to_string("/proc/meminfo") else {
        return Ok(());
    };
    let avail_kib = info
        .lines()
        .find_map(|l| l.strip_prefix("MemAvailable:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok());
    let need = disks * bytes_per_disk;
    match avail_kib {
        Some(kib) if need > 1024.0 * kib => Err(crate::Error::param(
            flag,
            value,
            format!(
                "{} disks need ≈ {:.1} GiB of memory (≈ {:.0} B per disk), {:.1} GiB are available",
                crate::error::readable(disks),
                need / (1u64 << 30) as f64,
                bytes_per_disk,
                kib / (1u64 << 20) as f64
            ),
        )
        .into()),
        _ => Ok(()),
    }
}

/// Checks a worker-thread count given as `flag`.
pub fn check_threads(flag: &str, n: usize) -> anyhow::Result<()> {
    if !(1..=MAX_THREADS).contains(&n) {
        anyhow::bail!("{flag} must lie in 1..={MAX_THREADS}, got {n}");
    }
    Ok(())
}

/// jamflow: sheared soft disks close to jamming (Andreotti, Barrat, Heussinger 2012).
#[derive(Debug, Parser)]
#[command(name = "jamflow", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands (each accepts negative numbers as values, so that `--phi -0.1`
/// is reported as an invalid φ rather than as an unknown flag).
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate a quenched bidisperse configuration and write it as a LAMMPS data file.
    #[command(allow_negative_numbers = true)]
    Init(init::InitArgs),
    /// Energy, forces, virial stress and contacts of a configuration.
    #[command(allow_negative_numbers = true)]
    Forces(forces::ForcesArgs),
    /// Time a neighbour-list build and a force evaluation (single thread).
    #[command(allow_negative_numbers = true)]
    BenchForces(bench::BenchArgs),
    /// Sheared MD run (drag or LF dissipation): time series, P(Δ_y), summary with η and the energy ledger.
    #[command(allow_negative_numbers = true)]
    Md(md::MdArgs),
    /// Sheared MD at several shear rates in parallel: one directory per rate and a combined CSV.
    #[command(allow_negative_numbers = true)]
    Flowcurve(flowcurve::FlowcurveArgs),
    /// Write a LAMMPS deck (MD or QS), the data file and a README into a directory.
    #[command(allow_negative_numbers = true)]
    ExportLammps(export::ExportArgs),
    /// Quasistatic shear: affine steps + CG/FIRE minimisation; per-step CSV, P(Δ_y), η_QS.
    #[command(allow_negative_numbers = true)]
    Qs(qs::QsArgs),
    /// Observables of LAMMPS text dumps (MD drag or --lf, or QS) through jamflow's own observer code.
    #[command(allow_negative_numbers = true)]
    Analyze(analyze::AnalyzeArgs),
    /// Reproduce the paper's figures and table (quick by default, full on demand).
    #[command(allow_negative_numbers = true)]
    Reproduce(reproduce::ReproduceArgs),
}

/// The settings in which a checkpoint's `saved` and the command line's `now`
/// differ, as `key: checkpoint A, command line B` (nested keys joined by dots;
/// both as JSON): the reason of a refused `--resume` (`md`, `qs`).
pub fn differences<T: serde::Serialize + std::fmt::Debug>(saved: &T, now: &T) -> String {
    fn walk(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
        match (a, b) {
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                for (k, va) in x {
                    let vb = y.get(k).unwrap_or(&serde_json::Value::Null);
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    walk(&p, va, vb, out);
                }
            }
            (serde_json::Value::Array(x), serde_json::Value::Array(y)) if x.len() == y.len() => {
                for (k, (va, vb)) in x.iter().zip(y).enumerate() {
                    walk(&format!("{path}[{k}]"), va, vb, out);
                }
            }
            _ if a != b => out.push(format!("{path}: checkpoint {a}, command line {b}")),
            _ => {}
        }
    }
    let (a, b) = (serde_json::to_value(saved), serde_json::to_value(now));
    let mut out = Vec::new();
    if let (Ok(a), Ok(b)) = (a, b) {
        walk("", &a, &b, &mut out);
    }
    if out.is_empty() {
        format!("checkpoint {saved:?}, command line {now:?}")
    } else {
        out.join("; ")
    }
}

/// Parses the command line and runs the subcommand.
pub fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    // Only the commands whose loops poll the flag take over the termination
    // signals; every other command keeps their default action (Ctrl-C ends it).
    if matches!(
        cli.command,
        Command::Md(_) | Command::Qs(_) | Command::Flowcurve(_) | Command::Reproduce(_)
    ) {
        crate::interrupt::install().context("installing the signal handlers")?;
    }
    const RESUME: &str = "rerun the same command with --resume to continue";
    let hint = |e| crate::interrupt::with_hint(e, RESUME);
    match &cli.command {
        Command::Init(a) => init::run(a),
        Command::Forces(a) => forces::run(a),
        Command::BenchForces(a) => bench::run(a),
        Command::Md(a) => md::run(a).map_err(hint),
        Command::Flowcurve(a) => flowcurve::run(a).map_err(hint),
        Command::ExportLammps(a) => export::run(a),
        Command::Qs(a) => qs::run(a).map_err(hint),
        Command::Analyze(a) => analyze::run(a),
        Command::Reproduce(a) => reproduce::run(a),
    }
}
