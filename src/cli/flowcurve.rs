//! `jamflow flowcurve CONFIG.data (--rates R1,R2,… | --rate-range LO:HI:K) --zeta Z
//! (--nu NU | --lf) --strain S [--transient S0] … -o DIR`: one sheared MD run per
//! shear rate, in parallel.
//!
//! Contract:
//! - `--rate-range LO:HI:K` is `K ≥ 2` rates spaced evenly in `log γ̇` from LO to HI
//!   inclusive (`K = 1`: LO alone); both forms keep the order given. At most
//!   [`MAX_RATES`] rates, checked before any rate is planned (`K` is checked
//!   before the list is generated): every planned rate costs memory (its run
//!   settings, directory name and progress bar, several kB) before any runs.
//!   Values starting with `-` are parsed (`--rate-range -1e-2:…`) and refused
//!   by the range checks, naming the flag.
//! - Each rate runs [`super::md::execute`] into `DIR/rate_<γ̇>/` (the same files as
//!   `jamflow md`), independently and deterministically: the results do not
//!   depend on the number of threads (`--threads`, default: all cores) or on the
//!   scheduling. Rates run in parallel with rayon, one thread per run.
//! - `DIR/flowcurve.csv` (atomic) has one row per rate in the given order:
//!   [`FLOWCURVE_HEADER`]; it is written only when every rate has finished (a
//!   failed or interrupted rate leaves the finished rates' directories, not a
//!   partial table). At most [`super::MAX_THREADS`] threads. Arguments are
//!   checked before `DIR` is created; a `DIR` this run created is removed again
//!   if every rate failed before writing anything into it.
//! - Progress: one indicatif bar per rate on stderr, hidden when stderr is not a
//!   terminal.
//! - A termination signal ([`crate::interrupt`]) stops every rate with a
//!   checkpoint (rates not yet started checkpoint their step 0); the same command
//!   with `--resume` continues them all bit for bit.

use super::md::{execute, progress_bar, InitVelocity, RunArgs, RunConfig};
use crate::io::atomic::write_atomic;
use crate::observe::Summary;
use anyhow::{bail, Context};
use indicatif::MultiProgress;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Arguments of `jamflow flowcurve`.
#[derive(Debug, Clone, clap::Args)]
#[command(group(clap::ArgGroup::new("rate_list").required(true).args(["rates", "rate_range"])))]
pub struct FlowcurveArgs {
    /// LAMMPS data file with the starting configuration (the same for every rate).
    pub config: PathBuf,
    /// Shear rates, comma separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub rates: Option<Vec<f64>>,
    /// LO:HI:K — K rates log-spaced from LO to HI (LO, HI > 0; 1 ≤ K ≤ 1000).
    #[arg(long, allow_hyphen_values = true)]
    pub rate_range: Option<String>,
    #[command(flatten)]
    pub run: RunArgs,
    /// Worker threads (default: rayon's, i.e. the number of cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output directory.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// Columns of `flowcurve.csv`.
pub const FLOWCURVE_HEADER: &str =
    "rate,eta,eta_err,shear_stress,shear_stress_err,dissipation,dissipation_err,\
z,z_err,delta_y2,delta_y2_err,delta_pow,delta_pow_err,ledger_relative_residual,steady_samples";

/// Most shear rates of one flow curve (`--rates` or `--rate-range`). Each rate
/// is a whole MD run with its own directory, and each planned rate holds its
/// run settings, directory name and progress bar in memory before any runs
/// (several kB per rate, measured with `/usr/bin/time`: 10⁵ rates peaked at
/// 0.73 GB resident before the first run ended, 10⁶ at 4.4 GB); a flow curve has a few
/// dozen rates (the `full` preset's has 6, ten per decade over six decades
/// would be 61), so 1000 is far beyond any real one while keeping the plan
/// a few megabytes.
pub const MAX_RATES: usize = 1000;

/// Refuses more than [`MAX_RATES`] rates given as `flag`.
fn check_rate_count(flag: &str, k: usize) -> anyhow::Result<()> {
    if k > MAX_RATES {
        bail!(
            "{flag} gives {k} shear rates, more than {MAX_RATES}: each rate is a whole MD run \
             with its own directory, and every planned rate costs memory before any runs \
             (several kB each); no flow curve needs that many (split the range into several \
             runs if it really does)"
        );
    }
    Ok(())
}

/// Parses `LO:HI:K` into K log-spaced rates (`K ≤` [`MAX_RATES`], checked
/// before the list is built).
pub fn parse_rate_range(s: &str) -> anyhow::Result<Vec<f64>> {
    let parts: Vec<&str> = s.split(':').collect();
    if parts.len() != 3 {
        bail!("--rate-range must be LO:HI:K, got {s:?}");
    }
    let lo: f64 = parts[0].parse().with_context(|| format!("LO in {s:?}"))?;
    let hi: f64 = parts[1].parse().with_context(|| format!("HI in {s:?}"))?;
    let k: usize = parts[2].parse().with_context(|| format!("K in {s:?}"))?;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > 0.0) || k == 0 {
        bail!("--rate-range needs finite LO, HI > 0 and K ≥ 1, got {s:?}");
    }
    check_rate_count("--rate-range", k)?;
    if k == 1 {
        return Ok(vec![lo]);
    }
    let (a, b) = (lo.ln(), hi.ln());
    Ok((0..k)
        .map(|i| match i {
            0 => lo,
            _ if i == k - 1 => hi,
            _ => (a + (b - a) * i as f64 / (k - 1) as f64).exp(),
        })
        .collect())
}

