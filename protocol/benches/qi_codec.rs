//! Encode + decode of an `angleInterpolation` call, the message the robot gets at every reward
//! kick: header and `(mmmb)` payload built as the robot driver builds them, then parsed back
//! through the streaming decoder and the value codec. Figures in `BENCHMARKS.md`.
//!
//! `cargo bench -p contingency-protocol --bench qi_codec`

use contingency_protocol::qi::{
    Event, Flags, HeaderRepr, Limits, MessageDecoder, MessageType, Type, Value,
};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

/// The kick's arguments: names, angles, times (each `[m]`, as Python clients send them), and
/// `isAbsolute`.
fn kick_args() -> Value {
    let d = Value::dynamic;
    let floats = |xs: &[f32]| {
        d(Value::List(
            Type::Dynamic,
            xs.iter().map(|x| d(Value::Float(*x))).collect(),
        ))
    };
    Value::Tuple(vec![
        d(Value::List(
            Type::Dynamic,
            vec![d(Value::string("RKneePitch"))],
        )),
        d(Value::List(Type::Dynamic, vec![floats(&[1.2, 0.0])])),
        d(Value::List(Type::Dynamic, vec![floats(&[0.4, 1.2])])),
        Value::Bool(true),
    ])
}

fn encode(id: u32, args: &Value, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&[0; 28]);
    args.encode(out);
    let header = HeaderRepr {
        id,
        size: (out.len() - 28) as u32,
        kind: MessageType::Call,
        flags: Flags::empty(),
        service: 2,
        object: 1,
        action: 100,
    };
    let _ = header.emit(out);
}

fn bench(c: &mut Criterion) {
    let args = kick_args();
    let signature = Type::parse("(mmmb)").unwrap();
    let limits = Limits::default();
    let mut bytes = Vec::new();
    encode(1, &args, &mut bytes);
    let mut group = c.benchmark_group("qi_angle_interpolation_call");
    group.throughput(Throughput::Elements(1));
    group.bench_function("encode", |b| {
        let mut out = Vec::with_capacity(256);
        b.iter(|| {
            encode(black_box(7), black_box(&args), &mut out);
            out.len()
        })
    });
    group.bench_function("decode", |b| {
        let mut decoder = MessageDecoder::new(1 << 16);
        b.iter(|| {
            decoder.push(black_box(&bytes));
            match decoder.next_event() {
                Some(Event::Message { payload, .. }) => {
                    Value::decode(&signature, payload, &limits).map(|v| black_box(v).signature())
                }
                _ => unreachable!("one whole message was pushed"),
            }
        })
    });
    group.bench_function("encode_and_decode", |b| {
        let mut decoder = MessageDecoder::new(1 << 16);
        let mut out = Vec::with_capacity(256);
        b.iter(|| {
            encode(black_box(7), black_box(&args), &mut out);
            decoder.push(&out);
            match decoder.next_event() {
                Some(Event::Message { payload, .. }) => {
                    Value::decode(&signature, payload, &limits).map(|v| black_box(v).signature())
                }
                _ => unreachable!("one whole message was pushed"),
            }
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
