//! MediaPipe's hand landmark network as shipped in `models/hands-mediapipe/` (the export
//! `egomocap import mediapipe-hands` writes: a plan and float16 safetensors, which load to
//! exactly the float32 weights TFLite's DEQUANTIZE gives), embedded in this build when the
//! folder was there.

use std::path::Path;

use burn::tensor::Device;

use crate::error::TfliteError;
use crate::hand::HandLandmarkNet;

/// The repository folder the model is embedded from.
pub const FOLDER: &str = "models/hands-mediapipe";
/// The plan's file name in [`FOLDER`].
pub const PLAN_FILE: &str = "hand-landmark-full.plan.json";
/// The weights' file name in [`FOLDER`].
pub const WEIGHTS_FILE: &str = "hand-landmark-full.safetensors";

#[cfg(shipped_mediapipe_hands)]
mod embedded {
    pub const PLAN: &str =
        include_str!("../../../models/hands-mediapipe/hand-landmark-full.plan.json");
    pub const WEIGHTS: &[u8] =
        include_bytes!("../../../models/hands-mediapipe/hand-landmark-full.safetensors");
    pub const CARD: &str = include_str!("../../../models/hands-mediapipe/MODEL_CARD.md");
}

/// The embedded `(plan JSON, safetensors bytes, model card)`, if this build has them.
pub fn files() -> Option<(&'static str, &'static [u8], &'static str)> {
    #[cfg(shipped_mediapipe_hands)]
    return Some((embedded::PLAN, embedded::WEIGHTS, embedded::CARD));
    #[cfg(not(shipped_mediapipe_hands))]
    None
}

/// The embedded network on `device`; an error when this build embeds none.
pub fn hand_landmarks(device: &Device) -> Result<HandLandmarkNet, TfliteError> {
    let folder = Path::new(FOLDER);
    let Some((plan, weights, _)) = files() else {
        return Err(TfliteError::Export {
            path: folder.to_path_buf(),
            message: "this build embeds no MediaPipe hand model (the folder was missing when it \
                      was built; `egomocap import mediapipe-hands` writes it)"
                .into(),
        });
    };
    HandLandmarkNet::from_export_bytes(
        plan,
        weights.to_vec(),
        &folder.join(PLAN_FILE),
        &folder.join(WEIGHTS_FILE),
        device,
    )
}
