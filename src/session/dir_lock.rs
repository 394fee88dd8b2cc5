//! One session per record directory: an exclusive lock (`flock`) on `session.lock` in it,
//! taken before anything else is written there and held until the session's process ends
//! (the system lets it go when the process dies, so a crashed session's directory resumes).
//! The file holds the holder's process id, for the message a second session gets.

use super::manifest::LOCK;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{self, Read, Seek, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// Why a record directory could not be had.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another session has it.
    #[error(
        "{dir} is in use by another session (process {holder} holds its {LOCK}); end that one \
         first (contingency ctl {dir} end)"
    )]
    InUse {
        /// The directory.
        dir: PathBuf,
        /// The holder's process id, as its lock file says.
        holder: String,
    },
    /// A directory to resume that holds no record.
    #[error(
        "{dir} holds no session record (no session.toml): nothing to resume; name the record's \
         directory as `run` printed it"
    )]
    NoRecord {
        /// The directory.
        dir: PathBuf,
    },
    /// A new session's directory that already holds a record or other files.
    #[error("{dir} exists and is not empty")]
    NotEmpty {
        /// The directory.
        dir: PathBuf,
    },
    /// The directory or its lock file could not be made or read.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the system said.
        source: io::Error,
    },
}

/// The lock of a record directory, held while this lives.
#[derive(Debug)]
pub struct DirLock {
    _file: File,
}

impl DirLock {
    /// A new record in `dir`: made (owner-only, with its parents) or an empty one used, and
    /// locked. A directory with anything in it but a lock file is refused.
    pub fn new_record(dir: &Path) -> Result<DirLock, LockError> {
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| LockError::Io { path, source }
        };
        if dir.exists() && !only_lock(dir).map_err(io(dir))? {
            return Err(LockError::NotEmpty {
                dir: dir.to_owned(),
            });
        }
        crate::files::reuse_private_dir(dir).map_err(io(dir))?;
        let lock = DirLock::take(dir)?;
        // Another session may have begun between the look and the lock.
        if !only_lock(dir).map_err(io(dir))? {
            return Err(LockError::NotEmpty {
                dir: dir.to_owned(),
            });
        }
        Ok(lock)
    }

    /// The existing record in `dir`, locked (to resume it).
    pub fn existing(dir: &Path) -> Result<DirLock, LockError> {
        if !dir.join("session.toml").is_file() {
            return Err(LockError::NoRecord {
                dir: dir.to_owned(),
            });
        }
        DirLock::take(dir)
    }

    fn take(dir: &Path) -> Result<DirLock, LockError> {
        let path = dir.join(LOCK);
        match take_lock(&path) {
            Ok(file) => Ok(DirLock { _file: file }),
            Err(Taken::Held { holder }) => Err(LockError::InUse {
                dir: dir.to_owned(),
                holder,
            }),
            Err(Taken::Io(source)) => Err(LockError::Io { path, source }),
        }
    }
}

/// Why a lock file's lock was not had.
#[derive(Debug)]
pub(crate) enum Taken {
    /// Another process holds it: its process id, as the file says.
    Held {
        /// The holder's process id.
        holder: String,
    },
    /// The file could not be made, read or locked.
    Io(io::Error),
}

/// An exclusive lock (`flock`) on the file at `path` (made owner-only if missing), held while
/// the file returned stays open; the file then holds this process's id, for the message the
/// next one gets. The system lets it go when the process dies.
pub(crate) fn take_lock(path: &Path) -> Result<File, Taken> {
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .mode(0o600)
        .open(path)
        .map_err(Taken::Io)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = holder.trim().to_owned();
            return Err(Taken::Held { holder });
        }
        Err(TryLockError::Error(e)) => return Err(Taken::Io(e)),
    }
    file.set_len(0)
        .and_then(|()| file.rewind())
        .and_then(|()| writeln!(file, "{}", std::process::id()))
        .map_err(Taken::Io)?;
    Ok(file)
}

/// Whether `dir` holds nothing but a lock file.
fn only_lock(dir: &Path) -> io::Result<bool> {
    for entry in std::fs::read_dir(dir)? {
        if entry?.file_name() != LOCK {
            return Ok(false);
        }
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_session_is_told_who_holds_the_directory() {
        let dir = std::env::temp_dir().join(format!("dir-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let held = DirLock::new_record(&dir).unwrap();
        // No record yet: nothing to resume.
        let none = DirLock::existing(&dir).unwrap_err();
        assert!(matches!(none, LockError::NoRecord { .. }), "{none}");
        std::fs::write(dir.join("session.toml"), "").unwrap();
        let second = DirLock::existing(&dir).unwrap_err();
        let said = second.to_string();
        assert!(said.contains(&std::process::id().to_string()), "{said}");
        assert!(matches!(second, LockError::InUse { .. }));
        drop(held);
        DirLock::existing(&dir).unwrap();
        assert!(matches!(
            DirLock::new_record(&dir),
            Err(LockError::NotEmpty { .. })
        ));
    }
}
