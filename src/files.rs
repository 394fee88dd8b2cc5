//! Files of research data: created owner-only (0600, directories 0700), whatever the umask,
//! and synced where a crash must not lose them.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt, PermissionsExt};
use std::path::Path;

/// `text` as a part of a file name: ASCII letters, digits and `-` kept, anything else `_`.
pub fn safe_name(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Creates `dir` (and missing parents) owner-only; fails if it exists and is not empty, so a
/// record is never mixed with another. An existing empty directory is made owner-only.
pub fn create_private_dir(dir: &Path) -> io::Result<()> {
    if dir.exists() {
        if std::fs::read_dir(dir)?.next().is_some() {
            return Err(io::Error::new(
                io::ErrorKind::AlreadyExists,
                format!("{} exists and is not empty", dir.display()),
            ));
        }
        return std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700));
    }
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
}

/// Creates `dir` (and its parents) owner-only, or makes an existing one owner-only: for the
/// results of a tool that refreshes its files on a second run (`sim`, `study`), unlike a
/// session's record.
pub fn reuse_private_dir(dir: &Path) -> io::Result<()> {
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
}

/// Readies `dir` for a tool's results ([`reuse_private_dir`]), refusing a path that is a
/// file, and a session record (a directory with a `session.toml`): results written there
/// would mix with, or replace, what the session wrote.
pub(crate) fn results_dir(dir: &Path) -> io::Result<()> {
    check_results_dir(dir)?;
    reuse_private_dir(dir)
}

/// What [`results_dir`] refuses, checked before a long computation; nothing is made.
pub(crate) fn check_results_dir(dir: &Path) -> io::Result<()> {
    let refuse = |what: &str| Err(io::Error::new(io::ErrorKind::InvalidInput, what.to_owned()));
    match std::fs::metadata(dir) {
        Ok(meta) if !meta.is_dir() => {
            refuse("it is a file, not a directory: name a directory for the results")
        }
        Ok(_) if dir.join("session.toml").exists() => refuse(
            "it is a session record (it holds session.toml): a tool's results never go into a \
             record; name another directory",
        ),
        _ => Ok(()),
    }
}

/// Makes a file another library wrote (a figure) owner-only.
pub fn make_owner_only(path: &Path) -> io::Result<()> {
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
}

/// A new owner-only file (truncated if it exists).
pub fn create_owner_only(path: &Path) -> io::Result<File> {
    let file = OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)?;
    // A file that existed keeps its mode through `open`: set it.
    file.set_permissions(std::fs::Permissions::from_mode(0o600))?;
    Ok(file)
}

/// Writes `text` to `path` owner-only and syncs it.
pub fn write_owner_only(path: &Path, text: &str) -> io::Result<()> {
    let mut f = create_owner_only(path)?;
    f.write_all(text.as_bytes())?;
    f.sync_data()
}

/// Writes `rows` to `path` as CSV owner-only: the header from the row type's fields, each row
/// as serde writes it (the tools' results: `sweep.csv`, `study.csv`).
pub fn write_csv_owner_only<R: serde::Serialize>(path: &Path, rows: &[R]) -> io::Result<()> {
    write_owner_only(path, &csv_text(rows)?)
}

/// `rows` as CSV text: the header from the row type's fields, each row as serde writes it.
pub fn csv_text<R: serde::Serialize>(rows: &[R]) -> io::Result<String> {
    let mut csv = csv::Writer::from_writer(Vec::new());
    for row in rows {
        csv.serialize(row).map_err(io::Error::other)?;
    }
    let bytes = csv
        .into_inner()
        .map_err(|e| io::Error::other(e.to_string()))?;
    String::from_utf8(bytes).map_err(io::Error::other)
}

/// Replaces `path` whole with `text`, owner-only: written and synced aside, then renamed over
/// it, so a crash leaves the old file or the new one, never a torn one.
pub fn replace_owner_only(path: &Path, text: &str) -> io::Result<()> {
    let mut aside = path.as_os_str().to_owned();
    aside.push(".new");
    let aside = std::path::PathBuf::from(aside);
    // A write that failed (a full disk) leaves no half file behind.
    let written = write_owner_only(&aside, text).and_then(|()| std::fs::rename(&aside, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&aside);
    }
    written
}
