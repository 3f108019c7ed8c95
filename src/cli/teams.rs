//! `auvtb teams`: the random-team property suite.

use auv_agents::SchemeKind;
use auv_testbed::experiments::teams::{Outcome, Property, TeamOptions, TeamResult, judged_schemes, suite};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// An on/off switch on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Switch {
    On,
    Off,
}

/// `[fdi] mode` on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FdiModeArg {
    Emulated,
    Estimated,
    Feedback,
}

impl From<FdiModeArg> for auv_agents::fdi::FdiMode {
    fn from(m: FdiModeArg) -> Self {
        match m {
            FdiModeArg::Emulated => Self::Emulated,
            FdiModeArg::Estimated => Self::Estimated,
            FdiModeArg::Feedback => Self::Feedback,
        }
    }
}

/// `auvtb teams` arguments.
#[derive(Debug, clap::Args)]
pub struct TeamsArgs {
    /// Number of teams.
    #[arg(long, default_value_t = 200)]
    count: u64,
    /// Seed of the first team (team k has seed first_seed + k).
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Smallest team.
    #[arg(long, default_value_t = 2)]
    min_vehicles: usize,
    /// Largest team.
    #[arg(long, default_value_t = 20)]
    max_vehicles: usize,
    /// Comma-separated schemes (default: every scheme but the oracle `lqr`).
    #[arg(long, value_delimiter = ',')]
    schemes: Option<Vec<SchemeKind>>,
    /// `[control] formulation` of every team (default: none written, so the teams run what a config without
    /// a `[control]` section gets: robust).
    #[arg(long)]
    formulation: Option<auv_agents::Formulation>,
    /// Offset-free tracking ([control.offset_free] enabled), overriding the formulation; off with the leader
    /// observer off is the thesis's formulation.
    #[arg(long, value_enum)]
    offset_free: Option<Switch>,
    /// The leader observer ([control.leader_observer] enabled), overriding the formulation: unpinned agents
    /// estimate x^* from their neighbours' shares; off is the thesis's information structure.
    #[arg(long, value_enum)]
    leader_observer: Option<Switch>,
    /// Link profile of every team ([links] profile: a built-in name such as evologics-s2c-im or wl-m64, or a
    /// file), at the profile's documented share period (default: ideal links).
    #[arg(long)]
    profile: Option<String>,
    /// `[fdi] mode` of every team (default: none written, the emulated FDI); with `estimated` the table adds
    /// each scheme's false alarms and detection delays.
    #[arg(long)]
    fdi: Option<FdiModeArg>,
    /// Bound on every vehicle's final position error [m] (default 0.1 with offset-free, 0.3 without).
    #[arg(long)]
    final_bound: Option<f64>,
    /// Bound on J_x relative to the best scheme on the team.
    #[arg(long, default_value_t = 3.0)]
    ratio: f64,
    /// Probability of an LOE fault per team.
    #[arg(long, default_value_t = 0.3)]
    fault_probability: f64,
    /// Threads (default: every core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Write one CSV row per team and scheme here.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write the scenario file of every team with a violation into this directory (re-run one with
    /// `auvtb run --config DIR/team-<seed>.toml --scheme S`).
    #[arg(long)]
    dump: Option<PathBuf>,
}

/// `auvtb teams`: check the arguments, run the suite, print the property's judgement, write the CSV and the
/// dumps. Ok(true) when no run violates the property.
pub fn cmd_teams(a: TeamsArgs) -> anyhow::Result<bool> {
    let (schemes, opts, property) = team_setup(&a)?;
    let results = run_teams(&a, &opts, &schemes, property);
    print_header(&a, &opts, &property);
    print_losses(&schemes, &results);
    if a.fdi.is_some() {
        print_fdi(&schemes, &results);
    }
    let all: Vec<&String> = results.iter().flat_map(|r| r.violations.iter().map(|(_, v)| v)).collect();
    for v in &all {
        outln!("  {v}");
    }
    if let Some(dir) = &a.dump {
        dump_violations(dir, &results)?;
    }
    if let Some(path) = &a.csv {
        write_csv(path, &results)?;
    }
    Ok(all.is_empty())
}

/// The arguments checked and turned into the schemes, the teams' options and the property they must keep.
fn team_setup(a: &TeamsArgs) -> anyhow::Result<(Vec<SchemeKind>, TeamOptions, Property)> {
    if !(2..=20).contains(&a.min_vehicles) || !(a.min_vehicles..=20).contains(&a.max_vehicles) {
        anyhow::bail!("--min-vehicles and --max-vehicles must satisfy 2 ≤ min ≤ max ≤ 20");
    }
    if !(0.0..=1.0).contains(&a.fault_probability) {
        anyhow::bail!("--fault-probability must lie in [0, 1]");
    }
    let schemes = a.schemes.clone().unwrap_or_else(judged_schemes);
    let opts = TeamOptions {
        min_vehicles: a.min_vehicles,
        max_vehicles: a.max_vehicles,
        fault_probability: a.fault_probability,
        formulation: a.formulation,
        offset_free: a.offset_free.map(|s| s == Switch::On),
        leader_observer: a.leader_observer.map(|s| s == Switch::On),
        profile: a.profile.clone(),
        fdi_mode: a.fdi.map(Into::into),
        ..TeamOptions::default()
    };
    if let Some(p) = &opts.profile {
        auv_lockstep::links::load_profile(p).map_err(|e| anyhow::anyhow!("--profile {p}: {e}"))?;
    }
    let mut property = Property::for_tracking(opts.offset_free_enabled());
    property.ratio = a.ratio;
    if let Some(b) = a.final_bound {
        property.final_bound = b;
    }
    Ok((schemes, opts, property))
}

