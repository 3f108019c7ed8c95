//! The recorder's contract, checked by reading its files back (with the `mcap` crate's own reader, a
//! different code path from the writer): which messages each level keeps, repeats recorded once, log times
//! from the headers, the Foxglove poses against the design, the scenario metadata, and the comparison of
//! two recordings.

use super::replay::{self, Recording, compare};
use super::*;
use crate::config::{DEFAULT_SCENARIO, Scenario};
use auv_plant::VehicleId;
use auv_plant::wire::keys::{self, Role};
use auv_plant::wire::{ClockMsg, CommandMsg, Header, MeasurementMsg, SummaryAckMsg};

fn scenario() -> crate::config::Resolved {
    Scenario::parse(DEFAULT_SCENARIO).unwrap().resolve(None).unwrap()
}

fn team() -> TeamId {
    TeamId::new("t1").unwrap()
}

fn h(src: u16, seq: u64, k: u64) -> Header {
    Header { v: 0, team: team(), src, seq, k, t: k as f64 * 0.2 }
}

fn vid(i: u16) -> VehicleId {
    VehicleId::new(i64::from(i)).unwrap()
}

/// The traffic of two steps of a run: truth, two measurements, a command (sent twice), a clock, an
/// acknowledgement and a foreign message without our header.
fn traffic() -> Vec<(String, Vec<u8>)> {
    let t = team();
    let mut m = Vec::new();
    for k in 0..2u64 {
        let truth = TruthMsg { ids: vec![1, 2], xy: vec![k as f64, 1.0, 2.0, -3.0] };
        m.push((keys::truth(&t), wire::encode(h(0, k, k), &truth)));
        for i in 1..=2u16 {
            let x = vec![k as f64, i as f64, 0.1, 1.0, 0.0, 0.0];
            m.push((keys::measurement(&t, vid(i)), wire::encode(h(0, k, k), &MeasurementMsg { x })));
        }
        let cmd = wire::encode(h(1, k, k), &CommandMsg { id: 1, tau: vec![170.0, 0.0, k as f64] });
        m.push((keys::command(&t, Role::Agent, vid(1)), cmd.clone()));
        m.push((keys::command(&t, Role::Agent, vid(1)), cmd));
        m.push((keys::clock(&t), wire::encode(h(0, k, k), &ClockMsg { last: k == 1 })));
    }
    let ack = SummaryAckMsg { units: vec!["agent/1".into()] };
    m.push((keys::summary_ack(&t), wire::encode(h(0, 2, 0), &ack)));
    m.push(("auvtb/t1/other/thing".into(), b"not cbor of ours".to_vec()));
    m
}

fn record(level: RecordLevel, msgs: &[(String, Vec<u8>)]) -> (Vec<u8>, RecordSummary) {
    let r = scenario();
    let mut rec = Recorder::new(std::io::Cursor::new(Vec::new()), &r, &team(), level).unwrap();
    for (i, (k, b)) in msgs.iter().enumerate() {
        rec.message_at(k, b, 1_000 + i as u64).unwrap();
    }
    let (w, s) = rec.finish().unwrap();
    (w.into_inner(), s)
}

#[test]
fn full_keeps_every_message_once_on_its_key() {
    let (bytes, summary) = record(RecordLevel::Full, &traffic());
    let rec = replay::read(&bytes).unwrap();
    let c = rec.counts();
    assert_eq!(c["auvtb/t1/plant/0/truth"], 2);
    assert_eq!(c["auvtb/t1/plant/1/measurement"], 2);
    assert_eq!(c["auvtb/t1/plant/2/measurement"], 2);
    // Sent twice per step, recorded once.
    assert_eq!(c["auvtb/t1/agent/1/command"], 2);
    assert_eq!(summary.repeats, 2);
    assert_eq!(c["auvtb/t1/plant/0/clock"], 2);
    assert_eq!(c["auvtb/t1/plant/0/summary_ack"], 1);
    assert_eq!(c["auvtb/t1/other/thing"], 1);
    assert_eq!(summary.unreadable_headers, 1);
    assert_eq!(c[foxglove::TRUTH_TOPIC], 2);
    assert_eq!(c[foxglove::DESIRED_TOPIC], 2);
    assert_eq!(summary.messages(), 2 + 4 + 2 + 2 + 1 + 1 + 4);
    assert_eq!(rec.messages.len() as u64, summary.messages());
    // The exact bytes, and the header's simulation time as the log time.
    let sent = &traffic()[2];
    let got = rec.messages.iter().find(|m| m.topic == sent.0).unwrap();
    assert_eq!(got.data, sent.1);
    assert_eq!(got.log_time, 0);
    let second = rec.messages.iter().filter(|m| m.topic == "auvtb/t1/plant/0/clock").nth(1).unwrap();
    assert_eq!(second.log_time, 200_000_000);
    // The foreign message sits at the last simulation time seen.
    let other = rec.messages.iter().find(|m| m.topic == "auvtb/t1/other/thing").unwrap();
    assert_eq!(other.log_time, 200_000_000);
}

