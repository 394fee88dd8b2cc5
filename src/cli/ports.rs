//! `contingency ports`: the serial ports this machine has, with USB ids where the system
//! gives them (an Opal access point is a USB serial device), and the Bluetooth RFCOMM ports
//! `rfcomm bind` made (a Shimmer3 is one: `shimmer:/dev/rfcommN`).

use serde::Serialize;
use std::io::{self, Write};

/// List the serial ports, with USB vendor and product ids where the system gives them, and
/// the Bluetooth RFCOMM ports (`/dev/rfcomm*`, a Shimmer3 bound with `rfcomm bind`).
#[derive(Debug, Clone, clap::Args)]
pub struct PortsArgs {
    /// Print one JSON array of `{"path","kind","vid","pid","description"}`.
    #[arg(long)]
    pub json: bool,
}

/// `contingency ports`: the exit status, the error on standard error.
pub fn exec(args: &PortsArgs) -> std::process::ExitCode {
    let result = run(args.json, &mut io::stdout().lock());
    super::exit(result.map_err(super::output::OutputError::Stdout), |e| {
        Some(e)
    })
}

/// One port.
#[derive(Debug, Serialize)]
pub struct Port {
    /// Its path, for `serial:PATH`.
    pub path: String,
    /// `usb`, `pci`, `bluetooth`, `rfcomm` or `unknown`.
    pub kind: &'static str,
    /// USB vendor id, hex.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vid: Option<String>,
    /// USB product id, hex.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pid: Option<String>,
    /// USB manufacturer, product and serial number, as the device reports them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
}

/// Where the RFCOMM ports are: `CONTINGENCY_DEV` (a test's directory), else `/dev`.
const DEV_VARIABLE: &str = "CONTINGENCY_DEV";

/// The RFCOMM ports in the device directory (`rfcomm bind` makes `/dev/rfcommN`; the kernel
/// lists them in no bus the serial crate reads).
fn rfcomm_ports() -> Vec<Port> {
    let dev =
        std::env::var_os(DEV_VARIABLE).map_or_else(|| "/dev".into(), std::path::PathBuf::from);
    rfcomm_ports_in(&dev)
}

fn rfcomm_ports_in(dev: &std::path::Path) -> Vec<Port> {
    let Ok(entries) = std::fs::read_dir(dev) else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("rfcomm"))
        .map(|e| Port {
            path: e.path().display().to_string(),
            kind: "rfcomm",
            vid: None,
            pid: None,
            description: Some("Bluetooth serial port (a Shimmer3: shimmer:PATH)".into()),
        })
        .collect()
}

/// The ports, sorted by path. A system without `/sys/class/tty` (some containers) has no
/// serial ones, but may have RFCOMM ports.
pub fn ports() -> io::Result<Vec<Port>> {
    let mut ports = rfcomm_ports();
    if cfg!(target_os = "linux") && !std::path::Path::new("/sys/class/tty").is_dir() {
        return Ok(ports);
    }
    let serial: Vec<Port> = serialport::available_ports()
        .map_err(io::Error::from)?
        .into_iter()
        .map(|p| match p.port_type {
            serialport::SerialPortType::UsbPort(u) => {
                let description: Vec<String> = [u.manufacturer, u.product, u.serial_number]
                    .into_iter()
                    .flatten()
                    .collect();
                Port {
                    path: p.port_name,
                    kind: "usb",
                    vid: Some(format!("{:04x}", u.vid)),
                    pid: Some(format!("{:04x}", u.pid)),
                    description: (!description.is_empty()).then(|| description.join(", ")),
                }
            }
            other => Port {
                path: p.port_name,
                kind: match other {
                    serialport::SerialPortType::PciPort => "pci",
                    serialport::SerialPortType::BluetoothPort => "bluetooth",
                    _ => "unknown",
                },
                vid: None,
                pid: None,
                description: None,
            },
        })
        .filter(|p| !ports.iter().any(|r| r.path == p.path))
        .collect();
    ports.extend(serial);
    ports.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(ports)
}

/// Prints the ports, one per line or as one JSON array.
pub fn run(json: bool, out: &mut dyn Write) -> io::Result<()> {
    let ports = ports()?;
    if json {
        serde_json::to_writer(&mut *out, &ports)?;
        writeln!(out)?;
    } else if ports.is_empty() {
        writeln!(out, "no serial ports")?;
    } else {
        for p in &ports {
            let usb = match (&p.vid, &p.pid) {
                (Some(v), Some(d)) => format!("  usb {v}:{d}"),
                _ => String::new(),
            };
            let scheme = if p.kind == "rfcomm" {
                "shimmer"
            } else {
                "serial"
            };
            writeln!(
                out,
                "{scheme}:{}  {}{usb}  {}",
                p.path,
                p.kind,
                p.description.as_deref().unwrap_or("")
            )?;
        }
    }
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfcomm_ports_are_listed_as_shimmer_addresses() {
        let dev = std::env::temp_dir().join(format!("ports-{}", std::process::id()));
        std::fs::create_dir_all(&dev).unwrap();
        for name in ["rfcomm0", "rfcomm1", "ttyS0"] {
            std::fs::write(dev.join(name), b"").unwrap();
        }
        let mut found: Vec<String> = rfcomm_ports_in(&dev).into_iter().map(|p| p.path).collect();
        found.sort();
        let expected: Vec<String> = ["rfcomm0", "rfcomm1"]
            .iter()
            .map(|n| dev.join(n).display().to_string())
            .collect();
        assert_eq!(found, expected);
        assert!(rfcomm_ports_in(&dev.join("missing")).is_empty());
        std::fs::remove_dir_all(&dev).unwrap();
    }
}
