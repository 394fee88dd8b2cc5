//! The IMU options `run` and `monitor` share: `--imu` (repeatable for LSL streams and
//! Shimmers), how LSL streams' channels are read, and what Shimmers are set to.

/// Where the IMU samples come from.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ImuArgs {
    /// The IMU: an access point `serial:PATH[:BAUD]` or `tcp://HOST:PORT`, a Lab
    /// Streaming Layer stream `lsl:NAME`, `lsl:type=TYPE` or `lsl:source_id=ID`
    /// (docs/lsl.md), or a Shimmer3 on its Bluetooth serial port `shimmer:/dev/rfcommN`
    /// (docs/devices.md). Several `lsl:` streams, or several `shimmer:` devices, may be
    /// given, one sensor each, numbered 1, 2, ... in order (the first is the rewarded leg's
    /// unless the profile says otherwise). Without it (`run`), the built-in simulator's
    /// access point, worn by a simulated infant of the profile.
    #[arg(long, value_name = "ADDRESS")]
    pub imu: Vec<String>,
    /// LSL streams: the channel indices (from 0) of acceleration x, y, z and, optionally,
    /// angular velocity x, y, z, for streams whose meta-data does not label them.
    #[arg(long, value_name = "AX,AY,AZ[,GX,GY,GZ]")]
    pub lsl_channels: Option<String>,
    /// LSL streams: the acceleration channels' units, for streams whose meta-data does not
    /// say (without either, m/s²).
    #[arg(long, value_parser = ["m/s2", "g"])]
    pub lsl_units: Option<String>,
    /// Shimmers: set this sampling rate, Hz (rounded to 32768 Hz / a whole divider: 128 is
    /// exact, 100 is 99.9). Without it each device streams at its own.
    #[arg(long, value_name = "HZ")]
    pub shimmer_rate: Option<f64>,
    /// Shimmers: set these sensors, names joined by commas (wr_accel, ln_accel, gyro, mag,
    /// vbatt, …) or the 3-byte bitmask in hex. Without it each device streams its own set,
    /// which must include an accelerometer.
    #[arg(long, value_name = "SENSOR,...")]
    pub shimmer_sensors: Option<String>,
}

/// Options that cannot go together.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ImuArgsError {
    /// Several `--imu`, not all LSL or all Shimmer.
    #[error(
        "several --imu are all LSL streams (lsl:NAME) or all Shimmers (shimmer:PATH), one sensor each; got {0:?}"
    )]
    SeveralNotLsl(Vec<String>),
    /// An LSL option without an LSL stream.
    #[error("--lsl-channels and --lsl-units are for --imu lsl:...")]
    LslOptionWithoutLsl,
    /// A Shimmer option without a Shimmer.
    #[error("--shimmer-rate and --shimmer-sensors are for --imu shimmer:...")]
    ShimmerOptionWithoutShimmer,
    /// An LSL address that has its own options already.
    #[error("{0:?} has its own options (after `?`): give them there or as --lsl-*, not both")]
    Both(String),
}

impl ImuArgs {
    /// These arguments with the session config's Shimmer settings where they give none, if
    /// the IMUs are Shimmers (an IMU that is not one ignores them).
    pub fn with_shimmer(&self, config: &crate::session::config::ShimmerConfig) -> ImuArgs {
        let mut args = self.clone();
        if !args.imu.is_empty() && args.imu.iter().all(|a| a.starts_with("shimmer:")) {
            args.shimmer_rate = args.shimmer_rate.or(config.rate_hz);
            args.shimmer_sensors = args.shimmer_sensors.or_else(|| config.sensors.clone());
        }
        args
    }

