//! The thesis's team as a scenario, edited per test, and run through the lockstep runner: the closed-loop
//! tests drive the controllers exactly as every runtime does ([`auv_lockstep::runner::Lockstep`]), not
//! through a loop of their own.

#![allow(dead_code)]

use auv_agents::SchemeKind;
use auv_agents::controller::Share;
use auv_lockstep::config::{DEFAULT_SCENARIO, Resolved, Scenario};
use auv_lockstep::runner::{Lockstep, RunOutput, UnitDriver};
use auv_plant::metrics::wrap_angle;
use auv_plant::{PlantModel, VehicleId};
use std::fmt::Write as _;

/// The seed of the closed-loop tests' noise and currents (the figures in the notes were taken with it).
pub const SEED: u64 = 7;

/// The thesis's chapter-3 scenario (`configs/thesis/ch3-nominal.toml`), every vehicle pinned, for
/// `steps` steps of `scheme` on `plant`, with the closed-loop tests' seed.
pub fn thesis(scheme: SchemeKind, plant: PlantModel, steps: u64) -> Scenario {
    let mut sc = Scenario::parse(DEFAULT_SCENARIO).expect("the embedded scenario parses");
    sc.scenario.seed = SEED;
    sc.scenario.scheme = scheme.name().to_string();
    sc.scenario.duration = steps as f64 * sc.model.ts;
    sc.plant.model = plant;
    sc.metrics.window = Some([0.0, 40.0_f64.min(sc.scenario.duration)]);
    sc
}

/// A team of `n` vehicles on `topology` (TOML: `"ring"`, `"complete"`, `"line"` …) in a line abreast at
/// y = 0, −2, −4, 2, 4, 6, −6, …, every vehicle pinned, Table 3.2's initial poses cycled.
pub fn team(scheme: SchemeKind, plant: PlantModel, steps: u64, n: usize, topology: &str) -> Scenario {
    let ys = |i: usize| match i {
        0 => 0.0,
        1 => -2.0,
        2 => -4.0,
        3 => 2.0,
        4 => 4.0,
        5 => 6.0,
        6 => -6.0,
        _ => 2.0 * i as f64,
    };
    let mut t = String::new();
    let _ = writeln!(t, "[scenario]\nname = \"closed-loop\"\nduration = {}\nseed = {SEED}", steps as f64 * 0.2);
    let _ = writeln!(t, "[team]\ntopology = \"{topology}\"\nleader_gains = {:?}", vec![1.0; n]);
    for (i, p) in auv_agents::testing::table_3_2(n).iter().enumerate() {
        let _ =
            writeln!(t, "[[team.vehicles]]\nid = {}\ninitial = [{}, {}, {}, 0.0, 0.0, 0.0]", i + 1, p[0], p[1], p[2]);
    }
    let _ = writeln!(t, "[formation]\nanchor = {{ vehicle = 1, offset = [0.0, 0.0, 0.0] }}\npairs = [");
    for i in 1..n {
        let _ = writeln!(t, "  {{ from = 1, to = {}, offset = [0.0, {}, 0.0] }},", i + 1, ys(0) - ys(i));
    }
    let _ = writeln!(t, "]\n[metrics]\nwindow = [0.0, 40.0]");
    let mut sc = Scenario::parse(&t).unwrap_or_else(|e| panic!("{e}\n{t}"));
    sc.scenario.scheme = scheme.name().to_string();
    sc.plant.model = plant;
    sc
}

/// A 40 % loss of effectiveness on vehicle 2's X axis at `t_f`, reported at t_f + 4 s with a 7 % error
/// when `accommodate`; metrics over `window`. The error is read gamma-relative (Γ̂ = 0.6 · 1.07 = 0.642),
/// as when these closed-loop figures were recorded (agents/MPC_NOTES.md): they test the controllers'
/// accommodation, not the reading, which `auv_agents::fdi`'s tests pin.
pub fn loe40(sc: &mut Scenario, t_f: f64, accommodate: bool, window: [f64; 2]) {
    let fault = format!("[[faults]]\nvehicle = 2\naxis = \"x\"\nt_f = {t_f}\nkind = \"loe\"\nloss = 0.4\n");
    let extra: Scenario = Scenario::parse(&format!("{}\n{fault}", minimal())).expect("fault entry");
    sc.faults = extra.faults;
    sc.fdi.accommodate = accommodate;
    sc.fdi.delay = 4.0;
    sc.fdi.error = 0.07;
    sc.fdi.error_model = auv_agents::fdi::ErrorModel::GammaRelative;
    sc.metrics.window = Some(window);
}

fn minimal() -> &'static str {
    "[scenario]\nname = \"x\"\nduration = 1.0\n[team]\nleader_gains = [1.0]\n[[team.vehicles]]\nid = 1\ninitial = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n[formation]\nanchor = { vehicle = 1, offset = [0.0, 0.0, 0.0] }\npairs = []"
}

/// What a closed-loop run produced.
pub struct Outcome {
    /// The runner's output (metrics when the run completed, statistics, recording).
    pub out: RunOutput,
    /// Σ_i ‖pose error‖ at the end (the heading wrapped).
    pub final_pose_error: f64,
    /// Steps on which some agent offered a share carrying gain messages.
    pub gain_steps: Vec<u64>,
    /// Every unit's design report after the run, in the scheme's order.
    pub reports: Vec<(auv_agents::controller::ControlUnit, auv_agents::stats::UnitStats)>,
    /// The team design the scenario resolved to (the centralized schemes' on their own graph).
    pub design: auv_agents::TeamDesign,
}

impl Outcome {
    /// The measures; panics naming the failure when the run did not complete.
    pub fn metrics(&self) -> &auv_plant::Metrics {
        self.out.metrics.as_ref().unwrap_or_else(|| panic!("the run stopped: {:?}", self.out.failure))
    }
    /// Unit steps that fell back from the nominal problem.
    pub fn fallbacks(&self) -> u64 {
        self.out.stats.units.fallbacks
    }
}

/// Resolves and runs `sc` through [`Lockstep`].
pub fn run(sc: Scenario) -> Outcome {
    let r: Resolved = sc.resolve(None).unwrap_or_else(|e| panic!("scenario: {e}"));
    let mut l = Lockstep::new(&r).unwrap_or_else(|e| panic!("design: {e}"));
    let mut gain_steps = Vec::new();
    while l.running() {
        let k = l.step_index();
        let sent: Vec<(VehicleId, Share)> = l.step();
        if sent.iter().any(|(_, s)| s.gains.is_some()) {
            gain_steps.push(k);
        }
    }
    let reports = l.units().iter().map(|u: &UnitDriver| (u.unit(), u.controller().design_report())).collect();
    let out = l.finish().unwrap_or_else(|e| panic!("finish: {e}"));
    let last = out.recording.samples.last().expect("a recorded sample");
    let final_pose_error = last
        .truth
        .iter()
        .zip(&last.reference)
        .map(|(x, r)| {
            let mut e = (x - r).fixed_rows::<3>(0).into_owned();
            e[2] = wrap_angle(e[2]);
            e.norm()
        })
        .sum();
    Outcome { out, final_pose_error, gain_steps, reports, design: r.design.clone() }
}
