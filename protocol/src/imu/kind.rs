//! Frame kinds and the payload length each one allows.

use super::field;
use super::wire::MAX_SENSORS;
use core::fmt;

/// What a frame carries. Access point to host kinds have the high bit clear, host to access
/// point kinds have it set, so a frame's direction is visible in its kind byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[repr(u8)]
pub enum Kind {
    /// One calibrated record of one sensor.
    Sample = 0x01,
    /// Heartbeat of the access point, sent once a second.
    Status = 0x02,
    /// Ack or nack of a host command.
    Reply = 0x03,
    /// Answer to [`Kind::Identify`].
    Identity = 0x04,
    /// Answer to [`Kind::ListSensors`].
    DeviceList = 0x05,
    /// Host asks for the access point's identity.
    Identify = 0x81,
    /// Host asks for the sensors in radio range.
    ListSensors = 0x82,
    /// Host selects the output rate and the sensors to stream.
    Configure = 0x83,
    /// Host starts streaming.
    Start = 0x84,
    /// Host stops streaming.
    Stop = 0x85,
    /// Host sets the access point's sync clock.
    TimeSync = 0x86,
}

impl Kind {
    /// Every kind, in the order used by per-kind counters.
    pub const ALL: [Kind; 11] = [
        Kind::Sample,
        Kind::Status,
        Kind::Reply,
        Kind::Identity,
        Kind::DeviceList,
        Kind::Identify,
        Kind::ListSensors,
        Kind::Configure,
        Kind::Start,
        Kind::Stop,
        Kind::TimeSync,
    ];

    /// The kind with this code, if any.
    pub const fn from_code(code: u8) -> Option<Kind> {
        Some(match code {
            0x01 => Kind::Sample,
            0x02 => Kind::Status,
            0x03 => Kind::Reply,
            0x04 => Kind::Identity,
            0x05 => Kind::DeviceList,
            0x81 => Kind::Identify,
            0x82 => Kind::ListSensors,
            0x83 => Kind::Configure,
            0x84 => Kind::Start,
            0x85 => Kind::Stop,
            0x86 => Kind::TimeSync,
            _ => return None,
        })
    }

    /// The kind byte on the wire.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// Position in [`Kind::ALL`], for per-kind counters.
    pub const fn index(self) -> usize {
        match self {
            Kind::Sample => 0,
            Kind::Status => 1,
            Kind::Reply => 2,
            Kind::Identity => 3,
            Kind::DeviceList => 4,
            Kind::Identify => 5,
            Kind::ListSensors => 6,
            Kind::Configure => 7,
            Kind::Start => 8,
            Kind::Stop => 9,
            Kind::TimeSync => 10,
        }
    }

    /// The lower-case name used in JSON output and in the specification.
    pub const fn name(self) -> &'static str {
        match self {
            Kind::Sample => "sample",
            Kind::Status => "status",
            Kind::Reply => "reply",
            Kind::Identity => "identity",
            Kind::DeviceList => "device_list",
            Kind::Identify => "identify",
            Kind::ListSensors => "list_sensors",
            Kind::Configure => "configure",
            Kind::Start => "start",
            Kind::Stop => "stop",
            Kind::TimeSync => "time_sync",
        }
    }

    /// True for the kinds the host sends to the access point.
    pub const fn is_command(self) -> bool {
        self.code() & 0x80 != 0
    }

    /// The payload lengths this kind allows.
    pub const fn length_rule(self) -> LengthRule {
        match self {
            Kind::Sample => LengthRule::Exactly(field::sample::LEN),
            Kind::Status => LengthRule::Exactly(field::status::LEN),
            Kind::Reply => LengthRule::Exactly(field::reply::LEN),
            Kind::Identity => LengthRule::Exactly(field::identity::LEN),
            Kind::DeviceList => LengthRule::Entries {
                base: field::device_list::ENTRIES,
                entry: field::device_list::ENTRY_LEN,
                min: 0,
                max: MAX_SENSORS,
            },
            Kind::Configure => LengthRule::Entries {
                base: field::configure::SENSORS,
                entry: field::configure::ENTRY_LEN,
                min: 1,
                max: MAX_SENSORS,
            },
            Kind::TimeSync => LengthRule::Exactly(field::time_sync::LEN),
            Kind::Identify | Kind::ListSensors | Kind::Start | Kind::Stop => {
                LengthRule::Exactly(field::SEQ.end)
            }
        }
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

/// The payload lengths a frame kind allows. Checked on the header alone, so a corrupt length
/// is rejected before the decoder waits for bytes that will never make a valid frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LengthRule {
    /// A fixed-size payload.
    Exactly(usize),
    /// `base + entry * n` bytes for `min <= n <= max` entries.
    Entries {
        /// Bytes before the entries.
        base: usize,
        /// Bytes per entry.
        entry: usize,
        /// Fewest entries.
        min: usize,
        /// Most entries.
        max: usize,
    },
}

impl LengthRule {
    /// Whether a payload of `len` bytes satisfies the rule.
    pub const fn accepts(self, len: usize) -> bool {
        match self {
            LengthRule::Exactly(n) => len == n,
            LengthRule::Entries {
                base,
                entry,
                min,
                max,
            } => {
                len >= base + entry * min
                    && len <= base + entry * max
                    && (len - base).is_multiple_of(entry)
            }
        }
    }
}

impl fmt::Display for LengthRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            LengthRule::Exactly(n) => write!(f, "exactly {n} bytes"),
            LengthRule::Entries {
                base,
                entry,
                min,
                max,
            } => write!(f, "{base} + {entry}*n bytes with {min} <= n <= {max}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_indices_match_all() {
        for (i, kind) in Kind::ALL.iter().enumerate() {
            assert_eq!(Kind::from_code(kind.code()), Some(*kind));
            assert_eq!(kind.index(), i);
        }
        let known = (0..=255u8)
            .filter(|c| Kind::from_code(*c).is_some())
            .count();
        assert_eq!(known, Kind::ALL.len());
    }

    #[test]
    fn no_kind_allows_more_than_the_payload_bound() {
        for kind in Kind::ALL {
            let longest = (0..=crate::imu::MAX_PAYLOAD_LEN + 64)
                .filter(|len| kind.length_rule().accepts(*len))
                .max()
                .expect("every kind allows some length");
            assert!(longest <= crate::imu::MAX_PAYLOAD_LEN, "{kind}: {longest}");
        }
    }
}
