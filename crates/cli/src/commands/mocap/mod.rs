//! `egomocap mocap info | view | corpus`: motion files, how they look from the head-mounted
//! camera, and all of them as one corpus.

mod corpus;

use anyhow::Result;
use egomocap_geometry::OcamCalib;
use serde_json::json;

use crate::args::MocapCommand;

pub fn run(cmd: MocapCommand) -> Result<()> {
    match cmd {
        MocapCommand::Corpus { cmd } => corpus::run(cmd),
        MocapCommand::Info { motion } => {
            let m = crate::motions::load_motion_args(&motion)?;
            let body = crate::motions::body_track(&m, &motion);
            let profile = body.as_ref().map(|b| b.0.profile.to_string()).ok();
            let scale = body.as_ref().ok().map(|b| b.1);
            let unrecognised = body.as_ref().err().map(|e| e.to_string());
            let info = json!({
                "source": m.source,
                "frames": m.frames(),
                "fps": m.fps,
                "duration_s": m.duration(),
                "joints": m.names,
                "body_profile": profile,
                "scale_check": scale,
                "unrecognised": unrecognised,
            });
            println!("{}", serde_json::to_string_pretty(&info)?);
            Ok(())
        }
        MocapCommand::View {
            motion,
            out,
            frames,
            seed,
            render,
            calib,
        } => {
            let cam = match &calib {
                Some(path) => crate::load::ocam(path)?,
                None => OcamCalib::builtin_01_12(),
            };
            crate::motions::write_motion_sheet(&motion, &out, frames, seed, render, &cam)
        }
    }
}
