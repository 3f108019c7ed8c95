//! Messages of the runtime beyond the plant's own (plant::wire): modem transmissions carrying a unit's
//! [`Share`], and the end-of-run summary each unit sends to the plant.

use auv_agents::controller::Share;
use auv_plant::wire::{self, DecodeError, Schema, check_finite};
use serde::{Deserialize, Serialize};

/// What a vehicle's modem transmits at step k (schema 3): the unit's share, or nothing this step.
/// Sent every step, so receivers know a step's transmissions are complete.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TxMsg {
    /// The share, if the scheme sent one.
    pub share: Option<Share>,
}

impl Schema for TxMsg {
    const SCHEMA: u16 = wire::schemas::TX;
    fn check(&self) -> Result<(), DecodeError> {
        self.share.as_ref().map_or(Ok(()), check_share)
    }
}

/// Sizes, finiteness and ranges of a share received off the wire.
fn check_share(s: &Share) -> Result<(), DecodeError> {
    if let Some(x) = &s.state {
        check_finite("share.state", x)?;
    }
    for p in &s.plan {
        check_finite("share.plan", p)?;
    }
    if let Some(e) = &s.error {
        check_finite("share.error", e)?;
    }
    if let Some(g) = &s.gains {
        check_finite("share.gains.gain", &g.gain)?;
        if g.gamma_hat.iter().any(|v| !(v.is_finite() && *v > 0.0 && *v <= 1.0)) {
            return Err(DecodeError::Range(format!(
                "share.gains.gamma_hat {:?}: each Γ̂ must lie in (0, 1]",
                g.gamma_hat
            )));
        }
    }
    if let Some(l) = &s.leader {
        check_finite("share.leader.pose", &l.pose)?;
        if l.hops == u8::MAX {
            return Err(DecodeError::Range("share.leader.hops 255: at most 254".to_string()));
        }
    }
    if s.plan.len() > 1000 {
        return Err(DecodeError::Size { field: "share.plan", got: s.plan.len(), expected: 1000 });
    }
    if let Some(g) = &s.gamma_hat
        && g.iter().any(|v| !(v.is_finite() && *v > 0.0 && *v <= 1.0))
    {
        return Err(DecodeError::Range(format!("share.gamma_hat {g:?}: each Γ̂ must lie in (0, 1]")));
    }
    Ok(())
}

/// A share that reached a receiver, as the channel hands it over.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RxShare {
    /// Sender.
    pub src: u16,
    /// Step the sender sent it at (as the receiver reads it off the frame).
    pub sent_step: u64,
    /// The share as the frame carried it.
    pub share: Share,
}

/// What reached one receiver by step k (schema 13, channel → agent on `link/<dst>/rx`): every share that
/// arrived in ((k−1)·T_s, k·T_s], in arrival order; sent every step, empty included, so the receiver knows
/// the step's deliveries are complete.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RxMsg {
    /// The deliveries.
    pub arrivals: Vec<RxShare>,
}

/// The most shares one bundle may carry (one per sender of a 65 535-vehicle team would be more than any
/// acoustic channel delivers in a step; this bounds what a decoder allocates).
pub const MAX_ARRIVALS: usize = 4096;

impl Schema for RxMsg {
    const SCHEMA: u16 = wire::schemas::RX;
    fn check(&self) -> Result<(), DecodeError> {
        if self.arrivals.len() > MAX_ARRIVALS {
            return Err(DecodeError::Size { field: "arrivals", got: self.arrivals.len(), expected: MAX_ARRIVALS });
        }
        for a in &self.arrivals {
            if a.src == 0 {
                return Err(DecodeError::Range("arrivals.src 0: vehicle ids are 1..=65535".to_string()));
            }
            check_share(&a.share)?;
        }
        Ok(())
    }
}

/// One packet's delivery: `[src, dst, sent step]` and its delay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeliveryEvent {
    /// Sender.
    pub src: u16,
    /// Receiver.
    pub dst: u16,
    /// Step it was sent at.
    pub sent_step: u64,
    /// Arrival − send [s].
    pub delay_s: f64,
    /// Physical layer: received level [dB re 1 µPa] (absent without it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level_db: Option<f64>,
    /// Physical layer: the packet's lowest SINR [dB].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sinr_db: Option<f64>,
}

/// What the channel did in ((k−1)·T_s, k·T_s] on the formation graph's links (schema 14, `link/0/events`):
/// every delivery with its delay and every drop with its reason, for recordings, link timelines and monitors. Nobody needs it to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkEventsMsg {
    /// Deliveries.
    pub delivered: Vec<DeliveryEvent>,
    /// Drops.
    pub dropped: Vec<crate::links::PacketDrop>,
}

