//! Replays the committed fuzz corpora (`fuzz/corpus/<target>/`) through the fuzz targets' oracles, so a
//! stable `cargo test` exercises them without nightly or cargo-fuzz.

mod common;

use auv_plant::fuzzing::{replay, utf8};
use auv_testbed::fuzzing;
use common::{repo, scratch};
use std::path::PathBuf;

fn corpus(target: &str) -> PathBuf {
    repo().join("fuzz/corpus").join(target)
}

#[test]
fn wire_corpus() {
    replay(&corpus("wire"), fuzzing::wire);
}

#[test]
fn scenario_corpus() {
    replay(&corpus("scenario"), |b| utf8(b, fuzzing::scenario));
}

#[test]
fn at_reply_corpus() {
    replay(&corpus("at_reply"), auv_modem::evologics::fuzzing::at_reply);
}

/// The replay cannot pass on a decoder that rejects everything: a corpus of one seed that does not decode
/// fails it, and so does a corpus without seeds.
#[test]
fn a_seed_that_does_not_decode_fails_the_replay() {
    let d = scratch("fuzz-replay");
    std::fs::write(d.join("seed-garbage"), b"\xff\x00 not a message").unwrap();
    let replayed = |dir: &std::path::Path| std::panic::catch_unwind(|| replay(dir, fuzzing::wire));
    assert!(replayed(&d).is_err(), "a seed that does not decode passed");
    std::fs::rename(d.join("seed-garbage"), d.join("0123abcd")).unwrap();
    assert!(replayed(&d).is_err(), "a corpus without seeds passed");
    let _ = std::fs::remove_dir_all(&d);
}

