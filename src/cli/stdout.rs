//! The commands' standard output, written through [`outln!`] and [`out!`] instead of `println!`.
//!
//! A reader that goes away early (`auvtb gains | head -1`) ends the command the way it ends any Unix filter:
//! killed by SIGPIPE, quietly. The signal is raised here, on the failed write to stdout, and nowhere else.
//! The process keeps Rust's default of ignoring SIGPIPE, because the default disposition kills a process on
//! a write to *any* closed pipe or socket: a router or plant whose TLS or TCP peer vanished mid-write (an
//! agent killed, a vehicle out of range) died with status 141 and no word in its log, and the next vehicle
//! to connect timed out against a dead listener.

use std::fmt;
use std::io::{ErrorKind, Write};

/// Writes `args` to stdout and flushes. A closed reader ends the process by SIGPIPE; any other failure
/// (a full disk behind a redirect) ends it with one line on stderr and status 1.
pub fn write(args: fmt::Arguments<'_>) {
    let mut out = std::io::stdout().lock();
    let Err(e) = out.write_fmt(args).and_then(|()| out.flush()) else {
        return;
    };
    if e.kind() == ErrorKind::BrokenPipe {
        #[cfg(unix)]
        // SAFETY: signal(2) and raise(3) with constant arguments; the default disposition of SIGPIPE
        // terminates the process at once, which is the intent.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
            libc::raise(libc::SIGPIPE);
        }
        std::process::exit(141);
    }
    eprintln!("error: cannot write to standard output: {e} (is stdout a full disk or a closed file?)");
    std::process::exit(1);
}

/// `println!` for the commands' output: see the [module](self).
macro_rules! outln {
    () => {
        $crate::cli::stdout::write(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::cli::stdout::write(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` for the commands' output: see the [module](self).
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::stdout::write(format_args!($($arg)*))
    };
}