#[test]
fn summary_keeps_the_clock_truth_and_acknowledgements_only() {
    let (bytes, summary) = record(RecordLevel::Summary, &traffic());
    let rec = replay::read(&bytes).unwrap();
    let topics: Vec<&str> = rec.counts().keys().copied().collect();
    assert_eq!(
        topics,
        [
            foxglove::DESIRED_TOPIC,
            foxglove::TRUTH_TOPIC,
            "auvtb/t1/plant/0/clock",
            "auvtb/t1/plant/0/summary_ack",
            "auvtb/t1/plant/0/truth"
        ]
    );
    // 4 measurements, 4 commands (2 of them repeats) and the foreign message.
    assert_eq!(summary.left_out, 9);
    assert_eq!(rec.scenario.level, RecordLevel::Summary);
}

#[test]
fn the_metadata_holds_the_resolved_scenario_and_the_team() {
    let (bytes, _) = record(RecordLevel::Full, &traffic());
    let rec = replay::read(&bytes).unwrap();
    assert_eq!(rec.scenario.team, "t1");
    let again = replay::scenario_of(&rec).unwrap();
    let r = scenario();
    assert_eq!(again.scheme, r.scheme);
    assert_eq!(again.steps, r.steps);
    assert_eq!(again.ids, r.ids);
    assert_eq!(again.scenario_toml(), r.scenario_toml());
}

#[test]
fn foxglove_poses_are_the_truth_and_the_designs_desired_states() {
    let (bytes, _) = record(RecordLevel::Full, &traffic());
    let rec = replay::read(&bytes).unwrap();
    let json = |topic: &str, i: usize| -> serde_json::Value {
        serde_json::from_slice(&rec.messages.iter().filter(|m| m.topic == topic).nth(i).unwrap().data).unwrap()
    };
    let truth = json(foxglove::TRUTH_TOPIC, 1);
    assert_eq!(truth["poses"][0]["position"]["x"], 1.0);
    assert_eq!(truth["poses"][1]["position"]["y"], -3.0);
    assert_eq!(truth["timestamp"]["nsec"], 200_000_000);
    // The desired state of vehicle 2 at step 1, from the runner's own reference.
    let r = scenario();
    let mut leader = auv_agents::VirtualLeader::new(r.design.model.clone(), r.design.leader_initial, r.design.u_star);
    let want = r.design.formation.desired(1, &leader.at(1));
    let desired = json(foxglove::DESIRED_TOPIC, 1);
    assert_eq!(desired["poses"].as_array().unwrap().len(), r.ids.len());
    assert_eq!(desired["poses"][1]["position"]["x"].as_f64().unwrap(), want[0]);
    assert_eq!(desired["poses"][1]["position"]["y"].as_f64().unwrap(), want[1]);
    let w = desired["poses"][1]["orientation"]["w"].as_f64().unwrap();
    assert!((w - (want[2] / 2.0).cos()).abs() < 1e-15);
}

fn read_back(msgs: &[(String, Vec<u8>)]) -> Recording {
    replay::read(&record(RecordLevel::Full, msgs).0).unwrap()
}

