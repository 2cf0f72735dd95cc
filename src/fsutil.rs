//! File-system helpers shared by every writer: atomic replacement (temp file
//! in the same directory + fsync + rename) and up-front writability checks,
//! so that a failed or interrupted run never leaves a corrupt or partial file.
//!
//! An output that is a symbolic link is written through to the file it
//! names (the link stays a link). An output that exists and is not a
//! regular file (a device such as `/dev/null`, a FIFO, a socket, a
//! directory) is refused: renaming a new file over it would replace it.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The temporary sibling `write_atomic` writes before renaming.
fn temp_sibling(path: &Path) -> PathBuf {
    let tmp = format!("{}{}", temp_prefix(path), std::process::id());
    path.with_file_name(tmp)
}

/// `.NAME.tmp-`: what the temporary siblings of `path` start with (then the
/// writer's pid).
fn temp_prefix(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    format!(".{name}.tmp-")
}

/// Removes what a killed writer left of its temporary sibling of `path`
/// (one whose pid no longer runs).
fn remove_stale_temps(path: &Path) {
    let prefix = temp_prefix(path);
    let Ok(entries) = fs::read_dir(parent_dir(path)) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = name
            .strip_prefix(&prefix)
            .and_then(|p| p.parse::<u32>().ok())
            && !crate::os::process_alive(pid)
        {
            let _ = fs::remove_file(e.path());
        }
    }
}

/// The prefix of a scratch directory of this process in the temporary
/// directory: `ppm-drive-KIND-PID-`; [`remove_stale_scratch`] finds those of
/// processes that are gone.
pub fn scratch_prefix(kind: &str) -> String {
    format!("ppm-drive-{kind}-{}-", std::process::id())
}

/// Removes the scratch directories that killed runs left in the temporary
/// directory (their pid no longer runs).
pub fn remove_stale_scratch() {
    let Ok(entries) = fs::read_dir(std::env::temp_dir()) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_prefix("ppm-drive-") else {
            continue;
        };
        // KIND-PID-random
        let pid = rest.split('-').nth(1).and_then(|p| p.parse::<u32>().ok());
        if let Some(pid) = pid
            && !crate::os::process_alive(pid)
            && e.file_type().is_ok_and(|t| t.is_dir())
        {
            let _ = fs::remove_dir_all(e.path());
        }
    }
}

fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Symbolic links followed at most, as the kernel does (ELOOP).
const MAX_LINKS: usize = 40;

/// The file `path` names once its symbolic links are followed (the path
/// itself if it is not a link, or does not exist).
pub fn resolve_links(path: &Path) -> io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = fs::read_link(&p)?;
                p = if target.is_absolute() {
                    target
                } else {
                    parent_dir(&p).join(target)
                };
            }
            _ => return Ok(p),
        }
    }
    Err(io::Error::other(format!(
        "{} is a loop of symbolic links",
        path.display()
    )))
}

/// A key that two paths share exactly when they name the same file, whether
/// or not it exists yet: symbolic links followed, the directory made
/// canonical. Falls back to the absolute path where that fails.
pub fn file_key(path: &Path) -> PathBuf {
    let p = resolve_links(path).unwrap_or_else(|_| path.to_path_buf());
    if let Ok(c) = fs::canonicalize(&p) {
        return c;
    }
    match (fs::canonicalize(parent_dir(&p)), p.file_name()) {
        (Ok(dir), Some(name)) => dir.join(name),
        _ => std::path::absolute(&p).unwrap_or(p),
    }
}

/// What an existing `path` is, if it is something other than a regular file.
fn not_regular(path: &Path) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    let t = fs::symlink_metadata(path).ok()?.file_type();
    if t.is_file() {
        None
    } else if t.is_dir() {
        Some("a directory")
    } else if t.is_char_device() {
        Some("a character device")
    } else if t.is_block_device() {
        Some("a block device")
    } else if t.is_fifo() {
        Some("a FIFO")
    } else if t.is_socket() {
        Some("a socket")
    } else {
        Some("not a regular file")
    }
}

/// The refusal for an output that exists and is not a regular file.
fn not_regular_error(path: &Path, what: &str) -> String {
    format!(
        "{} is {what}, not a regular file; ppm-drive writes its outputs as new files \
         renamed into place, which would replace it: name a regular file",
        path.display()
    )
}

/// Writes a file atomically: `fill` writes into a temporary file next to
/// `path` (or next to the file a symbolic link `path` names), which is
/// flushed to disk and renamed over it only if `fill` succeeded. On any
/// error the temporary file is removed and `path` is left as it was. An
/// existing `path` that is not a regular file is refused untouched.
pub fn write_atomic<F>(path: &Path, fill: F) -> io::Result<()>
where
    F: FnOnce(&Path) -> io::Result<()>,
{
    let target = resolve_links(path)?;
    if let Some(what) = not_regular(&target) {
        return Err(io::Error::other(not_regular_error(&target, what)));
    }
    let path = target.as_path();
    remove_stale_temps(path);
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
    let path = &resolve_links(path).map_err(|e| e.to_string())?;
    if path.is_dir() {
        return Err(format!("{} is a directory, not a file", path.display()));
    }
    if let Some(what) = not_regular(path) {
        return Err(not_regular_error(path, what));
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
    use std::os::unix::fs::FileTypeExt;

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

    /// Devices and FIFOs are refused (never replaced); a symbolic link is
    /// written through to its target and stays a link.
    #[test]
    fn special_files_are_refused_and_links_followed() {
        let d = tempfile::tempdir().unwrap();
        let fifo = d.path().join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo reads the NUL-terminated path we own.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
        assert!(check_writable(&fifo).unwrap_err().contains("is a FIFO"));
        let e = write_bytes_atomic(&fifo, b"x").unwrap_err().to_string();
        assert!(e.contains("is a FIFO"), "{e}");
        assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
        // Only checked, never written: this may run as root.
        assert!(
            check_writable(Path::new("/dev/null"))
                .unwrap_err()
                .contains("is a character device")
        );
        let real = d.path().join("real.exr");
        let link = d.path().join("link.exr");
        std::os::unix::fs::symlink("real.exr", &link).unwrap();
        assert!(check_writable(&link).is_ok());
        write_bytes_atomic(&link, b"through").unwrap();
        assert_eq!(fs::read(&real).unwrap(), b"through");
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        let to_fifo = d.path().join("to-fifo");
        std::os::unix::fs::symlink(&fifo, &to_fifo).unwrap();
        assert!(check_writable(&to_fifo).unwrap_err().contains("is a FIFO"));
        let looped = d.path().join("loop");
        std::os::unix::fs::symlink("loop", &looped).unwrap();
        assert!(
            check_writable(&looped)
                .unwrap_err()
                .contains("loop of symbolic links")
        );
    }

    /// A temporary file a killed writer left next to the target is removed
    /// by the next write; one of a live process is left alone.
    #[test]
    fn stale_temporary_siblings_are_removed() {
        let d = tempfile::tempdir().unwrap();
        let target = d.path().join("out.exr");
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = d.path().join(format!(".out.exr.tmp-{dead}"));
        let live = d.path().join(".out.exr.tmp-1");
        fs::write(&stale, b"").unwrap();
        fs::write(&live, b"").unwrap();
        write_bytes_atomic(&target, b"new").unwrap();
        assert!(!stale.exists() && live.exists());
        assert_eq!(fs::read(&target).unwrap(), b"new");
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
