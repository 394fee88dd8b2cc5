//! Property tests of the qi codec: random signatures with random values round-trip through
//! bytes; the decoder never panics, accounts for every byte, and gives the same events in any
//! chunking.

use contingency_protocol::qi::*;
use proptest::prelude::*;

/// Random types, nested up to four levels.
fn any_type() -> impl Strategy<Value = Type> {
    let leaf = prop::sample::select(vec![
        Type::Bool,
        Type::Int8,
        Type::UInt8,
        Type::Int16,
        Type::UInt16,
        Type::Int32,
        Type::UInt32,
        Type::Int64,
        Type::UInt64,
        Type::Float,
        Type::Double,
        Type::String,
        Type::Dynamic,
        Type::Void,
    ]);
    leaf.prop_recursive(4, 24, 4, |inner| {
        prop_oneof![
            inner.clone().prop_map(|t| Type::List(Box::new(t))),
            (inner.clone(), inner.clone()).prop_map(|(k, v)| Type::Map(Box::new(k), Box::new(v))),
            prop::collection::vec(inner, 0..4).prop_map(Type::Tuple),
        ]
    })
}

/// A random value of type `ty` (dynamic values hold a random scalar or string list).
fn value_of(ty: &Type) -> BoxedStrategy<Value> {
    match ty {
        Type::Void => Just(Value::Void).boxed(),
        Type::Bool => any::<bool>().prop_map(Value::Bool).boxed(),
        Type::Int8 => any::<i8>().prop_map(Value::Int8).boxed(),
        Type::UInt8 => any::<u8>().prop_map(Value::UInt8).boxed(),
        Type::Int16 => any::<i16>().prop_map(Value::Int16).boxed(),
        Type::UInt16 => any::<u16>().prop_map(Value::UInt16).boxed(),
        Type::Int32 => any::<i32>().prop_map(Value::Int32).boxed(),
        Type::UInt32 => any::<u32>().prop_map(Value::UInt32).boxed(),
        Type::Int64 => any::<i64>().prop_map(Value::Int64).boxed(),
        Type::UInt64 => any::<u64>().prop_map(Value::UInt64).boxed(),
        Type::Float => (-1e9f32..1e9f32).prop_map(Value::Float).boxed(),
        Type::Double => (-1e300f64..1e300f64).prop_map(Value::Double).boxed(),
        Type::String => prop::collection::vec(any::<u8>(), 0..12)
            .prop_map(Value::String)
            .boxed(),
        Type::Dynamic => prop_oneof![
            any::<i32>().prop_map(Value::Int32),
            (-1e6f64..1e6f64).prop_map(Value::Double),
            "[a-zA-Z]{0,8}".prop_map(Value::string),
            prop::collection::vec(
                (-3.0f64..3.0).prop_map(|x| Value::dynamic(Value::Double(x))),
                0..4
            )
            .prop_map(|xs| Value::List(Type::Dynamic, xs)),
        ]
        .prop_map(Value::dynamic)
        .boxed(),
        Type::List(element) => {
            let element = (**element).clone();
            prop::collection::vec(value_of(&element), 0..4)
                .prop_map(move |items| Value::List(element.clone(), items))
                .boxed()
        }
        Type::Map(key, value) => {
            let (k, v) = ((**key).clone(), (**value).clone());
            prop::collection::vec((value_of(&k), value_of(&v)), 0..3)
                .prop_map(move |pairs| Value::Map(k.clone(), v.clone(), pairs))
                .boxed()
        }
        Type::Tuple(fields) => fields
            .iter()
            .map(value_of)
            .collect::<Vec<_>>()
            .prop_map(Value::Tuple)
            .boxed(),
    }
}

fn typed_value() -> impl Strategy<Value = (Type, Value)> {
    any_type().prop_flat_map(|t| {
        let t2 = t.clone();
        value_of(&t).prop_map(move |v| (t2.clone(), v))
    })
}

fn message(kind: MessageType, id: u32, payload: &[u8]) -> Vec<u8> {
    let header = HeaderRepr {
        id,
        size: payload.len() as u32,
        kind,
        flags: Flags::empty(),
        service: 2,
        object: 1,
        action: 100,
    };
    let mut out = header.to_bytes().to_vec();
    out.extend_from_slice(payload);
    out
}

/// The decoder's events for `stream` cut at `cuts`, as comparable strings, and its totals.
fn run(stream: &[u8], cuts: &[usize]) -> (Vec<String>, DecodeStats) {
    let mut decoder = MessageDecoder::new(1 << 16);
    let mut events = Vec::new();
    let mut at = 0;
    let mut pieces: Vec<usize> = cuts.iter().map(|c| c % (stream.len() + 1)).collect();
    pieces.sort_unstable();
    pieces.push(stream.len());
    for cut in pieces {
        decoder.push(&stream[at..cut.max(at)]);
        at = cut.max(at);
        while let Some(e) = decoder.next_event() {
            events.push(format!("{e:?}"));
        }
    }
    decoder.finish();
    while let Some(e) = decoder.next_event() {
        events.push(format!("{e:?}"));
    }
    (events, decoder.stats())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn signatures_print_and_parse_back(ty in any_type()) {
        prop_assert_eq!(Type::parse(&ty.to_string()), Ok(ty));
    }

    #[test]
    fn values_round_trip_through_bytes((ty, value) in typed_value()) {
        let mut bytes = Vec::new();
        value.encode_as(&ty, &mut bytes).unwrap();
        let back = Value::decode(&ty, &bytes, &Limits::default()).unwrap();
        prop_assert_eq!(back.to_bytes(), bytes);
        prop_assert!(back.conforms(&ty));
    }

    #[test]
    fn truncated_values_are_refused_not_panicked_on((ty, value) in typed_value(), cut in any::<prop::sample::Index>()) {
        let bytes = value.to_bytes();
        if !bytes.is_empty() {
            let n = cut.index(bytes.len());
            prop_assert!(Value::decode(&ty, &bytes[..n], &Limits::default()).is_err());
        }
    }

    #[test]
    fn arbitrary_payloads_never_panic(ty in any_type(), bytes in prop::collection::vec(any::<u8>(), 0..64)) {
        let _ = Value::decode(&ty, &bytes, &Limits::default());
    }

    #[test]
    fn messages_among_garbage_come_out_in_any_chunking(
        parts in prop::collection::vec(
            prop_oneof![
                (any::<u32>(), prop::collection::vec(any::<u8>(), 0..40)).prop_map(|(id, p)| (true, message(MessageType::Call, id, &p))),
                prop::collection::vec(any::<u8>(), 0..20).prop_map(|g| (false, g)),
            ],
            0..8,
        ),
        cuts in prop::collection::vec(any::<usize>(), 0..6),
    ) {
        let stream: Vec<u8> = parts.iter().flat_map(|(_, b)| b.clone()).collect();
        let (whole, stats) = run(&stream, &[]);
        let (cut, cut_stats) = run(&stream, &cuts);
        prop_assert_eq!(&whole, &cut);
        prop_assert_eq!(stats, cut_stats);
        prop_assert_eq!(stats.message_bytes + stats.skipped_bytes, stream.len() as u64);
        // Messages not preceded by garbage that could hide them are found.
        if parts.iter().all(|(is_message, _)| *is_message) {
            prop_assert_eq!(stats.total_messages(), parts.len() as u64);
        }
    }
}
