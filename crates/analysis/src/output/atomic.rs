//! Output files that are complete or absent: each is written to a temporary file beside
//! its target and renamed over it only when everything succeeded, so an error, a
//! Ctrl-C or a crash leaves an existing file as it was (never truncated, never a torn
//! last row). Renaming within one directory is atomic on POSIX file systems; the data is
//! synced first so that a crash right after the rename cannot leave an empty file.
//!
//! Temporary files are named `.{target file name}.{random}.tmp[.{extension}]` (the
//! extension is kept for writers that choose the format by it, like the PNG encoder).
//! They are deleted when dropped; [`remove_pending_files`] deletes those still open, for
//! an exit that skips destructors (a second Ctrl-C). A killed process can leave one
//! behind; it never replaces anything.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporary files not yet committed or dropped.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn pending() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    // A panic while the list was held cannot leave it inconsistent (push and retain only).
    PENDING.lock().unwrap_or_else(|e| e.into_inner())
}

fn forget(path: &Path) {
    pending().retain(|p| p != path);
}

/// Deletes every temporary file that is still open, for an immediate exit (a second
/// Ctrl-C calls `std::process::exit`, which runs no destructors). Targets are never
/// touched.
pub fn remove_pending_files() {
    for p in pending().drain(..) {
        let _ = std::fs::remove_file(p);
    }
}

/// Why an output path cannot be used; the message names the path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot write {path}: {reason}")]
pub struct PathError {
    pub path: String,
    pub reason: String,
}

fn path_err(path: &Path, reason: impl Into<String>) -> PathError {
    PathError {
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

/// The absolute path that writing `path` replaces: the directory is resolved (it must
/// exist), and an existing symbolic link is followed, so that the link keeps pointing at
/// the new file and two spellings of one file compare equal. Checks nothing is opened.
pub fn resolve_target(path: &Path) -> Result<PathBuf, PathError> {
    let name = path
        .file_name()
        .ok_or_else(|| path_err(path, "the path names no file"))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(path_err(
            path,
            format!("directory {} does not exist", dir.display()),
        ));
    }
    let dir = dir
        .canonicalize()
        .map_err(|e| path_err(path, format!("cannot resolve {}: {e}", dir.display())))?;
    let target = dir.join(name);
    match std::fs::metadata(&target) {
        Ok(m) if m.is_dir() => Err(path_err(path, "it is a directory")),
        // A link to a regular file: replace the file it points at. A link to a device
        // (/dev/stdout → /proc/self/fd/1 → a pipe) cannot be resolved and is written in
        // place, see `AtomicFile::create`.
        Ok(m) if m.is_file() => Ok(target.canonicalize().unwrap_or(target)),
        _ => Ok(target),
    }
}

/// Resolves the named output paths and refuses two that are the same file (the later
/// one would silently replace the earlier). `outputs` are (option name, path); the
/// result is in the same order.
pub fn resolve_distinct(outputs: &[(&str, &Path)]) -> Result<Vec<PathBuf>, String> {
    let mut resolved: Vec<PathBuf> = Vec::with_capacity(outputs.len());
    for (i, (option, path)) in outputs.iter().enumerate() {
        let target = resolve_target(path).map_err(|e| format!("{option}: {e}"))?;
        if let Some(j) = resolved.iter().position(|r| *r == target) {
            return Err(format!(
                "{} and {option} name the same file {}: each output needs its own file",
                outputs[j].0,
                target.display()
            ));
        }
        debug_assert_eq!(resolved.len(), i);
        resolved.push(target);
    }
    Ok(resolved)
}

/// An output file under construction. Write through [`AtomicFile::file`]; [`commit`]
/// replaces the target; dropping it without committing deletes the temporary file and
/// leaves the target untouched.
///
/// [`commit`]: AtomicFile::commit
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    /// Always `Some` until `commit` takes it.
    inner: Option<Inner>,
}

