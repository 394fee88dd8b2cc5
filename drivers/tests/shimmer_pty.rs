//! The Shimmer driver's handshake against devices on real ptys that behave as the firmware
//! does, and as it should not: one another host left streaming, a Shimmer3R, one that never
//! answers, one that refuses a setting, one whose stream does not fit its link.

use contingency_drivers::shimmer::ShimmerSource;
use contingency_drivers::shimmer::device::{Connection, ShimmerLinkError};
use contingency_protocol::shimmer::{Device, DeviceConfig, MagChip, op};
use serialport::{SerialPort, TTYPort};
use std::io::{Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How the fake misbehaves.
#[derive(Clone, Copy, PartialEq)]
enum Fault {
    None,
    /// It streams from the start (another host left it so).
    Streaming,
    /// It says it is a Shimmer3R (hardware version 10).
    Shimmer3R,
    /// It answers nothing.
    Mute,
    /// It refuses the sampling rate.
    RefusesRate,
}

/// A device on a pty, served until the flag is set; the slave's path.
fn fake(fault: Fault) -> (String, Arc<AtomicBool>) {
    let (mut master, slave) = TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    drop(slave);
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    std::thread::spawn(move || {
        let _ = master.set_timeout(Duration::from_millis(2));
        let mut device = Device::new(DeviceConfig::new(MagChip::Ahtr));
        let layout = device.config.layout();
        if fault == Fault::Streaming {
            device.feed(&[op::START_STREAMING], &mut Vec::new());
        }
        let (mut buf, mut tick) = ([0u8; 256], 0u32);
        while !s.load(Ordering::SeqCst) {
            let mut out = Vec::new();
            if let Ok(n) = master.read(&mut buf) {
                for &b in &buf[..n] {
                    match (fault, b) {
                        (Fault::Mute, _) => {}
                        (Fault::Shimmer3R, op::GET_HARDWARE_VERSION) => {
                            out.extend([op::ACK, 0x25, 10])
                        }
                        (Fault::RefusesRate, op::SET_SAMPLING_RATE) => out.push(op::NACK),
                        _ => drop(device.feed(&[b], &mut out)),
                    }
                }
            }
            if device.sensing() {
                tick += 1;
                device.packet(
                    &layout,
                    tick * 640,
                    &vec![0x0FFF; layout.channels().len()],
                    &mut out,
                );
            }
            let _ = master.write_all(&out);
            std::thread::sleep(Duration::from_millis(1));
        }
    });
    (path, stop)
}

fn source(extra: &str) -> ShimmerSource {
    ShimmerSource::parse(&format!("/unused{extra}")).unwrap()
}

#[test]
fn a_device_left_streaming_is_stopped_and_handshaken() {
    let (path, stop) = fake(Fault::Streaming);
    let c = Connection::open(&path, &source("?rate=51.2")).unwrap();
    assert_eq!(c.info.divider, 640);
    assert_eq!(c.info.firmware.to_string(), "LogAndStream 0.16.0");
    assert_eq!(c.info.crc.bytes(), 2, "CRC mode taken");
    assert!(c.info.battery.is_some());
    stop.store(true, Ordering::SeqCst);
}

/// The handshake with a fake showing `fault`, opened with `options`: refused; the error.
fn refused(fault: Fault, options: &str) -> ShimmerLinkError {
    let (path, stop) = fake(fault);
    let e = Connection::open(&path, &source(options)).unwrap_err();
    stop.store(true, Ordering::SeqCst);
    e
}

#[test]
fn a_shimmer3r_is_refused_by_name() {
    let e = refused(Fault::Shimmer3R, "");
    assert!(matches!(e, ShimmerLinkError::Hardware { .. }), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("Shimmer3R (hardware version 10) is not supported"),
        "{e}"
    );
}

#[test]
fn a_device_that_never_answers_is_named_with_the_command() {
    let text = refused(Fault::Mute, "").to_string();
    assert!(
        text.contains("no answer to stop streaming (0x20) within 1500 ms"),
        "{text}"
    );
}

#[test]
fn a_refused_setting_is_named() {
    let text = refused(Fault::RefusesRate, "?rate=128").to_string();
    assert!(
        text.contains("refused set sampling rate (0x05) with a NACK"),
        "{text}"
    );
}

#[test]
fn a_stream_the_link_cannot_carry_is_refused_before_it_starts() {
    // The full inertial set at 512 Hz: 32 bytes × 512 = 16 kB/s on an 11.5 kB/s link.
    let e = refused(Fault::None, "?rate=512&sensors=E03000");
    assert!(matches!(e, ShimmerLinkError::Budget { .. }), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("32 bytes a packet at 512.0 Hz is 16384 bytes/s"),
        "{e}"
    );
}