impl Schema for LinkEventsMsg {
    const SCHEMA: u16 = wire::schemas::LINK_EVENTS;
    fn check(&self) -> Result<(), DecodeError> {
        let delays: Vec<f64> = self.delivered.iter().map(|d| d.delay_s).collect();
        check_finite("delivered.delay_s", &delays)?;
        let times: Vec<f64> = self.dropped.iter().map(|d| d.time).collect();
        check_finite("dropped.time", &times)?;
        let of = |l: Option<f64>, s: Option<f64>| l.into_iter().chain(s);
        let signal: Vec<f64> = self.delivered.iter().flat_map(|d| of(d.level_db, d.sinr_db)).collect();
        check_finite("delivered.level_db/sinr_db", &signal)?;
        let signal: Vec<f64> = self.dropped.iter().flat_map(|d| of(d.level_db, d.sinr_db)).collect();
        check_finite("dropped.level_db/sinr_db", &signal)
    }
}

/// A fault estimate as a unit's controller took it before step k (schema 16, `<role>/<id>/fdi`): the
/// vehicle, the estimated effectiveness Γ̂ and the detection delay behind it. Published once per estimate,
/// when the redesign took it (not repeated: the summary's `fdi_events` are the authoritative list), so a
/// recording shows when each unit's controller changed its model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct FdiMsg(pub auv_agents::stats::FdiEvent);

impl Schema for FdiMsg {
    const SCHEMA: u16 = wire::schemas::FDI;
    fn check(&self) -> Result<(), DecodeError> {
        let e = &self.0;
        check_finite("fdi.gamma_hat", &e.gamma_hat)?;
        check_finite("fdi.delay", e.delay.as_slice())?;
        if e.vehicle == 0 {
            return Err(DecodeError::Range("fdi.vehicle 0: vehicle ids are 1..=65535".to_string()));
        }
        if e.gamma_hat.iter().any(|g| !(*g > 0.0 && *g <= 1.0)) {
            return Err(DecodeError::Range(format!("fdi.gamma_hat {:?}: each Γ̂ must lie in (0, 1]", e.gamma_hat)));
        }
        if let Some(d) = e.delay.filter(|d| *d < 0.0) {
            return Err(DecodeError::Range(format!("fdi.delay {d}: a detection delay is not negative")));
        }
        Ok(())
    }
}

/// A unit's statistics at the end of a run (schema 12; 11 spelled them out field by field, 8 lacked `skipped_steps`, 7 the redesign figures),
/// merged by the plant into metrics.json. Repeated until the plant acknowledges it
/// ([`auv_plant::wire::SummaryAckMsg`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SummaryMsg {
    /// The unit's statistics: its counters and its controller's design figures.
    pub stats: auv_agents::stats::UnitStats,
    pub silent_steps: u64,
    /// Steps this unit never decided because the plant had moved past them (their data were lost).
    pub skipped_steps: u64,
    /// Messages rejected by strict decoding.
    pub rejected: u64,
    /// First error, if any.
    pub first_error: Option<String>,
    /// The links into this unit's vehicle.
    pub links: Option<crate::links::LinkReport>,
}