/// Directory name for a rate: `rate_<γ̇ in shortest exponent form>`.
pub fn rate_dir_name(rate: f64) -> String {
    format!("rate_{rate:e}")
}

fn row(out: &mut String, rate: f64, s: &Summary) {
    let _ = writeln!(
        out,
        "{rate:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{}",
        s.eta,
        s.eta_err,
        s.shear_stress,
        s.shear_stress_err,
        s.dissipation,
        s.dissipation_err,
        s.z,
        s.z_err,
        s.delta_y2.mean,
        s.delta_y2.err,
        s.delta_pow.mean,
        s.delta_pow.err,
        s.ledger.relative_residual,
        s.steady_samples
    );
}

/// Runs `jamflow flowcurve`.
pub fn run(a: &FlowcurveArgs) -> anyhow::Result<()> {
    let rates = match (&a.rates, &a.rate_range) {
        (Some(r), None) => {
            check_rate_count("--rates", r.len())?;
            r.clone()
        }
        (None, Some(s)) => parse_rate_range(s)?,
        _ => bail!("give exactly one of --rates and --rate-range"),
    };
    if rates.is_empty() {
        bail!("no shear rate given");
    }
    let mut names = std::collections::HashSet::new();
    let configs: Vec<RunConfig> = rates
        .iter()
        .map(|&rate| {
            if !names.insert(rate_dir_name(rate)) {
                bail!("shear rate {rate:e} given twice");
            }
            let cfg = a
                .run
                .config(&a.config, rate, InitVelocity::Streaming)
                .with_context(|| format!("rate {rate:e}"))?;
            Ok(cfg)
        })
        .collect::<anyhow::Result<_>>()?;
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = a.threads {
        super::check_threads("--threads", t)?;
        builder = builder.num_threads(t);
    }
    let pool = builder.build().context("building the thread pool")?;
    let created = !a.output.exists();
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("creating {}", a.output.display()))?;
    let r = run_rates(a, &configs, &pool);
    if r.is_err() && created {
        // Every rate refused at its start (e.g. a box too small for the LF
        // gap): leave no empty directory behind (`remove_dir` removes only an
        // empty one).
        let _ = std::fs::remove_dir(&a.output);
    }
    r
}

