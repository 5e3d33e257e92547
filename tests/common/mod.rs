//! Shared helpers for the integration tests: locating the external reference tools
//! (LAMMPS, Python with ASE) and reporting a missing tool, running `jamflow` with
//! a standard output it cannot write, plus the static golden reference readers
//! and comparison ([`static_ref`]).
//!
//! Conventions (also followed by `reference/regen_static.py`):
//! - LAMMPS binary: `$JAMFLOW_LMP`, else `lmp` on `PATH`.
//! - Python with ASE: `$JAMFLOW_PYTHON`, else `<repo>/.venv/bin/python`
//!   (created by `bash reference/setup.sh`).
//! - A missing tool makes a live test fail when `CI` is set to a non-empty value,
//!   and otherwise skip *visibly*: the `SKIPPED: …` line goes to the process's
//!   stderr directly (not captured by the test harness) and through `eprintln!`
//!   (shown with `--nocapture` and in failure output).
#![allow(dead_code)]

pub mod static_ref;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// Repository root (the crate's manifest directory).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The external tools a live test needs.
#[derive(Clone, Debug)]
pub struct Tools {
    /// LAMMPS executable.
    pub lmp: PathBuf,
    /// Python interpreter that can `import ase`.
    pub python: PathBuf,
}

/// Searches `PATH` for an executable named `name`.
fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| is_executable(p))
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::metadata(p)
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

fn env_nonempty(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|v| !v.is_empty())
}

/// The LAMMPS binary (`$JAMFLOW_LMP` or `lmp` on `PATH`), or why it is missing.
pub fn find_lmp() -> Result<PathBuf, String> {
    if let Some(p) = env_nonempty("JAMFLOW_LMP") {
        let p = PathBuf::from(p);
        let resolved = if p.components().count() == 1 {
            which(&p.to_string_lossy())
        } else {
            Some(p.clone()).filter(|p| is_executable(p))
        };
        return resolved.ok_or_else(|| format!("JAMFLOW_LMP={} is not an executable", p.display()));
    }
    which("lmp").ok_or_else(|| "LAMMPS (`lmp`) is not on PATH and JAMFLOW_LMP is not set".into())
}

/// Python with ASE (`$JAMFLOW_PYTHON` or `<repo>/.venv/bin/python`), or why it is
/// missing.
pub fn find_python_with_ase() -> Result<PathBuf, String> {
    let (p, origin) = match env_nonempty("JAMFLOW_PYTHON") {
        Some(p) => (PathBuf::from(p), "JAMFLOW_PYTHON"),
        None => (repo_root().join(".venv/bin/python"), "the repository venv"),
    };
    let out = Command::new(&p)
        .args(["-c", "import ase, numpy; print(ase.__version__)"])
        .output();
    match out {
        Ok(o) if o.status.success() => Ok(p),
        Ok(o) => Err(format!(
            "{} ({origin}) cannot import ase: {}",
            p.display(),
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Err(e) => Err(format!("{} ({origin}) cannot be run: {e}", p.display())),
    }
}

/// Reports a missing tool: panics under CI, else prints a visible `SKIPPED:` line.
pub fn missing_tools(test: &str, problems: &[String]) {
    let what = format!(
        "{test}: {}. Install the reference tools with `bash reference/setup.sh` \
         (Debian's `lammps` package and ASE in <repo>/.venv), or point JAMFLOW_LMP / \
         JAMFLOW_PYTHON at them.",
        problems.join("; ")
    );
    if env_nonempty("CI").is_some() {
        panic!("MISSING REFERENCE TOOL (CI is set, so this fails instead of skipping): {what}");
    }
    let msg = format!("SKIPPED: {what}");
    let _ = writeln!(std::io::stderr(), "{msg}");
    eprintln!("{msg}");
}

/// Both tools, or `None` after [`missing_tools`] (which panics under CI).
pub fn require_tools(test: &str) -> Option<Tools> {
    let lmp = find_lmp();
    let python = find_python_with_ase();
    match (lmp, python) {
        (Ok(lmp), Ok(python)) => Some(Tools { lmp, python }),
        (l, p) => {
            let problems: Vec<String> = [l.err(), p.err()].into_iter().flatten().collect();
            missing_tools(test, &problems);
            None
        }
    }
}

/// Runs a command, panicking with its output if it fails; returns stdout.
pub fn run_ok(cmd: &mut Command) -> String {
    let shown = format!("{cmd:?}");
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {shown}: {e}"));
    if !out.status.success() {
        panic!(
            "command failed ({}): {shown}\n--- stdout\n{}\n--- stderr\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs `jamflow ARGS` with its standard output on `/dev/full` (every write
/// fails); `None`, with a visible `SKIPPED` line, where `/dev/full` is missing.
pub fn jamflow_to_dev_full(args: &[&str]) -> Option<Output> {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        eprintln!("SKIPPED: /dev/full is missing, the full-device half of this test did not run");
        return None;
    };
    let o = Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .args(args)
        .stdout(full)
        .output()
        .expect("run jamflow");
    Some(o)
}

/// Runs `jamflow ARGS` with its standard output a pipe whose reader is gone
/// before jamflow writes.
pub fn jamflow_to_closed_pipe(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run jamflow");
    drop(child.stdout.take());
    child.wait_with_output().expect("wait for jamflow")
}
