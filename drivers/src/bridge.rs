//! What the in-process bridges share (LSL streams and Shimmer3s read as an access point): a
//! link whose far end is in this process, the driver's commands handed to the reading half
//! (which answers them as the access point would), the reading half's bytes handed out, and
//! the access-point rate nearest a device's own.

use crate::link::LinkWriter;
use contingency_protocol::imu::OutputRate;
use std::collections::VecDeque;
use std::io::{self, Write};
use std::sync::mpsc;

/// The writing half of a bridge: the driver's bytes go to the reading half.
pub(crate) struct Commands(mpsc::Sender<Vec<u8>>);

/// A bridge's writing half and the reading half's end of it.
pub(crate) fn commands() -> (Commands, mpsc::Receiver<Vec<u8>>) {
    let (tx, rx) = mpsc::channel();
    (Commands(tx), rx)
}

impl Write for Commands {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let _ = self.0.send(buf.to_vec());
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl LinkWriter for Commands {
    fn try_write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.write(buf)
    }
}

/// Moves what `out` holds into `buf`, as much as fits: the count, or a timed-out read when
/// there is nothing (as every link's read after its timeout).
pub(crate) fn hand_out(out: &mut VecDeque<u8>, buf: &mut [u8]) -> io::Result<usize> {
    if out.is_empty() {
        return Err(io::ErrorKind::TimedOut.into());
    }
    let n = buf.len().min(out.len());
    for (slot, byte) in buf.iter_mut().zip(out.drain(..n)) {
        *slot = byte;
    }
    Ok(n)
}

/// The access-point rate nearest `hz`: what the driver is configured for when the devices
/// stream at their own rate.
pub(crate) fn nearest_rate(hz: f64) -> OutputRate {
    OutputRate::ALL
        .into_iter()
        .min_by(|a, b| {
            let off = |r: &OutputRate| (f64::from(r.hz()) - hz).abs();
            off(a).total_cmp(&off(b))
        })
        .unwrap_or(OutputRate::Hz128)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_go_across_and_come_out_as_they_fit() {
        let (mut w, r) = commands();
        w.try_write(&[1, 2, 3]).unwrap();
        assert_eq!(r.try_recv().unwrap(), [1, 2, 3]);
        let mut out: VecDeque<u8> = [7, 8, 9].into_iter().collect();
        let mut buf = [0u8; 2];
        assert_eq!(hand_out(&mut out, &mut buf).unwrap(), 2);
        assert_eq!(buf, [7, 8]);
        assert_eq!(hand_out(&mut out, &mut buf).unwrap(), 1);
        assert_eq!(
            hand_out(&mut out, &mut buf).unwrap_err().kind(),
            io::ErrorKind::TimedOut
        );
        assert_eq!(nearest_rate(73.14), OutputRate::Hz80);
        assert_eq!(nearest_rate(128.0), OutputRate::Hz128);
    }
}
