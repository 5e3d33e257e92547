//! Checkpoint and restart of a sheared MD run.
//!
//! Contract:
//! - A [`Checkpoint`] holds everything a run's continuation depends on: the engine
//!   state ([`MdState`]: positions, velocities and forces in slot order, the
//!   slot → id map, the Verlet list with its displacements, strain origin, step,
//!   current sample, energy ledger), the [`Observer`] (block accumulators and
//!   histogram), and a caller-defined `extra` string (the CLI stores its
//!   arguments there). MD in jamflow draws no random numbers, so there is no RNG
//!   state to save. "Run 2n" and "run n, save, load, run n" give bit-identical
//!   states and summaries (tested below).
//! - Encoding ([`seal`] / [`unseal`], shared with the QS checkpoint of
//!   `jamflow qs`): a magic tag (8 bytes), the format version (`u32` LE), the body
//!   serialised with `postcard` (compact, deterministic, `f64` stored bit for
//!   bit), then the FNV-1a-64 ([`fnv1a`]) of everything before it (`u64` LE). A
//!   file whose checksum does not match is refused: FNV-1a changes its state
//!   bijectively with every byte, so any change confined to one byte (a flipped
//!   bit, a torn sector of one byte) is always caught, others with probability
//!   `1 − 2⁻⁶⁴`.
//! - [`save`] writes atomically ([`crate::io::atomic::write_atomic`]: temporary file
//!   in the same directory, `fsync`, rename): a crash leaves the previous
//!   checkpoint intact. [`load`] validates the tag, the version and the state.
//! - Run directories of `md` and `qs` (the one place of these rules):
//!   [`prepare_run_dir`] refuses a fresh run over an existing one (a
//!   `checkpoint.bin` or `summary.json`), otherwise removes what an earlier run
//!   that failed or was killed before its first checkpoint left
//!   ([`RUN_OUTPUTS`]: a blow-up's `last_good.data` and `timeseries.csv`, a
//!   `traj.dump` the new run might not write), and clears a killed writer's
//!   temporaries; [`mark_unfinished`] removes a resumed run's `summary.json`
//!   (its presence marks a finished run) and a stale `last_good.data` once the
//!   resume has been checked, before the first step; [`run_file_in`] tells a
//!   run directory, finished or not, by the files only a run writes there
//!   ([`RUN_FILES`]), for the writers of other outputs (`jamflow analyze`),
//!   which refuse it.

use crate::dynamics::{Md, MdState};
use crate::error::{Error, Result};
use crate::observe::Observer;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Magic tag at the start of every checkpoint file.
pub const MAGIC: [u8; 8] = *b"JAMFLOWC";
/// Format version; bump on any change of the serialised types (3: checksum;
/// 4: the P(Δ_y) histogram in blocks; 5: the LF damping gap, in the parameters
/// and the pair list). Older versions are refused, naming both.
pub const VERSION: u32 = 5;

/// A saved run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub state: MdState,
    pub observer: Observer,
    /// Free-form caller data (e.g. the command line as JSON).
    pub extra: String,
}

impl Checkpoint {
    /// Captures the current run.
    pub fn capture(md: &Md, observer: &Observer, extra: impl Into<String>) -> Self {
        Self {
            state: md.state().clone(),
            observer: observer.clone(),
            extra: extra.into(),
        }
    }

    /// Rebuilds the engine and the observer.
    pub fn restore(self) -> Result<(Md, Observer)> {
        Ok((Md::from_state(self.state)?, self.observer))
    }

    /// Serialises to bytes ([`seal`]ed postcard body).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let body = postcard::to_stdvec(self).map_err(|e| {
            Error::param("checkpoint", "state", format!("cannot be serialised: {e}"))
        })?;
        Ok(seal(&MAGIC, VERSION, &body))
    }

    /// Parses bytes written by [`Checkpoint::to_bytes`]; `origin` names the source
    /// in errors.
    pub fn from_bytes(bytes: &[u8], origin: &Path) -> Result<Self> {
        let body = unseal(bytes, &MAGIC, VERSION, "MD", origin)?;
        postcard::from_bytes(body)
            .map_err(|e| corrupt(origin, format!("corrupt checkpoint body: {e}")))
    }
}

/// FNV-1a, 64 bit (checkpoint checksums, configuration fingerprints).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// `magic ‖ version (u32 LE) ‖ body ‖ fnv1a(magic ‖ version ‖ body) (u64 LE)`.
pub fn seal(magic: &[u8; 8], version: u32, body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(20 + body.len());
    out.extend_from_slice(magic);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(body);
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// The body of a [`seal`]ed file after checking its tag, version and checksum;
/// `what` names the kind of checkpoint and `origin` the file in errors.
pub fn unseal<'a>(
    bytes: &'a [u8],
    magic: &[u8; 8],
    version: u32,
    what: &str,
    origin: &Path,
) -> Result<&'a [u8]> {
    unseal_versions(bytes, magic, &[version], what, origin).map(|(_, body)| body)
}

