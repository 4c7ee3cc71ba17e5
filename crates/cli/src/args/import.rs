//! `egomocap import`: networks trained elsewhere, converted into egomocap's run folders.

use clap::Subcommand;

use super::{ImportMediapipeHandsArgs, ImportOfficialArgs};

#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// The official EgoWholeMocap checkpoints (`torch.save` files of the public
    /// implementation, read without Python): `fisheyevit.pth` becomes a body-network folder
    /// that `predict body --weights DIR` takes (docs/official-checkpoints.md).
    Official(ImportOfficialArgs),
    /// MediaPipe's hand landmark network (`hand_landmark_full.tflite`, Apache-2.0, Google),
    /// from the `mediapipe` 0.10.14 wheel or the `.tflite` itself, into a model folder: the
    /// graph's plan (JSON), its weights (float16 safetensors, exactly the float32 weights
    /// TFLite's DEQUANTIZE gives), the licence and a model card with the source's sha256
    /// (docs/mediapipe-hands.md). The export is read back and checked against the `.tflite`
    /// before the command succeeds.
    MediapipeHands(ImportMediapipeHandsArgs),
}
