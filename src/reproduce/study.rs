//! Running a study: the starting configurations ([`make_config`]), the jobs on
//! a pool of workers, longest first ([`run_study`], [`longest_first`]), the
//! `study.json` that ties a directory to its preset, seed and LF gap, and the
//! report of the finished jobs ([`report_only`]).
//!
//! Contract: as the module doc of [`crate::reproduce`] (skipping, resuming,
//! failing jobs, interruption, bitwise independence of `--jobs`).

use super::job::{config_path, job_dir, replica_seed, Job};
use super::plan::{Plan, LF_GAP};
use super::report;
use crate::cli::md::MdArgs;
use crate::cli::qs::QsArgs;
use crate::io::data::write_data;
use crate::minimize::Fire;
use crate::quench::quench;
use crate::system::System;
use anyhow::{bail, Context};
use clap::Parser;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

#[derive(Parser)]
#[command(no_binary_name = true)]
enum JobCli {
    Md(MdArgs),
    Qs(QsArgs),
}

/// Runs one job (skips a finished one; resumes an interrupted one).
pub fn run_job(
    job: &Job,
    plan: &Plan,
    dir: &Path,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<()> {
    let jd = job_dir(dir, job);
    if jd.join("summary.json").exists() {
        return Ok(());
    }
    let mut args = job.args(plan, dir);
    if jd.join("checkpoint.bin").exists() {
        args.push("--resume".into());
    }
    match JobCli::try_parse_from(&args)
        .with_context(|| format!("job {} has invalid arguments {args:?}", job.name))?
    {
        JobCli::Md(a) => {
            let cfg = crate::cli::md::RunConfig::from_args(&a)?;
            crate::cli::md::execute(&cfg, a.run.resume, &a.output, bar)?;
        }
        JobCli::Qs(a) => crate::cli::qs::execute(&a, bar)?,
    }
    if !jd.join("summary.json").exists() {
        bail!(
            "job {} finished without writing {}",
            job.name,
            jd.join("summary.json").display()
        );
    }
    Ok(())
}

/// Creates the starting configuration `(phi, replica)` of a study of seed
/// `seed` unless it exists.
pub fn make_config(
    dir: &Path,
    plan: &Plan,
    (phi, replica): (f64, u32),
    seed: u64,
) -> anyhow::Result<()> {
    let path = config_path(dir, phi, replica);
    if path.exists() {
        return Ok(());
    }
    let seed = replica_seed(seed, replica);
    let mut sys = System::bidisperse(plan.n, phi, seed)?;
    let out = quench(&mut sys, &Fire::default())
        .with_context(|| format!("quenching the φ = {phi} configuration"))?;
    let title = format!(
        "LAMMPS data file (jamflow {} reproduce: init --n {} --phi {phi} --seed {seed} --minimizer fire; quench {:?})",
        env!("CARGO_PKG_VERSION"),
        plan.n,
        out.stop
    );
    write_data(&path, &sys, &title)?;
    Ok(())
}

/// Indices of `jobs` by decreasing [`Job::cost`] (ties in plan order): the order
/// in which the workers start them.
pub fn longest_first(jobs: &[Job], plan: &Plan) -> Vec<usize> {
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(jobs[k].cost(plan)));
    order
}

/// What a study directory was made for (`study.json`).
#[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct StudyKey {
    preset: String,
    seed: u64,
    /// [`Plan::lf_gap`]; a `study.json` written before `--lf-gap` existed has
    /// none and was run with [`LF_GAP`].
    #[serde(default = "default_lf_gap")]
    lf_gap: f64,
}

fn default_lf_gap() -> f64 {
    LF_GAP
}

impl std::fmt::Display for StudyKey {
    /// The `reproduce` flags that continue the study.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "--preset {} --seed {} --lf-gap {}",
            self.preset, self.seed, self.lf_gap
        )
    }
}

