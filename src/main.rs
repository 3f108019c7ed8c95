//! `auvtb`: the testbed's one-command launcher.

use anyhow::{Context, Result, anyhow};
use auv_agents::SchemeKind;
use auv_agents::controller::ControlUnit;
use auv_plant::PlantModel;
use auv_plant::VehicleId;
use auv_plant::wire::TeamId;
use auv_testbed::config::{DEFAULT_SCENARIO, Resolved, Scenario};
use auv_testbed::net::NetOptions;
use auv_testbed::{output, report, runner};
use clap::{Parser, Subcommand, ValueEnum};
use nalgebra::{DMatrix, Dyn};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Printed under `auvtb schemes`: the MPC schemes' one departure from the thesis.
const MPC_TERMINAL_NOTE: &str = "note: the mpc-* schemes default to [control.mpc] terminal = \"dare\", a terminal cost from the DARE \
of each scheme's prediction model, instead of the thesis's terminal equality constraint (Theorem 2.1); \
terminal = \"equality\" is the literal thesis variant (it does not converge on the nonlinear plant with \
N_c = 1; see agents/MPC_NOTES.md).";

#[derive(Parser)]
#[command(name = "auvtb", version, about = "AUV formation-control and fault-accommodation testbed")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Clone, Copy, ValueEnum)]
enum PlantArg {
    Nonlinear,
    Linear,
}

