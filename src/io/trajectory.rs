//! A run's trajectory as a LAMMPS text dump, appended frame by frame, that a
//! resumed run continues byte for byte.
//!
//! Contract:
//! - Frames are [`crate::io::dump::write_frame`]'s (`9 + N` lines each, `11 + N`
//!   with `ITEM: TIME` = step · dt first, as MD runs write them; triclinic
//!   bounding box, `id type x y z vx vy vz radius` in id order, floats in shortest
//!   round-trip form), at step 0 and every `every` steps ([`Trajectory::record`]
//!   ignores the other steps; [`Trajectory::due`] tells them apart), so `jamflow analyze` and LAMMPS's `read_dump` read
//!   them as they read LAMMPS's own dumps.
//! - The file is an [`crate::io::appended`] file (no header; a record is a frame
//!   of `9 + N` (`11 + N`) lines whose `ITEM: TIMESTEP` line is followed by its
//!   step): appended through a buffer,
//!   [`Trajectory::sync`]ed by a run before each checkpoint, so a checkpoint never
//!   refers to frames that are not on disk.
//! - [`Trajectory::resume`] reopens the dump of a run resumed at `step`: it keeps
//!   the frames of steps `0, K, 2K, … ≤ step`, checking that they are exactly
//!   these, in order, each complete (`9 + N` lines), and cuts everything after
//!   them (frames the interrupted run wrote after its last checkpoint). A dump
//!   that is missing, or lacks a kept frame, is an error naming the file and the
//!   frame: the frames cannot be regenerated. The resumed file is then
//!   byte-identical to that of an uninterrupted run.

use crate::error::{Error, Result};
use crate::io::appended::{Appended, Layout};
use crate::io::dump::write_frame;
use crate::system::System;
use std::path::Path;

/// An open trajectory dump (module doc).
pub struct Trajectory {
    file: Appended,
    frame: String,
    /// The time step: frames carry `ITEM: TIME` = step · dt (MD); `None`: no
    /// time (QS).
    dt: Option<f64>,
}

/// The frames of `n` particles: `ITEM: TIMESTEP`, then the step — after
/// `ITEM: TIME` and the time when `timed`.
fn layout(n: usize, timed: bool) -> Layout {
    Layout {
        what: "trajectory",
        record: "frame",
        header: None,
        lines: 9 + 2 * timed as u64 + n as u64,
        check: if timed {
            |j, text, step| match j {
                0 => text == "ITEM: TIME",
                2 => text == "ITEM: TIMESTEP",
                3 => text.parse::<u64>() == Ok(step),
                _ => true,
            }
        } else {
            |j, text, step| match j {
                0 => text == "ITEM: TIMESTEP",
                1 => text.parse::<u64>() == Ok(step),
                _ => true,
            }
        },
        first: 0,
        columns: &[],
    }
}

impl Trajectory {
    /// A new dump at `path` (an existing file is replaced) with a frame every
    /// `every ≥ 1` steps, timed with `dt` if given.
    pub fn create(path: &Path, every: u64, dt: Option<f64>) -> Result<Self> {
        let file = Appended::create(path, every, &layout(0, dt.is_some()))?;
        Ok(Self::open(file, dt))
    }

    fn open(file: Appended, dt: Option<f64>) -> Self {
        Self {
            file,
            frame: String::new(),
            dt,
        }
    }

    /// The dump at `path` of a run of `n` particles resumed at `step`, cut back
    /// to the frames of steps `≤ step` (module doc); `dt` as at its creation.
    pub fn resume(path: &Path, every: u64, n: usize, step: u64, dt: Option<f64>) -> Result<Self> {
        let file = Appended::resume(path, every, &layout(n, dt.is_some()), step).map_err(|e| {
            // Frames timed otherwise than this run's (an MD dump of a jamflow
            // before ITEM: TIME): say so rather than only which line differs.
            let mut head = [0u8; 11];
            let timed = std::fs::File::open(path)
                .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
                .ok()
                .map(|()| &head == b"ITEM: TIME\n");
            match timed {
                Some(t) if t != dt.is_some() => Error::Parse {
                    file: path.to_path_buf(),
                    line: 1,
                    field: "frame 1".into(),
                    reason: format!(
                        "the frames {} ITEM: TIME and this run's {}: the dump was written by another kind of run or another jamflow version and cannot be continued ({e})",
                        if t { "have" } else { "have no" },
                        if dt.is_some() { "do (MD)" } else { "do not (QS)" }
                    ),
                },
                _ => e,
            }
        })?;
        Ok(Self::open(file, dt))
    }

