//! The inquiry's answer: `FF 02 | divider u16 LE | config bytes | n_ch | buffer size | ids`.
//!
//! A Shimmer3 sends 4 config bytes, a Shimmer3R 7; the rest is alike. The channel ids list
//! the packet's values in order, so the packet decoder is built from them (not from the
//! sensor bitmask: the magnetometer's axis order differs between boards).

use super::channel::{ChannelId, MagChip};
use super::error::ShimmerError;
use super::layout::{Layout, MAX_CHANNELS};

/// Which hardware sent an answer: it sets the config bytes' count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Variant {
    /// Shimmer3: 4 config bytes.
    #[default]
    Shimmer3,
    /// Shimmer3R: 7 config bytes (and other layouts this crate does not read).
    Shimmer3R,
}

impl Variant {
    /// Config bytes of its inquiry.
    pub fn config_len(self) -> usize {
        match self {
            Variant::Shimmer3 => 4,
            Variant::Shimmer3R => 7,
        }
    }

    /// The variant of hardware-version byte `hw` (`FF 25 <hw>`): 3 is a Shimmer3, 10 a
    /// Shimmer3R (as Shimmer's host software numbers them); others are not Shimmer3-family.
    pub fn from_hardware(hw: u8) -> Option<Variant> {
        match hw {
            3 => Some(Variant::Shimmer3),
            10 => Some(Variant::Shimmer3R),
            _ => None,
        }
    }

    /// The hardware-version byte.
    pub fn hardware(self) -> u8 {
        match self {
            Variant::Shimmer3 => 3,
            Variant::Shimmer3R => 10,
        }
    }

    /// The name errors use.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Shimmer3 => "Shimmer3",
            Variant::Shimmer3R => "Shimmer3R",
        }
    }
}

/// A parsed inquiry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InquiryRepr {
    /// The hardware it came from.
    pub variant: Variant,
    /// Sampling-rate divider of 32768 Hz.
    pub divider: u16,
    /// Config setup bytes (4 on a Shimmer3, 7 on a Shimmer3R; the rest 0).
    pub config: [u8; 7],
    /// The buffer size byte (the firmware packs one sample per packet regardless).
    pub buffer_size: u8,
    /// Channel ids in packet order.
    pub channels: Vec<u8>,
}

impl InquiryRepr {
    /// Bytes of the answer after its `02` code, given the first bytes of it: `None` until
    /// the channel count has arrived.
    pub fn payload_len(variant: Variant, so_far: &[u8]) -> Option<usize> {
        let n_at = 2 + variant.config_len();
        so_far.get(n_at).map(|&n| n_at + 2 + usize::from(n))
    }

    /// The answer's payload (after `02`).
    pub fn parse(variant: Variant, payload: &[u8]) -> Result<InquiryRepr, ShimmerError> {
        let short = |needed| ShimmerError::Short {
            what: "inquiry",
            needed,
            got: payload.len(),
        };
        let len = Self::payload_len(variant, payload).ok_or(short(2 + variant.config_len() + 2))?;
        if payload.len() < len {
            return Err(short(len));
        }
        let c = variant.config_len();
        let mut config = [0u8; 7];
        config[..c].copy_from_slice(&payload[2..2 + c]);
        let ids = payload[2 + c + 2..len].to_vec();
        if ids.len() > MAX_CHANNELS {
            return Err(ShimmerError::TooManyChannels(ids.len()));
        }
        Ok(InquiryRepr {
            variant,
            divider: u16::from_le_bytes([payload[0], payload[1]]),
            config,
            buffer_size: payload[2 + c + 1],
            channels: ids,
        })
    }

    /// The payload's bytes (after `02`).
    pub fn emit(&self) -> Vec<u8> {
        let c = self.variant.config_len();
        let mut out = Vec::with_capacity(4 + c + self.channels.len());
        out.extend_from_slice(&self.divider.to_le_bytes());
        out.extend_from_slice(&self.config[..c]);
        out.push(self.channels.len() as u8);
        out.push(self.buffer_size);
        out.extend_from_slice(&self.channels);
        out
    }

    /// The magnetometer chip the channel list shows: the LSM303DLHC's is listed X, Z, Y. A
    /// list without the magnetometer says nothing; `default` is taken.
    pub fn mag_chip(&self, default: MagChip) -> MagChip {
        let at = |c: ChannelId| self.channels.iter().position(|&id| id == c.id());
        match (at(ChannelId::MAG_Y), at(ChannelId::MAG_Z)) {
            (Some(y), Some(z)) if z < y => MagChip::Dlhc,
            (Some(_), Some(_)) => MagChip::Ahtr,
            _ => default,
        }
    }

    /// The packet layout of the channel list.
    pub fn layout(&self, default_chip: MagChip) -> Result<Layout, ShimmerError> {
        Layout::new(&self.channels, self.mag_chip(default_chip))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_example_parses() {
        // FF 02 40 00 01 FF 01 09 01 01 12: 512 Hz, one channel, internal ADC A13.
        let payload = [0x40, 0x00, 0x01, 0xFF, 0x01, 0x09, 0x01, 0x01, 0x12];
        assert_eq!(
            InquiryRepr::payload_len(Variant::Shimmer3, &payload[..6]),
            None
        );
        assert_eq!(
            InquiryRepr::payload_len(Variant::Shimmer3, &payload),
            Some(9)
        );
        let repr = InquiryRepr::parse(Variant::Shimmer3, &payload).unwrap();
        assert_eq!(repr.divider, 64);
        assert_eq!(repr.channels, [0x12]);
        assert_eq!(repr.emit(), payload);
        assert!(InquiryRepr::parse(Variant::Shimmer3, &payload[..8]).is_err());
    }

    #[test]
    fn the_dlhc_shows_in_the_list_order() {
        let mut repr = InquiryRepr {
            variant: Variant::Shimmer3,
            divider: 640,
            config: [0; 7],
            buffer_size: 1,
            channels: vec![0x07, 0x09, 0x08],
        };
        assert_eq!(repr.mag_chip(MagChip::Ahtr), MagChip::Dlhc);
        repr.channels = vec![0x07, 0x08, 0x09];
        assert_eq!(repr.mag_chip(MagChip::Dlhc), MagChip::Ahtr);
        repr.channels = vec![0x0A];
        assert_eq!(repr.mag_chip(MagChip::Dlhc), MagChip::Dlhc);
    }

    #[test]
    fn a_shimmer3r_answer_has_seven_config_bytes() {
        let repr = InquiryRepr {
            variant: Variant::Shimmer3R,
            divider: 128,
            config: [1, 2, 3, 4, 5, 6, 7],
            buffer_size: 1,
            channels: vec![0x00, 0x01],
        };
        let bytes = repr.emit();
        assert_eq!(bytes.len(), 2 + 7 + 2 + 2);
        assert_eq!(
            InquiryRepr::parse(Variant::Shimmer3R, &bytes).unwrap(),
            repr
        );
    }
}