/// Records the plan's preset and LF gap and `seed` in `dir/study.json`, or
/// checks that an existing study there was made with the same ones (finished
/// jobs are reused, so another seed, preset or gap would silently mix two
/// studies). A directory with configurations but no `study.json` is refused too.
fn claim_study_dir(dir: &Path, plan: &Plan, seed: u64) -> anyhow::Result<()> {
    let key = StudyKey {
        preset: plan.preset.name().to_string(),
        seed,
        lf_gap: plan.lf_gap,
    };
    if dir.exists() && !dir.is_dir() {
        bail!(
            "{} exists and is not a directory: give -o a directory",
            dir.display()
        );
    }
    let path = dir.join("study.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let old: StudyKey = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a study description", path.display()))?;
            if old != key {
                bail!(
                    "{} holds a study with {old}, not {key}: rerun with those to continue it, \
                     or write to another directory",
                    dir.display(),
                );
            }
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if dir.join("configs").exists() || dir.join("jobs").exists() {
                bail!(
                    "{} holds study outputs without a study.json (an older jamflow or another \
                     program made them): write to another directory",
                    dir.display()
                );
            }
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            let mut json = serde_json::to_string_pretty(&key)?;
            json.push('\n');
            crate::io::atomic::write_atomic(&path, json.as_bytes())?;
            Ok(())
        }
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// Writes the report of the study in `dir` from the jobs finished so far,
/// running none (`reproduce --report-only`): the figures and fits leave the
/// unfinished jobs out, their rows show "—", and `report.md` lists them. The
/// directory must hold a study of this plan and seed (`study.json`).
pub fn report_only(plan: &Plan, dir: &Path, seed: u64) -> anyhow::Result<report::Report> {
    if !dir.join("study.json").exists() {
        bail!(
            "{} holds no study (no study.json): run `jamflow reproduce` into it first",
            dir.display()
        );
    }
    claim_study_dir(dir, plan, seed)?;
    let rep = report::build(plan, dir)?;
    report::write(&rep, plan, dir, 0.0)?;
    Ok(rep)
}

/// Runs the whole study into `dir` with `jobs` worker threads, then the report.
pub fn run_study(
    plan: &Plan,
    dir: &Path,
    jobs: usize,
    seed: u64,
) -> anyhow::Result<report::Report> {
    crate::cli::check_threads("--jobs", jobs)?;
    claim_study_dir(dir, plan, seed)?;
    std::fs::create_dir_all(dir.join("configs"))
        .with_context(|| format!("creating {}", dir.display()))?;
    std::fs::create_dir_all(dir.join("jobs"))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build()?;
    let multi = MultiProgress::with_draw_target(crate::cli::progress::draw_target());
    let all = plan.jobs();
    let total: u64 = all.iter().map(|j| j.cost(plan)).sum();
    let study = multi.add(ProgressBar::new(total));
    if let Ok(s) = ProgressStyle::with_template(
        "study {prefix} [{elapsed_precise}] {wide_bar} {percent}% (eta {eta})",
    ) {
        study.set_style(s);
    }
    study.set_prefix(format!("{} jobs", all.len()));
    let t0 = std::time::Instant::now();
    pool.install(|| -> anyhow::Result<()> {
        plan.configs()
            .par_iter()
            .try_for_each(|&c| make_config(dir, plan, c, seed))?;
        Ok(())
    })?;
    // Longest jobs first, each worker pulling the next one from a single queue,
    // so that the study's wall time is not set by a long job started last.
    let order = longest_first(&all, plan);
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let results = pool.broadcast(|_| -> anyhow::Result<()> {
        while !failed.load(Ordering::Relaxed) {
            let Some(&k) = order.get(next.fetch_add(1, Ordering::Relaxed)) else {
                break;
            };
            let job = &all[k];
            let bar = multi.add(ProgressBar::no_length());
            if let Ok(s) = ProgressStyle::with_template(
                "{prefix:>44} [{elapsed_precise}] {wide_bar} {pos}/{len} (eta {eta})",
            ) {
                bar.set_style(s);
            }
            bar.set_prefix(job.name.clone());
            let r = run_job(job, plan, dir, Some(&bar));
            bar.finish_and_clear();
            multi.remove(&bar);
            study.inc(job.cost(plan));
            if let Err(e) = r {
                failed.store(true, Ordering::Relaxed);
                return Err(e.context(format!("job {}", job.name)));
            }
        }
        Ok(())
    });
    results
        .into_iter()
        .collect::<anyhow::Result<Vec<()>>>()
        .map_err(|e| {
            crate::interrupt::with_hint(
                e,
                "rerun the same reproduce command to continue: finished jobs are \
                 skipped, interrupted ones resume from their checkpoints; add \
                 --report-only to see the figures of the finished jobs now",
            )
        })?;
    study.finish_and_clear();
    let seconds = t0.elapsed().as_secs_f64();
    let rep = report::build(plan, dir)?;
    report::write(&rep, plan, dir, seconds)?;
    Ok(rep)
}

#[cfg(test)]
mod tests {
    use super::super::job::{Kind, Model};
    use super::super::plan::Preset;
    use super::*;

