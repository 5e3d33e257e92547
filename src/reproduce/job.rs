//! One job of the study: what it runs ([`Kind`], [`Model`]), its exact
//! `jamflow md`/`jamflow qs` command line ([`Job::args`]), its estimated cost
//! ([`Job::cost`]) and where its inputs and outputs live ([`config_path`],
//! [`job_dir`], [`replica_seed`]).
//!
//! Contract: a job is fully described by its arguments, so any point of any
//! figure can be rerun by hand ([`Job::command_line`] lists them for
//! `report.md`); the paths depend only on the study directory, φ, the replica
//! and the job's name, and reach the job as they are (`OsString`: a study
//! directory whose name is not UTF-8 works like any other).

use super::plan::Plan;
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// Dissipation model of an MD job.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Model {
    /// Drag `−ζ c |c|^(ν−1)`.
    Drag(f64),
    /// Lubrication-like pair damping of the pairs with surface gap below
    /// [`LF_GAP`](super::LF_GAP).
    Lf,
}

impl Model {
    /// Short label (`nu1`, `nu0.667`, `lf`).
    pub fn tag(&self) -> String {
        match self {
            Model::Drag(nu) => format!("nu{}", short(*nu)),
            Model::Lf => "lf".into(),
        }
    }

    /// Legend label.
    pub fn label(&self) -> String {
        match self {
            Model::Drag(nu) if (*nu - 1.0).abs() < 1e-12 => "ν = 1".into(),
            Model::Drag(nu) if (*nu - 2.0 / 3.0).abs() < 1e-12 => "ν = 2/3".into(),
            Model::Drag(nu) if (*nu - 4.0 / 3.0).abs() < 1e-12 => "ν = 4/3".into(),
            Model::Drag(nu) => format!("ν = {}", short(*nu)),
            Model::Lf => "LF".into(),
        }
    }

    /// Exponent ν (1 for LF, whose stress is linear in γ̇).
    pub fn nu(&self) -> f64 {
        match self {
            Model::Drag(nu) => *nu,
            Model::Lf => 1.0,
        }
    }
}

/// `x` with at most 4 decimals, trailing zeros dropped (job names, labels).
pub(super) fn short(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// What a job runs.
#[derive(Clone, Debug, PartialEq)]
pub enum Kind {
    /// Sheared MD.
    Md {
        phi: f64,
        model: Model,
        zeta: f64,
        rate: f64,
    },
    /// Quasistatic shear.
    Qs { phi: f64 },
}

impl Kind {
    /// The packing fraction of the job's configuration.
    pub fn phi(&self) -> f64 {
        match self {
            Kind::Md { phi, .. } | Kind::Qs { phi } => *phi,
        }
    }
}

/// One run of the study.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// Directory name under `jobs/`.
    pub name: String,
    /// What it runs.
    pub kind: Kind,
    /// Its starting configuration: 0 is the study's configuration at the job's φ,
    /// `k ≥ 1` an independent one ([`replica_seed`]), for the replicas of the
    /// shoulder jobs ([`Plan::shoulder_jobs`]).
    pub replica: u32,
}

/// Path of the starting configuration at `phi` (`replica` 0: the study's; `k ≥ 1`:
/// the independent one of [`replica_seed`]).
pub fn config_path(dir: &Path, phi: f64, replica: u32) -> PathBuf {
    let name = match replica {
        0 => format!("phi_{phi:.4}.data"),
        k => format!("phi_{phi:.4}_r{k}.data"),
    };
    dir.join("configs").join(name)
}