/// Writes the hand-made seeds of every target into `fuzz/corpus/<target>/seed-*` (real encoded messages,
/// frames and lines, and the shipped config files). Run once before fuzzing a fresh corpus:
/// `cargo test --test fuzz_corpus -- --ignored write_seeds`.
#[test]
#[ignore = "writes files: run explicitly to (re)create the seed inputs"]
fn write_seeds() {
    use auv_agents::controller::Share;
    use auv_agents::game::exchange::GainMessage;
    use auv_agents::link::frame;
    use auv_bridge::codec::{Command, Feedback, Frame, VescCodec, candump_line};
    use auv_plant::VehicleId;
    use auv_plant::wire::{ClockMsg, CommandMsg, Header, MeasurementMsg, TeamId, TruthMsg, encode};
    use auv_testbed::net::digest::ConfigDigestMsg;
    use auv_testbed::net::messages::{DeliveryEvent, FdiMsg, LinkEventsMsg, RxMsg, RxShare, SummaryMsg, TxMsg};

    let write = |target: &str, name: &str, bytes: &[u8]| {
        let dir = corpus(target);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(format!("seed-{name}")), bytes).unwrap();
    };
    let id = |v: i64| VehicleId::new(v).unwrap();
    let h = |src: u16| Header { v: 0, team: TeamId::new("t1").unwrap(), src, seq: 7, k: 42, t: 8.4 };

    // wire: one message of every schema.
    let gains = GainMessage {
        from: id(2),
        round: 3,
        neighbourhood: vec![id(2), id(1)],
        gain: (0..36).map(|j| f64::from(j) * 0.25 - 4.0).collect(),
        gamma_hat: [0.6, 1.0, 1.0],
        settled: false,
    };
    let share = Share {
        state: Some([1.0, -2.0, 0.5, 0.1, 0.0, -0.1]),
        plan: vec![[3.5, -1.0, 0.25]; 3],
        gamma_hat: Some([0.642, 1.0, 1.0]),
        error: Some([0.1; 6]),
        gains: Some(gains.clone()),
        leader: Some(auv_agents::leader::LeaderShare { pose: [10.0, -3.0, 0.1], hops: 2 }),
    };
    write("wire", "measurement", &encode(h(0), &MeasurementMsg { x: vec![1.0, 2.0, 0.3, 0.0, 0.1, -0.1] }));
    write("wire", "command", &encode(h(2), &CommandMsg { id: 2, tau: vec![170.0, 0.0, -1.5] }));
    write("wire", "clock", &encode(h(0), &ClockMsg { last: true }));
    write("wire", "truth", &encode(h(0), &TruthMsg { ids: vec![1, 2], xy: vec![0.0, 1.0, 2.0, 3.0] }));
    let thrust = auv_bridge::msg::ThrustMsg {
        id: 2,
        tau: vec![1.0, 2.0, 3.0],
        tau_cmd: vec![1.0, 2.0, 3.5],
        f: vec![10.0, -10.0, 5.0, 0.0],
        health: vec![0, 1, 2, 0],
        zeroed: false,
        bus_off: false,
    };
    write("wire", "thrust", &encode(h(2), &thrust));
    write("wire", "tx", &encode(h(3), &TxMsg { share: Some(share.clone()) }));
    write("wire", "tx-none", &encode(h(3), &TxMsg { share: None }));
    let summary: SummaryMsg = serde_json::from_value(serde_json::json!({
        "stats": {
            "solve_times": [0.001, 0.002], "fallbacks": 0, "failed_steps": 0, "messages_offered": 10,
            "fdi_deliveries": 1, "riccati_iterations": 12, "predicted_spectral_radius": 0.9,
            "absent_neighbour_steps": 0, "redesigns": 1, "redesign_iterations": 9, "predicted_cost": 12.5,
            "alpha": [0.2, 0.8],
            "fdi_events": [{ "vehicle": 2, "step": 80, "gamma_hat": [0.6, 1.0, 1.0], "delay": 1.4 }]
        },
        "silent_steps": 0, "skipped_steps": 0, "rejected": 0, "first_error": "none",
        "links": { "profile": "wl-m64", "totals": auv_agents::link::LinkStats::default(), "links": [],
                   "too_large": 0, "largest_share_bytes": 50, "unencodable": 0 }
    }))
    .unwrap();
    write("wire", "summary", &encode(h(1), &summary));
    let rx = RxMsg { arrivals: vec![RxShare { src: 2, sent_step: 41, share: share.clone() }] };
    write("wire", "rx", &encode(h(0), &rx));
    write("wire", "rx-empty", &encode(h(0), &RxMsg { arrivals: Vec::new() }));
    let events = LinkEventsMsg {
        delivered: vec![DeliveryEvent { src: 1, dst: 2, sent_step: 41, delay_s: 0.35, level_db: None, sinr_db: None }],
        dropped: vec![auv_lockstep::links::PacketDrop {
            src: id(3),
            dst: Some(id(4)),
            sent_step: 40,
            reason: auv_agents::link::DropReason::Collision,
            time: 8.3,
            level_db: None,
            sinr_db: None,
        }],
    };
    write("wire", "link-events", &encode(h(0), &events));
    let fdi = auv_agents::stats::FdiEvent { vehicle: 2, step: 80, gamma_hat: [0.6, 1.0, 1.0], delay: Some(1.4) };
    write("wire", "fdi", &encode(h(2), &FdiMsg(fdi)));
    let digest = ConfigDigestMsg {
        config: "0123456789abcdef".into(),
        scheme: "mpc-semi".into(),
        seed: 1,
        version: "auvtb 0.1.0 (abc1234)".into(),
    };
    write("wire", "config-digest", &encode(h(3), &digest));
    let can = auv_bridge::msg::CanFramesMsg {
        id: 2,
        iface: "vcan0".into(),
        frames: vec![auv_bridge::msg::CanFrameRecord {
            t_us: 1_700_000_000_000_000,
            tx: true,
            id: 0x117,
            extended: true,
            rtr: false,
            error: false,
            len: 4,
            data: vec![0, 0, 0xc7, 0x38],
        }],
        lost: 0,
    };
    write("wire", "can-frames", &encode(h(2), &can));

    // at_reply: what an S2C modem writes (replies, delivery reports, a RECVIM whose data holds the line
    // separators, a notification), as one stream and line by line.
    let at_lines: [(&str, &[u8]); 7] = [
        ("ok", b"OK\r\n"),
        ("error", b"ERROR WRONG FORMAT\r\n"),
        ("busy", b"BUSY delivering data to address 2\r\n"),
        ("address", b"3\r\n"),
        ("delivered", b"DELIVEREDIM,2\r\nFAILEDIM,4\r\n"),
        ("recvim", b"RECVIM,6,1,2,ack,420000,-50,180,0.00,a,\r\nb\n\r\n"),
        ("sendstart", b"SENDSTART,2,im,400000,0\r\n"),
    ];
    for (name, bytes) in at_lines {
        write("at_reply", name, bytes);
    }
    write("at_reply", "stream", &at_lines.iter().flat_map(|(_, b)| b.iter().copied()).collect::<Vec<u8>>());

    // frame: the shares of each scheme family, a gain message, a command frame.
    let state = Share { state: share.state, ..Share::default() };
    let mpc = Share { plan: share.plan.clone(), gamma_hat: share.gamma_hat, ..state.clone() };
    let game = Share { gamma_hat: share.gamma_hat, error: share.error, ..state.clone() };
    let gain_only = Share { gains: Some(gains), ..Share::default() };
    for (name, s) in [("state", &state), ("mpc", &mpc), ("game", &game), ("gains", &gain_only), ("all", &share)] {
        write("frame", name, &frame::encode(id(3), 0x1_0007, s).unwrap());
    }
    let cmds: Vec<_> = (1..=5).map(|i| (id(i), [170.0, -0.02 * i as f64, 3.3])).collect();
    write("frame", "commands", &frame::encode_commands(id(999), 5, &cmds).unwrap());

    // vesc and candump: every message of the profile, and the frames the decoder rejects.
    let c = VescCodec::vesc_default().unwrap();
    let mut frames = vec![
        ("duty", c.encode_command(5, &Command::Duty(0.5)).unwrap()),
        ("current", c.encode_command(23, &Command::Current(-1.5)).unwrap()),
        ("rpm", c.encode_command(1, &Command::Rpm(-3000.0)).unwrap()),
        ("status", c.encode_feedback(9, &Feedback::Status { erpm: 3000.0, current: 10.0, duty: 0.5 }).unwrap()),
        (
            "status4",
            c.encode_feedback(
                2,
                &Feedback::Status4 { temp_fet: 40.0, temp_motor: 55.5, current_in: 3.2, pid_pos: 90.0 },
            )
            .unwrap(),
        ),
        ("status5", c.encode_feedback(4, &Feedback::Status5 { tachometer: -12345.0, v_in: 24.1 }).unwrap()),
    ];
    frames.push(("standard", Frame { extended: false, id: 0x123, ..Frame::extended(0, &[1, 2]) }));
    frames.push(("rtr", Frame { rtr: true, len: 0, ..Frame::extended(0x917, &[]) }));
    frames.push(("error", Frame { error: true, ..Frame::extended(0x40, &[0; 8]) }));
    for (i, (name, f)) in frames.iter().enumerate() {
        let flags = u8::from(f.extended) | u8::from(f.rtr) << 1 | u8::from(f.error) << 2;
        let mut b = f.id.to_be_bytes().to_vec();
        b.extend([flags, f.len]);
        b.extend(f.data);
        // The standard, RTR and error frames are not VESC messages: kept as inputs the decoder must refuse
        // (not `seed-*`, which the replay requires to decode).
        if f.extended && !f.rtr && !f.error {
            write("vesc", name, &b);
        } else {
            let dir = corpus("vesc");
            std::fs::write(dir.join(format!("reject-{name}")), &b).unwrap();
        }
        let t = 1_700_000_000_000_000 + 20_000 * i as u64;
        write("candump", name, candump_line(t, "vcan0", f).as_bytes());
    }

    // Configs: the shipped files, and the documented bridge config.
    let root = repo();
    for (target, dir) in [
        ("link_profile", "configs/links"),
        ("scenario", "configs/thesis"),
        ("scenario", "configs/hil"),
        ("scenario", "configs/experiments"),
    ] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_none_or(|x| x != "toml") {
                continue;
            }
            write(target, p.file_stem().unwrap().to_str().unwrap(), &std::fs::read(&p).unwrap());
        }
    }
    let thruster = |x: f64, y: f64, a: f64| {
        format!("[[thruster]]\nx = {x}\ny = {y}\nangle_deg = {a}\nmin = -353.6\nmax = 353.6\n")
    };
    let curve = |node: u8, mode: &str| {
        format!("[[curve]]\nnode = {node}\nmode = \"{mode}\"\npoints = [[-353.6, -44.2], [0.0, 0.0], [353.6, 44.2]]\n")
    };
    let bridge = format!(
        "period_ms = 20\n[safety]\nstale_after_ms = 100\nzero_after_ms = 180\ndegraded_after_ms = 100\nlost_after_ms = 500\n{}{}{}{}{}{}{}{}",
        thruster(0.3, 0.2, -45.0),
        thruster(0.3, -0.2, 45.0),
        thruster(-0.3, 0.2, 45.0),
        thruster(-0.3, -0.2, -45.0),
        curve(1, "current"),
        curve(2, "rpm"),
        curve(3, "duty"),
        curve(4, "current"),
    );
    auv_bridge::config::BridgeFile::parse(&bridge).unwrap();
    write("bridge_config", "vectored-four", bridge.as_bytes());
}
