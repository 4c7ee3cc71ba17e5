//! Command-line arguments. The subcommands and flags here are a stable interface for scripts.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use egomocap_nets::compute::{ComputeDevice, ComputeError};

#[derive(Debug, Parser)]
#[command(
    name = "egomocap",
    version,
    about = "Egocentric whole-body motion capture from one head-mounted fisheye camera"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// Where the networks run: cpu (burn's Flex backend, the default), cuda (GPU 0), cuda:N or
    /// wgpu. The GPU ones need a build with the cargo feature of that name (README, "GPUs");
    /// the shipped models' numbers all come from the CPU.
    #[arg(long, global = true, env = "EGOMOCAP_DEVICE", default_value = "cpu", value_parser = parse_device)]
    pub device: ComputeDevice,
}

/// A `--device` this build can run on (a GPU it was built without is refused here, naming the
/// feature to build with).
fn parse_device(text: &str) -> Result<ComputeDevice, String> {
    let device: ComputeDevice = text.parse().map_err(|e: ComputeError| e.to_string())?;
    device.burn_device().map_err(|e| e.to_string())?;
    Ok(device)
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The whole pipeline on a fresh machine, shipped models only: what FisheyeViT sees of a
    /// checkered room, then a short synthetic sequence through the body network, the hands and
    /// the motion prior, with overlay pictures and the metrics against the true joints.
    Demo(DemoArgs),
    /// Projects and unprojects points with a calibrated camera (JSON on stdin and stdout).
    #[command(subcommand)]
    Camera(CameraCommand),
    /// Writes FisheyeViT's tangent-plane sampling grid as a NumPy array.
    PatchGrid(PatchGridArgs),
    /// Writes the mosaic of undistorted FisheyeViT patches of a fisheye image.
    Undistort(UndistortArgs),
    /// Scores poses against the truth in millimetres: two joint arrays (MPJPE, PA-MPJPE,
    /// BA-MPJPE), or a network or the refinement on a synthetic dataset (`eval body`, `eval
    /// hands`, `eval prior`).
    Eval(EvalArgs),
    /// Generates a synthetic egocentric dataset (or previews / summarises one).
    Synth(SynthArgs),
    /// Motion-capture files: what is in them, and how they look from the head-mounted camera.
    #[command(subcommand)]
    Mocap(MocapCommand),
    /// Trains a network (resumes a run folder that has a checkpoint).
    #[command(subcommand)]
    Train(TrainCommand),
    /// Runs the shipped (or given) networks on frames or a synthetic dataset and writes a pose
    /// file: the body alone, or the body with both hands.
    #[command(subcommand)]
    Predict(PredictCommand),
    /// Refines a pose file over time with the motion prior (or a baseline).
    Refine(RefineArgs),
    /// Draws a pose file over the frames it was predicted from: a contact sheet of evenly
    /// spaced frames, and with --each one picture per frame (e.g. for a video).
    View(ViewArgs),
    /// Lists the models built into this binary (what each does, its size, its card's title),
    /// or prints one model's card.
    Models(ModelsArgs),
}

#[derive(Debug, Args)]
pub struct ModelsArgs {
    /// Print this model's card (MODEL_CARD.md: its training, data and validation numbers).
    #[arg(long, value_name = "MODEL", value_parser = ["body", "hand-detector", "hand-pose", "prior"])]
    pub card: Option<String>,
    /// The list as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The pose file (docs/pose-file.md): what `predict` or `refine` wrote.
    #[arg(long, value_name = "poses.npz")]
    pub pred: PathBuf,
    /// The folder it was predicted from (`predict --input`): a synthetic dataset or a folder
    /// of images; each of the file's `frames` names an image below it.
    #[arg(long, value_name = "DIR")]
    pub input: PathBuf,
    /// The contact sheet to write (PNG).
    #[arg(long, value_name = "sheet.png")]
    pub out: PathBuf,
    /// Frames on the sheet, evenly spaced over the file.
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u64).range(1..))]
    pub tiles: u64,
    /// Also write every frame's picture into this folder, named after the frame
    /// (`seq_00003_images_000012.png`).
    #[arg(long, value_name = "DIR")]
    pub each: Option<PathBuf>,
    /// OCamCalib calibration of the camera the frames come from; default: the dataset's
    /// meta.json calibration, else the built-in 01_12 camera (as `predict`).
    #[arg(long, value_name = "CALIB.json")]
    pub calib: Option<PathBuf>,
    /// Also draw the true skeletons (green) when --input is a synthetic dataset.
    #[arg(long)]
    pub truth: bool,
    /// Beside each frame, the skeletons seen from the side (upright, the wearer's forward to
    /// the right, a half-metre grid around the camera): how far along its ray each joint is,
    /// which the overlay on the image cannot show.
    #[arg(long)]
    pub side: bool,
}

#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// Runs the body network on a synthetic dataset and scores it: MPJPE, PA-MPJPE, BA-MPJPE,
    /// per-joint errors, and how well each uncertainty ranks the errors.
    Body(EvalBodyArgs),
    /// Scores every refinement method on held-out motions with simulated single-frame errors,
    /// or on the body network's predictions of a synthetic dataset (--predictions, --data).
    Prior(Box<EvalPriorArgs>),
    /// Scores the hands on a synthetic dataset (hands in view): the hand-pose network on the
    /// rendered crops, the detector (keypoint pixels, in-view accuracy), and the whole stage
    /// (detected crops, hand pose, body wrists): root-aligned, PA and absolute MPJPE per hand.
    Hands(EvalHandsArgs),
    /// Scores a pose file (what `predict` or `refine` wrote for a synthetic dataset) against
    /// the dataset's labels: body MPJPE, PA-MPJPE, BA-MPJPE and acceleration error (before
    /// and after refinement for a refined file), the hands labelled in view (root-aligned, PA,
    /// absolute) and the in-view flags.
    Poses(EvalPosesArgs),
}

#[derive(Debug, Args)]
pub struct EvalPosesArgs {
    /// The pose file (docs/pose-file.md), its frames named as `predict` names a dataset's.
    #[arg(long, value_name = "P.npz")]
    pub pred: PathBuf,
    /// The synthetic dataset it was predicted from.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Print JSON {"frames", "sequences", "body": {"mpjpe_mm", ...}, "body_input", "hands"}.
    #[arg(long)]
    pub json: bool,
}

