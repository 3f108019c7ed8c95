//! ROS 2 over rmw_zenoh: the plant's run as ROS 2 topics, and a vehicle's controller from outside.
//!
//! With `--ros2` the plant server publishes, besides its own CBOR traffic, every step of the run as ROS 2
//! messages in rmw_zenoh's layout ([`graph`]: data keys, liveliness tokens of one node `auvtb_plant` in
//! the team's namespace, the 33-byte attachment), so `ros2 topic list` / `echo`, rosbag2, RViz and
//! Foxglove's ROS 2 connection see the team while it runs. Payloads are CDR ([`cdr`], [`msgs`]); frames
//! are REP 103/105's ([`frames`]). The topic table, QoS and versions are `docs/ros2.md`.
//!
//! A vehicle named with `--external-controller N` takes its command from
//! `/<team>/auvN/cmd_wrench` (`geometry_msgs/WrenchStamped`, its stamp the step's simulation time): the
//! plant waits for it at each step as for any unit, in lockstep and in real time. Its own unit keeps
//! running (it still shares with its neighbours); its command is the vehicle's fallback: it applies when
//! no external command is valid, that is, none was received for this step and the last is older than the
//! validity. Bad input from outside is counted and dropped ([`Ros2Stats`]).
//!
//! This module is the adapter (sessions, publishers, tokens); the pure parts are its submodules.

pub mod cdr;
pub mod diagnostics;
pub mod frames;
pub mod graph;
pub mod msgs;

use anyhow::{Result, anyhow};
use auv_plant::wire::TeamId;
use auv_plant::{Input, State, VehicleId};
pub use diagnostics::CommandSource;
use diagnostics::diagnostics;
use graph::{EntityKind, NodeName};
use msgs::{Header, RosType, Time};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// What `--ros2` and its companions ask for.
#[derive(Debug, Clone, PartialEq)]
pub struct Ros2Options {
    /// ROS domain id (`--ros-domain`, default 0).
    pub domain: u32,
    /// Vehicles whose command comes from outside (`--external-controller`).
    pub external: Vec<VehicleId>,
    /// How long an external command stays valid [steps] once its step has passed (`--external-validity`).
    pub validity_steps: u64,
    /// An embedded run's router also listens here for ROS 2 nodes (`--ros2-listen`); a plant of a
    /// deployment uses its own Zenoh config instead.
    pub router_listen: Option<String>,
}

impl Default for Ros2Options {
    fn default() -> Self {
        Self { domain: 0, external: Vec::new(), validity_steps: 5, router_listen: None }
    }
}

/// The largest ROS domain id (ROS 2 allows 0–232).
pub const MAX_DOMAIN: u32 = 232;

pub use crate::stats::Ros2Stats;

/// A command from outside, checked: for vehicle index `i`, step `k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExternalCommand {
    /// Index of the vehicle in the team.
    pub index: usize,
    /// The step its stamp names.
    pub k: u64,
    /// τ in the model's frame.
    pub tau: Input,
}

/// Why a sample from outside was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// Not a `WrenchStamped` CDR payload.
    Malformed,
    /// Wrong type name or hash.
    Type,
    /// Not an external vehicle of this team.
    Vehicle,
    /// A non-finite value.
    Value,
}

/// Checks a sample on a `cmd_wrench` key: the key's topic, type and hash, the payload, the values, and
/// the stamp's step (k = round(t / T_s); a stamp between steps is a malformed command).
pub fn check_command(
    key: &str,
    payload: &[u8],
    (domain, team): (u32, &TeamId),
    external: &BTreeMap<String, usize>,
    ts: f64,
) -> Result<ExternalCommand, Refusal> {
    let Some((d, topic, ty, hash)) = graph::parse_data_key(key) else { return Err(Refusal::Vehicle) };
    let Some(&index) = external.get(&topic).filter(|_| d == domain) else { return Err(Refusal::Vehicle) };
    if ty != msgs::WRENCH_STAMPED.dds_name() || hash != msgs::WRENCH_STAMPED.hash {
        return Err(Refusal::Type);
    }
    let w = msgs::WrenchStamped::decode(payload).map_err(|_| Refusal::Malformed)?;
    if w.force.iter().chain(&w.torque).any(|v| !v.is_finite()) {
        return Err(Refusal::Value);
    }
    let steps = w.header.stamp.secs() / ts;
    if (steps - steps.round()).abs() > 1e-3 || steps < 0.0 {
        return Err(Refusal::Malformed);
    }
    let _ = team;
    let tau = frames::ros_command(w.force, w.torque);
    Ok(ExternalCommand { index, k: steps.round() as u64, tau: Input::new(tau[0], tau[1], tau[2]) })
}

