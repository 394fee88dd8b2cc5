//! `shimmer:` addresses: which Shimmer3 serial ports to read, and what to ask them for.
//!
//! `shimmer:PATH` names one device (its Bluetooth serial port, `/dev/rfcommN`); several
//! join with `+` (`shimmer:/dev/rfcomm0+shimmer:/dev/rfcomm1`), one sensor each, numbered
//! 1, 2, ... in that order. Options follow a `?`, joined by `&`: `rate=HZ` (set the sampling
//! rate), `sensors=NAME,NAME…` or `sensors=HEX6` (set the sensors), `mag=dlhc|ahtr` (the
//! board's magnetometer, if the channel list cannot show it) and `crc=off` (leave CRC mode
//! off). Without `rate` and `sensors` each device streams as it is configured.

use contingency_protocol::shimmer::{MagChip, SensorSet, clock};

/// The most Shimmers one address joins (legs, arms, and spares).
pub const MAX_DEVICES: usize = 8;

/// The Shimmers of one `--imu` (or several joined), and what to set on them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShimmerSource {
    /// The serial ports, one sensor each (ids 1, 2, ... in this order).
    pub paths: Vec<String>,
    /// The sampling rate to set, as its divider of 32768 Hz.
    pub divider: Option<u16>,
    /// The sensors to set.
    pub sensors: Option<SensorSet>,
    /// The magnetometer chip, for a channel list that does not show it.
    pub chip: MagChip,
    /// Whether to turn CRC mode on (where the firmware takes it).
    pub crc: bool,
}

impl std::fmt::Display for ShimmerSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let paths: Vec<String> = self.paths.iter().map(|p| format!("shimmer:{p}")).collect();
        write!(f, "{}", paths.join("+"))?;
        let mut options = Vec::new();
        if let Some(r) = self.divider.and_then(|d| clock::rate_of(d).ok()) {
            options.push(format!("rate={r}"));
        }
        if let Some(s) = self.sensors {
            options.push(format!(
                "sensors={:02X}{:02X}{:02X}",
                s.0[0], s.0[1], s.0[2]
            ));
        }
        if self.chip != MagChip::default() {
            options.push(format!("mag={}", self.chip.name()));
        }
        if !self.crc {
            options.push("crc=off".into());
        }
        if !options.is_empty() {
            write!(f, "?{}", options.join("&"))?;
        }
        Ok(())
    }
}

impl ShimmerSource {
    /// The source of `rest`, the address after its first `shimmer:`; the reason if it is
    /// not one.
    pub fn parse(rest: &str) -> Result<ShimmerSource, &'static str> {
        let (list, options) = rest.split_once('?').unwrap_or((rest, ""));
        let mut paths = Vec::new();
        for (i, part) in list.split('+').enumerate() {
            let path = if i == 0 {
                part
            } else {
                part.strip_prefix("shimmer:")
                    .ok_or("join Shimmers with +shimmer:PATH")?
            };
            if path.is_empty() {
                return Err("no path");
            }
            paths.push(path.to_owned());
        }
        if paths.len() > MAX_DEVICES {
            return Err("at most 8 Shimmers join in one address");
        }
        let mut source = ShimmerSource {
            paths,
            divider: None,
            sensors: None,
            chip: MagChip::default(),
            crc: true,
        };
        for option in options.split('&').filter(|o| !o.is_empty()) {
            let (key, value) = option.split_once('=').ok_or("an option is KEY=VALUE")?;
            match key {
                "rate" => {
                    let hz: f64 = value.parse().map_err(|_| "rate= takes Hz")?;
                    let divider = clock::divider_of(hz)
                        .map_err(|_| "rate= must lie between 0.5 and 32768 Hz")?;
                    source.divider = Some(divider);
                }
                "sensors" => {
                    source.sensors = Some(
                        SensorSet::parse(value).map_err(|_| "sensors= names an unknown sensor")?,
                    );
                }
                "mag" => source.chip = MagChip::from_name(value).ok_or("mag= is dlhc or ahtr")?,
                "crc" => {
                    source.crc = match value {
                        "on" => true,
                        "off" => false,
                        _ => return Err("crc= is on or off"),
                    }
                }
                _ => return Err("unknown option (rate, sensors, mag, crc)"),
            }
        }
        Ok(source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joined_ports_and_options_parse_and_print_back() {
        let s = ShimmerSource::parse(
            "/dev/rfcomm0+shimmer:/dev/rfcomm1?rate=128&sensors=wr_accel,gyro&crc=off",
        )
        .unwrap();
        assert_eq!(s.paths, ["/dev/rfcomm0", "/dev/rfcomm1"]);
        assert_eq!(s.divider, Some(256));
        assert_eq!(s.sensors, Some(SensorSet([0x40, 0x10, 0x00])));
        assert!(!s.crc);
        assert_eq!(
            s.to_string(),
            "shimmer:/dev/rfcomm0+shimmer:/dev/rfcomm1?rate=128&sensors=401000&crc=off"
        );
        assert_eq!(
            ShimmerSource::parse(&s.to_string()["shimmer:".len()..]),
            Ok(s)
        );
    }

    #[test]
    fn bad_addresses_say_why() {
        assert_eq!(ShimmerSource::parse(""), Err("no path"));
        let nine = ["/a"; 9].join("+shimmer:");
        assert_eq!(
            ShimmerSource::parse(&nine),
            Err("at most 8 Shimmers join in one address")
        );
        assert_eq!(
            ShimmerSource::parse("/a+/b"),
            Err("join Shimmers with +shimmer:PATH")
        );
        assert_eq!(
            ShimmerSource::parse("/a?rate=0.1"),
            Err("rate= must lie between 0.5 and 32768 Hz")
        );
        assert_eq!(
            ShimmerSource::parse("/a?sensors=ecg"),
            Err("sensors= names an unknown sensor")
        );
        assert_eq!(
            ShimmerSource::parse("/a?speed=2"),
            Err("unknown option (rate, sensors, mag, crc)")
        );
    }
}