#[derive(clap::Args, Clone)]
struct NetArgs {
    /// Scenario file (default: the embedded thesis scenario).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Scheme, overriding the config's.
    #[arg(long)]
    scheme: Option<String>,
    /// Seed, overriding the config's.
    #[arg(long)]
    seed: Option<u64>,
    /// Zenoh config (JSON5); default $ZENOH_CONFIG, else a client of tcp/127.0.0.1:7447.
    #[arg(long)]
    zenoh: Option<PathBuf>,
    /// Acoustic link profile, overriding the config's (every role must use the same).
    #[arg(long)]
    links: Option<String>,
    /// Team id used in every Zenoh key.
    #[arg(long, default_value = "t1")]
    team: String,
    /// Barrier timeout per step [s].
    #[arg(long, default_value_t = 5.0)]
    barrier_timeout: f64,
    /// How long the plant waits for every unit to appear [s].
    #[arg(long, default_value_t = 30.0)]
    startup_timeout: f64,
    /// Real-time mode (plant only): tick on the wall clock every T_s; late commands are deadline misses.
    /// Give the agents a --barrier-timeout below T_s so that a silent neighbour cannot stall them.
    #[arg(long)]
    realtime: bool,
    /// Hardware in the loop (plant and units; implies --realtime at the plant): the plant integrates with
    /// the thrust the bridges report, the units take fault estimates from that feedback.
    #[arg(long)]
    hil: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in-process in lockstep, print the metric table and write results/<run>/.
    Run {
        /// Scenario file (default: the embedded thesis chapter-3 scenario, configs/thesis/ch3-nominal.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Scheme, overriding the config's (see `auvtb schemes`).
        #[arg(long)]
        scheme: Option<String>,
        /// Seed of every random stream, overriding the config's.
        #[arg(long)]
        seed: Option<u64>,
        /// Plant model, overriding the config's.
        #[arg(long, value_enum)]
        plant: Option<PlantArg>,
        /// Output directory (default: results/<scenario>-<scheme>-s<seed>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print metrics.json to stdout instead of the table.
        #[arg(long)]
        json: bool,
        /// Run plant and controllers in one loop without Zenoh (tests, benchmarks).
        #[arg(long)]
        in_process_direct: bool,
        /// Acoustic link profile, overriding the config's (ideal, evologics-s2c-im, whoi-umodem-fsk, wl-m64, or a file).
        #[arg(long)]
        links: Option<String>,
        /// Team id used in every Zenoh key.
        #[arg(long, default_value = "t1")]
        team: String,
        /// Hardware in the loop on CAN: every vehicle's bridge and simulated ECUs on this interface (`{id}`
        /// is replaced by the vehicle id, e.g. vcan{id}); runs in real time, the scenario's faults are
        /// injected into the ECUs and found by the feedback FDI.
        #[arg(long, conflicts_with = "in_process_direct")]
        hil: Option<String>,
        /// HIL: bridge config (thrusters, curves, safety timing; default: four vectored thrusters).
        #[arg(long, requires = "hil")]
        bridge_config: Option<PathBuf>,
        /// HIL: directory for one candump log per vehicle bus.
        #[arg(long, requires = "hil")]
        can_log: Option<PathBuf>,
    },
    /// Serve the plant (the team's clock) over Zenoh; waits for every unit, then runs the scenario.
    Plant {
        #[command(flatten)]
        net: NetArgs,
        /// Output directory (default: results/<scenario>-<scheme>-s<seed>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print metrics.json to stdout instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Run the controller of vehicle N over Zenoh (distributed schemes).
    Agent {
        /// Vehicle id.
        #[arg(long)]
        id: String,
        #[command(flatten)]
        net: NetArgs,
    },
    /// Run the central unit over Zenoh (centralized schemes).
    Central {
        #[command(flatten)]
        net: NetArgs,
    },
    /// Run a Zenoh router (for deployments without zenohd).
    Router {
        /// Endpoint to listen on.
        #[arg(long, default_value = "tcp/127.0.0.1:7447")]
        listen: String,
        /// Zenoh config file (JSON5) for the router instead.
        #[arg(long)]
        zenoh: Option<PathBuf>,
    },
    /// Print the prediction model: A_c, B_c, A, B and the eigenvalues of A at the config's operating point.
    Model {
        /// Scenario file (default: the embedded thesis scenario).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print JSON (matrices as arrays of rows).
        #[arg(long)]
        json: bool,
    },
    /// Print the gain matrices K and cost matrices P of lqr or a game scheme (as designed at start-up, or
    /// accommodated to effectiveness estimates Γ̂).
    Gains {
        /// Scenario file (default: the embedded thesis scenario).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Scheme (default: the config's).
        #[arg(long)]
        scheme: Option<String>,
        /// Design with an estimate: VEHICLE=G (all three axes) or VEHICLE=GU,GV,GR, each in (0, 1]; repeatable.
        #[arg(long)]
        gamma: Vec<String>,
        /// Design with the estimates the config's FDI delivers (its faults, with the FDI error).
        #[arg(long, conflicts_with = "gamma")]
        estimated: bool,
        /// Print JSON (matrices as arrays of rows).
        #[arg(long)]
        json: bool,
    },
    /// List the available schemes.
    Schemes,
    /// Run the schemes on seeded random teams and check that each keeps the formation (see
    /// agents/FORMATION_NOTES.md): it completes, ends within --final-bound m of its place, and has a J_x
    /// within --ratio× of the best scheme on the team. Exits 1 if any run violates it.
    Teams(TeamsArgs),
    /// Bridge one vehicle's Zenoh commands to its thruster ECUs on a CAN interface (zeros unless --engaged).
    Bridge {
        /// Vehicle id whose commands are bridged.
        #[arg(long)]
        vehicle: u16,
        /// SocketCAN interface.
        #[arg(long, default_value = "can0")]
        iface: String,
        /// DBC file of the wire format (default: the built-in configs/can/vesc.dbc).
        #[arg(long)]
        dbc: Option<PathBuf>,
        /// Bridge config (thruster layout, curves, safety timing; default: four vectored thrusters, nodes 1-4).
        #[arg(long)]
        config: Option<PathBuf>,
        /// candump-format log of every frame.
        #[arg(long)]
        log: Option<PathBuf>,
        /// The vehicle is engaged: commands drive the thrusters (otherwise zeros are sent).
        #[arg(long)]
        engaged: bool,
        /// Team id used in every Zenoh key.
        #[arg(long, default_value = "t1")]
        team: String,
        /// Zenoh config (JSON5); default $ZENOH_CONFIG, else a client of tcp/127.0.0.1:7447.
        #[arg(long)]
        zenoh: Option<PathBuf>,
    },
    /// Simulated VESC thruster ECUs on a CAN interface (first-order lag, 500 ms watchdog, faults).
    EcuSim {
        /// SocketCAN interface.
        #[arg(long, default_value = "can0")]
        iface: String,
        /// Node ids to simulate (each needs a [[curve]] in the bridge config).
        #[arg(long, value_delimiter = ',', default_value = "1,2,3,4")]
        nodes: Vec<u8>,
        /// Inject a fault: NODE=loe:FRACTION, NODE=stuck:THRUST or NODE=dead (repeatable).
        #[arg(long)]
        fault: Vec<String>,
        /// Bridge config with the nodes' curves (default: as `auvtb bridge`).
        #[arg(long)]
        config: Option<PathBuf>,
        /// DBC file (default: the built-in VESC profile).
        #[arg(long)]
        dbc: Option<PathBuf>,
        /// candump-format log of every frame.
        #[arg(long)]
        log: Option<PathBuf>,
    },
    /// Reproduce a document's results: `auvtb report thesis` re-runs every thesis table and evaluates its claims.
    Report {
        #[command(subcommand)]
        what: ReportCommand,
    },
}

#[derive(Subcommand)]
enum ReportCommand {
    /// Run the scenarios behind Tables 3.6–3.8 and 4.1–4.13, print ours beside the thesis's, evaluate C1–C15.
    Thesis {
        /// Plant model(s) to run on.
        #[arg(long, value_enum, default_value = "both")]
        plant: ReportPlant,
        /// Output directory for report.md and report.json.
        #[arg(long, default_value = "results/thesis")]
        out: PathBuf,
        /// Print report.json to stdout instead of the compact text.
        #[arg(long)]
        json: bool,
        /// Skip C12's FDI-error sweep (C12 is then "not evaluated").
        #[arg(long)]
        quick: bool,
        /// Worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Formulation(s): the thesis's, with offset-free tracking, or both.
        #[arg(long, value_enum, default_value = "both")]
        formulation: ReportFormulation,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum ReportFormulation {
    Thesis,
    OffsetFree,
    Both,
}

#[derive(Clone, Copy, ValueEnum)]
enum ReportPlant {
    Nonlinear,
    Linear,
    Both,
}

fn load(config: &Option<PathBuf>) -> Result<Scenario> {
    match config {
        Some(p) => Scenario::load(p).map_err(|e| anyhow!("config {}: {e}", p.display())),
        None => Scenario::parse(DEFAULT_SCENARIO).map_err(|e| anyhow!("embedded default config: {e}")),
    }
}

fn resolve(sc: Scenario, config: &Option<PathBuf>, scheme: Option<String>, seed: Option<u64>) -> Result<Resolved> {
    resolve_with_links(sc, config, scheme, seed, None)
}

fn resolve_with_links(
    mut sc: Scenario,
    config: &Option<PathBuf>,
    scheme: Option<String>,
    seed: Option<u64>,
    links: Option<String>,
) -> Result<Resolved> {
    if let Some(l) = links {
        sc.links.profile = l;
    }
    let name = config.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "embedded default".into());
    if let Some(s) = seed {
        sc.scenario.seed = s;
    }
    let kind = match scheme {
        Some(s) => Some(s.parse::<SchemeKind>().map_err(|e| anyhow!("--scheme: {e}"))?),
        None => None,
    };
    sc.resolve(kind).map_err(|e| anyhow!("config {name}: {e}"))
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn print_matrix(name: &str, m: &DMatrix<f64>) {
    println!("{name} =");
    for r in m.row_iter() {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:>14.6e}")).collect();
        println!("  [{}]", cells.join(" "));
    }
}

/// Parses `--gamma VEHICLE=G` or `VEHICLE=GU,GV,GR`.
fn parse_gamma(s: &str) -> Result<(u16, [f64; 3])> {
    let bad = || anyhow!("--gamma {s:?}: expected VEHICLE=G or VEHICLE=GU,GV,GR with each G in (0, 1], e.g. 2=0.6");
    let (id, g) = s.split_once('=').ok_or_else(bad)?;
    let id: u16 = id.trim().parse().map_err(|_| bad())?;
    let v: Vec<f64> = g.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    let g = match v[..] {
        [a] => [a; 3],
        [a, b, c] => [a, b, c],
        _ => return Err(bad()),
    };
    if g.iter().any(|x| !(x.is_finite() && *x > 0.0 && *x <= 1.0)) {
        return Err(bad());
    }
    Ok((id, g))
}

fn cmd_gains(
    config: Option<PathBuf>,
    scheme: Option<String>,
    gamma: &[String],
    estimated: bool,
    json: bool,
) -> Result<()> {
    let r = resolve(load(&config)?, &config, scheme, None)?;
    let ids: Vec<u16> = r.ids.iter().map(|v| v.get()).collect();
    let mut g = vec![[1.0; 3]; ids.len()];
    for spec in gamma {
        let (id, v) = parse_gamma(spec)?;
        let i = ids
            .iter()
            .position(|x| *x == id)
            .ok_or_else(|| anyhow!("--gamma {spec:?}: vehicle {id} is not in the team {ids:?}"))?;
        g[i] = v;
    }
    if estimated {
        let fdi = auv_agents::fdi::FdiEmulator::new(&r.faults, r.scenario.fdi.delay, r.scenario.fdi.error);
        for rep in fdi.reports() {
            if let Some(slot) = g.get_mut(rep.vehicle) {
                *slot = rep.gamma_hat;
            }
        }
    }
    let report =
        auv_agents::gains::gains(r.scheme, &r.design, &g).map_err(|e| anyhow!("--scheme {}: {e}", r.scheme.name()))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("scheme {} · Γ̂ {:?}", r.scheme.name(), report.gamma_hat);
    if let Some(rho) = report.team_spectral_radius {
        println!("team closed-loop spectral radius {rho:.6}");
    }
    if let Some(x) = &report.exchange {
        println!("gain exchange: {} rounds, {} messages, {} bytes", x.rounds, x.messages, x.bytes);
    }
    let to_m = |rows: &Vec<Vec<f64>>| DMatrix::from_fn(rows.len(), rows.first().map_or(0, Vec::len), |i, j| rows[i][j]);
    for u in &report.units {
        println!(
            "\nunit {} · z = {} · members {:?} · t_Iter {}{}",
            u.unit,
            u.state,
            u.members,
            u.iterations,
            u.spectral_radius.map(|r| format!(" · ρ {r:.6}")).unwrap_or_default()
        );
        if let Some(a) = &u.alpha {
            println!("α = {a:.4?}");
        }
        for p in &u.players {
            print_matrix(&format!("K_{}{}", p.vehicle, if p.applied { "" } else { " (not applied)" }), &to_m(&p.k));
            if let Some(pm) = &p.p {
                print_matrix(&format!("P_{}", p.vehicle), &to_m(pm));
            }
        }
        if let Some(pt) = &u.p_team {
            print_matrix("P̄(α)", &to_m(pt));
        }
    }
    Ok(())
}

fn cmd_model(config: Option<PathBuf>, json: bool) -> Result<()> {
    let r = resolve(load(&config)?, &config, None, None)?;
    let d = &r.design.model;
    let dm = |m: &dyn Fn() -> DMatrix<f64>| m();
    let ac = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(6), d.ac.iter().copied()));
    let bc = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(3), d.bc.iter().copied()));
    let a = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(6), d.a.iter().copied()));
    let b = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(3), d.b.iter().copied()));
    let ev = d.eigenvalues();
    let op = r.scenario.model.operating_point;
    if json {
        let doc = serde_json::json!({
            "ts": d.ts,
            "operating_point": { "psi": op.psi, "velocity": op.velocity },
            "Ac": rows(&ac), "Bc": rows(&bc), "A": rows(&a), "B": rows(&b),
            "affine": d.affine.iter().copied().collect::<Vec<f64>>(),
            "eigenvalues": ev.iter().map(|(re, im)| serde_json::json!({"re": re, "im": im})).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!("operating point: psi = {}, velocity = {:?}; Ts = {} s", op.psi, op.velocity, d.ts);
        print_matrix("Ac", &ac);
        print_matrix("Bc", &bc);
        print_matrix("A", &a);
        print_matrix("B", &b);
        println!("eigenvalues of A (|λ|):");
        for (re, im) in ev {
            println!("  {re:+.9} {im:+.9}i   ({:.9})", re.hypot(im));
        }
    }
    Ok(())
}

struct RunArgs {
    config: Option<PathBuf>,
    scheme: Option<String>,
    seed: Option<u64>,
    plant: Option<PlantArg>,
    out: Option<PathBuf>,
    json: bool,
    direct: bool,
    team: String,
    links: Option<String>,
    hil: Option<String>,
    bridge_config: Option<PathBuf>,
    can_log: Option<PathBuf>,
}

fn net_options(team: &str, barrier: f64, startup: f64, realtime: bool, hil: bool) -> Result<NetOptions> {
    let team = TeamId::new(team).map_err(|e| anyhow!("--team: {e}"))?;
    let secs = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 && v < 1e6 {
            Ok(Duration::from_secs_f64(v))
        } else {
            Err(anyhow!("--{name} {v}: give a positive number of seconds"))
        }
    };
    Ok(NetOptions {
        team,
        barrier_timeout: secs("barrier-timeout", barrier)?,
        startup_timeout: secs("startup-timeout", startup)?,
        realtime,
        hil,
        feedback_fdi: auv_agents::fdi::FeedbackFdiConfig::default(),
    })
}

fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread().enable_all().build().map_err(|e| anyhow!("tokio runtime: {e}"))
}

fn finish_run(r: &Resolved, result: &runner::RunOutput, out: Option<PathBuf>, json: bool) -> Result<bool> {
    let dir = out.unwrap_or_else(|| default_dir(r));
    let written = output::write_all(&dir, r, result).with_context(|| format!("writing {}", dir.display()))?;
    if json {
        println!("{}", output::metrics_json(r, result));
    } else {
        print!("{}", output::metric_table(r, result));
        println!("results: {} ({} files)", dir.display(), written.len());
    }
    if let Some(e) = &result.failure {
        eprintln!("error: {e} (partial results in {})", dir.display());
        return Ok(false);
    }
    Ok(true)
}

fn default_dir(r: &Resolved) -> PathBuf {
    let model = match r.plant.model {
        PlantModel::Nonlinear => "",
        PlantModel::Linear => "-linear",
    };
    PathBuf::from("results").join(format!("{}-{}{}-s{}", r.scenario.scenario.name, r.scheme, model, r.plant.seed))
}

fn cmd_net_role(role: &str, id: Option<String>, net: NetArgs) -> Result<bool> {
    let r = resolve_with_links(load(&net.config)?, &net.config, net.scheme.clone(), net.seed, net.links.clone())?;
    let opts = net_options(&net.team, net.barrier_timeout, net.startup_timeout, net.realtime, net.hil)?;
    let cfg = auv_testbed::net::role_config(net.zenoh.as_deref())?;
    let rt = runtime()?;
    rt.block_on(async {
        let session = auv_testbed::net::open(cfg).await?;
        let units = r.scheme.build(&r.design).map_err(|e| anyhow!("{e}"))?;
        let want = match (role, &id) {
            ("agent", Some(s)) => {
                let vid: VehicleId = s.parse().map_err(|e| anyhow!("--id: {e}"))?;
                if r.scheme.is_centralized() {
                    return Err(anyhow!("scheme {} is centralized: run `auvtb central`, not agents", r.scheme));
                }
                if !r.ids.contains(&vid) {
                    return Err(anyhow!("--id {vid}: vehicle {vid} is not in the scenario's team"));
                }
                ControlUnit::Agent(vid)
            }
            ("central", _) => {
                if !r.scheme.is_centralized() {
                    return Err(anyhow!("scheme {} is distributed: run `auvtb agent --id N` per vehicle", r.scheme));
                }
                ControlUnit::Central
            }
            _ => return Err(anyhow!("unknown role {role}")),
        };
        let controller = units
            .into_iter()
            .find(|u| u.unit() == want)
            .ok_or_else(|| anyhow!("scheme {} has no unit for {want:?}", r.scheme))?;
        let driver = runner::UnitDriver::new(controller, &r);
        auv_testbed::net::unit::run_unit(&session, &r, driver, &opts).await?;
        let _ = session.close().await;
        Ok(true)
    })
}

