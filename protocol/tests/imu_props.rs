//! Property tests of the IMU protocol: round trips of every frame kind, and the damage
//! property of the streaming decoder.

use contingency_protocol::imu::{
    ApState, ConfigureRepr, Decoder, DeviceListRepr, Event, IdentityRepr, Kind, List, OutputRate,
    ReplyCode, ReplyRepr, Repr, SampleRepr, SampleStatus, SensorFlags, SensorInfo, StatusRepr,
};
use proptest::prelude::*;

/// A frame with owned lists, from which a borrowing [`Repr`] is made.
#[derive(Debug, Clone)]
struct Owned {
    repr: Repr<'static>,
    infos: Vec<SensorInfo>,
    ids: Vec<u16>,
}

impl Owned {
    fn repr(&self) -> Repr<'_> {
        match self.repr {
            Repr::DeviceList(d) => Repr::DeviceList(DeviceListRepr {
                sensors: List::Items(&self.infos),
                ..d
            }),
            Repr::Configure(c) => Repr::Configure(ConfigureRepr {
                sensors: List::Items(&self.ids),
                ..c
            }),
            other => other,
        }
    }

    fn bytes(&self) -> Vec<u8> {
        let repr = self.repr();
        let mut out = vec![0u8; repr.buffer_len()];
        repr.emit(&mut out).expect("emit a valid frame");
        out
    }
}

fn finite() -> impl Strategy<Value = f32> {
    prop_oneof![
        -1.0e6f32..1.0e6f32,
        Just(0.0f32),
        Just(-0.0f32),
        Just(f32::MAX),
        Just(f32::MIN_POSITIVE)
    ]
}

fn vec3() -> impl Strategy<Value = [f32; 3]> {
    [finite(), finite(), finite()]
}

fn rate() -> impl Strategy<Value = OutputRate> {
    prop::sample::select(OutputRate::ALL.to_vec())
}

fn command_kind() -> impl Strategy<Value = Kind> {
    prop::sample::select(
        Kind::ALL
            .iter()
            .copied()
            .filter(|k| k.is_command())
            .collect::<Vec<_>>(),
    )
}

fn sensor_info() -> impl Strategy<Value = SensorInfo> {
    (any::<u16>(), any::<u8>(), 0u8..=100, any::<i8>()).prop_map(|(sensor_id, f, b, r)| {
        SensorInfo {
            sensor_id,
            flags: SensorFlags::from_bits_retain(f),
            battery_pct: b,
            rssi_dbm: r,
        }
    })
}

fn plain(repr: Repr<'static>) -> Owned {
    Owned {
        repr,
        infos: vec![],
        ids: vec![],
    }
}

/// Any valid frame of any kind.
fn frame() -> impl Strategy<Value = Owned> {
    let sample = (
        (any::<u16>(), any::<u16>(), any::<u32>(), any::<u64>()),
        (vec3(), vec3(), vec3()),
        (any::<i16>(), any::<u32>()),
    )
        .prop_map(
            |((sensor_id, s, counter, timestamp_us), (accel, gyro, mag), (t, l))| {
                plain(Repr::Sample(SampleRepr {
                    sensor_id,
                    status: SampleStatus::from_bits_retain(s),
                    counter,
                    timestamp_us,
                    accel,
                    gyro,
                    mag,
                    temperature_cdeg: t,
                    latency_us: l,
                }))
            },
        );
    let status = (
        any::<u64>(),
        any::<bool>(),
        any::<u8>(),
        prop::option::of(rate()),
        any::<u32>(),
    )
        .prop_map(|(ap_time_us, streaming, online, rate, dropped)| {
            plain(Repr::Status(StatusRepr {
                ap_time_us,
                state: if streaming {
                    ApState::Streaming
                } else {
                    ApState::Idle
                },
                sensors_online: online,
                rate,
                dropped_records: dropped,
            }))
        });
    let reply = (
        any::<u16>(),
        command_kind(),
        prop::sample::select(ReplyCode::ALL.to_vec()),
    )
        .prop_map(|(seq, command, code)| plain(Repr::Reply(ReplyRepr { seq, command, code })));
    let identity = (
        any::<u16>(),
        any::<u8>(),
        any::<[u8; 3]>(),
        any::<u32>(),
        1u8..=32,
    )
        .prop_map(
            |(seq, protocol_version, firmware, serial_number, max_sensors)| {
                plain(Repr::Identity(IdentityRepr {
                    seq,
                    protocol_version,
                    firmware,
                    serial_number,
                    max_sensors,
                }))
            },
        );
    let device_list =
        (any::<u16>(), prop::collection::vec(sensor_info(), 0..=32)).prop_map(|(seq, infos)| {
            Owned {
                repr: Repr::DeviceList(DeviceListRepr {
                    seq,
                    sensors: List::Items(&[]),
                }),
                infos,
                ids: vec![],
            }
        });
    let configure = (
        any::<u16>(),
        rate(),
        prop::collection::vec(any::<u16>(), 1..=32),
    )
        .prop_map(|(seq, rate, ids)| Owned {
            repr: Repr::Configure(ConfigureRepr {
                seq,
                rate,
                sensors: List::Items(&[]),
            }),
            infos: vec![],
            ids,
        });
    let seq_only = (any::<u16>(), 0..4u8).prop_map(|(seq, which)| {
        plain(match which {
            0 => Repr::Identify { seq },
            1 => Repr::ListSensors { seq },
            2 => Repr::Start { seq },
            _ => Repr::Stop { seq },
        })
    });
    let time_sync = (any::<u16>(), any::<u64>())
        .prop_map(|(seq, time_us)| plain(Repr::TimeSync { seq, time_us }));
    prop_oneof![
        6 => sample,
        1 => status,
        1 => reply,
        1 => identity,
        1 => device_list,
        1 => configure,
        1 => seq_only,
        1 => time_sync,
    ]
}

