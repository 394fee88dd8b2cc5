//! USB-serial adapters' receive latency, set as low as the adapter allows.
//!
//! On a lab PC the access point hangs on a USB-serial adapter. An FTDI-type chip holds the
//! bytes it receives until its buffer fills or its *latency timer* runs out (16 ms by
//! default), so without a setting a reward waits up to 16 ms before the host sees the record
//! that crossed θ: more than everything the program does. So each `serial:` port that is a
//! USB-serial adapter (its tty's device in the kernel's `usb-serial` subsystem) is opened with
//! the port's `ASYNC_LOW_LATENCY` flag set (`TIOCSSERIAL`; the flag that drivers such as
//! `ftdi_sio` once honoured with a 1 ms timer) and, where the adapter has a `latency_timer`
//! attribute and this user may write it, that timer set to 1 ms. Where the user may not, the
//! program says once what the timer is and the one udev rule that sets it whenever the adapter
//! is plugged in. What was found and done goes into the session's record (`session.toml`,
//! `[imu_adapter]`).
//!
//! The adapter is found through sysfs by the port's device number (`/sys/dev/char/MAJ:MIN`),
//! so a `/dev/serial/by-id/` link finds it as well as `/dev/ttyUSB0` does. The root is
//! `/sys`, or `CONTINGENCY_SYSFS` where that is set (a test's fake tree, a container's
//! mounted one).

#![allow(unsafe_code)]

use serde::{Deserialize, Serialize};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// The latency timer the program sets, ms: the least the chips take.
pub const LOW_LATENCY_TIMER_MS: u16 = 1;

/// The environment variable naming another sysfs root than `/sys`.
pub const SYSFS_VARIABLE: &str = "CONTINGENCY_SYSFS";

/// What a serial port's USB-serial adapter was found to be, and what was set.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UsbSerial {
    /// The kernel's name of the port (`ttyUSB0`).
    pub tty: String,
    /// The adapter's kernel driver (`ftdi_sio`, `cp210x`, `ch341`, `pl2303`, ...).
    pub driver: String,
    /// The latency timer when the port was opened, ms; absent where the adapter has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency_timer_found_ms: Option<u16>,
    /// The latency timer the session ran with, ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency_timer_ms: Option<u16>,
    /// Whether the port's `ASYNC_LOW_LATENCY` flag is set.
    pub low_latency: bool,
}

impl UsbSerial {
    /// Whether the adapter may still hold bytes longer than [`LOW_LATENCY_TIMER_MS`].
    pub fn slow(&self) -> bool {
        self.latency_timer_ms
            .is_some_and(|ms| ms > LOW_LATENCY_TIMER_MS)
    }
}

/// The sysfs root: `CONTINGENCY_SYSFS`, or `/sys`.
fn sysfs_root() -> PathBuf {
    std::env::var_os(SYSFS_VARIABLE)
        .filter(|v| !v.is_empty())
        .map_or_else(|| PathBuf::from("/sys"), PathBuf::from)
}

/// Sets the port at `path`, open as `port`, for low latency if it is a USB-serial adapter,
/// and says what it found; `None` for any other port (a pty, a built-in UART, a CDC-ACM
/// device, which has no latency timer).
pub fn tune(path: &str, port: &impl AsRawFd) -> Option<UsbSerial> {
    tune_under(&sysfs_root(), path, port)
}

/// [`tune`], with sysfs at `root`.
fn tune_under(root: &Path, path: &str, port: &impl AsRawFd) -> Option<UsbSerial> {
    let device = adapter_device(root, path)?;
    let tty = file_name(&device.tty)?;
    let driver = std::fs::read_link(device.port.join("driver"))
        .ok()
        .and_then(|d| file_name(&d))
        .unwrap_or_else(|| "unknown".to_owned());
    let low_latency = set_low_latency(port.as_raw_fd());
    let timer = device.port.join("latency_timer");
    let found = read_timer(&timer);
    let now = match found {
        Some(ms) if ms > LOW_LATENCY_TIMER_MS => {
            let _ = std::fs::write(&timer, format!("{LOW_LATENCY_TIMER_MS}\n"));
            read_timer(&timer)
        }
        other => other,
    };
    let adapter = UsbSerial {
        tty,
        driver,
        latency_timer_found_ms: found,
        latency_timer_ms: now,
        low_latency,
    };
    if adapter.slow() {
        say_slow_once(&adapter, &timer);
    } else {
        tracing::debug!(?adapter, "USB-serial adapter set for low latency");
    }
    Some(adapter)
}

