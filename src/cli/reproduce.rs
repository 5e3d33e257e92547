//! `jamflow reproduce [--preset tiny|quick|full] [-o DIR] [--jobs J] [--seed S]
//! [--lf-gap H] [--report-only]`: the paper's figures and table
//! ([`crate::reproduce`]). Reruns skip finished jobs; `--report-only` runs none
//! and reports the finished ones.

use crate::reproduce::{run_study, Plan, Preset};
use std::path::PathBuf;

/// Arguments of `jamflow reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// Study size: quick (default, ≲ 15 min on 2 cores), full (paper scale, ≈ 22
    /// CPU-hours), tiny (seconds).
    #[arg(long, value_enum, default_value_t = Preset::Quick)]
    pub preset: Preset,
    /// Output directory.
    #[arg(short, long, default_value = "reproduce-out")]
    pub output: PathBuf,
    /// Worker threads (results do not depend on it).
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    pub jobs: usize,
    /// Seed of the starting configurations.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Surface gap below which the LF model damps a pair, in MD and in η_QS,LF
    /// (0: contacts only). The default 0.1 is fixed a priori, not fitted.
    #[arg(long, default_value_t = crate::reproduce::LF_GAP)]
    pub lf_gap: f64,
    /// Run no job: write the figures, table and report.md from the jobs of the
    /// study in -o that have finished so far (the others are left out and listed).
    #[arg(long)]
    pub report_only: bool,
}

/// `h` hours as "≈ 1.2 h", "≈ 34 min" or "< 1 min".
fn cpu_time(h: f64) -> String {
    if h >= 1.0 {
        format!("≈ {h:.1} h")
    } else if h * 60.0 >= 1.0 {
        format!("≈ {:.0} min", h * 60.0)
    } else {
        "< 1 min".into()
    }
}

/// Runs `jamflow reproduce`.
pub fn run(a: &ReproduceArgs) -> anyhow::Result<()> {
    let plan = Plan::new(a.preset).with_lf_gap(a.lf_gap)?;
    if a.report_only {
        let rep = crate::reproduce::report_only(&plan, &a.output, a.seed)?;
        super::print_stdout(&crate::reproduce::report::table_markdown(&rep))?;
        eprintln!(
            "jamflow reproduce: report of {} finished job(s) of {} in {}{}",
            plan.jobs().len() - rep.unfinished.len(),
            plan.jobs().len(),
            a.output.join("report.md").display(),
            if rep.unfinished.is_empty() {
                String::new()
            } else {
                format!(" (partial: {} unfinished)", rep.unfinished.len())
            }
        );
        return Ok(());
    }
    eprintln!(
        "jamflow reproduce: preset {}, LF gap {}, {} jobs, N = {}, {} of CPU estimated \
         on one 2.6 GHz core, into {} with {} worker(s) (finished jobs are skipped, \
         interrupted ones resume)",
        a.preset.name(),
        plan.lf_gap,
        plan.jobs().len(),
        plan.n,
        cpu_time(plan.estimated_cpu_hours()),
        a.output.display(),
        a.jobs
    );
    let rep = run_study(&plan, &a.output, a.jobs, a.seed)?;
    super::print_stdout(&crate::reproduce::report::table_markdown(&rep))?;
    eprintln!(
        "jamflow reproduce: report in {}",
        a.output.join("report.md").display()
    );
    Ok(())
}
