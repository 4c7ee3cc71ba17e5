//! `egomocap import mediapipe-hands`: MediaPipe's hand landmark network into egomocap's format.

use std::path::PathBuf;

use clap::Args;

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["wheel", "tflite"])))]
pub struct ImportMediapipeHandsArgs {
    /// The `mediapipe` wheel (`pip download mediapipe==0.10.14 --no-deps`): the model is read
    /// from `mediapipe/modules/hand_landmark/hand_landmark_full.tflite` inside it and the
    /// licence from its `*.dist-info/LICENSE`.
    #[arg(long, value_name = "mediapipe-0.10.14-….whl")]
    pub wheel: Option<PathBuf>,
    /// The `.tflite` file itself (the licence written is the wheel's Apache-2.0 text as built
    /// into this binary).
    #[arg(long, value_name = "hand_landmark_full.tflite")]
    pub tflite: Option<PathBuf>,
    /// The model folder to write (created; files in it of the same names are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}