    #[test]
    fn jobs_start_longest_first() {
        let plan = Plan::new(Preset::Quick);
        let jobs = plan.jobs();
        let order = longest_first(&jobs, &plan);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..jobs.len()).collect::<Vec<_>>());
        let costs: Vec<u64> = order.iter().map(|&k| jobs[k].cost(&plan)).collect();
        assert!(costs.windows(2).all(|w| w[0] >= w[1]), "{costs:?}");
        // The longest jobs of the quick preset: the QS runs at φ ≥ 0.82 (12000
        // steps, φ = 0.836 and its replicas first, in plan order), then the MD
        // shoulder jobs at γ̇ = 3·10⁻⁶ (4 replicas), then the QS run at φ = 0.81.
        let names: Vec<&str> = order[..11].iter().map(|&k| jobs[k].name.as_str()).collect();
        assert_eq!(
            names,
            [
                "qs_phi0.8360",
                "qs_phi0.8360_r1",
                "qs_phi0.8360_r2",
                "qs_phi0.8360_r3",
                "qs_phi0.8300",
                "qs_phi0.8200",
                "md_nu1_phi0.8360_zeta0.1_rate3e-6",
                "md_nu1_phi0.8360_zeta0.1_rate3e-6_r1",
                "md_nu1_phi0.8360_zeta0.1_rate3e-6_r2",
                "md_nu1_phi0.8360_zeta0.1_rate3e-6_r3",
                "qs_phi0.8100"
            ]
        );
        let minutes = plan.estimated_cpu_hours() * 60.0;
        eprintln!("quick preset: {minutes:.2} CPU-minutes");
        assert!((14.6..15.5).contains(&minutes), "{minutes}");
        // An LF job's cost follows the pairs its gap damps; the others' do not.
        let cost = |gap: f64, model: Model| {
            let p = Plan::new(Preset::Quick).with_lf_gap(gap).unwrap();
            let job = p
                .jobs()
                .into_iter()
                .find(|j| matches!(j.kind, Kind::Md { model: m, .. } if m == model));
            job.unwrap().cost(&p)
        };
        assert!(cost(0.0, Model::Lf) < cost(0.1, Model::Lf));
        assert!(cost(0.1, Model::Lf) < cost(0.3, Model::Lf));
        assert_eq!(cost(0.0, Model::Drag(1.0)), cost(0.3, Model::Drag(1.0)));
    }

    #[test]
    fn the_full_preset_is_an_overnight_run_led_by_its_plateau_checks() {
        let plan = Plan::new(Preset::Full);
        let jobs = plan.jobs();
        let order = longest_first(&jobs, &plan);
        let hours = |k: usize| jobs[k].cost(&plan) as f64 / 3.6e9;
        let total = plan.estimated_cpu_hours();
        eprintln!(
            "full preset: {total:.1} CPU-h, longest {} {:.2} h, next {} {:.2} h",
            jobs[order[0]].name,
            hours(order[0]),
            jobs[order[1]].name,
            hours(order[1])
        );
        // The figures the README and `--help` quote.
        assert!((20.0..25.0).contains(&total), "{total}");
        assert_eq!(jobs[order[0]].name, "md_lf_phi0.8350_zeta0.1_rate3e-7");
        assert!((1.8..2.2).contains(&hours(order[0])), "{}", hours(order[0]));
        assert_eq!(jobs[order[1]].name, "md_nu1_phi0.8350_zeta0.1_rate3e-7");
    }

    #[test]
    fn plans_have_unique_jobs_and_valid_arguments() {
        for preset in [Preset::Tiny, Preset::Quick, Preset::Full] {
            let plan = Plan::new(preset);
            let jobs = plan.jobs();
            let mut names: Vec<_> = jobs.iter().map(|j| j.name.clone()).collect();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), jobs.len());
            for j in &jobs {
                let args = j.args(&plan, Path::new("/tmp/x"));
                assert!(JobCli::try_parse_from(&args).is_ok(), "{args:?}");
            }
            // Every MD job's box holds its pair list at the default gap.
            plan.check_md_boxes().unwrap();
            assert_eq!(plan.clone().with_lf_gap(LF_GAP).unwrap(), plan);
            // The QS transient is a third (tiny, quick) or a fifth (full) of the run.
            let t = crate::qs::observe::transient_steps(plan.qs_transient, plan.qs_gamma0).unwrap();
            let want = match preset {
                Preset::Tiny | Preset::Quick => plan.qs_steps / 3,
                Preset::Full => plan.qs_steps / 5,
            };
            assert_eq!(t, want, "{preset:?}");
        }
    }
}
