//! Why Shimmer bytes were refused: every variant names the field, id or offset at fault.

/// A Shimmer message, layout, calibration block or SD-log file that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShimmerError {
    /// A channel id the firmware's table does not have.
    #[error(
        "channel id 0x{id:02X} at position {position} of the channel list is not a Shimmer3 channel"
    )]
    UnknownChannel {
        /// The id.
        id: u8,
        /// Its position in the list.
        position: usize,
    },
    /// A channel listed twice.
    #[error("channel id 0x{id:02X} is listed twice (again at position {position})")]
    RepeatedChannel {
        /// The id.
        id: u8,
        /// The second position.
        position: usize,
    },
    /// More channels than the table has ids.
    #[error("{0} channels listed; a Shimmer3 has at most 41")]
    TooManyChannels(usize),
    /// Fewer bytes than a field needs.
    #[error("{what}: {needed} bytes needed, {got} given")]
    Short {
        /// The message or field.
        what: &'static str,
        /// Bytes it needs.
        needed: usize,
        /// Bytes there were.
        got: usize,
    },
    /// An output buffer shorter than what is written into it.
    #[error("buffer of {got} bytes, {needed} needed")]
    BufferTooShort {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// A sample written with a different number of values than its layout has channels.
    #[error("{got} values for a layout of {expected} channels")]
    ValueCount {
        /// Channels of the layout.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A response whose code is not the one its command is answered with.
    #[error("response code 0x{got:02X} where 0x{expected:02X} was expected")]
    ResponseCode {
        /// The code the pending command is answered with.
        expected: u8,
        /// The code received.
        got: u8,
    },
    /// A sampling-rate divider of 0.
    #[error("sampling-rate divider 0 (the rate is 32768 Hz / divider)")]
    ZeroDivider,
    /// A calibration block whose sensitivity times alignment cannot be inverted.
    #[error(
        "{sensor} calibration: sensitivity × alignment is singular (sensitivity {sensitivity:?}, alignment {alignment:?})"
    )]
    SingularCalibration {
        /// The sensor.
        sensor: &'static str,
        /// The block's sensitivities.
        sensitivity: [i16; 3],
        /// The block's alignment, row-major.
        alignment: [i8; 9],
    },
    /// A sensor name `--shimmer-sensors` does not know.
    #[error("unknown Shimmer3 sensor {name:?} (known: {known})", known = known.join(", "))]
    UnknownSensor {
        /// The name given.
        name: String,
        /// The names there are.
        known: &'static [&'static str],
    },
    /// A sampling rate the 32768 Hz clock cannot divide into.
    #[error("sampling rate {0} Hz: it must lie between 0.5 and 32768 Hz")]
    Rate(f64),
}
