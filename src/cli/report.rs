//! `auvtb report`: a document's results reproduced (`auvtb report thesis`).

use anyhow::{Context, Result, anyhow};
use auv_plant::PlantModel;
use auv_testbed::experiments::report;
use clap::{Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum ReportCommand {
    /// Run the scenarios behind Tables 3.6–3.8 and 4.1–4.13, print ours beside the thesis's, evaluate C1–C15.
    Thesis {
        /// Plant model(s) to run on.
        #[arg(long, value_enum, default_value = "both")]
        plant: ReportPlant,
        /// Output directory for report.md and report.json.
        #[arg(long, default_value = "results/thesis")]
        out: PathBuf,
        /// Print report.json to stdout instead of the compact text.
        #[arg(long)]
        json: bool,
        /// Skip C12's FDI-error sweep (C12 is then "not evaluated").
        #[arg(long)]
        quick: bool,
        /// Worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Formulation(s) (`[control] formulation`): the thesis's, the robust one (offset-free tracking and the
        /// leader observer), or both.
        #[arg(long, value_enum, default_value = "both")]
        formulation: ReportFormulation,
    },
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ReportFormulation {
    Thesis,
    #[value(alias = "offset-free")]
    Robust,
    Both,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ReportPlant {
    Nonlinear,
    Linear,
    Both,
}

/// `auvtb report thesis`.
pub fn cmd_report(what: ReportCommand) -> Result<bool> {
    let ReportCommand::Thesis { plant, out, json, quick, threads, formulation } = what;
    if !(1..=64).contains(&threads) {
        return Err(anyhow!("--threads {threads}: give 1 to 64"));
    }
    let plants = match plant {
        ReportPlant::Nonlinear => vec![PlantModel::Nonlinear],
        ReportPlant::Linear => vec![PlantModel::Linear],
        ReportPlant::Both => vec![PlantModel::Nonlinear, PlantModel::Linear],
    };
    let formulations = match formulation {
        ReportFormulation::Thesis => vec![report::Formulation::Thesis],
        ReportFormulation::Robust => vec![report::Formulation::Robust],
        ReportFormulation::Both => report::Formulation::ALL.to_vec(),
    };
    let opts = report::ReportOptions { plants, formulations, quick, threads };
    let doc = report::build(&opts).map_err(|e| anyhow!("{e}"))?;
    let written = report::write(&out, &doc).with_context(|| format!("writing {}", out.display()))?;
    if json {
        outln!("{}", report::to_json(&doc).map_err(|e| anyhow!("{e}"))?);
    } else {
        out!("{}", report::compact(&doc));
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        outln!("report: {}", names.join(", "));
    }
    Ok(true)
}
