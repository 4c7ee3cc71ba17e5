//! `egomocap`: egocentric whole-body motion capture from one head-mounted fisheye camera.
//!
//! Each subcommand is a thin layer over the library crates; see `egomocap --help`.
//! Exit codes: 0 success, 1 failure, 2 bad input (arguments, files, values).

mod allocator;
mod args;
mod commands;
mod error;
mod io;
mod load;
mod motions;
mod progress;
mod report;
mod resumable;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    quiet_on_closed_pipe();
    let cli = args::Cli::parse();
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("EGOMOCAP_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .init();
    allocator::keep_large_blocks();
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

/// `egomocap models | head -1`: a reader that stops early closes the pipe, and Rust's printing
/// would panic on the next line. Like other command-line tools, the process then ends quietly
/// (the default SIGPIPE action, which Rust's runtime replaces with "ignore").
fn quiet_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to its default before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
