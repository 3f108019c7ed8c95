//! Random teams: a seeded generator of scenarios beyond the thesis's one team, and the property every
//! scheme must keep on them (the formation-control issue: a result that holds on one scenario is a
//! hypothesis).
//!
//! A team is written as a scenario file — the same TOML a user writes — so the generator exercises the
//! whole path (config validation, design, lockstep run, metrics). What varies, per seed:
//! - 2–20 vehicles (a range the caller chooses);
//! - a connected graph: line, star, ring, complete, random tree, or a random tree with extra edges;
//! - 1..N pinned vehicles with g_i ∈ {0.5, 1, 2};
//! - formation offsets of 1–10 m between consecutive vehicles, initial errors up to 2 m per axis, headings
//!   up to ±0.5 rad;
//! - optionally a loss-of-effectiveness fault (10–40 %) on any axis of any vehicle in the first third of
//!   the mission, with FDI delay 0–6 s and estimation error 0–20 %.
//!
//! The thesis's vehicles, current (4 N on X and Y, with its random walk) and measurement noise are kept.

use crate::config::Scenario;
use crate::runner::RunOutput;
use auv_agents::SchemeKind;
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use rand_distr::{Distribution, Uniform};
use std::fmt::Write as _;

mod fdi;
pub use fdi::{FaultDetection, FdiOutcome, fault_detections, fdi_outcome};

/// What the generator may draw.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamOptions {
    /// Smallest team.
    pub min_vehicles: usize,
    /// Largest team.
    pub max_vehicles: usize,
    /// Probability of an LOE fault.
    pub fault_probability: f64,
    /// Mission length [s].
    pub duration: f64,
    /// `[control] formulation`; `None` writes no key (what a user gets: the default, robust).
    pub formulation: Option<auv_agents::Formulation>,
    /// `[control.offset_free] enabled`; `None` writes no key (the formulation decides).
    pub offset_free: Option<bool>,
    /// `[control.leader_observer] enabled`; `None` writes no key (the formulation decides).
    pub leader_observer: Option<bool>,
    /// `[links] profile` (a built-in name or a file); `None`: no `[links]` section (ideal links). The profile's
    /// documented share period applies, as for a user who names only the profile.
    pub profile: Option<String>,
    /// `[fdi] mode`; `None` writes no key (the emulated FDI).
    pub fdi_mode: Option<auv_agents::fdi::FdiMode>,
}

impl TeamOptions {
    /// The control section the drawn teams get: the TOML lines, empty when every option is `None`.
    fn control_toml(&self) -> String {
        let mut t = String::new();
        if let Some(f) = self.formulation {
            let _ = writeln!(t, "[control]\nformulation = \"{f}\"");
        }
        if let Some(on) = self.offset_free {
            let _ = writeln!(t, "[control.offset_free]\nenabled = {on}");
        }
        if let Some(on) = self.leader_observer {
            let _ = writeln!(t, "[control.leader_observer]\nenabled = {on}");
        }
        t
    }

    /// Whether the drawn teams run with offset-free tracking (the default formulation's choice unless set).
    pub fn offset_free_enabled(&self) -> bool {
        self.offset_free.unwrap_or(self.formulation.unwrap_or_default() == auv_agents::Formulation::Robust)
    }
}

impl Default for TeamOptions {
    fn default() -> Self {
        Self {
            min_vehicles: 2,
            max_vehicles: 20,
            fault_probability: 0.3,
            duration: 60.0,
            formulation: None,
            offset_free: None,
            leader_observer: None,
            profile: None,
            fdi_mode: None,
        }
    }
}

/// The graph families drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// 1–2–…–N.
    Line,
    /// Vehicle 1 linked to every other.
    Star,
    /// A ring (N ≥ 3).
    Ring,
    /// Every pair.
    Complete,
    /// A uniformly attached random tree.
    Tree,
    /// A random tree plus extra edges.
    Random,
}

/// One drawn team.
#[derive(Debug, Clone)]
pub struct Team {
    /// Seed it was drawn from.
    pub seed: u64,
    /// Team size.
    pub vehicles: usize,
    /// Graph family.
    pub family: Family,
    /// Pinned vehicles.
    pub pinned: usize,
    /// Whether it has a fault.
    pub faulty: bool,
    /// The scenario text.
    pub toml: String,
}

