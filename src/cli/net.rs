//! `auvtb plant`, `auvtb agent`, `auvtb channel`, `auvtb central` and `auvtb router`: the roles of a distributed run over
//! Zenoh.

use super::ScenarioArgs;
use super::finish_run;
use anyhow::{Result, anyhow};
use auv_agents::controller::ControlUnit;
use auv_plant::VehicleId;
use auv_plant::wire::TeamId;
use auv_testbed::runner;
use auv_testbed::runtime::net::NetOptions;
use auv_testbed::runtime::record::RecordLevel;
use std::path::PathBuf;
use std::time::Duration;

/// The flags of every Zenoh role.
#[derive(clap::Args, Clone, Debug)]
pub struct NetArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Zenoh config (JSON5); default $ZENOH_CONFIG, else a client of tcp/127.0.0.1:7447.
    #[arg(long)]
    pub zenoh: Option<PathBuf>,
    /// Team id used in every Zenoh key.
    #[arg(long, default_value = "t1")]
    pub team: String,
    /// Barrier timeout per step [s].
    #[arg(long, default_value_t = 5.0)]
    pub barrier_timeout: f64,
    /// How long the plant waits for every unit to appear [s].
    #[arg(long, default_value_t = 30.0)]
    pub startup_timeout: f64,
    /// Real-time mode (plant only): tick on the wall clock every T_s; late commands are deadline misses.
    /// Give the agents a --barrier-timeout below T_s so that a silent neighbour cannot stall them.
    #[arg(long)]
    pub realtime: bool,
    /// Hardware in the loop (plant and units; implies --realtime at the plant): the plant integrates with
    /// the thrust the bridges report, the units take fault estimates from that feedback.
    #[arg(long)]
    pub hil: bool,
}

impl NetArgs {
    fn options(&self) -> Result<NetOptions> {
        net_options(&self.team, self.barrier_timeout, self.startup_timeout, self.realtime, self.hil)
    }
}

/// The runtime options, each flag checked.
pub fn net_options(team: &str, barrier: f64, startup: f64, realtime: bool, hil: bool) -> Result<NetOptions> {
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
        link_events: false,
        ros2: None,
        live: None,
    })
}

/// The ROS 2 flags of `auvtb plant` and `auvtb run` (docs/ros2.md).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct Ros2Args {
    /// Also publish the run as ROS 2 topics over rmw_zenoh (odometry, references, wrenches, diagnostics,
    /// /clock), visible to `ros2 topic list` on the same Zenoh router.
    #[arg(long)]
    pub ros2: bool,
    /// ROS domain id of the topics (0–232).
    #[arg(long, default_value_t = 0, requires = "ros2")]
    pub ros_domain: u32,
    /// Vehicle(s) whose command comes from outside, on /<team>/auv<N>/cmd_wrench (WrenchStamped, stamped
    /// with the step's simulation time); comma-separated or repeated.
    #[arg(long, value_delimiter = ',', requires = "ros2")]
    pub external_controller: Vec<VehicleId>,
    /// Steps an external command stays valid after its own; then the vehicle's own unit takes over.
    #[arg(long, default_value_t = 5, requires = "ros2")]
    pub external_validity: u64,
    /// `auvtb run --ros2`: where the in-process router also listens for ROS 2 nodes (rmw_zenoh's router
    /// default is tcp/localhost:7447).
    #[arg(long, default_value = "tcp/127.0.0.1:7447", requires = "ros2")]
    pub ros2_listen: String,
}

impl Ros2Args {
    /// The options, or `None` without `--ros2`.
    pub fn options(&self) -> Option<auv_testbed::runtime::net::ros2::Ros2Options> {
        self.ros2.then(|| auv_testbed::runtime::net::ros2::Ros2Options {
            domain: self.ros_domain,
            external: self.external_controller.clone(),
            validity_steps: self.external_validity,
            router_listen: Some(self.ros2_listen.clone()),
        })
    }
}

/// A multi-threaded tokio runtime.
pub fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread().enable_all().build().map_err(|e| anyhow!("tokio runtime: {e}"))
}

/// Which control unit a process runs.
#[derive(Debug, Clone, Copy)]
pub enum Role {
    /// The agent of one vehicle (distributed schemes).
    Agent(VehicleId),
    /// The central unit (centralized schemes).
    Central,
}

