//! End-to-end tests of recording and replay: `auvtb run` writes run.mcap, which an independent reader (the
//! Python `mcap` package) reads with the counts the scenario implies; `auvtb replay --check` passes on a
//! run and fails on a doctored copy; `auvtb replay` re-publishes a recording that `auvtb record` takes down
//! again, message for message. (The distributed and lossy-link checks are in `tests/distributed.rs`.)

mod common;

use auv_testbed::record::replay;
use common::{Guard, bin, client_config, free_port, scratch, short_scenario};
use std::path::Path;
use std::process::Command;

/// One scenario of `seconds` recorded by `auvtb run` (mpc-semi, 5 vehicles, over the embedded Zenoh).
fn recorded_run(name: &str, seconds: f64, extra: &[&str]) -> (std::path::PathBuf, std::path::PathBuf) {
    let d = scratch(name);
    let sc = short_scenario(&d, seconds);
    let out = d.join("o");
    let mut args =
        vec!["run", "--config", sc.to_str().unwrap(), "--scheme", "mpc-semi", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let run = Command::new(bin()).args(&args).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(String::from_utf8_lossy(&run.stdout).contains("run.mcap") || out.join("run.mcap").exists());
    (d, out.join("run.mcap"))
}

#[test]
fn pythons_mcap_reader_finds_every_channel_with_steps_times_vehicles_messages() {
    let have = Command::new("python3").args(["-c", "import mcap"]).status().is_ok_and(|s| s.success());
    if !have {
        common::missing_prerequisite("python3 with the mcap package not found", "pip install mcap");
        return;
    }
    let (_d, file) = recorded_run("mcap-python", 10.0, &[]);
    let script = common::repo().join("tests/interop/mcap_check.py");
    let py = Command::new("python3").arg(&script).arg(&file).output().unwrap();
    assert!(py.status.success(), "{}", String::from_utf8_lossy(&py.stderr));
    let v: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
    let ch = &v["channels"];
    let (steps, vehicles) = (50u64, 5u64);
    let count = |topic: &str| ch[topic]["count"].as_u64().unwrap_or_else(|| panic!("no channel {topic}: {ch}"));
    let mut measurements = 0;
    let mut commands = 0;
    let mut shares = 0;
    for id in 1..=vehicles {
        assert_eq!(count(&format!("auvtb/t1/plant/{id}/measurement")), steps);
        measurements += count(&format!("auvtb/t1/plant/{id}/measurement"));
        commands += count(&format!("auvtb/t1/agent/{id}/command"));
        shares += count(&format!("auvtb/t1/link/{id}/tx"));
        // One summary per unit, written once however often it was repeated.
        assert_eq!(count(&format!("auvtb/t1/agent/{id}/summary")), 1);
        // The channel's bundle for this vehicle, every step, empty or not.
        assert_eq!(count(&format!("auvtb/t1/link/{id}/rx")), steps);
    }
    // The channel's per-packet outcomes, every step, and its summary (the run's link figures).
    assert_eq!(count("auvtb/t1/link/0/events"), steps);
    assert_eq!(count("auvtb/t1/channel/0/summary"), 1);
    assert_eq!(measurements, steps * vehicles);
    assert_eq!(commands, steps * vehicles);
    // mpc-semi shares every step on the ideal link.
    assert_eq!(shares, steps * vehicles);
    assert_eq!(count("auvtb/t1/plant/0/truth"), steps);
    assert_eq!(count("auvtb/t1/plant/0/clock"), steps);
    for topic in ["/foxglove/truth", "/foxglove/desired"] {
        assert_eq!(count(topic), steps);
        assert_eq!(ch[topic]["schema"], "foxglove.PosesInFrame");
        assert_eq!(ch[topic]["message_encoding"], "json");
        assert_eq!(ch[topic]["schema_encoding"], "jsonschema");
    }
    assert_eq!(ch["auvtb/t1/plant/1/measurement"]["message_encoding"], "cbor");
    // Log times are the simulation's: step 0 at 0, step 49 at 9.8 s.
    assert_eq!(ch["auvtb/t1/plant/0/clock"]["first_log_time"], 0);
    assert_eq!(ch["auvtb/t1/plant/0/clock"]["last_log_time"], 9_800_000_000u64);
    // Every channel found, and the file's own statistics agree.
    let topics = ch.as_object().unwrap().len() as u64;
    // truth, clock, summary_ack, 2 Foxglove, the channel's events and summary, and per vehicle:
    // measurement, command, tx, rx, summary.
    assert_eq!(topics, 7 + 5 * vehicles, "{ch}");
    assert_eq!(v["statistics_channel_count"], topics);
    let total: u64 = ch.as_object().unwrap().values().map(|c| c["count"].as_u64().unwrap()).sum();
    assert_eq!(v["statistics_message_count"], total);
    let meta = &v["metadata"];
    assert_eq!(meta["scenario"]["scheme"], "mpc-semi");
    assert_eq!(meta["scenario"]["steps"], "50");
    assert!(meta["scenario"]["toml"].as_str().unwrap().contains("duration = 10.0"));
    assert_eq!(meta["recording"]["messages"], total.to_string());
}

#[test]
fn replay_check_passes_on_a_run_and_names_what_differs_in_a_doctored_copy() {
    let (d, file) = recorded_run("mcap-check", 6.0, &[]);
    let check = Command::new(bin()).args(["replay", "--check", file.to_str().unwrap()]).output().unwrap();
    let out = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{out}{}", String::from_utf8_lossy(&check.stderr));
    assert!(out.contains("identical to a re-run"), "{out}");

    // The same file with the lowest bit of one command's last number flipped: the check must find it.
    let bytes = std::fs::read(&file).unwrap();
    let rec = replay::read(&bytes).unwrap();
    let target = "auvtb/t1/agent/3/command";
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    for rec_meta in mcap::read::LinearReader::new(&bytes).unwrap() {
        if let mcap::records::Record::Metadata(m) = rec_meta.unwrap() {
            w.write_metadata(&m).unwrap();
        }
    }
    let mut flipped = false;
    for (seq, m) in mcap::MessageStream::new(&bytes).unwrap().enumerate() {
        let m = m.unwrap();
        let mut data = m.data.into_owned();
        if m.channel.topic == target && m.log_time == 2_000_000_000 {
            let last = data.len() - 1;
            data[last] ^= 1;
            flipped = true;
        }
        let ch = w.add_channel(0, &m.channel.topic, &m.channel.message_encoding, &m.channel.metadata).unwrap();
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: seq as u32,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    assert!(flipped, "no {target} at t = 2 s among {} messages", rec.messages.len());
    w.finish().unwrap();
    let doctored = d.join("doctored.mcap");
    std::fs::write(&doctored, w.into_inner().into_inner()).unwrap();
    let check = Command::new(bin()).args(["replay", "--check", doctored.to_str().unwrap()]).output().unwrap();
    let out = String::from_utf8_lossy(&check.stdout);
    assert_eq!(check.status.code(), Some(1), "{out}");
    assert!(out.contains(&format!("differs: {target}: message 10 (t = 2.000 s)")), "{out}");
    assert!(out.contains("replay check: 1 of "), "{out}");

    // Not a recording at all: one line naming the problem, exit 2.
    let junk = d.join("junk.mcap");
    std::fs::write(&junk, b"no mcap here").unwrap();
    let bad = Command::new(bin()).args(["replay", "--check", junk.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("not a readable MCAP file"), "{err}");
}

#[test]
fn summary_level_keeps_the_run_but_not_the_per_vehicle_traffic() {
    let (_d, file) = recorded_run("mcap-summary", 4.0, &["--record", "summary"]);
    let rec = replay::read_file(&file).unwrap();
    let counts = rec.counts();
    assert_eq!(counts["auvtb/t1/plant/0/truth"], 20);
    assert_eq!(counts["/foxglove/desired"], 20);
    assert!(
        counts.keys().all(|t| !t.contains("measurement") && !t.contains("command") && !t.contains("/tx")),
        "{counts:?}"
    );
    let check = Command::new(bin()).args(["replay", "--check", file.to_str().unwrap()]).output().unwrap();
    assert!(check.status.success(), "{}", String::from_utf8_lossy(&check.stdout));
}

#[test]
fn replay_republishes_a_recording_that_record_takes_down_again() {
    let (d, file) = recorded_run("mcap-replay", 4.0, &[]);
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let _router = Guard(vec![common::router(port)]);
    let again = d.join("again.mcap");
    let sc = d.join("short.toml");
    let (sc, out) = (sc.to_str().unwrap(), again.to_str().unwrap());
    let (record, lines) = common::recorder(&[
        "--config",
        sc,
        "--scheme",
        "mpc-semi",
        "--zenoh",
        cfg,
        "--out",
        out,
        "--max-seconds",
        "120",
    ]);
    let replayed =
        Command::new(bin()).args(["replay", file.to_str().unwrap(), "--speed", "20", "--zenoh", cfg]).output().unwrap();
    assert!(replayed.status.success(), "{}", String::from_utf8_lossy(&replayed.stderr));
    let status = common::wait_for(record, std::time::Duration::from_secs(60)).expect("record ends on the last ack");
    let rest = lines.rest();
    assert!(status.status.success(), "{rest:?}");
    assert!(rest.iter().any(|l| l.contains("(the run ended;")), "{rest:?}");
    let (a, b) = (replay::read_file(&file).unwrap(), replay::read_file(&again).unwrap());
    let report = replay::compare(&a, &b);
    assert!(report.differences.is_empty(), "{:?}", report.differences);
    // Every wire message went out, summaries included.
    assert_eq!(a.wire().count(), b.wire().count());
    let sent = String::from_utf8_lossy(&replayed.stdout);
    assert!(sent.contains(&format!("replayed {} messages", a.wire().count())), "{sent}");
}

#[test]
fn bad_record_and_replay_arguments_are_one_line_errors() {
    let d = scratch("mcap-bad");
    let missing = d.join("missing.mcap");
    let out = d.join("o.mcap");
    for (args, want) in [
        (vec!["run", "--in-process-direct", "--record", "full"], "has no traffic to record"),
        (vec!["replay", missing.to_str().unwrap()], "missing.mcap"),
        (vec!["record", "--record", "off", "--out", out.to_str().unwrap()], "--record off: nothing to record"),
        (vec!["record", "--max-seconds=-1", "--out", out.to_str().unwrap()], "--max-seconds -1"),
    ] {
        let o = Command::new(bin()).args(&args).current_dir(&d).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    let (_d, file) = recorded_run("mcap-speed", 1.0, &[]);
    let o = Command::new(bin()).args(["replay", file.to_str().unwrap(), "--speed", "0"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--speed 0: give a positive factor"), "{err}");
    let o = Command::new(bin()).args(["run", "--record", "loud"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown record level \"loud\""));
}

/// The channel's per-packet outcomes (`link/0/events`) account for every packet of the formation graph's
/// links: on a lossy profile, the deliveries and drops the recording lists per directed link are the
/// engine's own counters in metrics.json, every delay is positive, and something was dropped, with a
/// reason. Events and counters are two records of one decision of the engine, so they are compared but
/// neither counts as a tally of the other. The tally is per packet, from the two ends: every share a sender
/// offered (`<role>/<src>/tx`) at step k, on each of its ring links, has exactly one fate — handed to the
/// receiver (`link/<dst>/rx`, at most once), dropped on that link, or dropped at the sender (a drop for every
/// receiver) — or is still in flight when the run ends (only the last few seconds' shares may be); nothing is
/// handed that was not offered, and the delivery events name exactly the shares the receivers were handed.
#[test]
fn link_events_account_for_every_packet_of_the_graphs_links() {
    use auv_plant::wire::{TeamId, decode};
    use auv_testbed::net::messages::{LinkEventsMsg, RxMsg, TxMsg};
    let (d, file) = recorded_run("link-events", 20.0, &["--links", "evologics-s2c-im"]);
    let rec = replay::read_file(&file).unwrap();
    let team = TeamId::new("t1").unwrap();
    let mut delivered: std::collections::BTreeMap<(u64, u64), u64> = Default::default();
    let mut dropped_at_receiver: std::collections::BTreeMap<(u64, u64), u64> = Default::default();
    // Per packet: (src, dst, sent step) delivered or dropped on a link; (src, sent step) dropped at the sender.
    let mut delivered_packets: std::collections::BTreeSet<(u64, u64, u64)> = Default::default();
    let mut link_drops: std::collections::BTreeSet<(u64, u64, u64)> = Default::default();
    let mut sender_drops: std::collections::BTreeSet<(u64, u64)> = Default::default();
    let mut reasons = std::collections::BTreeSet::new();
    let mut steps = 0;
    for m in rec.messages.iter().filter(|m| m.topic == "auvtb/t1/link/0/events") {
        let (_, ev) = decode::<LinkEventsMsg>(&m.data, &team, Some(0)).unwrap();
        steps += 1;
        for e in ev.delivered {
            assert!(e.delay_s > 0.0, "{e:?}");
            *delivered.entry((u64::from(e.src), u64::from(e.dst))).or_default() += 1;
            assert!(
                delivered_packets.insert((u64::from(e.src), u64::from(e.dst), e.sent_step)),
                "delivered twice: {e:?}"
            );
        }
        for e in ev.dropped {
            reasons.insert(format!("{:?}", e.reason));
            let src = u64::from(e.src.get());
            match e.dst {
                Some(dst) => {
                    *dropped_at_receiver.entry((src, u64::from(dst.get()))).or_default() += 1;
                    assert!(link_drops.insert((src, u64::from(dst.get()), e.sent_step)), "dropped twice: {e:?}");
                }
                None => assert!(sender_drops.insert((src, e.sent_step)), "dropped twice at the sender: {e:?}"),
            }
        }
    }
    assert_eq!(steps, 100);
    assert!(!reasons.is_empty(), "nothing was dropped on the lossy profile");
    // The receivers' tally, and the senders' offers it must come from.
    let mut received: std::collections::BTreeMap<(u64, u64), u64> = Default::default();
    let mut handed: std::collections::BTreeSet<(u64, u64, u64)> = Default::default();
    let mut offered: std::collections::BTreeSet<(u64, u64)> = Default::default();
    for m in &rec.messages {
        let parts: Vec<&str> = m.topic.split('/').collect();
        match parts[..] {
            ["auvtb", "t1", "link", dst, "rx"] => {
                let dst: u64 = dst.parse().unwrap();
                let (_, rx) = decode::<RxMsg>(&m.data, &team, None).unwrap();
                for a in rx.arrivals {
                    *received.entry((u64::from(a.src), dst)).or_default() += 1;
                    assert!(handed.insert((u64::from(a.src), dst, a.sent_step)), "share handed twice: {a:?} to {dst}");
                }
            }
            ["auvtb", "t1", _, src, "tx"] => {
                let (h, tx) = decode::<TxMsg>(&m.data, &team, None).unwrap();
                if tx.share.is_some() {
                    offered.insert((src.parse().unwrap(), h.k));
                }
            }
            _ => {}
        }
    }
    assert!(!offered.is_empty() && !handed.is_empty(), "no tx or rx traffic recorded");
    for (src, dst, k) in &handed {
        assert!(offered.contains(&(*src, *k)), "{dst} was handed a share {src} never offered at step {k}");
    }
    assert_eq!(handed, delivered_packets, "the delivery events are not the shares the receivers were handed");
    // Every share that went to the channel (the schedule lets a sender's share on air only on its turns, so
    // not every offer does: those with some fate on some link) has on each of the sender's ring links exactly
    // one fate: handed, dropped on the link, or dropped at the sender.
    let ring = |s: u64, d: u64| s != d && (s.abs_diff(d) == 1 || s.abs_diff(d) == 4);
    let last_step = offered.iter().map(|(_, k)| *k).max().unwrap();
    let sent: std::collections::BTreeSet<(u64, u64)> =
        handed.iter().chain(&link_drops).map(|(s, _, k)| (*s, *k)).chain(sender_drops.iter().copied()).collect();
    for sk in &sent {
        assert!(offered.contains(sk), "a share of {} at step {} went to the channel but was never offered", sk.0, sk.1);
    }
    assert!(sent.len() >= 5 * 4, "only {} shares went to the channel in 20 s", sent.len());
    let mut in_flight = Vec::new();
    for (src, k) in &sent {
        for dst in (1..=5).filter(|d| ring(*src, *d)) {
            let fates = [
                handed.contains(&(*src, dst, *k)),
                link_drops.contains(&(*src, dst, *k)),
                sender_drops.contains(&(*src, *k)),
            ];
            match fates.iter().filter(|f| **f).count() {
                1 => {}
                0 => in_flight.push((*src, dst, *k)),
                _ => panic!(
                    "share of {src} at step {k} to {dst} has two fates (handed, link drop, sender drop): {fates:?}"
                ),
            }
        }
    }
    // The EvoLogics profile's longest delay is a few seconds (queueing behind a 0.8 s frame): only shares of
    // the last 5 s (25 steps) may still be on their way at the end.
    assert!(
        in_flight.iter().all(|(_, _, k)| k + 25 > last_step),
        "shares with no fate long before the end (vanished): {:?}",
        in_flight.iter().filter(|(_, _, k)| k + 25 <= last_step).collect::<Vec<_>>()
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/metrics.json")).unwrap()).unwrap();
    let mut compared = 0;
    for l in metrics["links"]["links"].as_array().unwrap() {
        let key = (l["src"].as_u64().unwrap(), l["dst"].as_u64().unwrap());
        // The ring: only neighbours' links are in the events.
        if !(key.0.abs_diff(key.1) == 1 || key.0.abs_diff(key.1) == 4) {
            continue;
        }
        compared += 1;
        assert_eq!(delivered.get(&key).copied().unwrap_or(0), l["delivered"].as_u64().unwrap(), "{key:?}: {l}");
        assert_eq!(received.get(&key).copied().unwrap_or(0), l["delivered"].as_u64().unwrap(), "{key:?} received: {l}");
        let at_receiver: u64 = ["loss", "collision", "out_of_range", "outage", "half_duplex"]
            .iter()
            .map(|r| l["dropped"][r].as_u64().unwrap_or(0))
            .sum();
        assert_eq!(dropped_at_receiver.get(&key).copied().unwrap_or(0), at_receiver, "{key:?}: {l}");
    }
    assert_eq!(compared, 10, "the ring of five has ten directed links");
}

/// Fault estimates are their own channel: a loss-of-effectiveness fault at t = 2 s with a 1 s FDI delay
/// gives `<role>/<id>/fdi` messages in run.mcap (at the summary level too) that are, estimate for estimate,
/// the `fdi_events` of metrics.json, each logged at the step its controller took it; a nominal run has none.
#[test]
fn fault_estimates_are_recorded_on_their_own_channel() {
    use auv_plant::wire::{TeamId, decode};
    use auv_testbed::net::messages::FdiMsg;
    let d = scratch("fdi-channel");
    let sc = short_scenario(&d, 8.0);
    let text = std::fs::read_to_string(&sc).unwrap();
    assert!(!text.contains("[fdi]") && !text.contains("[[faults]]"), "the short scenario already has faults");
    let faulty = d.join("faulty.toml");
    let fault = "\n[[faults]]\nvehicle = 2\naxis = \"x\"\nt_f = 2.0\nkind = \"loe\"\nloss = 0.4\n\n[fdi]\naccommodate = true\ndelay = 1.0\nerror = 0.07\n";
    std::fs::write(&faulty, format!("{text}{fault}")).unwrap();
    let team = TeamId::new("t1").unwrap();
    let recorded = |config: &Path, level: &str| {
        let out = d.join(format!("o-{level}-{}", config.file_stem().unwrap().to_str().unwrap()));
        let run = Command::new(bin())
            .args(["run", "--config", config.to_str().unwrap(), "--scheme", "mpc-semi", "--record", level])
            .args(["--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        let rec = replay::read_file(&out.join("run.mcap")).unwrap();
        let mut got = Vec::new();
        for m in rec.messages.iter().filter(|m| m.topic.ends_with("/fdi")) {
            let unit: u16 = m.topic.rsplit('/').nth(1).unwrap().parse().unwrap();
            let (h, FdiMsg(e)) = decode::<FdiMsg>(&m.data, &team, Some(unit)).unwrap();
            assert_eq!(h.k, e.step, "{}: logged at another step than the one its controller took it", m.topic);
            assert_eq!(m.log_time, (h.t * 1e9).round() as u64, "{}", m.topic);
            got.push(serde_json::to_value(&e).unwrap());
        }
        let metrics: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
        let mut want = metrics["stats"]["fdi_events"].as_array().cloned().unwrap_or_default();
        let key = |v: &serde_json::Value| (v["step"].as_u64(), v["vehicle"].as_u64(), v.to_string());
        got.sort_by_key(key);
        want.sort_by_key(key);
        (got, want)
    };
    let (got, want) = recorded(&faulty, "full");
    assert!(!want.is_empty(), "the fault was never estimated: no fdi_events in metrics.json");
    assert!(want.iter().all(|e| e["vehicle"] == 2), "{want:?}");
    assert_eq!(got, want, "the fdi channel differs from metrics.json's fdi_events");
    let (got, want) = recorded(&faulty, "summary");
    assert_eq!(got, want, "the summary level lost fault estimates");
    let (got, want) = recorded(&sc, "full");
    assert!(got.is_empty() && want.is_empty(), "a nominal run has fault estimates: {got:?}");
}

/// `links.svg`, the link timeline, is drawn from the recording's link events: a distributed scheme on a
/// lossy link gets one, with a row per directed link of the ring and the drop reasons in its legend; a
/// centralized scheme (no channel, no link events) gets none. The printed file count is the folder's.
#[test]
fn the_link_timeline_is_written_for_a_distributed_scheme_only() {
    let d = scratch("links-svg");
    let sc = short_scenario(&d, 20.0);
    let run = |scheme: &str, extra: &[&str]| {
        let out = d.join(scheme);
        let mut args =
            vec!["run", "--config", sc.to_str().unwrap(), "--scheme", scheme, "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = Command::new(bin()).args(&args).output().unwrap();
        assert!(o.status.success(), "{scheme}: {}", String::from_utf8_lossy(&o.stderr));
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        let count = std::fs::read_dir(&out).unwrap().count();
        assert!(stdout.contains(&format!("({count} files)")), "{scheme}: the folder holds {count} files:\n{stdout}");
        assert!(out.join("run.mcap").is_file(), "{scheme}: recorded");
        out
    };
    let semi = run("mpc-semi", &["--links", "evologics-s2c-im"]);
    let svg = std::fs::read_to_string(semi.join("links.svg")).expect("links.svg for mpc-semi on a lossy link");
    let text = |t: &str| svg.matches(&format!(">\n{t}\n</text>")).count();
    // The ring of five: i → i±1, ten directed links, a row each.
    for i in 1..=5u16 {
        for j in [i % 5 + 1, (i + 3) % 5 + 1] {
            assert_eq!(text(&format!("AUV {i} → AUV {j}")), 1, "row {i} → {j}");
        }
    }
    assert_eq!(svg.matches(" → ").count(), 10, "a row per link of the graph, no other");
    assert_eq!(text("delivered"), 1);
    let reasons = ["too large", "queue full", "loss", "collision", "out of range", "outage", "half duplex"];
    assert!(reasons.iter().any(|r| text(r) == 1), "something is dropped on the lossy profile, and in the legend");
    assert!(svg.matches("<circle").count() > 10, "deliveries are marked");
    let lqr = run("lqr", &[]);
    assert!(!lqr.join("links.svg").exists(), "a centralized scheme has no link events, so no timeline");
    assert!(lqr.join("formation_xy.svg").is_file());
}