/// A topic of a vehicle: `/<team>/auv<id>/<leaf>`.
pub fn vehicle_topic(team: &TeamId, id: VehicleId, leaf: &str) -> String {
    format!("/{}/auv{}/{leaf}", team.as_str(), id.get())
}

/// The clock's topic (global, as `use_sim_time` nodes expect it).
pub const CLOCK_TOPIC: &str = "/clock";

struct Endpoint {
    publisher: zenoh::pubsub::Publisher<'static>,
    gid: [u8; graph::GID_LEN],
    seq: i64,
    _token: zenoh::liveliness::LivelinessToken,
}

/// Per-vehicle news from the units that the diagnostics report: the last fault estimate taken.
type FdiBoard = Arc<Mutex<BTreeMap<u16, auv_agents::stats::FdiEvent>>>;

/// The plant's ROS 2 node on its session.
pub struct Ros2Bridge {
    team: TeamId,
    domain: u32,
    ids: Vec<VehicleId>,
    frames: Vec<String>,
    endpoints: BTreeMap<(String, &'static str), Endpoint>,
    _node_token: zenoh::liveliness::LivelinessToken,
    _command_tokens: Vec<zenoh::liveliness::LivelinessToken>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    commands: tokio::sync::mpsc::UnboundedReceiver<Result<ExternalCommand, Refusal>>,
    fdi: FdiBoard,
    external: Vec<usize>,
    validity: u64,
    /// The last external command per vehicle index: (its step, τ).
    last: BTreeMap<usize, (u64, Input)>,
    /// External vehicles whose controller missed its last step: the barrier does not wait for them
    /// until they answer again (a silent controller costs one barrier, not one per step).
    missed: std::collections::BTreeSet<usize>,
    /// Counters.
    pub stats: Ros2Stats,
    node: NodeName,
    next_entity: u32,
    session: zenoh::Session,
}

/// The plant's node name.
pub const NODE_NAME: &str = "auvtb_plant";

fn zerr(e: zenoh::Error) -> anyhow::Error {
    anyhow!("zenoh (ros2): {e}")
}

impl Ros2Bridge {
    /// Declares the node, its publishers (every vehicle's topics and the clock) and, for each external
    /// vehicle, its `cmd_wrench` subscription; `ids` is the team, `ts` its sampling time.
    pub async fn start(
        session: &zenoh::Session,
        team: &TeamId,
        ids: &[VehicleId],
        ts: f64,
        opts: &Ros2Options,
    ) -> Result<Self> {
        if opts.domain > MAX_DOMAIN {
            return Err(anyhow!("--ros-domain {}: ROS 2 domain ids are 0..={MAX_DOMAIN}", opts.domain));
        }
        let index: BTreeMap<VehicleId, usize> = ids.iter().enumerate().map(|(i, v)| (*v, i)).collect();
        let mut external = Vec::new();
        for v in &opts.external {
            let Some(i) = index.get(v) else {
                return Err(anyhow!("--external-controller {v}: no such vehicle in the team (ids {ids:?})"));
            };
            external.push(*i);
        }
        let node = NodeName {
            domain: opts.domain,
            zid: session.zid().to_string(),
            node_id: 0,
            namespace: format!("/{}", team.as_str()),
            name: NODE_NAME.to_string(),
        };
        let node_token = session.liveliness().declare_token(node.node_token()).await.map_err(zerr)?;
        let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
        let by_topic: BTreeMap<String, usize> =
            external.iter().map(|i| (vehicle_topic(team, ids[*i], "cmd_wrench"), *i)).collect();
        let mut subscribers = Vec::new();
        let mut command_tokens = Vec::new();
        let mut bridge = Self {
            team: team.clone(),
            domain: opts.domain,
            ids: ids.to_vec(),
            frames: ids.iter().map(|v| format!("auv{}/base_link", v.get())).collect(),
            endpoints: BTreeMap::new(),
            _node_token: node_token,
            _command_tokens: Vec::new(),
            _subscribers: Vec::new(),
            commands: rx,
            fdi: Arc::default(),
            external,
            validity: opts.validity_steps,
            last: BTreeMap::new(),
            missed: Default::default(),
            stats: Ros2Stats::default(),
            node,
            next_entity: 1,
            session: session.clone(),
        };
        if !by_topic.is_empty() {
            // Every cmd_wrench key of the team, whatever its type: a wrong type or hash is counted, not
            // silently unmatched.
            let expr = format!("{}/{}/*/cmd_wrench/**", opts.domain, team.as_str());
            let (domain, team2) = (opts.domain, team.clone());
            let tx = tx.clone();
            let sub = session
                .declare_subscriber(expr)
                .callback(move |s| {
                    let checked =
                        check_command(s.key_expr().as_str(), &s.payload().to_bytes(), (domain, &team2), &by_topic, ts);
                    let _ = tx.send(checked);
                })
                .await
                .map_err(zerr)?;
            subscribers.push(sub);
            for i in bridge.external.clone() {
                let topic = vehicle_topic(team, ids[i], "cmd_wrench");
                let id = bridge.entity_id();
                let tok = bridge.node.endpoint_token(id, EntityKind::Subscription, &topic, &msgs::WRENCH_STAMPED);
                command_tokens.push(session.liveliness().declare_token(tok).await.map_err(zerr)?);
            }
        }
        let board = bridge.fdi.clone();
        let fdi_team = team.clone();
        let fdi = session
            .declare_subscriber(format!("{}/{}/*/*/fdi", auv_plant::wire::keys::PREFIX, team.as_str()))
            .callback(move |s| {
                if let Ok((_, m)) =
                    auv_plant::wire::decode::<super::messages::FdiMsg>(&s.payload().to_bytes(), &fdi_team, None)
                    && let Ok(mut b) = board.lock()
                {
                    b.insert(m.0.vehicle, m.0);
                }
            })
            .await
            .map_err(zerr)?;
        subscribers.push(fdi);
        bridge._subscribers = subscribers;
        bridge._command_tokens = command_tokens;
        for id in ids {
            for (leaf, ty) in [
                ("odom", msgs::ODOMETRY),
                ("odom/measured", msgs::ODOMETRY),
                ("reference", msgs::POSE_STAMPED),
                ("wrench", msgs::WRENCH_STAMPED),
                ("diagnostics", msgs::DIAGNOSTIC_ARRAY),
            ] {
                bridge.declare(vehicle_topic(team, *id, leaf), ty).await?;
            }
        }
        bridge.declare(CLOCK_TOPIC.to_string(), msgs::CLOCK).await?;
        Ok(bridge)
    }