fn cmd_plant(net: NetArgs, out: Option<PathBuf>, json: bool) -> Result<bool> {
    let r = resolve_with_links(load(&net.config)?, &net.config, net.scheme.clone(), net.seed, net.links.clone())?;
    let opts = net_options(&net.team, net.barrier_timeout, net.startup_timeout, net.realtime, net.hil)?;
    let cfg = auv_testbed::net::role_config(net.zenoh.as_deref())?;
    let rt = runtime()?;
    let result = rt.block_on(async {
        let session = auv_testbed::net::open(cfg).await?;
        let (mut out, stats) = auv_testbed::net::plant_server::serve(&session, &r, &opts).await?;
        out.network = Some(stats);
        let _ = session.close().await;
        Ok::<_, anyhow::Error>(out)
    })?;
    finish_run(&r, &result, out, json)
}

fn cmd_router(listen: String, zenoh_cfg: Option<PathBuf>) -> Result<bool> {
    let what = match &zenoh_cfg {
        Some(p) => format!("config {}", p.display()),
        None => listen.clone(),
    };
    let cfg = match zenoh_cfg {
        Some(p) => zenoh::Config::from_file(&p).map_err(|e| anyhow!("zenoh config {}: {e}", p.display()))?,
        None => {
            let mut c = zenoh::Config::default();
            c.insert_json5("mode", "\"router\"").map_err(|e| anyhow!("{e}"))?;
            c.insert_json5("listen/endpoints", &format!("[\"{listen}\"]"))
                .map_err(|e| anyhow!("--listen {listen}: {e}"))?;
            auv_testbed::net::apply_defaults(&mut c)?;
            c
        }
    };
    runtime()?.block_on(async {
        let session = auv_testbed::net::open(cfg).await?;
        eprintln!("router up ({what}); Ctrl-C to stop");
        tokio::signal::ctrl_c().await.map_err(|e| anyhow!("{e}"))?;
        let _ = session.close().await;
        Ok(true)
    })
}

