//! Traffic recorded from the real libqi (PyPI `qi` 3.1.5, `fixtures/qi/capture.py`) decoded by
//! our codec: a libqi client authenticating, resolving ALMotion, reading a joint's limits,
//! commanding a kick and getting an out-of-limit call refused by a libqi server.

use contingency_protocol::qi::*;
use std::collections::HashMap;

fn fixture(name: &str) -> Vec<u8> {
    std::fs::read(format!(
        "{}/../fixtures/qi/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

struct Message {
    header: HeaderRepr,
    payload: Vec<u8>,
}

/// Every message of a capture; fails on anything that is not a message.
fn messages(name: &str) -> Vec<Message> {
    let bytes = fixture(name);
    let mut decoder = MessageDecoder::new(DEFAULT_MAX_PAYLOAD);
    decoder.push(&bytes);
    decoder.finish();
    let mut out = Vec::new();
    while let Some(event) = decoder.next_event() {
        match event {
            Event::Message {
                header, payload, ..
            } => out.push(Message {
                header,
                payload: payload.to_vec(),
            }),
            other => panic!("{name}: {other:?}"),
        }
    }
    let stats = decoder.stats();
    assert_eq!(stats.message_bytes, bytes.len() as u64, "{name}");
    assert_eq!((stats.corrupt, stats.skipped_bytes), (0, 0), "{name}");
    out
}

fn decode(signature: &str, payload: &[u8]) -> Value {
    let ty = Type::parse(signature).unwrap();
    let value = Value::decode(&ty, payload, &Limits::default())
        .unwrap_or_else(|e| panic!("{signature}: {e}"));
    // What we decode, we encode back to the same bytes.
    let mut again = Vec::new();
    value.encode_as(&ty, &mut again).unwrap();
    assert_eq!(again, payload, "{signature} round trip");
    value
}

fn calls() -> serde_json::Value {
    serde_json::from_slice(&fixture("libqi_calls.json")).unwrap()
}

/// The reply (or error) to the client's call with `id`.
fn answer(server: &[Message], id: u32) -> &Message {
    server
        .iter()
        .find(|m| m.header.id == id && m.header.kind != MessageType::Call)
        .unwrap_or_else(|| panic!("no answer to call {id}"))
}

fn strings(v: &Value) -> Vec<String> {
    v.as_list()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_owned())
        .collect()
}

fn numbers(v: &Value) -> Vec<Vec<f64>> {
    v.as_list()
        .unwrap()
        .iter()
        .map(|row| {
            row.as_list()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

fn json_numbers(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|row| {
            row.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

/// ALMotion's methods from its metaObject reply: name → (uid, parameter signature).
fn methods(server: &[Message], client: &[Message]) -> HashMap<String, (u32, String)> {
    let call = client
        .iter()
        .find(|m| (m.header.service, m.header.object, m.header.action) == (2, 1, 2))
        .expect("metaObject of ALMotion");
    let meta = decode(
        "({I(Issss[(ss)]s)}{I(Iss)}{I(Iss)}s)",
        &answer(server, call.header.id).payload,
    );
    let fields = meta.as_tuple().unwrap();
    fields[0]
        .as_map()
        .unwrap()
        .iter()
        .map(|(_, method)| {
            let m = method.as_tuple().unwrap();
            let uid = m[0].as_f64().unwrap() as u32;
            (
                m[2].as_str().unwrap().to_owned(),
                (uid, m[3].as_str().unwrap().to_owned()),
            )
        })
        .collect()
}

#[test]
fn both_directions_decode_completely_and_every_call_is_answered() {
    let client = messages("libqi_client.bin");
    let server = messages("libqi_server.bin");
    assert!(client.iter().all(|m| m.header.kind == MessageType::Call));
    for call in &client {
        let reply = answer(&server, call.header.id);
        assert_eq!(
            (
                reply.header.service,
                reply.header.object,
                reply.header.action
            ),
            (call.header.service, call.header.object, call.header.action)
        );
    }
    assert_eq!(client.len(), 11);
}

#[test]
fn authentication_exchanges_capability_maps_and_ends_done() {
    let client = messages("libqi_client.bin");
    let server = messages("libqi_server.bin");
    let auth = &client[0];
    assert_eq!(
        (auth.header.service, auth.header.object, auth.header.action),
        (0, 0, 8)
    );
    let ours = decode("{sm}", &auth.payload);
    let keys: Vec<&str> = ours
        .as_map()
        .unwrap()
        .iter()
        .map(|(k, _)| k.as_str().unwrap())
        .collect();
    assert!(keys.contains(&"ClientServerSocket") && keys.contains(&"MetaObjectCache"));
    let theirs = decode("{sm}", &answer(&server, auth.header.id).payload);
    let state = theirs
        .as_map()
        .unwrap()
        .iter()
        .find(|(k, _)| k.as_str() == Some("__qi_auth_state"))
        .map(|(_, v)| v.as_f64().unwrap());
    assert_eq!(state, Some(3.0), "auth done");
}

#[test]
fn service_lookup_returns_almotions_service_info() {
    let client = messages("libqi_client.bin");
    let server = messages("libqi_server.bin");
    let lookup = client
        .iter()
        .find(|m| (m.header.service, m.header.action) == (1, 100))
        .unwrap();
    assert_eq!(
        decode("(s)", &lookup.payload),
        Value::Tuple(vec![Value::string("ALMotion")])
    );
    let info = decode("(sIsI[s]ss)", &answer(&server, lookup.header.id).payload);
    let f = info.as_tuple().unwrap();
    assert_eq!(
        (f[0].as_str(), f[1].as_f64()),
        (Some("ALMotion"), Some(2.0))
    );
    let listed = client
        .iter()
        .find(|m| (m.header.service, m.header.action) == (1, 101))
        .unwrap();
    let services = decode("[(sIsI[s]ss)]", &answer(&server, listed.header.id).payload);
    let mut names: Vec<&str> = services
        .as_list()
        .unwrap()
        .iter()
        .map(|s| s.as_tuple().unwrap()[0].as_str().unwrap())
        .collect();
    names.sort_unstable();
    let expected = calls()["services"].clone();
    let expected: Vec<&str> = expected
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    assert_eq!(names, expected);
}

#[test]
fn the_kick_the_client_sent_decodes_to_what_it_asked_for() {
    let client = messages("libqi_client.bin");
    let server = messages("libqi_server.bin");
    let methods = methods(&server, &client);
    let (uid, params) = methods["angleInterpolation"].clone();
    assert_eq!(params, "(mmmb)");
    let sent: Vec<&Message> = client
        .iter()
        .filter(|m| (m.header.service, m.header.action) == (2, uid))
        .collect();
    assert_eq!(sent.len(), 2, "the kick and the out-of-limit call");
    let json = calls();
    for (message, key) in sent.iter().zip(["angleInterpolation", "outOfLimits"]) {
        let args = decode("(mmmb)", &message.payload);
        let a = args.as_tuple().unwrap();
        let want = &json[key];
        let names: Vec<String> = want["names"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().to_owned())
            .collect();
        assert_eq!(strings(&a[0]), names);
        assert_eq!(numbers(&a[1]), json_numbers(&want["angles"]));
        assert_eq!(numbers(&a[2]), json_numbers(&want["times"]));
        assert_eq!(a[3], Value::Bool(true));
    }
    // The kick is answered by an empty Reply, the out-of-limit call by an Error holding the
    // message libqi raised.
    assert_eq!(
        answer(&server, sent[0].header.id).header.kind,
        MessageType::Reply
    );
    let refused = answer(&server, sent[1].header.id);
    assert_eq!(refused.header.kind, MessageType::Error);
    let text = decode("m", &refused.payload);
    assert_eq!(text.as_str(), json["outOfLimits"]["error"].as_str());
}

#[test]
fn get_limits_replies_with_the_joints_limits() {
    let client = messages("libqi_client.bin");
    let server = messages("libqi_server.bin");
    let (uid, params) = methods(&server, &client)["getLimits"].clone();
    assert_eq!(params, "(s)");
    let call = client
        .iter()
        .find(|m| (m.header.service, m.header.action) == (2, uid))
        .unwrap();
    assert_eq!(
        decode("(s)", &call.payload),
        Value::Tuple(vec![Value::string("RKneePitch")])
    );
    let limits = decode("m", &answer(&server, call.header.id).payload);
    assert_eq!(
        numbers(&limits),
        json_numbers(&calls()["getLimits"]["reply"])
    );
}
