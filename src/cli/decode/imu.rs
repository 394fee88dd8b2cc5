//! `contingency decode imu`: decode an IMU access-point byte capture.
//!
//! The capture — raw bytes, or the pcapng the access-point driver records — is fed to the
//! protocol crate's streaming decoder, the same one the live reader uses, so what this tool
//! shows is what a session would have seen.

use super::{DecodeError, Format};
use contingency_drivers::capture::read_capture;
use contingency_protocol::imu::{DecodeStats, Decoder, Event, Kind, Repr, flag_names};
use serde::Serialize;
use std::io::{self, Write};
use std::path::Path;

/// Decodes the capture at `path`, writing frames to `out` and one line per corrupt candidate
/// to `diagnostics`. Returns the decoder's totals.
pub fn decode_file(
    path: &Path,
    format: Format,
    out: &mut dyn Write,
    diagnostics: &mut dyn Write,
) -> Result<DecodeStats, DecodeError> {
    let read_error = |source| DecodeError::Read {
        path: path.to_owned(),
        source,
    };
    // A pcapng capture (what the driver records) or the raw bytes.
    let capture = read_capture(path).map_err(read_error)?;
    for damage in &capture.damage {
        writeln!(diagnostics, "warning: {}: {damage}", path.display())?;
    }
    let chunks = capture.chunks;
    let mut decoder = Decoder::new();
    let mut printer = Printer {
        format,
        out,
        diagnostics,
        failed: None,
    };
    if format == Format::Table {
        printer.header();
    }
    for chunk in &chunks {
        decoder.feed(&chunk.bytes, |event| printer.event(event));
        printer.check()?;
    }
    decoder.finish();
    decoder.drain(|event| printer.event(event));
    printer.check()?;
    let stats = *decoder.stats();
    printer.summary(&stats)?;
    Ok(stats)
}

/// Writes events as they come; the first write error is kept and reported after the batch.
struct Printer<'w> {
    format: Format,
    out: &'w mut dyn Write,
    diagnostics: &'w mut dyn Write,
    failed: Option<io::Error>,
}

#[derive(Serialize)]
struct FrameLine<'r, 'a> {
    offset: u64,
    #[serde(flatten)]
    repr: &'r Repr<'a>,
}

impl Printer<'_> {
    fn check(&mut self) -> Result<(), DecodeError> {
        self.failed.take().map_or(Ok(()), |e| Err(e.into()))
    }

    fn header(&mut self) {
        let r = writeln!(self.out, "{:>10}  {:<12}  details", "offset", "kind");
        self.keep(r);
    }

    fn event(&mut self, event: Event<'_>) {
        if self.failed.is_some() {
            return;
        }
        let r = match (self.format, event) {
            (Format::Json, Event::Frame { offset, repr }) => serde_json::to_writer(
                &mut *self.out,
                &FrameLine {
                    offset,
                    repr: &repr,
                },
            )
            .map_err(io::Error::from)
            .and_then(|()| writeln!(self.out)),
            (Format::Table, Event::Frame { offset, repr }) => {
                writeln!(
                    self.out,
                    "{offset:>10}  {:<12}  {}",
                    repr.kind(),
                    details(&repr)
                )
            }
            (Format::Json, Event::Corrupt { offset, error }) => {
                writeln!(
                    self.diagnostics,
                    "offset {offset}: corrupt candidate: {error}"
                )
            }
            (Format::Table, Event::Corrupt { offset, error }) => {
                writeln!(self.out, "{offset:>10}  {:<12}  {error}", "CORRUPT")
            }
            (Format::Table, Event::Skipped { offset, len }) => {
                writeln!(
                    self.out,
                    "{offset:>10}  {:<12}  {len} bytes in no frame",
                    "skipped"
                )
            }
            (Format::Json, Event::Skipped { .. }) => Ok(()),
        };
        self.keep(r);
    }

    fn keep(&mut self, r: io::Result<()>) {
        if let Err(e) = r {
            self.failed.get_or_insert(e);
        }
    }

    fn summary(&mut self, stats: &DecodeStats) -> Result<(), DecodeError> {
        let seen = Kind::ALL.into_iter().filter(|k| stats.frames_of(*k) > 0);
        match self.format {
            Format::Json => {
                let frames: serde_json::Map<String, serde_json::Value> = seen
                    .map(|k| (k.name().to_owned(), stats.frames_of(k).into()))
                    .collect();
                let line = serde_json::json!({"summary": {
                    "frames": frames,
                    "corrupt": stats.corrupt,
                    "skipped_bytes": stats.skipped_bytes,
                }});
                writeln!(self.out, "{line}")?;
            }
            Format::Table => {
                writeln!(self.out)?;
                writeln!(self.out, "{} frames", stats.total_frames())?;
                for kind in seen {
                    writeln!(self.out, "  {:<12} {}", kind.name(), stats.frames_of(kind))?;
                }
                writeln!(self.out, "{} corrupt candidates", stats.corrupt)?;
                writeln!(self.out, "{} bytes in no frame", stats.skipped_bytes)?;
            }
        }
        self.out.flush()?;
        Ok(())
    }
}