    /// Whether `step` gets a frame (a multiple of the interval): callers check it
    /// before building the frame's [`System`].
    pub fn due(&self, step: u64) -> bool {
        self.file.due(step)
    }

    /// Appends the frame of `sys` when `step` is [`Trajectory::due`].
    pub fn record(&mut self, sys: &System, step: u64) -> Result<()> {
        if !self.due(step) {
            return Ok(());
        }
        self.frame.clear();
        write_frame(
            &mut self.frame,
            sys,
            step,
            self.dt.map(|dt| step as f64 * dt),
        );
        self.file.append(self.frame.as_bytes())
    }

    /// Flushes the buffer and fsyncs the file.
    pub fn sync(&mut self) -> Result<()> {
        self.file.sync()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(sys: &System, steps: &[u64], dt: Option<f64>) -> String {
        let mut s = String::new();
        for &k in steps {
            write_frame(&mut s, sys, k, dt.map(|dt| k as f64 * dt));
        }
        s
    }

    #[test]
    fn resume_cuts_back_to_the_checkpoint_step() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("traj.dump");
        let sys = System::bidisperse(4, 0.6, 3).unwrap();
        let mut t = Trajectory::create(&path, 5, Some(0.1)).unwrap();
        for step in 0..=17 {
            t.record(&sys, step).unwrap();
        }
        t.sync().unwrap();
        drop(t);
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            frames(&sys, &[0, 5, 10, 15], Some(0.1))
        );
        // Resumed at step 12: the frame of 15 goes, 15 and 20 are written again.
        let mut t = Trajectory::resume(&path, 5, 4, 12, Some(0.1)).unwrap();
        for step in 13..=20 {
            t.record(&sys, step).unwrap();
        }
        t.sync().unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            frames(&sys, &[0, 5, 10, 15, 20], Some(0.1))
        );
    }

    #[test]
    fn resume_refuses_a_dump_without_the_kept_frames() {
        // The error of resuming the dump at `path` (every 5 steps) at step 7.
        let resume_err = |path: &Path, n: usize, dt: Option<f64>| {
            Trajectory::resume(path, 5, n, 7, dt)
                .err()
                .unwrap()
                .to_string()
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("traj.dump");
        let sys = System::bidisperse(4, 0.6, 3).unwrap();
        let missing = Trajectory::resume(&path, 5, 4, 12, None)
            .err()
            .unwrap()
            .to_string();
        assert!(missing.contains("traj.dump"), "{missing}");
        // A frame short of one line, and a frame of the wrong step.
        let text = frames(&sys, &[0, 5], None);
        let cut: String = text
            .lines()
            .take(9 + 4 + 12)
            .map(|l| format!("{l}\n"))
            .collect();
        std::fs::write(&path, cut).unwrap();
        let e = resume_err(&path, 4, None);
        assert!(e.contains("frame 2") && e.contains("ends inside"), "{e}");
        std::fs::write(&path, frames(&sys, &[0, 6], None)).unwrap();
        let e = resume_err(&path, 4, None);
        assert!(
            e.contains(":15:") && e.contains("step 5") && e.contains("`6`"),
            "{e}"
        );
        // The wrong number of particles shows as a frame that does not end right.
        std::fs::write(&path, frames(&sys, &[0, 5], None)).unwrap();
        let e = resume_err(&path, 3, None);
        assert!(e.contains("frame 2"), "{e}");
        // Frames without ITEM: TIME (QS, or an MD dump of an older jamflow) do
        // not resume as timed ones, and the other way round.
        std::fs::write(&path, frames(&sys, &[0, 5], None)).unwrap();
        let e = resume_err(&path, 4, Some(0.1));
        assert!(
            e.contains("frame 1") && e.contains(":1:") && e.contains("have no ITEM: TIME"),
            "{e}"
        );
        std::fs::write(&path, frames(&sys, &[0, 5], Some(0.1))).unwrap();
        assert!(Trajectory::resume(&path, 5, 4, 7, None).is_err());
        assert!(Trajectory::resume(&path, 5, 4, 7, Some(0.1)).is_ok());
    }
}
