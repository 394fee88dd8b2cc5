//! Files read only when they are regular files. A session record, a capture or a shard is
//! always a plain file; anything else in its place is refused before a byte is read: a FIFO
//! or a device would block the reader forever (`open` on a FIFO waits for a writer, a read
//! of a terminal for a line). A symbolic link is followed to what it names, which must be a
//! regular file too (a record's own checks refuse links in the record: `verify`).

use std::fs::{File, OpenOptions};
use std::io::{self, Read};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

/// What a file that is not a regular one is, in words.
pub fn kind_of(file_type: std::fs::FileType) -> &'static str {
    if file_type.is_symlink() {
        "a symbolic link"
    } else if file_type.is_dir() {
        "a directory"
    } else if file_type.is_fifo() {
        "a FIFO (named pipe)"
    } else if file_type.is_socket() {
        "a socket"
    } else if file_type.is_block_device() || file_type.is_char_device() {
        "a device"
    } else {
        "a regular file"
    }
}

/// The error for `path`, which is `kind`, not a regular file.
fn not_regular(kind: &str) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidInput,
        format!("{kind}, not a regular file: not read"),
    )
}

/// Opens `path` for reading if it is a regular file: a FIFO or device is opened without
/// waiting (`O_NONBLOCK`, which a regular file's reads ignore) and refused.
pub fn open(path: &Path) -> io::Result<File> {
    let file = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    let file_type = file.metadata()?.file_type();
    if !file_type.is_file() {
        return Err(not_regular(kind_of(file_type)));
    }
    Ok(file)
}

/// The bytes of the regular file at `path` ([`open`]).
pub fn read(path: &Path) -> io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    open(path)?.read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// The text of the regular file at `path` ([`open`]); not UTF-8 is an error.
pub fn read_to_string(path: &Path) -> io::Result<String> {
    let mut text = String::new();
    open(path)?.read_to_string(&mut text)?;
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_regular_file_is_read_and_nothing_waits() {
        let dir = std::env::temp_dir().join(format!("regular-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let plain = dir.join("plain");
        std::fs::write(&plain, "bytes").unwrap();
        assert_eq!(read(&plain).unwrap(), b"bytes");
        assert_eq!(read_to_string(&plain).unwrap(), "bytes");
        let link = dir.join("link");
        std::os::unix::fs::symlink(&plain, &link).unwrap();
        assert_eq!(read(&link).unwrap(), b"bytes");
        let fifo_link = dir.join("fifo-link");
        let fifo = dir.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        assert!(made.unwrap().success());
        std::os::unix::fs::symlink(&fifo, &fifo_link).unwrap();
        let device = Path::new("/dev/null");
        for (path, kind) in [
            (fifo.as_path(), "FIFO"),
            (fifo_link.as_path(), "FIFO"),
            (dir.as_path(), "directory"),
            (device, "device"),
        ] {
            let said = read(path).unwrap_err().to_string();
            assert!(said.contains(kind), "{said}");
            assert!(said.contains("not a regular file"), "{said}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