struct Draw(ChaCha12Rng);

impl Draw {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        if hi <= lo {
            return lo;
        }
        Uniform::new(lo, hi).map(|u| u.sample(&mut self.0)).unwrap_or(lo)
    }
    /// An integer in lo..=hi.
    fn int(&mut self, lo: usize, hi: usize) -> usize {
        if hi <= lo {
            return lo;
        }
        Uniform::new_inclusive(lo, hi).map(|u| u.sample(&mut self.0)).unwrap_or(lo)
    }
    fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[self.int(0, items.len() - 1)]
    }
}

/// Draws team `seed`: its size and graph family, the graph, who is pinned, the formation, whether a fault
/// strikes, and writes the scenario (the draws in this order: a team's scenario is its seed's).
pub fn random_team(seed: u64, opts: &TeamOptions) -> Team {
    let mut r = Draw(ChaCha12Rng::seed_from_u64(seed ^ 0x7ea3_5eed));
    let n = r.int(opts.min_vehicles.max(2), opts.max_vehicles.max(opts.min_vehicles.max(2)));
    let families: &[Family] = if n >= 3 {
        &[Family::Line, Family::Star, Family::Ring, Family::Complete, Family::Tree, Family::Random]
    } else {
        &[Family::Line]
    };
    let family = r.pick(families);
    let edges = draw_edges(&mut r, n, family);
    let (pinned, gains) = draw_pinning(&mut r, n);
    // Offsets: consecutive vehicles 1–10 m apart in a random direction, headings equal (the leader's).
    let mut offsets = vec![[0.0f64; 2]; n];
    for i in 1..n {
        let dist = r.uniform(1.0, 10.0);
        let angle = r.uniform(-std::f64::consts::PI, std::f64::consts::PI);
        offsets[i] = [offsets[i - 1][0] + dist * angle.cos(), offsets[i - 1][1] + dist * angle.sin()];
    }
    let faulty = r.uniform(0.0, 1.0) < opts.fault_probability;
    let mut t = fixed_sections(seed, n, family, pinned, opts);
    write_team(&mut t, &mut r, &edges, &gains, &offsets);
    if faulty {
        write_fault(&mut t, &mut r, n, opts);
    }
    if let Some(m) = opts.fdi_mode {
        let head = if faulty { "" } else { "[fdi]\n" };
        let _ = writeln!(t, "{head}mode = \"{}\"\n", m.name());
    }
    let _ = writeln!(t, "[metrics]\nwindow = [0.0, {}]\nstates = \"full\"\n", opts.duration);
    if let Some(p) = &opts.profile {
        let _ = writeln!(t, "[links]\nprofile = \"{p}\"\n");
    }
    t.push_str(&opts.control_toml());
    Team { seed, vehicles: n, family, pinned, faulty, toml: t }
}

/// The graph's edges (vehicle indices) of `family` on n vehicles; a tree or a random graph is drawn.
fn draw_edges(r: &mut Draw, n: usize, family: Family) -> Vec<(usize, usize)> {
    let mut edges: Vec<(usize, usize)> = Vec::new();
    match family {
        Family::Line => edges.extend((1..n).map(|i| (i - 1, i))),
        Family::Star => edges.extend((1..n).map(|i| (0, i))),
        Family::Ring => edges.extend((0..n).map(|i| (i, (i + 1) % n))),
        Family::Complete => {
            for i in 0..n {
                edges.extend((i + 1..n).map(|j| (i, j)));
            }
        }
        Family::Tree | Family::Random => {
            for i in 1..n {
                let parent = r.int(0, i - 1);
                edges.push((parent, i));
            }
            if family == Family::Random {
                for _ in 0..r.int(1, n) {
                    let (a, b) = (r.int(0, n - 1), r.int(0, n - 1));
                    let (a, b) = (a.min(b), a.max(b));
                    if a != b && !edges.iter().any(|&(p, q)| (p.min(q), p.max(q)) == (a, b)) {
                        edges.push((a, b));
                    }
                }
            }
        }
    }
    edges
}

/// How many vehicles see the leader (1 to n), which, and their pinning gains g_i.
fn draw_pinning(r: &mut Draw, n: usize) -> (usize, Vec<f64>) {
    let pinned = r.int(1, n);
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = r.int(0, i);
        order.swap(i, j);
    }
    let mut gains = vec![0.0; n];
    for &i in &order[..pinned] {
        gains[i] = r.pick(&[0.5, 1.0, 2.0]);
    }
    (pinned, gains)
}

