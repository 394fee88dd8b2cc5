//! A Shimmer3 SD log (`.bin`, as LogAndStream and SDLog write it): a 256-byte header, then
//! buffers of samples back to back, each led by a 9-byte sync record when the trial was
//! synchronised.
//!
//! A sample is a data packet without its `00`: the 24-bit timestamp and the values in the
//! firmware's order, which the header's sensor bitmask gives (the header has no channel
//! list, so the magnetometer chip must be known: [`MagChip`]). Timestamps become absolute by
//! the header's 40-bit initial timestamp and its RTC offset ([`SdLog::ticks`]); a synchronised
//! trial's clock offsets fit a line that is taken off them, as the vendor software does.

use super::calibration::{BLOCK_LEN, Block, Sensor};
use super::channel::MagChip;
use super::clock::{Unwrap24, fit_line};
use super::error::ShimmerError;
use super::layout::{Layout, MAX_CHANNELS};
use super::sensors::SensorSet;

/// Bytes of a Shimmer3 header.
pub const HEADER_LEN: usize = 256;
/// Bytes a buffer may fill.
pub const BUFFER_LEN: usize = 512;
/// Bytes of a sync record.
pub const SYNC_LEN: usize = 9;

/// The header's fields this program uses (offsets: `docs/shimmer-protocol.md`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SdHeader {
    /// Sampling-rate divider (bytes 0–1, LE).
    pub divider: u16,
    /// Buffer size (byte 2).
    pub buffer_size: u8,
    /// Sensor bitmask (bytes 3–5).
    pub sensors: SensorSet,
    /// Config setup bytes 0–3 (bytes 8–11).
    pub config: [u8; 4],
    /// Trial config (bytes 16–17): byte 16's bit 0x04 is time sync.
    pub trial_config: [u8; 2],
    /// The device's Bluetooth address (bytes 24–29).
    pub mac: [u8; 6],
    /// Hardware version (bytes 30–31, MSB first): 3 is a Shimmer3.
    pub hardware: u16,
    /// Firmware id, major, minor, internal (bytes 34–39, MSB first).
    pub firmware: (u16, u16, u8, u8),
    /// Ticks since 1970 at device counter 0 (bytes 44–51, BE); 0 if the RTC was never set.
    pub rtc_diff: u64,
    /// When the configuration was made, Unix s (bytes 52–55, BE).
    pub config_time: u32,
    /// Calibration blocks: wide-range accelerometer, gyroscope, magnetometer, low-noise
    /// accelerometer (bytes 76, 97, 118, 139).
    pub calibration: [(Sensor, Block); 4],
    /// The 40-bit counter at the first sample (byte 251 bits 32–39, bytes 252–255 LE).
    pub initial_ts: u64,
}

/// Where the header's calibration blocks sit.
const CALIBRATION_AT: [(Sensor, usize); 4] = [
    (Sensor::WrAccel, 76),
    (Sensor::Gyro, 97),
    (Sensor::Mag, 118),
    (Sensor::LnAccel, 139),
];

impl SdHeader {
    /// The header in `bytes` (at least 256).
    pub fn parse(bytes: &[u8]) -> Result<SdHeader, ShimmerError> {
        let h = bytes.get(..HEADER_LEN).ok_or(ShimmerError::Short {
            what: "SD log header",
            needed: HEADER_LEN,
            got: bytes.len(),
        })?;
        let be16 = |i: usize| u16::from_be_bytes([h[i], h[i + 1]]);
        let mut calibration = [(Sensor::WrAccel, Block::default()); 4];
        for (slot, (sensor, at)) in calibration.iter_mut().zip(CALIBRATION_AT) {
            *slot = (sensor, Block::parse(&h[at..at + BLOCK_LEN])?);
        }
        Ok(SdHeader {
            divider: u16::from_le_bytes([h[0], h[1]]),
            buffer_size: h[2],
            sensors: SensorSet([h[3], h[4], h[5]]),
            config: [h[8], h[9], h[10], h[11]],
            trial_config: [h[16], h[17]],
            mac: [h[24], h[25], h[26], h[27], h[28], h[29]],
            hardware: be16(30),
            firmware: (be16(34), be16(36), h[38], h[39]),
            rtc_diff: u64::from_be_bytes(h[44..52].try_into().unwrap_or([0; 8])),
            config_time: u32::from_be_bytes([h[52], h[53], h[54], h[55]]),
            calibration,
            initial_ts: (u64::from(h[251]) << 32)
                | u64::from(u32::from_le_bytes([h[252], h[253], h[254], h[255]])),
        })
    }

