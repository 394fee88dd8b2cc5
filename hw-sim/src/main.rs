//! The `hw-sim` binary: fake devices for tests, demos and replay ([`cli`]).

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
