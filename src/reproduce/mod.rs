//! `jamflow reproduce`: the paper's study as a list of independent jobs.
//!
//! Contract:
//! - A [`Preset`] fixes sizes, packing fractions, rates and run lengths
//!   ([`Plan`]); only the LF gap can be changed ([`Plan::with_lf_gap`]). Every
//!   job is one `jamflow md` or `jamflow qs` run, described by its exact
//!   command-line arguments ([`Job::args`]), so any point of any figure can be
//!   rerun by hand. Starting configurations are `jamflow init` states, one
//!   per φ, seeded by `--seed`; the shoulder jobs' replicas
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

use crate::cli::md::MdArgs;
use crate::cli::qs::QsArgs;
use crate::dynamics::verlet::PairList;
use crate::io::data::write_data;
use crate::minimize::Fire;
use crate::neighbors::CellList;
use crate::quench::{quench, DEFAULT_SKIN};
use crate::system::System;
use anyhow::{bail, Context};
use clap::Parser;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The LF model's "neighbouring particles" (the paper's word, undefined there):
/// pairs with surface gap `r − σ_ij < 0.1`. The MD LF jobs damp exactly these
/// pairs (`jamflow md --lf --lf-gap 0.1`), and the QS jobs' `eta_qs_lf` sums
/// over them after each affine move: the same pair set on both sides. Every QS
/// job also gives `eta_qs_lf_contacts` over the pairs of that set that overlap
/// after the affine move (gap < 0), the set of contact damping (`--lf` without
/// a gap), which has no small-rate plateau in MD below jamming (η ∝ γ̇,
/// README); the report shows η_QS,LF/η_MD,LF for both sets.
pub const LF_GAP: f64 = 0.1;

/// Study sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// Seconds: structure only (used by the tests).
    Tiny,
    /// The default: every figure and the table in ≲ 15 minutes on 2 cores.
    Quick,
    /// The paper's scale (N = 1024, γ̇ = 10⁻⁶ for Fig. 1): expect ≈ 22
    /// CPU-hours (≈ 11 h with 2 workers; the longest job, the MD LF plateau
    /// check at γ̇ = 3·10⁻⁷, ≈ 2 h), estimated from costs measured on a
    /// 2.6 GHz core and printed when the study starts. Checkpointed: a rerun
    /// continues.
    //  (The estimate is `Job::cost`; this text is also `--help`, so no link.)
    Full,
}

impl Preset {
    /// The preset as `--preset` spells it.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Tiny => "tiny",
            Preset::Quick => "quick",
            Preset::Full => "full",
        }
    }
}

/// Dissipation model of an MD job.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Model {
    /// Drag `−ζ c |c|^(ν−1)`.
    Drag(f64),
    /// Lubrication-like pair damping of the pairs with surface gap below
    /// [`LF_GAP`].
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

fn short(x: f64) -> String {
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

/// Rate and run length of the η(φ) jobs of one dissipation family (Fig. 1 and
/// Fig. 3), with the smaller rate of the plateau check at the largest φ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Regime {
    /// γ̇ of Fig. 1 and Fig. 3.
    pub rate: f64,
    /// A smaller γ̇ run at the largest φ of Fig. 1 to show the plateau.
    pub plateau_rate: f64,
    /// MD strain (total) and discarded transient.
    pub strain: f64,
    pub transient: f64,
}