#[derive(Debug)]
enum Inner {
    Temp(tempfile::NamedTempFile),
    /// An existing target that is not a regular file (a terminal, a pipe, /dev/null):
    /// it cannot be replaced by a rename, so it is written directly.
    Direct(File),
}

impl AtomicFile {
    /// Creates the temporary file beside `target` (see [`resolve_target`]). An existing
    /// target's permissions are carried over to the new file.
    pub fn create(target: &Path) -> Result<AtomicFile, PathError> {
        let resolved = resolve_target(target)?;
        let existing = std::fs::metadata(&resolved).ok();
        if let Some(m) = &existing
            && !m.is_file()
        {
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(&resolved)
                .map_err(|e| path_err(target, e.to_string()))?;
            return Ok(AtomicFile {
                target: resolved,
                inner: Some(Inner::Direct(f)),
            });
        }
        let name = resolved
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let suffix = match resolved.extension() {
            Some(ext) => format!(".tmp.{}", ext.to_string_lossy()),
            None => ".tmp".to_string(),
        };
        let dir = resolved.parent().unwrap_or(Path::new("."));
        let mut builder = tempfile::Builder::new();
        let prefix = format!(".{name}.");
        builder.prefix(&prefix).suffix(&suffix);
        if let Some(m) = &existing {
            builder.permissions(m.permissions());
        } else {
            // What File::create gives a new file: 0666 less the umask (tempfile's own
            // default is 0600, which would make every output private).
            #[cfg(unix)]
            builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
        }
        let temp = builder.tempfile_in(dir).map_err(|e| {
            path_err(
                target,
                format!("cannot create a file in {}: {e}", dir.display()),
            )
        })?;
        pending().push(temp.path().to_path_buf());
        Ok(AtomicFile {
            target: resolved,
            inner: Some(Inner::Temp(temp)),
        })
    }

    /// The file to write to (the temporary file).
    pub fn file(&self) -> &File {
        match self.inner.as_ref() {
            Some(Inner::Temp(t)) => t.as_file(),
            Some(Inner::Direct(f)) => f,
            None => unreachable!("only commit takes the file, and it consumes self"),
        }
    }

    /// Where the data is being written now (for writers that need a path, and tests).
    pub fn temp_path(&self) -> &Path {
        match self.inner.as_ref() {
            Some(Inner::Temp(t)) => t.path(),
            _ => &self.target,
        }
    }

