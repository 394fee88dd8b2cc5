//! An open link to a device, whatever its transport: a reading half whose reads time out, a
//! writing half that can also write without waiting, a way to end it, and the descriptor a
//! consumer may wait on. [`crate::transport`] opens one by address.

use std::io::{self, Read, Write};
use std::net::{Shutdown, TcpStream, ToSocketAddrs};
use std::os::fd::{AsFd, OwnedFd};
use std::time::Duration;

/// How long a read of any link waits before it returns [`io::ErrorKind::TimedOut`], so that
/// readers can check for closing and for silence, and a peer that never answers cannot hang
/// them.
pub const READ_TIMEOUT: Duration = Duration::from_millis(50);

/// A link's writing half.
pub trait LinkWriter: Write + Send {
    /// Writes as much of `buf` as the link takes now, without waiting: the count written, 0
    /// when it takes nothing (for a thread that must never block on a peer that stopped
    /// reading).
    fn try_write(&mut self, buf: &[u8]) -> io::Result<usize>;
}

impl LinkWriter for serialport::TTYPort {
    fn try_write(&mut self, buf: &[u8]) -> io::Result<usize> {
        // The port polls for room for up to its timeout before each write: none at all.
        use serialport::SerialPort;
        let timeout = self.timeout();
        self.set_timeout(Duration::ZERO).map_err(io::Error::from)?;
        let written = match self.write(buf) {
            Err(e) if e.kind() == io::ErrorKind::TimedOut => Ok(0),
            other => other,
        };
        self.set_timeout(timeout).map_err(io::Error::from)?;
        written
    }
}

impl LinkWriter for TcpStream {
    fn try_write(&mut self, buf: &[u8]) -> io::Result<usize> {
        send_now(self, buf)
    }
}

/// Sends as much of `buf` as `stream` takes now, without waiting: 0 when it takes nothing.
pub(crate) fn send_now(stream: &TcpStream, buf: &[u8]) -> io::Result<usize> {
    use rustix::net::{SendFlags, send};
    match send(stream, buf, SendFlags::DONTWAIT | SendFlags::NOSIGNAL) {
        Ok(n) => Ok(n),
        Err(e) if e == rustix::io::Errno::WOULDBLOCK => Ok(0),
        Err(e) => Err(e.into()),
    }
}

/// An open link: its two halves and a way to make a blocked read return.
pub struct Link {
    /// Reading half: a read that waited [`READ_TIMEOUT`] for nothing fails with
    /// [`io::ErrorKind::TimedOut`], whatever the transport.
    pub reader: Box<dyn Read + Send>,
    /// Writing half (none for a link that only reads).
    pub writer: Option<Box<dyn LinkWriter>>,
    /// Ends the link: a blocked TCP read returns at once; serial reads at their next timeout.
    pub close: Box<dyn Fn() + Send + Sync>,
    /// A copy of the reading half's descriptor, for a consumer that waits for bytes together
    /// with the reader ([`crate::wake::Wake::watch`]); none where readiness is not a
    /// descriptor's (LSL reads in liblsl's threads).
    pub ready: Option<OwnedFd>,
    /// The USB-serial adapter a serial port is, as set for low latency
    /// ([`crate::usb_serial`]); `None` for any other link.
    pub adapter: Option<crate::usb_serial::UsbSerial>,
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Link").finish_non_exhaustive()
    }
}

/// A serial device at `path`, `baud` 8N1 (raw, exclusive).
pub fn serial_link(path: &str, baud: u32) -> io::Result<Link> {
    let port = serialport::new(path, baud)
        .timeout(READ_TIMEOUT)
        .open_native()
        .map_err(io::Error::from)?;
    let adapter = crate::usb_serial::tune(path, &port);
    let reader = SerialReader::new(owned_fd(port.try_clone_native()?))?;
    Ok(Link {
        ready: Some(reader.0.try_clone()?),
        reader: Box::new(reader),
        writer: Some(Box::new(port)),
        close: Box::new(|| {}),
        adapter,
    })
}

