//! `egomocap`: egocentric whole-body motion capture from one head-mounted fisheye camera.
//!
//! Each subcommand is a thin layer over the library crates; see `egomocap --help`.
//! Exit codes: 0 success, 1 failure, 2 bad input (arguments, files, values).

mod args;
mod commands;
mod draw;
mod error;
mod io;
mod plot;
mod side_view;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("EGOMOCAP_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .init();
    // Chosen (and tried) before any network is built: a GPU that cannot start says so here.
    let run = egomocap_nets::compute::select(cli.device)
        .map_err(anyhow::Error::from)
        .and_then(|()| commands::run(cli.command));
    match run {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", error::describe(&err));
            if error::is_bad_input(&err) {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
