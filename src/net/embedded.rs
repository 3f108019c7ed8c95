//! The embedded default: an in-process Zenoh router on a free loopback port, the plant server and every
//! control unit as tasks, each over its own real Zenoh session — one command, no external daemon.

use super::plant_server::{NetStats, serve};
use super::unit::run_unit;
use super::{NetOptions, apply_defaults, open};
use crate::config::Resolved;
use crate::runner::{RunOutput, UnitDriver};
use anyhow::{Result, anyhow};

fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| anyhow!("no free loopback port: {e}"))?;
    Ok(l.local_addr().map_err(|e| anyhow!("{e}"))?.port())
}

fn config(mode: &str, endpoint: &str) -> Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let set =
        |c: &mut zenoh::Config, k: &str, v: &str| c.insert_json5(k, v).map_err(|e| anyhow!("zenoh config {k}: {e}"));
    set(&mut c, "mode", &format!("\"{mode}\""))?;
    if mode == "router" {
        set(&mut c, "listen/endpoints", &format!("[\"{endpoint}\"]"))?;
    } else {
        set(&mut c, "connect/endpoints", &format!("[\"{endpoint}\"]"))?;
    }
    apply_defaults(&mut c)?;
    Ok(c)
}

/// Runs the scenario over Zenoh inside this process.
pub async fn run(r: &Resolved, opts: &NetOptions) -> Result<(RunOutput, NetStats)> {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let router = open(config("router", &endpoint)?).await?;
    let units: Vec<UnitDriver> =
        r.scheme.build(&r.design).map_err(|e| anyhow!("{e}"))?.into_iter().map(|c| UnitDriver::new(c, r)).collect();
    let mut tasks = Vec::new();
    for driver in units {
        let session = open(config("client", &endpoint)?).await?;
        let (r2, o2) = (r.clone(), opts.clone());
        tasks.push(tokio::spawn(async move {
            let out = run_unit(&session, &r2, driver, &o2).await;
            let _ = session.close().await;
            out
        }));
    }
    let plant_session = open(config("client", &endpoint)?).await?;
    let served = serve(&plant_session, r, opts).await;
    for t in tasks {
        match t.await {
            Ok(Ok(())) => {}
            Ok(Err(e)) => tracing_note(&format!("unit: {e}")),
            Err(e) => tracing_note(&format!("unit task: {e}")),
        }
    }
    let _ = plant_session.close().await;
    let _ = router.close().await;
    served
}

fn tracing_note(msg: &str) {
    eprintln!("warning: {msg}");
}
