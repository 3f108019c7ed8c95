//! The end of a run: every unit hands its statistics to the plant, which acknowledges them.

use super::{NetOptions, Samples};
use anyhow::{Result, anyhow};
use auv_plant::wire::keys::{self, Role};
use auv_plant::wire::{self, SummaryAckMsg};
use tokio::time::{Instant, timeout_at};

/// How long the plant waits for the units' summaries after the last step, and a unit for its
/// acknowledgement: the barrier timeout, but never less than 5 s (a real-time run's barrier is one tick).
pub fn timeout(opts: &NetOptions) -> std::time::Duration {
    opts.barrier_timeout.max(std::time::Duration::from_secs(5))
}

/// Sends this unit's summary until the plant acknowledges it (`plant/0/summary_ack` naming this unit),
/// repeating it with a growing interval; fails with a clear error if no acknowledgement comes within
/// [`timeout`].
pub async fn deliver(
    session: &zenoh::Session,
    team: &wire::TeamId,
    role: Role,
    id: u16,
    bytes: Vec<u8>,
    samples: &mut Samples,
    opts: &NetOptions,
) -> Result<()> {
    let me = SummaryAckMsg::label(role, id);
    let ack_key = keys::summary_ack(team);
    let key = keys::summary(team, role, id);
    let limit = timeout(opts);
    let deadline = Instant::now() + limit;
    let mut interval = std::time::Duration::from_millis(100);
    loop {
        super::put_lockstep(session, key.clone(), bytes.clone()).await?;
        let resend = (Instant::now() + interval).min(deadline);
        interval = (interval * 2).min(std::time::Duration::from_secs(1));
        loop {
            match timeout_at(resend, samples.recv()).await {
                Ok(Some(sample)) if sample.key_expr().as_str() == ack_key => {
                    if let Ok((_, ack)) = wire::decode::<SummaryAckMsg>(&sample.payload().to_bytes(), team, Some(0))
                        && ack.units.contains(&me)
                    {
                        return Ok(());
                    }
                }
                Ok(Some(_)) => {}
                Ok(None) => {
                    return Err(anyhow!(
                        "{role} {id}: the zenoh session closed before the plant acknowledged this unit's summary"
                    ));
                }
                Err(_) => break,
            }
        }
        if Instant::now() >= deadline {
            return Err(anyhow!(
                "{role} {id}: the plant did not acknowledge this unit's summary within {limit:?}: its statistics are missing from the run's metrics.json (is `auvtb plant` still running?)"
            ));
        }
    }
}