/// The rates of `configs` on `pool` into `a.output` (which exists), then the
/// combined table.
fn run_rates(
    a: &FlowcurveArgs,
    configs: &[RunConfig],
    pool: &rayon::ThreadPool,
) -> anyhow::Result<()> {
    let multi = MultiProgress::new();
    let bars: Vec<_> = configs
        .iter()
        .map(|c| {
            multi.add(progress_bar(
                c.total_steps(),
                &format!("{:e}", c.params.rate),
            ))
        })
        .collect();
    let results: Vec<anyhow::Result<Summary>> = pool.install(|| {
        configs
            .par_iter()
            .zip(bars.par_iter())
            .map(|(cfg, bar)| {
                let dir = a.output.join(rate_dir_name(cfg.params.rate));
                let r = execute(cfg, a.run.resume, &dir, Some(bar));
                bar.finish();
                r.with_context(|| format!("rate {:e}", cfg.params.rate))
            })
            .collect()
    });
    let mut csv = String::from(FLOWCURVE_HEADER);
    csv.push('\n');
    let mut failures = Vec::new();
    let mut interrupted = None;
    for (cfg, r) in configs.iter().zip(results) {
        match r {
            Ok(s) => {
                for w in super::md::warnings(&s) {
                    eprintln!(
                        "jamflow flowcurve: rate {:e}: warning: {w}",
                        cfg.params.rate
                    );
                }
                row(&mut csv, cfg.params.rate, &s)
            }
            Err(e) if crate::interrupt::is_interrupted(&e) => {
                failures.push(format!("{e:#}"));
                interrupted.get_or_insert(e);
            }
            Err(e) => failures.push(format!("{e:#}")),
        }
    }
    // The combined table only when every rate finished: a partial one would
    // look complete (the finished rates' directories hold their results).
    if failures.is_empty() {
        write_atomic(&a.output.join("flowcurve.csv"), csv.as_bytes())?;
    }
    if let Some(e) = interrupted {
        // Every rate not finished has a checkpoint (a run not yet started
        // checkpoints its step 0), so --resume continues all of them.
        return Err(e.context(format!(
            "{} of {} rates stopped early",
            failures.len(),
            configs.len()
        )));
    }
    if !failures.is_empty() {
        bail!(
            "{} of {} rates failed:\n{}",
            failures.len(),
            configs.len(),
            failures.join("\n")
        );
    }
    super::print_stdout(&a.output.join("flowcurve.csv").display().to_string())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::data::write_data;
    use crate::minimize::Fire;
    use crate::system::System;

    #[test]
    fn rate_range_is_log_spaced_and_inclusive() {
        let r = parse_rate_range("1e-4:1e-2:3").unwrap();
        assert_eq!(r.len(), 3);
        assert_eq!((r[0], r[2]), (1e-4, 1e-2));
        assert!((r[1] - 1e-3).abs() < 1e-15);
        assert_eq!(parse_rate_range("0.1:1:1").unwrap(), vec![0.1]);
        for bad in ["1:2", "0:1:3", "1:2:0", "a:1:2", "-1:1:2"] {
            assert!(parse_rate_range(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn rate_counts_are_bounded_before_the_list_is_built() {
        assert_eq!(parse_rate_range("1e-3:1e-2:1000").unwrap().len(), MAX_RATES);
        // K = usize::MAX would need 2⁶⁴ · 8 bytes: refused from K alone.
        for k in [MAX_RATES + 1, 100_000_000, usize::MAX] {
            let e = parse_rate_range(&format!("1e-3:1e-2:{k}"))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("--rate-range")
                    && e.contains(&format!("{k} shear rates, more than 1000")),
                "{e}"
            );
        }
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let tmp = tempfile::tempdir().unwrap();
        let mut sys = System::bidisperse(64, 0.8, 5).unwrap();
        crate::quench::quench(&mut sys, &Fire::default()).unwrap();
        let data = tmp.path().join("start.data");
        write_data(&data, &sys, "t").unwrap();
        let args = |threads: usize, out: &str| FlowcurveArgs {
            config: data.clone(),
            rates: Some(vec![2e-2, 1e-2, 5e-3]),
            rate_range: None,
            run: RunArgs {
                zeta: 1.0,
                nu: Some(1.0),
                lf: crate::cli::md::LfArgs::default(),
                dt: 0.05,
                strain: 0.3,
                transient: 0.1,
                checkpoint_every: 0,
                resume: false,
                sample_every: 10,
                skin: 0.3,
                dump_every: 0,
            },
            threads: Some(threads),
            output: tmp.path().join(out),
        };
        run(&args(1, "one")).unwrap();
        run(&args(3, "three")).unwrap();
        let a = std::fs::read_to_string(tmp.path().join("one/flowcurve.csv")).unwrap();
        let b = std::fs::read_to_string(tmp.path().join("three/flowcurve.csv")).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.lines().count(), 4);
        assert!(
            a.lines().nth(1).unwrap().starts_with("0.02,"),
            "rows in the given order"
        );
        assert!(tmp
            .path()
            .join("three")
            .join(rate_dir_name(5e-3))
            .join("summary.json")
            .exists());
    }
}
