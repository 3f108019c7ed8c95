//! `auvtb sweep`: link-degradation (and any other) experiments as a grid of in-process runs.
//!
//! A sweep is the cartesian product of `--set KEY=V1,V2,…` axes, the schemes and the seeds, enumerated in
//! a fixed order: the first axis varies slowest, then the others, then the scheme, then the seed. A point's
//! place in that order is its index; `--shard K/N` takes the points whose index is K − 1 modulo N, so N
//! machines given the same command with K = 1..N cover the grid exactly once, and `auvtb sweep merge`
//! joins their directories into the CSV one machine would have written.
//!
//! Keys address the scenario file by its TOML path (`links.share_period`, `fdi.error`, `team.leader_gains`,
//! `control.offset_free.enabled`, …), or the link profile the scenario names with the prefix `profile.`
//! (`profile.loss.bernoulli`, `profile.max_payload`, `profile.airtime.bitrate_bps`, `profile.range_m`,
//! `profile.loss.gilbert_elliott.mean_bad_s`, …). A profile override is written as a profile file of its
//! own into the sweep's directory (`profiles/`), so every point can be re-run alone with `auvtb run`.
//!
//! This module is pure (grid, configs, rows, CSV); [`exec`] runs the grid and writes the results,
//! [`figures`] draws them.

pub mod args;
pub mod exec;
pub mod figures;

pub use args::{format_seeds, parse_seeds};

use auv_agents::SchemeKind;
use serde::{Deserialize, Serialize};

/// The key prefix that addresses the link profile instead of the scenario.
pub const PROFILE_PREFIX: &str = "profile.";

/// A sweep's input could not be used; the message names the key, value or file and the fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// A `--set` argument is malformed.
    #[error("--set {0:?}: {1}")]
    Set(String, String),
    /// A `--seeds` argument is malformed.
    #[error("--seeds {arg:?}: {why}")]
    Seeds {
        /// The argument.
        arg: String,
        /// What is wrong and the fix.
        why: String,
    },
    /// A `--shard` argument is malformed.
    #[error("--shard {0:?}: expected K/N with 1 ≤ K ≤ N, or auto (in a Slurm job array)")]
    Shard(String),
    /// `--shard auto` outside a Slurm job array, or in one it cannot divide.
    #[error("--shard auto: {0}")]
    ShardAuto(String),
    /// The base config is not valid TOML.
    #[error("base config: {0}")]
    Base(String),
    /// A point's config does not resolve.
    #[error("{point}: {message} (fix the --set values or the base config)")]
    Point {
        /// The point, as `scheme seed key=value …`.
        point: String,
        /// What the scenario or profile parser said.
        message: String,
    },
    /// A results file is not the one this sweep writes.
    #[error("{0}")]
    Results(String),
}

/// One swept key and its values, each a TOML literal (`0.1`, `[1.0, 0.0]`, `true`, `"x"`) or a bare word
/// taken as a string (`evologics-s2c-im`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Axis {
    /// Key path, e.g. `links.profile` or `profile.loss.bernoulli`.
    pub key: String,
    /// Values as given on the command line.
    pub values: Vec<String>,
}