/// `auvtb agent` (with `modem`: `--modem URL`) and `auvtb central`.
pub fn cmd_unit(role: Role, net: NetArgs, modem: Option<String>) -> Result<bool> {
    let r = net.scenario.resolve()?;
    let opts = net.options()?;
    let want = match role {
        Role::Agent(vid) => {
            if r.scheme.is_centralized() {
                return Err(anyhow!("scheme {} is centralized: run `auvtb central`, not agents", r.scheme));
            }
            if !r.ids.contains(&vid) {
                return Err(anyhow!("--id {vid}: vehicle {vid} is not in the scenario's team"));
            }
            ControlUnit::Agent(vid)
        }
        Role::Central => {
            if !r.scheme.is_centralized() {
                return Err(anyhow!("scheme {} is distributed: run `auvtb agent --id N` per vehicle", r.scheme));
            }
            ControlUnit::Central
        }
    };
    let endpoint = match (&modem, want) {
        (Some(url), ControlUnit::Agent(_)) => {
            Some(auv_modem::evologics::parse_url(url).map_err(|e| anyhow!("--modem {url}: {e}"))?)
        }
        _ => None,
    };
    let cfg = auv_testbed::runtime::net::role_config(net.zenoh.as_deref())?;
    let rt = runtime()?;
    rt.block_on(async {
        let link = match (endpoint, want) {
            (Some(endpoint), ControlUnit::Agent(vid)) => {
                let label = format!("evologics://{}", endpoint.socket_addr());
                let config = auv_modem::evologics::DriverConfig::new(endpoint);
                let m = auv_modem::evologics::EvoLogicsModem::connect(config)
                    .await
                    .map_err(|e| anyhow!("--modem {label}: {e} (is the modem reachable and in command mode?)"))?;
                Some(auv_testbed::runtime::net::modem_link::ModemLink::new(Box::new(m), vid, label))
            }
            _ => None,
        };
        let session = auv_testbed::runtime::net::open(cfg).await?;
        let units = r.scheme.build(&r.design).map_err(|e| anyhow!("{e}"))?;
        let controller = units
            .into_iter()
            .find(|u| u.unit() == want)
            .ok_or_else(|| anyhow!("scheme {} has no unit for {want:?}", r.scheme))?;
        let driver = runner::UnitDriver::new(controller, &r);
        auv_testbed::runtime::net::unit::run_unit_with_modem(&session, &r, driver, &opts, link).await?;
        let _ = session.close().await;
        Ok(true)
    })
}

/// `auvtb channel`.
pub fn cmd_channel(net: NetArgs, link_events: bool) -> Result<bool> {
    let r = net.scenario.resolve()?;
    let mut opts = net.options()?;
    opts.link_events = link_events;
    if !r.has_channel() {
        return Err(anyhow!(
            "scheme {} is centralized: it has no acoustic channel between agents; run only `auvtb plant` and `auvtb central`",
            r.scheme
        ));
    }
    let cfg = auv_testbed::runtime::net::role_config(net.zenoh.as_deref())?;
    runtime()?.block_on(async {
        let session = auv_testbed::runtime::net::open(cfg).await?;
        auv_testbed::runtime::net::channel::run_channel(&session, &r, &opts).await?;
        let _ = session.close().await;
        Ok(true)
    })
}

/// Where `auvtb plant` expects the acoustic channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ChannelPlace {
    /// A task of the plant's process, on its session (the simulation machine is the water).
    Here,
    /// A separate `auvtb channel` process.
    External,
}

/// `auvtb plant`; `record` chooses what of the traffic its session records into `<out>/run.mcap`, `live`
/// where it is served to Foxglove.
pub fn cmd_plant(
    net: NetArgs,
    out: Option<PathBuf>,
    json: bool,
    (record, channel, live): (RecordLevel, ChannelPlace, Option<std::net::SocketAddr>),
    ros2: &Ros2Args,
) -> Result<bool> {
    let r = net.scenario.resolve()?;
    let mut opts = net.options()?;
    opts.ros2 = ros2.options();
    opts.live = live;
    let cfg = auv_testbed::runtime::net::role_config(net.zenoh.as_deref())?;
    let rt = runtime()?;
    let (result, recording) = rt.block_on(async {
        let session = auv_testbed::runtime::net::open(cfg).await?;
        let live = auv_testbed::runtime::record::live::start_in_memory(&session, &r, &opts.team, record).await?;
        let view = auv_testbed::runtime::live_view::server::start_if(&session, &r, &opts.team, opts.live).await?;
        let channel_task = (channel == ChannelPlace::Here && r.has_channel()).then(|| {
            let (s, r2) = (session.clone(), r.clone());
            let mut o2 = opts.clone();
            o2.link_events = record == RecordLevel::Full || opts.live.is_some();
            tokio::spawn(async move { auv_testbed::runtime::net::channel::run_channel(&s, &r2, &o2).await })
        });
        let served = auv_testbed::runtime::net::plant_server::serve(&session, &r, &opts).await;
        if let Some(t) = channel_task {
            if served.is_err() {
                t.abort();
            }
            match t.await {
                Err(e) if e.is_cancelled() => {}
                Ok(Ok(())) => {}
                Ok(Err(e)) => eprintln!("warning: channel: {e:#}"),
                Err(e) => eprintln!("warning: channel task: {e}"),
            }
        }
        let recording = match live {
            Some(l) => l.finish_in_memory().await,
            None => None,
        };
        if let Some(v) = view {
            v.finish().await;
        }
        let (mut out, stats) = served?;
        out.network = Some(stats);
        let _ = session.close().await;
        Ok::<_, anyhow::Error>((out, recording))
    })?;
    finish_run(&r, &result, out, json, recording)
}

/// `auvtb router`.
pub fn cmd_router(listen: String, zenoh_cfg: Option<PathBuf>) -> Result<bool> {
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
            auv_testbed::runtime::net::apply_defaults(&mut c)?;
            c
        }
    };
    runtime()?.block_on(async {
        let session = auv_testbed::runtime::net::open(cfg).await?;
        eprintln!("router up ({what}); Ctrl-C to stop");
        tokio::signal::ctrl_c().await.map_err(|e| anyhow!("{e}"))?;
        let _ = session.close().await;
        Ok(true)
    })
}
