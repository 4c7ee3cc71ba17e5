//! The hands stage (reference-method §4.2–4.6): the detector's 2D keypoints and in-view flags
//! on the 256² input, an undistorted tangent-plane crop around each hand (box = keypoints'
//! bounding square enlarged 1.3, §4.3), the 3D hand-pose network on the crops (left crops
//! mirrored, their x negated back, §4.5), the joints rotated by the crop frame
//! `R = [right | down | ray]` into the camera frame and attached at the body's wrists (§4.6:
//! left = body joint 6, right = 3). Optionally ([`HandStage::with_recrop`]) a second pass cuts
//! each hand again on a box between the detected one and the first pass's hand projected into
//! the image.
//!
//! Crops are sampled from the calibrated-size image when the caller has it (the reference's
//! `img_original`), else from the 256² network input itself, through the same crop rays.

use burn::tensor::{Tensor, TensorData};
use egomocap_geometry::preprocess::Preprocess;
use egomocap_geometry::sampling::{rgb_samples_to_image, BilinearPlan};
use egomocap_geometry::{HandBox, HandCrop, OcamCalib, Pixel, HAND_BOX_ENLARGE};
use egomocap_nets::config::INPUT_SIDE;
use egomocap_nets::hands::crops::{mirror_columns, normalise};
use egomocap_nets::hands::detector::DETECTOR_KEYPOINTS;
use egomocap_nets::hands::detector_train::input_normaliser;
use egomocap_nets::hands::in_view_calibration::sigmoid;
use egomocap_nets::hands::model::{HandDetectorModel, HandPoseModel};
use egomocap_nets::hands::{
    HandDetectorConfig, HandDetectorNet, HandPoseConfig, HandPoseNet, HAND_JOINTS,
};
use egomocap_skeleton::Joint;
use egomocap_tflite::HandLandmarkNet;
use image::RgbImage;
use nalgebra::Matrix3;
use rayon::prelude::*;

/// Body joints the hands attach to (mo2cap2 order, §4.6): `[left wrist, right wrist]`.
pub const WRISTS: [usize; 2] = [6, 3];

/// The enlargement of the projected hands' boxes in the second hand-pose pass
/// ([`HandStage::with_recrop`]) that the command line uses by default: chosen on the tuning
/// set among 1.3, 1.5, 1.7 and 2.0 (docs/hands.md).
pub const DEFAULT_HAND_RECROP: f64 = 1.5;

/// Where the in-view probability comes from unless [`HandStage::with_in_view`] says otherwise:
/// the hand-pose network's presence head on the crop (the detector's flag where the network
/// has no such head), chosen on the tuning set among the three sources (docs/hands.md).
pub const DEFAULT_IN_VIEW: InViewSource = InViewSource::Crop;

/// Index of the left hand in every `[_; 2]` of this module; the right is 1.
pub const LEFT: usize = 0;

/// Where the crops are sampled from.
#[derive(Debug, Clone, Copy)]
pub enum CropSource<'a> {
    /// The 256² network inputs themselves.
    Input,
    /// Calibrated-size images (1280×1024 for the 01_12 camera), one per input, disc-masked.
    Calibrated(&'a [RgbImage]),
}

/// Why the hands stage could not run.
#[derive(Debug, thiserror::Error)]
pub enum HandsError {
    #[error("{0}")]
    Input(String),
}

/// One hand of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct HandPrediction {
    /// The detector's 21 keypoints, calibrated pixels.
    pub keypoints: [Pixel; HAND_JOINTS],
    /// Their heatmap spread, calibrated pixels.
    pub keypoint_spread_px: [f32; HAND_JOINTS],
    /// Probability that the hand is in view, from the evidence [`HandStage::with_in_view`]
    /// chose.
    pub in_view: f32,
    /// The detector's in-view probability.
    pub in_view_detector: f32,
    /// The hand-pose network's presence head on the crop, where it has one and the hand a crop
    /// (MediaPipe's: its hand presence).
    pub in_view_crop: Option<f32>,
    /// MediaPipe's landmark network only: the probability that the crop shows the side asked
    /// for (left or right), from its handedness output ([`crate::hands_mediapipe`]).
    pub handedness: Option<f32>,
    /// The crop's box and frame (`None` when the keypoints gave no usable box).
    pub crop: Option<CropFrame>,
    /// Joints relative to the wrist in the camera frame's axes, metres (rotated, not attached).
    pub local: [Joint; HAND_JOINTS],
    /// Absolute camera-frame joints, metres: `local` attached at the body's wrist.
    pub joints: [Joint; HAND_JOINTS],
    /// Per-joint uncertainty in [0, 1]: the hand-pose softmax spread over that of a flat
    /// softmax, raised to `1 − in_view` when the detector doubts the hand is visible; 1 without
    /// a crop.
    pub uncertainty: [f32; HAND_JOINTS],
}

/// Where a hand's in-view probability comes from ([`HandStage::with_in_view`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InViewSource {
    /// The detector's flag, from the whole 256² input.
    Detector,
    /// The hand-pose network's presence head, from the hand's crop (the detector's where the
    /// network has no presence head or the hand no crop).
    Crop,
    /// The mean of both probabilities (the detector's alone where the crop gives none).
    Mean,
}

impl InViewSource {
    /// Every source, in the order the command line lists them.
    pub const ALL: [InViewSource; 3] = [Self::Detector, Self::Crop, Self::Mean];

    /// The source's name on the command line: `detector`, `crop` or `mean`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Detector => "detector",
            Self::Crop => "crop",
            Self::Mean => "mean",
        }
    }

    /// The source named `name` ([`InViewSource::name`]).
    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| format!("in-view source {name:?}: choose detector, crop or mean"))
    }

    /// The in-view probability from the detector's and the crop's.
    pub fn combine(self, detector: f32, crop: Option<f32>) -> f32 {
        match (self, crop) {
            (Self::Detector, _) | (_, None) => detector,
            (Self::Crop, Some(c)) => c,
            (Self::Mean, Some(c)) => 0.5 * (detector + c),
        }
    }
}

/// The average of a frame's detection `d` and the detection `m` of its mirror image (reflected
/// about the column `cx`, calibrated pixels): the mirror's left hand is the frame's right, its
/// keypoints reflected back (`u ↦ 2·cx − u`).
fn average_with_mirror(d: &Detection, m: &Detection, cx: f64) -> Detection {
    let other = |h: usize| 1 - h;
    Detection {
        keypoints: std::array::from_fn(|h| {
            std::array::from_fn(|j| {
                let (a, b) = (d.keypoints[h][j], m.keypoints[other(h)][j]);
                Pixel::new((a.x + 2.0 * cx - b.x) / 2.0, (a.y + b.y) / 2.0)
            })
        }),
        spread_px: std::array::from_fn(|h| {
            std::array::from_fn(|j| (d.spread_px[h][j] + m.spread_px[other(h)][j]) / 2.0)
        }),
        in_view: std::array::from_fn(|h| (d.in_view[h] + m.in_view[other(h)]) / 2.0),
    }
}

/// The geometry of one crop.
#[derive(Debug, Clone, PartialEq)]
pub struct CropFrame {
    pub hand_box: HandBox,
    /// Crop frame → camera frame, columns `[right | down | ray]`.
    pub rotation: Matrix3<f64>,
    /// Half-extent of the crop on the tangent plane (unit-sphere units).
    pub half_extent: f64,
}