/// [`unseal`] for a reader of several format versions: accepts any of
/// `versions` and returns the file's version with its body.
pub fn unseal_versions<'a>(
    bytes: &'a [u8],
    magic: &[u8; 8],
    versions: &[u32],
    what: &str,
    origin: &Path,
) -> Result<(u32, &'a [u8])> {
    if bytes.len() < 20 || bytes[..8] != magic[..] {
        return Err(corrupt(
            origin,
            format!("not a jamflow {what} checkpoint (bad magic tag or too short)"),
        ));
    }
    let v = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if !versions.contains(&v) {
        let reads: Vec<String> = versions.iter().map(u32::to_string).collect();
        return Err(corrupt(
            origin,
            format!(
                "{what} checkpoint format version {v} (this build reads {})",
                reads.join(", ")
            ),
        ));
    }
    let (framed, sum) = bytes.split_at(bytes.len() - 8);
    if fnv1a(framed).to_le_bytes() != sum {
        return Err(corrupt(
            origin,
            "checksum mismatch: the file is damaged (truncated or altered); resume from \
             an intact copy or start the run again"
                .into(),
        ));
    }
    Ok((v, &framed[12..]))
}

fn corrupt(origin: &Path, reason: String) -> Error {
    Error::Parse {
        file: origin.to_path_buf(),
        line: 0,
        field: "checkpoint".into(),
        reason,
    }
}

/// The outputs an MD or QS run writes besides `checkpoint.bin` and
/// `summary.json` (whose presence refuses a fresh run): what a run that
/// failed or was killed before its first checkpoint can leave, among them
/// MD's `last_good.data` (written only by a blow-up) and `traj.dump` (only with
/// `--dump-every`), which a fresh run would not overwrite.
pub const RUN_OUTPUTS: [&str; 8] = [
    "timeseries.csv",
    "steps.csv",
    "traj.dump",
    "p_delta_y.csv",
    "p_delta_y_blocks.csv",
    "final.data",
    "last_good.data",
    "timing.json",
];

