//! Result files of a run, each written atomically (temporary file, then rename), so a crash never leaves a
//! half-written `metrics.json`.
//!
//! - `metrics.json`: scenario, scheme, formulation, status, the Table 3.5 measures, run statistics, thesis values;
//! - `trajectories.csv`: one row per (step, vehicle): truth, reference, command — deterministic text;
//! - `report.md`: the metric table, with the thesis's numbers beside it where the scenario has them;
//! - `*.svg`: the thesis's figure set (see [`crate::results::plots`]);
//! - `links.svg`: the link timeline, from the recording's link events ([`write_link_timeline`]).

use crate::config::Resolved;
use crate::results::thesis::{self, ThesisColumn};
use crate::runner::RunOutput;
use crate::stats::RunStats;
use auv_plant::metrics::Metrics;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Why results could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// File-system failure.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Plot failure.
    #[error(transparent)]
    Plot(#[from] crate::results::plots::PlotError),
    /// The recording could not be read back (for the link timeline).
    #[error("reading the recording back: {0}")]
    Record(#[from] crate::runtime::record::RecordError),
}

/// Writes `bytes` to `path` atomically ([`crate::results::atomic::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    crate::results::atomic::write_atomic(path, bytes)
        .map_err(|source| OutputError::Io { path: path.to_path_buf(), source })
}

/// The metrics.json document.
#[derive(Debug, Serialize)]
pub struct MetricsDoc<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// Scheme.
    pub scheme: &'a str,
    /// Seed.
    pub seed: u64,
    /// `[control] formulation` and the switches as they took effect.
    pub formulation: auv_agents::scheme::FormulationReport,
    /// "nonlinear" or "linear".
    pub plant_model: auv_plant::PlantModel,
    /// "completed" or "diverged".
    pub status: &'static str,
    /// Why the run stopped, if it did.
    pub failure: Option<String>,
    /// First controller error, if any.
    pub control_error: Option<String>,
    /// Table 3.5 measures.
    pub metrics: Option<&'a Metrics>,
    /// Run statistics.
    pub stats: &'a RunStats,
    /// The thesis's values for this scenario and scheme, when it has them.
    pub thesis: Option<ThesisJson>,
    /// "zenoh" (embedded or distributed) or "in-process-direct".
    pub transport: &'static str,
    /// Network figures of a Zenoh run.
    pub network: Option<&'a crate::runtime::net::plant_server::NetStats>,
    /// Acoustic link figures: per directed link offered / delivered / dropped by reason, bytes on air.
    pub links: Option<&'a crate::links::LinkReport>,
    /// Hardware in the loop: each vehicle's bridge and ECUs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hil: Option<&'a Vec<crate::runtime::hil::HilVehicleReport>>,
}

/// The thesis's column for a run in JSON (`null` where the thesis prints "—" or nothing).
#[derive(Debug, Serialize)]
pub struct ThesisJson {
    /// Table.
    pub table: &'static str,
    /// J_x.
    pub j_x: Option<f64>,
    /// J_x̃.
    pub j_xt: Option<f64>,
    /// J_x^s.
    pub j_x_s: Option<f64>,
    /// J_x̃^s.
    pub j_xt_s: Option<f64>,
    /// J_u.
    pub j_u: Option<f64>,
    /// J_total.
    pub j_total: Option<f64>,
    /// t_s.
    pub t_s: Option<f64>,
    /// t̃_s.
    pub t_s_formation: Option<f64>,
    /// t_solve.
    pub t_solve: Option<f64>,
    /// t_Iter.
    pub t_iter: Option<f64>,
}

impl From<Thesis> for ThesisJson {
    fn from((table, c): Thesis) -> Self {
        let [j_x, j_xt, j_x_s, j_xt_s, j_u, j_total, t_s, t_s_formation, t_solve, t_iter] = c.values;
        Self { table, j_x, j_xt, j_x_s, j_xt_s, j_u, j_total, t_s, t_s_formation, t_solve, t_iter }
    }
}

/// A thesis column with the id of its table.
type Thesis = (&'static str, &'static ThesisColumn);

fn thesis_row(r: &Resolved, out: &RunOutput) -> Option<Thesis> {
    let sc = &r.scenario.scenario;
    sc.thesis_table.as_deref().and_then(|t| thesis::column_for(&sc.name, t, out.scheme.name()))
}

