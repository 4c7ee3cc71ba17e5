//! MediaPipe's hand landmark network (`hand_landmark_full.tflite` of the `mediapipe` 0.10.14
//! wheel, Apache-2.0, Google) with its four outputs named.
//!
//! Input: a 224×224 RGB crop, values in `[0, 1]`, as `[N, 3, 224, 224]`. MediaPipe feeds it a
//! square crop around the hand, rotated so the hand points up, with margin
//! (docs/mediapipe-hands.md says what the hand stage still has to do).

use std::path::Path;

use burn::tensor::{Device, Tensor};

use crate::error::TfliteError;
use crate::model::Model;
use crate::net::GraphNet;

/// Number of landmarks, in MediaPipe's order: wrist; thumb CMC, MCP, IP, tip; index MCP,
/// PIP, DIP, tip; middle, ring and little finger likewise.
pub const HAND_LANDMARKS: usize = 21;

/// The TFLite output names, in the order of [`HandLandmarks`]' fields.
pub const OUTPUT_NAMES: [&str; 4] = ["Identity", "Identity_1", "Identity_2", "Identity_3"];

/// One forward pass's results for N crops.
#[derive(Debug, Clone)]
pub struct HandLandmarks {
    /// `Identity`: `[N, 21, 3]`, x and y in crop pixels (0..224), z relative depth in the
    /// same scale with the wrist near 0, smaller nearer the camera.
    pub landmarks: Tensor<3>,
    /// `Identity_1`: `[N]`, the probability that a hand is in the crop.
    pub presence: Tensor<1>,
    /// `Identity_2`: `[N]`, the handedness score (MediaPipe labels above 0.5 as "Right",
    /// for a mirrored, selfie-view image).
    pub handedness: Tensor<1>,
    /// `Identity_3`: `[N, 21, 3]`, metric 3D landmarks in metres around the hand's centre.
    pub world_landmarks: Tensor<3>,
}

/// The landmark network.
#[derive(Debug)]
pub struct HandLandmarkNet {
    pub graph: GraphNet,
    /// Index in the graph's outputs of each of [`OUTPUT_NAMES`].
    order: [usize; 4],
}

impl HandLandmarkNet {
    /// Names the outputs of a rebuilt graph, checking it is the landmark network's.
    pub fn from_graph(graph: GraphNet) -> Result<HandLandmarkNet, String> {
        let plan = graph.plan();
        let shapes = plan.shapes()?;
        if plan.input_chw != [3, 224, 224] {
            return Err(format!("input {:?}, not [3, 224, 224]", plan.input_chw));
        }
        let mut order = [0; 4];
        for (k, name) in OUTPUT_NAMES.iter().enumerate() {
            let i = plan
                .outputs
                .iter()
                .position(|o| o.name == *name)
                .ok_or_else(|| format!("no output named {name}"))?;
            let features = shapes[plan.outputs[i].tensor].map_or(0, |s| s.features());
            let want = if k == 0 || k == 3 {
                3 * HAND_LANDMARKS
            } else {
                1
            };
            if features != want {
                return Err(format!("output {name} has {features} values, not {want}"));
            }
            order[k] = i;
        }
        Ok(HandLandmarkNet { graph, order })
    }

    /// Reads `hand_landmark_full.tflite` (or `_lite`) and rebuilds it on `device`.
    pub fn open(path: &Path, device: &Device) -> Result<HandLandmarkNet, TfliteError> {
        let model = Model::open(path)?;
        let graph = GraphNet::from_tflite(&model, device)?;
        HandLandmarkNet::from_graph(graph).map_err(|e| model.unsupported(e))
    }

    /// Reads an export written by [`GraphNet::save`].
    pub fn load(config: &Path, weights: &Path, device: &Device) -> Result<Self, TfliteError> {
        let graph = GraphNet::load(config, weights, device)?;
        HandLandmarkNet::from_graph(graph).map_err(|message| TfliteError::Export {
            path: config.to_path_buf(),
            message,
        })
    }

    /// [`HandLandmarkNet::load`] of an export held in memory; `config` and `weights` name
    /// the two parts in errors.
    pub fn from_export_bytes(
        plan_json: &str,
        weight_bytes: Vec<u8>,
        config: &Path,
        weights: &Path,
        device: &Device,
    ) -> Result<Self, TfliteError> {
        let graph = GraphNet::from_export_bytes(plan_json, weight_bytes, config, weights, device)?;
        HandLandmarkNet::from_graph(graph).map_err(|message| TfliteError::Export {
            path: config.to_path_buf(),
            message,
        })
    }

    /// Runs N crops `[N, 3, 224, 224]` (RGB in `[0, 1]`).
    pub fn forward(&self, crops: Tensor<4>) -> Result<HandLandmarks, TfliteError> {
        let mut out: Vec<Option<Tensor<2>>> =
            self.graph.forward(crops)?.into_iter().map(Some).collect();
        // `order` holds four distinct indices of existing outputs (checked in `from_graph`).
        let mut take = |k: usize| out[self.order[k]].take().expect("checked output order");
        let (l, p, h, w) = (take(0), take(1), take(2), take(3));
        let n = l.dims()[0];
        Ok(HandLandmarks {
            landmarks: l.reshape([n, HAND_LANDMARKS, 3]),
            presence: p.reshape([n]),
            handedness: h.reshape([n]),
            world_landmarks: w.reshape([n, HAND_LANDMARKS, 3]),
        })
    }
}
