//! Reading a study's job outputs for the report: the checked `summary.json`
//! of a finished job ([`Study::md`], [`Study::qs`]), its P(Δ_y) histogram
//! ([`Study::histogram`]), and estimates `{mean, err}` from a summary ([`est`]).
//!
//! Contract: a job without `summary.json` has not finished and reads as `None`
//! (its histogram too: an interrupted job's is partial); a finished job's
//! summary must be the summary of that job as the plan runs it, with physically
//! possible values where the report takes logarithms and fits (a positive η;
//! [`check_summary`]), its histogram exactly what its writer writes for the
//! job's binning (rows, bin edges, counts, densities, trailer; [`histogram`]),
//! and a damaged output is an error naming the file, the job, the line or
//! field, and advising to remove the job directory and rerun.

use super::Est;
use crate::observe::{Histogram, ObserveConfig};
use crate::qs::observe::{transient_steps, QsObserveConfig};
use crate::reproduce::{job_dir, Job, Kind, Model, Plan};
use anyhow::{anyhow, bail, Context};
use serde_json::Value;
use std::path::Path;

/// The finished study being reported: its plan and directory.
pub struct Study<'a> {
    pub plan: &'a Plan,
    pub dir: &'a Path,
}

impl Study<'_> {
    /// The checked summary of the MD job `(φ, model, ζ, γ̇)`.
    pub fn md(
        &self,
        phi: f64,
        model: Model,
        zeta: f64,
        rate: f64,
    ) -> anyhow::Result<Option<Value>> {
        let kind = Kind::Md {
            phi,
            model,
            zeta,
            rate,
        };
        summary(self.dir, self.plan, &job_of(self.plan, &kind, 0)?)
    }

    /// The checked summary of the QS job at `phi`.
    pub fn qs(&self, phi: f64) -> anyhow::Result<Option<Value>> {
        summary(
            self.dir,
            self.plan,
            &job_of(self.plan, &Kind::Qs { phi }, 0)?,
        )
    }

    /// P(Δ_y) of a finished job ([`histogram`]).
    pub fn histogram(&self, kind: &Kind) -> anyhow::Result<Option<Vec<(f64, f64, f64)>>> {
        self.replica_histogram(kind, 0)
    }

    /// P(Δ_y) of replica `replica` of a finished job ([`histogram`]).
    pub fn replica_histogram(
        &self,
        kind: &Kind,
        replica: u32,
    ) -> anyhow::Result<Option<Vec<(f64, f64, f64)>>> {
        let job = job_of(self.plan, kind, replica)?;
        if summary(self.dir, self.plan, &job)?.is_none() {
            return Ok(None);
        }
        histogram(self.dir, &job).map(Some)
    }

    /// The block counts of a finished job's P(Δ_y) `h` (as [`Study::histogram`]
    /// read it; [`blocks`]).
    pub fn blocks(
        &self,
        kind: &Kind,
        h: &[(f64, f64, f64)],
    ) -> anyhow::Result<Option<Vec<Vec<f64>>>> {
        blocks(self.dir, &job_of(self.plan, kind, 0)?, h)
    }
}

/// A text file, with its path in the error.
fn read_text(path: &Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))
}

/// A JSON file, with its path in the error.
pub fn read_json(path: &Path) -> anyhow::Result<Value> {
    serde_json::from_str(&read_text(path)?).with_context(|| format!("parsing {}", path.display()))
}

/// `v[key]` as an estimate: either `{mean, err}` or a number with `key_err` beside it.
pub fn est(v: &Value, key: &str) -> Option<Est> {
    let x = v.get(key)?;
    if let Some(m) = x.get("mean").and_then(Value::as_f64) {
        let e = x.get("err").and_then(Value::as_f64).unwrap_or(f64::NAN);
        return Some(Est { value: m, err: e });
    }
    let m = x.as_f64()?;
    let e = v
        .get(format!("{key}_err"))
        .and_then(Value::as_f64)
        .unwrap_or(f64::NAN);
    Some(Est { value: m, err: e })
}

/// Replica `replica` of the job of `kind` in `plan`.
fn job_of(plan: &Plan, kind: &Kind, replica: u32) -> anyhow::Result<Job> {
    plan.jobs()
        .into_iter()
        .find(|j| &j.kind == kind && j.replica == replica)
        .ok_or_else(|| anyhow!("no job {kind:?} (replica {replica}) in the plan"))
}

/// The checked `summary.json` of a job, `None` when the job has not finished
/// (no summary yet).
fn summary(dir: &Path, plan: &Plan, job: &Job) -> anyhow::Result<Option<Value>> {
    let kind = &job.kind;
    let jd = job_dir(dir, job);
    let path = jd.join("summary.json");
    if !path.exists() {
        return Ok(None);
    }
    let v = read_json(&path)?;
    check_summary(&v, kind, plan).with_context(|| {
        format!(
            "{}: not a finished summary of job {} as this plan runs it (a job directory \
             left by an older plan or another job, or a damaged file): remove {} and \
             rerun to redo the job",
            path.display(),
            job.name,
            jd.display()
        )
    })?;
    Ok(Some(v))
}