/// A port's places in sysfs: its tty's directory and the USB-serial port device under it.
struct AdapterDevice {
    tty: PathBuf,
    port: PathBuf,
}

/// The USB-serial port device of the character device at `path` under `root`, if it is one.
fn adapter_device(root: &Path, path: &str) -> Option<AdapterDevice> {
    let meta = std::fs::metadata(path).ok()?;
    if !meta.file_type().is_char_device() {
        return None;
    }
    let (major, minor) = (libc::major(meta.rdev()), libc::minor(meta.rdev()));
    let tty = root.join(format!("dev/char/{major}:{minor}"));
    let port = tty.join("device");
    let subsystem = std::fs::read_link(port.join("subsystem")).ok()?;
    (file_name(&subsystem)? == "usb-serial").then_some(AdapterDevice { tty, port })
}

/// The last component of `path` (a sysfs link's target, a tty's directory), resolved.
fn file_name(path: &Path) -> Option<String> {
    let resolved = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_owned());
    Some(resolved.file_name()?.to_string_lossy().into_owned())
}

/// The latency timer at `file`, ms, if it reads as one.
fn read_timer(file: &Path) -> Option<u16> {
    std::fs::read_to_string(file).ok()?.trim().parse().ok()
}

/// The kernel's `struct serial_struct` (`<linux/serial.h>`), for `TIOCGSERIAL`/`TIOCSSERIAL`.
#[repr(C)]
struct SerialStruct {
    kind: libc::c_int,
    line: libc::c_int,
    port: libc::c_uint,
    irq: libc::c_int,
    flags: libc::c_int,
    xmit_fifo_size: libc::c_int,
    custom_divisor: libc::c_int,
    baud_base: libc::c_int,
    close_delay: libc::c_ushort,
    io_type: libc::c_char,
    reserved_char: [libc::c_char; 1],
    hub6: libc::c_int,
    closing_wait: libc::c_ushort,
    closing_wait2: libc::c_ushort,
    iomem_base: *mut libc::c_uchar,
    iomem_reg_shift: libc::c_ushort,
    port_high: libc::c_uint,
    iomap_base: libc::c_ulong,
}

/// `ASYNC_LOW_LATENCY` of `<linux/tty_flags.h>` (bit `ASYNCB_LOW_LATENCY`, 13).
const ASYNC_LOW_LATENCY: libc::c_int = 1 << 13;

/// Sets the port's `ASYNC_LOW_LATENCY` flag; whether it is set.
fn set_low_latency(fd: std::os::fd::RawFd) -> bool {
    // SAFETY: all-zero bytes are a valid `serial_struct` (integers and a null pointer).
    let mut serial: SerialStruct = unsafe { std::mem::zeroed() };
    // SAFETY: TIOCGSERIAL writes one `serial_struct` into the one given, which lives across
    // the call; TIOCSSERIAL reads it. The descriptor is open for the call's length.
    unsafe {
        if libc::ioctl(fd, libc::TIOCGSERIAL, &mut serial) != 0 {
            return false;
        }
        if serial.flags & ASYNC_LOW_LATENCY != 0 {
            return true;
        }
        serial.flags |= ASYNC_LOW_LATENCY;
        libc::ioctl(fd, libc::TIOCSSERIAL, &serial) == 0
    }
}

static SLOW_SAID: AtomicBool = AtomicBool::new(false);

/// The one udev rule that sets `driver`'s latency timer whenever such an adapter is plugged in.
pub fn udev_rule(driver: &str) -> String {
    format!(
        "ACTION==\"add\", SUBSYSTEM==\"usb-serial\", DRIVER==\"{driver}\", \
         ATTR{{latency_timer}}=\"{LOW_LATENCY_TIMER_MS}\""
    )
}