    fn entity_id(&mut self) -> u32 {
        self.next_entity += 1;
        self.next_entity - 1
    }

    async fn declare(&mut self, topic: String, ty: RosType) -> Result<()> {
        let id = self.entity_id();
        let token = self.node.endpoint_token(id, EntityKind::Publisher, &topic, &ty);
        let publisher = self
            .session
            .declare_publisher(graph::data_key(self.domain, &topic, &ty))
            .congestion_control(zenoh::qos::CongestionControl::Drop)
            .await
            .map_err(zerr)?;
        let token = self.session.liveliness().declare_token(token).await.map_err(zerr)?;
        let gid = graph::gid(&self.node.zid, id);
        self.endpoints.insert((topic, ty.name), Endpoint { publisher, gid, seq: 0, _token: token });
        Ok(())
    }

    async fn put(&mut self, topic: &str, ty: &RosType, payload: Vec<u8>) -> Result<()> {
        let Some(e) = self.endpoints.get_mut(&(topic.to_string(), ty.name)) else {
            return Err(anyhow!("ros2: no publisher on {topic}"));
        };
        e.seq += 1;
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
            .unwrap_or(0);
        let att = graph::attachment(e.seq, now, &e.gid);
        e.publisher.put(payload).attachment(att.to_vec()).await.map_err(zerr)?;
        self.stats.published += 1;
        Ok(())
    }

