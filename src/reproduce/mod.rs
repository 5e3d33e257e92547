//! `jamflow reproduce`: the paper's study as a list of independent jobs.
//!
//! Contract:
//! - A [`Preset`] fixes sizes, packing fractions, rates and run lengths
//!   ([`Plan`]); only the LF gap can be changed ([`Plan::with_lf_gap`]). Every
//!   job is one `jamflow md` or `jamflow qs` run, described by its exact
//!   command-line arguments ([`Job::args`], paths passed as they are, so a
//!   study directory of any name works, non-UTF-8 included), so any point of
//!   any figure can be rerun by hand. Starting configurations are `jamflow init --minimizer fire`
//!   states (byte for byte), one per φ, seeded by `--seed`; the shoulder jobs' replicas
//!   ([`Plan::shoulder_jobs`]) start from independent ones ([`replica_seed`]).
//! - Layout of the output directory: `study.json` (preset, seed and LF gap; a
//!   rerun with others is refused), `configs/phi_<φ>.data` (replica `k`:
//!   `configs/phi_<φ>_r<k>.data`), `jobs/<name>/` (replica `k`: `<name>_r<k>`; the job's own
//!   outputs, `summary.json` last), then the figures, `table.md`, `table.csv`
//!   and `report.md` ([`report`]).
//! - A job whose `summary.json` exists is finished and skipped when the study is
//!   rerun; an interrupted job resumes from its checkpoint. Jobs are independent
//!   and deterministic, so the results do not depend on `--jobs` (bitwise); the
//!   workers start them longest first ([`longest_first`]). A failing job stops
//!   the study (no new jobs start) with an error naming it. A termination signal
//!   ([`crate::interrupt`]) stops every running job at its next step with a
//!   checkpoint; rerunning the same command continues the study.
//! - [`report_only`] (`--report-only`) runs no job and reports the finished ones:
//!   a complete study's report exactly as the study wrote it, an incomplete one
//!   with the unfinished jobs left out and listed ([`report::Report::unfinished`]).
//! - Nothing is tuned to the paper: the same analysis runs on whatever the jobs
//!   produce, and the report prints the paper's numbers beside jamflow's.

pub mod report;
pub mod shoulder;

mod job;
mod plan;
mod study;

pub use job::{config_path, job_dir, replica_seed, Job, Kind, Model};
pub use plan::{Plan, Preset, Regime, LF_GAP};
pub use study::{longest_first, make_config, report_only, run_job, run_study};