    /// The header's 256 bytes (fields this type does not hold are 0).
    pub fn emit(&self) -> [u8; HEADER_LEN] {
        let mut h = [0u8; HEADER_LEN];
        h[0..2].copy_from_slice(&self.divider.to_le_bytes());
        h[2] = self.buffer_size;
        h[3..6].copy_from_slice(&self.sensors.0);
        h[8..12].copy_from_slice(&self.config);
        h[16..18].copy_from_slice(&self.trial_config);
        h[24..30].copy_from_slice(&self.mac);
        h[30..32].copy_from_slice(&self.hardware.to_be_bytes());
        h[34..36].copy_from_slice(&self.firmware.0.to_be_bytes());
        h[36..38].copy_from_slice(&self.firmware.1.to_be_bytes());
        h[38] = self.firmware.2;
        h[39] = self.firmware.3;
        h[44..52].copy_from_slice(&self.rtc_diff.to_be_bytes());
        h[52..56].copy_from_slice(&self.config_time.to_be_bytes());
        for ((_, block), (_, at)) in self.calibration.iter().zip(CALIBRATION_AT) {
            h[at..at + BLOCK_LEN].copy_from_slice(&block.emit());
        }
        h[251] = (self.initial_ts >> 32) as u8;
        h[252..256].copy_from_slice(&(self.initial_ts as u32).to_le_bytes());
        h
    }

    /// Whether each buffer begins with a sync record.
    pub fn synchronised(&self) -> bool {
        self.trial_config[0] & 0x04 != 0
    }

    /// The device name the vendor software gives it: `Shimmer_` and the address's last 4 hex.
    pub fn device_name(&self) -> String {
        format!("Shimmer_{:02X}{:02X}", self.mac[4], self.mac[5])
    }

    /// The block for `sensor`.
    pub fn block(&self, sensor: Sensor) -> Block {
        self.calibration
            .iter()
            .find(|(s, _)| *s == sensor)
            .map_or_else(Block::default, |(_, b)| *b)
    }

    /// Samples per buffer for samples of `sample_len` bytes.
    pub fn samples_per_buffer(&self, sample_len: usize) -> usize {
        let sync = if self.synchronised() { SYNC_LEN } else { 0 };
        (BUFFER_LEN - sync) / sample_len.max(1)
    }
}

/// A sync record: the clock's offset from the master's when the buffer was written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncRecord {
    /// 0: this clock is ahead of the master's; 1: behind.
    pub flag: u8,
    /// The offset's size, ticks.
    pub magnitude: u64,
}

impl SyncRecord {
    /// The 9 bytes; `None` for the firmware's "no new measurement" (magnitude all `FF`).
    pub fn parse(bytes: &[u8; SYNC_LEN]) -> Option<SyncRecord> {
        let magnitude = u64::from_le_bytes(bytes[1..].try_into().unwrap_or([0xFF; 8]));
        (magnitude != u64::MAX).then_some(SyncRecord {
            flag: bytes[0],
            magnitude,
        })
    }

    /// Local minus master, ticks.
    pub fn offset(&self) -> f64 {
        let sign = 1.0 - 2.0 * f64::from(self.flag);
        sign * self.magnitude as f64
    }
}