/// The suite on teams first_seed..first_seed + count, each team's violations reported on stderr as it ends.
fn run_teams(a: &TeamsArgs, opts: &TeamOptions, schemes: &[SchemeKind], property: Property) -> Vec<TeamResult> {
    let jobs = a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let done = AtomicU64::new(0);
    suite(a.first_seed..a.first_seed + a.count, opts, schemes, property, jobs, &|r| {
        let k = done.fetch_add(1, Ordering::Relaxed) + 1;
        eprintln!(
            "[{k}/{}] team {} ({} vehicles, {:?}, {} pinned{}): {} violation(s)",
            a.count,
            r.team.seed,
            r.team.vehicles,
            r.team.family,
            r.team.pinned,
            if r.team.faulty { ", fault" } else { "" },
            r.violations.len()
        );
    })
}

/// The line that says what was run and what was judged.
fn print_header(a: &TeamsArgs, opts: &TeamOptions, property: &Property) {
    let switch = |s: Option<Switch>| match s {
        None => "as the formulation",
        Some(Switch::On) => "on",
        Some(Switch::Off) => "off",
    };
    outln!(
        "{} teams, seeds {}..{}, formulation {}, offset-free {}, leader observer {}, links {}, final bound {} m, J_x ratio {}",
        a.count,
        a.first_seed,
        a.first_seed + a.count,
        a.formulation
            .map_or_else(|| format!("{} (the default)", auv_agents::Formulation::default()), |f| f.to_string()),
        switch(a.offset_free),
        switch(a.leader_observer),
        opts.profile.as_deref().unwrap_or("ideal"),
        property.final_bound,
        property.ratio
    );
}

/// Per scheme: the teams it ran on and on how many it lost the property.
fn print_losses(schemes: &[SchemeKind], results: &[TeamResult]) {
    outln!("{:<20} {:>6} {:>6} {:>8}", "scheme", "runs", "lost", "rate");
    for s in schemes {
        let lost = results.iter().filter(|r| r.violations.iter().any(|(k, _)| k == s)).count();
        outln!(
            "{:<20} {:>6} {:>6} {:>7.1}%",
            s.name(),
            results.len(),
            lost,
            100.0 * lost as f64 / results.len().max(1) as f64
        );
    }
}

/// Per scheme, with an FDI mode set: false alarms, faulty teams, detections and the worst detection delay.
fn print_fdi(schemes: &[SchemeKind], results: &[TeamResult]) {
    outln!(
        "{:<20} {:>6} {:>12} {:>9} {:>9} {:>11}",
        "scheme",
        "runs",
        "false alarms",
        "faulty",
        "detected",
        "t_d max [s]"
    );
    for s in schemes {
        let mine: Vec<(&TeamResult, &Outcome)> =
            results.iter().flat_map(|r| r.outcomes.iter().filter(|o| o.scheme == *s).map(move |o| (r, o))).collect();
        let alarms: usize = mine.iter().map(|(_, o)| o.false_alarms).sum();
        let faulty = mine.iter().filter(|(r, _)| r.team.faulty).count();
        let delays: Vec<f64> = mine.iter().filter_map(|(_, o)| o.detection_delay).collect();
        let worst = delays.iter().copied().fold(f64::NAN, f64::max);
        outln!("{:<20} {:>6} {:>12} {:>9} {:>9} {:>11.2}", s.name(), mine.len(), alarms, faulty, delays.len(), worst);
    }
}

/// The scenario file of every team with a violation, as DIR/team-<seed>.toml.
fn dump_violations(dir: &Path, results: &[TeamResult]) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    for r in results.iter().filter(|r| !r.violations.is_empty()) {
        let path = dir.join(format!("team-{}.toml", r.team.seed));
        auv_testbed::results::atomic::write_atomic(&path, r.team.toml.as_bytes())
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    }
    Ok(())
}

/// One CSV row per team and scheme.
fn write_csv(path: &Path, results: &[TeamResult]) -> anyhow::Result<()> {
    let mut text = String::from("seed,vehicles,family,pinned,faulty,scheme,j_x,final_error,failure,control_error\n");
    for r in results {
        for o in &r.outcomes {
            text.push_str(&format!(
                "{},{},{:?},{},{},{},{},{},{},{}\n",
                r.team.seed,
                r.team.vehicles,
                r.team.family,
                r.team.pinned,
                r.team.faulty,
                o.scheme,
                o.j_x,
                o.final_error,
                o.failure.as_deref().unwrap_or("").replace(',', ";"),
                o.control_error.as_deref().unwrap_or("").replace(',', ";")
            ));
        }
    }
    auv_testbed::results::atomic::write_atomic(path, text.as_bytes())
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
}
