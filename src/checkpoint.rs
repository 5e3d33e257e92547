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
//! - Encoding: a magic tag and a format version, then the body, serialised with
//!   `postcard` (compact, deterministic, `f64` stored bit for bit).
//! - [`save`] writes atomically ([`crate::io::atomic::write_atomic`]: temporary file
//!   in the same directory, `fsync`, rename): a crash leaves the previous
//!   checkpoint intact. [`load`] validates the tag, the version and the state.

use crate::dynamics::{Md, MdState};
use crate::error::{Error, Result};
use crate::observe::Observer;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Magic tag at the start of every checkpoint file.
pub const MAGIC: [u8; 8] = *b"JAMFLOWC";
/// Format version; bump on any change of the serialised types.
pub const VERSION: u32 = 2;

/// A saved run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub state: MdState,
    pub observer: Observer,
    /// Free-form caller data (e.g. the command line as JSON).
    pub extra: String,
}

#[derive(Serialize, Deserialize)]
struct Envelope {
    magic: [u8; 8],
    version: u32,
    body: Checkpoint,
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

    /// Serialises to bytes (tag, version, postcard body).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        #[derive(Serialize)]
        struct EnvelopeRef<'a> {
            magic: [u8; 8],
            version: u32,
            body: &'a Checkpoint,
        }
        postcard::to_stdvec(&EnvelopeRef {
            magic: MAGIC,
            version: VERSION,
            body: self,
        })
        .map_err(|e| Error::param("checkpoint", "state", format!("cannot be serialised: {e}")))
    }

    /// Parses bytes written by [`Checkpoint::to_bytes`]; `origin` names the source
    /// in errors.
    pub fn from_bytes(bytes: &[u8], origin: &Path) -> Result<Self> {
        let bad = |reason: String| Error::Parse {
            file: origin.to_path_buf(),
            line: 0,
            field: "checkpoint".into(),
            reason,
        };
        if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
            return Err(bad("not a jamflow checkpoint (bad magic tag)".into()));
        }
        let env: Envelope =
            postcard::from_bytes(bytes).map_err(|e| bad(format!("corrupt checkpoint: {e}")))?;
        if env.version != VERSION {
            return Err(bad(format!(
                "checkpoint format version {} (this build reads {VERSION})",
                env.version
            )));
        }
        Ok(env.body)
    }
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
    fn restart_is_bit_identical() {
        for diss in [
            Dissipation::Drag { zeta: 0.5, nu: 1.0 },
            Dissipation::Drag {
                zeta: 0.5,
                nu: 2.0 / 3.0,
            },
            Dissipation::Lf { zeta: 0.5 },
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
