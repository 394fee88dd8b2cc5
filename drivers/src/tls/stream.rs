//! A TLS connection over TCP as a link's two halves: the reader thread and the writers share
//! the TLS state under a lock that no one holds while waiting on the socket. The reader
//! waits for bytes with the lock free, then decrypts them under it; a writer encrypts under
//! it and writes what records the socket takes, waiting for room with the lock free. A
//! write that must not wait ([`LinkWriter::try_write`]) takes nothing if the lock is held,
//! and only what the socket takes now; records it could not write wait in the TLS state and
//! go out with the next write, or from the reader, which passes them on at every read (at
//! least every [`crate::link::READ_TIMEOUT`]).

use crate::link::LinkWriter;
use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, TryLockError};

/// The TLS state both halves share.
type Shared = Arc<Mutex<rustls::Connection>>;

fn lock(tls: &Shared) -> MutexGuard<'_, rustls::Connection> {
    tls.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Completes the handshake on `tcp` (whose timeouts bound it), then splits the connection.
pub fn established(
    mut tls: rustls::Connection,
    mut tcp: TcpStream,
) -> io::Result<(TlsReader, TlsWriter)> {
    while tls.is_handshaking() {
        tls.complete_io(&mut tcp)?;
    }
    while tls.wants_write() {
        tls.write_tls(&mut tcp)?;
    }
    let shared = Arc::new(Mutex::new(tls));
    let reader = TlsReader {
        tls: Arc::clone(&shared),
        tcp: tcp.try_clone()?,
        raw: Vec::new(),
    };
    Ok((reader, TlsWriter { tls: shared, tcp }))
}

/// The reading half.
pub struct TlsReader {
    tls: Shared,
    tcp: TcpStream,
    /// Bytes read from the socket that the TLS state has not taken yet.
    raw: Vec<u8>,
}

impl Read for TlsReader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            {
                let mut tls = lock(&self.tls);
                // Records a write that could not wait left behind.
                flush_without_waiting(&mut tls, &self.tcp)?;
                match tls.reader().read(buf) {
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => {}
                    done => return done,
                }
                if !self.raw.is_empty() {
                    let mut rest = &self.raw[..];
                    let taken = tls.read_tls(&mut rest)?;
                    self.raw.drain(..taken);
                    tls.process_new_packets()
                        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
                    continue;
                }
            }
            let mut chunk = [0u8; 4096];
            let read = self.tcp.read(&mut chunk).map_err(|e| match e.kind() {
                io::ErrorKind::WouldBlock => io::ErrorKind::TimedOut.into(),
                _ => e,
            });
            match read? {
                0 => return Ok(0),
                n => self.raw.extend_from_slice(&chunk[..n]),
            }
        }
    }
}

/// The writing half.
pub struct TlsWriter {
    tls: Shared,
    tcp: TcpStream,
}

impl Write for TlsWriter {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = lock(&self.tls).writer().write(buf)?;
        self.flush()?;
        Ok(n)
    }

    /// Writes every record out, waiting for room in the socket with the lock free (so the
    /// reader goes on taking replies meanwhile).
    fn flush(&mut self) -> io::Result<()> {
        while !flush_without_waiting(&mut lock(&self.tls), &self.tcp)? {
            wait_for_room(&self.tcp)?;
        }
        Ok(())
    }
}

impl LinkWriter for TlsWriter {
    /// Takes `buf` only if no one holds the TLS state (the reader decrypting a reply) and
    /// the records before it are out: 0 otherwise, as a socket that takes nothing now.
    fn try_write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut tls = match self.tls.try_lock() {
            Ok(tls) => tls,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => return Ok(0),
        };
        if !flush_without_waiting(&mut tls, &self.tcp)? {
            return Ok(0);
        }
        let n = tls.writer().write(buf)?;
        flush_without_waiting(&mut tls, &self.tcp)?;
        Ok(n)
    }
}

/// Waits until the socket takes bytes again (or has failed, which the next write says).
fn wait_for_room(tcp: &TcpStream) -> io::Result<()> {
    use rustix::event::{PollFd, PollFlags, poll};
    let mut fds = [PollFd::new(tcp, PollFlags::OUT)];
    poll(&mut fds, None)?;
    Ok(())
}

/// Writes what records the socket takes now; whether none is left.
fn flush_without_waiting(tls: &mut rustls::Connection, tcp: &TcpStream) -> io::Result<bool> {
    while tls.wants_write() {
        match tls.write_tls(&mut NoWait(tcp)) {
            Ok(_) => {}
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(false),
            Err(e) => return Err(e),
        }
    }
    Ok(true)
}

/// A socket written without waiting: what it cannot take now is `WouldBlock`.
struct NoWait<'a>(&'a TcpStream);

impl Write for NoWait<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match crate::link::send_now(self.0, buf)? {
            0 if !buf.is_empty() => Err(io::ErrorKind::WouldBlock.into()),
            n => Ok(n),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}