/// The detector and hand-pose networks with the camera they run for.
pub struct HandStage {
    pub detector: HandDetectorModel,
    pub pose: HandPoseModel,
    camera: OcamCalib,
    preprocess: Preprocess,
    /// Set by [`HandStage::with_flip_test`]: how to sample each input's mirror image.
    flip: Option<BilinearPlan>,
    /// Side of a hand's crop box over the larger side of its keypoints' bounding box.
    box_enlarge: f64,
    /// Set by [`HandStage::with_turn_test`]: extra turns of each crop about its ray, radians.
    turns: Vec<f64>,
    /// Set by [`HandStage::with_recrop`]: the enlargement of the first pass's projected hands,
    /// whose boxes are blended with the detector's for the second pass; `None`: one pass.
    recrop: Option<f64>,
    /// Set by [`HandStage::with_in_view`].
    in_view_source: InViewSource,
    /// Set by [`HandStage::with_crops_from_input`]: cut every crop from the 256² input, even
    /// where the calibrated frames are given.
    crops_from_input: bool,
    /// Set by [`HandStage::with_mediapipe`]: MediaPipe's landmark network in place of `pose`.
    landmarks: Option<HandLandmarkNet>,
}

/// The detector's output for one frame.
#[derive(Debug, Clone, PartialEq)]
struct Detection {
    keypoints: [[Pixel; HAND_JOINTS]; 2],
    spread_px: [[f32; HAND_JOINTS]; 2],
    in_view: [f32; 2],
}

impl HandStage {
    /// The stage for the built-in 01_12 camera and the reference preprocessing.
    pub fn new(detector: HandDetectorModel, pose: HandPoseModel) -> Self {
        let box_enlarge = detector.config.box_enlarge.unwrap_or(HAND_BOX_ENLARGE);
        HandStage {
            detector,
            pose,
            camera: OcamCalib::builtin_01_12(),
            preprocess: Preprocess::default(),
            flip: None,
            box_enlarge,
            turns: Vec::new(),
            recrop: None,
            in_view_source: DEFAULT_IN_VIEW,
            crops_from_input: false,
            landmarks: None,
        }
    }

    /// Runs MediaPipe's hand landmark network instead of the hand-pose network
    /// ([`crate::hands_mediapipe`]): its upright crops cut around the detector's keypoints,
    /// its world landmarks turned into the camera frame at the body's wrists, its presence as
    /// the crop's in-view evidence. With [`HandStage::with_recrop`] (any factor) the second
    /// pass cuts each crop from the first pass's own landmarks, as MediaPipe's tracking does
    /// from the previous frame's; the turn test does not apply.
    pub fn with_mediapipe(mut self, net: HandLandmarkNet) -> Self {
        self.landmarks = Some(net);
        self
    }

    /// Whether the stage runs MediaPipe's landmark network ([`HandStage::with_mediapipe`]).
    pub fn uses_mediapipe(&self) -> bool {
        self.landmarks.is_some()
    }

    /// Cut the hand crops from the 256² network inputs even where [`CropSource::Calibrated`]
    /// frames are given (off: from the frames, as the original). The shipped hand-pose
    /// network learned on crops cut from 256² renders, which are blurrier than crops of the
    /// full frame, and scores better on such crops (docs/hands.md, "Crops from the full
    /// frame"); the command line turns this on by default.
    pub fn with_crops_from_input(mut self, on: bool) -> Self {
        self.crops_from_input = on;
        self
    }

    /// See [`HandStage::with_crops_from_input`].
    pub fn crops_from_input(&self) -> bool {
        self.crops_from_input
    }

