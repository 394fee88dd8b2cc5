//! `contingency decode qi`: decode a capture of qi messaging (the NAO's protocol) bytes.
//!
//! The capture (a file, or `-`: standard input, such as a live stream piped in) is read
//! asynchronously through the protocol crate's qi codec, a shell over the streaming decoder
//! the robot client uses. For an Error message the payload (a dynamic value holding the message) is
//! decoded and its text shown.

use super::{DecodeError, Format};
use contingency_protocol::codec::QiCodec;
use contingency_protocol::qi::{
    DEFAULT_MAX_PAYLOAD, DecodeStats, Event, HeaderRepr, MessageType, error_message,
};
use serde::Serialize;
use std::io::{self, Write};
use std::path::Path;
use tokio::io::AsyncRead;
use tokio_stream::StreamExt;
use tokio_util::codec::FramedRead;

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
    let file = match path == Path::new("-") {
        true => None,
        false => Some(std::fs::File::open(path).map_err(read_error)?),
    };
    if format == Format::Table {
        writeln!(
            out,
            "{:>10}  {:>6}  {:<10}  {:>5}  {:<16}  {:>8}  details",
            "offset", "id", "type", "flags", "service.obj.act", "size"
        )?;
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .build()
        .map_err(read_error)?;
    let stats = runtime.block_on(async {
        let input: Box<dyn AsyncRead + Unpin> = match file {
            None => Box::new(tokio::io::stdin()),
            Some(file) => Box::new(tokio::fs::File::from_std(file)),
        };
        let codec = QiCodec::new(DEFAULT_MAX_PAYLOAD);
        let mut messages = FramedRead::with_capacity(input, codec, 64 * 1024);
        while let Some(item) = messages.next().await {
            let item = item.map_err(read_error)?;
            print_event(format, item.as_event(), out, diagnostics)?;
        }
        Ok::<_, DecodeError>(messages.decoder().stats())
    })?;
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
