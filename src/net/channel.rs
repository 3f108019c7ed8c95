//! The acoustic channel as its own role (`auvtb channel`, or a task of the embedded run).
//!
//! It stands for the water and the vehicles' modems: besides the plant it is the only unit that reads
//! ground truth (for propagation delays and range). Step k: wait for the plant's ground truth of step k
//! and for every agent's transmission of step k − 1 (an agent silent past the barrier timeout is taken as
//! not having transmitted), offer the transmissions to the seeded channel engine in vehicle order, advance
//! it to k·T_s and hand each agent, on `link/<id>/rx`, one bundle of what reached it by then: every
//! step's bundle is sent, empty ones included, so an agent knows when a step's deliveries are complete.
//! One engine sees every transmission once, in the same order as the in-process run, so the deliveries
//! agree with it packet for packet.
//!
//! A bundle carries only the shares of the receiver's neighbours in the formation graph: a receiver's
//! controller discards every other sender's share ([`crate::runner::UnitDriver::inputs`]), so this only
//! saves the traffic (a 100-vehicle team on ideal links would otherwise move N² shares a step). The
//! engine itself still counts every directed link. The per-packet outcomes on `link/0/events` (when
//! asked for: recordings) are those of the same links, the graph's.

use super::messages::{DeliveryEvent, LinkEventsMsg, RxMsg, RxShare, SummaryMsg, TxMsg};
use super::presence::{PLANT_GRACE, PlantWatch};
use super::{NetOptions, Positions, header};
use crate::config::Resolved;
use anyhow::{Result, anyhow};
use auv_agents::controller::Share;
use auv_agents::stats::UnitStats;
use auv_plant::VehicleId;
use auv_plant::wire;
use auv_plant::wire::keys::{self, Key, Role};
use std::collections::{BTreeMap, BTreeSet};
use tokio::time::{Instant, timeout_at};

/// What the channel has buffered for coming steps.
#[derive(Default)]
struct Inbox {
    truth: BTreeMap<u64, Positions>,
    tx: BTreeMap<u64, BTreeMap<VehicleId, Option<Share>>>,
    rejected: u64,
    stop_at: Option<u64>,
}

impl Inbox {
    fn sample(&mut self, team: &wire::TeamId, key: &str, bytes: &[u8], k: u64) {
        match Key::parse(team, key) {
            Ok(key @ (Key::Clock | Key::Truth)) => match super::plant_news(team, &key, bytes, k) {
                super::PlantNews::Stop(step) => self.stop_at = Some(step),
                super::PlantNews::Truth(step, xy) => {
                    self.truth.insert(step, xy);
                }
                super::PlantNews::Nothing => {}
                super::PlantNews::Rejected => self.rejected += 1,
            },
            Ok(Key::LinkTx(src)) => match wire::decode::<TxMsg>(bytes, team, Some(src.get())) {
                Ok((h, tx)) if h.k + 1 >= k => {
                    self.tx.entry(h.k).or_default().insert(src, tx.share);
                }
                Ok(_) => {}
                Err(_) => self.rejected += 1,
            },
            Ok(Key::SummaryAck) => {}
            _ => self.rejected += 1,
        }
    }
}

