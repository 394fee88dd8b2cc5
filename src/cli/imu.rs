//! The IMU options `run` and `monitor` share: `--imu` (repeatable for LSL streams) and how
//! LSL streams' channels are read.

/// Where the IMU samples come from.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ImuArgs {
    /// The IMU: an access point `serial:PATH[:BAUD]` or `tcp://HOST:PORT`, or a Lab
    /// Streaming Layer stream `lsl:NAME`, `lsl:type=TYPE` or `lsl:source_id=ID`
    /// (docs/lsl.md). Several `lsl:` streams may be given, one sensor each, numbered 1, 2,
    /// ... in order. Without it (`run`), the built-in simulator's access point, worn by a
    /// simulated infant of the profile.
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
}

/// Options that cannot go together.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ImuArgsError {
    /// Several `--imu`, not all LSL.
    #[error("several --imu are LSL streams only (lsl:NAME), one sensor each; got {0:?}")]
    SeveralNotLsl(Vec<String>),
    /// An LSL option without an LSL stream.
    #[error("--lsl-channels and --lsl-units are for --imu lsl:...")]
    LslOptionWithoutLsl,
    /// An LSL address that has its own options already.
    #[error("{0:?} has its own options (after `?`): give them there or as --lsl-*, not both")]
    Both(String),
}

impl ImuArgs {
    /// The one address the driver opens (LSL streams joined with `+`, the options after
    /// `?`), or `None` when no `--imu` is given.
    pub fn address(&self) -> Result<Option<String>, ImuArgsError> {
        let lsl = !self.imu.is_empty() && self.imu.iter().all(|a| a.starts_with("lsl:"));
        if self.imu.len() > 1 && !lsl {
            return Err(ImuArgsError::SeveralNotLsl(self.imu.clone()));
        }
        let options: Vec<String> = [
            self.lsl_channels.as_ref().map(|c| format!("channels={c}")),
            self.lsl_units.as_ref().map(|u| format!("units={u}")),
        ]
        .into_iter()
        .flatten()
        .collect();
        if !options.is_empty() && !lsl {
            return Err(ImuArgsError::LslOptionWithoutLsl);
        }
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
}
