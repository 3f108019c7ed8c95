//! `auvtb`: the testbed's launcher. Each command family lives in its own module under `cli/`; this file
//! only parses the command line, dispatches, and turns the outcome into one line and an exit code.

#[macro_use]
mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // SIGPIPE stays ignored (Rust's default): a closed stdout is handled where stdout is written
    // (cli/stdout.rs), and a socket whose peer vanished is an error to handle, never a silent death.
    // Zenoh's own diagnostics (session, transport, TLS, ACL) on stderr when RUST_LOG asks for them, e.g.
    // `RUST_LOG=zenoh=debug auvtb router ...`; silent otherwise. Never on stdout, which carries --json.
    if let Ok(filter) = tracing_subscriber::EnvFilter::try_from_default_env() {
        let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
    }
    // No command: the main job, `auvtb run` on the embedded thesis scenario, whose own scheme is the thesis's
    // semi-decentralized MPC (Table 3.6), with the thesis's numbers beside ours.
    let main_job = std::env::args_os().len() == 1;
    let parsed = match main_job {
        true => cli::Cli::try_parse_from(["auvtb", "run"]),
        false => cli::Cli::try_parse(),
    };
    let cli = match parsed {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            let text = e.to_string();
            let mut lines = text.lines();
            let mut first = lines.next().unwrap_or("invalid arguments").trim_start_matches("error: ").to_string();
            // clap lists missing arguments on the indented lines that follow: keep them on the one line.
            for l in lines.take_while(|l| l.starts_with(' ') && !l.trim().is_empty()) {
                first.push(' ');
                first.push_str(l.trim());
            }
            eprintln!("error: {first} (see `auvtb --help`)");
            return ExitCode::from(2);
        }
    };
    let Some(command) = cli.command else {
        eprintln!("error: no command (see `auvtb --help`)");
        return ExitCode::from(2);
    };
    match cli::dispatch(command) {
        Ok(true) if main_job => {
            outln!(
                "next: `auvtb report thesis` (every thesis table and claim), `auvtb run --scheme S` (`auvtb schemes`), \
                 `auvtb sweep`, the figures in results/<run>/*.svg (formation_xy.svg: the XY map; links.svg: each acoustic \
                 link's deliveries, drops and data age), and \
                 results/<run>/run.mcap in Foxglove or `auvtb replay --check`"
            );
            ExitCode::SUCCESS
        }
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            let msg = format!("{e:#}").replace('\n', " ");
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
    }
}
