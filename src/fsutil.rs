//! File-system helpers shared by every writer: atomic replacement (temp file
//! in the same directory + fsync + rename) and up-front writability checks,
//! so that a failed or interrupted run never leaves a corrupt or partial file.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The temporary sibling `write_atomic` writes before renaming.
fn temp_sibling(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = format!(".{name}.tmp-{}", std::process::id());
    path.with_file_name(tmp)
}

fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Writes a file atomically: `fill` writes into a temporary file next to
/// `path`, which is flushed to disk and renamed over `path` only if `fill`
/// succeeded. On any error the temporary file is removed and `path` is left
/// as it was.
pub fn write_atomic<F>(path: &Path, fill: F) -> io::Result<()>
where
    F: FnOnce(&Path) -> io::Result<()>,
{
    let tmp = temp_sibling(path);
    let result = fill(&tmp).and_then(|()| {
        File::open(&tmp)?.sync_all()?;
        fs::rename(&tmp, path)?;
        // Persist the rename itself.
        if let Ok(dir) = File::open(parent_dir(path)) {
            let _ = dir.sync_all();
        }
        Ok(())
    });
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// `write_atomic` for a byte buffer.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic(path, |tmp| {
        let mut f = File::create(tmp)?;
        f.write_all(bytes)?;
        f.flush()
    })
}

/// The last `max` bytes of a file as text (lossy UTF-8), or "" if it cannot
/// be read: a log may be far larger than what a message should hold in memory.
pub fn read_tail(path: &Path, max: u64) -> String {
    use std::io::{Read, Seek, SeekFrom};
    let Ok(mut f) = File::open(path) else {
        return String::new();
    };
    let len = f.metadata().map_or(0, |m| m.len());
    if f.seek(SeekFrom::Start(len.saturating_sub(max))).is_err() {
        return String::new();
    }
    let mut bytes = Vec::new();
    let _ = f.take(max).read_to_end(&mut bytes);
    String::from_utf8_lossy(&bytes).into_owned()
}

/// Checks, before any rendering starts, that `path` can be written: its
/// directory exists and accepts a new file, and `path` is not a directory.
/// Leaves nothing behind.
pub fn check_writable(path: &Path) -> Result<(), String> {
    if path.is_dir() {
        return Err(format!("{} is a directory, not a file", path.display()));
    }
    let dir = parent_dir(path);
    if !dir.is_dir() {
        return Err(format!("directory {} does not exist", dir.display()));
    }
    let probe = temp_sibling(path);
    match OpenOptions::new().write(true).create_new(true).open(&probe) {
        Ok(_) => {
            let _ = fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(format!("cannot write in {}: {e}", dir.display())),
    }
}

/// Like [`check_writable`] for a directory that will be created if missing.
pub fn check_dir_writable(dir: &Path) -> Result<(), String> {
    if dir.exists() && !dir.is_dir() {
        return Err(format!("{} exists and is not a directory", dir.display()));
    }
    if !dir.exists() {
        let parent = parent_dir(dir);
        if !parent.is_dir() {
            return Err(format!("directory {} does not exist", parent.display()));
        }
        return check_writable(&parent.join(".ppm-drive-probe"));
    }
    check_writable(&dir.join(".ppm-drive-probe"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_fill_leaves_old_file_and_no_temp() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("out.bin");
        write_bytes_atomic(&p, b"first").unwrap();
        let err = write_atomic(&p, |tmp| {
            fs::write(tmp, b"half")?;
            Err(io::Error::other("disk full"))
        });
        assert!(err.is_err());
        assert_eq!(fs::read(&p).unwrap(), b"first");
        assert_eq!(fs::read_dir(d.path()).unwrap().count(), 1);
    }

    #[test]
    fn writability_checks() {
        let d = tempfile::tempdir().unwrap();
        assert!(check_writable(&d.path().join("a.exr")).is_ok());
        assert!(check_writable(&d.path().join("missing/a.exr")).is_err());
        assert!(check_writable(d.path()).is_err());
        assert!(check_dir_writable(&d.path().join("ckpt")).is_ok());
        assert_eq!(fs::read_dir(d.path()).unwrap().count(), 0);
    }
}