/// One line of a frame's fields for the table.
fn details(repr: &Repr<'_>) -> String {
    let v3 = |v: [f32; 3]| format!("[{:9.4} {:9.4} {:9.4}]", v[0], v[1], v[2]);
    match repr {
        Repr::Sample(s) => format!(
            "sensor {} #{} t={}us accel={} gyro={} mag={} temp={:.2}C latency={}us status={}",
            s.sensor_id,
            s.counter,
            s.timestamp_us,
            v3(s.accel),
            v3(s.gyro),
            v3(s.mag),
            f32::from(s.temperature_cdeg) / 100.0,
            s.latency_us,
            names(&s.status)
        ),
        Repr::Status(s) => format!(
            "ap_time={}us state={} online={} rate={} dropped={}",
            s.ap_time_us,
            s.state.name(),
            s.sensors_online,
            s.rate
                .map_or("none".to_owned(), |r| format!("{}Hz", r.hz())),
            s.dropped_records
        ),
        Repr::Reply(r) => format!("seq {} {} -> {}", r.seq, r.command, r.code.name()),
        Repr::Identity(i) => format!(
            "seq {} protocol {} firmware {}.{}.{} serial {} max_sensors {}",
            i.seq,
            i.protocol_version,
            i.firmware[0],
            i.firmware[1],
            i.firmware[2],
            i.serial_number,
            i.max_sensors
        ),
        Repr::DeviceList(d) => {
            let sensors: Vec<String> = d
                .sensors
                .iter()
                .map(|s| {
                    format!(
                        "{} ({}, {}%, {} dBm)",
                        s.sensor_id,
                        names(&s.flags),
                        s.battery_pct,
                        s.rssi_dbm
                    )
                })
                .collect();
            format!("seq {} sensors: {}", d.seq, sensors.join(", "))
        }
        Repr::Configure(c) => {
            let ids: Vec<String> = c.sensors.iter().map(|id| id.to_string()).collect();
            format!(
                "seq {} rate {}Hz sensors {}",
                c.seq,
                c.rate.hz(),
                ids.join(" ")
            )
        }
        Repr::TimeSync { seq, time_us } => format!("seq {seq} time={time_us}us"),
        Repr::Identify { seq }
        | Repr::ListSensors { seq }
        | Repr::Start { seq }
        | Repr::Stop { seq } => {
            format!("seq {seq}")
        }
    }
}

/// Flag names joined by `|`, or `-` when none is set.
fn names<F: bitflags::Flags>(flags: &F) -> String {
    let all: Vec<String> = flag_names(flags).collect();
    if all.is_empty() {
        "-".to_owned()
    } else {
        all.join("|")
    }
}
