//! The `bempd` binary: parse → execute → exit code.
//! 0 success, 1 failure, 2 bad input, 3 diverged, 130 interrupted.

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use bempd::cli::{execute, Cli, Outcome};
use bempd::error::Error;
use clap::Parser;

static STOP: AtomicBool = AtomicBool::new(false);

fn exit_code(e: &Error) -> u8 {
    match e {
        Error::Input(_) => 2,
        Error::Diverged { .. } => 3,
        Error::Interrupted { .. } => 130,
        _ => 1,
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    // Ctrl-C stops the time loop cleanly; the history so far is written.
    let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::Relaxed));
    match execute(cli, &STOP) {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Stopped(e)) => {
            eprintln!("bempd: {e} (outputs written up to there)");
            ExitCode::from(exit_code(&e))
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(exit_code(&e))
        }
    }
}