impl Axis {
    /// Parses `KEY=V1,V2,…`; commas inside brackets, braces or quotes do not split.
    pub fn parse(arg: &str) -> Result<Self, SweepError> {
        let bad = |m: &str| SweepError::Set(arg.to_string(), m.to_string());
        let (key, values) = arg.split_once('=').ok_or_else(|| bad("expected KEY=V1,V2,…"))?;
        let key = key.trim();
        let valid = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if key.is_empty() || !key.split('.').all(valid) {
            return Err(bad("the key must be a dotted path of names, e.g. links.share_period"));
        }
        if key == "scenario.seed" {
            return Err(bad("sweep seeds with --seeds A..B"));
        }
        if key.strip_prefix(PROFILE_PREFIX).is_some_and(|k| k == "name") {
            return Err(bad("profile.name is the profile's identity: sweep links.profile to change profiles"));
        }
        let values = split_top_level(values).map_err(|m| bad(&m.to_string()))?;
        if values.is_empty() || values.iter().any(|v| v.is_empty()) {
            return Err(bad("give at least one value, none empty"));
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(d) = values.iter().find(|v| !seen.insert(v.as_str())) {
            return Err(bad(&format!("value {d} appears twice")));
        }
        Ok(Self { key: key.to_string(), values })
    }
}

/// Why a `--set` value list or a dotted key cannot be applied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SetError {
    /// A value list whose brackets or quotes do not close.
    #[error("unbalanced brackets or quotes")]
    Unbalanced,
    /// An empty dotted key.
    #[error("empty key")]
    EmptyKey,
    /// An array of tables indexed by nothing, by a non-number or past its end (`faults.0.loss` is the first
    /// fault's loss).
    #[error("{array} is an array of {len}: index it with 0 to {}{}", len.saturating_sub(1), index.as_ref().map(|i| format!(" (not {i})")).unwrap_or_default())]
    ArrayIndex {
        /// The array's key.
        array: String,
        /// The index given, if one was.
        index: Option<String>,
        /// Its length.
        len: usize,
    },
    /// A prefix of the key is a value, not a table.
    #[error("{prefix} is a {kind}, not a table")]
    NotATable {
        /// The prefix.
        prefix: String,
        /// What it is.
        kind: &'static str,
    },
}

/// Splits on commas outside `[]`, `{}` and quotes; each piece trimmed.
fn split_top_level(s: &str) -> Result<Vec<String>, SetError> {
    let (mut out, mut cur, mut depth, mut quote) = (Vec::new(), String::new(), 0i32, None::<char>);
    for c in s.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                out.push(cur.trim().to_string());
                cur.clear();
                continue;
            }
            _ => {}
        }
        if depth < 0 {
            return Err(SetError::Unbalanced);
        }
        cur.push(c);
    }
    if depth != 0 || quote.is_some() {
        return Err(SetError::Unbalanced);
    }
    out.push(cur.trim().to_string());
    Ok(out)
}

/// A value as TOML: a literal if it parses as one, otherwise the text as a string.
pub fn toml_value(text: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| toml::Value::String(text.to_string())),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

/// Sets `path` (dotted) in `table` to `value`, creating the tables on the way. Fails if a prefix of the path
/// is a value that is not a table.
pub fn set_path(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), SetError> {
    let mut names: Vec<&str> = path.split('.').collect();
    let last = names.pop().filter(|p| !p.is_empty()).ok_or(SetError::EmptyKey)?;
    let mut t = table;
    let mut parts = names.iter().enumerate();
    while let Some((i, p)) = parts.next() {
        let entry = t.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        // An array of tables is indexed by the next part: `faults.0.loss` is the first fault's loss.
        let entry = match entry {
            toml::Value::Array(items) => {
                let Some((_, idx)) = parts.next() else {
                    return Err(SetError::ArrayIndex { array: p.to_string(), index: None, len: items.len() });
                };
                let len = items.len();
                let bad = || SetError::ArrayIndex { array: p.to_string(), index: Some(idx.to_string()), len };
                let n: usize = idx.parse().map_err(|_| bad())?;
                items.get_mut(n).ok_or_else(bad)?
            }
            other => other,
        };
        t = match entry {
            toml::Value::Table(inner) => inner,
            other => {
                return Err(SetError::NotATable { prefix: names[..=i].join("."), kind: other.type_str() });
            }
        };
    }
    t.insert(last.to_string(), value);
    Ok(())
}

/// `--shard K/N`: this machine's part of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based index.
    pub k: u64,
    /// Number of shards.
    pub n: u64,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { k: 1, n: 1 };

    /// Parses `K/N`.
    pub fn parse(arg: &str) -> Result<Self, SweepError> {
        let bad = || SweepError::Shard(arg.to_string());
        let (k, n) = arg.split_once('/').ok_or_else(bad)?;
        let (k, n) = (k.trim().parse::<u64>().map_err(|_| bad())?, n.trim().parse::<u64>().map_err(|_| bad())?);
        if k == 0 || n == 0 || k > n { Err(bad()) } else { Ok(Self { k, n }) }
    }

    /// Whether the point of grid index `index` is this shard's.
    pub fn owns(&self, index: usize) -> bool {
        index as u64 % self.n == self.k - 1
    }
}