/// Prepares the output directory of an MD or QS run: a fresh run (`resume`
/// false) is refused where a run already left `checkpoint.bin` or
/// `summary.json` (nothing is overwritten; continue with `--resume` or use
/// another directory); otherwise it removes what an earlier run that failed or
/// was killed before its first checkpoint left ([`RUN_OUTPUTS`]: e.g. a blown-up
/// run's `last_good.data` and `timeseries.csv`), so that its directory ends
/// with this run's outputs only. The directory is created and the temporaries
/// of a killed writer are removed ([`crate::io::atomic::remove_stale_temporaries`]).
/// The run's own configuration file `config` is never removed (a run may start
/// from the `last_good.data` or `final.data` of its directory). Call it once
/// the run's parameters and configuration have been checked: a refused run
/// leaves the directory as it was.
pub fn prepare_run_dir(dir: &Path, resume: bool, config: &Path) -> Result<()> {
    if !resume {
        for f in ["checkpoint.bin", "summary.json"] {
            if dir.join(f).exists() {
                return Err(Error::param(
                    "-o",
                    dir.display(),
                    format!(
                        "already holds a run ({f}): continue it with --resume, or write to \
                         another directory"
                    ),
                ));
            }
        }
    }
    if !resume {
        let input = std::fs::canonicalize(config).ok();
        for f in RUN_OUTPUTS {
            let path = dir.join(f);
            if input.is_some() && std::fs::canonicalize(&path).ok() == input {
                continue;
            }
            crate::io::atomic::remove_durably(&path)?;
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    crate::io::atomic::remove_stale_temporaries(dir)
}

/// Files that only an MD or QS run writes in its directory, from its first
/// step (the streamed series) or its first checkpoint on: `checkpoint.bin`,
/// `timeseries.csv` (MD), `steps.csv` (QS).
pub const RUN_FILES: [&str; 3] = ["checkpoint.bin", "timeseries.csv", "steps.csv"];

/// The first of [`RUN_FILES`] that `dir` holds (`None`: not an MD or QS run's
/// directory, or no directory).
pub fn run_file_in(dir: &Path) -> Option<&'static str> {
    RUN_FILES.into_iter().find(|f| dir.join(f).exists())
}

/// Marks the directory of a resumed MD or QS run unfinished: removes its
/// `summary.json` durably ([`crate::io::atomic::remove_durably`]), so that a
/// finished run extended with a larger `--strain` or `--steps` is not taken for
/// finished (`reproduce` skips a job directory that has one) until it ends again,
/// and a `last_good.data` a blow-up left after the checkpoint (the resumed run
/// writes its own if it blows up; one that ends keeps no stale one). Call it
/// once the checkpoint and the streamed files have been checked, before the
/// first step: a refused resume leaves the directory as it was.
pub fn mark_unfinished(dir: &Path) -> Result<()> {
    for f in ["summary.json", "last_good.data"] {
        crate::io::atomic::remove_durably(&dir.join(f))?;
    }
    Ok(())
}

/// Writes `ckpt` to `path` atomically.
pub fn save(path: &Path, ckpt: &Checkpoint) -> Result<()> {
    crate::io::atomic::write_atomic(path, &ckpt.to_bytes()?)
}

/// Reads a checkpoint from `path`.
pub fn load(path: &Path) -> Result<Checkpoint> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    Checkpoint::from_bytes(&bytes, path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::{set_streaming_velocities, Dissipation, MdParams};
    use crate::minimize::Fire;
    use crate::observe::ObserveConfig;
    use crate::system::System;

    fn start(dissipation: Dissipation) -> (Md, Observer) {
        let mut sys = System::bidisperse(96, 0.82, 21).unwrap();
        crate::quench::quench(&mut sys, &Fire::default()).unwrap();
        let rate = 2e-3;
        set_streaming_velocities(&mut sys, rate, None);
        let mut p = MdParams::new(0.05, rate, dissipation);
        p.guard.snapshot_every = 100;
        let md = Md::new(sys, p).unwrap();
        let cfg = ObserveConfig {
            transient_strain: 0.1,
            every: 5,
            ..Default::default()
        };
        let obs = Observer::new(cfg, md.strain()).unwrap();
        (md, obs)
    }

    fn advance(md: &mut Md, obs: &mut Observer, steps: u64) {
        for _ in 0..steps {
            md.step().unwrap();
            obs.observe(md);
        }
    }

    #[test]
    fn a_reader_of_several_versions_names_them_all_when_it_refuses_one() {
        let origin = Path::new("c.bin");
        let magic = *b"JAMFLOWT";
        for v in [4u32, 5] {
            let sealed = seal(&magic, v, b"body");
            let (got, body) = unseal_versions(&sealed, &magic, &[4, 5], "T", origin).unwrap();
            assert_eq!((got, body), (v, &b"body"[..]));
        }
        let old = seal(&magic, 3, b"body");
        let e = unseal_versions(&old, &magic, &[4, 5], "T", origin)
            .unwrap_err()
            .to_string();
        assert!(e.contains("version 3 (this build reads 4, 5)"), "{e}");
        assert!(unseal(&seal(&magic, 5, b"x"), &magic, 4, "T", origin).is_err());
    }

    #[test]
    fn restart_is_bit_identical() {
        for diss in [
            Dissipation::Drag { zeta: 0.5, nu: 1.0 },
            Dissipation::Drag {
                zeta: 0.5,
                nu: 2.0 / 3.0,
            },
            Dissipation::lf(0.5),
            Dissipation::Lf {
                zeta: 0.5,
                gap: 0.1,
            },
        ] {
            let n = 1500; // 2n steps reach strain 0.3 at γ̇ dt = 1e-4: many rebuilds, steady averages
            let (mut a, mut oa) = start(diss);
            advance(&mut a, &mut oa, 2 * n);

            let (mut b, mut ob) = start(diss);
            advance(&mut b, &mut ob, n);
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("run.ckpt");
            save(&path, &Checkpoint::capture(&b, &ob, "args")).unwrap();
            drop((b, ob));
            let ck = load(&path).unwrap();
            assert_eq!(ck.extra, "args");
            let (mut b, mut ob) = ck.restore().unwrap();
            advance(&mut b, &mut ob, n);

            assert_eq!(a.state(), b.state(), "{diss:?}: engine state");
            assert_eq!(oa, ob, "{diss:?}: observer");
            let (sa, sb) = (oa.summary(&a), ob.summary(&b));
            assert_eq!(
                serde_json::to_string(&sa).unwrap(),
                serde_json::to_string(&sb).unwrap()
            );
            assert!(a.list_builds() > 3, "the test must cross list rebuilds");
            assert!(oa.steady());
        }
    }

    #[test]
    fn corrupt_or_foreign_files_are_refused() {
        let (md, obs) = start(Dissipation::None);
        let bytes = Checkpoint::capture(&md, &obs, "").to_bytes().unwrap();
        let p = Path::new("x.ckpt");
        assert!(Checkpoint::from_bytes(&bytes, p).is_ok());
        assert!(Checkpoint::from_bytes(b"hello world", p).is_err());
        assert!(Checkpoint::from_bytes(&bytes[..bytes.len() / 2], p).is_err());
        let mut v = bytes.clone();
        v[8] = 99; // version
        let e = Checkpoint::from_bytes(&v, p).unwrap_err().to_string();
        assert!(e.contains("version"), "{e}");
    }
}