#[test]
fn compare_finds_a_changed_a_missing_and_an_extra_message_but_not_a_summary() {
    let base = traffic();
    let a = read_back(&base);
    let same = compare(&a, &read_back(&base));
    assert!(same.differences.is_empty(), "{:?}", same.differences);
    assert_eq!(same.topics, 8, "every topic but the acknowledgements'");

    // One byte of one measurement.
    let mut changed = base.clone();
    let last = changed[1].1.len() - 1;
    changed[1].1[last] ^= 1;
    let d = compare(&a, &read_back(&changed)).differences;
    assert_eq!(d.len(), 1, "{d:?}");
    assert!(d[0].starts_with("auvtb/t1/plant/1/measurement: message 0 (t = 0.000 s)"), "{d:?}");

    // A message short, and one topic more.
    let mut fewer: Vec<_> = base.iter().filter(|(k, b)| !(k.ends_with("/clock") && b == &base[5].1)).cloned().collect();
    fewer.push(("auvtb/t1/plant/3/measurement".into(), base[1].1.clone()));
    let d = compare(&a, &read_back(&fewer)).differences;
    let want =
        "auvtb/t1/plant/0/clock: 2 messages recorded, 1 in the re-run (the first difference: message 0, t = 0.000 s)";
    assert!(d.contains(&want.to_string()), "{d:?}");
    assert_eq!(d.len(), 2, "{d:?}");
    assert!(d.contains(&"auvtb/t1/plant/3/measurement: not recorded, 1 messages in the re-run".to_string()), "{d:?}");

    // Acknowledgements are left out of the comparison: more of them changes nothing.
    let mut acks = base.clone();
    acks.push((keys::summary_ack(&team()), wire::encode(h(0, 3, 0), &SummaryAckMsg { units: vec![] })));
    assert!(compare(&a, &read_back(&acks)).differences.is_empty());
}

#[test]
fn a_file_that_is_not_a_recording_is_refused_with_its_reason() {
    let e = replay::read(b"not an mcap file").unwrap_err();
    assert!(matches!(e, RecordError::Mcap(_)), "{e}");
    // Valid MCAP without the scenario metadata.
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let e = replay::read(&bytes).unwrap_err().to_string();
    assert!(e.contains("no scenario metadata"), "{e}");
    assert_eq!(
        "loud".parse::<RecordLevel>().unwrap_err().to_string(),
        "unknown record level \"loud\": give off, summary or full"
    );
}

/// `replay --candump`: the recorded CAN batches of two buses become one candump log per interface, line for
/// line as can-utils writes them (fixed strings), in the order published; a batch that did not fit is
/// counted; a recording without CAN traffic gives none, and a malformed batch is refused with its topic.
#[test]
fn recorded_can_traffic_becomes_candump_logs() {
    use auv_bridge::codec::Frame;
    use auv_bridge::msg::{CanFrameRecord, CanFramesMsg};
    let t = team();
    let set_current = Frame::extended(0x0000_0102, &[0x00, 0x00, 0x13, 0x88]);
    let remote = Frame { id: 0x123, extended: false, rtr: true, error: false, len: 2, data: [0; 8] };
    let batch = |id: u16, seq: u64, frames: Vec<CanFrameRecord>, lost: u64| {
        let msg = CanFramesMsg { id, iface: format!("vcan{id}"), frames, lost };
        (keys::can(&t, vid(id)), wire::encode(h(id, seq, seq), &msg))
    };
    let msgs = vec![
        batch(2, 1, vec![CanFrameRecord::of(1_700_000_000_000_001, true, &set_current)], 0),
        batch(1, 1, vec![CanFrameRecord::of(1_700_000_000_250_000, false, &remote)], 0),
        batch(2, 2, vec![CanFrameRecord::of(1_700_000_000_020_002, true, &set_current)], 3),
    ];
    let (bytes, _) = record(RecordLevel::Full, &msgs);
    let (logs, lost) = replay::candump_logs(&replay::read(&bytes).unwrap()).unwrap();
    assert_eq!(lost, 3);
    assert_eq!(logs.keys().collect::<Vec<_>>(), ["vcan1", "vcan2"]);
    assert_eq!(logs["vcan1"], ["(1700000000.250000) vcan1 123#R2"]);
    assert_eq!(
        logs["vcan2"],
        ["(1700000000.000001) vcan2 00000102#00001388", "(1700000000.020002) vcan2 00000102#00001388"]
    );
    // Summary level keeps no CAN traffic; other traffic is not CAN.
    let (bytes, _) = record(RecordLevel::Summary, &msgs);
    assert!(replay::candump_logs(&replay::read(&bytes).unwrap()).unwrap().0.is_empty());
    let (bytes, _) = record(RecordLevel::Full, &traffic());
    assert!(replay::candump_logs(&replay::read(&bytes).unwrap()).unwrap().0.is_empty());
    // A batch that breaks the message's checks (a standard id above 0x7FF) names its topic.
    let mut bad = remote;
    bad.id = 0x800;
    let (bytes, _) = record(RecordLevel::Full, &[batch(1, 1, vec![CanFrameRecord::of(0, true, &bad)], 0)]);
    let e = replay::candump_logs(&replay::read(&bytes).unwrap()).unwrap_err().to_string();
    assert!(e.contains("auvtb/t1/bridge/1/can") && e.contains("0x800"), "{e}");
}