/// A summary must carry its job's settings as `plan` runs it — MD: φ (to 1e−9),
/// model, ν, ζ, γ̇, strain and transient (to 1e−12); QS: φ, ζ, γ₀, steps, the
/// transient (strain and steps) and the LF gap — and physically possible values
/// of what the report puts on log axes and into power-law fits
/// ([`check_values`]): a file from an older plan, copied from another job, or
/// damaged, is refused (naming the field) instead of entering the figures.
fn check_summary(v: &Value, kind: &Kind, plan: &Plan) -> anyhow::Result<()> {
    let num = |ptr: &str| v.pointer(ptr).and_then(Value::as_f64);
    let close = |name: &str, ptr: &str, want: f64, rel: f64| match num(ptr) {
        Some(x) if (x - want).abs() <= rel * want.abs() => Ok(()),
        other => Err(anyhow!("{name} = {other:?}, the job's is {want:e}")),
    };
    let same = |name: &str, want: f64| close(name, &format!("/{name}"), want, 1e-12);
    let count = |name: &str, want: u64| match v.get(name).and_then(Value::as_u64) {
        Some(x) if x == want => Ok(()),
        other => Err(anyhow!("{name} = {other:?}, the job's is {want}")),
    };
    match kind {
        Kind::Md {
            phi,
            model,
            zeta,
            rate,
        } => {
            close("phi", "/phi", *phi, 1e-9)?;
            same("rate", *rate)?;
            same("zeta", *zeta)?;
            let m = v.get("model").and_then(Value::as_str);
            match model {
                Model::Lf => {
                    if m != Some("lf") {
                        bail!("model {m:?}, the job's is lf");
                    }
                    // Jobs of contact damping (before the gap existed) have none.
                    close("LF gap", "/lf_gap", plan.lf_gap, 1e-12)?;
                }
                Model::Drag(nu) => {
                    if m != Some("drag") {
                        bail!("model {m:?}, the job's is drag");
                    }
                    same("nu", *nu)?;
                }
            }
            let reg = plan.regime(*model);
            // The requested strain and transient (the summary's top-level
            // `strain` is the strain reached, a whole number of steps).
            close("strain", "/config/strain", reg.strain, 1e-12)?;
            close("transient", "/config/transient", reg.transient, 1e-12)?;
            if !num("/eta").is_some_and(f64::is_finite) {
                bail!("no finite eta");
            }
            check_values(
                v,
                &[
                    ("/eta", Sign::Positive),
                    ("/delta_y2/mean", Sign::NonNegative),
                ],
            )?;
        }
        Kind::Qs { phi } => {
            close("phi", "/phi", *phi, 1e-9)?;
            same("zeta", plan.zeta)?;
            same("gamma0", plan.qs_gamma0)?;
            count("steps", plan.qs_steps)?;
            same("transient", plan.qs_transient)?;
            count(
                "transient_steps",
                transient_steps(plan.qs_transient, plan.qs_gamma0)?,
            )?;
            close("LF gap", "/params/lf_pairs/Gap", plan.lf_gap, 1e-12)?;
            let Some(table) = v.get("eta_qs").and_then(Value::as_object) else {
                bail!("no eta_qs table");
            };
            let etas: Vec<String> = table.keys().map(|k| format!("/eta_qs/{k}/mean")).collect();
            let mut fields: Vec<(&str, Sign)> =
                etas.iter().map(|p| (p.as_str(), Sign::Positive)).collect();
            fields.extend([
                ("/eta_qs_lf/mean", Sign::Positive),
                ("/eta_qs_lf_contacts/mean", Sign::NonNegative),
                ("/delta_y_rms/mean", Sign::NonNegative),
            ]);
            check_values(v, &fields)?;
        }
    }
    Ok(())
}

/// What a summary value must be ([`check_values`]).
#[derive(Clone, Copy)]
enum Sign {
    /// `> 0`: a viscosity, which the report takes the logarithm of.
    Positive,
    /// `≥ 0`: a mean of non-negative quantities.
    NonNegative,
}

/// The values of a finished summary that the report puts on log axes and into
/// power-law fits, each at its JSON pointer, must be finite and physically
/// possible, else the error names the field: η of MD and every η_QS(ν) and
/// η_QS,LF positive (a sheared dissipative steady state has `⟨σ⟩γ̇ = ⟨Γ⟩ > 0`;
/// η_QS(ν) = ζ(N/A)⟨|Δ|^(1+ν)⟩ vanishes only where no disk ever moves
/// non-affinely, which no φ of a plan allows), and the means of non-negative
/// quantities (`⟨Δ_y²⟩`, `√⟨Δ_y²⟩`, η_QS,LF over the overlapping pairs, which
/// may have none) not negative. A value the summary does not hold is left to
/// the reader of the figure that needs it.
fn check_values(v: &Value, fields: &[(&str, Sign)]) -> anyhow::Result<()> {
    for &(ptr, sign) in fields {
        let Some(x) = v.pointer(ptr) else { continue };
        let field = ptr.trim_start_matches('/').replace('/', ".");
        let ok = x.as_f64().is_some_and(|x| {
            x.is_finite()
                && match sign {
                    Sign::Positive => x > 0.0,
                    Sign::NonNegative => x >= 0.0,
                }
        });
        if !ok {
            let want = match sign {
                Sign::Positive => "a finite positive number (it enters log axes and fits)",
                Sign::NonNegative => "a finite number ≥ 0 (a mean of non-negative quantities)",
            };
            bail!("{field} = {x}: must be {want}");
        }
    }
    Ok(())
}

