//! `auvtb`: the testbed's one-command launcher.

use anyhow::{Context, Result, anyhow};
use auv_agents::SchemeKind;
use auv_plant::PlantModel;
use auv_testbed::config::{DEFAULT_SCENARIO, Resolved, Scenario};
use auv_testbed::{output, runner};
use clap::{Parser, Subcommand, ValueEnum};
use nalgebra::{DMatrix, Dyn};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "auvtb", version, about = "AUV formation-control and fault-accommodation testbed")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Clone, Copy, ValueEnum)]
enum PlantArg {
    Nonlinear,
    Linear,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in-process in lockstep, print the metric table and write results/<run>/.
    Run {
        /// Scenario file (default: the embedded thesis chapter-3 scenario, configs/thesis/ch3-nominal.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Scheme, overriding the config's (see `auvtb schemes`).
        #[arg(long)]
        scheme: Option<String>,
        /// Seed of every random stream, overriding the config's.
        #[arg(long)]
        seed: Option<u64>,
        /// Plant model, overriding the config's.
        #[arg(long, value_enum)]
        plant: Option<PlantArg>,
        /// Output directory (default: results/<scenario>-<scheme>-s<seed>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print metrics.json to stdout instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Print the prediction model: A_c, B_c, A, B and the eigenvalues of A at the config's operating point.
    Model {
        /// Scenario file (default: the embedded thesis scenario).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print JSON (matrices as arrays of rows).
        #[arg(long)]
        json: bool,
    },
    /// List the available schemes.
    Schemes,
}

fn load(config: &Option<PathBuf>) -> Result<Scenario> {
    match config {
        Some(p) => Scenario::load(p).map_err(|e| anyhow!("config {}: {e}", p.display())),
        None => Scenario::parse(DEFAULT_SCENARIO).map_err(|e| anyhow!("embedded default config: {e}")),
    }
}

fn resolve(mut sc: Scenario, config: &Option<PathBuf>, scheme: Option<String>, seed: Option<u64>) -> Result<Resolved> {
    let name = config.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "embedded default".into());
    if let Some(s) = seed {
        sc.scenario.seed = s;
    }
    let kind = match scheme {
        Some(s) => Some(s.parse::<SchemeKind>().map_err(|e| anyhow!("--scheme: {e}"))?),
        None => None,
    };
    sc.resolve(kind).map_err(|e| anyhow!("config {name}: {e}"))
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn print_matrix(name: &str, m: &DMatrix<f64>) {
    println!("{name} =");
    for r in m.row_iter() {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:>14.6e}")).collect();
        println!("  [{}]", cells.join(" "));
    }
}

fn cmd_model(config: Option<PathBuf>, json: bool) -> Result<()> {
    let r = resolve(load(&config)?, &config, None, None)?;
    let d = &r.design.model;
    let dm = |m: &dyn Fn() -> DMatrix<f64>| m();
    let ac = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(6), d.ac.iter().copied()));
    let bc = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(3), d.bc.iter().copied()));
    let a = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(6), d.a.iter().copied()));
    let b = dm(&|| DMatrix::from_iterator_generic(Dyn(6), Dyn(3), d.b.iter().copied()));
    let ev = d.eigenvalues();
    let op = r.scenario.model.operating_point;
    if json {
        let doc = serde_json::json!({
            "ts": d.ts,
            "operating_point": { "psi": op.psi, "velocity": op.velocity },
            "Ac": rows(&ac), "Bc": rows(&bc), "A": rows(&a), "B": rows(&b),
            "affine": d.affine.iter().copied().collect::<Vec<f64>>(),
            "eigenvalues": ev.iter().map(|(re, im)| serde_json::json!({"re": re, "im": im})).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!("operating point: psi = {}, velocity = {:?}; Ts = {} s", op.psi, op.velocity, d.ts);
        print_matrix("Ac", &ac);
        print_matrix("Bc", &bc);
        print_matrix("A", &a);
        print_matrix("B", &b);
        println!("eigenvalues of A (|λ|):");
        for (re, im) in ev {
            println!("  {re:+.9} {im:+.9}i   ({:.9})", re.hypot(im));
        }
    }
    Ok(())
}

fn cmd_run(
    config: Option<PathBuf>,
    scheme: Option<String>,
    seed: Option<u64>,
    plant: Option<PlantArg>,
    out: Option<PathBuf>,
    json: bool,
) -> Result<bool> {
    let mut sc = load(&config)?;
    if let Some(p) = plant {
        sc.plant.model = match p {
            PlantArg::Nonlinear => PlantModel::Nonlinear,
            PlantArg::Linear => PlantModel::Linear,
        };
    }
    let r = resolve(sc, &config, scheme, seed)?;
    let result = runner::run(&r).map_err(|e| anyhow!("{e}"))?;
    let dir = out.unwrap_or_else(|| {
        let model = match r.plant.model {
            PlantModel::Nonlinear => "",
            PlantModel::Linear => "-linear",
        };
        PathBuf::from("results").join(format!("{}-{}{}-s{}", r.scenario.scenario.name, r.scheme, model, r.plant.seed))
    });
    let written = output::write_all(&dir, &r, &result).with_context(|| format!("writing {}", dir.display()))?;
    if json {
        println!("{}", output::metrics_json(&r, &result));
    } else {
        print!("{}", output::metric_table(&r, &result));
        println!("results: {} ({} files)", dir.display(), written.len());
    }
    if let Some(e) = &result.failure {
        eprintln!("error: {e} (partial results in {})", dir.display());
        return Ok(false);
    }
    Ok(true)
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            let text = e.to_string();
            let first = text.lines().next().unwrap_or("invalid arguments").trim_start_matches("error: ");
            eprintln!("error: {first} (see `auvtb --help`)");
            return ExitCode::from(2);
        }
    };
    let outcome = match cli.command.unwrap_or(Command::Run {
        config: None,
        scheme: None,
        seed: None,
        plant: None,
        out: None,
        json: false,
    }) {
        Command::Run { config, scheme, seed, plant, out, json } => cmd_run(config, scheme, seed, plant, out, json),
        Command::Model { config, json } => cmd_model(config, json).map(|()| true),
        Command::Schemes => {
            for k in SchemeKind::ALL {
                println!("{:<20} {}", k.name(), k.description());
            }
            Ok(true)
        }
    };
    match outcome {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            let msg = format!("{e:#}").replace('\n', " ");
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
    }
}
