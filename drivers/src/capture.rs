//! Captures of a device's raw bytes with their arrival times, as pcapng (so Wireshark and
//! other standard tools open them): one interface of link type USER0 (147), ns timestamps
//! (`if_tsresol` 9, which the `pcap-file` crate's reader assumes whatever the option says),
//! one Enhanced Packet Block per read, holding exactly the bytes that read returned.
//!
//! A raw capture (the bytes alone, as `hw-sim capture` writes) is read too; it has no times.

use pcap_file::pcapng::blocks::interface_description::{
    InterfaceDescriptionBlock, InterfaceDescriptionOption,
};
use pcap_file::pcapng::{Block, PcapNgParser, PcapNgWriter};
use pcap_file::{DataLink, Endianness};
use std::borrow::Cow;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The first four bytes of a pcapng file (its Section Header Block type).
const PCAPNG_MAGIC: [u8; 4] = [0x0a, 0x0d, 0x0d, 0x0a];

fn pcap_error(e: pcap_file::PcapError) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, e.to_string())
}

/// The capture's buffer: far more than the reader lets gather before it flushes (after
/// handing on a read's samples: [`crate::imu_ap`]), so that it never passes its bytes to
/// the system by filling up while a read waits to be handed on. With the default 8 KiB that
/// write fell before about one read in 26 at 4 × 128 Hz, on the reward's way (BENCHMARKS.md,
/// issue 19).
const CAPTURE_BUFFER: usize = 256 * 1024;

/// The pcapng block type of an Enhanced Packet Block.
const ENHANCED_PACKET: u32 = 6;

/// Writes a capture as the bytes arrive.
pub struct CaptureWriter {
    writer: PcapNgWriter<BufWriter<File>>,
    clock: ArrivalClock,
    /// The first write that failed (the disk full): every later write and flush fails with
    /// it, so the loss is reported, not skipped over.
    failed: Option<(io::ErrorKind, String)>,
    /// Its file's name, for the failure's message.
    file: String,
}

/// Arrival times from the monotonic clock the reader reads anyway: the wall clock when the
/// capture was opened plus the monotonic time since. One clock read a read instead of two,
/// and a wall-clock step during a session does not tear the capture's timing.
#[derive(Debug, Clone, Copy)]
struct ArrivalClock {
    opened_wall: Duration,
    opened_at: Instant,
}

impl ArrivalClock {
    fn now() -> ArrivalClock {
        ArrivalClock {
            opened_wall: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .unwrap_or_default(),
            opened_at: Instant::now(),
        }
    }

    /// `at`, as time since 1970.
    fn since_epoch(&self, at: Instant) -> Duration {
        self.opened_wall + at.saturating_duration_since(self.opened_at)
    }
}

impl std::fmt::Debug for CaptureWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CaptureWriter").finish_non_exhaustive()
    }
}

impl CaptureWriter {
    /// Creates `path` (owner-only: captures are research data) with the section header and
    /// the interface `name`.
    pub fn create(path: &Path, name: &str) -> io::Result<CaptureWriter> {
        let mut options = std::fs::OpenOptions::new();
        options.write(true).create(true).truncate(true);
        #[cfg(unix)]
        std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
        let file = options.open(path)?;
        let buffered = BufWriter::with_capacity(CAPTURE_BUFFER, file);
        let mut writer =
            PcapNgWriter::with_endianness(buffered, Endianness::Little).map_err(pcap_error)?;
        let interface = InterfaceDescriptionBlock {
            linktype: DataLink::USER0,
            snaplen: 0,
            options: vec![
                InterfaceDescriptionOption::IfName(Cow::Owned(name.to_owned())),
                InterfaceDescriptionOption::IfTsResol(9),
            ],
        };
        writer.write_pcapng_block(interface).map_err(pcap_error)?;
        Ok(CaptureWriter {
            writer,
            clock: ArrivalClock::now(),
            failed: None,
            file: path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            ),
        })
    }

    /// Appends the bytes of one read that returned at `at`.
    pub fn write_at(&mut self, at: Instant, bytes: &[u8]) -> io::Result<()> {
        self.write(self.clock.since_epoch(at), bytes)
    }

    /// Appends the bytes of one read, stamped with `arrival` (time since 1970). The block is
    /// laid out here, in the section's byte order (little-endian), in four copies into the
    /// buffer: `pcap-file`'s writer took one small write per field, at 128 reads a second on
    /// the reward's way.
    pub fn write(&mut self, arrival: Duration, bytes: &[u8]) -> io::Result<()> {
        self.failed()?;
        let written = self.write_block(arrival, bytes);
        self.keep(written)
    }

    /// Its file's name.
    pub fn name(&self) -> &str {
        &self.file
    }

    /// The failure every write after the first failed one repeats.
    fn failed(&self) -> io::Result<()> {
        match &self.failed {
            Some((kind, message)) => Err(io::Error::new(*kind, message.clone())),
            None => Ok(()),
        }
    }

    /// Remembers a failure.
    fn keep(&mut self, outcome: io::Result<()>) -> io::Result<()> {
        if let Err(e) = &outcome {
            self.failed = Some((e.kind(), e.to_string()));
        }
        outcome
    }

    fn write_block(&mut self, arrival: Duration, bytes: &[u8]) -> io::Result<()> {
        let too_long = || io::Error::new(io::ErrorKind::InvalidInput, "a read over 4 GiB");
        let len = u32::try_from(bytes.len()).map_err(|_| too_long())?;
        let pad = (4 - bytes.len() % 4) % 4;
        let total = u32::try_from(32 + bytes.len() + pad).map_err(|_| too_long())?;
        let ns = u64::try_from(arrival.as_nanos()).unwrap_or(u64::MAX);
        let fields = [
            ENHANCED_PACKET,
            total,
            0,
            (ns >> 32) as u32,
            ns as u32,
            len,
            len,
        ];
        let mut head = [0u8; 28];
        for (at, field) in head.chunks_exact_mut(4).zip(fields) {
            at.copy_from_slice(&field.to_le_bytes());
        }
        let out = self.writer.get_mut();
        out.write_all(&head)?;
        out.write_all(bytes)?;
        out.write_all(&[0u8; 3][..pad])?;
        out.write_all(&total.to_le_bytes())
    }

    /// Bytes written but not yet passed to the file.
    pub fn buffered(&self) -> usize {
        self.writer.get_ref().buffer().len()
    }

    /// Flushes what was written to the file.
    pub fn flush(&mut self) -> io::Result<()> {
        self.failed()?;
        let flushed = self.writer.get_mut().flush();
        self.keep(flushed)
    }
}