/// Which hand-pose network to run.
#[derive(Debug, Clone, Args)]
pub struct HandWeightsArgs {
    /// A hand-pose run or model folder (config.json + model.safetensors), or its
    /// model.safetensors / checkpoint/model.bpk; default: the model shipped in the binary.
    #[arg(long, value_name = "DIR|W.safetensors")]
    pub hand_weights: Option<PathBuf>,
    /// Test-time turn averaging in the hands stage: each hand crop is also cut turned by
    /// ± this many degrees about its central ray and the three hand poses are averaged
    /// (three times the hand-pose network's time); 0 = off.
    #[arg(long, value_name = "DEGREES", default_value_t = 0.0)]
    pub hand_turn_test: f64,
    /// A second hand-pose pass: each hand of the first pass, attached at the body's wrist, is
    /// projected into the image; the bounding square of its joints × FACTOR, blended with the
    /// detector's box (centres averaged, sides' geometric mean), is cut again and the hand
    /// pose run on it (twice the hand-pose network's time); 0 = one pass, as the original
    /// (docs/hands.md).
    #[arg(long, value_name = "FACTOR", default_value_t = egomocap_pipeline::hands::DEFAULT_HAND_RECROP)]
    pub hand_recrop: f64,
    /// Where each hand's in-view probability comes from: the detector's flag on the whole
    /// input, the hand-pose network's presence head on the hand's crop (the detector's flag
    /// where the network has no such head), or the mean of both (docs/hands.md).
    #[arg(long, value_name = "SOURCE", default_value = egomocap_pipeline::hands::DEFAULT_IN_VIEW.name(),
          value_parser = egomocap_pipeline::hands::InViewSource::ALL.map(|s| s.name()))]
    pub in_view: String,
}

#[derive(Debug, Clone, Args)]
pub struct DetectorWeightsArgs {
    /// A hand-detector run or model folder (config.json + model.safetensors), or its
    /// model.safetensors / checkpoint/model.bpk; default: the detector shipped in the binary.
    #[arg(long, value_name = "DIR|W.safetensors")]
    pub detector_weights: Option<PathBuf>,
    /// Test-time flip averaging of the hand detector: also detect each frame's mirror image
    /// (reflected about the principal point's column) and average; twice the detector's time.
    #[arg(long)]
    pub detector_flip_test: bool,
    /// Side of each hand's crop box over the larger side of the detected keypoints' bounding
    /// box; default: the detector's own `box_enlarge` (the shipped one: 1.7), else the
    /// original's 1.3. The detector's keypoints of a hand it sees poorly huddle together, so
    /// its boxes come out small (docs/hands.md).
    #[arg(long, value_name = "FACTOR")]
    pub box_enlarge: Option<f64>,
}