proptest! {
    #[test]
    fn parse_of_emit_is_identity_for_every_kind(owned in frame()) {
        let bytes = owned.bytes();
        let (parsed, used) = Repr::parse_bytes(&bytes).expect("parse an emitted frame");
        prop_assert_eq!(parsed, owned.repr());
        prop_assert_eq!(used, bytes.len());
    }
}

/// One kind of damage, at a byte position of the undamaged stream.
#[derive(Debug, Clone)]
enum Damage {
    /// XOR the byte with a non-zero mask.
    Flip(u8),
    /// Remove the byte.
    Delete,
    /// Insert bytes before it.
    Insert(Vec<u8>),
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        (1u8..=255).prop_map(Damage::Flip),
        Just(Damage::Delete),
        // Inserted bytes are biased to the sync bytes, to build false candidates.
        prop::collection::vec(prop_oneof![Just(0xA7u8), Just(0x4F), any::<u8>()], 1..8)
            .prop_map(Damage::Insert),
    ]
}

/// Frames per damage case and cases per run: 400 × 256 = 102 400 frames per test run.
const FRAMES_PER_CASE: usize = 400;

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Valid streams with bit flips, insertions, deletions and a truncation: the decoder never
    /// panics, every frame it yields was sent (in order), it recovers every frame the damage
    /// did not touch, and it accounts for every byte.
    #[test]
    fn damage_never_yields_an_unsent_frame_and_loses_no_untouched_frame(
        frames in prop::collection::vec(frame(), FRAMES_PER_CASE),
        damages in prop::collection::vec((any::<prop::sample::Index>(), damage()), 0..40),
        truncate in prop::option::of(any::<prop::sample::Index>()),
        chunks in prop::collection::vec(1usize..300, 1..16),
    ) {
        let sent: Vec<Vec<u8>> = frames.iter().map(Owned::bytes).collect();
        let mut bounds = Vec::with_capacity(sent.len());
        let mut clean = Vec::new();
        for bytes in &sent {
            bounds.push(clean.len()..clean.len() + bytes.len());
            clean.extend_from_slice(bytes);
        }
        let mut at: Vec<Option<&Damage>> = vec![None; clean.len()];
        for (index, d) in &damages {
            at[index.index(clean.len())] = Some(d);
        }
        let cut = truncate.map_or(clean.len(), |i| i.index(clean.len()));
        let mut stream = Vec::with_capacity(clean.len() + 64);
        for (i, &byte) in clean[..cut].iter().enumerate() {
            match at[i] {
                None => stream.push(byte),
                Some(Damage::Flip(mask)) => stream.push(byte ^ mask),
                Some(Damage::Delete) => {}
                Some(Damage::Insert(extra)) => {
                    stream.extend_from_slice(extra);
                    stream.push(byte);
                }
            }
        }
        // A frame is touched if any of its bytes is damaged, if an insertion lands inside it
        // (an insertion before its first byte leaves it whole), or if the cut removes any of it.
        // Deleting a byte of a run of equal bytes deletes, in effect, any byte of that run, so a
        // deletion touches every frame the run reaches.
        let mut hit = vec![false; clean.len()];
        for (i, d) in at.iter().enumerate() {
            match d {
                Some(Damage::Delete) => {
                    let run = clean[i..].iter().take_while(|b| **b == clean[i]).count();
                    hit[i..i + run].iter_mut().for_each(|h| *h = true);
                }
                Some(Damage::Flip(_)) => hit[i] = true,
                Some(Damage::Insert(_)) | None => {}
            }
        }
        let touched: Vec<bool> = bounds
            .iter()
            .map(|r| {
                r.end > cut
                    || r.clone().any(|i| hit[i] || (i > r.start && matches!(at[i], Some(Damage::Insert(_)))))
            })
            .collect();

        let mut decoder = Decoder::with_capacity(0);
        let mut decoded: Vec<Vec<u8>> = Vec::new();
        let mut on_event = |event: Event<'_>| {
            if let Event::Frame { repr, .. } = event {
                let mut out = vec![0u8; repr.buffer_len()];
                repr.emit(&mut out).expect("emit a parsed frame");
                decoded.push(out);
            }
        };
        let mut rest = &stream[..];
        let mut turn = 0;
        while !rest.is_empty() {
            let size = chunks[turn % chunks.len()].min(rest.len());
            turn += 1;
            decoder.feed(&rest[..size], &mut on_event);
            rest = &rest[size..];
        }
        decoder.finish();
        decoder.drain(&mut on_event);

        // Match decoded frames in order against the sent ones.
        let mut matched = vec![false; sent.len()];
        let mut next = 0;
        for frame in &decoded {
            let found = sent[next..].iter().position(|s| s == frame);
            prop_assert!(found.is_some(), "a frame that was not sent (or out of order) was accepted");
            let j = next + found.unwrap_or_default();
            matched[j] = true;
            next = j + 1;
        }
        let lost: Vec<usize> = (0..sent.len()).filter(|&k| !touched[k] && !matched[k]).collect();
        prop_assert!(lost.is_empty(), "untouched frames lost: {:?}", lost);
        let stats = decoder.stats();
        prop_assert_eq!(stats.frame_bytes + stats.skipped_bytes, stream.len() as u64);
        prop_assert_eq!(stats.total_frames(), decoded.len() as u64);
        prop_assert_eq!(decoder.buffered(), 0);
    }
}
