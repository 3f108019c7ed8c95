//! Tests of the ROS 2 adapter's pure parts: commands from outside checked, diagnostics.

use super::diagnostics::diagnostics;
use super::*;

fn team() -> TeamId {
    TeamId::new("t1").unwrap()
}

fn cmd(t: f64, force: [f64; 3]) -> Vec<u8> {
    msgs::WrenchStamped {
        header: Header { stamp: Time::from_secs(t), frame_id: "auv2/base_link".into() },
        force,
        torque: [0.0, 0.0, 1.0],
    }
    .encode()
}

#[test]
fn commands_from_outside_are_checked_before_use() {
    let ext: BTreeMap<String, usize> = [("/t1/auv2/cmd_wrench".to_string(), 1)].into();
    let key = graph::data_key(0, "/t1/auv2/cmd_wrench", &msgs::WRENCH_STAMPED);
    let ok = check_command(&key, &cmd(0.6, [10.0, 2.0, 0.0]), (0, &team()), &ext, 0.2).unwrap();
    assert_eq!(ok.k, 3);
    assert_eq!(ok.index, 1);
    assert_eq!(ok.tau, Input::new(10.0, -2.0, -1.0));
    // A wrong hash, a wrong type, an unknown vehicle, another domain, a NaN, garbage, a stamp between steps.
    let wrong_hash = key.replace(msgs::WRENCH_STAMPED.hash, msgs::ODOMETRY.hash);
    assert_eq!(check_command(&wrong_hash, &cmd(0.6, [1.0; 3]), (0, &team()), &ext, 0.2), Err(Refusal::Type));
    let wrong_type = graph::data_key(0, "/t1/auv2/cmd_wrench", &msgs::ODOMETRY);
    assert_eq!(check_command(&wrong_type, &cmd(0.6, [1.0; 3]), (0, &team()), &ext, 0.2), Err(Refusal::Type));
    let unknown = graph::data_key(0, "/t1/auv9/cmd_wrench", &msgs::WRENCH_STAMPED);
    assert_eq!(check_command(&unknown, &cmd(0.6, [1.0; 3]), (0, &team()), &ext, 0.2), Err(Refusal::Vehicle));
    let other_domain = graph::data_key(3, "/t1/auv2/cmd_wrench", &msgs::WRENCH_STAMPED);
    assert_eq!(check_command(&other_domain, &cmd(0.6, [1.0; 3]), (0, &team()), &ext, 0.2), Err(Refusal::Vehicle));
    assert_eq!(check_command(&key, &cmd(0.6, [f64::NAN, 0.0, 0.0]), (0, &team()), &ext, 0.2), Err(Refusal::Value));
    assert_eq!(check_command(&key, b"\x00\x01\x00\x00junk", (0, &team()), &ext, 0.2), Err(Refusal::Malformed));
    assert_eq!(check_command(&key, &cmd(0.65, [1.0; 3]), (0, &team()), &ext, 0.2), Err(Refusal::Malformed));
}

#[test]
fn diagnostics_report_the_true_fault_and_the_estimate() {
    use auv_plant::fault::{ActuatorFault, Axis, FaultKind};
    let faults = [ActuatorFault { vehicle: 1, axis: Axis::X, t_f: 4.0, kind: FaultKind::Loe { loss: 0.4 } }];
    let id = VehicleId::new(2).unwrap();
    let before = diagnostics(id, 3.8, 1, &faults, None, None);
    assert_eq!(before[0].level, msgs::Level::Ok);
    let est = auv_agents::stats::FdiEvent { vehicle: 2, step: 30, gamma_hat: [0.62, 1.0, 1.0], delay: Some(2.0) };
    let after = diagnostics(id, 4.0, 1, &faults, Some(&est), Some(CommandSource::Fallback));
    assert_eq!(after[0].level, msgs::Level::Warn);
    assert!(after[0].values.contains(&("gamma.x".into(), "0.6".into())));
    assert!(after[0].values.contains(&("gamma_hat.x".into(), "0.62".into())));
    assert_eq!(after[1].level, msgs::Level::Warn);
    // Another vehicle's fault is not this one's.
    assert_eq!(diagnostics(id, 5.0, 0, &faults, None, None)[0].level, msgs::Level::Ok);
}
