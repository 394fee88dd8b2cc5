//! Captures of a device's raw bytes with their arrival times, as pcapng (so Wireshark and
//! other standard tools open them): one interface of link type USER0 (147), µs timestamps,
//! one Enhanced Packet Block per read, holding exactly the bytes that read returned.
//!
//! A raw capture (the bytes alone, as `hw-sim capture` writes) is read too; it has no times.

use pcap_file::DataLink;
use pcap_file::pcapng::blocks::enhanced_packet::EnhancedPacketBlock;
use pcap_file::pcapng::blocks::interface_description::{
    InterfaceDescriptionBlock, InterfaceDescriptionOption,
};
use pcap_file::pcapng::{Block, PcapNgReader, PcapNgWriter};
use std::borrow::Cow;
use std::fs::File;
use std::io::{self, BufWriter, Read, Write};
use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// The first four bytes of a pcapng file (its Section Header Block type).
const PCAPNG_MAGIC: [u8; 4] = [0x0a, 0x0d, 0x0d, 0x0a];

fn pcap_error(e: pcap_file::PcapError) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, e.to_string())
}

/// Writes a capture as the bytes arrive.
pub struct CaptureWriter {
    writer: PcapNgWriter<BufWriter<File>>,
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
        let mut writer = PcapNgWriter::new(BufWriter::new(file)).map_err(pcap_error)?;
        let interface = InterfaceDescriptionBlock {
            linktype: DataLink::USER0,
            snaplen: 0,
            options: vec![InterfaceDescriptionOption::IfName(Cow::Owned(
                name.to_owned(),
            ))],
        };
        writer.write_pcapng_block(interface).map_err(pcap_error)?;
        Ok(CaptureWriter { writer })
    }

    /// Appends the bytes of one read, stamped with `arrival` (wall clock).
    pub fn write(&mut self, arrival: SystemTime, bytes: &[u8]) -> io::Result<()> {
        let timestamp = arrival.duration_since(UNIX_EPOCH).unwrap_or_default();
        let block = EnhancedPacketBlock {
            interface_id: 0,
            timestamp,
            original_len: u32::try_from(bytes.len()).unwrap_or(u32::MAX),
            data: Cow::Borrowed(bytes),
            options: Vec::new(),
        };
        self.writer.write_pcapng_block(block).map_err(pcap_error)?;
        Ok(())
    }

    /// Flushes what was written to the file.
    pub fn flush(&mut self) -> io::Result<()> {
        self.writer.get_mut().flush()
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

/// Reads a capture, pcapng or raw, as its chunks (a raw capture is one chunk).
pub fn read_capture(path: &Path) -> io::Result<Vec<Chunk>> {
    let mut file = File::open(path)?;
    let mut all = Vec::new();
    file.read_to_end(&mut all)?;
    if !all.starts_with(&PCAPNG_MAGIC) {
        return Ok(vec![Chunk {
            arrival: None,
            bytes: all,
        }]);
    }
    let mut reader = PcapNgReader::new(&all[..]).map_err(pcap_error)?;
    let mut chunks = Vec::new();
    while let Some(block) = reader.next_block() {
        if let Block::EnhancedPacket(p) = block.map_err(pcap_error)? {
            chunks.push(Chunk {
                arrival: Some(p.timestamp),
                bytes: p.data.into_owned(),
            });
        }
    }
    Ok(chunks)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capture_reads_back_chunk_by_chunk_with_its_times() {
        let dir = std::env::temp_dir().join(format!("capture-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("imu.pcapng");
        let t0 = UNIX_EPOCH + Duration::from_micros(1_767_225_600_123_456);
        let mut w = CaptureWriter::create(&path, "imu0").unwrap();
        w.write(t0, b"\xa7\x4f abc").unwrap();
        w.write(t0 + Duration::from_micros(7812), b"").unwrap();
        w.write(t0 + Duration::from_millis(20), b"de").unwrap();
        w.flush().unwrap();
        let chunks = read_capture(&path).unwrap();
        assert_eq!(chunks.len(), 3);
        assert_eq!(chunks[0].bytes, b"\xa7\x4f abc");
        assert_eq!(
            chunks[1].arrival.unwrap() - chunks[0].arrival.unwrap(),
            Duration::from_micros(7812)
        );
        assert_eq!(chunks[2].bytes, b"de");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "{mode:o}");
        }
        std::fs::write(&path, b"raw bytes").unwrap();
        assert_eq!(
            read_capture(&path).unwrap(),
            [Chunk {
                arrival: None,
                bytes: b"raw bytes".to_vec()
            }]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