    /// The file this replaces (absolute).
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Syncs the data and renames the temporary file over the target.
    pub fn commit(mut self) -> io::Result<()> {
        match self.inner.take() {
            None => Ok(()),
            Some(Inner::Direct(f)) => {
                // A device or pipe: nothing to rename; syncing may be unsupported.
                let _ = f.sync_data();
                Ok(())
            }
            Some(Inner::Temp(t)) => {
                let temp_path = t.path().to_path_buf();
                // On failure the NamedTempFile is dropped: the temporary file is deleted
                // and the target stays as it was. It stays registered until renamed, so
                // an abort during the (possibly long) sync still removes it.
                let result = match t.as_file().sync_all() {
                    Ok(()) => t.persist(&self.target).map(drop).map_err(|e| e.error),
                    Err(e) => Err(e),
                };
                forget(&temp_path);
                result
            }
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // The NamedTempFile deletes itself; only the registry entry remains to clear.
        if let Some(Inner::Temp(t)) = &self.inner {
            forget(t.path());
        }
    }
}

/// Commits several files together, after all of them were written: a failure before
/// this point leaves every target untouched.
pub fn commit_all(files: Vec<AtomicFile>) -> Result<(), (PathBuf, io::Error)> {
    for f in files {
        let target = f.target.clone();
        f.commit().map_err(|e| (target, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// `remove_pending_files` clears the process-wide list: the tests of this module run
    /// one at a time so that it cannot delete another test's temporary file.
    static SERIAL: Mutex<()> = Mutex::new(());
    fn serial() -> std::sync::MutexGuard<'static, ()> {
        SERIAL.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn commit_replaces_and_drop_keeps_the_old_file() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("run.csv");
        std::fs::write(&target, "old\n").unwrap();

        let f = AtomicFile::create(&target).unwrap();
        let temp = f.temp_path().to_path_buf();
        assert_eq!(
            temp.parent().unwrap(),
            target.parent().unwrap().canonicalize().unwrap()
        );
        let name = temp.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            name.starts_with(".run.csv.") && name.ends_with(".tmp.csv"),
            "{name}"
        );
        f.file().write_all(b"half a ro").unwrap();
        assert!(pending().contains(&temp));
        drop(f);
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old\n");
        assert_eq!(
            entries(dir.path()),
            ["run.csv"],
            "the temporary file is gone"
        );
        assert!(!pending().contains(&temp));

        let f = AtomicFile::create(&target).unwrap();
        f.file().write_all(b"new\n").unwrap();
        f.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new\n");
        assert_eq!(entries(dir.path()), ["run.csv"]);
    }

    #[cfg(unix)]
    #[test]
    fn permissions_are_those_of_the_replaced_file_or_the_usual_ones() {
        let _serial = serial();
        use std::fs::Permissions;
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.csv");
        let f = AtomicFile::create(&target).unwrap();
        f.commit().unwrap();
        let mode = std::fs::metadata(&target).unwrap().permissions().mode() & 0o777;
        // 0666 less the umask, as File::create would give; tempfile's default is 0600.
        let umask_probe = dir.path().join("probe");
        File::create(&umask_probe).unwrap();
        let usual = std::fs::metadata(&umask_probe)
            .unwrap()
            .permissions()
            .mode()
            & 0o777;
        assert_eq!(mode, usual, "{mode:o} vs {usual:o}");
        std::fs::set_permissions(&target, Permissions::from_mode(0o640)).unwrap();
        let f = AtomicFile::create(&target).unwrap();
        f.commit().unwrap();
        let mode = std::fs::metadata(&target).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o640);
    }

    #[test]
    fn remove_pending_files_deletes_open_temporaries_only() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("keep.csv");
        std::fs::write(&target, "old").unwrap();
        let f = AtomicFile::create(&target).unwrap();
        let temp = f.temp_path().to_path_buf();
        assert!(temp.exists());
        remove_pending_files();
        assert!(!temp.exists());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old");
        drop(f);
    }

    #[test]
    fn same_file_under_two_names_is_refused() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("run.csv");
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        let b = sub.join("..").join("run.csv");
        let c = dir.path().join("run.png");
        let err =
            resolve_distinct(&[("--out", &a), ("--plot", &c), ("--poincare", &b)]).unwrap_err();
        assert!(err.contains("--out and --poincare"), "{err}");
        assert!(err.contains("run.csv"), "{err}");
        let ok = resolve_distinct(&[("--out", &a), ("--plot", &c)]).unwrap();
        assert_eq!(ok.len(), 2);
        assert!(ok[0].is_absolute());

        #[cfg(unix)]
        {
            std::fs::write(&a, "x").unwrap();
            let link = dir.path().join("link.csv");
            std::os::unix::fs::symlink(&a, &link).unwrap();
            let err = resolve_distinct(&[("--out", &a), ("--summary", &link)]).unwrap_err();
            assert!(err.contains("--out and --summary"), "{err}");
        }
    }

    #[test]
    fn unusable_paths_name_the_path_and_the_reason() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let e = resolve_target(&dir.path().join("no/such/x.csv")).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        let e = resolve_target(dir.path()).unwrap_err();
        assert!(e.to_string().contains("directory"), "{e}");
        let e = resolve_target(Path::new("/")).unwrap_err();
        assert!(e.to_string().contains("names no file"), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn a_device_is_written_in_place() {
        let _serial = serial();
        let f = AtomicFile::create(Path::new("/dev/null")).unwrap();
        f.file().write_all(b"discarded").unwrap();
        f.commit().unwrap();
        assert!(Path::new("/dev/null").exists());
    }
}