impl Schema for SummaryMsg {
    const SCHEMA: u16 = wire::schemas::SUMMARY;
    fn check(&self) -> Result<(), DecodeError> {
        if let Some(field) = self.stats.first_non_finite() {
            return Err(DecodeError::NonFinite(field));
        }
        if let Some(l) = &self.links {
            let delays = |s: &auv_agents::link::LinkStats| [s.delay_sum_s, s.max_delay_s];
            check_finite("links.totals", &delays(&l.totals))?;
            for r in &l.links {
                check_finite("links.links", &delays(&r.stats))?;
                check_finite("links.links.mean_delay_s", r.mean_delay_s.as_slice())?;
                check_finite("links.links.mean_sinr_db", r.mean_sinr_db.as_slice())?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_agents::game::exchange::GainMessage;
    use auv_plant::VehicleId;
    use auv_plant::wire::{Header, TeamId, decode, encode};

    fn round_trip(share: Share) -> Result<TxMsg, DecodeError> {
        let team = TeamId::new("t1").unwrap();
        let h = Header { v: 0, team: team.clone(), src: 3, seq: 1, k: 1, t: 0.2 };
        decode::<TxMsg>(&encode(h, &TxMsg { share: Some(share) }), &team, Some(3)).map(|(_, m)| m)
    }

    /// Regression: the formation error and the gain message of a share were not checked, so a NaN there
    /// passed strict decoding (the acoustic frame rejects it) and reached the receiving controller.
    #[test]
    fn non_finite_error_and_gains_are_rejected() {
        let ok = Share { error: Some([0.5; 6]), ..Share::default() };
        assert!(round_trip(ok.clone()).is_ok());
        let nan = Share { error: Some([0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]), ..ok.clone() };
        assert_eq!(round_trip(nan), Err(DecodeError::NonFinite("share.error")));
        let id = VehicleId::new(1).unwrap();
        let gains = GainMessage {
            from: id,
            round: 0,
            neighbourhood: vec![id],
            gain: vec![1.0; 18],
            gamma_hat: [1.0; 3],
            settled: false,
        };
        assert!(round_trip(Share { gains: Some(gains.clone()), ..ok.clone() }).is_ok());
        let mut inf = gains.clone();
        inf.gain[7] = f64::INFINITY;
        assert_eq!(
            round_trip(Share { gains: Some(inf), ..ok.clone() }),
            Err(DecodeError::NonFinite("share.gains.gain"))
        );
        let zero = GainMessage { gamma_hat: [0.0, 1.0, 1.0], ..gains };
        assert!(matches!(round_trip(Share { gains: Some(zero), ..ok.clone() }), Err(DecodeError::Range(_))));
    }

    #[test]
    fn leader_estimates_are_checked() {
        use auv_agents::leader::LeaderShare;
        let l = LeaderShare { pose: [10.0, -2.0, 0.1], hops: 3 };
        let back = round_trip(Share { leader: Some(l), ..Share::default() }).unwrap();
        assert_eq!(back.share.and_then(|s| s.leader), Some(l));
        let nan = LeaderShare { pose: [f64::NAN, 0.0, 0.0], ..l };
        assert_eq!(
            round_trip(Share { leader: Some(nan), ..Share::default() }),
            Err(DecodeError::NonFinite("share.leader.pose"))
        );
        let far = LeaderShare { hops: 255, ..l };
        assert!(matches!(round_trip(Share { leader: Some(far), ..Share::default() }), Err(DecodeError::Range(_))));
    }

    /// An FDI message round-trips; a NaN, a Γ̂ outside (0, 1], a negative delay or vehicle 0 is refused.
    #[test]
    fn fdi_messages_are_checked() {
        use auv_agents::stats::FdiEvent;
        let team = TeamId::new("t1").unwrap();
        let h = Header { v: 0, team: team.clone(), src: 2, seq: 1, k: 220, t: 44.0 };
        let ok = FdiMsg(FdiEvent { vehicle: 2, step: 220, gamma_hat: [0.63, 1.0, 1.0], delay: Some(4.0) });
        let bytes = encode(h.clone(), &ok);
        assert_eq!(decode::<FdiMsg>(&bytes, &team, Some(2)).unwrap().1, ok);
        let bad = |f: fn(&mut FdiEvent)| {
            let mut m = ok.clone();
            f(&mut m.0);
            decode::<FdiMsg>(&encode(h.clone(), &m), &team, Some(2)).unwrap_err()
        };
        assert_eq!(bad(|e| e.gamma_hat[1] = f64::NAN), DecodeError::NonFinite("fdi.gamma_hat"));
        assert_eq!(bad(|e| e.delay = Some(f64::INFINITY)), DecodeError::NonFinite("fdi.delay"));
        assert!(matches!(bad(|e| e.gamma_hat[0] = 0.0), DecodeError::Range(_)));
        assert!(matches!(bad(|e| e.gamma_hat[2] = 1.5), DecodeError::Range(_)));
        assert!(matches!(bad(|e| e.delay = Some(-1.0)), DecodeError::Range(_)));
        assert!(matches!(bad(|e| e.vehicle = 0), DecodeError::Range(_)));
    }

    /// Regression: the spectral radius, the FDI delays and the link delays of a summary were not checked, so
    /// a NaN there passed strict decoding and went into metrics.json (as null).
    #[test]
    fn non_finite_summary_figures_are_rejected() {
        let team = TeamId::new("t1").unwrap();
        let h = Header { v: 0, team: team.clone(), src: 1, seq: 1, k: 1, t: 0.2 };
        let base: SummaryMsg = serde_json::from_value(serde_json::json!({
            "stats": { "solve_times": [1e-3], "predicted_spectral_radius": 0.9,
                       "fdi_events": [{ "vehicle": 2, "step": 8, "gamma_hat": [0.6, 1.0, 1.0], "delay": 1.4 }] },
            "silent_steps": 0, "skipped_steps": 0, "rejected": 0, "first_error": null,
            "links": { "profile": "wl-m64", "totals": auv_agents::link::LinkStats::default(),
                       "links": [{ "src": 1, "dst": 2, "offered": 0, "delivered": 0,
                                   "dropped": auv_agents::link::DropCounts::default(), "bytes_on_air": 0,
                                   "bytes_delivered": 0, "delay_sum_s": 0.0, "max_delay_s": 0.0,
                                   "mean_delay_s": 0.5 }],
                       "too_large": 0, "largest_share_bytes": 0, "unencodable": 0 }
        }))
        .unwrap();
        let check = |m: &SummaryMsg| decode::<SummaryMsg>(&encode(h.clone(), m), &team, Some(1)).map(|_| ());
        assert_eq!(check(&base), Ok(()));
        let mut m = base.clone();
        m.stats.predicted_spectral_radius = Some(f64::NAN);
        assert_eq!(check(&m), Err(DecodeError::NonFinite("predicted_spectral_radius")));
        let mut m = base.clone();
        m.stats.fdi_events[0].delay = Some(f64::INFINITY);
        assert_eq!(check(&m), Err(DecodeError::NonFinite("fdi_events")));
        let mut m = base.clone();
        m.links.as_mut().unwrap().totals.max_delay_s = f64::NAN;
        assert_eq!(check(&m), Err(DecodeError::NonFinite("links.totals")));
        let mut m = base;
        m.links.as_mut().unwrap().links[0].mean_delay_s = Some(f64::NAN);
        assert_eq!(check(&m), Err(DecodeError::NonFinite("links.links.mean_delay_s")));
    }
}