#[derive(Debug, Args)]
pub struct EvalHandsArgs {
    #[command(flatten)]
    pub model: HandWeightsArgs,
    #[command(flatten)]
    pub detector: DetectorWeightsArgs,
    #[command(flatten)]
    pub body: BodyWeightsArgs,
    /// A synthetic dataset (`egomocap synth`; with `--hand-crops` the hand-pose network is
    /// also scored on its rendered crops).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Use every N-th frame.
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// What to score: `pose` (the hand-pose network on the rendered crops), `detector`,
    /// `stage` (detector → crops → hand pose → body wrists), or `all`.
    #[arg(long, default_value = "all", value_parser = ["pose", "detector", "stage", "all"])]
    pub part: String,
    /// For `stage`: cut the crops around the true 2D keypoints (an oracle detector), to
    /// separate the crops' and the hand-pose network's error from the detector's.
    #[arg(long)]
    pub oracle_keypoints: bool,
    /// Crops per forward pass of the hand-pose network on rendered crops.
    #[arg(long, default_value_t = 64)]
    pub crop_batch: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct TrainHandPoseArgs {
    /// Training dataset (`egomocap synth --hand-crops` folder); several folders (`--data A B`) train on all of
    /// them as one set.
    #[arg(long, value_name = "DIR", num_args = 1.., required = true)]
    pub data: Vec<PathBuf>,
    /// Validation dataset (same crop size).
    #[arg(long, value_name = "DIR")]
    pub val: PathBuf,
    /// Preset or a JSON configuration file: `small` (metric 1D heatmaps, the shipped network),
    /// `small-aligned` (pixel-aligned: 2D heatmaps on the crop, depths and the hand's scale
    /// from the MLP; docs/hands.md), `paper`, `tiny`, `tiny-aligned`.
    #[arg(long, default_value = "small")]
    pub preset: String,
    /// Run folder: config, log, checkpoints, final weights, loss curve.
    #[arg(long, value_name = "RUN")]
    pub out: PathBuf,
    /// Optimiser steps.
    #[arg(long, default_value_t = 6000)]
    pub steps: u64,
    #[arg(long, default_value_t = 64)]
    pub batch: usize,
    /// Peak learning rate (Adam).
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Linear warm-up steps.
    #[arg(long, default_value_t = 200)]
    pub warmup: u64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Save a checkpoint every N steps.
    #[arg(long, default_value_t = 250)]
    pub checkpoint_every: u64,
    /// Validate every N steps.
    #[arg(long, default_value_t = 500)]
    pub validate_every: u64,
    /// Validation crops (evenly spaced).
    #[arg(long, default_value_t = 1024)]
    pub val_crops: usize,
    /// Use every N-th training frame.
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// Train without photometric augmentation.
    #[arg(long)]
    pub no_augment: bool,
    /// Also turn each training crop about its central ray by up to ± this many degrees and
    /// zoom it (0.9–1.1), with the labels: exact for tangent-plane crops (0 = off).
    #[arg(long, value_name = "DEGREES", default_value_t = 0.0)]
    pub turn: f64,
    /// Where the crops come from: `rendered` (the generator's, needs `--hand-crops`),
    /// `input` (cut from the 256² renders around the true keypoints' box, jittered by
    /// --crop-jitter, as `predict whole-body` cuts them from the network input), or
    /// `detector` (cut from the 256² renders around the hand detector's keypoints, as the
    /// pipeline's first pass places them, for training and validation crops alike; the
    /// detections are kept in RUN/detections/ for a resumed run).
    #[arg(long, default_value = "rendered", value_parser = ["rendered", "input", "detector"])]
    pub crops: String,
    /// For `--crops detector`: a hand-detector run or model folder, or its weights file;
    /// default: the detector shipped in the binary.
    #[arg(long, value_name = "DIR|W.safetensors")]
    pub detector_weights: Option<PathBuf>,
    /// For `--crops detector`: each box's side over the larger side of the detected
    /// keypoints' bounding box; default: the detector's own `box_enlarge`, else 1.3.
    #[arg(long, value_name = "FACTOR")]
    pub box_enlarge: Option<f64>,
    /// Box jitter of `--crops input` (share of the box side): uniform, up to this shift per
    /// axis and scale within 1 ± this; with --crop-scale-sd the standard deviation of a
    /// Gaussian shift instead.
    #[arg(long, default_value_t = 0.1)]
    pub crop_jitter: f64,
    /// Gaussian box errors for `--crops input`, shaped like the detector's (docs/hands.md):
    /// the side scaled by exp(N(0, S²)), the centre shifted by N(0, crop-jitter²) box sides
    /// per axis.
    #[arg(long, value_name = "S")]
    pub crop_scale_sd: Option<f64>,
    /// Start from these weights (same preset), e.g. the shipped model's.
    #[arg(long, value_name = "W.safetensors")]
    pub init: Option<PathBuf>,
    /// Start only the backbone (stem, stages, reduction, MLP hidden layer) from these weights,
    /// e.g. a `small-aligned` network on top of the shipped `small` one; the output layer
    /// and the pixel-aligned head start afresh.
    #[arg(long, value_name = "W.safetensors", conflicts_with = "init")]
    pub init_backbone: Option<PathBuf>,
    /// Add a presence head (docs/hands.md): train on the hidden hands' crops too, where the
    /// head learns whether a crop shows the hand in view and each joint visible. With
    /// `--init W` of a network without one, the head starts afresh and the rest from W.
    #[arg(long)]
    pub presence: bool,
    /// For a network with a presence head: a hand in view counts as a positive of that head
    /// only where its crop shows at least 7 of its visible joints (docs/hands.md); validation
    /// keeps the image-level label.
    #[arg(long)]
    pub presence_in_crop: bool,
    /// Stop after this step of the schedule, its checkpoint saved (e.g. to share a long run
    /// between sessions); the same command without it resumes the schedule to its end.
    #[arg(long, value_name = "STEP", value_parser = clap::value_parser!(u64).range(1..))]
    pub stop_after: Option<u64>,
}

#[derive(Debug, Args)]
pub struct TrainHandDetectorArgs {
    /// Training dataset (`egomocap synth` folder, 256² renders); several folders (`--data A B`) train on all of
    /// them as one set.
    #[arg(long, value_name = "DIR", num_args = 1.., required = true)]
    pub data: Vec<PathBuf>,
    /// Validation dataset.
    #[arg(long, value_name = "DIR")]
    pub val: PathBuf,
    /// Preset (small, paper, tiny) or a JSON configuration file.
    #[arg(long, default_value = "small")]
    pub preset: String,
    /// Run folder: config, log, checkpoints, final weights, loss curve.
    #[arg(long, value_name = "RUN")]
    pub out: PathBuf,
    /// Optimiser steps.
    #[arg(long, default_value_t = 4000)]
    pub steps: u64,
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// Peak learning rate (Adam).
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Linear warm-up steps.
    #[arg(long, default_value_t = 200)]
    pub warmup: u64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Save a checkpoint every N steps.
    #[arg(long, default_value_t = 200)]
    pub checkpoint_every: u64,
    /// Validate every N steps.
    #[arg(long, default_value_t = 500)]
    pub validate_every: u64,
    /// Validation frames (evenly spaced).
    #[arg(long, default_value_t = 512)]
    pub val_frames: usize,
    /// Train without photometric augmentation.
    #[arg(long)]
    pub no_augment: bool,
    /// Weight of the heatmaps' cross-entropy against Gaussian targets (0 = the soft-argmax
    /// pixel loss and the in-view loss only).
    #[arg(long, default_value_t = 0.5)]
    pub heatmap_loss: f64,
    /// Start from a trained detector's weights (.safetensors, same backbone); its in-view head
    /// starts afresh (so a preset with another `in_view_head` can be trained on top) unless
    /// `--init-in-view` is given.
    #[arg(long, value_name = "W.safetensors")]
    pub init: Option<PathBuf>,
    /// With `--init`: take the in-view head from those weights too (same `in_view_head` kind),
    /// for a further stage of the same detector on new data.
    #[arg(long, requires = "init")]
    pub init_in_view: bool,
    /// Stop after this step of the schedule, its checkpoint saved (e.g. to share a long run
    /// between sessions); the same command without it resumes the schedule to its end.
    #[arg(long, value_name = "STEP", value_parser = clap::value_parser!(u64).range(1..))]
    pub stop_after: Option<u64>,
}

#[derive(Debug, Args)]
pub struct CalibrateDetectorArgs {
    #[command(flatten)]
    pub detector: DetectorWeightsArgs,
    /// Held-out synthetic datasets (`egomocap synth`): neither the detector's training nor its
    /// evaluation frames; several folders count as one set.
    #[arg(long, value_name = "DIR", num_args = 1.., required = true)]
    pub data: Vec<PathBuf>,
    /// Use every N-th frame.
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// Frames per forward pass.
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// Where to write the calibrated configuration (JSON).
    #[arg(long, value_name = "config.json")]
    pub out: PathBuf,
}

/// Which body network to run.
#[derive(Debug, Clone, Args)]
pub struct BodyWeightsArgs {
    /// Weights (.safetensors) of a run; default: the model shipped in the binary.
    #[arg(long, value_name = "W.safetensors", requires = "config")]
    pub weights: Option<PathBuf>,
    /// The network configuration of --weights (a run's config.json).
    #[arg(long, value_name = "config.json")]
    pub config: Option<PathBuf>,
    /// Frames per forward pass.
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// Test-time flip averaging: also predict each frame's mirror image (the world mirrored
    /// left–right, exact for the camera's principal point) and average the two; twice the time.
    #[arg(long)]
    pub flip_test: bool,
    /// Test-time roll averaging: also predict each frame as seen by the camera rolled by
    /// ± this many degrees about its optical axis and average the views; three times the
    /// time (with --flip-test every roll is mirrored too: six views); 0 = off.
    #[arg(long, value_name = "DEGREES", default_value_t = 0.0)]
    pub roll_test: f64,
}

#[derive(Debug, Args)]
pub struct EvalBodyArgs {
    #[command(flatten)]
    pub model: BodyWeightsArgs,
    /// A synthetic dataset (`egomocap synth` folder).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Evaluate this many evenly spaced frames (default: all).
    #[arg(long)]
    pub frames: Option<usize>,
    /// Print JSON (the keys of `egomocap eval --json`, plus "uncertainty").
    #[arg(long)]
    pub json: bool,
    /// Also write a contact sheet (PNG) of each motion's median-error and worst frame:
    /// predicted (red) and true (green) skeletons on the network input, with their MPJPE.
    #[arg(long, value_name = "PNG")]
    pub sheet: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
pub enum PredictCommand {
    /// 3D body joints of every frame, written as a pose file (docs/pose-file.md).
    Body(PredictBodyArgs),
    /// Body and both hands of every frame — hand detector, undistorted hand crops, 3D hand
    /// pose, attached at the body's wrists — written as a pose file (docs/pose-file.md).
    WholeBody(PredictWholeBodyArgs),
}

#[derive(Debug, Args)]
pub struct PredictWholeBodyArgs {
    #[command(flatten)]
    pub model: BodyWeightsArgs,
    #[command(flatten)]
    pub hands: HandWeightsArgs,
    #[command(flatten)]
    pub detector: DetectorWeightsArgs,
    #[command(flatten)]
    pub io: PredictIoArgs,
}

#[derive(Debug, Args)]
pub struct PredictBodyArgs {
    #[command(flatten)]
    pub model: BodyWeightsArgs,
    #[command(flatten)]
    pub io: PredictIoArgs,
}

/// What `predict` reads and writes.
#[derive(Debug, Args)]
pub struct PredictIoArgs {
    /// A synthetic dataset folder, or a folder of images (256² network inputs or full frames
    /// with the calibration's size, e.g. 1280×1024, from which the hand crops are then cut).
    #[arg(long, value_name = "DIR")]
    pub input: PathBuf,
    /// The pose file to write (.npz).
    #[arg(long, value_name = "poses.npz")]
    pub out: PathBuf,
    /// OCamCalib calibration of the camera (1280×1024) the frames come from; default: the
    /// dataset's meta.json calibration, else the built-in 01_12 camera.
    #[arg(long, value_name = "CALIB.json")]
    pub calib: Option<PathBuf>,
    /// Also print the pose file on stdout as one JSON object (its arrays under their names).
    #[arg(long)]
    pub json: bool,
    /// Skip unreadable images (listed at the end) instead of stopping at the first.
    #[arg(long)]
    pub skip_bad: bool,
    /// Stop once this many input frames are done (at the end of that batch), keeping them in
    /// OUT.partial/; the same command without the flag goes on from there. An interrupted
    /// run (Ctrl-C) resumes the same way, from its last save (every 256 frames).
    #[arg(long, value_name = "FRAMES", value_parser = clap::value_parser!(u64).range(1..))]
    pub stop_after: Option<u64>,
}

#[derive(Debug, Subcommand)]
pub enum TrainCommand {
    /// The single-frame body network (FisheyeViT + pixel-aligned 3D heatmap).
    Body(TrainBodyArgs),
    /// The whole-body motion diffusion prior (EDGE-style denoiser).
    Prior(TrainPriorArgs),
    /// The 3D hand-pose network on undistorted hand crops (data: `egomocap synth --hand-crops`).
    HandPose(TrainHandPoseArgs),
    /// The hand detector: 2D keypoints of both hands and their in-view flags from the 256²
    /// fisheye input.
    HandDetector(TrainHandDetectorArgs),
    /// Fits the hand detector's in-view calibration (a logistic map of each hand's in-view
    /// logit, Platt scaling) on frames it was not trained on, and writes the detector's
    /// configuration with it; put that beside the weights as config.json.
    CalibrateDetector(CalibrateDetectorArgs),
    /// Writes a run's latest checkpoint as safetensors weights (a run stopped early); for a
    /// prior run, `--out` is a model folder (prior.json + model.safetensors).
    Export {
        /// The run folder.
        run: PathBuf,
        #[arg(long, value_name = "W.safetensors")]
        out: PathBuf,
    },
    /// Averages weights element-wise (safetensors of one network, e.g. checkpoints a run kept
    /// with `--keep-checkpoints`): stochastic weight averaging of a run's last steps.
    Average {
        /// The weights files (two or more, same tensor names and shapes, float32).
        #[arg(required = true, num_args = 2..)]
        weights: Vec<PathBuf>,
        #[arg(long, value_name = "W.safetensors")]
        out: PathBuf,
    },
    /// Draws the loss curve of any run (body, hand-pose, hand-detector, prior), or of a model
    /// trained in stages: each run's log continues the previous one's steps (a run started
    /// with `--init` from the one before).
    Curve {
        /// The run folders, in training order (with --compare: the runs to compare).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[arg(long, value_name = "loss.png")]
        out: PathBuf,
        /// Draw each run as its own curve, for an ablation: the running mean of its training
        /// loss as a line and its validation values as dots, one colour per run, named by
        /// its folder; the runs must be of one network.
        #[arg(long)]
        compare: bool,
    },
}

#[derive(Debug, Args)]
pub struct TrainBodyArgs {
    /// Training dataset (`egomocap synth` folder); several folders (`--data A B`) train on all of
    /// them as one set.
    #[arg(long, value_name = "DIR", num_args = 1.., required = true)]
    pub data: Vec<PathBuf>,
    /// Validation dataset.
    #[arg(long, value_name = "DIR")]
    pub val: PathBuf,
    /// Preset (paper, small, small-deep, plain-vit, mlp-head, tiny) or a JSON configuration file.
    #[arg(long, default_value = "small")]
    pub preset: String,
    /// Run folder: config, log, checkpoints, final weights, loss curve.
    #[arg(long, value_name = "RUN")]
    pub out: PathBuf,
    /// Optimiser steps.
    #[arg(long, default_value_t = 4000)]
    pub steps: u64,
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// Peak learning rate (Adam).
    #[arg(long, default_value_t = 5e-4)]
    pub lr: f64,
    /// Linear warm-up steps.
    #[arg(long, default_value_t = 200)]
    pub warmup: u64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Save a checkpoint every N steps.
    #[arg(long, default_value_t = 200)]
    pub checkpoint_every: u64,
    /// Validate every N steps.
    #[arg(long, default_value_t = 500)]
    pub validate_every: u64,
    /// Validation frames (evenly spaced).
    #[arg(long, default_value_t = 512)]
    pub val_frames: usize,
    /// Train without photometric augmentation.
    #[arg(long)]
    pub no_augment: bool,
    /// Weight of the auxiliary 2D loss on the soft-argmax pixels (1 mm per pixel); 0 = the
    /// original's 3D loss only.
    #[arg(long, default_value_t = 1.0)]
    pub uv_loss: f64,
    /// Weight of the auxiliary heatmap loss: each joint's voxel softmax against a Gaussian
    /// (σ 1 voxel) around its labelled voxel, cross-entropy in nats added to the metres of the
    /// 3D loss; 0 = off, the original's loss (heatmap presets only).
    #[arg(long, default_value_t = 0.2)]
    pub heatmap_loss: f64,
    /// Start from these weights (same preset) instead of random ones, e.g. the shipped model.
    #[arg(long, value_name = "W.safetensors")]
    pub init: Option<PathBuf>,
    /// Grow a trained network deeper: the `--init` weights may have fewer ViT blocks than the
    /// preset (all else the same); the blocks they lack start as identities (zero output
    /// projections), so training starts from exactly their predictions.
    #[arg(long, requires = "init")]
    pub init_deeper: bool,
    /// Also keep each checkpoint's weights as RUN/checkpoints/step-NNNNNN.safetensors (for
    /// `egomocap train average`).
    #[arg(long)]
    pub keep_checkpoints: bool,
    /// Mirror augmentation: about half the frames are shown as their mirror image through the
    /// mirrored patch grid, labels mirrored and left and right swapped (fisheye presets only).
    #[arg(long)]
    pub mirror: bool,
    /// Stop after this step of the schedule, its checkpoint saved (e.g. to export the weights
    /// part-way with `train export`, or to share a long run between sessions); the same
    /// command without it resumes the schedule.
    #[arg(long, value_name = "STEP", value_parser = clap::value_parser!(u64).range(1..))]
    pub stop_after: Option<u64>,
}

/// Which motion file and how to read it.
#[derive(Debug, Clone, Args)]
pub struct MotionArgs {
    /// A .bvh, .amc (its .asf beside it or --asf) or DeepMimic .txt clip (--character or beside it).
    pub file: PathBuf,
    /// The ASF skeleton of an AMC file.
    #[arg(long, value_name = "FILE.asf")]
    pub asf: Option<PathBuf>,
    /// The DeepMimic character file of a clip.
    #[arg(long, value_name = "char.txt")]
    pub character: Option<PathBuf>,
    /// Metres per BVH unit (default: guessed from the skeleton's height).
    #[arg(long)]
    pub bvh_scale: Option<f64>,
}

#[derive(Debug, Subcommand)]
pub enum MocapCommand {
    /// Prints a motion's format, skeleton, frames, frame rate and recognised body profile as JSON.
    Info {
        #[command(flatten)]
        motion: MotionArgs,
    },
    /// Retargets a motion onto a synthetic subject and draws its body-15 and hands as the
    /// head-mounted fisheye camera sees them: a contact sheet of evenly spaced frames.
    View {
        #[command(flatten)]
        motion: MotionArgs,
        /// Output PNG.
        #[arg(long, value_name = "SHEET.png")]
        out: PathBuf,
        /// Frames on the sheet.
        #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u32).range(1..=64))]
        frames: u32,
        /// Seed of the subject, camera mount and finger motion.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Ray-trace the subject in a random room instead of drawing the skeleton.
        #[arg(long)]
        render: bool,
    },
}

/// Which calibration to use and how the image was derived from the calibrated one.
#[derive(Debug, Clone, Args)]
pub struct CalibArgs {
    /// Calibration JSON (OCamCalib like ../shared/data/calibration, or {"model": "kannala-brandt", ...});
    /// default: the built-in EgoWholeMocap head-mounted camera (fisheye.calibration_01_12.json).
    #[arg(long, value_name = "FILE")]
    pub calib: Option<PathBuf>,
    /// The image was cropped from the calibrated one: X,Y,W,H in calibrated pixels.
    #[arg(long, value_name = "X,Y,W,H", value_parser = parse_u32s::<4>)]
    pub crop: Option<[u32; 4]>,
    /// The (cropped) image was resized to W,H pixels.
    #[arg(long, value_name = "W,H", value_parser = parse_u32s::<2>)]
    pub resize: Option<[u32; 2]>,
}

#[derive(Debug, Subcommand)]
pub enum CameraCommand {
    /// stdin `[[x, y, z], ...]` (metres, camera frame) → stdout `[[u, v], ...]` (pixels).
    Project {
        #[command(flatten)]
        calib: CalibArgs,
        /// Refuse points outside the calibrated field of view instead of extrapolating the lens.
        #[arg(long)]
        checked: bool,
    },
    /// stdin `[[u, v, d], ...]` (pixels, distance to the optical centre in metres) → stdout `[[x, y, z], ...]`.
    Unproject {
        #[command(flatten)]
        calib: CalibArgs,
        /// Refuse pixels outside the calibrated field of view instead of extrapolating the lens.
        #[arg(long)]
        checked: bool,
    },
    /// Prints the camera's model, image size, principal point and field of view as JSON.
    Info {
        #[command(flatten)]
        calib: CalibArgs,
    },
}

#[derive(Debug, Clone, Args)]
pub struct GridArgs {
    /// N: patches per side.
    #[arg(long, default_value_t = 16)]
    pub patches: usize,
    /// M: samples per patch side.
    #[arg(long, default_value_t = 16)]
    pub patch_size: usize,
    /// l: half-extent of a patch on the unit sphere's tangent plane (0.2 ⇒ ±11.3°).
    #[arg(long, default_value_t = 0.2)]
    pub half_extent: f64,
}

#[derive(Debug, Args)]
pub struct PatchGridArgs {
    #[command(flatten)]
    pub calib: CalibArgs,
    #[command(flatten)]
    pub grid: GridArgs,
    /// Output .npy: float64 (N·N, M, M, 2) of (u, v) full-resolution pixels; patch n = j·N + i.
    #[arg(long, value_name = "G.npy")]
    pub out: PathBuf,
    /// Also write each patch's tangent frame: float64 (N·N, 3, 3), columns right, down, ray
    /// (camera frame), i.e. the rotation from patch to camera coordinates.
    #[arg(long, value_name = "F.npy")]
    pub frames: Option<PathBuf>,
    /// Write the reference's normalised values g = (p − image centre)/(side/2) instead of pixels
    /// (what EgoWholeMocap checkpoints store as `patches_2d`).
    #[arg(long)]
    pub normalised: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PatchSource {
    /// Sample the 256×256 network input exactly as the reference does (what the network sees).
    Network,
    /// Sample the full-resolution masked image (sharper, for inspection).
    Full,
}

#[derive(Debug, Args)]
pub struct UndistortArgs {
    #[command(flatten)]
    pub calib: CalibArgs,
    #[command(flatten)]
    pub grid: GridArgs,
    /// Fisheye image (PNG or JPEG) with the calibration's aspect ratio.
    #[arg(long, value_name = "IMG")]
    pub image: PathBuf,
    /// Output PNG: the N×N mosaic of undistorted M×M patches.
    #[arg(long, value_name = "OUT.png")]
    pub out: PathBuf,
    /// Also write the fisheye image with the patch grid drawn on it; without a path, next to
    /// --out as `<name>_overlay.png`.
    #[arg(long, value_name = "OVERLAY.png")]
    pub overlay: Option<Option<PathBuf>>,
    /// Which image the patches are sampled from.
    #[arg(long, value_enum, default_value_t = PatchSource::Network)]
    pub source: PatchSource,
    /// Enlarge the mosaic by this integer factor (nearest neighbour) so patches are visible.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=16))]
    pub zoom: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SkeletonArg {
    /// 15 body joints (mo2cap2 order): MPJPE, PA-MPJPE, BA-MPJPE.
    Body,
    /// 21 hand joints (MANO order): wrist-aligned MPJPE, PA-MPJPE.
    Hand,
}

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct EvalArgs {
    #[command(subcommand)]
    pub what: Option<EvalCommand>,
    /// Predicted joints, .npy (F, J, 3) float32 or float64, metres.
    #[arg(long, value_name = "P.npy", required = true)]
    pub pred: Option<PathBuf>,
    /// Ground-truth joints, same shape.
    #[arg(long, value_name = "G.npy", required = true)]
    pub gt: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = SkeletonArg::Body)]
    pub skeleton: SkeletonArg,
    /// Print JSON {"mpjpe_mm", "pa_mpjpe_mm", "ba_mpjpe_mm", ...} instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Folder for the demo's pictures.
    #[arg(long, default_value = "demo_out")]
    pub out: PathBuf,
    #[command(flatten)]
    pub calib: CalibArgs,
    /// Rays per pixel along each axis when rendering (anti-aliasing).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub samples: u32,
}

fn parse_u32s<const N: usize>(text: &str) -> Result<[u32; N], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "expected {N} comma-separated whole numbers, got {text:?}"
        ));
    }
    let mut out = [0u32; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse()
            .map_err(|_| format!("{p:?} is not a whole number"))?;
    }
    Ok(out)
}

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SynthArgs {
    #[command(subcommand)]
    pub command: Option<SynthCommand>,
    #[command(flatten)]
    pub generate: SynthGenerateArgs,
}

