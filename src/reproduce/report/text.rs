//! The text of `report.md` and the table files: [`write`] writes `table.md`,
//! `table.csv` and `report.md` (the table, the [`definitions`] with the plan's
//! numbers, the jobs' own warnings, unconverged QS steps, the figures and the
//! command of every job), each atomically.

use super::jobs::read_json;
use super::table::{table_csv, table_markdown};
use super::{Report, PHI_C};
use crate::io::atomic::write_atomic;
use crate::qs::observe::transient_steps;
use crate::reproduce::{job_dir, Kind, Plan, LF_GAP};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::Path;

/// One line per finished QS job with unconverged steps: how many, and the
/// count of each stop reason other than a converged one.
fn unconverged_qs_steps(plan: &Plan, dir: &Path) -> Vec<String> {
    plan.jobs()
        .iter()
        .filter(|j| matches!(j.kind, Kind::Qs { .. }))
        .filter_map(|j| {
            let v = read_json(&job_dir(dir, j).join("summary.json")).ok()?;
            let n = v.get("unconverged_steps")?.as_u64()?;
            let steps = v.get("steps").and_then(Value::as_u64).unwrap_or(0);
            let reasons: Vec<String> = v
                .get("stop_reasons")
                .and_then(Value::as_object)
                .map(|m| {
                    m.iter()
                        .filter(|(k, _)| {
                            !crate::minimize::Stop::ALL
                                .iter()
                                .any(|s| s.converged() && s.as_str() == k.as_str())
                        })
                        .map(|(k, c)| format!("{k} {c}"))
                        .collect()
                })
                .unwrap_or_default();
            (n > 0).then(|| {
                format!(
                    "- `{}`: {n} of {steps} steps ({})",
                    j.name,
                    reasons.join(", ")
                )
            })
        })
        .collect()
}

