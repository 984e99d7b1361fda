//! One writer per directory: an OS file lock on `DIR/zoo.lock`, held for the life of a
//! [`DirLock`] (in practice, of the process that writes the directory).
//!
//! The lock is the kernel's advisory whole-file lock (`flock(2)` on Unix, `LockFileEx` on
//! Windows, through [`std::fs::File::try_lock`]): it belongs to the open file, so it is released
//! when the [`DirLock`] is dropped or the process ends in any way, `kill -9` included, and a stale
//! lock cannot outlive its holder. After locking, the holder writes its pid into the file; a second
//! writer reads it to name the holder in its error. The file itself stays behind when the lock is
//! released (removing it could let two processes lock two different files of the same name); its
//! content only names the last holder.

use crate::error::{Result, ZooError};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// Name of the lock file inside a locked directory.
pub const LOCK_FILE: &str = "zoo.lock";

/// An exclusive lock on a directory; released on drop.
#[derive(Debug)]
pub struct DirLock {
    file: File,
    dir: PathBuf,
}

impl DirLock {
    /// Locks `dir` (created if missing) without waiting: another holder, in this process or any
    /// other, makes it a [`ZooError::Busy`] naming the directory and the holder's pid.
    pub fn acquire(dir: &Path) -> Result<Self> {
        if dir.exists() && !dir.is_dir() {
            return Err(ZooError::Checkpoint {
                path: dir.into(),
                reason: "is a file, not a directory".into(),
            });
        }
        std::fs::create_dir_all(dir).map_err(|e| ZooError::io(dir, e))?;
        let path = dir.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| ZooError::io(&path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                return Err(ZooError::Busy {
                    path: dir.into(),
                    holder: text.trim().parse().ok(),
                });
            }
            Err(TryLockError::Error(e)) => return Err(ZooError::io(&path, e)),
        }
        file.set_len(0)
            .and_then(|()| file.rewind())
            .and_then(|()| writeln!(file, "{}", std::process::id()))
            .and_then(|()| file.flush())
            .map_err(|e| ZooError::io(&path, e))?;
        Ok(Self {
            file,
            dir: dir.into(),
        })
    }

    /// The locked directory.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Removes everything in the locked directory but the lock file (to start a run afresh
    /// without ever releasing the lock).
    pub fn clear(&self) -> Result<()> {
        let entries = std::fs::read_dir(&self.dir).map_err(|e| ZooError::io(&self.dir, e))?;
        for entry in entries {
            let entry = entry.map_err(|e| ZooError::io(&self.dir, e))?;
            if entry.file_name() == LOCK_FILE {
                continue;
            }
            let path = entry.path();
            let removed = if entry.file_type().is_ok_and(|t| t.is_dir()) {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            removed.map_err(|e| ZooError::io(&path, e))?;
        }
        Ok(())
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        // Closing the file releases the lock too; unlocking first makes the order explicit.
        let _ = self.file.unlock();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_naming_the_holder_and_granted_after_release() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let first = DirLock::acquire(&dir).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join(LOCK_FILE)).unwrap().trim(),
            std::process::id().to_string()
        );
        match DirLock::acquire(&dir) {
            Err(ZooError::Busy { path, holder }) => {
                assert_eq!(path, dir);
                assert_eq!(holder, Some(std::process::id()));
            }
            other => panic!("expected Busy, got {other:?}"),
        }
        let err = DirLock::acquire(&dir).unwrap_err();
        assert!(err.is_input_error());
        assert!(
            err.to_string().contains(&dir.display().to_string())
                && err
                    .to_string()
                    .contains(&format!("pid {}", std::process::id())),
            "{err}"
        );
        drop(first);
        let again = DirLock::acquire(&dir).unwrap();
        assert_eq!(again.dir(), dir);
    }

    #[test]
    fn clear_keeps_only_the_lock_file_and_the_lock() {
        let tmp = tempfile::tempdir().unwrap();
        let lock = DirLock::acquire(tmp.path()).unwrap();
        std::fs::create_dir_all(tmp.path().join("checkpoints/iter-1")).unwrap();
        std::fs::write(tmp.path().join("config.toml"), "x").unwrap();
        lock.clear().unwrap();
        let left: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, vec![std::ffi::OsString::from(LOCK_FILE)]);
        assert!(matches!(
            DirLock::acquire(tmp.path()),
            Err(ZooError::Busy { .. })
        ));
    }
}