/// Sizes and parameters of a preset.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    pub preset: Preset,
    /// Particles.
    pub n: usize,
    /// ζ of Fig. 1 and of the ζ = 0.1 curves.
    pub zeta: f64,
    /// The small ζ of Fig. 2a/2c.
    pub zeta_small: f64,
    /// φ of Fig. 1 (η vs φ).
    pub phis: Vec<f64>,
    /// Drag models: Fig. 1, Fig. 3 and the run length of every drag job (the
    /// flow curves too).
    pub drag: Regime,
    /// LF: its own regime, should its plateau lie elsewhere (with damping in
    /// contacts only there is none: η ∝ γ̇ from 10⁻⁴ down to 10⁻⁷ at N = 256,
    /// φ = 0.83; across gaps below [`LF_GAP`] η has no trend from 10⁻⁴ to 10⁻⁶ there,
    /// so every preset runs LF in the drag models' regime).
    pub lf: Regime,
    /// φ of the flow curves and of Fig. 2b–c.
    pub flow_phi: f64,
    /// γ̇ of the flow curves.
    pub flow_rates: Vec<f64>,
    /// φ of Fig. 3.
    pub fig3_phis: Vec<f64>,
    /// Time step.
    pub dt: f64,
    /// QS steps and strain step.
    pub qs_steps: u64,
    pub qs_gamma0: f64,
    /// QS strain discarded before averaging (`jamflow qs --transient`): QS
    /// starts from the unsheared quenched state, like MD, whose start-up
    /// transient is discarded too.
    pub qs_transient: f64,
    /// γ̇ of the MD shoulder jobs (ν = 1, ζ, at `flow_phi`;
    /// [`Plan::shoulder_jobs`]): the paper compares MD's P(Δ_y) with QS's "in
    /// the limit of vanishing γ̇", so the quick preset, whose flow curves start at
    /// 10⁻⁴, adds smaller rates.
    pub shoulder_rates: Vec<f64>,
    /// Independent runs (the figures' run, if any, included) of each MD shoulder
    /// job ([`Plan::shoulder_jobs`]), each from its own starting configuration:
    /// the spread of the shoulder between them measures its error between
    /// realisations directly, which one trajectory's error (extremum width ⊕
    /// block jackknife) only estimates (quick preset: standard deviation 0.29
    /// over 4 runs at γ̇ = 10⁻⁴ against one run's ± 0.65, 1.03 at 3·10⁻⁶
    /// against ± 0.85).
    pub replicas_md: u32,
    /// The same for the QS shoulder job (quick preset: 0.63 over 4 runs against
    /// one run's ± 1.25).
    pub replicas_qs: u32,
    /// Surface gap below which MD LF damps a pair and QS LF sums it
    /// ([`LF_GAP`] unless `reproduce --lf-gap` says otherwise,
    /// [`Plan::with_lf_gap`]).
    pub lf_gap: f64,
}

impl Plan {
    /// The plan of a preset.
    pub fn new(preset: Preset) -> Self {
        match preset {
            Preset::Tiny => {
                let drag = Regime {
                    rate: 1e-2,
                    plateau_rate: 5e-3,
                    strain: 0.4,
                    transient: 0.1,
                };
                Self {
                    preset,
                    n: 64,
                    zeta: 0.1,
                    zeta_small: 1e-3,
                    phis: vec![0.78, 0.80, 0.82],
                    drag,
                    lf: drag,
                    flow_phi: 0.82,
                    flow_rates: vec![1e-2, 1e-1],
                    fig3_phis: vec![0.80, 0.82],
                    dt: 0.05,
                    qs_steps: 60,
                    qs_gamma0: 5e-4,
                    // 20 of the 60 steps, as the quick preset's 0.2 of 0.6.
                    qs_transient: 0.01,
                    shoulder_rates: vec![1e-2],
                    replicas_md: 2,
                    replicas_qs: 2,
                    lf_gap: LF_GAP,
                }
            }
            Preset::Quick => Self {
                preset,
                n: 256,
                zeta: 0.1,
                zeta_small: 1e-3,
                phis: vec![0.78, 0.80, 0.81, 0.82, 0.83],
                drag: Regime {
                    rate: 1e-4,
                    plateau_rate: 3e-5,
                    strain: 2.0,
                    transient: 0.5,
                },
                lf: Regime {
                    rate: 1e-4,
                    plateau_rate: 3e-5,
                    strain: 2.0,
                    transient: 0.5,
                },
                flow_phi: 0.836,
                flow_rates: vec![1e-4, 1e-3, 1e-2, 1e-1],
                fig3_phis: vec![0.80, 0.82, 0.836],
                dt: 0.05,
                // Strain 0.6, the first 0.2 discarded: at N = 256, φ = 0.82 the
                // first 0.2 of strain from the quenched state has η_QS(1) rising
                // ≈ 6× and ⟨Δ_y²⟩ ≈ 5× before levelling off.
                qs_steps: 12_000,
                qs_gamma0: 5e-5,
                qs_transient: 0.2,
                // An MD replica costs ≈ 1, 13 and 42 CPU-seconds at the three
                // rates, a QS one ≈ 1.5 minutes.
                shoulder_rates: vec![1e-4, 1e-5, 3e-6],
                replicas_md: 4,
                replicas_qs: 4,
                lf_gap: LF_GAP,
            },
            Preset::Full => {
                let paper = Regime {
                    rate: 1e-6,
                    plateau_rate: 3e-7,
                    strain: 5.0,
                    transient: 1.0,
                };
                Self {
                    preset,
                    n: 1024,
                    zeta: 0.1,
                    zeta_small: 1e-3,
                    phis: vec![0.78, 0.79, 0.80, 0.81, 0.82, 0.825, 0.83, 0.835],
                    drag: paper,
                    lf: paper,
                    flow_phi: 0.836,
                    flow_rates: vec![1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1],
                    fig3_phis: vec![0.80, 0.82, 0.836],
                    dt: 0.05,
                    qs_steps: 100_000,
                    qs_gamma0: 5e-5,
                    // Strain 5, the first 1 discarded (as the MD runs).
                    qs_transient: 1.0,
                    // ≈ 0.35 CPU-hours per MD replica, ≈ 1.0 per QS one (`Job::cost`).
                    shoulder_rates: vec![1e-6],
                    replicas_md: 4,
                    replicas_qs: 3,
                    lf_gap: LF_GAP,
                }
            }
        }
    }