/// The "Definitions" section of `report.md`: what the table and the figures
/// are computed from, with the plan's numbers (module doc).
pub fn definitions(plan: &Plan) -> String {
    let nt = transient_steps(plan.qs_transient, plan.qs_gamma0).unwrap_or(0);
    let flow: Vec<String> = plan.flow_rates.iter().map(|r| format!("{r:e}")).collect();
    let mut d = String::from("## Definitions\n\n");
    let _ = writeln!(
        d,
        "- **Rates and runs.** ζ = {} (ζ = {} for the small-ζ curves), MD dt = {}. \
         Drag models (ν = 2/3, 1, 4/3): γ̇ = {:e} in Fig. 1 and Fig. 3, plateau check at \
         {:e}, strain {} with the first {} discarded. LF: γ̇ = {:e}, plateau check at {:e}, \
         strain {} with the first {} discarded. Flow curves and Fig. 2 at φ = {}: \
         γ̇ = {}. QS: {} steps of γ₀ = {:e} (strain {}), the first {} of strain \
         ({nt} steps, those with accumulated strain k·γ₀ ≤ {}) discarded (`jamflow qs \
         --transient`; they stay in the job's `steps.csv`). MD and QS both start from the \
         unsheared quenched configuration of their φ.",
        plan.zeta,
        plan.zeta_small,
        plan.dt,
        plan.drag.rate,
        plan.drag.plateau_rate,
        plan.drag.strain,
        plan.drag.transient,
        plan.lf.rate,
        plan.lf.plateau_rate,
        plan.lf.strain,
        plan.lf.transient,
        plan.flow_phi,
        flow.join(", "),
        plan.qs_steps,
        plan.qs_gamma0,
        plan.qs_steps as f64 * plan.qs_gamma0,
        plan.qs_transient,
        plan.qs_transient,
    );
    let _ = writeln!(
        d,
        "- **Viscosities.** MD: η = ⟨σ⟩/γ̇^ν over the steady state (ν = 1 for LF). QS: \
         η_QS(ν) = ζ (N/A) ⟨|Δ|^(1+ν)⟩ with the 2D non-affine displacement per strain \
         Δ_i = δr_i/γ₀ − y_i x̂ of each step (`eta_qs`). The tables and Fig. 1 show η/ζ."
    );
    let gap = plan.lf_gap;
    let chosen = if gap == LF_GAP {
        String::new()
    } else {
        format!(" This study's gap is `reproduce --lf-gap {gap}` (default {LF_GAP}).")
    };
    let _ = writeln!(
        d,
        "- **LF pair sets.** η_QS,LF = (ζ/A) ⟨Σ_(pairs in S) (r̂_ij·(Δ_i − Δ_j + y_ij x̂))²⟩, \
         pairs and r̂_ij taken after the affine move of each step. Two sets S from one \
         neighbour pass: \"gap\" = pairs with surface gap r_ij − σ_ij < {gap} \
         (`eta_qs_lf`, \"QS LF\"; the paper's \"neighbouring particles\" without a \
         definition), the pairs MD LF damps (`jamflow md --lf --lf-gap {gap}`), \
         and \"contacts\" = the pairs of that set that overlap, r_ij < σ_ij \
         (`eta_qs_lf_contacts`, \"QS LF (contacts)\"), the pairs of contact damping \
         (`--lf` without a gap, which has no small-rate plateau below jamming). The \
         table gives η_QS,LF/η_MD,LF for both.{chosen}"
    );
    let _ = writeln!(
        d,
        "- **Coordination Z = 2·(overlapping pairs)/N.** MD: mean over the steady \
         state. QS: after the minimisation (0 below jamming by construction: the \
         minimised states have no overlaps) and after the affine move (`z_affine`: the \
         overlaps right after each step's affine move, the pairs of the contact LF set). \
         A QS step that ends jammed (E > 0 after the minimisation, `jammed_steps`) \
         contains plastic rearrangements whose Δ grows as 1/γ₀: a few such steps can \
         dominate η_QS, and the MD/QS collapse does not apply to them."
    );
    let _ = writeln!(
        d,
        "- **Fits.** η/ζ = A (φ_c − φ)^(−α) and √⟨Δ_y²⟩ = B (φ_c − φ)^(−β), weighted \
         least squares in log space with the jobs' block-average errors as weights (5 % \
         of the value where a job has no finite error), φ_c fixed at {PHI_C} (the \
         paper's value) or free (`crate::fit`). Fig. 1 draws the fixed fit dashed and \
         the free fit dotted. Error bars are √(χ²/dof)-inflated when the data scatter \
         more than their errors."
    );
    let _ = writeln!(
        d,
        "- **Relation α = β(1+ν).** Two ways, both 1 when it holds: the quotient of the \
         φ_c-fixed exponents, α/(β(1+ν)), whose error treats α and β as independent \
         (they are not: η and ⟨Δ_y²⟩ come from the same runs); and the exponent of η \
         against √⟨Δ_y²⟩ over φ, d ln η/d ln √⟨Δ_y²⟩ = α/β, divided by 1+ν: a weighted \
         straight line in log–log (effective-variance weights at slope 1+ν) that needs \
         no φ_c, with the error of its slope scaled by √(χ²/dof) up or down, i.e. \
         measured by the scatter of the independent φ points about the line \
         (`crate::fit::fit_log_slope`). At ν = 1 the relation is close to automatic \
         (η(1) and ⟨Δ²⟩ are one second moment); ν = 2/3 and 4/3 test other moments."
    );
    let _ = writeln!(
        d,
        "- **Collapse.** σ_MD/(η_QS(ν) γ̇^ν) = η_MD(ν)/η_QS(ν) at φ = {} and the smallest \
         flow rate, for ν = 2/3, 1, 4/3 (the paper: ≈ 1 on the small-rate plateau).",
        plan.flow_phi
    );
    let _ = writeln!(
        d,
        "- **Errors.** Each job's error bar is the Flyvbjerg–Petersen blocking error of \
         its per-step series (MD: per sample for the per-particle observables); ratios add the relative errors of \
         both factors in quadrature; a mean of k ratios over φ has the error \
         √(Σ err²)/k of a mean of independent terms. Shoulder of P(Δ_y): where ln P(|Δ_y|) falls fastest, on slopes \
         smoothed by local regression; its error is the width of that extremum and the \
         jackknife over the job's 8–15 blocks of consecutive samples \
         (`p_delta_y_blocks.csv`: the shoulder of the histogram without each block in \
         turn) added in quadrature, both given in the row; the width alone measures \
         how sharply one histogram locates a shoulder, the jackknife how much it moves \
         between stretches of the run (`reproduce/shoulder.rs`). The rows \"mean of m \
         independent runs\" repeat a shoulder job from independent starting \
         configurations (`configs/phi_<φ>_r<k>.data`) and give the mean with the standard \
         deviation of the runs divided by √m: the spread between realisations, which one \
         run's error only estimates.\n"
    );
    d
}

