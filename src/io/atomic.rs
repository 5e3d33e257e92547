//! Atomic file output: the content goes to a temporary file in the destination's
//! directory, is flushed and `fsync`ed, then renamed over the destination. A reader
//! sees the old file or the complete new one, never a partial one; a failed write
//! leaves no file behind. A process killed mid-write (SIGKILL, a second Ctrl-C)
//! leaves its temporary `.jamflow-*` file; [`remove_stale_temporaries`] clears
//! them when a run starts again in that directory. [`remove_durably`] deletes a
//! file so that the deletion too survives a crash (the directory is fsynced).
//! [`write_all_atomic`] lands several files as one output: all of them are
//! written and synced before the first rename, the last one (a completion
//! marker such as `summary.json`) is renamed last.

use crate::error::{Error, Result};
use std::path::Path;

/// Writes `bytes` to `path` atomically (write, sync, rename in the same directory).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |tmp| {
        std::fs::write(tmp, bytes).map_err(|e| Error::io(path, e))
    })
}

/// Atomic output through a producer that writes a file by path (e.g. an image
/// encoder): `produce` writes a temporary file in `path`'s directory that has
/// `path`'s extension; it is then synced, given mode 0644 and renamed to `path`.
/// On any error the temporary file is removed.
pub fn write_atomic_with(path: &Path, produce: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = staged(path, produce)?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// Writes `files` (path, content) as one output. Every file is written to a
/// temporary in its directory and synced first; a failure there (e.g. a full
/// disk) removes the temporaries and leaves every destination as it was. Then
/// the last file, the completion marker (e.g. `summary.json`), is removed
/// durably if it exists, the others are renamed into place in order, their
/// directories synced, and the last one is renamed last (and synced): it is
/// present only with every other file complete, also after a failed rename or a
/// crash.
pub fn write_all_atomic(files: &[(&Path, &[u8])]) -> Result<()> {
    let mut tmps = Vec::with_capacity(files.len());
    for (path, bytes) in files {
        tmps.push(staged(path, |tmp| {
            std::fs::write(tmp, bytes).map_err(|e| Error::io(path, e))
        })?);
    }
    let (Some((marker, _)), Some(marker_tmp)) = (files.last(), tmps.pop()) else {
        return Ok(());
    };
    remove_durably(marker)?;
    for (tmp, (path, _)) in tmps.into_iter().zip(files) {
        tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
        sync_dir(parent(path))?;
    }
    marker_tmp
        .persist(marker)
        .map_err(|e| Error::io(marker, e.error))?;
    sync_dir(parent(marker))
}

/// The directory of `path` (`.` for a bare file name).
fn parent(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Fsyncs the directory `dir` (its entries: renames and removals).
fn sync_dir(dir: &Path) -> Result<()> {
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| Error::io(dir, e))
}

/// The temporary file of [`write_atomic_with`], produced, synced and given mode
/// 0644, not yet renamed (dropped: removed).
fn staged(
    path: &Path,
    produce: impl FnOnce(&Path) -> Result<()>,
) -> Result<tempfile::NamedTempFile> {
    let dir = parent(path);
    let suffix = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = tempfile::Builder::new()
        .prefix(TEMP_PREFIX)
        .suffix(&suffix)
        .tempfile_in(dir)
        .map_err(|e| Error::io(dir, e))?;
    produce(tmp.path())?;
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(tmp.path())
        .map_err(|e| Error::io(path, e))?;
    file.sync_all().map_err(|e| Error::io(path, e))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        file.set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(|e| Error::io(path, e))?;
    }
    Ok(tmp)
}

/// Removes `path` if it exists (unlink, atomic) and fsyncs its directory, so the
/// removal is on disk before the caller goes on. Whether a file was removed.
pub fn remove_durably(path: &Path) -> Result<bool> {
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(Error::io(path, e)),
    }
    sync_dir(parent(path))?;
    Ok(true)
}

/// Prefix of the temporary files of [`write_atomic_with`].
const TEMP_PREFIX: &str = ".jamflow-";

/// Removes the temporary files a killed writer left in `dir` (one run per
/// directory: no other process may be writing there). A missing `dir` is fine.
pub fn remove_stale_temporaries(dir: &Path) -> Result<()> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(Error::io(dir, e)),
    };
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let stale = entry.file_name().to_string_lossy().starts_with(TEMP_PREFIX)
            && entry.file_type().is_ok_and(|t| t.is_file());
        if stale {
            let path = entry.path();
            std::fs::remove_file(&path).map_err(|e| Error::io(path, e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_temporaries_are_removed_and_results_kept() {
        let dir = tempfile::tempdir().unwrap();
        let keep = dir.path().join("summary.json");
        write_atomic(&keep, b"{}").unwrap();
        let stale = dir.path().join(".jamflow-abc123.csv");
        std::fs::write(&stale, b"partial").unwrap();
        remove_stale_temporaries(dir.path()).unwrap();
        assert!(!stale.exists() && keep.exists());
        remove_stale_temporaries(&dir.path().join("missing")).unwrap();
    }

    #[test]
    fn writes_and_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temporary left"
        );
    }

    #[test]
    fn remove_durably_removes_once() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("summary.json");
        write_atomic(&p, b"{}").unwrap();
        assert!(remove_durably(&p).unwrap());
        assert!(!p.exists());
        assert!(!remove_durably(&p).unwrap());
    }

    #[test]
    fn write_all_atomic_lands_all_or_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let (a, marker) = (dir.path().join("a.csv"), dir.path().join("summary.json"));
        write_atomic(&a, b"old").unwrap();
        write_atomic(&marker, b"old").unwrap();
        // The marker's temporary cannot be made (missing directory): nothing lands.
        let bad = dir.path().join("missing").join("summary.json");
        let e = write_all_atomic(&[(&a, b"new"), (&bad, b"new")]).unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            2,
            "no temporary left"
        );
        // A marker that cannot be replaced (a directory): refused before any rename.
        std::fs::remove_file(&marker).unwrap();
        std::fs::create_dir(&marker).unwrap();
        write_all_atomic(&[(&a, b"new"), (&marker, b"new")]).unwrap_err();
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        std::fs::remove_dir(&marker).unwrap();
        write_all_atomic(&[(&a, b"new"), (&marker, b"done")]).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"new");
        assert_eq!(std::fs::read(&marker).unwrap(), b"done");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn missing_directory_is_an_error() {
        let e = write_atomic(Path::new("/nonexistent-dir-jamflow/x"), b"x").unwrap_err();
        assert!(e.to_string().contains("nonexistent-dir-jamflow"));
    }
}