fn cmd_run(a: RunArgs) -> Result<bool> {
    let RunArgs { config, scheme, seed, plant, out, json, direct, team, links, hil, bridge_config, can_log } = a;
    let mut sc = load(&config)?;
    if let Some(p) = plant {
        sc.plant.model = match p {
            PlantArg::Nonlinear => PlantModel::Nonlinear,
            PlantArg::Linear => PlantModel::Linear,
        };
    }
    let r = resolve_with_links(sc, &config, scheme, seed, links)?;
    let result = if direct {
        runner::run(&r).map_err(|e| anyhow!("{e}"))?
    } else {
        let setup = match &hil {
            Some(iface) => {
                if let Some(d) = &can_log {
                    std::fs::create_dir_all(d).with_context(|| format!("--can-log {}", d.display()))?;
                }
                Some(auv_testbed::hil::HilSetup::new(
                    iface,
                    bridge_config.as_deref(),
                    None,
                    can_log.clone(),
                    r.plant.ts,
                )?)
            }
            None => None,
        };
        // HIL runs on the wall clock; a unit must not wait longer than a tick for a silent neighbour.
        let barrier = if setup.is_some() { r.plant.ts.min(10.0) } else { 10.0 };
        let opts = net_options(&team, barrier, 30.0, false, setup.is_some())?;
        runtime()?.block_on(async {
            let (mut out, stats, hw) = auv_testbed::net::embedded::run_with(&r, &opts, setup.as_ref()).await?;
            out.network = Some(stats);
            out.hil = setup.is_some().then_some(hw);
            Ok::<_, anyhow::Error>(out)
        })?
    };
    finish_run(&r, &result, out, json)
}

