//! The `clearbench` command line: parses arguments and calls `clearbench-tasks`, one module
//! of [`cli`] a command.
//!
//! User errors (bad files, flags, joint values) print one line and exit with code 2.

mod cli;
mod flags;

use std::process::ExitCode;

use clap::Parser;

/// clearbench: a simulated manipulation testbed for transparent objects.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: cli::Command,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => return flags::print_parse_error(&error),
    };
    match cli::run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error}");
            ExitCode::from(error.exit_code())
        }
    }
}