    /// Step k's state: every vehicle's true and measured odometry and its reference x_i^*(k), and the clock.
    pub async fn publish_state(
        &mut self,
        t: f64,
        truth: &[State],
        measured: &[State],
        reference: &[State],
    ) -> Result<()> {
        let stamp = Time::from_secs(t);
        let map = Header { stamp, frame_id: "map".to_string() };
        for i in 0..self.ids.len() {
            let id = self.ids[i];
            let odom = |x: &State, child: &str| {
                let (linear, yaw_rate) = frames::flu_twist(x[3], x[4], x[5]);
                msgs::Odometry {
                    header: map.clone(),
                    child_frame_id: child.to_string(),
                    pose: frames::enu_pose(x[0], x[1], x[2]),
                    linear,
                    yaw_rate,
                }
                .encode()
            };
            // The reference first and the true odometry last: a controller that acts on the odometry has
            // its step's reference by then (one publisher session, one route: samples arrive in order).
            if let Some(x) = reference.get(i) {
                let pose = msgs::PoseStamped { header: map.clone(), pose: frames::enu_pose(x[0], x[1], x[2]) };
                self.put(&vehicle_topic(&self.team, id, "reference"), &msgs::POSE_STAMPED, pose.encode()).await?;
            }
            if let Some(x) = measured.get(i) {
                let bytes = odom(x, &self.frames[i]);
                self.put(&vehicle_topic(&self.team, id, "odom/measured"), &msgs::ODOMETRY, bytes).await?;
            }
            if let Some(x) = truth.get(i) {
                let bytes = odom(x, &self.frames[i]);
                self.put(&vehicle_topic(&self.team, id, "odom"), &msgs::ODOMETRY, bytes).await?;
            }
        }
        self.put(CLOCK_TOPIC, &msgs::CLOCK, msgs::clock(t)).await
    }

    /// Step k's commands in effect (τ per vehicle, in the model's frame), in HIL also the thrust the
    /// bridges reported over the tick (`achieved`, on `wrench/achieved`), and each vehicle's diagnostics:
    /// its true actuator state (`faults` of the scenario at time t), the last fault estimate its unit
    /// took, and whether its command came from outside.
    pub async fn publish_commands(
        &mut self,
        t: f64,
        (commands, achieved): (&[Input], Option<&[Input]>),
        faults: &[auv_plant::fault::ActuatorFault],
        sources: &[CommandSource],
    ) -> Result<()> {
        let stamp = Time::from_secs(t);
        let fdi = self.fdi.lock().map(|b| b.clone()).unwrap_or_default();
        for i in 0..self.ids.len() {
            let id = self.ids[i];
            if let Some(u) = commands.get(i) {
                let (force, torque) = frames::flu_wrench([u[0], u[1], u[2]]);
                let header = Header { stamp, frame_id: self.frames[i].clone() };
                let w = msgs::WrenchStamped { header, force, torque };
                self.put(&vehicle_topic(&self.team, id, "wrench"), &msgs::WRENCH_STAMPED, w.encode()).await?;
            }
            if let Some(u) = achieved.and_then(|a| a.get(i)) {
                let topic = vehicle_topic(&self.team, id, "wrench/achieved");
                if !self.endpoints.contains_key(&(topic.clone(), msgs::WRENCH_STAMPED.name)) {
                    self.declare(topic.clone(), msgs::WRENCH_STAMPED).await?;
                }
                let (force, torque) = frames::flu_wrench([u[0], u[1], u[2]]);
                let header = Header { stamp, frame_id: self.frames[i].clone() };
                self.put(&topic, &msgs::WRENCH_STAMPED, msgs::WrenchStamped { header, force, torque }.encode()).await?;
            }
            let status = diagnostics(id, t, i, faults, fdi.get(&id.get()), sources.get(i).copied());
            let arr = msgs::DiagnosticArray { header: Header { stamp, frame_id: String::new() }, status };
            self.put(&vehicle_topic(&self.team, id, "diagnostics"), &msgs::DIAGNOSTIC_ARRAY, arr.encode()).await?;
        }
        Ok(())
    }