fn cmd_report(
    plant: ReportPlant,
    formulation: ReportFormulation,
    out: PathBuf,
    json: bool,
    quick: bool,
    threads: usize,
) -> Result<bool> {
    if !(1..=64).contains(&threads) {
        return Err(anyhow!("--threads {threads}: give 1 to 64"));
    }
    let plants = match plant {
        ReportPlant::Nonlinear => vec![PlantModel::Nonlinear],
        ReportPlant::Linear => vec![PlantModel::Linear],
        ReportPlant::Both => vec![PlantModel::Nonlinear, PlantModel::Linear],
    };
    let formulations = match formulation {
        ReportFormulation::Thesis => vec![report::Formulation::Thesis],
        ReportFormulation::OffsetFree => vec![report::Formulation::OffsetFree],
        ReportFormulation::Both => vec![report::Formulation::Thesis, report::Formulation::OffsetFree],
    };
    let opts = report::ReportOptions { plants, formulations, quick, threads };
    let doc = report::build(&opts).map_err(|e| anyhow!("{e}"))?;
    let written = report::write(&out, &doc).with_context(|| format!("writing {}", out.display()))?;
    if json {
        println!("{}", report::to_json(&doc).map_err(|e| anyhow!("{e}"))?);
    } else {
        print!("{}", report::compact(&doc));
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        println!("report: {}", names.join(", "));
    }
    Ok(true)
}

