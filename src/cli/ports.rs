//! `contingency ports`: the serial ports this machine has, with USB ids where the system
//! gives them (an Opal access point is a USB serial device).

use serde::Serialize;
use std::io::{self, Write};

/// List the serial ports, with USB vendor and product ids where the system gives them.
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
    /// `usb`, `pci`, `bluetooth` or `unknown`.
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

/// The ports, sorted by path. A system without `/sys/class/tty` (some containers) has none.
pub fn ports() -> io::Result<Vec<Port>> {
    if cfg!(target_os = "linux") && !std::path::Path::new("/sys/class/tty").is_dir() {
        return Ok(Vec::new());
    }
    let mut ports: Vec<Port> = serialport::available_ports()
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
        .collect();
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
            writeln!(
                out,
                "serial:{}  {}{usb}  {}",
                p.path,
                p.kind,
                p.description.as_deref().unwrap_or("")
            )?;
        }
    }
    out.flush()
}
