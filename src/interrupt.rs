//! Graceful interruption of long runs (Ctrl-C, `kill`, a batch system's SIGTERM).
//!
//! Contract:
//! - [`install`] (called by the `jamflow` commands whose loops poll the flag:
//!   `md`, `qs`, `flowcurve`, `reproduce`) makes the first SIGINT,
//!   SIGTERM, SIGQUIT or SIGHUP set a process-wide flag instead of killing the
//!   process; a second one ends the process at once with exit status 130 (for a
//!   run that is stuck in its shutdown). SIGHUP (the terminal of a long run
//!   closing) is routed only when the process did not start with it ignored:
//!   under `nohup` a hang-up still changes nothing.
//! - Long loops (MD steps, QS steps) poll [`requested`] once per step; when it is
//!   set they write their checkpoint (and the outputs that go with it) and return
//!   [`Interrupted`], which the binary reports with exit status 130. `--resume`
//!   then continues bit for bit, as from any checkpoint. A study (`reproduce`)
//!   stops every running job this way and keeps its finished jobs.
//! - Without [`install`] (the library in tests, other programs) [`requested`] is
//!   always false: signals keep their default action.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// Exit status of an interrupted run (128 + SIGINT, the shell convention).
pub const EXIT_STATUS: u8 = 130;

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// Routes the termination signals to the flag (first signal) and to an immediate
/// exit (second signal). Idempotent.
pub fn install() -> std::io::Result<()> {
    if FLAG.get().is_some() {
        return Ok(());
    }
    let flag = Arc::new(AtomicBool::new(false));
    let mut signals = signal_hook::consts::TERM_SIGNALS.to_vec();
    if !ignored(signal_hook::consts::SIGHUP)? {
        signals.push(signal_hook::consts::SIGHUP);
    }
    for &sig in &signals {
        // The shutdown must be registered first: it fires only once the flag is
        // already set, i.e. on the second signal.
        signal_hook::flag::register_conditional_shutdown(sig, EXIT_STATUS as i32, flag.clone())?;
        signal_hook::flag::register(sig, flag.clone())?;
    }
    let _ = FLAG.set(flag);
    Ok(())
}

/// True if `sig`'s disposition is "ignore" (what `nohup` sets for SIGHUP).
fn ignored(sig: i32) -> std::io::Result<bool> {
    // SAFETY: with a null new action, sigaction(2) only writes the current
    // disposition into `old`, a zero-initialised plain C struct.
    let mut old: libc::sigaction = unsafe { std::mem::zeroed() };
    if unsafe { libc::sigaction(sig, std::ptr::null(), &mut old) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(old.sa_sigaction == libc::SIG_IGN)
}

/// True once a termination signal has arrived (never without [`install`]).
#[inline]
pub fn requested() -> bool {
    FLAG.get().is_some_and(|f| f.load(Ordering::Relaxed))
}

/// The error of a run stopped by a signal after writing its checkpoint.
#[derive(Debug, thiserror::Error)]
#[error("interrupted by a signal at step {step} of {total}; the checkpoint {checkpoint} holds that step")]
pub struct Interrupted {
    /// Steps done (the checkpoint's step).
    pub step: u64,
    /// Steps the run was asked for.
    pub total: u64,
    /// The checkpoint file.
    pub checkpoint: String,
}

/// True if `e` or one of its causes is [`Interrupted`].
pub fn is_interrupted(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.is::<Interrupted>())
}

/// Adds how to continue (`how`) to an [`Interrupted`] error; other errors pass
/// unchanged. Each command says it its own way (`md`: `--resume`; `reproduce`:
/// the same command again).
pub fn with_hint(e: anyhow::Error, how: &str) -> anyhow::Error {
    if is_interrupted(&e) {
        e.context(format!("stopped early by a signal ({how})"))
    } else {
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_is_requested_without_a_signal() {
        assert!(!requested());
        let e = Interrupted {
            step: 3,
            total: 10,
            checkpoint: "run/checkpoint.bin".into(),
        };
        let msg = e.to_string();
        assert!(msg.contains("step 3 of 10"), "{msg}");
        let hinted = format!("{:#}", with_hint(e.into(), "rerun with --resume"));
        assert!(
            hinted.starts_with("stopped early by a signal (rerun with --resume): interrupted"),
            "{hinted}"
        );
        let other = format!("{:#}", with_hint(anyhow::anyhow!("disk full"), "rerun"));
        assert_eq!(other, "disk full");
    }
}