    /// The same plan with LF across gaps below `gap` (`reproduce --lf-gap`): the
    /// MD LF jobs damp, and every QS job's `eta_qs_lf` sums, the pairs with
    /// surface gap `r − σ_ij < gap` (0: contacts only, DESIGN's LF, which has no
    /// small-rate plateau below jamming). Refused unless finite and ≥ 0, and
    /// before any job runs when an MD job's box would be too small for its pair
    /// list ([`Plan::check_md_boxes`]).
    pub fn with_lf_gap(mut self, gap: f64) -> anyhow::Result<Self> {
        if !(gap.is_finite() && gap >= 0.0) {
            bail!("--lf-gap = {gap}: the LF damping gap must be finite and >= 0");
        }
        self.lf_gap = gap;
        self.check_md_boxes().with_context(|| {
            format!(
                "--lf-gap = {gap} is too large for the {} preset",
                self.preset.name()
            )
        })?;
        Ok(self)
    }

    /// Refuses the plan when one of its MD jobs would stop at its start on a box
    /// too small for the MD pair list: the test `jamflow md` makes
    /// ([`PairList::reach`] at the default skin [`DEFAULT_SKIN`] and the job's
    /// gap, [`CellList::layout`]), on the job's box (its side follows from N
    /// and φ alone, whatever the seed).
    pub fn check_md_boxes(&self) -> anyhow::Result<()> {
        for job in self.jobs() {
            let Kind::Md { phi, model, .. } = job.kind else {
                continue;
            };
            let gap = match model {
                Model::Drag(_) => 0.0,
                Model::Lf => self.lf_gap,
            };
            let sys = System::bidisperse(self.n, phi, 0)?;
            let reach = PairList::new(DEFAULT_SKIN, gap).reach(&sys);
            CellList::layout(sys.cell.side(), reach, self.n)
                .with_context(|| format!("job {} (N = {}, φ = {phi})", job.name, self.n))?;
        }
        Ok(())
    }

    /// The study's estimated CPU time in hours ([`Job::cost`]; wall time ≈ this
    /// divided by the workers, the longest job permitting).
    pub fn estimated_cpu_hours(&self) -> f64 {
        self.jobs().iter().map(|j| j.cost(self) as f64).sum::<f64>() / 3.6e9
    }

    /// The regime of a model's jobs.
    pub fn regime(&self, model: Model) -> &Regime {
        match model {
            Model::Drag(_) => &self.drag,
            Model::Lf => &self.lf,
        }
    }

    /// γ̇ of a model in Fig. 1 and Fig. 3.
    pub fn rate(&self, model: Model) -> f64 {
        self.regime(model).rate
    }

    /// The shoulder jobs of the table (P(Δ_y) at `flow_phi`: QS, then MD ν = 1
    /// at ζ and each of `shoulder_rates`), each with its number of independent
    /// runs (replicas `0..count`; replica 0 is the figures' job where there is
    /// one, as for QS and the flow curves' rates).
    pub fn shoulder_jobs(&self) -> Vec<(Kind, u32)> {
        let md = self.shoulder_rates.iter().map(|&rate| {
            let kind = Kind::Md {
                phi: self.flow_phi,
                model: Model::Drag(1.0),
                zeta: self.zeta,
                rate,
            };
            (kind, self.replicas_md)
        });
        std::iter::once((Kind::Qs { phi: self.flow_phi }, self.replicas_qs))
            .chain(md)
            .collect()
    }