/// Where the recorded hands' wrists go (`synth --leap-wrist`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LeapWristArg {
    /// 0.88 × the middle finger behind the middle knuckle, towards the carpal points or the
    /// palm point (a palm as long as the procedural hand's).
    Metacarpal,
    /// 2·palm − middle knuckle (or the carpal points' mean): the placement of the datasets
    /// rendered before 2026-12-21, about 42 mm behind the knuckle; to reproduce them.
    PalmDoubled,
}

impl From<LeapWristArg> for egomocap_skeleton::mocap::leap::LeapWrist {
    fn from(a: LeapWristArg) -> Self {
        match a {
            LeapWristArg::Metacarpal => Self::Metacarpal,
            LeapWristArg::PalmDoubled => Self::PalmDoubled,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SynthSize {
    /// The network's 256×256 input crop.
    #[value(name = "256")]
    Crop256,
    /// The full 1280×1024 fisheye image.
    Full,
}

#[derive(Debug, Clone, Args)]
pub struct SynthGenerateArgs {
    /// Output folder (created; an existing dataset with the same settings is resumed).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Number of sequences.
    #[arg(long, default_value_t = 10)]
    pub sequences: usize,
    /// Frames per sequence (fewer when a clip is shorter).
    #[arg(long, default_value_t = 150)]
    pub frames: usize,
    /// Seed of everything random.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Image size.
    #[arg(long, value_enum, default_value_t = SynthSize::Crop256)]
    pub size: SynthSize,
    /// Rays per pixel along each axis (anti-aliasing).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=4))]
    pub samples: u32,
    /// Frame rate of the dataset.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Motion files or folders of them (.bvh, .amc + .asf, DeepMimic .txt); default: ../shared/data/mocap.
    #[arg(long, num_args = 1.., value_name = "PATH")]
    pub motions: Vec<PathBuf>,
    /// Leap Motion hand takes (.csv files or folders) that fingers may play, each hand with
    /// probability ½ (e.g. ../shared/data/hands/leap); default: procedural grips only.
    #[arg(long, num_args = 1.., value_name = "PATH")]
    pub hands: Vec<PathBuf>,
    /// Also write 16-bit depth PNGs (millimetres to the optical centre, 0 = nothing).
    #[arg(long)]
    pub depth: bool,
    /// Also write 8-bit part-segmentation PNGs (0 background, 1 head, 2 torso, ... 13 left hand, 14 right hand, 15 scene).
    #[arg(long)]
    pub segmentation: bool,
    /// Share of sequences (0-1) performing a procedural action (reach, wave, bend, squat, sit,
    /// look around, type at a desk, read) instead of a mocap clip.
    #[arg(long, default_value_t = 0.35)]
    pub procedural: f64,
    /// Share of sequences (0-1) whose wearer looks elsewhere than the clip's actor: a random
    /// head pitch (-15° to 55° further down) and yaw (±35°) with a slow wander, so the camera
    /// sees the body from more directions than the mocap clips' gaze gives. Drawn apart from
    /// everything else: 0 (the default) gives the same frames as before the option.
    #[arg(long, default_value_t = 0.0)]
    pub head_look: f64,
    /// Share of the mocap sequences (0-1) whose limbs are jittered: each shoulder and hip
    /// turned (up to 35°) and each elbow and knee bent further (up to 40°), slowly wandering,
    /// for poses the clips do not have. Drawn apart from everything else; 0 (the default)
    /// gives the same frames as before the option.
    #[arg(long, default_value_t = 0.0)]
    pub limb_jitter: f64,
    /// Share of the procedural hands (0-1) whose fingers are jittered: each finger curled
    /// further or less (up to 60°, its joints together), each joint bent (up to 16°) and the
    /// finger spread (up to 14°), slowly wandering, for finger poses beyond the six grips.
    /// Drawn apart from everything else; 0 (the default) gives the same frames as before the
    /// option. Recorded (Leap) hands are left as they are.
    #[arg(long, default_value_t = 0.0)]
    pub finger_jitter: f64,
    /// Share of the procedural hands (0-1) whose grips are random instead of the six named
    /// ones: each finger extended, half-bent or curled on its own (hooked or flat at times),
    /// the fingers spread from closed to splayed and the thumb anywhere in its range, for
    /// finger poses such as a gun or a splayed hand. `--finger-jitter` applies on top. Drawn
    /// apart from everything else; 0 (the default) gives the same frames as before the
    /// option. Recorded (Leap) hands are left as they are.
    #[arg(long, default_value_t = 0.0)]
    pub random_grips: f64,
    /// Where the recorded (Leap) hands' wrists go; the takes have none.
    #[arg(long, value_enum, default_value = "metacarpal")]
    pub leap_wrist: LeapWristArg,
    /// Share of the procedural sequences (0-1) that move the legs instead: marching or running
    /// on the spot (knees up in turn, arms swinging) and kicks (front, side, back). 0 (the
    /// default) gives the same frames as before the option; above 0 the subjects and rooms
    /// are drawn differently too.
    #[arg(long, default_value_t = 0.0)]
    pub leg_actions: f64,
    /// Share of the other procedural sequences (0-1) that bring one hand or both up to the
    /// face instead (drinking, a phone held close, touching the glasses or the headset), so
    /// that hands a few centimetres from the lens — large and strongly distorted in the
    /// fisheye — are in the data. 0 (the default) gives the same frames as before the option.
    #[arg(long, default_value_t = 0.0)]
    pub face_actions: f64,
    /// Render without camera effects (exposure, white balance, blur, sensor noise).
    #[arg(long)]
    pub no_effects: bool,
    /// Also render both hands' undistorted crops of this side in pixels (the hand networks'
    /// training data; the original crops 256).
    #[arg(long, value_name = "PIXELS", value_parser = clap::value_parser!(u32).range(8..=512))]
    pub hand_crops: Option<u32>,
    /// Detector-like error of the crop boxes: centre shift up to this share of the box side,
    /// side scaled within 1 ± this.
    #[arg(long, default_value_t = 0.1)]
    pub crop_jitter: f64,
}

#[derive(Debug, Subcommand)]
pub enum SynthCommand {
    /// A contact sheet of random frames with their 2D labels drawn.
    Preview {
        /// The dataset folder.
        dir: PathBuf,
        #[arg(long, value_name = "SHEET.png")]
        out: PathBuf,
        /// Frames on the sheet.
        #[arg(long, default_value_t = 16)]
        frames: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Show the hand crops (datasets made with --hand-crops) with their joints instead.
        #[arg(long)]
        hands: bool,
    },
    /// Frames, per-joint visibility rates and joint distance ranges, as JSON.
    Stats {
        /// The dataset folder.
        dir: PathBuf,
    },
}

/// Where motions come from, and which are held out for testing.
#[derive(Debug, Clone, Args)]
pub struct MotionCorpusArgs {
    /// Mocap files or folders (default: ../shared/data/mocap).
    #[arg(long, value_name = "PATH", num_args = 1..)]
    pub motions: Vec<PathBuf>,
    /// Leap hand takes or folders (default: ../shared/data/hands/leap when it exists).
    #[arg(long, value_name = "PATH", num_args = 1..)]
    pub hands: Vec<PathBuf>,
    /// Where the Leap hands' wrists go (`palm-doubled`: as the shipped prior was trained,
    /// before 2026-12-21).
    #[arg(long, value_enum, default_value = "metacarpal")]
    pub leap_wrist: LeapWristArg,
    /// File names of the clips kept out of training (the test motions; the synthetic
    /// validation set's clips).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "131_02.bvh,humanoid3d_run.txt,humanoid3d_spinkick.txt,humanoid3d_zombie_walk.txt"
    )]
    pub test_clips: Vec<String>,
    /// File names of the hand takes kept out of training.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "pinch.csv,gun.csv,flapping.csv"
    )]
    pub test_hands: Vec<String>,
    /// Share of procedural whole-body actions among the sequences.
    #[arg(long, default_value_t = 0.35)]
    pub procedural: f64,
}