/// A whole SD log, read.
#[derive(Debug, Clone, PartialEq)]
pub struct SdLog {
    /// Its header.
    pub header: SdHeader,
    /// The samples' layout.
    pub layout: Layout,
    /// Each sample's 24-bit timestamp.
    pub timestamps: Vec<u32>,
    /// Each sample's values, `layout.channels().len()` per sample, row after row.
    pub values: Vec<i32>,
    /// Sync records: the index of the buffer's first sample and the record.
    pub sync: Vec<(usize, SyncRecord)>,
    /// Bytes at the end that made no whole sample (a cut last write).
    pub trailing: usize,
}

impl SdLog {
    /// The log in `bytes`, from a board with magnetometer `chip`.
    pub fn parse(bytes: &[u8], chip: MagChip) -> Result<SdLog, ShimmerError> {
        let header = SdHeader::parse(bytes)?;
        let layout = header.sensors.layout(chip);
        let width = layout.channels().len();
        let sample = layout.sample_len();
        let per_buffer = header.samples_per_buffer(sample);
        let mut log = SdLog {
            header,
            layout,
            timestamps: Vec::new(),
            values: Vec::new(),
            sync: Vec::new(),
            trailing: 0,
        };
        let mut rest = &bytes[HEADER_LEN..];
        let mut row = [0i32; MAX_CHANNELS];
        while !rest.is_empty() {
            if log.header.synchronised() {
                let Some(record) = rest.get(..SYNC_LEN) else {
                    break;
                };
                let record: &[u8; SYNC_LEN] = record.try_into().unwrap_or(&[0xFF; SYNC_LEN]);
                if let Some(r) = SyncRecord::parse(record) {
                    log.sync.push((log.timestamps.len(), r));
                }
                rest = &rest[SYNC_LEN..];
            }
            let mut taken = 0;
            while taken < per_buffer {
                let Some(ts) = log.layout.read(rest, &mut row) else {
                    break;
                };
                log.timestamps.push(ts);
                log.values.extend_from_slice(&row[..width]);
                rest = &rest[sample..];
                taken += 1;
            }
            if taken < per_buffer {
                break;
            }
        }
        log.trailing = rest.len();
        Ok(log)
    }

    /// The values of sample `i`.
    pub fn sample(&self, i: usize) -> &[i32] {
        let w = self.layout.channels().len();
        &self.values[i * w..(i + 1) * w]
    }

    /// Samples read.
    pub fn len(&self) -> usize {
        self.timestamps.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.timestamps.is_empty()
    }

    /// Each sample's time in ticks since 1970 (or since boot, if the RTC was never set): the
    /// unwrapped counter moved to the 40-bit initial timestamp, plus the RTC offset, minus
    /// the sync records' fitted line if `sync` and the trial was synchronised.
    pub fn ticks(&self, sync: bool) -> Vec<f64> {
        let mut unwrap = Unwrap24::default();
        let first = self.timestamps.first().map_or(0, |&t| u64::from(t));
        let base = self
            .header
            .initial_ts
            .wrapping_sub(first)
            .wrapping_add(self.header.rtc_diff);
        let ticks: Vec<f64> = self
            .timestamps
            .iter()
            .map(|&t| unwrap.next(t).wrapping_add(base) as f64)
            .collect();
        if !sync || !self.header.synchronised() {
            return ticks;
        }
        let points: Vec<(f64, f64)> = self
            .sync
            .iter()
            .filter(|(i, _)| *i < ticks.len())
            .map(|(i, r)| (ticks[*i], r.offset()))
            .collect();
        if points.is_empty() {
            return ticks;
        }
        let (slope, intercept) = fit_line(&points);
        ticks.iter().map(|&t| t - (slope * t + intercept)).collect()
    }