/// metrics.json as a string.
pub fn metrics_json(r: &Resolved, out: &RunOutput) -> String {
    let doc = MetricsDoc {
        scenario: &r.scenario.scenario.name,
        scheme: out.scheme.name(),
        seed: r.plant.seed,
        formulation: r.design.control.formulation_report(),
        plant_model: r.plant.model,
        status: if out.failure.is_some() { "diverged" } else { "completed" },
        failure: out.failure.as_ref().map(|e| e.to_string()),
        control_error: out.first_control_error.clone(),
        metrics: out.metrics.as_ref(),
        stats: &out.stats,
        thesis: thesis_row(r, out).map(ThesisJson::from),
        transport: if out.network.is_some() { "zenoh" } else { "in-process-direct" },
        network: out.network.as_ref(),
        links: out.links.as_ref(),
        hil: out.hil.as_ref(),
    };
    serde_json::to_string_pretty(&doc).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

/// trajectories.csv as a string: `t,vehicle,<truth×6>,<reference×6>,tau_u,tau_v,tau_r`.
pub fn trajectories_csv(out: &RunOutput) -> String {
    let mut s = String::from("t,vehicle,px,py,psi,u,v,r,px_ref,py_ref,psi_ref,u_ref,v_ref,r_ref,tau_u,tau_v,tau_r\n");
    for sample in &out.recording.samples {
        for (i, id) in out.ids.iter().enumerate() {
            let _ = write!(s, "{},{}", sample.t, id);
            for v in sample.truth[i].iter().chain(sample.reference[i].iter()).chain(sample.command[i].iter()) {
                let _ = write!(s, ",{v}");
            }
            s.push('\n');
        }
    }
    s
}

fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
    }
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map(fmt_num).unwrap_or_else(|| "not settled".into())
}

/// The metric table as text rows (name, ours, thesis).
pub fn metric_rows(m: &Metrics, stats: &RunStats, th: Option<Thesis>) -> Vec<[String; 3]> {
    let t = |i: usize| th.and_then(|(_, c)| c.values[i]).map(fmt_num).unwrap_or_else(|| "—".into());
    vec![
        ["J_x".to_string(), fmt_num(m.j_x), t(0)],
        ["J_x~".into(), fmt_num(m.j_xt), t(1)],
        ["J_x^s".into(), fmt_num(m.j_x_s), t(2)],
        ["J_x~^s".into(), fmt_num(m.j_xt_s), t(3)],
        ["J_u".into(), fmt_num(m.j_u), t(4)],
        ["J_total".into(), fmt_num(m.j_total), t(5)],
        ["t_s [s]".into(), fmt_opt(m.t_s), t(6)],
        ["t~_s [s]".into(), fmt_opt(m.t_s_formation), t(7)],
        ["t_solve mean [s]".into(), format!("{:.2e}", stats.t_solve_mean), t(8)],
        ["t_Iter".into(), stats.units.riccati_iterations.to_string(), t(9)],
    ]
}

/// One line on the acoustic links. Offered = delivered + dropped + in flight (still queued, on air or being
/// decoded when the run ended), each counted per directed link.
pub fn link_line(l: &crate::links::LinkReport) -> String {
    let t = &l.totals;
    let d = &t.dropped;
    // The physical layer's reasons, only when it dropped something (the line without it stays as it was).
    let physical = if d.snr + d.interference + d.undetected > 0 {
        format!(", snr {}, interference {}, undetected {}", d.snr, d.interference, d.undetected)
    } else {
        String::new()
    };
    format!(
        "links ({}): offered {} · delivered {} · dropped {} (too large {}, queue {}, loss {}, collision {}, range {}, outage {}, half-duplex {}{physical}) · in flight at the end {} · {} B on air · largest share {} B",
        l.profile,
        t.offered,
        t.delivered,
        d.total(),
        d.too_large,
        d.queue_full,
        d.loss,
        d.collision,
        d.out_of_range,
        d.outage,
        d.half_duplex,
        t.in_flight(),
        t.bytes_on_air,
        l.largest_share_bytes
    )
}

/// The metric table for the terminal.
pub fn metric_table(r: &Resolved, out: &RunOutput) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "scenario {} · scheme {} · formulation {} · plant {:?} · seed {} · {} vehicles · {} steps",
        r.scenario.scenario.name,
        out.scheme,
        r.design.control.formulation_report().label,
        r.plant.model,
        r.plant.seed,
        out.ids.len(),
        out.stats.steps
    );
    match (&out.metrics, &out.failure) {
        (Some(m), _) => {
            let _ = writeln!(s, "window [{:.1}, {:.1}] s", m.window[0], m.window[1]);
            let _ = writeln!(s, "{:<18} {:>12} {:>12}", "measure", "this run", "thesis");
            for [a, b, c] in metric_rows(m, &out.stats, thesis_row(r, out)) {
                let _ = writeln!(s, "{a:<18} {b:>12} {c:>12}");
            }
            let _ = writeln!(
                s,
                "fallbacks {} · held commands {} · failed unit steps {} · messages {} · absent neighbour-steps {}",
                out.stats.units.fallbacks,
                out.stats.held_commands,
                out.stats.units.failed_steps,
                out.stats.units.messages_offered,
                out.stats.units.absent_neighbour_steps
            );
            if let Some(l) = &out.links {
                let _ = writeln!(s, "{}", link_line(l));
            }
        }
        (None, Some(e)) => {
            let _ = writeln!(s, "run stopped: {e}");
        }
        (None, None) => {}
    }
    s
}

