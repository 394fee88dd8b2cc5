//! The contingency study program: pipeline, session and command-line tools.
//!
//! The binary `contingency` is a thin command-line shell over this library, so every tool can
//! be tested as a function.

pub mod adaptation;
pub mod decode;
pub mod detect;
pub mod fit_tool;
pub mod monitor_tool;
pub mod pipeline;
pub mod plots;
pub mod ports_tool;
pub mod robot_tool;
pub mod run_tool;
pub mod session;
pub mod sim_tool;
pub mod train_tool;

/// Options parsed from an empty command line: every option at its declared default, so a
/// tool's request struct and its `--help` cannot disagree on them.
pub fn option_defaults<T: clap::Args + clap::FromArgMatches>() -> T {
    let command = T::augment_args(clap::Command::new("defaults"));
    let matches = command.get_matches_from(["defaults"]);
    T::from_arg_matches(&matches).expect("every option has a default")
}
