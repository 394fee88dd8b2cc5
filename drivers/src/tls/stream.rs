//! A TLS connection over TCP as a link's two halves: the reader thread and the writers share
//! the TLS state under a lock that no one holds while waiting on the socket. The reader
//! waits for bytes with the lock free, then decrypts them under it; a writer encrypts under
//! it and writes the records. A write that must not wait ([`LinkWriter::try_write`]) takes
//! only what the socket takes now; records it could not write wait in the TLS state and go
//! out with the next write, or from the reader, which passes them on at every read (at
//! least every [`crate::link::READ_TIMEOUT`]).

use crate::link::LinkWriter;
use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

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
        let mut tls = lock(&self.tls);
        let n = tls.writer().write(buf)?;
        while tls.wants_write() {
            tls.write_tls(&mut self.tcp)?;
        }
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        let mut tls = lock(&self.tls);
        while tls.wants_write() {
            tls.write_tls(&mut self.tcp)?;
        }
        self.tcp.flush()
    }
}

impl LinkWriter for TlsWriter {
    fn try_write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut tls = lock(&self.tls);
        if !flush_without_waiting(&mut tls, &self.tcp)? {
            return Ok(0);
        }
        let n = tls.writer().write(buf)?;
        flush_without_waiting(&mut tls, &self.tcp)?;
        Ok(n)
    }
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
