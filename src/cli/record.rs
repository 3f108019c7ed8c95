//! `auvtb record` and `auvtb replay`: recording a deployment live, re-publishing a recording, and the
//! byte-for-byte replay check.

use super::ScenarioArgs;
use super::net::runtime;
use anyhow::{Context, Result, anyhow};
use auv_plant::wire::keys;
use auv_plant::wire::{self, SummaryAckMsg, TeamId};
use auv_testbed::runtime::record::replay;
use auv_testbed::runtime::record::{RecordLevel, Recorder, live};
use std::collections::BTreeSet;
use std::path::PathBuf;

/// `auvtb record` arguments.
#[derive(clap::Args, Debug)]
pub struct RecordArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The MCAP file to write (written as <out>.partial and renamed when the recording ends).
    #[arg(long)]
    pub out: PathBuf,
    /// Zenoh config (JSON5); default $ZENOH_CONFIG, else a client of tcp/127.0.0.1:7447.
    #[arg(long)]
    pub zenoh: Option<PathBuf>,
    /// Team id used in every Zenoh key.
    #[arg(long, default_value = "t1")]
    pub team: String,
    /// What to record: summary or full.
    #[arg(long, value_parser = super::run::parse_level, default_value = "full")]
    pub record: RecordLevel,
    /// Stop after this many seconds even if the run has not ended.
    #[arg(long)]
    pub max_seconds: Option<f64>,
    /// Serve the run live to Foxglove (WebSocket, foxglove.websocket.v1) on ADDR [default 127.0.0.1:8765].
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = super::run::LIVE_DEFAULT, value_parser = super::run::parse_live)]
    pub live: Option<std::net::SocketAddr>,
}

/// `auvtb replay` arguments.
#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// The recording (run.mcap of a results folder, or a file of `auvtb record`).
    pub file: PathBuf,
    /// Re-publish this many times faster than recorded (`inf`: as fast as possible).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Instead of publishing: re-run the recording's scenario over the embedded Zenoh, record it the same
    /// way, and compare the two byte for byte (summaries and acknowledgements left out); exit 1 on any
    /// difference.
    #[arg(long, conflicts_with = "speed")]
    pub check: bool,
    /// Zenoh config (JSON5) to publish with; default $ZENOH_CONFIG, else a client of tcp/127.0.0.1:7447.
    #[arg(long, conflicts_with = "check")]
    pub zenoh: Option<PathBuf>,
    /// Instead of publishing: write the CAN traffic of a HIL recording into DIR as one candump log per
    /// interface (`DIR/vcan2.log`: what `canplayer -I` replays onto a bus).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["check", "zenoh", "speed"])]
    pub candump: Option<PathBuf>,
}