/// The sections every random team shares: scenario, model, the thesis's vehicle, plant, current and noise.
fn fixed_sections(seed: u64, n: usize, family: Family, pinned: usize, opts: &TeamOptions) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# Random team {seed}: {n} vehicles, {family:?} graph, {pinned} pinned (generated by src/experiments/teams/mod.rs)"
    );
    let _ = writeln!(
        t,
        "[scenario]\nname = \"team-{seed}\"\ndescription = \"random team {seed}\"\nduration = {}\nseed = {seed}\nscheme = \"lqr\"\n",
        opts.duration
    );
    let _ = writeln!(t, "[model]\nts = 0.2\noperating_point = {{ psi = 0.0, velocity = [0.0, 0.0, 0.0] }}\n");
    let _ = writeln!(
        t,
        "[vehicle]\nmass = [200.0, 250.0, 80.0]\ndamping = [170.0, 100.0, 50.0]\ntau_max = [400.0, 400.0, 100.0]\n"
    );
    let _ = writeln!(
        t,
        "[plant]\nmodel = \"nonlinear\"\nsubsteps = 10\ncurrent_mean = [4.0, 4.0, 0.0]\ncurrent_sigma = [5e-3, 5e-3, 0.0]\nnoise_sigma = [5e-3, 5e-3, 5e-3, 0.0, 0.0, 0.0]\ndivergence_limit = 1e4\n"
    );
    t
}

/// `[team]` (graph and pinning), the vehicles (each placed near its offset with a drawn error), the
/// formation and the leader.
fn write_team(t: &mut String, r: &mut Draw, edges: &[(usize, usize)], gains: &[f64], offsets: &[[f64; 2]]) {
    let edge_list: Vec<String> = edges.iter().map(|(a, b)| format!("[{}, {}]", a + 1, b + 1)).collect();
    let _ = writeln!(
        t,
        "[team]\ntopology = {{ edges = [{}] }}\ncentralized_topology = \"complete\"\nleader_gains = [{}]\n",
        edge_list.join(", "),
        gains.iter().map(|g| format!("{g:.1}")).collect::<Vec<_>>().join(", ")
    );
    for (i, d) in offsets.iter().enumerate() {
        let (ex, ey) = (r.uniform(-2.0, 2.0), r.uniform(-2.0, 2.0));
        let psi = r.uniform(-0.5, 0.5);
        let _ = writeln!(
            t,
            "[[team.vehicles]]\nid = {}\ninitial = [{:.6}, {:.6}, {:.6}, 0.0, 0.0, 0.0]",
            i + 1,
            d[0] + ex,
            d[1] + ey,
            psi
        );
    }
    let pairs: Vec<String> = (1..offsets.len())
        .map(|i| {
            format!(
                "  {{ from = {}, to = {}, offset = [{:.6}, {:.6}, 0.0] }},",
                i,
                i + 1,
                offsets[i - 1][0] - offsets[i][0],
                offsets[i - 1][1] - offsets[i][1]
            )
        })
        .collect();
    let _ = writeln!(
        t,
        "\n[formation]\nanchor = {{ vehicle = 1, offset = [0.0, 0.0, 0.0] }}\npairs = [\n{}\n]\n",
        pairs.join("\n")
    );
    let _ = writeln!(t, "[leader]\ninitial = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]\nu_star = [170.0, 0.0, 0.0]\n");
}

/// One drawn LOE fault (vehicle, axis, severity, time) and the FDI that reports it (delay, error).
fn write_fault(t: &mut String, r: &mut Draw, n: usize, opts: &TeamOptions) {
    let vehicle = r.int(1, n);
    let axis = r.pick(&["x", "y", "yaw"]);
    let loss = r.uniform(0.1, 0.4);
    let t_f = r.uniform(5.0, opts.duration / 3.0);
    let delay = r.uniform(0.0, 6.0);
    let error = r.uniform(0.0, 0.2);
    let _ = writeln!(
        t,
        "[[faults]]\nvehicle = {vehicle}\naxis = \"{axis}\"\nt_f = {t_f:.3}\nkind = \"loe\"\nloss = {loss:.4}\n\n[fdi]\naccommodate = true\ndelay = {delay:.3}\nerror = {error:.4}\n"
    );
}

