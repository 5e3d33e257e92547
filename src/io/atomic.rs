//! Atomic file output: the content goes to a temporary file in the destination's
//! directory, is flushed and `fsync`ed, then renamed over the destination. A reader
//! sees the old file or the complete new one, never a partial one; a failed write
//! leaves no file behind. A process killed mid-write (SIGKILL, a second Ctrl-C)
//! leaves its temporary `.jamflow-*` file; [`remove_stale_temporaries`] clears
//! them when a run starts again in that directory. [`remove_durably`] deletes a
//! file so that the deletion too survives a crash (the directory is fsynced).
//!
//! A set of files that belong together (an export bundle, `analyze`'s outputs)
//! is written all or nothing by [`write_atomic_all`]: every file is staged as a
//! synced temporary first (where a full disk or a write error shows), and only
//! when all are staged are they renamed into place, the last one last (a
//! completion marker such as `summary.json`: an old copy is removed first, so
//! its presence means every other file is complete); on any failure the
//! temporaries, the files this call added and the directories it created are
//! removed again.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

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
    let tmp = stage(path, produce)?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// The directory a file `path` lives in (`.` for a bare name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The temporary file of [`write_atomic_with`] for `path`, written by
/// `produce`, synced and given mode 0644, not yet renamed (dropping it removes
/// it).
fn stage(
    path: &Path,
    produce: impl FnOnce(&Path) -> Result<()>,
) -> Result<tempfile::NamedTempFile> {
    let dir = parent_dir(path);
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

/// Writes `files` (`(name, bytes)`, names relative to `dir`) into `dir`, which is
/// created if missing, all or nothing; returns the paths written, in order.
///
/// Refused before anything is written when a name is taken by a directory.
/// Then every file is staged ([`write_atomic`]'s temporary, synced) and only
/// when all are staged renamed into place, in order, after an existing copy of
/// the last file (the completion marker) was removed durably, and the
/// directory synced; so a full disk or a write error
/// leaves `dir` as it was: the temporaries are removed, and so are the
/// directories this call created. Other files in an existing `dir` are kept,
/// files of the same names replaced. A rename failing after the staging
/// (an I/O error; renames within a directory need no space) removes the files
/// this call added; the error names any it had already replaced.
pub fn write_atomic_all(dir: &Path, files: &[(&str, &[u8])]) -> Result<Vec<PathBuf>> {
    // The topmost directory this call creates, removed again on failure.
    let created = dir
        .ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
        .last()
        .map(Path::to_path_buf);
    let r = std::fs::create_dir_all(dir)
        .map_err(|e| Error::io(dir, e))
        .and_then(|()| stage_and_rename(dir, files));
    if let (Err(_), Some(top)) = (&r, created) {
        // Only empty directories are removed: what failed left none of its files.
        for d in dir.ancestors() {
            if std::fs::remove_dir(d).is_err() || d == top {
                break;
            }
        }
    }
    r
}

/// [`write_atomic_all`] into the existing directory `dir`.
fn stage_and_rename(dir: &Path, files: &[(&str, &[u8])]) -> Result<Vec<PathBuf>> {
    let targets: Vec<PathBuf> = files.iter().map(|(name, _)| dir.join(name)).collect();
    let mut existed = Vec::with_capacity(targets.len());
    for p in &targets {
        match std::fs::symlink_metadata(p) {
            Ok(m) if m.is_dir() => {
                return Err(Error::io(
                    p,
                    std::io::Error::other("a directory has this name; the file cannot replace it"),
                ))
            }
            Ok(_) => existed.push(true),
            Err(_) => existed.push(false),
        }
    }
    let mut staged = Vec::with_capacity(files.len());
    for ((_, bytes), p) in files.iter().zip(&targets) {
        staged.push(stage(p, |tmp| {
            std::fs::write(tmp, bytes).map_err(|e| Error::io(p, e))
        })?);
    }
    if let Some(marker) = targets.last() {
        if remove_durably(marker)? {
            *existed.last_mut().expect("one per target") = false;
        }
    }
    for (k, (tmp, p)) in staged.into_iter().zip(&targets).enumerate() {
        if let Err(e) = tmp.persist(p) {
            let mut replaced = Vec::new();
            for (q, &old) in targets[..k].iter().zip(&existed) {
                if old {
                    replaced.push(q.display().to_string());
                } else {
                    let _ = std::fs::remove_file(q);
                }
            }
            let mut err = e.error;
            if !replaced.is_empty() {
                err = std::io::Error::new(
                    err.kind(),
                    format!("{err} (already replaced: {})", replaced.join(", ")),
                );
            }
            return Err(Error::io(p, err));
        }
    }
    sync_dir(dir)?;
    Ok(targets)
}

/// Removes `path` if it exists (unlink, atomic) and fsyncs its directory, so the
/// removal is on disk before the caller goes on. Whether a file was removed.
pub fn remove_durably(path: &Path) -> Result<bool> {
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(Error::io(path, e)),
    }
    sync_dir(parent_dir(path))?;
    Ok(true)
}