/// The `jamflow init --minimizer fire` seed of replica `k` in a study of seed `seed`: `seed`
/// itself for `k = 0`, else `seed + k·0x9E3779B97F4A7C15` (mod 2⁶⁴; the odd
/// constant ⌊2⁶⁴/golden ratio⌋ keeps the replicas' seeds distinct from each
/// other and from the small seeds of other studies). The seed only seeds the
/// generator (`ChaCha8Rng`), so any two seeds give independent configurations.
pub fn replica_seed(seed: u64, k: u32) -> u64 {
    seed.wrapping_add(u64::from(k).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Path of a job's directory.
pub fn job_dir(dir: &Path, job: &Job) -> PathBuf {
    dir.join("jobs").join(&job.name)
}

impl Job {
    /// The job's `jamflow` command line (without the program name). Paths are
    /// passed as they are (`OsString`), so a study directory of any name works,
    /// non-UTF-8 included.
    pub fn args(&self, plan: &Plan, dir: &Path) -> Vec<OsString> {
        let config = config_path(dir, self.kind.phi(), self.replica).into_os_string();
        let mut output = OsString::from("--output=");
        output.push(job_dir(dir, self));
        let mut a: Vec<OsString> = match &self.kind {
            Kind::Md {
                model, zeta, rate, ..
            } => {
                let reg = plan.regime(*model);
                let steps = (reg.strain / (rate * plan.dt)).ceil() as u64;
                let mut a = vec![
                    "md".to_string(),
                    format!("--rate={rate:e}"),
                    format!("--zeta={zeta:e}"),
                    format!("--dt={}", plan.dt),
                    format!("--strain={}", reg.strain),
                    format!("--transient={}", reg.transient),
                    format!("--checkpoint-every={}", (steps / 20).max(1000)),
                    format!("--sample-every={}", (steps / 20_000).max(10)),
                ];
                match model {
                    Model::Drag(nu) => a.push(format!("--nu={nu:?}")),
                    Model::Lf => a.extend(["--lf".into(), format!("--lf-gap={}", plan.lf_gap)]),
                }
                a.into_iter().map(OsString::from).collect()
            }
            Kind::Qs { .. } => [
                "qs".to_string(),
                format!("--steps={}", plan.qs_steps),
                format!("--gamma0={:e}", plan.qs_gamma0),
                format!("--zeta={:e}", plan.zeta),
                format!("--transient={}", plan.qs_transient),
                format!("--checkpoint-every={}", (plan.qs_steps / 10).max(100)),
                format!("--lf-gap={}", plan.lf_gap),
            ]
            .into_iter()
            .map(OsString::from)
            .collect(),
        };
        a.insert(1, config);
        a.push(output);
        a
    }

    /// [`Job::args`] as one line for a reader (`report.md`): the arguments
    /// joined by spaces, a path that is not UTF-8 shown with U+FFFD in place of
    /// its invalid bytes.
    pub fn command_line(&self, plan: &Plan, dir: &Path) -> String {
        let args: Vec<String> = self
            .args(plan, dir)
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        args.join(" ")
    }

    /// Estimated CPU time in microseconds on one core of the reference machine
    /// (for the order of the jobs, the study's ETA and [`Plan::estimated_cpu_hours`]).
    /// From costs measured at N = 1024 with [`Preset::Full`](super::Preset::Full)'s configurations
    /// (machine C, 2026-12-16, 2.6 GHz; the first 10⁶ MD steps at γ̇ = 10⁻⁶ and
    /// the first 1000 QS steps of a job): an MD step with drag of any ν ≈ 13 ns
    /// per particle (12–15 ns at φ = 0.78 and 0.835); LF across gaps below
    /// [`LF_GAP`](super::LF_GAP) ≈ 21 ns (2026-12-22, N = 1024, φ = 0.83, γ̇ = 10⁻⁴: 21.5 ns
    /// against 12.7 for ν = 1 drag in the same run; in its final state 4.7
    /// damped pairs per disk, 3.0 of them in contact), and LF across a gap `H`
    /// `21 + 10 min(H, 0.5)` ns, contact LF (`H = 0`) 12 ns (the same state,
    /// 2·10⁵ steps, CPU time: 11.8, 21.8, 25.4 and 26.1 ns at H = 0, 0.1, 0.3
    /// and 0.6);
    /// a QS step ≈ 2 MD steps per force evaluation, and CG needs
    /// `100·exp((φ − 0.78)/0.0215)` evaluations per step (97 at φ = 0.78, 1277
    /// at 0.835: 0.0028 and 0.028 s per step), φ capped at 0.84; the QS
    /// transient is run (and costed) like every other step. At N = 256 the
    /// costs per particle are lower: the quick preset with 4000 QS steps,
    /// estimated at 4 CPU-minutes, took 2.5; with 12000 QS steps it is estimated
    /// at 7.3 (QS 5.0, MD 2.3), its longest jobs the QS runs at φ = 0.836, 0.83
    /// and 0.82.
    pub fn cost(&self, plan: &Plan) -> u64 {
        let particle_ns = |ns: f64| ns * plan.n as f64 * 1e-3;
        let us = match &self.kind {
            Kind::Md { rate, model, .. } => {
                let steps = plan.regime(*model).strain / (rate * plan.dt);
                let ns = match model {
                    Model::Drag(_) => 13.0,
                    Model::Lf if plan.lf_gap == 0.0 => 12.0,
                    Model::Lf => 21.0 + 10.0 * plan.lf_gap.min(0.5),
                };
                steps * particle_ns(ns)
            }
            Kind::Qs { phi } => {
                let evals = 100.0 * ((phi.min(0.84) - 0.78) / 0.0215).exp();
                plan.qs_steps as f64 * evals * particle_ns(2.0 * 13.0)
            }
        };
        us as u64
    }
}

#[cfg(test)]
mod tests {
    use super::super::plan::Preset;
    use super::*;

    #[cfg(unix)]
    #[test]
    fn a_study_directory_that_is_not_utf8_reaches_the_job_arguments_intact() {
        use std::os::unix::ffi::OsStrExt;
        let dir = Path::new(std::ffi::OsStr::from_bytes(b"/tmp/rdir\xff"));
        let plan = Plan::new(Preset::Tiny);
        for j in plan.jobs() {
            let args = j.args(&plan, dir);
            assert_eq!(
                Path::new(&args[1]),
                config_path(dir, j.kind.phi(), j.replica)
            );
            let mut out = OsString::from("--output=");
            out.push(job_dir(dir, &j));
            assert_eq!(args.last(), Some(&out), "{}", j.name);
            // The report's listing shows it lossily.
            assert!(j
                .command_line(&plan, dir)
                .contains("/tmp/rdir\u{FFFD}/configs/"));
        }
    }

    #[test]
    fn every_shoulder_job_runs_each_replica_from_its_own_configuration() {
        for preset in [Preset::Tiny, Preset::Quick, Preset::Full] {
            let plan = Plan::new(preset);
            let jobs = plan.jobs();
            let dir = Path::new("/tmp/x");
            for (kind, count) in plan.shoulder_jobs() {
                let mut configs = Vec::new();
                for k in 0..count {
                    let j = jobs
                        .iter()
                        .find(|j| j.kind == kind && j.replica == k)
                        .unwrap_or_else(|| panic!("{preset:?}: {kind:?} replica {k} missing"));
                    let args = j.args(&plan, dir);
                    let phi = match kind {
                        Kind::Md { phi, .. } | Kind::Qs { phi } => phi,
                    };
                    assert_eq!(args[1], config_path(dir, phi, k), "{}", j.name);
                    assert!(plan.configs().contains(&(phi, k)), "{}", j.name);
                    configs.push(replica_seed(7, k));
                }
                configs.sort_unstable();
                configs.dedup();
                assert_eq!(configs.len(), count as usize, "{preset:?}: seeds collide");
            }
            // Replica 0 is the study's own configuration.
            assert_eq!(replica_seed(7, 0), 7);
        }
    }
}
