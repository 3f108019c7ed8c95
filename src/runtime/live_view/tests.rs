//! The pure protocol: fixed bytes of a message data frame, the JSON of serverInfo, advertise and status,
//! client ops read (and refused), subscriptions, the queue's drop-oldest policy, and the feed's channels
//! against the recorder's topics.

use super::*;
use crate::config::{DEFAULT_SCENARIO, Scenario};
use auv_plant::VehicleId;
use auv_plant::wire::keys;
use auv_plant::wire::{self, ClockMsg, Header, MeasurementMsg, TruthMsg};

fn team() -> TeamId {
    TeamId::new("t1").unwrap()
}

fn h(k: u64) -> Header {
    Header { v: 0, team: team(), src: 0, seq: k, k, t: k as f64 * 0.2 }
}

#[test]
fn a_message_data_frame_is_opcode_subscription_log_time_payload_little_endian() {
    let f = message_data(0x0403_0201, 0x0c0b_0a09_0807_0605, b"xy");
    assert_eq!(f, vec![0x01, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0x09, 0x0a, 0x0b, 0x0c, b'x', b'y']);
    // Step 7 at T_s = 0.2 s (1.4e9 ns = 0x53724e00) on subscription 3, empty payload.
    assert_eq!(message_data(3, 1_400_000_000, b""), vec![1, 3, 0, 0, 0, 0x00, 0x4e, 0x72, 0x53, 0, 0, 0, 0]);
}

#[test]
fn server_info_advertise_and_status_are_the_protocol_json() {
    let meta = BTreeMap::from([("team".to_string(), "t1".to_string())]);
    let v: serde_json::Value = serde_json::from_str(&server_info("auvtb", "s1", &meta)).unwrap();
    assert_eq!(v["op"], "serverInfo");
    assert_eq!(v["name"], "auvtb");
    assert_eq!(v["capabilities"], serde_json::json!([]));
    assert_eq!(v["supportedEncodings"], serde_json::json!([]));
    assert_eq!(v["metadata"]["team"], "t1");
    assert_eq!(v["sessionId"], "s1");

    let r = Scenario::parse(DEFAULT_SCENARIO).unwrap().resolve(None).unwrap();
    let mut feed = Feed::new(&r, &team());
    feed.push(&keys::clock(&team()), &wire::encode(h(0), &ClockMsg { last: false }));
    let v: serde_json::Value = serde_json::from_str(&advertise(feed.channels())).unwrap();
    assert_eq!(v["op"], "advertise");
    let ch = v["channels"].as_array().unwrap();
    assert_eq!(ch.len(), 3);
    assert_eq!(ch[0]["id"], 1);
    assert_eq!(ch[0]["topic"], "/foxglove/truth");
    assert_eq!(ch[0]["encoding"], "json");
    assert_eq!(ch[0]["schemaName"], "foxglove.PosesInFrame");
    assert_eq!(ch[0]["schemaEncoding"], "jsonschema");
    assert_eq!(ch[0]["schema"], foxglove::poses_schema());
    assert_eq!(ch[1]["topic"], "/foxglove/desired");
    assert_eq!(ch[2]["id"], 3);
    assert_eq!(ch[2]["topic"], "auvtb/t1/plant/0/clock");
    assert_eq!(ch[2]["encoding"], "cbor");
    assert_eq!(ch[2]["schemaName"], "");
    assert_eq!(ch[2]["schema"], "");
    assert!(ch[2].get("schemaEncoding").is_none());

    let v: serde_json::Value = serde_json::from_str(&status(StatusLevel::Warning, "no")).unwrap();
    assert_eq!(v, serde_json::json!({ "op": "status", "level": 1, "message": "no" }));
}

