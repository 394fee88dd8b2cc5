//! `contingency decode qi`: decode a capture of qi messaging (the NAO's protocol) bytes.
//!
//! The capture is fed through the protocol crate's streaming decoder, the same one the robot
//! client uses. For an Error message the payload (a dynamic value holding the message) is
//! decoded and its text shown.

use super::{DecodeError, Format};
use contingency_protocol::qi::{
    DEFAULT_MAX_PAYLOAD, DecodeStats, Event, HeaderRepr, MessageDecoder, MessageType, error_message,
};
use serde::Serialize;
use std::fs::File;
use std::io::{self, Read, Write};
use std::path::Path;

/// One message as `--json` prints it.
#[derive(Debug, Serialize)]
struct MessageLine<'a> {
    offset: u64,
    id: u32,
    #[serde(rename = "type")]
    kind: &'static str,
    flags: u8,
    service: u32,
    object: u32,
    action: u32,
    size: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<&'a str>,
}

/// Decodes the capture at `path`, writing messages to `out` and, with `--json`, corrupt
/// candidates to `diagnostics`. Returns the decoder's totals.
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
    let mut file = File::open(path).map_err(read_error)?;
    let mut decoder = MessageDecoder::new(DEFAULT_MAX_PAYLOAD);
    if format == Format::Table {
        writeln!(
            out,
            "{:>10}  {:>6}  {:<10}  {:>5}  {:<16}  {:>8}  details",
            "offset", "id", "type", "flags", "service.obj.act", "size"
        )?;
    }
    let mut chunk = vec![0u8; 64 * 1024];
    let mut done = false;
    while !done {
        match file.read(&mut chunk) {
            Ok(0) => {
                decoder.finish();
                done = true;
            }
            Ok(n) => decoder.push(&chunk[..n]),
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(read_error(e)),
        }
        while let Some(event) = decoder.next_event() {
            print_event(format, event, out, diagnostics)?;
        }
    }
    let stats = decoder.stats();
    match format {
        Format::Json => {
            let line = serde_json::json!({"summary": {
                "messages": stats.total_messages(),
                "corrupt": stats.corrupt,
                "skipped_bytes": stats.skipped_bytes,
            }});
            writeln!(out, "{line}")?;
        }
        Format::Table => {
            writeln!(out)?;
            writeln!(out, "{} messages", stats.total_messages())?;
            for kind in MessageType::ALL {
                let n = stats.messages[usize::from(kind.byte())];
                if n > 0 {
                    writeln!(out, "  {:<12} {n}", kind.name())?;
                }
            }
            writeln!(out, "{} corrupt candidates", stats.corrupt)?;
            writeln!(out, "{} bytes in no message", stats.skipped_bytes)?;
        }
    }
    out.flush()?;
    Ok(stats)
}

fn print_event(
    format: Format,
    event: Event<'_>,
    out: &mut dyn Write,
    diagnostics: &mut dyn Write,
) -> io::Result<()> {
    match (format, event) {
        (
            Format::Json,
            Event::Message {
                offset,
                header,
                payload,
            },
        ) => {
            let error = (header.kind == MessageType::Error).then(|| error_message(payload));
            let line = message_line(offset, &header, error.as_deref());
            serde_json::to_writer(&mut *out, &line)?;
            writeln!(out)
        }
        (
            Format::Table,
            Event::Message {
                offset,
                header,
                payload,
            },
        ) => {
            let details = if header.kind == MessageType::Error {
                error_message(payload).replace('\n', " ")
            } else {
                String::new()
            };
            writeln!(
                out,
                "{offset:>10}  {:>6}  {:<10}  {:>#5x}  {:<16}  {:>8}  {details}",
                header.id,
                header.kind.name(),
                header.flags.bits(),
                format!("{}.{}.{}", header.service, header.object, header.action),
                header.size
            )
        }
        (Format::Json, Event::Corrupt { offset, error }) => {
            writeln!(diagnostics, "offset {offset}: corrupt candidate: {error}")
        }
        (Format::Table, Event::Corrupt { offset, error }) => {
            writeln!(out, "{offset:>10}  {:>6}  {:<10}  {error}", "", "CORRUPT")
        }
        (Format::Table, Event::Skipped { offset, len }) => {
            writeln!(
                out,
                "{offset:>10}  {:>6}  {:<10}  {len} bytes in no message",
                "", "skipped"
            )
        }
        (Format::Json, Event::Skipped { .. }) => Ok(()),
    }
}

fn message_line<'a>(offset: u64, h: &HeaderRepr, error: Option<&'a str>) -> MessageLine<'a> {
    MessageLine {
        offset,
        id: h.id,
        kind: h.kind.name(),
        flags: h.flags.bits(),
        service: h.service,
        object: h.object,
        action: h.action,
        size: h.size,
        error,
    }
}