/// One read of a capture: when it arrived (`None` in a raw capture) and its bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Chunk {
    /// Arrival time since 1970, if recorded.
    pub arrival: Option<Duration>,
    /// The bytes.
    pub bytes: Vec<u8>,
}

/// What was wrong with a capture that was read anyway.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CaptureDamage {
    /// The file ends inside a block (the recording process was killed): everything before
    /// the block was read.
    #[error("the capture is cut at byte {offset}: read up to there")]
    Cut {
        /// Where the cut block begins.
        offset: u64,
    },
    /// A damaged block was skipped up to the next block that reads.
    #[error("a damaged block at byte {offset} was skipped ({bytes} bytes)")]
    Skipped {
        /// Where the damage begins.
        offset: u64,
        /// Bytes skipped.
        bytes: u64,
    },
}

/// A capture as read: its chunks, and what was wrong with it.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Capture {
    /// Its reads, in order (a raw capture is one chunk).
    pub chunks: Vec<Chunk>,
    /// Damage passed over, in order.
    pub damage: Vec<CaptureDamage>,
}

/// Reads a capture, pcapng or raw. A pcapng file cut inside a block is read up to the cut; a
/// damaged block is skipped up to the next Enhanced Packet Block that reads; both are
/// reported in [`Capture::damage`]. A file that starts with the pcapng magic but has no
/// valid section header is raw bytes.
pub fn read_capture(path: &Path) -> io::Result<Capture> {
    let all = crate::regular::read(path)?;
    let parsed = all
        .starts_with(&PCAPNG_MAGIC)
        .then(|| PcapNgParser::new(&all).ok())
        .flatten();
    let Some((rem, mut parser)) = parsed else {
        return Ok(Capture {
            chunks: vec![Chunk {
                arrival: None,
                bytes: all,
            }],
            damage: Vec::new(),
        });
    };
    let mut capture = Capture::default();
    let mut rem = rem;
    while !rem.is_empty() {
        let offset = (all.len() - rem.len()) as u64;
        match parser.next_block(rem) {
            Ok((next, block)) => {
                if let Block::EnhancedPacket(p) = block {
                    capture.chunks.push(Chunk {
                        arrival: Some(p.timestamp),
                        bytes: p.data.into_owned(),
                    });
                }
                rem = next;
            }
            Err(_) => match next_packet_block(&mut parser, rem) {
                Some(skip) => {
                    capture.damage.push(CaptureDamage::Skipped {
                        offset,
                        bytes: skip as u64,
                    });
                    rem = &rem[skip..];
                }
                None => {
                    capture.damage.push(CaptureDamage::Cut { offset });
                    break;
                }
            },
        }
    }
    Ok(capture)
}