#[derive(Debug, Args)]
pub struct TrainPriorArgs {
    /// Preset (paper, small, tiny) or a JSON configuration file.
    #[arg(long, default_value = "small")]
    pub preset: String,
    /// Run folder: prior.json, log, checkpoints, final weights, loss curve.
    #[arg(long, value_name = "RUN")]
    pub out: PathBuf,
    #[command(flatten)]
    pub corpus: MotionCorpusArgs,
    /// Training sequences drawn (random subject, rig, speed, mirroring, fingers each).
    #[arg(long, default_value_t = 2000)]
    pub sequences: usize,
    /// Frames per sequence (at 30 frames/s; clips shorter than this give fewer).
    #[arg(long, default_value_t = 150)]
    pub frames: usize,
    #[arg(long, default_value_t = 3000)]
    pub steps: u64,
    /// Windows per step.
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    #[arg(long, default_value_t = 4e-4)]
    pub lr: f64,
    #[arg(long, default_value_t = 200)]
    pub warmup: u64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 250)]
    pub checkpoint_every: u64,
    #[arg(long, default_value_t = 250)]
    pub validate_every: u64,
    /// Held-out validation windows.
    #[arg(long, default_value_t = 64)]
    pub val_windows: usize,
    /// Stop after this step of the schedule, its checkpoint saved (e.g. to share a long run
    /// between sessions); the same command without it resumes the schedule to its end.
    #[arg(long, value_name = "STEP", value_parser = clap::value_parser!(u64).range(1..))]
    pub stop_after: Option<u64>,
    /// Conditioned presets: grow from this unconditional prior (a model folder, or its
    /// model.safetensors with prior.json beside it), which it starts as; its normalisation
    /// is kept.
    #[arg(long, value_name = "PRIOR")]
    pub init: Option<PathBuf>,
    /// Conditioned presets: share of training windows without an observation (the prior's
    /// unconditional mode).
    #[arg(long, default_value_t = 0.15)]
    pub null_share: f64,
    /// Conditioned presets: also learn from recorded estimates, a pose file and the dataset
    /// whose labels are its truth (e.g. `predict whole-body` of a synthetic dataset).
    #[arg(long, num_args = 2, value_names = ["POSES.npz", "DATASET"])]
    pub recorded: Vec<PathBuf>,
    /// Share of the observed training windows drawn from --recorded (the rest simulated).
    #[arg(long, default_value_t = 0.5)]
    pub recorded_share: f64,
}