/// P(Δ_y) of a finished job (its caller checks that it has finished: an
/// interrupted job's histogram is partial) as `(Δ_y centre, density, count)`:
/// `p_delta_y.csv` read back and checked against the binning the job runs with
/// and everything its writer guarantees ([`Histogram::from_csv`]: the number
/// of rows, each bin's edges and centre, the counts, densities and the trailer's
/// total), so a truncated or edited file is refused, naming the file, the job,
/// the line and the field, and advising to redo the job.
fn histogram(dir: &Path, job: &Job) -> anyhow::Result<Vec<(f64, f64, f64)>> {
    let jd = job_dir(dir, job);
    let path = jd.join("p_delta_y.csv");
    let text = read_text(&path)?;
    // Neither `md` nor `qs` has a flag for the binning: every job runs with
    // the observers' default.
    let spec = match job.kind {
        Kind::Md { .. } => ObserveConfig::default().histogram,
        Kind::Qs { .. } => QsObserveConfig::default().histogram,
    };
    let h = Histogram::from_csv(&text, spec, &path).with_context(|| {
        format!(
            "{}: not the P(Δ_y) histogram of job {} as its run writes it (a damaged or \
             truncated file, or one left by another jamflow version): remove {} and rerun \
             to redo the job",
            path.display(),
            job.name,
            jd.display()
        )
    })?;
    Ok(h.rows()
        .into_iter()
        .map(|(x, c, p)| (x, p, c as f64))
        .collect())
}

/// `f` of a finished job's summary (an error when the summary lacks it), `None`
/// for an unfinished job.
pub fn of(
    s: Option<&Value>,
    what: &str,
    f: impl Fn(&Value) -> Option<Est>,
) -> anyhow::Result<Option<Est>> {
    s.map(|v| f(v).ok_or_else(|| anyhow!("no {what}")))
        .transpose()
}

/// The `(φ, value)` pairs of the finished jobs.
pub fn available(phis: &[f64], ys: &[Option<Est>]) -> (Vec<f64>, Vec<Est>) {
    phis.iter()
        .zip(ys)
        .filter_map(|(&p, e)| e.map(|e| (p, e)))
        .unzip()
}

/// The closed blocks of a finished job's P(Δ_y) `h` (`p_delta_y_blocks.csv`,
/// [`crate::observe::BlockedHistogram::to_blocks_csv`]), each as its counts in
/// the rows of `p_delta_y.csv` (whose bin centres must match, to 1e−9); `None`
/// when the job has no blocks file (a job run before blocks existed). A damaged
/// file is an error naming its line and field.
fn blocks(dir: &Path, job: &Job, h: &[(f64, f64, f64)]) -> anyhow::Result<Option<Vec<Vec<f64>>>> {
    let path = job_dir(dir, job).join("p_delta_y_blocks.csv");
    if !path.exists() {
        return Ok(None);
    }
    let text = read_text(&path)?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#'));
    let width = lines
        .next()
        .map_or(0, |(_, l)| l.split(',').count())
        .saturating_sub(1);
    let mut out = vec![Vec::with_capacity(h.len()); width];
    let mut rows = 0;
    for (k, l) in lines {
        let bad = |what: &str| anyhow!("{}:{}: {what}", path.display(), k + 1);
        let f: Vec<&str> = l.split(',').collect();
        let x: f64 = f[0]
            .trim()
            .parse()
            .map_err(|_| bad(&format!("field `delta_y`: `{}` is not a number", f[0])))?;
        match h.get(rows) {
            Some(r) if (r.0 - x).abs() <= 1e-9 * r.0.abs().max(1.0) => {}
            _ => return Err(bad("bin centre differs from p_delta_y.csv's")),
        }
        if f.len() != width + 1 {
            return Err(bad(&format!(
                "{} fields, the header has {}",
                f.len(),
                width + 1
            )));
        }
        for (b, t) in f[1..].iter().enumerate() {
            let c: u64 = t
                .trim()
                .parse()
                .map_err(|_| bad(&format!("field `count_{}`: `{t}` is not a count", b + 1)))?;
            out[b].push(c as f64);
        }
        rows += 1;
    }
    if rows != h.len() {
        return Err(anyhow!(
            "{}: {rows} rows, p_delta_y.csv has {}",
            path.display(),
            h.len()
        ));
    }
    Ok(Some(out))
}