/// A TCP endpoint `hp` (`HOST:PORT`), with TCP_NODELAY and keepalive, within
/// `connect_timeout`.
pub fn tcp_link(hp: &str, connect_timeout: Duration) -> io::Result<Link> {
    let addr = hp
        .to_socket_addrs()?
        .next()
        .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, "no address"))?;
    let stream = TcpStream::connect_timeout(&addr, connect_timeout)?;
    stream.set_nodelay(true)?;
    stream.set_read_timeout(Some(READ_TIMEOUT))?;
    socket2::SockRef::from(&stream).set_keepalive(true)?;
    let reader = stream.try_clone()?;
    let closer = stream.try_clone()?;
    Ok(Link {
        ready: Some(reader.as_fd().try_clone_to_owned()?),
        reader: Box::new(TcpReader(reader)),
        writer: Some(Box::new(stream)),
        close: Box::new(move || {
            let _ = closer.shutdown(Shutdown::Both);
        }),
        adapter: None,
    })
}

/// A serial port's descriptor as an `OwnedFd` (`serialport` offers only the raw number).
#[allow(unsafe_code)]
fn owned_fd(port: serialport::TTYPort) -> OwnedFd {
    use std::os::fd::{FromRawFd, IntoRawFd};
    // SAFETY: `into_raw_fd` gives up the port's ownership of its open descriptor without
    // closing it, so the new `OwnedFd` is its only owner.
    unsafe { OwnedFd::from_raw_fd(port.into_raw_fd()) }
}

/// A serial port's reading half: one blocking `read` per read, timed out by the terminal
/// itself (`VMIN` 0, `VTIME` [`SERIAL_READ_TIMEOUT_DS`]), where `serialport`'s reader polls
/// first and then reads: half the system calls of the reader's 128 wake-ups a second, and
/// the reader woken inside its `read`.
struct SerialReader(OwnedFd);

/// The serial read's timeout in the terminal's tenths of a second (the nearest to
/// [`READ_TIMEOUT`] it can say).
const SERIAL_READ_TIMEOUT_DS: u8 = 1;

impl SerialReader {
    fn new(fd: OwnedFd) -> io::Result<SerialReader> {
        use rustix::termios::{OptionalActions, SpecialCodeIndex, tcgetattr, tcsetattr};
        let mut termios = tcgetattr(&fd)?;
        termios.special_codes[SpecialCodeIndex::VMIN] = 0;
        termios.special_codes[SpecialCodeIndex::VTIME] = SERIAL_READ_TIMEOUT_DS;
        tcsetattr(&fd, OptionalActions::Now, &termios)?;
        Ok(SerialReader(fd))
    }

    /// Whether the device hung up (a read of 0 bytes is a timeout or a hang-up).
    fn hung_up(&self) -> bool {
        use rustix::event::{PollFd, PollFlags, Timespec, poll};
        let mut fds = [PollFd::new(&self.0, PollFlags::IN)];
        let now = Timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        poll(&mut fds, Some(&now)).is_ok_and(|n| {
            n == 1
                && fds[0]
                    .revents()
                    .intersects(PollFlags::HUP | PollFlags::ERR | PollFlags::NVAL)
        })
    }
}

impl Read for SerialReader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match rustix::io::read(&self.0, &mut *buf) {
            Ok(0) if self.hung_up() => Err(io::ErrorKind::BrokenPipe.into()),
            Ok(0) => Err(io::ErrorKind::TimedOut.into()),
            Ok(n) => Ok(n),
            Err(e) => Err(e.into()),
        }
    }
}

/// A TCP stream's reading half whose timed-out reads fail with `TimedOut`, as a serial
/// port's do (a socket says `WouldBlock`).
struct TcpReader(TcpStream);

impl Read for TcpReader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.0.read(buf).map_err(|e| match e.kind() {
            io::ErrorKind::WouldBlock => io::ErrorKind::TimedOut.into(),
            _ => e,
        })
    }
}