/// The refinement methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RefineMethod {
    /// The motion prior, trusting each joint by its uncertainty.
    Diffusion,
    /// Gaussian smoothing over time.
    Gaussian,
    /// The motion prior with one u for every joint (no uncertainty).
    Fixed,
}

/// How uncertainties become blend weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MappingArg {
    /// The paper: u = scale · uncertainty.
    Paper,
    /// The public code: u = 0.005 (1 − c / max c), c = 1 − uncertainty.
    Code,
}

/// Where the sampler starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InitArg {
    /// The observation noised to the start step.
    Observation,
    /// Pure noise, as the original.
    Noise,
}

/// Settings of the refinement shared by `refine` and `eval prior`.
#[derive(Debug, Clone, Args)]
pub struct RefineOptions {
    /// The prior: a run or model folder, or its model.safetensors (prior.json beside it);
    /// default: the prior shipped in the binary.
    #[arg(long, value_name = "DIR|W.safetensors")]
    pub weights: Option<PathBuf>,
    /// First denoising step (the original: 100), 1 to the prior's T.
    #[arg(long, default_value_t = 100, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub steps: usize,
    /// Denoiser passes per window with the fast strided (DDIM) sampler, at most one per step
    /// (more passes than --steps take every step); 0 = every step (the original). The default, 20 passes × 4 averaged samples, beat the original's 100 steps ×
    /// 1 sample on the held-out bench (docs/motion-prior.md).
    #[arg(long, default_value_t = 20)]
    pub passes: usize,
    /// Fresh-noise scale η of the fast sampler's jumps: 0 = deterministic DDIM, 1 = the DDPM
    /// posterior's variance (measured best, docs/motion-prior.md).
    #[arg(long, default_value_t = 1.0)]
    pub eta: f64,
    /// Independent samples per window, averaged (1 = the original; K samples cost K times the
    /// denoiser passes).
    #[arg(long, default_value_t = 4, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub samples: usize,
    #[arg(long, value_enum, default_value_t = MappingArg::Paper)]
    pub mapping: MappingArg,
    /// u = scale · uncertainty with --mapping paper (default: the prior's recommended scale,
    /// else the paper's 0.05; `eval prior` tunes it when not given).
    #[arg(long)]
    pub scale: Option<f64>,
    /// Sigmoid slope k of the blend weight.
    #[arg(long, default_value_t = 0.1)]
    pub k: f64,
    #[arg(long, value_enum, default_value_t = InitArg::Observation)]
    pub init: InitArg,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Windows per denoiser pass.
    #[arg(long, default_value_t = 8, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub batch: usize,
    /// Do not pull the samples towards the observation (Eq. 6–7); a conditioned prior still
    /// reads it through its input.
    #[arg(long)]
    pub no_blend: bool,
    /// Sample a conditioned prior without showing it the observation (its unconditional
    /// mode); no effect on an unconditional prior.
    #[arg(long)]
    pub unobserved: bool,
}