fn partial(out: &std::path::Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

/// `auvtb record`.
pub fn cmd_record(a: RecordArgs) -> Result<bool> {
    if a.record == RecordLevel::Off {
        return Err(anyhow!("--record off: nothing to record; give summary or full"));
    }
    if let Some(s) = a.max_seconds
        && !(s.is_finite() && s > 0.0)
    {
        return Err(anyhow!("--max-seconds {s}: give a positive number of seconds"));
    }
    let r = a.scenario.resolve()?;
    let team = TeamId::new(&a.team).map_err(|e| anyhow!("--team: {e}"))?;
    let cfg = auv_testbed::runtime::net::role_config(a.zenoh.as_deref())?;
    let tmp = partial(&a.out);
    let file = std::fs::File::create(&tmp).with_context(|| format!("--out: creating {}", tmp.display()))?;
    let rec = Recorder::new(std::io::BufWriter::new(file), &r, &team, a.record).map_err(|e| anyhow!("{e}"))?;
    let expected: BTreeSet<String> = auv_testbed::runtime::net::plant_server::expected_labels(&r).into_iter().collect();
    let (summary, ended) = runtime()?.block_on(async {
        let session = auv_testbed::runtime::net::open(cfg).await?;
        // The acknowledgements come from the recorder itself, each once it is in the file (`live::Tap`).
        let (tap, mut acks) = tokio::sync::mpsc::unbounded_channel();
        let rec = live::start_tapped(&session, &team, rec, Some(live::Tap { key: keys::summary_ack(&team), tx: tap }))
            .await?;
        let view = auv_testbed::runtime::live_view::server::start_if(&session, &r, &team, a.live).await?;
        live::confirm(&session, &team).await?;
        eprintln!("recording team {} into {}: start the plant now; Ctrl-C to stop", team.as_str(), a.out.display());
        let limit = a.max_seconds.map(std::time::Duration::from_secs_f64).unwrap_or(std::time::Duration::MAX);
        let deadline = tokio::time::Instant::now().checked_add(limit);
        let ended = loop {
            let sleep = async {
                match deadline {
                    Some(d) => tokio::time::sleep_until(d).await,
                    None => std::future::pending().await,
                }
            };
            tokio::select! {
                _ = tokio::signal::ctrl_c() => break false,
                _ = sleep => break false,
                s = acks.recv() => {
                    let Some(bytes) = s else { break false };
                    if let Ok((_, ack)) = wire::decode::<SummaryAckMsg>(&bytes, &team, Some(0))
                        && expected.iter().all(|l| ack.units.contains(l))
                    {
                        break true;
                    }
                }
            }
        };
        let (w, summary) = rec.finish().await?;
        if let Some(v) = view {
            v.finish().await;
        }
        let file = w.into_inner().map_err(|e| anyhow!("writing {}: {}", tmp.display(), e.error()))?;
        file.sync_all().with_context(|| format!("writing {}", tmp.display()))?;
        let _ = session.close().await;
        Ok::<_, anyhow::Error>((summary, ended))
    })?;
    std::fs::rename(&tmp, &a.out).with_context(|| format!("renaming {} to {}", tmp.display(), a.out.display()))?;
    let how = if ended { "the run ended" } else { "stopped before the run's end" };
    eprintln!(
        "recorded {} messages on {} topics into {} ({how}; {} repeats dropped)",
        summary.messages(),
        summary.per_topic.len(),
        a.out.display(),
        summary.repeats
    );
    Ok(true)
}

/// `auvtb replay`.
pub fn cmd_replay(a: ReplayArgs) -> Result<bool> {
    let rec = replay::read_file(&a.file).map_err(|e| anyhow!("{e}"))?;
    if a.check {
        let report = runtime()?.block_on(replay::check(&rec))?;
        for d in &report.differences {
            outln!("differs: {d}");
        }
        if report.differences.is_empty() {
            outln!(
                "replay check: {} topics, {} messages identical to a re-run of the recording's scenario",
                report.topics,
                report.messages
            );
            return Ok(true);
        }
        outln!("replay check: {} of {} topics differ", report.differences.len(), report.topics);
        return Ok(false);
    }
    if let Some(dir) = &a.candump {
        let (logs, lost) = replay::candump_logs(&rec).map_err(|e| anyhow!("{}: {e}", a.file.display()))?;
        if logs.is_empty() {
            return Err(anyhow!(
                "{}: no CAN traffic recorded (bridge/<i>/can comes from HIL runs recorded at --record full)",
                a.file.display()
            ));
        }
        std::fs::create_dir_all(dir).with_context(|| format!("--candump {}", dir.display()))?;
        for (iface, lines) in &logs {
            let path = dir.join(format!("{iface}.log"));
            let mut text = lines.join("\n");
            text.push('\n');
            auv_testbed::results::atomic::write_atomic(&path, text.as_bytes())
                .with_context(|| format!("--candump: {}", path.display()))?;
        }
        let frames: usize = logs.values().map(Vec::len).sum();
        outln!(
            "wrote {frames} frames of {} into {} ({}){}",
            logs.keys().map(|i| format!("{i}.log")).collect::<Vec<_>>().join(", "),
            dir.display(),
            a.file.display(),
            if lost > 0 { format!("; {lost} frames the bridges could not publish are missing") } else { String::new() }
        );
        return Ok(true);
    }
    if a.speed.is_nan() || a.speed <= 0.0 {
        return Err(anyhow!("--speed {}: give a positive factor (inf for as fast as possible)", a.speed));
    }
    let cfg = auv_testbed::runtime::net::role_config(a.zenoh.as_deref())?;
    let sent = runtime()?.block_on(async {
        let session = auv_testbed::runtime::net::open(cfg).await?;
        let sent = replay::publish(&session, &rec, a.speed).await?;
        let _ = session.close().await;
        Ok::<_, anyhow::Error>(sent)
    })?;
    outln!("replayed {sent} messages of {} at {}×", a.file.display(), a.speed);
    Ok(true)
}