/// The grid of a sweep: what `sweep.json` records, and what two shards must agree on to merge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// The swept keys, in command-line order.
    pub axes: Vec<Axis>,
    /// The schemes.
    pub schemes: Vec<SchemeKind>,
    /// The seeds, in the order given.
    pub seeds: Vec<u64>,
}

/// One run of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Place in the grid's order.
    pub index: usize,
    /// Value of each axis (in the grid's axis order).
    pub values: Vec<String>,
    /// Scheme.
    pub scheme: SchemeKind,
    /// Seed (`scenario.seed`).
    pub seed: u64,
}

impl Point {
    /// The point as `scheme seed=S key=value …` (for messages).
    pub fn label(&self, grid: &Grid) -> String {
        let mut s = format!("{} seed={}", self.scheme, self.seed);
        for (a, v) in grid.axes.iter().zip(&self.values) {
            s.push_str(&format!(" {}={v}", a.key));
        }
        s
    }

    /// The identity a results row carries: scheme, seed and the values.
    pub fn key(&self) -> (String, u64, Vec<String>) {
        (self.scheme.name().to_string(), self.seed, self.values.clone())
    }
}

impl Grid {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product::<usize>() * self.schemes.len() * self.seeds.len()
    }

    /// Whether the grid has no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every point, in the grid's order.
    pub fn points(&self) -> Vec<Point> {
        let seeds = self.seeds.len();
        let per_combo = self.schemes.len() * seeds;
        (0..self.len())
            .map(|index| {
                let (mut combo, rest) = (index / per_combo.max(1), index % per_combo.max(1));
                let mut values = vec![String::new(); self.axes.len()];
                for (i, a) in self.axes.iter().enumerate().rev() {
                    values[i] = a.values[combo % a.values.len()].clone();
                    combo /= a.values.len();
                }
                Point { index, values, scheme: self.schemes[rest / seeds], seed: self.seeds[rest % seeds] }
            })
            .collect()
    }

    /// The CSV header: `scheme, seed`, the keys, then [`METRIC_COLUMNS`].
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["scheme".to_string(), "seed".to_string()];
        h.extend(self.axes.iter().map(|a| a.key.clone()));
        h.extend(METRIC_COLUMNS.iter().map(|s| s.to_string()));
        h
    }
}

/// The config of one point: the scenario's text, and the text of its own link profile when the point
/// overrides `profile.*` keys (the scenario's `links.profile` must then be set to where that text is
/// written: [`PointConfig::with_profile_path`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PointConfig {
    /// The scenario table (seed and scenario keys applied).
    pub scenario: toml::Table,
    /// The overridden profile, if any `profile.*` key is swept.
    pub profile: Option<String>,
}

impl PointConfig {
    /// The scenario's text with `links.profile` pointing at `path` (where [`PointConfig::profile`] was
    /// written), or as it is when the point has no profile of its own.
    pub fn with_profile_path(&self, path: Option<&str>) -> String {
        let mut t = self.scenario.clone();
        if let Some(p) = path {
            let _ = set_path(&mut t, "links.profile", toml::Value::String(p.to_string()));
        }
        toml::to_string(&t).unwrap_or_default()
    }
}

/// Builds one point's config from the base scenario: seed and every axis value applied; `profile.*` keys
/// applied to the text of the profile the (overridden) scenario names, `profile_text` giving that text.
pub fn point_config(
    base: &toml::Table,
    grid: &Grid,
    point: &Point,
    profile_text: &dyn Fn(&str) -> Result<String, crate::links::LinkError>,
) -> Result<PointConfig, SweepError> {
    let fail = |message: String| SweepError::Point { point: point.label(grid), message };
    let mut scenario = base.clone();
    set_path(&mut scenario, "scenario.seed", toml::Value::Integer(point.seed as i64))
        .map_err(|e| fail(e.to_string()))?;
    let mut profile_keys = Vec::new();
    for (a, v) in grid.axes.iter().zip(&point.values) {
        match a.key.strip_prefix(PROFILE_PREFIX) {
            Some(k) => profile_keys.push((k, v)),
            None => set_path(&mut scenario, &a.key, toml_value(v)).map_err(|m| fail(format!("{}: {m}", a.key)))?,
        }
    }
    let profile = if profile_keys.is_empty() {
        None
    } else {
        let name = scenario
            .get("links")
            .and_then(|l| l.get("profile"))
            .and_then(|p| p.as_str())
            .unwrap_or("ideal")
            .to_string();
        let text = profile_text(&name).map_err(|m| fail(format!("links.profile: {m}")))?;
        let mut t: toml::Table = toml::from_str(&text).map_err(|e| fail(format!("profile {name}: {e}")))?;
        for (k, v) in profile_keys {
            set_path(&mut t, k, toml_value(v)).map_err(|m| fail(format!("{PROFILE_PREFIX}{k}: {m}")))?;
        }
        Some(toml::to_string(&t).map_err(|e| fail(format!("profile {name}: {e}")))?)
    };
    Ok(PointConfig { scenario, profile })
}