/// The offset in `rem` (a multiple of 4, blocks being aligned) of the next Enhanced Packet
/// Block that parses whole, if any.
fn next_packet_block(parser: &mut PcapNgParser, rem: &[u8]) -> Option<usize> {
    (4..rem.len()).step_by(4).find(|&k| {
        let type_ = rem.get(k..k + 4);
        let packet = type_ == Some(&[6, 0, 0, 0]) || type_ == Some(&[0, 0, 0, 6]);
        packet
            && matches!(
                parser.next_block(&rem[k..]),
                Ok((_, Block::EnhancedPacket(_)))
            )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn a_capture_reads_back_chunk_by_chunk_with_its_times() {
        let dir = std::env::temp_dir().join(format!("capture-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("imu.pcapng");
        let t0 = Duration::from_micros(1_767_225_600_123_456);
        let mut w = CaptureWriter::create(&path, "imu0").unwrap();
        w.write(t0, b"\xa7\x4f abc").unwrap();
        w.write(t0 + Duration::from_micros(7812), b"").unwrap();
        w.write(t0 + Duration::from_millis(20), b"de").unwrap();
        w.flush().unwrap();
        let chunks = read_capture(&path).unwrap().chunks;
        assert_eq!(chunks.len(), 3);
        assert_eq!(chunks[0].bytes, b"\xa7\x4f abc");
        assert_eq!(
            chunks[1].arrival.unwrap() - chunks[0].arrival.unwrap(),
            Duration::from_micros(7812)
        );
        assert_eq!(
            chunks[0].arrival,
            Some(t0),
            "the arrival read back to the µs"
        );
        assert_eq!(chunks[2].bytes, b"de");
        assert_eq!(chunks[2].arrival, Some(t0 + Duration::from_millis(20)));
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "{mode:o}");
        }
        std::fs::write(&path, b"raw bytes").unwrap();
        assert_eq!(
            read_capture(&path).unwrap().chunks,
            [Chunk {
                arrival: None,
                bytes: b"raw bytes".to_vec()
            }]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_interface_says_its_timestamps_are_nanoseconds_as_the_blocks_hold_them() {
        let dir = std::env::temp_dir().join(format!("capture-tsresol-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("imu.pcapng");
        let mut w = CaptureWriter::create(&path, "imu0").unwrap();
        w.write(Duration::new(1_767_225_600, 123_456_789), b"x")
            .unwrap();
        w.flush().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let (mut rem, mut parser) = PcapNgParser::new(&bytes).unwrap();
        let (next, interface) = parser.next_block(rem).unwrap();
        let Block::InterfaceDescription(interface) = interface else {
            panic!("{interface:?}")
        };
        assert!(
            interface
                .options
                .contains(&InterfaceDescriptionOption::IfTsResol(9))
        );
        rem = next;
        // The block's own timestamp fields, read by hand: nanoseconds since 1970.
        let word = |i: usize| u32::from_le_bytes(rem[i..i + 4].try_into().unwrap());
        let ns = (u64::from(word(12)) << 32) | u64::from(word(16));
        assert_eq!(ns, 1_767_225_600_123_456_789);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A capture of `n` reads of `len` bytes each, and its bytes.
    fn written(dir: &Path, n: u8, len: usize) -> (PathBuf, Vec<u8>) {
        std::fs::create_dir_all(dir).unwrap();
        let path = dir.join("imu.pcapng");
        let mut w = CaptureWriter::create(&path, "imu0").unwrap();
        for i in 0..n {
            w.write(Duration::ZERO, &vec![i; len]).unwrap();
        }
        w.flush().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        (path, bytes)
    }

    #[test]
    fn a_capture_cut_at_any_byte_reads_up_to_the_cut() {
        let dir = std::env::temp_dir().join(format!("capture-cut-{}", std::process::id()));
        let (path, bytes) = written(&dir, 5, 30);
        let whole = read_capture(&path).unwrap();
        assert_eq!((whole.chunks.len(), whole.damage.len()), (5, 0));
        let header = bytes.len() - 5 * (32 + 32);
        for cut in header..bytes.len() {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            let c = read_capture(&path).unwrap();
            let complete = (cut - header) / 64;
            assert_eq!(c.chunks.len(), complete, "cut at {cut}");
            assert!(
                c.chunks
                    .iter()
                    .enumerate()
                    .all(|(i, k)| k.bytes == vec![i as u8; 30])
            );
            let cut_inside = (cut - header) % 64 != 0;
            assert_eq!(
                c.damage,
                if cut_inside {
                    vec![CaptureDamage::Cut {
                        offset: (header + complete * 64) as u64,
                    }]
                } else {
                    vec![]
                },
                "cut at {cut}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_damaged_block_is_skipped_and_a_raw_capture_with_the_magic_stays_raw() {
        let dir = std::env::temp_dir().join(format!("capture-damaged-{}", std::process::id()));
        let (path, mut bytes) = written(&dir, 4, 30);
        let header = bytes.len() - 4 * 64;
        // The second block's length field spoiled.
        bytes[header + 64 + 4] ^= 0x55;
        std::fs::write(&path, &bytes).unwrap();
        let c = read_capture(&path).unwrap();
        let kept: Vec<u8> = c.chunks.iter().map(|k| k.bytes[0]).collect();
        assert_eq!(kept, vec![0, 2, 3]);
        assert_eq!(
            c.damage,
            vec![CaptureDamage::Skipped {
                offset: (header + 64) as u64,
                bytes: 64
            }]
        );
        let raw = [&PCAPNG_MAGIC[..], b"\xa7\x4f raw imu bytes"].concat();
        std::fs::write(&path, &raw).unwrap();
        let c = read_capture(&path).unwrap();
        assert_eq!(
            c.chunks,
            vec![Chunk {
                arrival: None,
                bytes: raw
            }]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
