//! Reading a study's job outputs for the report: the checked `summary.json`
//! of a finished job ([`Study::md`], [`Study::qs`]), its P(Δ_y) histogram
//! ([`Study::histogram`]), and estimates `{mean, err}` from a summary ([`est`]).
//!
//! Contract: a job without `summary.json` has not finished and reads as `None`
//! (its histogram too: an interrupted job's is partial); a finished job's
//! summary must be the summary of that job as the plan runs it
//! ([`check_summary`]), and a damaged output is an error naming the file, line
//! and field.

use super::Est;
use crate::qs::observe::transient_steps;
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
/// transient (strain and steps) and the LF gap — and a finite η (MD) or an
/// `eta_qs` table (QS): a file from an older plan, copied from another job, or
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
            if !v.get("eta_qs").is_some_and(Value::is_object) {
                bail!("no eta_qs table");
            }
        }
    }
    Ok(())
}

/// P(Δ_y) of a finished job (its caller checks that it has finished: an
/// interrupted job's histogram is partial) as `(Δ_y centre, density, count)`.
fn histogram(dir: &Path, job: &Job) -> anyhow::Result<Vec<(f64, f64, f64)>> {
    let path = job_dir(dir, job).join("p_delta_y.csv");
    let text = read_text(&path)?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().map_or("", |(_, l)| l).split(',').collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or_else(|| anyhow!("{}: no {n} column", path.display()))
    };
    let (c_x, c_count, c_dens) = (col("delta_y")?, col("count")?, col("density")?);
    let mut out = Vec::new();
    for (k, l) in lines {
        let f: Vec<&str> = l.split(',').collect();
        let get = |c: usize, name: &str| -> anyhow::Result<f64> {
            let t = f.get(c).map(|t| t.trim()).unwrap_or("");
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    anyhow!(
                        "{}:{}: field `{name}`: `{t}` is not a finite number",
                        path.display(),
                        k + 1
                    )
                })
        };
        out.push((
            get(c_x, "delta_y")?,
            get(c_dens, "density")?,
            get(c_count, "count")?,
        ));
    }
    Ok(out)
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