/// How one scheme did on one team.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The scheme.
    pub scheme: SchemeKind,
    /// J_x (∞ if the run did not complete).
    pub j_x: f64,
    /// The largest final position error of any vehicle [m] (∞ if the run did not complete).
    pub final_error: f64,
    /// Why it did not complete (design refused, diverged).
    pub failure: Option<String>,
    /// The first step a control unit could not decide (it held its command, `runner::SafeLaw`), e.g. a
    /// central unit over an acoustic link before the first measurement reaches it. Reported, not a
    /// violation: the run completed, and its final error and J_x say what the missed step cost.
    pub control_error: Option<String>,
    /// The FDI's decisions that match no fault (another vehicle or axis, or before t_f): false alarms.
    pub false_alarms: usize,
    /// Detection delay t_d = (first decision on the faulty vehicle's axis) − t_f [s], when the team has a
    /// fault and it was detected.
    pub detection_delay: Option<f64>,
}

/// The schemes whose runs are judged (every scheme but the oracle lane tracker `lqr`, which uses x^* on
/// every vehicle and so is no fair comparison).
pub fn judged_schemes() -> Vec<SchemeKind> {
    SchemeKind::ALL.iter().copied().filter(|s| *s != SchemeKind::Lqr).collect()
}

/// The largest distance of any vehicle from its place x_i^* at the last recorded step [m] (∞ if a
/// position is not finite; None for an empty recording).
pub fn final_error(out: &RunOutput) -> Option<f64> {
    out.recording.samples.last().map(|s| {
        s.truth.iter().zip(&s.reference).fold(0.0f64, |a, (x, r)| {
            let e = ((x[0] - r[0]).powi(2) + (x[1] - r[1]).powi(2)).sqrt();
            if e.is_finite() { a.max(e) } else { f64::INFINITY }
        })
    })
}

/// Runs `scheme` on `team` in process (no Zenoh).
pub fn run_team(team: &Team, scheme: SchemeKind) -> Outcome {
    let fail = |why: String| Outcome {
        scheme,
        j_x: f64::INFINITY,
        final_error: f64::INFINITY,
        failure: Some(why),
        control_error: None,
        false_alarms: 0,
        detection_delay: None,
    };
    let resolved = match Scenario::parse(&team.toml).and_then(|s| s.resolve(Some(scheme))) {
        Ok(r) => r,
        Err(e) => return fail(format!("config: {e}")),
    };
    let out: RunOutput = match crate::runner::run(&resolved) {
        Ok(o) => o,
        Err(e) => return fail(format!("{e}")),
    };
    if let Some(f) = &out.failure {
        return fail(format!("{f}"));
    }
    let Some(m) = &out.metrics else { return fail("no metrics".into()) };
    let final_error = final_error(&out).unwrap_or(f64::INFINITY);
    let fdi = fdi_outcome(&resolved, &out);
    Outcome {
        scheme,
        j_x: m.j_x,
        final_error,
        failure: None,
        control_error: out.first_control_error.clone(),
        false_alarms: fdi.false_alarms,
        detection_delay: fdi.delay,
    }
}

/// The property: every run completes, ends within `final_bound` m of its place on every vehicle, and has
/// a J_x within `ratio`× of the best judged scheme on that team. Returns the violations, one line each.
pub fn violations(team: &Team, outcomes: &[Outcome], final_bound: f64, ratio: f64) -> Vec<(SchemeKind, String)> {
    let best = outcomes.iter().map(|o| o.j_x).fold(f64::INFINITY, f64::min);
    let mut v = Vec::new();
    for o in outcomes {
        let what = format!(
            "team {} ({} vehicles, {:?}, {} pinned{}) {}",
            team.seed,
            team.vehicles,
            team.family,
            team.pinned,
            if team.faulty { ", LOE fault" } else { "" },
            o.scheme
        );
        if let Some(f) = &o.failure {
            v.push((o.scheme, format!("{what}: did not complete: {f}")));
        } else if o.final_error.is_nan() || o.final_error > final_bound {
            v.push((o.scheme, format!("{what}: final error {:.3} m > {final_bound} m", o.final_error)));
        } else if o.j_x.is_nan() || o.j_x > ratio * best {
            v.push((o.scheme, format!("{what}: J_x {:.3} > {ratio}× the best {:.3}", o.j_x, best)));
        }
    }
    v
}

