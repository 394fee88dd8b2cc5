//! The `contingency` command line (`contingency::cli`).

use clap::Parser;
use contingency::cli::{Cli, Command};
use std::process::ExitCode;

fn main() -> ExitCode {
    let command = Cli::parse()
        .command
        .unwrap_or_else(|| Command::Run(Default::default()));
    command.exec()
}
