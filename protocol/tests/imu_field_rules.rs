//! Intact frames (good CRC) whose fields break the specification's rules are refused, with an
//! error naming the field, the value and what is allowed.

use contingency_protocol::imu::{
    ConfigureRepr, FieldProblem, Frame, FrameError, Kind, List, OutputRate, Repr,
};
use std::path::PathBuf;

fn fixture(name: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../fixtures/imu")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Patches payload byte `at` of a golden frame, fixes the CRC, and parses the result.
fn patched(name: &str, at: usize, value: &[u8]) -> Result<Kind, FrameError> {
    let mut bytes = fixture(name);
    bytes[6 + at..6 + at + value.len()].copy_from_slice(value);
    Frame::new_unchecked(&mut bytes[..]).fill_crc();
    Repr::parse_bytes(&bytes).map(|(r, _)| r.kind())
}

fn invalid(kind: Kind, field: &'static str, problem: FieldProblem) -> FrameError {
    FrameError::InvalidField {
        kind,
        field,
        problem,
    }
}

#[test]
fn a_non_finite_float_is_refused_naming_its_vector() {
    let nan = f32::NAN.to_le_bytes();
    let inf = f32::INFINITY.to_le_bytes();
    assert_eq!(
        patched("sample.bin", 32, &nan),
        Err(invalid(Kind::Sample, "gyro", FieldProblem::NotFinite))
    );
    assert_eq!(
        patched("sample.bin", 16, &inf),
        Err(invalid(Kind::Sample, "accel", FieldProblem::NotFinite))
    );
    assert_eq!(
        patched("sample.bin", 48, &nan),
        Err(invalid(Kind::Sample, "mag", FieldProblem::NotFinite))
    );
}

#[test]
fn enumerations_outside_their_values_are_refused() {
    let rate = |got| FieldProblem::NotAllowed {
        got,
        allowed: OutputRate::ALLOWED,
    };
    assert_eq!(
        patched("configure.bin", 2, &100u16.to_le_bytes()),
        Err(invalid(Kind::Configure, "rate_hz", rate(100)))
    );
    assert_eq!(
        patched("status.bin", 10, &100u16.to_le_bytes()),
        Err(invalid(Kind::Status, "rate_hz", rate(100)))
    );
    let err = patched("status.bin", 8, &[2]).unwrap_err();
    assert!(
        matches!(err, FrameError::InvalidField { field: "state", .. }),
        "{err}"
    );
    let err = patched("reply.bin", 2, &[0x01]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid reply frame: field `command` is 1, allowed: a command kind, 0x81 to 0x86"
    );
    let err = patched("reply.bin", 3, &[5]).unwrap_err();
    assert!(
        matches!(err, FrameError::InvalidField { field: "code", .. }),
        "{err}"
    );
    let err = patched("identity.bin", 10, &[33]).unwrap_err();
    assert!(
        matches!(
            err,
            FrameError::InvalidField {
                field: "max_sensors",
                ..
            }
        ),
        "{err}"
    );
    let err = patched("device_list.bin", 3 + 3, &[101]).unwrap_err();
    assert!(
        matches!(
            err,
            FrameError::InvalidField {
                field: "battery_pct",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn a_count_that_disagrees_with_the_length_is_refused() {
    assert_eq!(
        patched("device_list.bin", 2, &[3]),
        Err(invalid(
            Kind::DeviceList,
            "count",
            FieldProblem::CountMismatch {
                count: 3,
                entries: 2
            }
        ))
    );
    assert_eq!(
        patched("configure.bin", 4, &[1]),
        Err(invalid(
            Kind::Configure,
            "count",
            FieldProblem::CountMismatch {
                count: 1,
                entries: 2
            }
        ))
    );
}

#[test]
fn emit_refuses_a_short_buffer_and_an_overlong_list() {
    let ids = [7u16; 33];
    let too_many = Repr::Configure(ConfigureRepr {
        seq: 1,
        rate: OutputRate::Hz128,
        sensors: List::Items(&ids),
    });
    assert_eq!(
        too_many.emit(&mut [0u8; 300]),
        Err(FrameError::BadLength {
            kind: Kind::Configure,
            expected: Kind::Configure.length_rule(),
            got: 5 + 66
        })
    );
    let none = Repr::Configure(ConfigureRepr {
        seq: 1,
        rate: OutputRate::Hz128,
        sensors: List::Items(&[]),
    });
    assert!(matches!(
        none.emit(&mut [0u8; 300]),
        Err(FrameError::BadLength { .. })
    ));
    let start = Repr::Start { seq: 1 };
    assert_eq!(
        start.emit(&mut [0u8; 11]),
        Err(FrameError::Truncated {
            expected: 12,
            got: 11
        })
    );
}