    /// Waits until every external vehicle's controller is in the ROS graph: a publisher's token on its
    /// `cmd_wrench` topic in this domain (rmw_zenoh declares one for a ROS 2 node's publisher; a plain
    /// Zenoh client declares it itself, `docs/ros2.md`).
    pub async fn await_controllers(&self, deadline: tokio::time::Instant) -> Result<()> {
        let mut want: BTreeMap<String, VehicleId> = BTreeMap::new();
        for i in &self.external {
            let topic = vehicle_topic(&self.team, self.ids[*i], "cmd_wrench");
            want.insert(graph::mangle(&topic), self.ids[*i]);
        }
        if want.is_empty() {
            return Ok(());
        }
        let expr = format!("{}/{}/*/*/*/MP/**", graph::ADMIN_SPACE, self.domain);
        let tokens = self.session.liveliness().declare_subscriber(expr).history(true).await.map_err(zerr)?;
        while !want.is_empty() {
            let Ok(Ok(s)) = tokio::time::timeout_at(deadline, tokens.recv_async()).await else {
                let missing: Vec<String> = want.values().map(|v| v.to_string()).collect();
                return Err(anyhow!(
                    "plant: no external controller for vehicle(s) {} (no publisher on their cmd_wrench topic in ROS domain {}): start them, or drop --external-controller",
                    missing.join(", "),
                    self.domain
                ));
            };
            if s.kind() == zenoh::sample::SampleKind::Put {
                // The token's chunks after MP: enclave, namespace, node, topic, type, hash, qos.
                let chunks: Vec<&str> = s.key_expr().as_str().split('/').collect();
                if let Some(topic) = chunks.get(9) {
                    want.remove(*topic);
                }
            }
        }
        // A token says the controller is there, not that this session's publishers already route to its
        // subscriptions (a router forwards the two declarations to different places): step 0's odometry
        // would be dropped by the publisher's write-side filter and the controller never answer it. Wait
        // until every external vehicle's odometry publisher matches a subscriber (a controller subscribes to
        // whatever else it uses before it subscribes to its odometry, as the README's node does).
        for i in &self.external {
            for (leaf, ty) in [("odom", &msgs::ODOMETRY)] {
                let topic = vehicle_topic(&self.team, self.ids[*i], leaf);
                let Some(e) = self.endpoints.get(&(topic.clone(), ty.name)) else { continue };
                loop {
                    if e.publisher.matching_status().await.map_err(zerr)?.matching() {
                        break;
                    }
                    if tokio::time::Instant::now() >= deadline {
                        return Err(anyhow!(
                            "plant: the external controller of vehicle {} declared its publisher but nobody subscribes to {topic}: subscribe to it before declaring the token",
                            self.ids[*i]
                        ));
                    }
                    tokio::time::sleep(std::time::Duration::from_millis(10)).await;
                }
            }
        }
        Ok(())
    }

    /// Whether vehicle index `i` is external.
    pub fn is_external(&self, i: usize) -> bool {
        self.external.contains(&i)
    }

    /// The external vehicles the barrier of a step still waits for: every external vehicle without a
    /// command in `have` whose controller answered its last step.
    pub fn waiting_for(&self, have: &BTreeMap<usize, Input>) -> Vec<usize> {
        self.external.iter().copied().filter(|i| !have.contains_key(i) && !self.missed.contains(i)).collect()
    }

    /// The next checked command from outside (refusals are counted here, not returned); `None` once the
    /// subscription is gone.
    pub async fn next_command(&mut self, k: u64) -> Option<ExternalCommand> {
        loop {
            match self.commands.recv().await? {
                Ok(c) if c.k == k => {
                    self.taken(&c);
                    return Some(c);
                }
                Ok(c) => self.late(&c),
                Err(r) => self.count(r),
            }
        }
    }

    /// Commands already queued for step k, without waiting.
    pub fn ready_commands(&mut self, k: u64) -> Vec<ExternalCommand> {
        let mut out = Vec::new();
        while let Ok(c) = self.commands.try_recv() {
            match c {
                Ok(c) if c.k == k => {
                    self.taken(&c);
                    out.push(c);
                }
                Ok(c) => self.late(&c),
                Err(r) => self.count(r),
            }
        }
        out
    }

    fn taken(&mut self, c: &ExternalCommand) {
        self.stats.external_commands += 1;
        self.last.insert(c.index, (c.k, c.tau));
        self.missed.remove(&c.index);
    }

    /// A command for another step: the controller is alive (the barrier waits for it again), but the
    /// command is not used.
    fn late(&mut self, c: &ExternalCommand) {
        self.stats.external_late += 1;
        self.missed.remove(&c.index);
    }

    fn count(&mut self, r: Refusal) {
        match r {
            Refusal::Malformed => self.stats.rejected_malformed += 1,
            Refusal::Type => self.stats.rejected_type += 1,
            Refusal::Vehicle => self.stats.rejected_vehicle += 1,
            Refusal::Value => self.stats.rejected_value += 1,
        }
    }

    /// Step k's command of external vehicle `i`: its command for k, else its last one while valid (held),
    /// else its own unit's (`own`, the fallback); and where it came from.
    pub fn resolve(
        &mut self,
        k: u64,
        i: usize,
        fresh: Option<Input>,
        own: Option<Input>,
    ) -> (Option<Input>, CommandSource) {
        if let Some(u) = fresh {
            return (Some(u), CommandSource::External);
        }
        self.missed.insert(i);
        match self.last.get(&i) {
            Some((kl, u)) if k <= kl + self.validity => {
                self.stats.external_held += 1;
                (Some(*u), CommandSource::ExternalHeld)
            }
            _ => {
                self.stats.external_fallback += 1;
                (own, CommandSource::Fallback)
            }
        }
    }
}

#[cfg(test)]
mod tests;
