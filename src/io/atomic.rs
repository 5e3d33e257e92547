//! Atomic file output: the content goes to a temporary file in the destination's
//! directory, is flushed and `fsync`ed, then renamed over the destination. A reader
//! sees the old file or the complete new one, never a partial one; a failed write
//! leaves no file behind.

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
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let suffix = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = tempfile::Builder::new()
        .prefix(".jamflow-")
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
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn missing_directory_is_an_error() {
        let e = write_atomic(Path::new("/nonexistent-dir-jamflow/x"), b"x").unwrap_err();
        assert!(e.to_string().contains("nonexistent-dir-jamflow"));
    }
}
