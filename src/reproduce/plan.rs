//! The study's presets: sizes, packing fractions, rates and run lengths
//! ([`Plan`]), and the list of jobs they make ([`Plan::jobs`]).
//!
//! Contract: a [`Preset`] fixes everything but the LF gap ([`Plan::with_lf_gap`],
//! checked against the MD boxes before any job runs); [`Plan::jobs`] lists the
//! jobs in a fixed order with unique names, and [`Plan::configs`] the starting
//! configurations they need.

use super::job::{short, Job, Kind, Model};
use crate::dynamics::verlet::PairList;
use crate::neighbors::CellList;
use crate::quench::DEFAULT_SKIN;
use crate::system::System;
use anyhow::{bail, Context};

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
            bail!(
                "--lf-gap = {}: the LF damping gap must be finite and >= 0",
                crate::error::readable(gap)
            );
        }
        self.lf_gap = gap;
        self.check_md_boxes().with_context(|| {
            format!(
                "--lf-gap = {} is too large for the {} preset",
                crate::error::readable(gap),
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
