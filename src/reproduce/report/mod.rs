//! The study's report: figures (PNG, SVG, CSV), the comparison table (markdown
//! and CSV) and `report.md`, computed only from the jobs' outputs.
//!
//! Only finished jobs (with a `summary.json`, checked against the job) enter it:
//! an unfinished one's points are left out of the figures and fits, rows that
//! need it show "—", and `report.md` lists it ([`Report::unfinished`]). A damaged
//! output of a finished job is an error naming the file, the job and the line
//! or field, advising to remove the job directory: a summary of another job or
//! plan, or with an impossible value where the report takes logs and fits
//! (η ≤ 0), and a histogram that is not exactly what its run writes (bin
//! count and edges, counts, densities, the trailer's total).
//!
//! Definitions used (stated again in the "Definitions" section of `report.md`,
//! [`definitions`]):
//! - η/ζ per model: MD `eta/ζ`; QS `eta_qs["1"]/ζ`, `eta_qs_lf/ζ` (pair set:
//!   surface gap < [`Plan::lf_gap`], by default [`super::LF_GAP`], after the
//!   affine move: the pairs MD LF damps) and `eta_qs_lf_contacts/ζ` (the pairs
//!   of that set overlapping after the affine move: contact damping's pairs);
//!   the QS jobs run with the same ζ.
//! - Transients: MD discards the first `transient` of its strain, QS the first
//!   [`Plan::qs_transient`] (`jamflow qs --transient`); both start from the
//!   unsheared quenched state of their φ.
//! - Fits: [`crate::fit`], weights from the jobs' block-average errors (5 % of the
//!   value where a job has none); α from η/ζ, β from `√⟨Δ_y²⟩`; φ_c fixed at
//!   [`PHI_C`], or free. Fig. 1 draws both fits.
//! - Shoulder of P(Δ_y): where `ln P(|Δ_y|)` falls fastest, on slopes smoothed by
//!   local regression; its error is the width of that extremum and the
//!   jackknife over the job's blocks of consecutive samples added in quadrature
//!   ([`super::shoulder`], the one definition; `p_delta_y_blocks.csv`).
//! - Z: the MD run's mean over the steady state; QS: after the minimisation (0
//!   below jamming by construction) and after the affine move.
//! - Collapse: `σ_MD/(η_QS(ν) γ̇^ν) = η_MD/η_QS(ν)` at the flow curves' φ and
//!   smallest γ̇, for ν = 2/3, 1, 4/3 (the paper's central claim: ≈ 1 on the
//!   small-rate plateau).
//! - Ratios carry the errors of both factors, added in quadrature.
//! - The relation α = β(1+ν) two ways: the quotient of the fitted exponents,
//!   and the exponent of η against √⟨Δ_y²⟩ over φ (`exponents`).
//!
//! One file per part of the report: `jobs` reads the jobs' outputs,
//! `viscosity` (Fig. 1, α, plateau check, LF ratio), `exponents` (β and the
//! relation), `flow` (Fig. 2a, collapse), `pdelta` (Fig. 2b–c, Fig. 3,
//! shoulder), `contacts` (Z), `table` (rows and their formatting), `text`
//! (`report.md`).
//!
//! Every job's summary is checked against the plan (`check_summary`): a job
//! directory left by an older plan (other φ, ζ, γ̇, γ₀, strain, transient or LF
//! pair set) is an error naming the job and the field, not silently mixed in.

mod contacts;
mod exponents;
mod flow;
mod jobs;
mod pdelta;
mod table;
mod text;
mod viscosity;

pub use table::{table_csv, table_markdown};
pub use text::{definitions, write};

use super::{job_dir, Plan};
use crate::plot::Figure;
use std::path::Path;

/// The paper's φ_c.
pub const PHI_C: f64 = 0.843;

/// A value with its standard error.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Est {
    pub value: f64,
    pub err: f64,
}

/// One row of the comparison table.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Row {
    pub quantity: String,
    pub jamflow: Option<Est>,
    pub paper: String,
    pub deviation: String,
}

/// Everything the report shows.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Report {
    pub rows: Vec<Row>,
    pub figures: Vec<String>,
    /// Jobs without a `summary.json` (not finished): their points are left
    /// out of the figures and fits, their rows show "—". Empty after a
    /// complete study.
    pub unfinished: Vec<String>,
}

/// Builds the figures' data, fits and the table from the finished jobs (a job
/// without `summary.json` is left out and listed in [`Report::unfinished`]),
/// and saves every figure (PNG, SVG, CSV) in `dir`.
pub fn build(plan: &Plan, dir: &Path) -> anyhow::Result<Report> {
    let unfinished: Vec<String> = plan
        .jobs()
        .into_iter()
        .filter(|j| !job_dir(dir, j).join("summary.json").exists())
        .map(|j| j.name)
        .collect();
    let st = jobs::Study { plan, dir };
    let mut rows = Vec::new();

    let (curves, qs_sums) = viscosity::curves(&st)?;
    let (fig1, fig1b) = viscosity::fig1(&st, &curves, &mut rows);
    viscosity::plateau_rows(&st, &mut rows)?;
    exponents::rows(&st, &curves, &qs_sums, &mut rows)?;
    viscosity::lf_ratio_rows(&curves, plan.lf_gap, &mut rows);
    let qs_flow = st.qs(plan.flow_phi)?;
    let fig2a = flow::fig2a(&st, qs_flow.as_ref())?;
    let fig2bc = pdelta::fig2bc(&st)?;
    let fig3 = pdelta::fig3(&st)?;
    pdelta::shoulder_rows(&st, &mut rows)?;
    contacts::rows(&st, qs_flow.as_ref(), &mut rows)?;
    flow::collapse_rows(&st, qs_flow.as_ref(), &mut rows)?;

    let stems: Vec<(String, Figure)> = [
        ("fig1_eta_phi".to_string(), fig1),
        ("fig1_eta_loglog".into(), fig1b),
        ("fig2a_flow_curves".into(), fig2a),
    ]
    .into_iter()
    .chain(
        fig2bc
            .into_iter()
            .zip(["fig2b_pdelta_zeta_large", "fig2c_pdelta_zeta_small"])
            .map(|(f, s)| (s.to_string(), f)),
    )
    .chain(
        fig3.into_iter()
            .map(|(phi, f)| (format!("fig3_pdelta_phi{:04.0}", phi * 1000.0), f)),
    )
    .collect();
    let mut figures = Vec::new();
    for (stem, f) in &stems {
        f.save(&dir.join(stem))?;
        figures.push(stem.clone());
    }
    Ok(Report {
        rows,
        figures,
        unfinished,
    })
}

/// The MD rates of Fig. 1 and Fig. 3: one value, or the drag and LF ones.
fn rates_label(plan: &Plan) -> String {
    if plan.drag.rate == plan.lf.rate {
        format!("{:e}", plan.drag.rate)
    } else {
        format!("{:e} (drag), {:e} (LF)", plan.drag.rate, plan.lf.rate)
    }
}

/// The LF model's pair set in the titles of the figures with LF curves.
fn lf_gap_label(plan: &Plan) -> String {
    format!("LF gap < {}", plan.lf_gap)
}
