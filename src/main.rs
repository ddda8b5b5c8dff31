//! The `clothtool` command-line tool.

use std::process::ExitCode;

use clap::Parser;

mod cli;

/// Exit code after SIGINT/SIGTERM/SIGHUP (128 + SIGINT, as shells report Ctrl-C).
const INTERRUPTED: i32 = 130;

fn main() -> ExitCode {
    // An interrupted run leaves no temporary files: remove the live ones, then exit.
    // (Failing to install the handler only loses that cleanup; the next run sweeps them.)
    let _ = ctrlc::set_handler(|| {
        // The first Ctrl-C of `clothtool record` stops it, and it writes what it recorded.
        if cli::record::interrupt() {
            return;
        }
        dataset::remove_temporaries();
        eprintln!("interrupted: unfinished outputs removed");
        std::process::exit(INTERRUPTED);
    });
    let args = cli::args::Args::parse();
    match cli::run(args) {
        Ok(outcome) => outcome.exit_code(),
        Err(err) => {
            if cli::is_broken_pipe(&err) {
                return ExitCode::SUCCESS;
            }
            eprintln!("error: {err:#}");
            ExitCode::from(1)
        }
    }
}