    /// Every job of the study, without duplicates, in a fixed order: the
    /// figures' jobs (replica 0), then the shoulder jobs' replicas not among
    /// them.
    pub fn jobs(&self) -> Vec<Job> {
        let mut jobs: Vec<Job> = Vec::new();
        let mut add_replica = |kind: Kind, replica: u32| {
            let mut name = match &kind {
                Kind::Md {
                    phi,
                    model,
                    zeta,
                    rate,
                } => {
                    format!(
                        "md_{}_phi{:.4}_zeta{}_rate{:e}",
                        model.tag(),
                        phi,
                        short(*zeta),
                        rate
                    )
                }
                Kind::Qs { phi } => format!("qs_phi{phi:.4}"),
            };
            if replica > 0 {
                name.push_str(&format!("_r{replica}"));
            }
            if !jobs.iter().any(|j| j.name == name) {
                jobs.push(Job {
                    name,
                    kind,
                    replica,
                });
            }
        };
        let mut add = |kind: Kind| add_replica(kind, 0);
        let zeta = self.zeta;
        // Fig. 1: η(φ), MD ν = 1 and LF, QS.
        for &phi in &self.phis {
            for model in [Model::Drag(1.0), Model::Lf] {
                add(Kind::Md {
                    phi,
                    model,
                    zeta,
                    rate: self.rate(model),
                });
            }
            add(Kind::Qs { phi });
        }
        let top = *self.phis.last().expect("a plan has packing fractions");
        for model in [Model::Drag(1.0), Model::Lf] {
            add(Kind::Md {
                phi: top,
                model,
                zeta,
                rate: self.regime(model).plateau_rate,
            });
        }
        // Fig. 2: flow curves and P(Δ_y) at flow_phi.
        for &rate in &self.flow_rates {
            for nu in [2.0 / 3.0, 1.0, 4.0 / 3.0] {
                add(Kind::Md {
                    phi: self.flow_phi,
                    model: Model::Drag(nu),
                    zeta,
                    rate,
                });
            }
            add(Kind::Md {
                phi: self.flow_phi,
                model: Model::Drag(1.0),
                zeta: self.zeta_small,
                rate,
            });
        }
        add(Kind::Qs { phi: self.flow_phi });
        // Fig. 3: P(Δ_y) per model at several φ.
        for &phi in &self.fig3_phis {
            for model in [
                Model::Drag(2.0 / 3.0),
                Model::Drag(1.0),
                Model::Drag(4.0 / 3.0),
                Model::Lf,
            ] {
                add(Kind::Md {
                    phi,
                    model,
                    zeta,
                    rate: self.rate(model),
                });
            }
            add(Kind::Qs { phi });
        }
        for (kind, count) in self.shoulder_jobs() {
            for replica in 0..count {
                add_replica(kind.clone(), replica);
            }
        }
        jobs
    }

    /// Every starting configuration the jobs need, as `(φ, replica)`.
    pub fn configs(&self) -> Vec<(f64, u32)> {
        let mut v: Vec<(f64, u32)> = self
            .jobs()
            .iter()
            .map(|j| match j.kind {
                Kind::Md { phi, .. } | Kind::Qs { phi } => (phi, j.replica),
            })
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        v.dedup();
        v
    }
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

/// The `jamflow init` seed of replica `k` in a study of seed `seed`: `seed`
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
    /// The job's `jamflow` command line (without the program name).
    pub fn args(&self, plan: &Plan, dir: &Path) -> Vec<String> {
        let out = job_dir(dir, self).display().to_string();
        match &self.kind {
            Kind::Md {
                phi,
                model,
                zeta,
                rate,
            } => {
                let reg = plan.regime(*model);
                let steps = (reg.strain / (rate * plan.dt)).ceil() as u64;
                let mut a = vec![
                    "md".to_string(),
                    config_path(dir, *phi, self.replica).display().to_string(),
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
                a.push(format!("--output={out}"));
                a
            }
            Kind::Qs { phi } => vec![
                "qs".to_string(),
                config_path(dir, *phi, self.replica).display().to_string(),
                format!("--steps={}", plan.qs_steps),
                format!("--gamma0={:e}", plan.qs_gamma0),
                format!("--zeta={:e}", plan.zeta),
                format!("--transient={}", plan.qs_transient),
                format!("--checkpoint-every={}", (plan.qs_steps / 10).max(100)),
                format!("--lf-gap={}", plan.lf_gap),
                format!("--output={out}"),
            ],
        }
    }

    /// Estimated CPU time in microseconds on one core of the reference machine
    /// (for the order of the jobs, the study's ETA and [`Plan::estimated_cpu_hours`]).
    /// From costs measured at N = 1024 with [`Preset::Full`]'s configurations
    /// (machine C, 2026-12-16, 2.6 GHz; the first 10⁶ MD steps at γ̇ = 10⁻⁶ and
    /// the first 1000 QS steps of a job): an MD step with drag of any ν ≈ 13 ns
    /// per particle (12–15 ns at φ = 0.78 and 0.835); LF across gaps below
    /// [`LF_GAP`] ≈ 21 ns (2026-12-22, N = 1024, φ = 0.83, γ̇ = 10⁻⁴: 21.5 ns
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
        "LAMMPS data file (jamflow {} reproduce: init --n {} --phi {phi} --seed {seed}; quench {:?})",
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
                    let path = config_path(dir, phi, k).display().to_string();
                    assert_eq!(args[1], path, "{}", j.name);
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