/// Writes `table.md`, `table.csv` and `report.md`.
pub fn write(rep: &Report, plan: &Plan, dir: &Path, seconds: f64) -> anyhow::Result<()> {
    let table = table_markdown(rep);
    write_atomic(&dir.join("table.md"), table.as_bytes())?;
    write_atomic(&dir.join("table.csv"), table_csv(rep).as_bytes())?;
    let mut md = String::new();
    let _ = writeln!(md, "# jamflow reproduce — preset {}\n", plan.preset.name());
    let _ = writeln!(
        md,
        "N = {}, ζ = {}, MD dt = {}, MD strain {} (first {} discarded; LF: {} and {}), \
         QS {} steps of γ₀ = {:e} (first {} of strain discarded). \
         Wall time of this invocation: {:.0} s (jobs already finished are not rerun).\n",
        plan.n,
        plan.zeta,
        plan.dt,
        plan.drag.strain,
        plan.drag.transient,
        plan.lf.strain,
        plan.lf.transient,
        plan.qs_steps,
        plan.qs_gamma0,
        plan.qs_transient,
        seconds
    );
    if !rep.unfinished.is_empty() {
        let _ = writeln!(
            md,
            "**Partial report: {} of {} jobs have not finished** (`--report-only`); their \
             points are left out of the figures and fits, and table rows that need them \
             show \"—\". Rerun the same `jamflow reproduce` command to continue the study. \
             Unfinished: {}.\n",
            rep.unfinished.len(),
            plan.jobs().len(),
            rep.unfinished
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let _ = writeln!(md, "## Table\n\n{table}");
    let _ = writeln!(
        md,
        "Deviations are (jamflow − paper)/paper and, where jamflow has an error bar, in units of it. \
         Nothing is tuned to the paper; the definitions follow.\n"
    );
    md.push_str(&definitions(plan));
    let warned: Vec<String> = plan
        .jobs()
        .iter()
        .filter_map(|j| {
            let v = read_json(&job_dir(dir, j).join("summary.json")).ok()?;
            let ws: Vec<String> = v
                .get("warnings")?
                .as_array()?
                .iter()
                .filter_map(|w| w.as_str().map(str::to_string))
                .collect();
            (!ws.is_empty()).then(|| format!("- `{}`: {}", j.name, ws.join("; ")))
        })
        .collect();
    if !warned.is_empty() {
        let _ = writeln!(
            md,
            "## Warnings\n\nJobs whose summaries flag their own numbers as suspect:\n\n{}\n",
            warned.join("\n")
        );
    }
    let unconverged = unconverged_qs_steps(plan, dir);
    if !unconverged.is_empty() {
        let _ = writeln!(
            md,
            "## Unconverged QS steps\n\nQS jobs with steps whose minimisation reached neither \
             E = 0 nor the force tolerance (each such step is in the job's `steps.csv` with its \
             stop reason; its observables are kept unless it lies in the QS transient):\n\n{}\n",
            unconverged.join("\n")
        );
    }
    let _ = writeln!(md, "## Figures\n");
    for f in &rep.figures {
        let _ = writeln!(
            md,
            "![{f}]({f}.png)\n\n[{f}.svg]({f}.svg) · data: [{f}.csv]({f}.csv)\n"
        );
    }
    let _ = writeln!(
        md,
        "## Jobs\n\nEach job is one command (rerun any by hand):\n\n```"
    );
    for j in plan.jobs() {
        let _ = writeln!(md, "jamflow {}", j.command_line(plan, dir));
    }
    let _ = writeln!(md, "```");
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    Ok(())
}