#[test]
fn client_ops_are_read_and_anything_else_is_refused_with_a_reason() {
    assert_eq!(
        parse_client(r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":3},{"id":8,"channelId":1}]}"#),
        Ok(ClientOp::Subscribe(vec![(7, 3), (8, 1)]))
    );
    assert_eq!(parse_client(r#"{"op":"unsubscribe","subscriptionIds":[7]}"#), Ok(ClientOp::Unsubscribe(vec![7])));
    assert!(matches!(parse_client("{not json"), Err(OpError::Json(_))));
    assert!(matches!(parse_client("[1,2]"), Err(OpError::Json(_))));
    assert_eq!(parse_client(r#"{"subscriptions":[]}"#), Err(OpError::NoOp));
    assert_eq!(parse_client(r#"{"op":"advertise","channels":[]}"#), Err(OpError::Unsupported("advertise".into())));
    assert!(matches!(
        parse_client(r#"{"op":"subscribe","subscriptions":[{"id":-1,"channelId":3}]}"#),
        Err(OpError::Fields { op: "subscribe", .. })
    ));
    assert!(matches!(parse_client(r#"{"op":"unsubscribe"}"#), Err(OpError::Fields { op: "unsubscribe", .. })));
}

#[test]
fn a_subscription_needs_an_advertised_channel_and_a_fresh_id_and_channel() {
    let mut s = Subscriptions::default();
    assert!(s.subscribe(1, 3, 3).is_ok());
    assert_eq!(s.of_channel(3), Some(1));
    assert!(s.subscribe(2, 4, 3).unwrap_err().contains("no channel 4"));
    assert!(s.subscribe(2, 0, 3).is_err());
    assert!(s.subscribe(1, 2, 3).unwrap_err().contains("already exists"));
    assert!(s.subscribe(2, 3, 3).unwrap_err().contains("already subscribed"));
    assert_eq!(s.len(), 1);
    assert!(s.unsubscribe(1));
    assert!(!s.unsubscribe(1));
    assert_eq!(s.of_channel(3), None);
    assert!(s.is_empty());
    assert!(s.subscribe(2, 3, 3).is_ok());
}

fn frame(i: u64) -> Frame {
    Frame { subscription: 1, log_time: i, data: vec![i as u8].into() }
}

#[test]
fn a_full_queue_drops_its_oldest_frames_and_never_its_json() {
    let mut b = Backlog::new(3);
    b.push_text("info".into());
    for i in 0..5 {
        b.push_data(frame(i));
    }
    b.push_text("advertise".into());
    assert_eq!(b.dropped(), 2);
    assert_eq!(b.len(), 5);
    assert_eq!(b.pop(), Some(Outgoing::Text("info".into())));
    assert_eq!(b.pop(), Some(Outgoing::Text("advertise".into())));
    let rest: Vec<u64> = std::iter::from_fn(|| b.pop())
        .map(|o| match o {
            Outgoing::Data(f) => f.log_time,
            Outgoing::Text(t) => panic!("{t}"),
        })
        .collect();
    assert_eq!(rest, vec![2, 3, 4]);
    assert!(b.is_empty());
    b.push_text("status".into());
    b.push_data(frame(9));
    b.discard();
    assert!(b.is_empty());
    assert_eq!(b.dropped(), 2);
    assert_eq!(Backlog::new(0).capacity, 1);
}

#[test]
fn the_feed_advertises_each_key_once_with_the_recordings_log_times_and_poses() {
    let r = Scenario::parse(DEFAULT_SCENARIO).unwrap().resolve(None).unwrap();
    let t = team();
    let mut feed = Feed::new(&r, &t);
    assert_eq!(feed.channels().len(), 2);
    let m1 = keys::measurement(&t, VehicleId::new(1).unwrap());
    let meas = |k| wire::encode(h(k), &MeasurementMsg { x: vec![k as f64, 0.0, 0.0, 0.0, 0.0, 0.0] });
    let ev = feed.push(&m1, &meas(0));
    assert_eq!(ev.len(), 2);
    assert_eq!(ev[0], Event::Advertise(2));
    assert_eq!(feed.channels()[2].topic, m1);
    assert!(matches!(&ev[1], Event::Message { channel: 3, log_time: 0, .. }));
    // A repeat gives nothing; the next step its message at k·T_s, on the same channel.
    assert!(feed.push(&m1, &meas(0)).is_empty());
    let ev = feed.push(&m1, &meas(1));
    assert_eq!(ev.len(), 1);
    assert!(matches!(&ev[0], Event::Message { channel: 3, log_time: 200_000_000, .. }));
    // A truth: its channel, its message, and the two poses with N = 2 poses each.
    let truth = wire::encode(h(1), &TruthMsg { ids: vec![1, 2], xy: vec![1.0, 2.0, 3.0, 4.0] });
    let ev = feed.push(&keys::truth(&t), &truth);
    assert_eq!(ev.len(), 4, "{ev:?}");
    assert_eq!(ev[0], Event::Advertise(3));
    // The truth's poses are its two positions, the desired ones the whole team's.
    for (e, channel, n) in [(&ev[2], TRUTH_CHANNEL, 2), (&ev[3], DESIRED_CHANNEL, r.ids.len())] {
        let Event::Message { channel: c, log_time, data } = e else { panic!("{e:?}") };
        assert_eq!((*c, *log_time), (channel, 200_000_000));
        let v: serde_json::Value = serde_json::from_slice(data).unwrap();
        assert_eq!(v["poses"].as_array().unwrap().len(), n);
    }
    // Bytes that are no message of ours: their own channel, at the latest time seen.
    let ev = feed.push("auvtb/t1/other/thing", b"junk");
    assert!(matches!(&ev[1], Event::Message { channel: 5, log_time: 200_000_000, .. }));
}

#[test]
fn with_nobody_listening_a_key_is_only_noted_and_advertised_once() {
    let r = Scenario::parse(DEFAULT_SCENARIO).unwrap().resolve(None).unwrap();
    let t = team();
    let mut feed = Feed::new(&r, &t);
    let clock = keys::clock(&t);
    assert_eq!(feed.note(&clock), Some(2));
    assert_eq!(feed.note(&clock), None);
    // The traffic once a client listens: the same channel, no second advertisement, its message.
    let ev = feed.push(&clock, &wire::encode(h(4), &ClockMsg { last: false }));
    assert_eq!(ev.len(), 1, "{ev:?}");
    assert!(matches!(&ev[0], Event::Message { channel: 3, log_time: 800_000_000, .. }));
    assert_eq!(feed.channels().len(), 3);
}