/// report.md.
pub fn report_md(r: &Resolved, out: &RunOutput) -> String {
    let mut s = String::new();
    let sc = &r.scenario.scenario;
    let _ = writeln!(s, "# {} — {}\n", sc.name, out.scheme);
    if !sc.description.is_empty() {
        let _ = writeln!(s, "{}\n", sc.description);
    }
    let _ = writeln!(
        s,
        "Plant `{:?}`, seed {}, {} vehicles, T_s = {} s, {} steps, wall time {:.2} s.\n",
        r.plant.model,
        r.plant.seed,
        out.ids.len(),
        r.plant.ts,
        out.stats.steps,
        out.stats.wall_time
    );
    match (&out.metrics, &out.failure) {
        (Some(m), _) => {
            let th = thesis_row(r, out);
            let _ =
                writeln!(s, "Metrics over [{:.1}, {:.1}] s on ground truth (Table 3.5).\n", m.window[0], m.window[1]);
            let col = th.map(|(t, _)| format!("thesis (Table {t})")).unwrap_or_else(|| "thesis".into());
            let _ = writeln!(s, "| measure | this run | {col} |\n|---|---:|---:|");
            for [a, b, c] in metric_rows(m, &out.stats, th) {
                let _ = writeln!(s, "| {a} | {b} | {c} |");
            }
            let _ = writeln!(
                s,
                "\nFallbacks {}, held commands {}, failed unit steps {}, share messages offered {}, FDI deliveries {}.",
                out.stats.units.fallbacks,
                out.stats.held_commands,
                out.stats.units.failed_steps,
                out.stats.units.messages_offered,
                out.stats.units.fdi_deliveries
            );
            if let Some(l) = &out.links {
                let _ = writeln!(s, "\n{}", link_line(l));
            }
            if th.is_none() {
                let _ = writeln!(s, "\nThe thesis has no row for this scheme in this scenario.");
            }
        }
        (None, Some(e)) => {
            let _ = writeln!(s, "**The run stopped early:** {e}");
        }
        (None, None) => {}
    }
    s
}

/// Where and when a run was made: the launcher's version and git revision, the host, the start time and
/// the wall time.
pub fn manifest_json(r: &Resolved, out: &RunOutput) -> String {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_secs_f64();
    let started = now - out.stats.wall_time;
    let v = serde_json::json!({
        "auvtb": env!("CARGO_PKG_VERSION"),
        "git": option_env!("AUVTB_GIT_DESCRIBE").unwrap_or("unknown"),
        "host": hostname(),
        "started_unix_s": started,
        "started_utc": utc(started),
        "wall_time_s": out.stats.wall_time,
        "scheme": out.scheme.name(),
        "formulation": r.design.control.formulation_report().label,
        "command": std::env::args().collect::<Vec<_>>(),
    });
    serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

/// Unix seconds as an ISO 8601 UTC time (days to civil date by Howard Hinnant's algorithm).
fn utc(unix_s: f64) -> String {
    let secs = unix_s.max(0.0) as i64;
    let (days, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", sod / 3600, sod % 3600 / 60, sod % 60)
}

/// Writes every result file into `dir` (created if needed) and returns the paths.
pub fn write_all(dir: &Path, r: &Resolved, out: &RunOutput) -> Result<Vec<PathBuf>, OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io { path: dir.to_path_buf(), source })?;
    let mut written = Vec::new();
    for (name, text) in [
        ("metrics.json", metrics_json(r, out)),
        ("trajectories.csv", trajectories_csv(out)),
        ("report.md", report_md(r, out)),
        ("scenario.toml", r.scenario_toml()),
        ("manifest.json", manifest_json(r, out)),
    ] {
        let p = dir.join(name);
        write_atomic(&p, text.as_bytes())?;
        written.push(p);
    }
    let labels: Vec<String> = out.ids.iter().map(|id| vehicle_label(*id)).collect();
    if out.recording.samples.len() >= 2 {
        written.extend(crate::results::plots::write_figures(&out.recording, &labels, dir)?);
    }
    Ok(written)
}

/// A vehicle's name in the figures' legends.
fn vehicle_label(id: auv_plant::VehicleId) -> String {
    format!("AUV {id}")
}

/// Writes `links.svg` into `dir` from a run's recording (the bytes of its `run.mcap`) when the recording
/// holds the channel's link events (`link/0/events`: a distributed scheme recorded at `--record full`) and
/// they name a link; returns its path, or `None` when nothing was written.
pub fn write_link_timeline(
    dir: &Path,
    r: &Resolved,
    out: &RunOutput,
    mcap: &[u8],
) -> Result<Option<PathBuf>, OutputError> {
    use crate::results::plots::links::{StepEvents, write_links};
    let steps: Vec<StepEvents> = crate::runtime::record::replay::link_events(mcap)?
        .into_iter()
        .map(|(k, events)| StepEvents { k, events })
        .collect();
    if steps.is_empty() {
        return Ok(None);
    }
    let labels = out.ids.iter().map(|id| (id.get(), vehicle_label(*id))).collect();
    Ok(write_links(r.plant.ts, &steps, &labels, dir)?)
}