/// The measured columns after the keys, in order.
pub const METRIC_COLUMNS: &[&str] = &[
    "status",
    "formulation",
    "j_x",
    "j_xt",
    "j_x_s",
    "j_xt_s",
    "j_u",
    "j_total",
    "t_s",
    "final_error",
    "offered",
    "delivered",
    "dropped",
    "bytes_on_air",
    "mean_delay_s",
    "fdi_decisions",
    "fdi_false_alarms",
    "fdi_delay_s",
    "fdi_error",
    "t_solve_median_s",
    "error",
];

/// The column whose value is a wall-clock time, and so differs between two runs of the same point.
pub const TIMING_COLUMN: &str = "t_solve_median_s";

/// The outcome of one point.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Scheme.
    pub scheme: String,
    /// Seed.
    pub seed: u64,
    /// Value of each axis.
    pub values: Vec<String>,
    /// The [`METRIC_COLUMNS`], formatted.
    pub metrics: Vec<String>,
}

/// The row of a point: `completed` (the run ended; `error` holds the first controller error, if any),
/// `diverged` (the plant stopped it) or `failed` (the run could not start: `error` says why);
/// `formulation` is the label of the formulation that ran (`FormulationReport::label`; empty when the
/// scenario did not resolve).
///
/// `fdi` is the run's FDI judged against its faults ([`crate::experiments::teams::fdi_outcome`]): decisions, false
/// alarms, the detection delay t_d and the estimation error Γ̂ − Γ of its first detected fault.
pub fn row_of(
    point: &Point,
    formulation: &str,
    out: Result<&auv_lockstep::runner::RunOutput, String>,
    fdi: crate::experiments::teams::FdiOutcome,
) -> Row {
    let f = |x: f64| format!("{x}");
    let opt = |x: Option<f64>| x.map(f).unwrap_or_default();
    let metrics: Vec<String> = match out {
        Err(e) => {
            let mut m = vec![String::new(); METRIC_COLUMNS.len()];
            m[0] = "failed".into();
            m[1] = formulation.to_string();
            m[METRIC_COLUMNS.len() - 1] = e;
            m
        }
        Ok(o) => {
            // A controller error holds the previous command for that step and the run goes on (a central
            // unit has no measurement before the first uplink arrives, for example): the run completed, and
            // the error column says what happened first.
            let status = if o.failure.is_some() { "diverged" } else { "completed" };
            let final_error = crate::experiments::teams::final_error(o);
            let m = o.metrics.as_ref();
            let l = o.links.as_ref().map(|l| &l.totals);
            let error = match (&o.failure, &o.first_control_error) {
                (Some(e), _) => e.to_string(),
                (None, Some(e)) => e.clone(),
                (None, None) => String::new(),
            };
            vec![
                status.to_string(),
                formulation.to_string(),
                opt(m.map(|m| m.j_x)),
                opt(m.map(|m| m.j_xt)),
                opt(m.map(|m| m.j_x_s)),
                opt(m.map(|m| m.j_xt_s)),
                opt(m.map(|m| m.j_u)),
                opt(m.map(|m| m.j_total)),
                opt(m.and_then(|m| m.t_s)),
                opt(final_error),
                l.map(|l| l.offered.to_string()).unwrap_or_default(),
                l.map(|l| l.delivered.to_string()).unwrap_or_default(),
                l.map(|l| l.dropped.total().to_string()).unwrap_or_default(),
                l.map(|l| l.bytes_on_air.to_string()).unwrap_or_default(),
                opt(l.and_then(|l| l.mean_delay_s())),
                fdi.decisions.to_string(),
                fdi.false_alarms.to_string(),
                opt(fdi.delay),
                opt(fdi.error),
                f(o.stats.t_solve_median),
                error,
            ]
        }
    };
    Row { scheme: point.scheme.name().to_string(), seed: point.seed, values: point.values.clone(), metrics }
}

