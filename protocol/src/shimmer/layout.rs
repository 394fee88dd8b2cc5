//! A data packet's layout, built from a channel list: where each value sits, how it reads.
//!
//! Over Bluetooth the list comes from the inquiry; in an SD log it is derived from the sensor
//! bitmask ([`super::SensorSet::channels`]). The layout is fixed-size (no allocation), so the
//! reader's hot path decodes a packet without touching the heap.

use super::channel::{ChannelId, Encoding, MagChip};
use super::error::ShimmerError;

/// The most channels one packet can hold: every id of the table once.
pub const MAX_CHANNELS: usize = ChannelId::MAX as usize + 1;

/// Bytes of a sample's timestamp (the low 24 bits of the 32768 Hz counter).
pub const TIMESTAMP_LEN: usize = 3;

/// The channels of a packet, in packet order, with their encodings and offsets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    channels: [ChannelId; MAX_CHANNELS],
    encodings: [Encoding; MAX_CHANNELS],
    /// Offset of each value from the sample's first timestamp byte.
    offsets: [u8; MAX_CHANNELS],
    len: usize,
    /// Bytes of a sample: the timestamp and every value.
    sample_len: usize,
    chip: MagChip,
}

impl Layout {
    /// The layout of `ids` (packet order) on a board with magnetometer `chip`. Refuses an id
    /// the table does not have and an id listed twice, naming it and its position.
    pub fn new(ids: &[u8], chip: MagChip) -> Result<Layout, ShimmerError> {
        if ids.len() > MAX_CHANNELS {
            return Err(ShimmerError::TooManyChannels(ids.len()));
        }
        let mut layout = Layout {
            channels: [ChannelId::LN_ACCEL_X; MAX_CHANNELS],
            encodings: [ChannelId::LN_ACCEL_X.encoding(chip); MAX_CHANNELS],
            offsets: [0; MAX_CHANNELS],
            len: 0,
            sample_len: TIMESTAMP_LEN,
            chip,
        };
        for (position, &id) in ids.iter().enumerate() {
            let channel =
                ChannelId::new(id).ok_or(ShimmerError::UnknownChannel { id, position })?;
            if layout.position(channel).is_some() {
                return Err(ShimmerError::RepeatedChannel { id, position });
            }
            let encoding = channel.encoding(chip);
            layout.channels[position] = channel;
            layout.encodings[position] = encoding;
            layout.offsets[position] = layout.sample_len as u8;
            layout.sample_len += usize::from(encoding.size);
            layout.len = position + 1;
        }
        Ok(layout)
    }

    /// The channels in packet order.
    pub fn channels(&self) -> &[ChannelId] {
        &self.channels[..self.len]
    }

    /// The board's magnetometer chip the layout was built for.
    pub fn chip(&self) -> MagChip {
        self.chip
    }

    /// Where `channel` is in the packet, if it is.
    pub fn position(&self, channel: ChannelId) -> Option<usize> {
        self.channels().iter().position(|&c| c == channel)
    }

    /// Bytes of one sample without the packet's leading `00`: timestamp and values.
    pub fn sample_len(&self) -> usize {
        self.sample_len
    }

    /// The sample in `bytes` (at least [`Layout::sample_len`] of them): its 24-bit timestamp,
    /// and its values written into `values` in packet order. `None` if `bytes` is short or
    /// `values` has room for fewer than the layout's channels.
    pub fn read(&self, bytes: &[u8], values: &mut [i32]) -> Option<u32> {
        if bytes.len() < self.sample_len || values.len() < self.len {
            return None;
        }
        let fields = self.offsets.iter().zip(&self.encodings).take(self.len);
        for (value, (&at, encoding)) in values.iter_mut().zip(fields) {
            *value = encoding.read(&bytes[usize::from(at)..]);
        }
        Some(u32::from_le_bytes([bytes[0], bytes[1], bytes[2], 0]))
    }

    /// Writes a sample (timestamp's low 24 bits, then `values` in packet order) into `out`,
    /// which must hold [`Layout::sample_len`] bytes. Values wider than a channel are cut to
    /// its width, as the device's registers are.
    pub fn write(
        &self,
        timestamp: u32,
        values: &[i32],
        out: &mut [u8],
    ) -> Result<(), ShimmerError> {
        if out.len() < self.sample_len {
            return Err(ShimmerError::BufferTooShort {
                needed: self.sample_len,
                got: out.len(),
            });
        }
        if values.len() != self.len {
            return Err(ShimmerError::ValueCount {
                expected: self.len,
                got: values.len(),
            });
        }
        out[..TIMESTAMP_LEN].copy_from_slice(&timestamp.to_le_bytes()[..TIMESTAMP_LEN]);
        for (i, &v) in values.iter().enumerate() {
            let at = usize::from(self.offsets[i]);
            self.encodings[i].write(v, &mut out[at..]);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_sample_of_a_real_recording_reads_as_the_vendor_csv_says() {
        // triaxcal_sample.bin's first sample, as far as the gyroscope (its CSV's first row).
        let ids = [0x00, 0x01, 0x02, 0x03, 0x0A, 0x0B, 0x0C];
        let layout = Layout::new(&ids, MagChip::Ahtr).unwrap();
        let bytes = [
            0x58, 0x49, 0x8F, 0xA1, 0x07, 0x85, 0x07, 0x70, 0x07, 0x1E, 0x0B, 0x80, 0x00, 0x80,
            0x00, 0x1F, 0x80,
        ];
        let mut values = [0; MAX_CHANNELS];
        assert_eq!(layout.read(&bytes, &mut values), Some(0x8F4958));
        assert_eq!(
            &values[..7],
            &[1953, 1925, 1904, 2846, -32768, -32768, 8064]
        );
        assert_eq!(layout.sample_len(), bytes.len());
    }

    #[test]
    fn unknown_and_repeated_ids_are_named_with_their_position() {
        assert_eq!(
            Layout::new(&[0x00, 0x30], MagChip::Ahtr),
            Err(ShimmerError::UnknownChannel {
                id: 0x30,
                position: 1
            })
        );
        assert_eq!(
            Layout::new(&[0x0A, 0x0B, 0x0A], MagChip::Ahtr),
            Err(ShimmerError::RepeatedChannel {
                id: 0x0A,
                position: 2
            })
        );
    }

    #[test]
    fn a_short_buffer_reads_nothing() {
        let layout = Layout::new(&[0x1B], MagChip::Ahtr).unwrap();
        let mut values = [0; 1];
        assert_eq!(layout.read(&[1, 2, 3, 4, 5], &mut values), None);
        assert!(layout.read(&[1, 2, 3, 4, 5, 6], &mut values).is_some());
    }
}