    /// Where this stage cuts the crops of inputs that come with `calibrated` frames (or
    /// without): the frames, unless [`HandStage::with_crops_from_input`] says the input.
    pub fn crop_source<'a>(&self, calibrated: Option<&'a [RgbImage]>) -> CropSource<'a> {
        match calibrated {
            Some(c) if !self.crops_from_input => CropSource::Calibrated(c),
            _ => CropSource::Input,
        }
    }

    /// Where the hands' in-view probabilities come from (default: [`DEFAULT_IN_VIEW`]).
    pub fn with_in_view(mut self, source: InViewSource) -> Self {
        self.in_view_source = source;
        self
    }

    /// See [`HandStage::with_in_view`].
    pub fn in_view_source(&self) -> InViewSource {
        self.in_view_source
    }

    /// The same networks for frames of another camera, calibrated at 1280×1024 (see
    /// `egomocap_nets::predict::check_network_camera`): the hand crops' tangent planes are
    /// then built with its rays.
    pub fn with_camera(mut self, camera: OcamCalib) -> Result<Self, String> {
        egomocap_nets::predict::check_network_camera(&camera)?;
        self.camera = camera;
        if self.flip.is_some() {
            self.flip = Some(self.mirror_plan());
        }
        Ok(self)
    }

    /// Test-time flip averaging of the detector: each input is also detected as its mirror
    /// image — reflected about the vertical line through the principal point, which for the
    /// radially symmetric OCamCalib lens is exactly the image of the world mirrored (x → −x),
    /// unlike a flip about the image's centre line (25 px away for the 01_12 camera) — its
    /// left and right hands swapped and reflected back, and the keypoints, their spreads and
    /// the in-view probabilities averaged with the plain detection's. Twice the detector's
    /// compute; the hand-pose network runs once.
    pub fn with_flip_test(mut self, on: bool) -> Self {
        self.flip = on.then(|| self.mirror_plan());
        self
    }

    /// The crop box of detected keypoints: `factor` × the larger side of their bounding box
    /// (by default the detector's `box_enlarge`, else the original's 1.3, [`HAND_BOX_ENLARGE`]). The detector's keypoints of a
    /// hand it sees poorly huddle together (docs/hands.md), so its boxes come out smaller than
    /// the true keypoints' box; a larger factor makes up for it. Oracle keypoints keep 1.3.
    pub fn with_box_enlarge(mut self, factor: f64) -> Result<Self, String> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(format!(
                "box enlargement {factor}: must be a positive number"
            ));
        }
        self.box_enlarge = factor;
        Ok(self)
    }

    /// Test-time turn averaging of the hand-pose network: each crop is also cut with its
    /// tangent frame turned by ±`degrees` about its central ray — exactly the view of a camera
    /// rolled about that ray, so each turned crop's joints come back through its own frame —
    /// and the three predictions are averaged in the camera frame, as are their spreads. Three
    /// times the hand-pose network's compute; 0 turns it off.
    pub fn with_turn_test(mut self, degrees: f64) -> Result<Self, String> {
        if !(degrees.is_finite() && (0.0..=90.0).contains(&degrees)) {
            return Err(format!("turn {degrees}°: must be between 0 and 90"));
        }
        let a = degrees.to_radians();
        self.turns = if a > 0.0 { vec![a, -a] } else { Vec::new() };
        Ok(self)
    }

    /// A second pass of the hand-pose network: the first pass's hand — its wrist-relative
    /// joints attached at the body's wrist — is projected into the image, the bounding square
    /// of those 21 pixels × `factor` is blended with the detector's box ([`blend_boxes`]),
    /// and the network runs again on that crop. The detector's keypoints of a hand it sees
    /// poorly huddle (docs/hands.md), while the projected hand has a whole hand's size at the
    /// body's wrist distance but carries the body's wrist error; the two boxes' errors are
    /// partly independent. Twice the hand-pose network's compute; oracle keypoints keep one
    /// pass. `None` turns it off.
    pub fn with_recrop(mut self, factor: Option<f64>) -> Result<Self, String> {
        if let Some(f) = factor {
            if !(f.is_finite() && f > 0.0) {
                return Err(format!(
                    "re-crop enlargement {f}: must be a positive number"
                ));
            }
        }
        self.recrop = factor;
        Ok(self)
    }

    /// The enlargement of [`HandStage::with_recrop`]'s second pass (`None`: one pass).
    pub fn recrop(&self) -> Option<f64> {
        self.recrop
    }

    /// The box of a hand's joints (camera frame, metres) projected into the image, `factor`
    /// × their bounding square; joints outside the lens model are left out.
    fn projected_box(&self, joints: &[Joint; HAND_JOINTS], factor: f64) -> Option<HandBox> {
        use egomocap_geometry::FisheyeCamera;
        let px: Vec<Pixel> = joints
            .iter()
            .filter_map(|j| self.camera.project(*j).ok())
            .collect();
        HandBox::from_keypoints(&px, factor)
    }

    /// The turn of [`HandStage::with_turn_test`], degrees (0 = off).
    pub fn turn_test(&self) -> f64 {
        self.turns.first().map_or(0.0, |a| a.to_degrees())
    }

    /// Input pixel (x, y) of the mirror image reads (2·x₀ − x, y), x₀ the principal point's
    /// input column; the disc mask is applied again by the normaliser.
    fn mirror_plan(&self) -> BilinearPlan {
        let x0 = self.mirror_axis_input();
        let side = INPUT_SIDE;
        let points: Vec<Pixel> = (0..side * side)
            .map(|i| Pixel::new(2.0 * x0 - (i % side) as f64, (i / side) as f64))
            .collect();
        BilinearPlan::new(&points, side, side)
    }

    /// The principal point's column in input pixels.
    fn mirror_axis_input(&self) -> f64 {
        let t = self.preprocess.input_transform();
        t.forward(self.camera.principal_point()).x
    }

    /// Crop box side over the larger side of the detected keypoints' bounding box.
    pub fn box_enlarge(&self) -> f64 {
        self.box_enlarge
    }

    /// The camera the stage cuts crops for.
    pub fn camera(&self) -> &OcamCalib {
        &self.camera
    }

    /// A stage with freshly initialised (untrained) networks of two configurations: for tests
    /// and speed measurements, whose results do not depend on the weights.
    pub fn untrained(detector: &HandDetectorConfig, pose: &HandPoseConfig) -> Self {
        let device = egomocap_nets::compute::device();
        HandStage::new(
            HandDetectorModel {
                net: HandDetectorNet::new(detector, &device),
                config: detector.clone(),
                device: device.clone(),
            },
            HandPoseModel {
                net: HandPoseNet::new(pose, &device),
                config: pose.clone(),
                device,
            },
        )
    }

    fn detect(&self, inputs: &[RgbImage]) -> Vec<Detection> {
        let plain = self.detect_once(inputs);
        let Some(plan) = &self.flip else {
            return plain;
        };
        let side = INPUT_SIDE as u32;
        let mirrored: Vec<RgbImage> = inputs
            .par_iter()
            .map(|img| rgb_samples_to_image(&plan.sample_rgb(img), side, side))
            .collect();
        let cx = self.camera.principal_point().x;
        plain
            .iter()
            .zip(&self.detect_once(&mirrored))
            .map(|(d, m)| average_with_mirror(d, m, cx))
            .collect()
    }

    fn detect_once(&self, inputs: &[RgbImage]) -> Vec<Detection> {
        let norm = input_normaliser();
        let planar: Vec<f32> = inputs
            .par_iter()
            .flat_map_iter(|img| norm.normalise(img, None))
            .collect();
        let b = inputs.len();
        let x = Tensor::<4>::from_data(
            TensorData::new(planar, [b, 3, INPUT_SIDE, INPUT_SIDE]),
            &self.detector.device,
        );
        let out = self.detector.net.forward(x);
        let logits = out
            .in_view_logits
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32");
        let p = self.detector.config.in_view_probabilities(&logits);
        let kp = out.keypoints.into_data().try_to_vec::<f32>().expect("f32");
        let spread = out.spread.into_data().try_to_vec::<f32>().expect("f32");
        let to_calibrated = self.preprocess.input_transform();
        let px_per_input = f64::from(self.preprocess.crop_side) / f64::from(INPUT_SIDE as u32);
        (0..b)
            .map(|i| {
                let k = |h: usize, j: usize| i * DETECTOR_KEYPOINTS + h * HAND_JOINTS + j;
                Detection {
                    keypoints: std::array::from_fn(|h| {
                        std::array::from_fn(|j| {
                            let q = k(h, j);
                            to_calibrated
                                .inverse(Pixel::new(f64::from(kp[2 * q]), f64::from(kp[2 * q + 1])))
                        })
                    }),
                    spread_px: std::array::from_fn(|h| {
                        std::array::from_fn(|j| (f64::from(spread[k(h, j)]) * px_per_input) as f32)
                    }),
                    in_view: [p[2 * i], p[2 * i + 1]],
                }
            })
            .collect()
    }

    /// The crop of a box as RGB8, sampled from `source` (the 256² input or a calibrated image).
    pub fn crop_pixels(&self, crop: &HandCrop, source: &RgbImage, from_input: bool) -> Vec<u8> {
        let t = self.preprocess.input_transform();
        crop.sample(source, from_input.then_some(&t))
    }

    /// Runs the stage on B 256² inputs; `wrists[i]` are frame i's body wrists `[left, right]`
    /// (camera frame, metres).
    pub fn run(
        &self,
        inputs: &[RgbImage],
        source: CropSource,
        wrists: &[[Joint; 2]],
    ) -> Result<Vec<[HandPrediction; 2]>, HandsError> {
        self.run_with(inputs, source, wrists, None)
    }

    /// [`HandStage::run`] with the detector's keypoints replaced by `keypoints[i]` (calibrated
    /// pixels, `[left, right]`) and its in-view flags by 1: an oracle detector, which separates
    /// the crops' and the hand-pose network's error from the detection's.
    pub fn run_with_keypoints(
        &self,
        inputs: &[RgbImage],
        source: CropSource,
        wrists: &[[Joint; 2]],
        keypoints: &[[[Pixel; HAND_JOINTS]; 2]],
    ) -> Result<Vec<[HandPrediction; 2]>, HandsError> {
        if keypoints.len() != inputs.len() {
            return Err(HandsError::Input(format!(
                "{} frames but keypoints for {}",
                inputs.len(),
                keypoints.len()
            )));
        }
        self.run_with(inputs, source, wrists, Some(keypoints))
    }

    fn run_with(
        &self,
        inputs: &[RgbImage],
        source: CropSource,
        wrists: &[[Joint; 2]],
        oracle: Option<&[[[Pixel; HAND_JOINTS]; 2]]>,
    ) -> Result<Vec<[HandPrediction; 2]>, HandsError> {
        if wrists.len() != inputs.len() {
            return Err(HandsError::Input(format!(
                "{} frames but {} pairs of wrists",
                inputs.len(),
                wrists.len()
            )));
        }
        if let Some(img) = inputs
            .iter()
            .find(|i| i.dimensions() != (INPUT_SIDE as u32, INPUT_SIDE as u32))
        {
            return Err(HandsError::Input(format!(
                "a {}×{} image where the hands stage needs the 256² network input",
                img.width(),
                img.height()
            )));
        }
        if let CropSource::Calibrated(c) = source {
            if c.len() != inputs.len() {
                return Err(HandsError::Input(format!(
                    "{} calibrated images for {} inputs",
                    c.len(),
                    inputs.len()
                )));
            }
        }
        if inputs.is_empty() {
            return Ok(Vec::new());
        }
        let source = match source {
            CropSource::Calibrated(c) => self.crop_source(Some(c)),
            CropSource::Input => CropSource::Input,
        };
        let detections = match oracle {
            None => self.detect(inputs),
            Some(k) => k
                .iter()
                .map(|k| Detection {
                    keypoints: *k,
                    spread_px: [[0.0; HAND_JOINTS]; 2],
                    in_view: [1.0; 2],
                })
                .collect(),
        };
        let enlarge = if oracle.is_some() {
            HAND_BOX_ENLARGE
        } else {
            self.box_enlarge
        };
        if let Some(net) = &self.landmarks {
            let keypoints: Vec<_> = detections.iter().map(|d| d.keypoints).collect();
            let (first, landmarks) =
                self.predict_mediapipe(net, inputs, source, wrists, &detections, &keypoints);
            if self.recrop.is_none() || oracle.is_some() {
                return Ok(first);
            }
            // A hand whose first crop gave no landmarks in the lens model keeps its keypoints.
            let again: Vec<[[Pixel; HAND_JOINTS]; 2]> = keypoints
                .iter()
                .zip(&landmarks)
                .map(|(k, l)| std::array::from_fn(|h| l[h].unwrap_or(k[h])))
                .collect();
            return Ok(self
                .predict_mediapipe(net, inputs, source, wrists, &detections, &again)
                .0);
        }
        let boxes: Vec<Option<HandBox>> = (0..inputs.len() * 2)
            .map(|q| HandBox::from_keypoints(&detections[q / 2].keypoints[q % 2], enlarge))
            .collect();
        let first = self.predict(inputs, source, wrists, &detections, &boxes);
        let Some(factor) = self.recrop.filter(|_| oracle.is_none()) else {
            return Ok(first);
        };
        // A hand whose projection gives no box keeps its first crop.
        let boxes: Vec<Option<HandBox>> = first
            .iter()
            .flatten()
            .zip(&boxes)
            .map(|(p, detected)| {
                let projected = p
                    .crop
                    .as_ref()
                    .and_then(|_| self.projected_box(&p.joints, factor));
                match (projected, detected) {
                    (Some(a), Some(b)) => Some(blend_boxes(&a, b)),
                    _ => *detected,
                }
            })
            .collect();
        Ok(self.predict(inputs, source, wrists, &detections, &boxes))
    }

    /// The crops of `boxes[2·frame + hand]` (none where `None`), the hand-pose network on them
    /// and the hands in the camera frame at the body's wrists.
    fn predict(
        &self,
        inputs: &[RgbImage],
        source: CropSource,
        wrists: &[[Joint; 2]],
        detections: &[Detection],
        boxes: &[Option<HandBox>],
    ) -> Vec<[HandPrediction; 2]> {
        let side = self.pose.config.crop;
        // Per (frame, hand): the box and its crops — the plain one first, then one per turn —
        // with their normalised pixels; none when the keypoints gave no usable box.
        type Cut = (HandCrop, Vec<f32>);
        let crops: Vec<Option<(HandBox, Vec<Cut>)>> = (0..inputs.len() * 2)
            .into_par_iter()
            .map(|q| {
                let (i, h) = (q / 2, q % 2);
                let hand_box = boxes[q]?;
                let plain = HandCrop::new(&self.camera, &hand_box, side).ok()?;
                // A turned crop that leaves the camera's model is skipped, not the hand.
                let turned = self
                    .turns
                    .iter()
                    .filter_map(|&a| plain.turned(&self.camera, a).ok());
                let cuts: Vec<HandCrop> = std::iter::once(plain.clone()).chain(turned).collect();
                let cuts = cuts
                    .into_iter()
                    .map(|crop| {
                        let mut px = match source {
                            CropSource::Input => self.crop_pixels(&crop, &inputs[i], true),
                            CropSource::Calibrated(c) => self.crop_pixels(&crop, &c[i], false),
                        };
                        if h == LEFT {
                            px = mirror_columns(&px, side);
                        }
                        let x = normalise(&px, None);
                        (crop, x)
                    })
                    .collect();
                Some((hand_box, cuts))
            })
            .collect();
        // (frame·2 + hand, cut) of every crop the network sees.
        let jobs: Vec<(usize, usize)> = (0..crops.len())
            .flat_map(|q| {
                let n = crops[q].as_ref().map_or(0, |(_, c)| c.len());
                (0..n).map(move |k| (q, k))
            })
            .collect();
        let mut local = vec![[Joint::zeros(); HAND_JOINTS]; crops.len()];
        let mut spread = vec![[f32::INFINITY; HAND_JOINTS]; crops.len()];
        let mut presence: Vec<Option<f32>> = vec![None; crops.len()];
        if !jobs.is_empty() {
            let cut = |q: usize, k: usize| &crops[q].as_ref().expect("listed").1[k];
            let x: Vec<f32> = jobs
                .iter()
                .flat_map(|&(q, k)| cut(q, k).1.iter().copied())
                .collect();
            let x = Tensor::<4>::from_data(
                TensorData::new(x, [jobs.len(), 3, side, side]),
                &self.pose.device,
            );
            let h: Vec<f32> = jobs
                .iter()
                .map(|&(q, k)| cut(q, k).0.half_extent as f32)
                .collect();
            let h = Tensor::<1>::from_data(TensorData::new(h, [jobs.len()]), &self.pose.device);
            let out = self.pose.net.forward(x, h);
            let joints = out.joints.into_data().try_to_vec::<f32>().expect("f32");
            let s = out.spread.into_data().try_to_vec::<f32>().expect("f32");
            // The in-view logit of each crop (column 0 of the presence head's).
            let seen: Option<Vec<f32>> = out.presence.map(|p| {
                let cols = p.dims()[1];
                let v = p.into_data().try_to_vec::<f32>().expect("f32");
                v.chunks_exact(cols).map(|r| r[0]).collect()
            });
            for (n, &(q, k)) in jobs.iter().enumerate() {
                let views = crops[q].as_ref().expect("listed").1.len() as f64;
                if k == 0 {
                    local[q] = [Joint::zeros(); HAND_JOINTS];
                    spread[q] = [0.0; HAND_JOINTS];
                }
                if let Some(seen) = &seen {
                    let p = sigmoid(f64::from(seen[n])) / views;
                    *presence[q].get_or_insert(0.0) += p as f32;
                }
                let r = cut(q, k).0.frame.rotation();
                let mirror = if q % 2 == LEFT { -1.0 } else { 1.0 };
                for j in 0..HAND_JOINTS {
                    let v = &joints[(n * HAND_JOINTS + j) * 3..];
                    let in_crop =
                        Joint::new(mirror * f64::from(v[0]), f64::from(v[1]), f64::from(v[2]));
                    local[q][j] += r * in_crop / views;
                    spread[q][j] += s[n * HAND_JOINTS + j] / views as f32;
                }
            }
        }
        let flat = self.pose.config.flat_spread();
        (0..inputs.len())
            .map(|i| {
                std::array::from_fn(|h| {
                    let q = 2 * i + h;
                    let d = &detections[i];
                    let wrist = wrists[i][h];
                    let in_view = self.in_view_source.combine(d.in_view[h], presence[q]);
                    let doubt = 1.0 - in_view;
                    HandPrediction {
                        keypoints: d.keypoints[h],
                        keypoint_spread_px: d.spread_px[h],
                        in_view,
                        in_view_detector: d.in_view[h],
                        in_view_crop: presence[q],
                        handedness: None,
                        crop: crops[q]
                            .as_ref()
                            .map(|(b, cuts)| (b, &cuts[0].0))
                            .map(|(b, c)| CropFrame {
                                hand_box: *b,
                                rotation: c.frame.rotation(),
                                half_extent: c.half_extent,
                            }),
                        local: local[q],
                        joints: local[q].map(|l| wrist + l),
                        uncertainty: std::array::from_fn(|j| {
                            let u = if spread[q][j].is_finite() {
                                (f64::from(spread[q][j]) / flat) as f32
                            } else {
                                1.0
                            };
                            u.max(doubt).clamp(0.0, 1.0)
                        }),
                    }
                })
            })
            .collect()
    }
}