#[derive(Debug, Args)]
pub struct RefineArgs {
    /// Pose file to refine (docs/pose-file.md).
    #[arg(long, value_name = "poses.npz")]
    pub input: PathBuf,
    /// Refined pose file.
    #[arg(long, value_name = "refined.npz")]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value_t = RefineMethod::Diffusion)]
    pub method: RefineMethod,
    #[command(flatten)]
    pub refine: RefineOptions,
    /// Gaussian smoothing σ in frames (--method gaussian; default: the shipped prior's tuned
    /// value, else 2).
    #[arg(long)]
    pub sigma: Option<f64>,
    /// The one u of --method fixed (default: the prior's tuned value, else 0.01).
    #[arg(long)]
    pub fixed_u: Option<f64>,
    /// Gaussian smoothing σ in frames of each hand's in-view probability over its sequence
    /// (whatever --method); 0 = off. The default was the best on the recorded estimates of
    /// training clips (docs/hands.md, "Over time").
    #[arg(long, value_name = "FRAMES", default_value_t = 1.0)]
    pub in_view_sigma: f64,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
    /// Stop after the sequence that reaches this many frames, keeping the refined ones in
    /// OUT.partial/; the same command without the flag goes on from there. An interrupted
    /// run (Ctrl-C) resumes the same way, from its last save (every 256 frames or so).
    #[arg(long, value_name = "FRAMES", value_parser = clap::value_parser!(u64).range(1..))]
    pub stop_after: Option<u64>,
}