/// Fsyncs the directory `dir` (its entries: renames and removals).
fn sync_dir(dir: &Path) -> Result<()> {
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| Error::io(dir, e))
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

    /// Names in `dir`, sorted.
    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_set_is_written_all_or_nothing() {
        let root = tempfile::tempdir().unwrap();
        // Into a new nested directory: every file, no temporary.
        let dir = root.path().join("new/bundle");
        let files: [(&str, &[u8]); 3] = [("a.txt", b"a"), ("b.data", b"b"), ("c", b"c")];
        let written = write_atomic_all(&dir, &files).unwrap();
        assert_eq!(
            written,
            vec![dir.join("a.txt"), dir.join("b.data"), dir.join("c")]
        );
        assert_eq!(names(&dir), ["a.txt", "b.data", "c"]);
        assert_eq!(std::fs::read(dir.join("b.data")).unwrap(), b"b");

        // A directory in the way of the last file: refused before any file is
        // written.
        let fresh = root.path().join("fresh/deeper");
        std::fs::create_dir_all(fresh.join("c")).unwrap();
        let e = write_atomic_all(&fresh, &files).unwrap_err().to_string();
        assert!(e.contains("deeper/c") && e.contains("directory"), "{e}");
        assert_eq!(names(&fresh), ["c"]);
        // A file that cannot be staged after another was (here: its
        // subdirectory is missing; a full disk fails at the same point): the
        // staged temporary is removed, and so are the created directories.
        let nested = root.path().join("other/one");
        let blocked = [("x", &b"x"[..]), ("sub/y", &b"y"[..])];
        let e = write_atomic_all(&nested, &blocked).unwrap_err().to_string();
        assert!(e.contains("one/sub"), "{e}");
        assert!(
            !root.path().join("other").exists(),
            "created directories removed"
        );

        // An existing directory keeps its other files and, after a failure,
        // its old contents; a success replaces the files of the same names.
        std::fs::write(dir.join("keep.log"), b"mine").unwrap();
        let again: [(&str, &[u8]); 2] = [("a.txt", b"A"), ("sub/z", b"z")];
        write_atomic_all(&dir, &again).unwrap_err();
        assert_eq!(names(&dir), ["a.txt", "b.data", "c", "keep.log"]);
        assert_eq!(std::fs::read(dir.join("a.txt")).unwrap(), b"a");
        write_atomic_all(&dir, &[("a.txt", b"A2")]).unwrap();
        assert_eq!(names(&dir), ["a.txt", "b.data", "c", "keep.log"]);
        assert_eq!(std::fs::read(dir.join("a.txt")).unwrap(), b"A2");
        assert_eq!(std::fs::read(dir.join("keep.log")).unwrap(), b"mine");
    }

    #[test]
    fn missing_directory_is_an_error() {
        let e = write_atomic(Path::new("/nonexistent-dir-jamflow/x"), b"x").unwrap_err();
        assert!(e.to_string().contains("nonexistent-dir-jamflow"));
    }
}
