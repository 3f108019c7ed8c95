//! `auvtb`: the testbed's launcher. Each command family lives in its own module under `cli/`; this file
//! only parses the command line, dispatches, and turns the outcome into one line and an exit code.

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // Like every Unix filter: end quietly when the reader of stdout goes away (`auvtb gains | head`)
    // instead of panicking on the broken pipe.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let parsed = match std::env::args_os().len() {
        // No command: the main job, `auvtb run` on the embedded default.
        1 => cli::Cli::try_parse_from(["auvtb", "run"]),
        _ => cli::Cli::try_parse(),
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
            let first = text.lines().next().unwrap_or("invalid arguments").trim_start_matches("error: ");
            eprintln!("error: {first} (see `auvtb --help`)");
            return ExitCode::from(2);
        }
    };
    let Some(command) = cli.command else {
        eprintln!("error: no command (see `auvtb --help`)");
        return ExitCode::from(2);
    };
    match cli::dispatch(command) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            let msg = format!("{e:#}").replace('\n', " ");
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
    }
}