    /// Writes a log: `header`, then `timestamps` and `values` (row after row) in buffers, a
    /// sync record before each if the header says so (`sync[k]` for buffer k, else all `FF`).
    pub fn write(
        header: &SdHeader,
        chip: MagChip,
        timestamps: &[u32],
        values: &[i32],
        sync: &[Option<SyncRecord>],
    ) -> Result<Vec<u8>, ShimmerError> {
        let layout = header.sensors.layout(chip);
        let width = layout.channels().len();
        let per_buffer = header.samples_per_buffer(layout.sample_len());
        let mut out = header.emit().to_vec();
        let mut sample = vec![0u8; layout.sample_len()];
        for (k, chunk) in timestamps.chunks(per_buffer.max(1)).enumerate() {
            if header.synchronised() {
                match sync.get(k).copied().flatten() {
                    Some(r) => {
                        out.push(r.flag);
                        out.extend_from_slice(&r.magnitude.to_le_bytes());
                    }
                    None => out.extend_from_slice(&[0xFF; SYNC_LEN]),
                }
            }
            for (j, &ts) in chunk.iter().enumerate() {
                let i = k * per_buffer + j;
                let row =
                    values
                        .get(i * width..(i + 1) * width)
                        .ok_or(ShimmerError::ValueCount {
                            expected: timestamps.len() * width,
                            got: values.len(),
                        })?;
                layout.write(ts, row, &mut sample)?;
                out.extend_from_slice(&sample);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(sync: bool) -> SdHeader {
        SdHeader {
            divider: 448,
            buffer_size: 1,
            sensors: SensorSet([0xE0, 0x30, 0x00]),
            config: [0x4D, 0x6C, 0x0D, 0x08],
            trial_config: [if sync { 0x04 } else { 0x39 }, 0],
            mac: [0x00, 0x06, 0x66, 0xF0, 0x95, 0x2D],
            hardware: 3,
            firmware: (3, 0, 11, 0),
            rtc_diff: 53_392_228_850_327,
            config_time: 1_629_396_763,
            calibration: CALIBRATION_AT.map(|(s, _)| (s, Block::firmware_default(s, 0))),
            initial_ts: 59_722_072,
        }
    }

    #[test]
    fn a_written_log_reads_back_with_its_buffers_and_sync_records() {
        for sync in [false, true] {
            let h = header(sync);
            assert_eq!(SdHeader::parse(&h.emit()).unwrap(), h);
            let n = 40;
            let ts: Vec<u32> = (0..n).map(|i| (0xFF_FF00 + 448 * i) & 0xFF_FFFF).collect();
            let values: Vec<i32> = (0..n as i32 * 13).map(|v| v % 2000).collect();
            let records = [
                Some(SyncRecord {
                    flag: 1,
                    magnitude: 372,
                }),
                None,
                Some(SyncRecord {
                    flag: 0,
                    magnitude: 12,
                }),
            ];
            let mut bytes = SdLog::write(&h, MagChip::Ahtr, &ts, &values, &records).unwrap();
            bytes.extend_from_slice(&[1, 2, 3]);
            let log = SdLog::parse(&bytes, MagChip::Ahtr).unwrap();
            assert_eq!(log.timestamps, ts);
            assert_eq!(log.values, values);
            assert_eq!(log.trailing, 3);
            let ticks = log.ticks(false);
            assert_eq!(ticks[0], (59_722_072 + 53_392_228_850_327u64) as f64);
            assert_eq!(ticks[1] - ticks[0], 448.0, "the wrap is unwrapped");
            if sync {
                assert_eq!(log.sync.len(), 2);
                assert_eq!(log.sync[1].0, 2 * h.samples_per_buffer(29));
                assert_eq!(log.sync[0].1.offset(), -372.0);
            }
        }
    }

    #[test]
    fn a_short_file_is_refused_by_name() {
        let e = SdLog::parse(&[0; 100], MagChip::Ahtr).unwrap_err();
        assert_eq!(e.to_string(), "SD log header: 256 bytes needed, 100 given");
    }
}
