//! The streamed outputs of a run, handled together: a step-stamped series
//! ([`Appended`], `timeseries.csv` of `md`, `steps.csv` of `qs`) and an optional
//! trajectory dump ([`Trajectory`], `traj.dump`).
//!
//! Contract (the one rule `md` and `qs` share):
//! - [`Streams::create`]: a fresh run writes the series' header and, with
//!   `dump_every > 0`, the dump's frame of the starting step.
//! - [`Streams::resume`]: a run resumed at a checkpoint's step checks both files
//!   and cuts them back to that step ([`Appended::resume`],
//!   [`Trajectory::resume`]); an error names the checkpoint and its step. A dump
//!   on disk while resuming with `dump_every = 0` is refused (the run was started
//!   with another `--dump-every`).
//! - [`Streams::sync`] before every checkpoint (a checkpoint never refers to rows
//!   or frames that are not on disk) and [`Streams::fail`] when a step fails (the
//!   records up to it stay on disk; a failing sync is added to the error).

use crate::io::appended::{Appended, Layout};
use crate::io::trajectory::Trajectory;
use crate::system::System;
use anyhow::Context;
use std::path::Path;

/// Where a run's streams go and how often they are written.
#[derive(Clone, Copy, Debug)]
pub struct StreamSpec<'a> {
    /// The series file.
    pub series: &'a Path,
    /// Its interval in steps.
    pub every: u64,
    /// Its layout.
    pub layout: &'a Layout,
    /// The dump file.
    pub dump: &'a Path,
    /// The dump's interval in steps (0: no dump).
    pub dump_every: u64,
    /// The time step the dump's frames are timed with (`ITEM: TIME`; MD), or
    /// `None` (QS).
    pub dump_dt: Option<f64>,
}

/// A run's open streams (module doc).
pub struct Streams {
    /// The series.
    pub series: Appended,
    /// The dump, if the run writes one.
    pub dump: Option<Trajectory>,
}

impl Streams {
    /// The streams of a fresh run starting at `step` in state `sys`.
    pub fn create(spec: &StreamSpec, sys: &System, step: u64) -> anyhow::Result<Self> {
        let series = Appended::create(spec.series, spec.every, spec.layout)?;
        let dump = match spec.dump_every {
            0 => None,
            k => {
                let mut t = Trajectory::create(spec.dump, k, spec.dump_dt)?;
                t.record(sys, step)?;
                Some(t)
            }
        };
        Ok(Self { series, dump })
    }

    /// The streams of a run of `n` particles resumed from `checkpoint` at `step`.
    pub fn resume(
        spec: &StreamSpec,
        n: usize,
        step: u64,
        checkpoint: &Path,
    ) -> anyhow::Result<Self> {
        if spec.dump_every == 0 && spec.dump.exists() {
            anyhow::bail!(
                "{} exists: resume this run with the --dump-every it was started with",
                spec.dump.display()
            );
        }
        let context = || format!("cannot resume from {} (step {step})", checkpoint.display());
        let series =
            Appended::resume(spec.series, spec.every, spec.layout, step).with_context(context)?;
        let dump = match spec.dump_every {
            0 => None,
            k => Some(
                Trajectory::resume(spec.dump, k, n, step, spec.dump_dt).with_context(context)?,
            ),
        };
        Ok(Self { series, dump })
    }

    /// Appends the dump's frame of `step` if it is due; `sys` builds the state
    /// only then (for MD a copy out of the engine's slot order: building it at
    /// every step made the MD loop 1.4–2× slower without a dump).
    pub fn record_frame(&mut self, step: u64, sys: impl FnOnce() -> System) -> anyhow::Result<()> {
        if let Some(t) = self.dump.as_mut().filter(|t| t.due(step)) {
            t.record(&sys(), step)?;
        }
        Ok(())
    }

    /// Flushes and fsyncs every stream.
    pub fn sync(&mut self) -> anyhow::Result<()> {
        self.series.sync()?;
        if let Some(t) = self.dump.as_mut() {
            t.sync()?;
        }
        Ok(())
    }

    /// `e`, the error of a failed step, after syncing the streams (so the
    /// records up to that step stay on disk); a failing sync is added to it.
    pub fn fail(&mut self, e: anyhow::Error) -> anyhow::Error {
        match self.sync() {
            Ok(()) => e,
            Err(s) => e.context(format!("also, syncing the streamed outputs failed: {s:#}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_is_built_only_when_it_is_due() {
        // Building the state is the expensive part for MD (a copy out of the
        // engine's slot order): `record_frame` must not do it on other steps.
        let dir = tempfile::tempdir().unwrap();
        let (series, dump) = (dir.path().join("s.csv"), dir.path().join("t.dump"));
        let layout = Layout::csv("series", "step", 0, &[crate::io::appended::Column::Count]);
        let sys = System::bidisperse(4, 0.5, 1).unwrap();
        for dump_every in [0, 5] {
            let spec = StreamSpec {
                series: &series,
                every: 1,
                layout: &layout,
                dump: &dump,
                dump_every,
                dump_dt: Some(0.1),
            };
            let mut s = Streams::create(&spec, &sys, 0).unwrap();
            let mut built = Vec::new();
            for step in 1..=12 {
                s.record_frame(step, || {
                    built.push(step);
                    sys.clone()
                })
                .unwrap();
            }
            let want: Vec<u64> = if dump_every == 0 { vec![] } else { vec![5, 10] };
            assert_eq!(built, want, "dump_every = {dump_every}");
            let _ = std::fs::remove_file(&dump);
        }
    }
}