    /// The one address the driver opens (LSL streams joined with `+`, the options after
    /// `?`), or `None` when no `--imu` is given.
    pub fn address(&self) -> Result<Option<String>, ImuArgsError> {
        let all =
            |scheme: &str| !self.imu.is_empty() && self.imu.iter().all(|a| a.starts_with(scheme));
        let (lsl, shimmer) = (all("lsl:"), all("shimmer:"));
        if self.imu.len() > 1 && !lsl && !shimmer {
            return Err(ImuArgsError::SeveralNotLsl(self.imu.clone()));
        }
        let lsl_options: Vec<String> = [
            self.lsl_channels.as_ref().map(|c| format!("channels={c}")),
            self.lsl_units.as_ref().map(|u| format!("units={u}")),
        ]
        .into_iter()
        .flatten()
        .collect();
        let shimmer_options: Vec<String> = [
            self.shimmer_rate.map(|r| format!("rate={r}")),
            self.shimmer_sensors
                .as_ref()
                .map(|s| format!("sensors={s}")),
        ]
        .into_iter()
        .flatten()
        .collect();
        if !lsl_options.is_empty() && !lsl {
            return Err(ImuArgsError::LslOptionWithoutLsl);
        }
        if !shimmer_options.is_empty() && !shimmer {
            return Err(ImuArgsError::ShimmerOptionWithoutShimmer);
        }
        let options = if shimmer {
            shimmer_options
        } else {
            lsl_options
        };
        if self.imu.is_empty() {
            return Ok(None);
        }
        let mut address = self.imu.join("+");
        if !options.is_empty() {
            if let Some(with) = self.imu.iter().find(|a| a.contains('?')) {
                return Err(ImuArgsError::Both(with.clone()));
            }
            address = format!("{address}?{}", options.join("&"));
        }
        Ok(Some(address))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(imu: &[&str], channels: Option<&str>, units: Option<&str>) -> ImuArgs {
        ImuArgs {
            imu: imu.iter().map(|s| (*s).to_owned()).collect(),
            lsl_channels: channels.map(str::to_owned),
            lsl_units: units.map(str::to_owned),
            shimmer_rate: None,
            shimmer_sensors: None,
        }
    }

    #[test]
    fn lsl_streams_join_and_their_options_follow() {
        assert_eq!(args(&[], None, None).address(), Ok(None));
        assert_eq!(
            args(&["lsl:l", "lsl:type=IMU"], Some("0,1,2"), Some("g")).address(),
            Ok(Some("lsl:l+lsl:type=IMU?channels=0,1,2&units=g".into()))
        );
        assert!(matches!(
            args(&["serial:/a", "lsl:b"], None, None).address(),
            Err(ImuArgsError::SeveralNotLsl(_))
        ));
        assert_eq!(
            args(&["serial:/a"], None, Some("g")).address(),
            Err(ImuArgsError::LslOptionWithoutLsl)
        );
    }

    #[test]
    fn shimmers_join_and_their_settings_follow() {
        let mut a = args(
            &["shimmer:/dev/rfcomm0", "shimmer:/dev/rfcomm1"],
            None,
            None,
        );
        a.shimmer_rate = Some(128.0);
        a.shimmer_sensors = Some("wr_accel,gyro".into());
        assert_eq!(
            a.address(),
            Ok(Some(
                "shimmer:/dev/rfcomm0+shimmer:/dev/rfcomm1?rate=128&sensors=wr_accel,gyro".into()
            ))
        );
        let mut b = args(&["serial:/a"], None, None);
        b.shimmer_rate = Some(51.2);
        assert_eq!(b.address(), Err(ImuArgsError::ShimmerOptionWithoutShimmer));
        assert!(matches!(
            args(&["shimmer:/a", "lsl:b"], None, None).address(),
            Err(ImuArgsError::SeveralNotLsl(_))
        ));
    }

    #[test]
    fn the_configs_shimmer_settings_fill_what_the_command_line_leaves() {
        let config = crate::session::config::ShimmerConfig {
            rate_hz: Some(51.2),
            sensors: Some("wr_accel,gyro".into()),
        };
        let mut a = args(&["shimmer:/a"], None, None);
        a.shimmer_rate = Some(128.0);
        assert_eq!(
            a.with_shimmer(&config).address(),
            Ok(Some("shimmer:/a?rate=128&sensors=wr_accel,gyro".into()))
        );
        // An access point ignores them.
        let ap = args(&["serial:/a"], None, None);
        assert_eq!(
            ap.with_shimmer(&config).address(),
            Ok(Some("serial:/a".into()))
        );
    }
}
