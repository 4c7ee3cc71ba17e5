//! One module per subcommand.

mod benchmark;
mod body;
mod camera;
mod capture;
mod demo;
mod eval;
mod export;
mod hands;
mod import_mediapipe;
mod import_official;
mod mocap;
mod models;
mod partial;
mod patch_grid;
mod prior;
mod synth;
mod train;
mod undistort;
mod view;

use anyhow::Result;

use crate::args::Command;

/// Runs a parsed command.
pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Demo(args) => demo::run(&args),
        Command::Camera(cmd) => camera::run(cmd),
        Command::PatchGrid(args) => patch_grid::run(&args),
        Command::Undistort(args) => undistort::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Mocap(cmd) => mocap::run(cmd),
        Command::Synth(args) => synth::run(args),
        Command::Train(cmd) => train::run(cmd),
        Command::Predict(crate::args::PredictCommand::Body(args)) => body::predict(&args),
        Command::Predict(crate::args::PredictCommand::WholeBody(args)) => {
            body::predict_whole_body(&args)
        }
        Command::Refine(args) => prior::refine_file(&args),
        Command::View(args) => view::run(&args),
        Command::Models(args) => models::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Capture(args) => capture::run(&args),
        Command::Import(crate::args::ImportCommand::Official(args)) => import_official::run(&args),
        Command::Import(crate::args::ImportCommand::MediapipeHands(args)) => {
            import_mediapipe::run(&args)
        }
    }
}

/// `n` and `noun`, plural unless `n` is 1: "1 sequence", "3 sequences".
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn counts_say_one_or_many() {
        assert_eq!(super::count(1, "sequence"), "1 sequence");
        assert_eq!(super::count(0, "sequence"), "0 sequences");
        assert_eq!(super::count(40, "frame"), "40 frames");
    }
}