impl HandStage {
    /// The MediaPipe path of [`HandStage::with_mediapipe`]: each hand's crop from
    /// `keypoints[frame][hand]` (calibrated pixels), the landmark network on all crops at once,
    /// the hands at the body's wrists. Also returns each hand's 2D landmarks as calibrated
    /// pixels (`None` where the hand had no crop or a landmark left the lens model).
    #[allow(clippy::type_complexity)]
    fn predict_mediapipe(
        &self,
        net: &HandLandmarkNet,
        inputs: &[RgbImage],
        source: CropSource,
        wrists: &[[Joint; 2]],
        detections: &[Detection],
        keypoints: &[[[Pixel; HAND_JOINTS]; 2]],
    ) -> (
        Vec<[HandPrediction; 2]>,
        Vec<[Option<[Pixel; HAND_JOINTS]>; 2]>,
    ) {
        use crate::hands_mediapipe::{side_probability, MediapipeCrop, CROP_SIDE};
        let side = CROP_SIDE;
        let crops: Vec<Option<(MediapipeCrop, Vec<f32>)>> = (0..inputs.len() * 2)
            .into_par_iter()
            .map(|q| {
                let (i, h) = (q / 2, q % 2);
                let crop = MediapipeCrop::from_keypoints(&self.camera, &keypoints[i][h])?;
                let cut = crop.hand_crop(&self.camera)?;
                let px = match source {
                    CropSource::Input => self.crop_pixels(&cut, &inputs[i], true),
                    CropSource::Calibrated(c) => self.crop_pixels(&cut, &c[i], false),
                };
                // RGB in [0, 1], planar, as MediaPipe feeds the network.
                let mut x = vec![0.0f32; 3 * side * side];
                for (n, rgb) in px.chunks_exact(3).enumerate() {
                    for c in 0..3 {
                        x[c * side * side + n] = f32::from(rgb[c]) / 255.0;
                    }
                }
                Some((crop, x))
            })
            .collect();
        let jobs: Vec<usize> = (0..crops.len()).filter(|&q| crops[q].is_some()).collect();
        let mut found: Vec<Option<([[f32; 3]; 21], [[f32; 3]; 21], f32, f32)>> =
            vec![None; crops.len()];
        if !jobs.is_empty() {
            let x: Vec<f32> = jobs
                .iter()
                .flat_map(|&q| crops[q].as_ref().expect("listed").1.iter().copied())
                .collect();
            let device = egomocap_nets::compute::device();
            let x =
                Tensor::<4>::from_data(TensorData::new(x, [jobs.len(), 3, side, side]), &device);
            // The graph was built for 224² RGB and the crops have that shape.
            let out = net.forward(x).expect("224² RGB crops");
            let v = |d: TensorData| d.try_to_vec::<f32>().expect("f32");
            let (l, p) = (v(out.landmarks.into_data()), v(out.presence.into_data()));
            let (s, w) = (
                v(out.handedness.into_data()),
                v(out.world_landmarks.into_data()),
            );
            let triple = |a: &[f32], n: usize, j: usize| {
                let o = (n * HAND_JOINTS + j) * 3;
                [a[o], a[o + 1], a[o + 2]]
            };
            for (n, &q) in jobs.iter().enumerate() {
                found[q] = Some((
                    std::array::from_fn(|j| triple(&l, n, j)),
                    std::array::from_fn(|j| triple(&w, n, j)),
                    p[n],
                    s[n],
                ));
            }
        }
        let mut landmark_px = vec![[None; 2]; inputs.len()];
        let hands: Vec<[HandPrediction; 2]> = (0..inputs.len())
            .map(|i| {
                std::array::from_fn(|h| {
                    let q = 2 * i + h;
                    let d = &detections[i];
                    let wrist = wrists[i][h];
                    let got = crops[q].as_ref().map(|c| &c.0).zip(found[q].as_ref());
                    let (local, presence, handedness, crop) = match got {
                        Some((crop, (l2d, world, presence, score))) => {
                            let px = crop.landmark_pixels(&self.camera, l2d);
                            if px.iter().all(Option::is_some) {
                                landmark_px[i][h] = Some(px.map(|p| p.expect("checked")));
                            }
                            let frame = CropFrame {
                                hand_box: crop_box(crop, &self.camera),
                                rotation: crop.rotation(),
                                half_extent: crop.side / 2.0,
                            };
                            let side_p = side_probability(*score, h == LEFT);
                            (
                                crop.local_joints(world),
                                Some(*presence),
                                Some(side_p),
                                Some(frame),
                            )
                        }
                        None => ([Joint::zeros(); HAND_JOINTS], None, None, None),
                    };
                    let in_view = self.in_view_source.combine(d.in_view[h], presence);
                    HandPrediction {
                        keypoints: d.keypoints[h],
                        keypoint_spread_px: d.spread_px[h],
                        in_view,
                        in_view_detector: d.in_view[h],
                        in_view_crop: presence,
                        handedness,
                        crop,
                        local,
                        joints: local.map(|l| wrist + l),
                        // The landmark network gives no per-joint spread: the doubt that the
                        // hand is in view, for every joint (1 without a crop).
                        uncertainty: [if presence.is_some() {
                            1.0 - in_view
                        } else {
                            1.0
                        }; HAND_JOINTS],
                    }
                })
            })
            .collect();
        (hands, landmark_px)
    }
}