/// One team's results.
#[derive(Debug, Clone)]
pub struct TeamResult {
    /// The team.
    pub team: Team,
    /// One outcome per scheme, in the order asked.
    pub outcomes: Vec<Outcome>,
    /// The property's violations, by scheme.
    pub violations: Vec<(SchemeKind, String)>,
}

/// The property's bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Property {
    /// Largest final position error of any vehicle [m].
    pub final_bound: f64,
    /// Largest J_x relative to the best judged scheme on the team.
    pub ratio: f64,
}

impl Property {
    /// The bounds: 0.1 m with offset-free tracking, 0.3 m without; 3× the best J_x.
    pub fn for_tracking(offset_free: bool) -> Self {
        Self { final_bound: if offset_free { 0.1 } else { 0.3 }, ratio: 3.0 }
    }
}

/// Runs `schemes` on the teams of `seeds`, on `jobs` threads (each team's schemes on one thread, so the
/// results do not depend on `jobs`); `progress` is called after each team.
pub fn suite(
    seeds: std::ops::Range<u64>,
    opts: &TeamOptions,
    schemes: &[SchemeKind],
    property: Property,
    jobs: usize,
    progress: &(dyn Fn(&TeamResult) + Sync),
) -> Vec<TeamResult> {
    let next = std::sync::atomic::AtomicU64::new(seeds.start);
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| {
                loop {
                    let seed = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if seed >= seeds.end {
                        break;
                    }
                    let team = random_team(seed, opts);
                    let outcomes: Vec<Outcome> = schemes.iter().map(|s| run_team(&team, *s)).collect();
                    let violations = violations(&team, &outcomes, property.final_bound, property.ratio);
                    let r = TeamResult { team, outcomes, violations };
                    progress(&r);
                    if let Ok(mut v) = results.lock() {
                        v.push(r);
                    }
                }
            });
        }
    });
    let mut v = results.into_inner().unwrap_or_default();
    v.sort_by_key(|r| r.team.seed);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every drawn team is a valid scenario with a connected graph, its sizes in range, and the draw is a
    /// function of the seed alone.
    #[test]
    fn drawn_teams_are_valid_and_reproducible() {
        let opts = TeamOptions { min_vehicles: 2, max_vehicles: 20, ..TeamOptions::default() };
        let mut families = std::collections::BTreeSet::new();
        for seed in 0..60 {
            let t = random_team(seed, &opts);
            assert!((2..=20).contains(&t.vehicles));
            assert!((1..=t.vehicles).contains(&t.pinned));
            let r = Scenario::parse(&t.toml).and_then(|s| s.resolve(Some(SchemeKind::MpcSemi)));
            assert!(r.is_ok(), "team {seed}: {:?}\n{}", r.err(), t.toml);
            assert_eq!(random_team(seed, &opts).toml, t.toml);
            families.insert(format!("{:?}", t.family));
        }
        assert_eq!(families.len(), 6, "{families:?}");
        assert_ne!(random_team(1, &opts).toml, random_team(2, &opts).toml);
    }

    /// With no option set a drawn team has no [control] section (what a user who writes a team gets); each
    /// option writes its own key, and the keys are what the scenario then runs.
    #[test]
    fn options_write_only_the_keys_they_set() {
        let plain = random_team(3, &TeamOptions::default());
        assert!(!plain.toml.contains("[control") && !plain.toml.contains("[links]"), "{}", plain.toml);
        let r = Scenario::parse(&plain.toml).unwrap().resolve(Some(SchemeKind::MpcSemi)).unwrap();
        assert_eq!(r.design.control.formulation_report().label, "robust");
        let opts = TeamOptions {
            formulation: Some(auv_agents::Formulation::Thesis),
            offset_free: Some(true),
            profile: Some("wl-m64".into()),
            ..TeamOptions::default()
        };
        let t = random_team(3, &opts);
        let sc = Scenario::parse(&t.toml).unwrap();
        assert_eq!(sc.links.profile, "wl-m64");
        let r = sc.resolve(Some(SchemeKind::MpcSemi)).unwrap();
        assert_eq!(r.design.control.formulation_report().label, "thesis (offset-free on, leader observer off)");
        assert!(opts.offset_free_enabled() && TeamOptions::default().offset_free_enabled());
        let thesis = TeamOptions { formulation: Some(auv_agents::Formulation::Thesis), ..TeamOptions::default() };
        assert!(!thesis.offset_free_enabled());
    }

    fn team() -> Team {
        Team { seed: 9, vehicles: 4, family: Family::Ring, pinned: 1, faulty: true, toml: String::new() }
    }

    fn outcome(scheme: SchemeKind, j_x: f64, final_error: f64, failure: Option<&str>) -> Outcome {
        Outcome {
            scheme,
            j_x,
            final_error,
            failure: failure.map(str::to_string),
            control_error: None,
            false_alarms: 0,
            detection_delay: None,
        }
    }

    /// Every branch of the property: a run that did not complete, a final error over the bound (and NaN),
    /// a J_x over the ratio times the best (and NaN); the bounds themselves pass; the best is the smallest
    /// J_x of the team, a failed run's ∞ never the best; one violation per run, the first that applies.
    #[test]
    fn violations_names_each_branch_and_passes_the_bounds_themselves() {
        use SchemeKind::*;
        let names = |v: &[(SchemeKind, String)]| v.iter().map(|(k, _)| *k).collect::<Vec<_>>();
        let ok = [outcome(MpcSemi, 2.0, 0.05, None), outcome(GameSemi, 6.0, 0.1, None)];
        assert!(violations(&team(), &ok, 0.1, 3.0).is_empty(), "J_x exactly 3× the best, error exactly at the bound");
        // J_x just over the ratio: the rule fires, and its line says by how much.
        let v =
            violations(&team(), &[outcome(MpcSemi, 2.0, 0.05, None), outcome(GameSemi, 6.001, 0.0, None)], 0.1, 3.0);
        assert_eq!(names(&v), vec![GameSemi]);
        assert!(v[0].1.contains("J_x 6.001 > 3× the best 2.000"), "{v:?}");
        assert!(v[0].1.starts_with("team 9 (4 vehicles, Ring, 1 pinned, LOE fault) game-semi"), "{v:?}");
        // A tighter ratio catches what 3× lets through.
        assert_eq!(names(&violations(&team(), &ok, 0.1, 2.5)), vec![GameSemi]);
        // The final-error bound: over it, and NaN; the 0.3 m bound of the thesis formulation lets 0.25 through.
        let far = [outcome(MpcSemi, 2.0, 0.25, None), outcome(LqrDistributed, 2.0, f64::NAN, None)];
        let v = violations(&team(), &far, 0.1, 3.0);
        assert_eq!(names(&v), vec![MpcSemi, LqrDistributed]);
        assert!(v[0].1.contains("final error 0.250 m > 0.1 m"), "{v:?}");
        let thesis_bound = Property::for_tracking(false).final_bound;
        assert_eq!(thesis_bound, 0.3);
        assert_eq!(names(&violations(&team(), &far, thesis_bound, 3.0)), vec![LqrDistributed]);
        // A step a unit could not decide is reported, not a violation, when the run kept its place.
        let held = Outcome { control_error: Some("no measurement of vehicle 1 at step 0".into()), ..ok[0].clone() };
        assert!(violations(&team(), &[held, ok[1].clone()], 0.1, 3.0).is_empty());
        // A failed run: named as such (not as a final error), and its ∞ does not become the best.
        let failed = [outcome(MpcSemi, f64::INFINITY, f64::INFINITY, Some("diverged at step 9")), ok[0].clone()];
        let v = violations(&team(), &failed, 0.1, 3.0);
        assert_eq!(names(&v), vec![MpcSemi]);
        assert!(v[0].1.contains("did not complete: diverged at step 9"), "{v:?}");
        // NaN J_x is a violation, not a pass (comparisons with NaN are false).
        let v = violations(&team(), &[ok[0].clone(), outcome(GameSemi, f64::NAN, 0.0, None)], 0.1, 3.0);
        assert_eq!(names(&v), vec![GameSemi]);
        // Far and slow: one line, the final error's.
        let v = violations(&team(), &[ok[0].clone(), outcome(GameSemi, 100.0, 5.0, None)], 0.1, 3.0);
        assert_eq!(v.len(), 1);
        assert!(v[0].1.contains("final error"), "{v:?}");
    }
}