/// An on/off switch on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Switch {
    On,
    Off,
}

/// `auvtb teams` arguments.
#[derive(Debug, clap::Args)]
struct TeamsArgs {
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
    /// Offset-free tracking ([control.offset_free]); off is the thesis's formulation.
    #[arg(long, value_enum, default_value = "on")]
    offset_free: Switch,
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

fn cmd_teams(a: TeamsArgs) -> anyhow::Result<bool> {
    use auv_testbed::teams::{Property, TeamOptions, judged_schemes, suite};
    if !(2..=20).contains(&a.min_vehicles) || !(a.min_vehicles..=20).contains(&a.max_vehicles) {
        anyhow::bail!("--min-vehicles and --max-vehicles must satisfy 2 ≤ min ≤ max ≤ 20");
    }
    if !(0.0..=1.0).contains(&a.fault_probability) {
        anyhow::bail!("--fault-probability must lie in [0, 1]");
    }
    let schemes = a.schemes.unwrap_or_else(judged_schemes);
    let opts = TeamOptions {
        min_vehicles: a.min_vehicles,
        max_vehicles: a.max_vehicles,
        fault_probability: a.fault_probability,
        offset_free: a.offset_free == Switch::On,
        ..TeamOptions::default()
    };
    let mut property = Property::for_tracking(a.offset_free == Switch::On);
    property.ratio = a.ratio;
    if let Some(b) = a.final_bound {
        property.final_bound = b;
    }
    let jobs = a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let done = std::sync::atomic::AtomicU64::new(0);
    let results = suite(a.first_seed..a.first_seed + a.count, &opts, &schemes, property, jobs, &|r| {
        let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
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
    });
    println!(
        "{} teams, seeds {}..{}, offset-free {}, final bound {} m, J_x ratio {}",
        a.count,
        a.first_seed,
        a.first_seed + a.count,
        if a.offset_free == Switch::On { "on" } else { "off" },
        property.final_bound,
        property.ratio
    );
    println!("{:<20} {:>6} {:>6} {:>8}", "scheme", "runs", "lost", "rate");
    for s in &schemes {
        let lost = results.iter().filter(|r| r.violations.iter().any(|(k, _)| k == s)).count();
        println!(
            "{:<20} {:>6} {:>6} {:>7.1}%",
            s.name(),
            results.len(),
            lost,
            100.0 * lost as f64 / results.len().max(1) as f64
        );
    }
    let all: Vec<&String> = results.iter().flat_map(|r| r.violations.iter().map(|(_, v)| v)).collect();
    for v in &all {
        println!("  {v}");
    }
    if let Some(dir) = &a.dump {
        std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
        for r in results.iter().filter(|r| !r.violations.is_empty()) {
            let path = dir.join(format!("team-{}.toml", r.team.seed));
            auv_testbed::atomic::write_atomic(&path, r.team.toml.as_bytes())
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        }
    }
    if let Some(path) = &a.csv {
        let mut text = String::from("seed,vehicles,family,pinned,faulty,scheme,j_x,final_error,failure\n");
        for r in &results {
            for o in &r.outcomes {
                text.push_str(&format!(
                    "{},{},{:?},{},{},{},{},{},{}\n",
                    r.team.seed,
                    r.team.vehicles,
                    r.team.family,
                    r.team.pinned,
                    r.team.faulty,
                    o.scheme,
                    o.j_x,
                    o.final_error,
                    o.failure.as_deref().unwrap_or("").replace(',', ";")
                ));
            }
        }
        auv_testbed::atomic::write_atomic(path, text.as_bytes())
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    }
    Ok(all.is_empty())
}

fn main() -> ExitCode {
    // Like every Unix filter: end quietly when the reader of stdout goes away (`auvtb gains | head`)
    // instead of panicking on the broken pipe.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            let text = e.to_string();
            let first = text.lines().next().unwrap_or("invalid arguments").trim_start_matches("error: ");
            eprintln!("error: {first} (see `auvtb --help`)");
            return ExitCode::from(2);
        }
    };
    let outcome = match cli.command.unwrap_or(Command::Run {
        config: None,
        scheme: None,
        seed: None,
        plant: None,
        out: None,
        json: false,
        in_process_direct: false,
        team: "t1".into(),
        links: None,
        hil: None,
        bridge_config: None,
        can_log: None,
    }) {
        Command::Run {
            config,
            scheme,
            seed,
            plant,
            out,
            json,
            in_process_direct,
            team,
            links,
            hil,
            bridge_config,
            can_log,
        } => cmd_run(RunArgs {
            config,
            scheme,
            seed,
            plant,
            out,
            json,
            direct: in_process_direct,
            team,
            links,
            hil,
            bridge_config,
            can_log,
        }),
        Command::Plant { net, out, json } => cmd_plant(net, out, json),
        Command::Agent { id, net } => cmd_net_role("agent", Some(id), net),
        Command::Central { net } => cmd_net_role("central", None, net),
        Command::Router { listen, zenoh } => cmd_router(listen, zenoh),
        Command::Model { config, json } => cmd_model(config, json).map(|()| true),
        Command::Gains { config, scheme, gamma, estimated, json } => {
            cmd_gains(config, scheme, &gamma, estimated, json).map(|()| true)
        }
        Command::Bridge { vehicle, iface, dbc, config, log, engaged, team, zenoh } => runtime().and_then(|rt| {
            auv_testbed::hil::cmd_bridge(
                auv_testbed::hil::BridgeArgs { vehicle, iface, dbc, config, log, engaged, team, zenoh },
                &rt,
            )
        }),
        Command::EcuSim { iface, nodes, fault, config, dbc, log } => runtime().and_then(|rt| {
            auv_testbed::hil::cmd_ecu_sim(
                &iface,
                &nodes,
                &fault,
                config.as_deref(),
                dbc.as_deref(),
                log.as_deref(),
                &rt,
            )
        }),
        Command::Report { what: ReportCommand::Thesis { plant, out, json, quick, threads, formulation } } => {
            cmd_report(plant, formulation, out, json, quick, threads)
        }
        Command::Teams(args) => cmd_teams(args),
        Command::Schemes => {
            for k in SchemeKind::ALL {
                println!("{:<20} {}", k.name(), k.description());
            }
            println!();
            println!("{MPC_TERMINAL_NOTE}");
            Ok(true)
        }
    };
    match outcome {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            let msg = format!("{e:#}").replace('\n', " ");
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
    }
}