/// The image box of a MediaPipe crop: centred on its central ray's pixel, its side the
/// distance between the pixels of the middles of its top and bottom edges.
fn crop_box(crop: &crate::hands_mediapipe::MediapipeCrop, camera: &OcamCalib) -> HandBox {
    use egomocap_geometry::FisheyeCamera;
    let half = crate::hands_mediapipe::CROP_SIDE as f64 / 2.0;
    let at = |y: f64| crop.pixel_of(camera, half, y);
    let centre = camera
        .project(crop.frame.ray)
        .unwrap_or(Pixel::new(f64::NAN, f64::NAN));
    let size = match (at(0.0), at(2.0 * half)) {
        (Some(a), Some(b)) => (a - b).norm(),
        _ => f64::NAN,
    };
    HandBox { centre, size }
}

/// The box halfway between two boxes: centres averaged, side the geometric mean of the sides
/// (a box's size error is a ratio, so halfway in scale).
pub fn blend_boxes(a: &HandBox, b: &HandBox) -> HandBox {
    HandBox {
        centre: (a.centre + b.centre) / 2.0,
        size: (a.size * b.size).sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny_stage() -> HandStage {
        HandStage::untrained(
            &HandDetectorConfig::preset("tiny").unwrap(),
            &HandPoseConfig::preset("tiny").unwrap(),
        )
    }

    /// A [`tiny_stage`] whose hand-pose network tells two crops apart. About one untrained
    /// draw in fifty (measured: 20 of 1,000) gives a network whose output does not depend on
    /// its crop (a ReLU layer silent for every input, presumably), so that any two crops agree.
    fn responsive_tiny_stage() -> HandStage {
        let image = |v: u8| {
            vec![RgbImage::from_pixel(
                256,
                256,
                image::Rgb([v, 255 - v, 128]),
            )]
        };
        let (dark, light) = (image(20), image(230));
        let wrists = [[Joint::new(-0.2, 0.3, 0.4), Joint::new(0.2, 0.3, 0.4)]];
        let keypoints = [std::array::from_fn(|h| {
            std::array::from_fn(|j| Pixel::new(450.0 + 380.0 * h as f64 + 3.0 * j as f64, 600.0))
        })];
        (0..20)
            .map(|_| tiny_stage())
            .find(|stage| {
                let hands = |images: &[RgbImage]| {
                    stage
                        .run_with_keypoints(images, CropSource::Input, &wrists, &keypoints)
                        .unwrap()[0]
                        .iter()
                        .map(|h| h.local.to_vec())
                        .collect::<Vec<_>>()
                };
                hands(&dark) != hands(&light)
            })
            .expect("an untrained hand-pose network that responds to its crop")
    }

    #[test]
    fn the_mirror_image_reflects_the_input_about_the_principal_point() {
        // The 01_12 principal point u = 614.67 is input column (614.67 − 128 + 0.5)/4 − 0.5
        // = 121.29, so input column x of the mirror reads column 242.58 − x.
        let stage = tiny_stage().with_flip_test(true);
        let ramp = RgbImage::from_fn(256, 256, |x, _| image::Rgb([(x.min(127) * 2) as u8, 7, 0]));
        let plan = stage.flip.as_ref().unwrap();
        let m = rgb_samples_to_image(&plan.sample_rgb(&ramp), 256, 256);
        for x in [130u32, 160, 200, 240] {
            let want = (242.5845 - f64::from(x)) * 2.0;
            let got = f64::from(m.get_pixel(x, 100).0[0]);
            assert!((got - want).abs() <= 0.6, "column {x}: {got} vs {want}");
            assert_eq!(m.get_pixel(x, 100).0[1], 7);
        }
        // Columns whose mirror lies left of the image read nothing.
        assert_eq!(m.get_pixel(250, 100).0, [0, 0, 0]);
    }

    #[test]
    fn flip_averaging_swaps_the_mirrors_hands_and_reflects_their_keypoints() {
        let cx = 614.67;
        let d = Detection {
            keypoints: std::array::from_fn(|h| {
                std::array::from_fn(|j| {
                    Pixel::new(300.0 + 400.0 * h as f64 + j as f64, 500.0 + j as f64)
                })
            }),
            spread_px: std::array::from_fn(|h| std::array::from_fn(|j| (h * 100 + j) as f32)),
            in_view: [0.2, 0.9],
        };
        // The mirror world's detection of the same hands, 6 px further right in its image (so
        // 6 px further left once reflected back), spreads 2 px larger.
        let m = Detection {
            keypoints: std::array::from_fn(|h| {
                std::array::from_fn(|j| {
                    let k = d.keypoints[1 - h][j];
                    Pixel::new(2.0 * cx - k.x + 6.0, k.y)
                })
            }),
            spread_px: std::array::from_fn(|h| {
                std::array::from_fn(|j| d.spread_px[1 - h][j] + 2.0)
            }),
            in_view: [0.7, 0.4],
        };
        let a = average_with_mirror(&d, &m, cx);
        for h in 0..2 {
            for j in 0..HAND_JOINTS {
                let want = d.keypoints[h][j] - Pixel::new(3.0, 0.0);
                assert!(
                    (a.keypoints[h][j] - want).norm() < 1e-9,
                    "hand {h} joint {j}"
                );
                assert_eq!(a.spread_px[h][j], d.spread_px[h][j] + 1.0);
            }
        }
        // Left: (0.2 + the mirror's right 0.4) / 2; right: (0.9 + 0.7) / 2.
        assert!((a.in_view[0] - 0.3).abs() < 1e-6 && (a.in_view[1] - 0.8).abs() < 1e-6);
    }

    #[test]
    fn crops_from_the_input_and_from_the_calibrated_image_agree() {
        // A calibrated image that is a steep linear ramp over the crop's region (0.8 levels per
        // pixel: an input pixel off is 3 levels off) and its 256² input made the reference way.
        // Box filtering and bilinear sampling are exact on a linear ramp, so both samplings of
        // one crop agree up to rounding only if the input ↔ calibrated mapping is right.
        let pre = Preprocess::default();
        let ramp =
            |x: u32, from: u32| ((f64::from(x) - f64::from(from)) * 0.8).clamp(0.0, 255.0) as u8;
        let full = RgbImage::from_fn(1280, 1024, |u, v| {
            image::Rgb([ramp(u, 380), ramp(v, 620), 128])
        });
        let input = pre.run(&full).unwrap().input_rgb;
        let stage = tiny_stage();
        let hand_box = HandBox {
            centre: Pixel::new(520.0, 760.0),
            size: 220.0,
        };
        let crop = HandCrop::new(&stage.camera, &hand_box, 32).unwrap();
        let a = stage.crop_pixels(&crop, &input, true);
        let b = stage.crop_pixels(&crop, &full, false);
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (i32::from(*x) - i32::from(*y)).abs())
            .max()
            .unwrap();
        assert!(worst <= 2, "worst difference {worst}");
    }

    #[test]
    fn the_in_view_flag_takes_the_chosen_evidence() {
        use InViewSource::*;
        assert_eq!(Detector.combine(0.2, Some(0.9)), 0.2);
        assert_eq!(Crop.combine(0.2, Some(0.9)), 0.9);
        assert!((Mean.combine(0.2, Some(0.9)) - 0.55).abs() < 1e-7);
        // No crop evidence: the detector's, whatever the choice.
        for s in [Detector, Crop, Mean] {
            assert_eq!(s.combine(0.3, None), 0.3);
        }
        assert_eq!(InViewSource::parse("mean").unwrap(), Mean);
        assert!(InViewSource::parse("both")
            .unwrap_err()
            .contains("detector, crop or mean"));
        // A hand-pose network with a presence head gives each cropped hand its own
        // probability, and the reported flag follows the choice.
        let mut pose = HandPoseConfig::preset("tiny").unwrap();
        pose.presence = true;
        let inputs = vec![RgbImage::from_pixel(256, 256, image::Rgb([90, 120, 150]))];
        let wrists = [[Joint::new(-0.2, 0.3, 0.4), Joint::new(0.2, 0.3, 0.4)]];
        let detector = HandDetectorConfig::preset("tiny").unwrap();
        for source in [Detector, Crop, Mean] {
            let stage = HandStage::untrained(&detector, &pose).with_in_view(source);
            let out = stage.run(&inputs, CropSource::Input, &wrists).unwrap();
            for hand in &out[0] {
                let c = hand.in_view_crop.expect("a presence head and a crop");
                assert!((0.0..=1.0).contains(&c));
                assert_eq!(hand.in_view, source.combine(hand.in_view_detector, Some(c)));
            }
        }
        // Without one: none.
        let out = tiny_stage()
            .run(&inputs, CropSource::Input, &wrists)
            .unwrap();
        assert!(out[0].iter().all(|h| h.in_view_crop.is_none()));
    }

    #[test]
    fn hands_are_rotated_into_the_camera_frame_and_attached_at_the_wrists() {
        let stage = tiny_stage();
        let inputs = vec![RgbImage::from_pixel(256, 256, image::Rgb([90, 120, 150])); 2];
        let wrists = [
            [Joint::new(-0.2, 0.3, 0.4), Joint::new(0.2, 0.3, 0.4)],
            [Joint::new(-0.1, 0.5, 0.3), Joint::new(0.1, 0.5, 0.3)],
        ];
        let out = stage.run(&inputs, CropSource::Input, &wrists).unwrap();
        assert_eq!(out.len(), 2);
        for (i, frame) in out.iter().enumerate() {
            for (h, hand) in frame.iter().enumerate() {
                assert!((0.0..=1.0).contains(&hand.in_view));
                // The wrist sits on the body's wrist; every joint is local + wrist.
                assert!((hand.joints[0] - wrists[i][h]).norm() < 1e-6);
                for j in 0..HAND_JOINTS {
                    assert!((hand.joints[j] - wrists[i][h] - hand.local[j]).norm() < 1e-9);
                    assert!((0.0..=1.0).contains(&hand.uncertainty[j]));
                }
                let crop = hand
                    .crop
                    .as_ref()
                    .expect("an untrained detector still gives a box");
                // R is a rotation, and the local joints are R times crop-frame joints within
                // the network's ±range box.
                let r = crop.rotation;
                assert!((r.transpose() * r - Matrix3::identity()).abs().max() < 1e-9);
                let range = stage.pose.config.range_m;
                for l in &hand.local {
                    let c = r.transpose() * l;
                    assert!(c.iter().all(|v| v.abs() <= range + 1e-6), "{c:?}");
                }
            }
        }
        // Wrong counts are refused.
        let e = stage
            .run(&inputs, CropSource::Input, &wrists[..1])
            .unwrap_err();
        assert!(e.to_string().contains("2 frames but 1"), "{e}");
    }

    #[test]
    fn crops_from_the_input_ignore_the_calibrated_frames() {
        // An input and a calibrated frame that do not agree: the crops show which was cut.
        let inputs = vec![RgbImage::from_fn(256, 256, |x, y| {
            image::Rgb([(x % 256) as u8, (y % 256) as u8, 128])
        })];
        let frames = vec![RgbImage::from_pixel(1280, 1024, image::Rgb([10, 200, 30]))];
        let wrists = [[Joint::new(-0.2, 0.3, 0.4), Joint::new(0.2, 0.3, 0.4)]];
        // Oracle keypoints put both boxes where both images have content (calibrated columns
        // 128–1152 are the input's), wherever the untrained detector would have put them.
        let keypoints = [std::array::from_fn(|h| {
            std::array::from_fn(|j| {
                let (row, col) = ((j / 5) as f64, (j % 5) as f64);
                Pixel::new(450.0 + 380.0 * h as f64 + 12.0 * col, 560.0 + 12.0 * row)
            })
        })];
        let joints = |stage: &HandStage, source: CropSource| -> Vec<Vec<Joint>> {
            let out = stage
                .run_with_keypoints(&inputs, source, &wrists, &keypoints)
                .unwrap();
            out[0].iter().map(|h| h.joints.to_vec()).collect()
        };
        let stage = responsive_tiny_stage();
        assert!(!stage.crops_from_input());
        let from_input = joints(&stage, CropSource::Input);
        let from_frames = joints(&stage, CropSource::Calibrated(&frames));
        assert_ne!(from_input, from_frames);
        assert!(matches!(
            stage.crop_source(Some(&frames)),
            CropSource::Calibrated(_)
        ));
        assert!(matches!(stage.crop_source(None), CropSource::Input));
        let stage = stage.with_crops_from_input(true);
        assert!(stage.crops_from_input());
        assert!(matches!(
            stage.crop_source(Some(&frames)),
            CropSource::Input
        ));
        assert_eq!(joints(&stage, CropSource::Calibrated(&frames)), from_input);
    }

    #[test]
    fn the_box_enlargement_scales_detected_boxes_and_leaves_oracle_ones() {
        let inputs = vec![RgbImage::from_pixel(256, 256, image::Rgb([90, 120, 150]))];
        let wrists = [[Joint::new(-0.2, 0.3, 0.4), Joint::new(0.2, 0.3, 0.4)]];
        let boxes = |stage: &HandStage, oracle: Option<&[[[Pixel; HAND_JOINTS]; 2]]>| {
            let out = match oracle {
                None => stage.run(&inputs, CropSource::Input, &wrists),
                Some(k) => stage.run_with_keypoints(&inputs, CropSource::Input, &wrists, k),
            };
            out.unwrap()[0]
                .clone()
                .map(|h| h.crop.expect("a box").hand_box)
        };
        let stage = tiny_stage();
        assert_eq!(stage.box_enlarge(), HAND_BOX_ENLARGE);
        let plain = boxes(&stage, None);
        let wide_stage = stage.with_box_enlarge(2.6).unwrap();
        let wide = boxes(&wide_stage, None);
        for (p, w) in plain.iter().zip(&wide) {
            // Same keypoints, same centre; the side grows by 2.6 / 1.3.
            assert!((w.centre - p.centre).norm() < 1e-9);
            assert!(
                (w.size / p.size - 2.0).abs() < 1e-9,
                "{} vs {}",
                w.size,
                p.size
            );
        }
        // Oracle keypoints are the true ones: their box keeps the original's 1.3.
        let kp: [[Pixel; HAND_JOINTS]; 2] = std::array::from_fn(|h| {
            std::array::from_fn(|j| {
                Pixel::new(400.0 + 300.0 * h as f64 + j as f64, 500.0 + 2.0 * j as f64)
            })
        });
        let oracle = boxes(&wide_stage, Some(&[kp]));
        assert!(
            (oracle[0].size - 1.3 * 40.0).abs() < 1e-9,
            "{}",
            oracle[0].size
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = tiny_stage().with_box_enlarge(bad).err().expect("refused");
            assert!(e.contains("positive"), "{e}");
        }
    }

    #[test]
    fn the_recrop_cuts_the_second_box_between_the_detected_and_the_projected_hand() {
        use egomocap_geometry::FisheyeCamera;
        let inputs = vec![RgbImage::from_fn(256, 256, |x, y| {
            image::Rgb([
                (x * 7 % 251) as u8,
                (y * 13 % 241) as u8,
                ((x + y) % 199) as u8,
            ])
        })];
        let wrists = [[Joint::new(-0.2, 0.3, 0.4), Joint::new(0.2, 0.3, 0.4)]];
        // One stage throughout: each untrained stage draws its own weights.
        let stage = responsive_tiny_stage();
        let one = stage.run(&inputs, CropSource::Input, &wrists).unwrap();
        let kp: [[Pixel; HAND_JOINTS]; 2] = std::array::from_fn(|h| {
            std::array::from_fn(|j| {
                Pixel::new(400.0 + 300.0 * h as f64 + j as f64, 500.0 + 2.0 * j as f64)
            })
        });
        let oracle_one = stage
            .run_with_keypoints(&inputs, CropSource::Input, &wrists, &[kp])
            .unwrap();
        let factor = 1.4;
        let stage = stage.with_recrop(Some(factor)).unwrap();
        assert_eq!(stage.recrop(), Some(factor));
        let two = stage.run(&inputs, CropSource::Input, &wrists).unwrap();
        let camera = OcamCalib::builtin_01_12();
        for h in 0..2 {
            let (p, q) = (&one[0][h], &two[0][h]);
            // The bounding square of the first pass's joints in the image, computed here.
            let px: Vec<Pixel> = p
                .joints
                .iter()
                .map(|j| camera.project(*j).unwrap())
                .collect();
            let lo = |f: fn(&Pixel) -> f64| px.iter().map(f).fold(f64::INFINITY, f64::min);
            let hi = |f: fn(&Pixel) -> f64| px.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
            let (x0, x1, y0, y1) = (lo(|p| p.x), hi(|p| p.x), lo(|p| p.y), hi(|p| p.y));
            assert!(
                x1 - x0 > 1.0 && y1 - y0 > 1.0,
                "the untrained hand spans pixels"
            );
            // The detector's box of the first pass, from its reported keypoints.
            let d = p.crop.as_ref().expect("a first crop").hand_box;
            let kx = p.keypoints.iter().map(|k| k.x);
            let ky = p.keypoints.iter().map(|k| k.y);
            let (kx0, kx1) = (
                kx.clone().fold(f64::INFINITY, f64::min),
                kx.fold(f64::NEG_INFINITY, f64::max),
            );
            let (ky0, ky1) = (
                ky.clone().fold(f64::INFINITY, f64::min),
                ky.fold(f64::NEG_INFINITY, f64::max),
            );
            assert!((d.size - HAND_BOX_ENLARGE * (kx1 - kx0).max(ky1 - ky0)).abs() < 1e-9);
            // The second box: centres averaged, sides' geometric mean.
            let b = q.crop.as_ref().expect("a second crop").hand_box;
            let c = Pixel::new((x0 + x1 + kx0 + kx1) / 4.0, (y0 + y1 + ky0 + ky1) / 4.0);
            assert!((b.centre - c).norm() < 1e-9, "{b:?} vs {c:?}");
            let side = (factor * (x1 - x0).max(y1 - y0) * d.size).sqrt();
            assert!((b.size - side).abs() < 1e-9, "{} vs {side}", b.size);
            // The detector's outputs are reported as they were; the hand comes from the new crop.
            assert_eq!(q.keypoints, p.keypoints);
            assert_eq!(q.in_view, p.in_view);
            assert_ne!(q.local, p.local);
        }
        // Oracle keypoints keep one pass.
        let oracle_two = stage
            .run_with_keypoints(&inputs, CropSource::Input, &wrists, &[kp])
            .unwrap();
        assert_eq!(oracle_one, oracle_two);
        for bad in [0.0, -2.0, f64::NAN] {
            let e = tiny_stage().with_recrop(Some(bad)).err().expect("refused");
            assert!(e.contains("positive"), "{e}");
        }
    }

    #[test]
    fn turn_averaging_of_identical_crops_averages_their_frames() {
        // A uniform image gives the same pixels in every cut of a crop well inside the disc,
        // so the network says the same crop-frame joints c for all three, and the average of
        // R₀c, R₊c and R₋c for turns of ±90° is (right·cₓ + down·c_y)/3 + ray·c_z.
        let inputs = vec![RgbImage::from_pixel(256, 256, image::Rgb([90, 120, 150]))];
        let wrists = [[Joint::new(-0.1, 0.3, 0.4), Joint::new(0.1, 0.3, 0.4)]];
        let kp: [[Pixel; HAND_JOINTS]; 2] = std::array::from_fn(|h| {
            std::array::from_fn(|j| {
                Pixel::new(560.0 + 120.0 * h as f64 + j as f64, 600.0 + 2.0 * j as f64)
            })
        });
        let run = |stage: &HandStage| {
            stage
                .run_with_keypoints(&inputs, CropSource::Input, &wrists, &[kp])
                .unwrap()
                .remove(0)
        };
        // One stage throughout: every untrained stage has weights of its own.
        let stage = tiny_stage();
        let plain = run(&stage);
        let stage = stage.with_turn_test(0.0).unwrap();
        let off = run(&stage);
        let stage = stage.with_turn_test(90.0).unwrap();
        assert_eq!(stage.turn_test(), 90.0);
        let avg = run(&stage);
        for h in 0..2 {
            assert_eq!(off[h].local, plain[h].local, "turn 0 is the plain stage");
            let crop = plain[h].crop.as_ref().unwrap();
            let ray = crop.rotation.column(2).into_owned();
            assert_eq!(avg[h].crop.as_ref().unwrap().rotation, crop.rotation);
            for j in 0..HAND_JOINTS {
                let l = plain[h].local[j];
                let along = ray * ray.dot(&l);
                let want = (l - along) / 3.0 + along;
                assert!(
                    (avg[h].local[j] - want).norm() < 1e-6,
                    "hand {h} joint {j}: {:?} vs {want:?}",
                    avg[h].local[j]
                );
                assert!((avg[h].joints[j] - wrists[0][h] - avg[h].local[j]).norm() < 1e-9);
                assert!((avg[h].uncertainty[j] - plain[h].uncertainty[j]).abs() < 1e-5);
            }
        }
        for bad in [-1.0, 91.0, f64::NAN] {
            let e = tiny_stage().with_turn_test(bad).err().expect("refused");
            assert!(e.contains("between 0 and 90"), "{e}");
        }
    }

    /// egomocap-tflite's tiny graph shaped like MediaPipe's landmark network: the mean colour
    /// through four fully connected layers with weights `((i·7 + 3k) mod 17)/8 − 1` and biases
    /// `((i + k) mod 9)/4 − 1` for output k (its tests build it).
    fn tiny_landmark_net() -> HandLandmarkNet {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tflite/tests/fixtures/tiny-hand-landmark.tflite");
        HandLandmarkNet::open(&path, &egomocap_nets::compute::device()).unwrap()
    }

    #[test]
    fn the_mediapipe_path_turns_the_networks_world_landmarks_into_the_camera_at_the_wrists() {
        use crate::hands_mediapipe::{side_probability, MediapipeCrop};
        // A uniform grey-blue image: every crop's mean colour is c, so the tiny network's
        // outputs are known: world landmark j = W₃ c + b₃ rows 3j..3j+3.
        let colour = [64u8, 128, 255];
        let frames = vec![RgbImage::from_pixel(1280, 1024, image::Rgb(colour))];
        let inputs = vec![RgbImage::from_pixel(256, 256, image::Rgb(colour))];
        let c: Vec<f64> = colour.iter().map(|&v| f64::from(v) / 255.0).collect();
        let layer = |rows: usize, k: usize| -> Vec<f64> {
            (0..rows)
                .map(|i| {
                    let w = |col: usize| (((3 * i + col) * 7 + 3 * k) % 17) as f64 / 8.0 - 1.0;
                    (0..3).map(|col| w(col) * c[col]).sum::<f64>() + ((i + k) % 9) as f64 / 4.0
                        - 1.0
                })
                .collect()
        };
        let world = layer(63, 3);
        let presence = 1.0 / (1.0 + (-layer(1, 1)[0]).exp());
        let score = 1.0 / (1.0 + (-layer(1, 2)[0]).exp());
        // Keypoints of two hands, the left one turned (its fingers pointing right).
        let keypoints = [std::array::from_fn(|h| {
            std::array::from_fn(|j| {
                // Finger f's segment s: across 8 px per finger, along 15 px per segment.
                let (across, along) = match j {
                    0 => (0.0, 0.0),
                    _ => (
                        8.0 * ((j - 1) / 4) as f64 - 16.0,
                        15.0 * ((j - 1) % 4 + 1) as f64,
                    ),
                };
                if h == LEFT {
                    Pixel::new(420.0 + along, 600.0 + across)
                } else {
                    Pixel::new(800.0 + across, 650.0 - along)
                }
            })
        })];
        let wrists = [[Joint::new(-0.2, 0.3, 0.4), Joint::new(0.2, 0.3, 0.4)]];
        let stage = tiny_stage().with_mediapipe(tiny_landmark_net());
        assert!(stage.uses_mediapipe());
        let out = stage
            .run_with_keypoints(
                &inputs,
                CropSource::Calibrated(&frames),
                &wrists,
                &keypoints,
            )
            .unwrap();
        let camera = OcamCalib::builtin_01_12();
        for h in 0..2 {
            let hand = &out[0][h];
            let crop = MediapipeCrop::from_keypoints(&camera, &keypoints[0][h]).unwrap();
            let r = crop.rotation();
            assert_eq!(hand.crop.as_ref().unwrap().rotation, r);
            let w = |j: usize| Joint::new(world[3 * j], world[3 * j + 1], world[3 * j + 2]);
            for j in 0..HAND_JOINTS {
                // No mirroring for either side: R (w_j − w_0), at the body's wrist.
                let want = r * (w(j) - w(0));
                assert!((hand.local[j] - want).norm() < 1e-5, "hand {h} joint {j}");
                assert!((hand.joints[j] - wrists[0][h] - hand.local[j]).norm() < 1e-12);
            }
            let p = hand.in_view_crop.unwrap();
            assert!((f64::from(p) - presence).abs() < 1e-5, "{p} vs {presence}");
            // The default in-view source is the crop's.
            assert_eq!(hand.in_view, p);
            let side = hand.handedness.unwrap();
            assert!((side - side_probability(score as f32, h == LEFT)).abs() < 1e-5);
        }
        // The crops point their "up" along the keypoints' wrist → palm direction: the left
        // hand's fingers point right in the image, the right hand's up.
        let up = |h: usize| {
            let crop = out[0][h].crop.as_ref().unwrap();
            let d = -crop.rotation.column(1).into_owned();
            let at = out[0][h].keypoints[0];
            let ray = camera.pixel_to_ray(at).unwrap();
            camera.project(ray + d * 0.05).unwrap() - camera.project(ray).unwrap()
        };
        use egomocap_geometry::FisheyeCamera;
        let (l, r) = (up(LEFT), up(1));
        assert!(l.x > 3.0 * l.y.abs(), "{l}");
        assert!(-r.y > 3.0 * r.x.abs(), "{r}");
    }
}