impl Row {
    /// The fields in header order.
    pub fn fields(&self) -> Vec<String> {
        let mut v = vec![self.scheme.clone(), self.seed.to_string()];
        v.extend(self.values.iter().cloned());
        v.extend(self.metrics.iter().cloned());
        v
    }

    /// The value of metric `name` as a number (None if empty, unparsable or not a metric).
    pub fn metric(&self, name: &str) -> Option<f64> {
        let i = METRIC_COLUMNS.iter().position(|c| *c == name)?;
        self.metrics.get(i)?.parse().ok()
    }

    /// The status column.
    pub fn status(&self) -> &str {
        self.metrics.first().map_or("", String::as_str)
    }

    /// The identity of the point this row is for.
    pub fn key(&self) -> (String, u64, Vec<String>) {
        (self.scheme.clone(), self.seed, self.values.clone())
    }
}

/// One CSV field, quoted (RFC 4180) when it holds a comma or a quote. Line breaks become spaces, so every
/// row is one line (for grep, awk and the resume reader).
fn csv_field(s: &str) -> String {
    let s = s.replace(['\n', '\r'], " ");
    if s.contains([',', '"']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s }
}

/// One CSV line (with its line feed).
pub fn csv_line(fields: &[String]) -> String {
    let mut s = fields.iter().map(|f| csv_field(f)).collect::<Vec<_>>().join(",");
    s.push('\n');
    s
}

/// The fields of one CSV line (RFC 4180 quoting); None if a quote is left open.
pub fn parse_csv_line(line: &str) -> Option<Vec<String>> {
    let (mut out, mut cur, mut quoted, mut chars) = (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            (true, '"') => quoted = false,
            (false, '"') if cur.is_empty() => quoted = true,
            (false, ',') => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    if quoted {
        return None;
    }
    out.push(cur);
    Some(out)
}

/// The whole CSV: header, then the rows in grid order.
pub fn csv_text(grid: &Grid, rows: &[Row]) -> String {
    let mut s = csv_line(&grid.header());
    for r in rows {
        s.push_str(&csv_line(&r.fields()));
    }
    s
}

/// Reads a results CSV written for `grid`. A last line cut short (a sweep killed while writing) is left
/// out and counted in the second value; any other malformed line is an error.
pub fn read_csv(grid: &Grid, text: &str, what: &str) -> Result<(Vec<Row>, usize), SweepError> {
    let header = grid.header();
    let lines: Vec<&str> = text.lines().collect();
    let Some(first) = lines.first() else { return Ok((Vec::new(), 0)) };
    if parse_csv_line(first).as_ref() != Some(&header) {
        return Err(SweepError::Results(format!(
            "{what}: its header is not this sweep's ({}); use another --out directory or remove the file",
            header.join(",")
        )));
    }
    let (mut rows, mut cut) = (Vec::new(), 0);
    let n_keys = grid.axes.len();
    for (i, line) in lines.iter().enumerate().skip(1) {
        let fields = parse_csv_line(line).filter(|f| f.len() == header.len());
        let seed = fields.as_ref().and_then(|f| f[1].parse::<u64>().ok());
        match (fields, seed) {
            (Some(f), Some(seed)) => rows.push(Row {
                scheme: f[0].clone(),
                seed,
                values: f[2..2 + n_keys].to_vec(),
                metrics: f[2 + n_keys..].to_vec(),
            }),
            _ if i == lines.len() - 1 && !text.ends_with('\n') => cut += 1,
            _ => return Err(SweepError::Results(format!("{what}: line {} is not a row of this sweep", i + 1))),
        }
    }
    Ok((rows, cut))
}

#[cfg(test)]
mod tests;