/// Says once per process that the adapter holds bytes up to its timer, and the fix.
fn say_slow_once(adapter: &UsbSerial, timer: &Path) {
    if SLOW_SAID.swap(true, Ordering::Relaxed) {
        return;
    }
    let ms = adapter.latency_timer_ms.unwrap_or_default();
    tracing::warn!(
        "the USB-serial adapter {} ({}) holds received bytes up to its latency timer, {ms} ms, \
         before the program sees them, and this user may not set {} to {LOW_LATENCY_TIMER_MS}; \
         this line in /etc/udev/rules.d/99-contingency.rules sets it whenever the adapter is \
         plugged in: {}",
        adapter.tty,
        adapter.driver,
        timer.display(),
        udev_rule(&adapter.driver),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::symlink;

    /// A fake sysfs under `root` in which the character device at `dev` is a USB-serial port
    /// of `subsystem`, its driver `driver`, with a latency timer of `timer` ms if given.
    fn fake_sysfs(root: &Path, dev: &str, subsystem: &str, driver: &str, timer: Option<u16>) {
        let rdev = std::fs::metadata(dev).unwrap().rdev();
        let (major, minor) = (libc::major(rdev), libc::minor(rdev));
        let port = root.join("devices/pci0000:00/usb1/1-1/1-1:1.0/ttyUSB0");
        let tty = port.join("tty/ttyUSB0");
        std::fs::create_dir_all(&tty).unwrap();
        std::fs::create_dir_all(root.join("dev/char")).unwrap();
        std::fs::create_dir_all(root.join(format!("bus/{subsystem}/drivers/{driver}"))).unwrap();
        symlink(&tty, root.join(format!("dev/char/{major}:{minor}"))).unwrap();
        symlink(&port, tty.join("device")).unwrap();
        symlink(
            root.join(format!("bus/{subsystem}")),
            port.join("subsystem"),
        )
        .unwrap();
        let driver_dir = root.join(format!("bus/{subsystem}/drivers/{driver}"));
        symlink(driver_dir, port.join("driver")).unwrap();
        if let Some(ms) = timer {
            std::fs::write(port.join("latency_timer"), format!("{ms}\n")).unwrap();
        }
    }

    fn tmp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("usb-serial-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_usb_serial_port_is_found_by_its_device_number_through_any_link() {
        let root = tmp("found");
        // /dev/null stands in for the adapter's character device.
        fake_sysfs(&root, "/dev/null", "usb-serial", "ftdi_sio", Some(16));
        let device = adapter_device(&root, "/dev/null").expect("a USB-serial port");
        assert_eq!(file_name(&device.tty).unwrap(), "ttyUSB0");
        let link = root.join("by-id");
        symlink("/dev/null", &link).unwrap();
        assert!(adapter_device(&root, link.to_str().unwrap()).is_some());
        // Not a character device, or none in sysfs: no adapter.
        assert!(adapter_device(&root, root.to_str().unwrap()).is_none());
        assert!(adapter_device(&root, "/dev/zero").is_none());
    }

    #[test]
    fn a_timer_over_a_millisecond_is_set_to_one_and_both_are_told() {
        let root = tmp("set");
        fake_sysfs(&root, "/dev/null", "usb-serial", "ftdi_sio", Some(16));
        let port = std::fs::File::open("/dev/null").unwrap();
        let adapter = tune_under(&root, "/dev/null", &port).expect("an adapter");
        assert_eq!(
            adapter,
            UsbSerial {
                tty: "ttyUSB0".into(),
                driver: "ftdi_sio".into(),
                latency_timer_found_ms: Some(16),
                latency_timer_ms: Some(1),
                // /dev/null is no serial port: TIOCGSERIAL fails.
                low_latency: false,
            }
        );
        let timer = root.join("devices/pci0000:00/usb1/1-1/1-1:1.0/ttyUSB0/latency_timer");
        assert_eq!(std::fs::read_to_string(timer).unwrap(), "1\n");
        // An adapter without a timer (cp210x) is told as such.
        let root = tmp("none");
        fake_sysfs(&root, "/dev/null", "usb-serial", "cp210x", None);
        let adapter = tune_under(&root, "/dev/null", &port).expect("an adapter");
        assert_eq!(
            (adapter.latency_timer_found_ms, adapter.latency_timer_ms),
            (None, None)
        );
        assert_eq!(adapter.driver, "cp210x");
    }

    #[test]
    fn a_cdc_acm_device_is_no_usb_serial_adapter() {
        let root = tmp("acm");
        fake_sysfs(&root, "/dev/null", "usb", "cdc_acm", None);
        assert!(adapter_device(&root, "/dev/null").is_none());
    }

    #[test]
    fn the_udev_rule_names_the_driver_and_the_timer() {
        assert_eq!(
            udev_rule("ftdi_sio"),
            r#"ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", ATTR{latency_timer}="1""#
        );
        let slow = |ms| UsbSerial {
            tty: "ttyUSB0".into(),
            driver: "ftdi_sio".into(),
            latency_timer_found_ms: Some(16),
            latency_timer_ms: ms,
            low_latency: false,
        };
        assert!(slow(Some(16)).slow());
        assert!(!slow(Some(1)).slow());
        assert!(!slow(None).slow());
    }
}