#[derive(Debug, Args)]
pub struct EvalPriorArgs {
    #[command(flatten)]
    pub refine: RefineOptions,
    #[command(flatten)]
    pub corpus: MotionCorpusArgs,
    /// Test sequences (held-out clips, simulated errors).
    #[arg(long, default_value_t = 24)]
    pub sequences: usize,
    /// Validation sequences (training clips, another seed) for tuning the baselines.
    #[arg(long, default_value_t = 8)]
    pub val_sequences: usize,
    #[arg(long, default_value_t = 150)]
    pub frames: usize,
    /// Seed of the test motions and their simulated errors.
    #[arg(long, default_value_t = 7)]
    pub data_seed: u64,
    /// Denoiser passes of the fast variant.
    #[arg(long, default_value_t = 20)]
    pub fast_passes: usize,
    /// Also score the mean of this many fast samples per window (with and without the
    /// uncertainty); 1 = no such rows.
    #[arg(long, default_value_t = 4)]
    pub mean_of: usize,
    /// Only the fast sampler's rows (skip every method that runs all the steps).
    #[arg(long)]
    pub fast_only: bool,
    /// The body network's pose file of a synthetic dataset (instead of simulated errors).
    #[arg(long, value_name = "poses.npz", requires = "data")]
    pub predictions: Option<PathBuf>,
    /// The dataset the predictions were made on (its labels are the truth).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}
