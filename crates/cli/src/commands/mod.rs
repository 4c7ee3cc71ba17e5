//! One module per subcommand; each parses nothing itself, calls the libraries and prints. No
//! command module names another: what two commands share is in the crate's leaf modules
//! (`load`, `progress`, `report`, `resumable`, `sheet`, `curves`, `motions`, `io`).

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
mod patch_grid;
mod prior;
mod synth;
mod train;
mod undistort;
mod view;

use anyhow::Result;

use crate::args::{Command, EvalCommand, TrainCommand};

/// Runs a parsed command.
pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Demo(args) => demo::run(&args),
        Command::Camera(cmd) => camera::run(cmd),
        Command::PatchGrid(args) => patch_grid::run(&args),
        Command::Undistort(args) => undistort::run(&args),
        Command::Eval(args) => match &args.what {
            Some(EvalCommand::Body(a)) => body::eval(a),
            Some(EvalCommand::Prior(a)) => prior::eval(a),
            Some(EvalCommand::Hands(a)) => hands::eval(a),
            Some(EvalCommand::Poses(a)) => eval::eval_poses(a),
            Some(EvalCommand::Benchmark(a)) => benchmark::run(a),
            None => eval::run(&args),
        },
        Command::Mocap(cmd) => mocap::run(cmd),
        Command::Synth(args) => synth::run(args),
        Command::Train(TrainCommand::Prior(args)) => prior::train(&args),
        Command::Train(TrainCommand::HandPose(args)) => hands::train(&args),
        Command::Train(TrainCommand::HandDetector(args)) => hands::train_detector(&args),
        Command::Train(TrainCommand::CalibrateDetector(args)) => hands::calibrate_detector(&args),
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