/// Runs the channel to the end of the scenario and sends its summary (the link figures of the run).
pub async fn run_channel(session: &zenoh::Session, r: &Resolved, opts: &NetOptions) -> Result<()> {
    let team = &opts.team;
    let ts = r.plant.ts;
    let graph = &r.design.graph;
    if !r.has_channel() {
        return Err(anyhow!(
            "channel: scheme {} is centralized: its unit has no modem peers, so there is no channel to run (start only the plant and `auvtb central`)",
            r.scheme.name()
        ));
    }
    let (samples, _subs) = super::subscribe_all(
        session,
        &[keys::truth(team), keys::clock(team), keys::summary_ack(team), keys::link_tx_any(team)],
    )
    .await?;
    let mut samples = samples;
    let mut plant = PlantWatch::new(session, team).await?;
    let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
    let _token = session.liveliness().declare_token(keys::alive(team, Role::Channel, 0)).await.map_err(zerr)?;
    let _digest = super::digest::answer(session, team, Role::Channel, 0, r).await?;
    let mut link = r.links.layer()?;
    if opts.link_events {
        link.log_drops();
    }
    // Each receiver's neighbours: the senders whose shares its controller uses.
    let neighbours: BTreeMap<VehicleId, BTreeSet<VehicleId>> = r
        .ids
        .iter()
        .enumerate()
        .map(|(i, id)| (*id, graph.neighbours(i).into_iter().map(|j| graph.ids()[j]).collect()))
        .collect();
    let mut inbox = Inbox::default();
    let mut silent = 0u64;
    // In real time the plant publishes truth(k) at tick k whatever came, and an agent on time sent its
    // transmission of step k − 1 before its command, so by then it is here: the channel takes what has
    // come and hands out the bundles at once; a later transmission is lost, as on the water. Waiting for a
    // silent agent delays every agent's bundle: a wait of one tick made all five agents miss 23 ticks
    // while one was paused, and one of T_s/10 cost the HIL run in QEMU 121 deadline misses.
    let realtime = opts.realtime || opts.hil;
    let barrier = if realtime { std::time::Duration::ZERO } else { opts.barrier_timeout };
    let mut last_sent: Vec<(String, Vec<u8>)> = Vec::new();
    let outbox = super::Outbox::new(session);
    let mut next_resend = Instant::now() + super::RESEND_EVERY;
    let mut k = 0u64;
    while k < r.steps {
        // 1. ground truth of step k (published after step k − 1's commands: no deadline but the startup one).
        let began = Instant::now();
        while !inbox.truth.contains_key(&k) && inbox.stop_at.is_none_or(|s| s >= k) {
            let until = plant.presence.deadline(began, k > 0, opts);
            tokio::select! {
                _ = tokio::time::sleep_until(next_resend), if !last_sent.is_empty() => {
                    outbox.resend(&last_sent).await?;
                    next_resend = Instant::now() + super::RESEND_EVERY;
                }
                s = timeout_at(until, samples.recv()) => match s {
                    Ok(Some(s)) => inbox.sample(team, s.key_expr().as_str(), &s.payload().to_bytes(), k),
                    Ok(None) => return Err(anyhow!("channel: the zenoh session closed at step {k}")),
                    Err(_) if plant.presence.gone().is_some() => return Err(anyhow!(
                        "channel: the plant left at step {k} (its liveliness token was withdrawn {PLANT_GRACE:?} ago and nothing came since)"
                    )),
                    Err(_) => return Err(anyhow!("channel: no ground truth from the plant for step {k}; is `auvtb plant` running?")),
                },
                open = plant.changed() => if !open {
                    return Err(anyhow!("channel: the zenoh session closed at step {k}"));
                },
            }
        }
        if inbox.stop_at.is_some_and(|s| s < k) {
            break;
        }
        // 2. every agent's transmission of step k − 1.
        if k > 0 {
            let deadline = Instant::now() + barrier;
            while inbox.tx.get(&(k - 1)).is_none_or(|m| m.len() != r.ids.len()) {
                match timeout_at(deadline.min(next_resend), samples.recv()).await {
                    Ok(Some(s)) => inbox.sample(team, s.key_expr().as_str(), &s.payload().to_bytes(), k),
                    Ok(None) => return Err(anyhow!("channel: the zenoh session closed at step {k}")),
                    Err(_) if Instant::now() < deadline => {
                        outbox.resend(&last_sent).await?;
                        next_resend = Instant::now() + super::RESEND_EVERY;
                    }
                    Err(_) => {
                        silent += 1;
                        if !realtime {
                            let have = inbox.tx.get(&(k - 1));
                            let missing: Vec<String> = r
                                .ids
                                .iter()
                                .filter(|v| !have.is_some_and(|m| m.contains_key(v)))
                                .map(ToString::to_string)
                                .collect();
                            eprintln!(
                                "warning: channel: step {k}: no transmission of step {} from agent(s) {} within {:?}; going on without",
                                k - 1,
                                missing.join(", "),
                                barrier
                            );
                        }
                        break;
                    }
                }
            }
            for (src, share) in inbox.tx.remove(&(k - 1)).unwrap_or_default() {
                if let Some(s) = share {
                    let _ = link.transmit(k - 1, src, s);
                }
            }
            inbox.tx.retain(|step, _| *step + 1 >= k);
        }
        // 3. advance to k·T_s and hand out what arrived.
        if let Some(xy) = inbox.truth.remove(&k) {
            link.set_positions(k, xy);
        }
        inbox.truth.retain(|step, _| *step > k);
        let arrivals = link.receive(k);
        let mut bundles: BTreeMap<VehicleId, Vec<RxShare>> = r.ids.iter().map(|id| (*id, Vec::new())).collect();
        let mut delivered = Vec::new();
        for a in arrivals {
            if !neighbours.get(&a.dst).is_some_and(|n| n.contains(&a.src)) {
                continue;
            }
            if opts.link_events {
                let (src, dst, sent_step, delay_s) = (a.src.get(), a.dst.get(), a.sent_step, a.delay_s);
                let (level_db, sinr_db) = (a.signal.map(|s| s.level_db), a.signal.map(|s| s.sinr_db));
                delivered.push(DeliveryEvent { src, dst, sent_step, delay_s, level_db, sinr_db });
            }
            if let Some(b) = bundles.get_mut(&a.dst) {
                b.push(RxShare { src: a.src.get(), sent_step: a.sent_step, share: a.share });
            }
        }
        last_sent.clear();
        for (dst, arrivals) in bundles {
            let bytes = wire::encode(header(team, 0, k, k, ts), &RxMsg { arrivals });
            last_sent.push((keys::link_rx(team, dst), bytes));
        }
        outbox.resend(&last_sent).await?;
        if opts.link_events {
            // The graph's links (and the drops at a sender, which concern them all).
            let dropped = link
                .take_drops()
                .into_iter()
                .filter(|d| d.dst.is_none_or(|dst| neighbours.get(&dst).is_some_and(|n| n.contains(&d.src))))
                .collect();
            let events = LinkEventsMsg { delivered, dropped };
            outbox.put(&keys::link_events(team), wire::encode(header(team, 0, k, k, ts), &events)).await?;
        }
        next_resend = Instant::now() + super::RESEND_EVERY;
        k += 1;
    }
    let summary = SummaryMsg {
        stats: UnitStats::default(),
        silent_steps: silent,
        skipped_steps: 0,
        rejected: inbox.rejected,
        first_error: None,
        links: Some(link.report(None)),
    };
    let bytes = wire::encode(header(team, 0, r.steps, r.steps, ts), &summary);
    super::summary::deliver(session, team, Role::Channel, 0, bytes, &mut samples, opts).await
}
