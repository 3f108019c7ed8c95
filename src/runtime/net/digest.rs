//! Config agreement: before the first step the plant asks every expected unit what it is about to run,
//! and refuses to start if any unit differs, naming the unit and what differs — instead of running a
//! deployment whose units disagree (a stale scenario file on one machine, another seed, an older binary)
//! and desynchronise without a word.
//!
//! Each unit answers on its queryable `<role>/<id>/config` with a [`ConfigDigestMsg`]: the digest of the
//! resolved scenario (the file's content with its scheme and seed set apart, the link profile it names
//! resolved to its content), the scheme, the seed and the binary's version. A queryable rather than a
//! published message, so that the plant gets an answer however late it asks.

use super::header;
use crate::config::Resolved;
use anyhow::{Result, anyhow};
use auv_plant::wire::keys::{self, Key, Role};
use auv_plant::wire::{self, DecodeError, Schema, TeamId};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Duration;
use zenoh::Wait;

/// What a unit is about to run (schema 15).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigDigestMsg {
    /// FNV-1a (64 bit, hex) of the resolved scenario with scheme and seed set apart, and of the link profile.
    pub config: String,
    /// The scheme.
    pub scheme: String,
    /// The seed of every random stream.
    pub seed: u64,
    /// The binary: the launcher's version and its git revision.
    pub version: String,
}

impl Schema for ConfigDigestMsg {
    const SCHEMA: u16 = wire::schemas::CONFIG_DIGEST;
    fn check(&self) -> Result<(), DecodeError> {
        for (field, s) in [("config", &self.config), ("scheme", &self.scheme), ("version", &self.version)] {
            if s.len() > 256 {
                return Err(DecodeError::Size { field, got: s.len(), expected: 256 });
            }
        }
        Ok(())
    }
}

/// FNV-1a, 64 bit: stable across builds and machines (the standard library's hasher is not).
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3))
}

impl ConfigDigestMsg {
    /// The digest of what `r` runs, built by this binary.
    pub fn of(r: &Resolved) -> Self {
        let mut sc = r.scenario.clone();
        sc.scenario.scheme = String::new();
        sc.scenario.seed = 0;
        let text = toml::to_string(&sc).unwrap_or_default() + &format!("{:?}", r.links.profile);
        Self {
            config: format!("{:016x}", fnv1a(text.as_bytes())),
            scheme: r.scheme.name().to_string(),
            seed: r.plant.seed,
            version: format!(
                "{} ({})",
                env!("CARGO_PKG_VERSION"),
                option_env!("AUVTB_GIT_DESCRIBE").unwrap_or("unknown")
            ),
        }
    }

    /// What differs between `self` (the plant's) and `other` (a unit's), as "field (unit's vs plant's)".
    pub fn differences(&self, other: &Self) -> Vec<String> {
        let mut d = Vec::new();
        if self.config != other.config {
            d.push(format!("scenario config (digest {} vs the plant's {})", other.config, self.config));
        }
        if self.scheme != other.scheme {
            d.push(format!("scheme ({} vs the plant's {})", other.scheme, self.scheme));
        }
        if self.seed != other.seed {
            d.push(format!("seed ({} vs the plant's {})", other.seed, self.seed));
        }
        if self.version != other.version {
            d.push(format!("binary version ({} vs the plant's {})", other.version, self.version));
        }
        d
    }
}

/// Declares the unit's config queryable; it answers for as long as the returned handle lives. Declare it
/// before the unit's liveliness token, so that a plant that sees the token can ask.
pub async fn answer(
    session: &zenoh::Session,
    team: &TeamId,
    role: Role,
    id: u16,
    r: &Resolved,
) -> Result<zenoh::query::Queryable<()>> {
    let key = keys::config(team, role, id);
    let bytes = wire::encode(header(team, id, 0, 0, r.plant.ts), &ConfigDigestMsg::of(r));
    let reply_key = key.clone();
    session
        .declare_queryable(key.clone())
        .callback(move |q| {
            // A reply that cannot be sent (the querier left) needs no answer.
            let _ = q.reply(reply_key.clone(), bytes.clone()).wait();
        })
        .await
        .map_err(|e| anyhow!("zenoh: cannot declare the config queryable {key}: {e}"))
}

/// Asks every unit of `expected` (role, id) for its digest and compares it with the plant's. Fails naming
/// each unit that differs, and on what, or that did not answer within `limit` (asking again every second).
pub async fn check_agreement(
    session: &zenoh::Session,
    team: &TeamId,
    r: &Resolved,
    expected: &[(Role, u16)],
    limit: Duration,
) -> Result<()> {
    let mine = ConfigDigestMsg::of(r);
    let mut answers: BTreeMap<(Role, u16), ConfigDigestMsg> = BTreeMap::new();
    let mut malformed: BTreeMap<(Role, u16), String> = BTreeMap::new();
    let deadline = tokio::time::Instant::now() + limit;
    while expected.iter().any(|u| !answers.contains_key(u)) && tokio::time::Instant::now() < deadline {
        let wait = Duration::from_secs(1).min(deadline - tokio::time::Instant::now());
        let replies = session
            .get(keys::config_any(team))
            .target(zenoh::query::QueryTarget::All)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(wait)
            .await
            .map_err(|e| anyhow!("zenoh: config query: {e}"))?;
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            let Ok(Key::Config(role, id)) = Key::parse(team, sample.key_expr().as_str()) else { continue };
            match wire::decode::<ConfigDigestMsg>(&sample.payload().to_bytes(), team, Some(id)) {
                Ok((_, d)) => {
                    answers.insert((role, id), d);
                }
                Err(e) => {
                    malformed.insert((role, id), e.to_string());
                }
            }
        }
    }
    let mut problems = Vec::new();
    for u in expected {
        match (answers.get(u), malformed.get(u)) {
            (Some(d), _) => {
                let diff = mine.differences(d);
                if !diff.is_empty() {
                    problems.push(format!("{} {} differs on {}", u.0, u.1, diff.join(", ")));
                }
            }
            (None, Some(e)) => problems.push(format!("{} {} sent an unreadable config digest ({e})", u.0, u.1)),
            (None, None) => problems.push(format!(
                "{} {} did not answer the config query within {limit:?} (a binary without config agreement?)",
                u.0, u.1
            )),
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(anyhow!(
            "plant: the units do not agree on what to run, so the run was not started: {}; start every unit with the same scenario file, --seed and auvtb binary as the plant",
            problems.join("; ")
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fixed vectors of FNV-1a 64 (from its specification's test suite).
    #[test]
    fn fnv1a_matches_the_reference_vectors() {
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn differences_name_each_field() {
        let a = ConfigDigestMsg { config: "1".into(), scheme: "mpc-semi".into(), seed: 1, version: "v".into() };
        assert!(a.differences(&a).is_empty());
        let b = ConfigDigestMsg { seed: 2, scheme: "game-semi".into(), ..a.clone() };
        let d = a.differences(&b);
        assert_eq!(d.len(), 2);
        assert!(d[0].starts_with("scheme (game-semi vs the plant's mpc-semi)"), "{d:?}");
        assert!(d[1].starts_with("seed (2 vs the plant's 1)"), "{d:?}");
    }
}
