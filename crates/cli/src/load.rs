//! Networks, stages, priors and cameras as the command line's arguments ask for them, shared by
//! the commands (this module imports none of them). The arguments' errors name the flag.

use std::path::Path;

use anyhow::Result;
use egomocap_geometry::{OcamCalib, PatchGrid, PatchGridSpec};
use egomocap_nets::hands::model::{HandDetectorModel, HandPoseModel};
use egomocap_nets::predict::BodyModel;
use egomocap_nets::prior::PriorModel;
use egomocap_pipeline::hands::{HandStage, InViewSource};
use egomocap_pipeline::refine::{MappingKind, PriorOptions, RefineMethod, RefinerSettings};
use egomocap_pipeline::Pipeline;
use egomocap_tflite::shipped::{PLAN_FILE, WEIGHTS_FILE};
use egomocap_tflite::HandLandmarkNet;

use crate::args::{
    BodyWeightsArgs, CropsFrom, DetectorWeightsArgs, GridArgs, HandModel, HandWeightsArgs, InitArg,
    MappingArg, RefineOptions,
};
use crate::bad_input;
use crate::io::Camera;

/// The requested body network: `--weights` (with its run's configuration, or `--config`), or
/// the shipped one, with its test-time averaging.
pub fn body_model(args: &BodyWeightsArgs) -> Result<BodyModel> {
    if args.batch == 0 {
        return Err(bad_input!("--batch must be at least 1"));
    }
    let model = match &args.weights {
        Some(w) => {
            if !w.exists() {
                return Err(bad_input!(
                    "--weights {}: no such file or folder",
                    w.display()
                ));
            }
            BodyModel::load(w, args.config.as_deref()).map_err(|e| bad_input!("{e}"))?
        }
        None => BodyModel::shipped()?,
    };
    model
        .with_flip_test(args.flip_test)
        .map_err(|e| bad_input!("--flip-test: {e}"))?
        .with_roll_test(args.roll_test)
        .map_err(|e| bad_input!("--roll-test: {e}"))
}

/// The detector of `--detector-weights`, else the shipped one.
pub fn detector_model(args: &DetectorWeightsArgs) -> Result<HandDetectorModel> {
    match &args.detector_weights {
        Some(w) => HandDetectorModel::load(w).map_err(|e| bad_input!("{e}")),
        None => HandDetectorModel::shipped().map_err(|e| bad_input!("{e}")),
    }
}

/// The hand-pose model of `--hand-weights`, else the shipped one.
pub fn hand_model(args: &HandWeightsArgs) -> Result<HandPoseModel> {
    match &args.hand_weights {
        Some(w) => HandPoseModel::load(w).map_err(|e| bad_input!("{e}")),
        None => HandPoseModel::shipped().map_err(|e| bad_input!("{e}")),
    }
}

/// MediaPipe's landmark network for `--hand-model mediapipe`: `--mediapipe-model DIR`, else
/// the one built into the binary.
pub fn landmark_net(args: &HandWeightsArgs) -> Result<HandLandmarkNet> {
    let device = egomocap_nets::compute::device();
    match &args.mediapipe_model {
        Some(dir) => HandLandmarkNet::load(&dir.join(PLAN_FILE), &dir.join(WEIGHTS_FILE), &device)
            .map_err(|e| bad_input!("--mediapipe-model: {e}")),
        None => egomocap_tflite::shipped::hand_landmarks(&device)
            .map_err(|e| bad_input!("--hand-model mediapipe: {e}")),
    }
}

/// The hands stage: detector and hand-pose network, with the flags' settings.
pub fn hand_stage(pose: &HandWeightsArgs, detector: &DetectorWeightsArgs) -> Result<HandStage> {
    let stage = HandStage::new(detector_model(detector)?, hand_model(pose)?)
        .with_flip_test(detector.detector_flip_test)
        .with_turn_test(pose.hand_turn_test)
        .map_err(|e| bad_input!("--hand-turn-test: {e}"))?
        .with_recrop((pose.hand_recrop != 0.0).then_some(pose.hand_recrop))
        .map_err(|e| bad_input!("--hand-recrop: {e}"))?
        .with_in_view(InViewSource::parse(&pose.in_view).map_err(|e| bad_input!("--in-view: {e}"))?)
        .with_crops_from_input(pose.hand_crops_from == CropsFrom::Input);
    let stage = match pose.hand_model {
        HandModel::Egomocap => stage,
        // MediaPipe's network saw sharp photographs: its crops come from the full frames
        // wherever they are given, whatever --hand-crops-from says.
        HandModel::Mediapipe => stage
            .with_crops_from_input(false)
            .with_mediapipe(landmark_net(pose)?),
    };
    match detector.box_enlarge {
        Some(f) => stage
            .with_box_enlarge(f)
            .map_err(|e| bad_input!("--box-enlarge: {e}")),
        None => Ok(stage),
    }
}

/// `body` (and `hands`) for the frames of `input`: their camera chosen (`--calib`, else the
/// dataset's, else the body network's own; a note on stderr when it is not the network's
/// lens). Returns the pipeline and how the camera was chosen.
pub fn for_frames(
    body: BodyModel,
    hands: Option<HandStage>,
    calib: Option<&Path>,
    input: &Path,
) -> Result<(Pipeline, String)> {
    let pipeline = Pipeline::new(body, hands);
    let (camera, camera_name) = pipeline.camera_for(calib, input)?;
    if let Some(note) = egomocap_pipeline::camera::other_lens_note(pipeline.body(), &camera) {
        eprintln!("note: {note}");
    }
    let pipeline = pipeline
        .with_camera(camera)
        .map_err(|e| bad_input!("{camera_name}: {e}"))?;
    Ok((pipeline, camera_name))
}

/// An OCamCalib calibration file (`egomocap_pipeline::camera::load_ocam`).
pub fn ocam(path: &Path) -> Result<OcamCalib> {
    Ok(egomocap_pipeline::camera::load_ocam(path)?)
}

/// The prior asked for, with the first step checked against its schedule.
pub fn prior(o: &RefineOptions) -> Result<PriorModel> {
    let model = egomocap_pipeline::refine::load_prior(o.weights.as_deref())?;
    let big_t = model.meta.config.diffusion_steps;
    if o.steps > big_t {
        return Err(bad_input!(
            "--steps {}: the prior's schedule has {big_t} steps; the first step lies in 1..={big_t}",
            o.steps
        ));
    }
    Ok(model)
}

/// The prior `refine --method` needs: the Gaussian baseline none (but takes its tuned σ from
/// the shipped one when there is one), the others [`prior`].
pub fn refine_prior(
    method: crate::args::RefineMethod,
    o: &RefineOptions,
) -> Result<Option<PriorModel>> {
    Ok(match (method, &o.weights) {
        (crate::args::RefineMethod::Gaussian, None) => PriorModel::shipped().ok(),
        _ => Some(prior(o)?),
    })
}

/// The prior's sampling settings of the flags.
pub fn prior_options(o: &RefineOptions) -> PriorOptions {
    PriorOptions {
        start_step: o.steps,
        passes: o.passes,
        eta: o.eta,
        samples: o.samples,
        mapping: match o.mapping {
            MappingArg::Paper => MappingKind::Paper,
            MappingArg::Code => MappingKind::Code,
        },
        scale: o.scale,
        k: o.k,
        init: match o.init {
            InitArg::Observation => egomocap_nets::prior::Init::Observation,
            InitArg::Noise => egomocap_nets::prior::Init::Noise,
        },
        seed: o.seed,
        batch: o.batch,
        blend: !o.no_blend,
        observe: !o.unobserved,
    }
}

/// The refinement of `refine`'s flags (each checked, named when refused).
pub fn refiner_settings(
    method: crate::args::RefineMethod,
    o: &RefineOptions,
    fps: Option<f64>,
    sigma: Option<f64>,
    fixed_u: Option<f64>,
    in_view_sigma: Option<f64>,
) -> Result<RefinerSettings> {
    for (flag, v, ok) in [
        ("--fps", fps, fps.is_none_or(|f| f.is_finite() && f > 0.0)),
        (
            "--sigma",
            sigma,
            // Only the Gaussian baseline reads it.
            method != crate::args::RefineMethod::Gaussian
                || sigma.is_none_or(|s| s.is_finite() && s >= 0.0),
        ),
        (
            "--in-view-sigma",
            in_view_sigma,
            in_view_sigma.is_none_or(|s| s.is_finite() && s >= 0.0),
        ),
    ] {
        if !ok {
            let v = v.unwrap_or_default();
            return Err(match flag {
                "--fps" => bad_input!("--fps {v} must be a positive frame rate"),
                _ => bad_input!("{flag} {v} must be ≥ 0"),
            });
        }
    }
    Ok(RefinerSettings {
        method: match method {
            crate::args::RefineMethod::Diffusion => RefineMethod::Diffusion,
            crate::args::RefineMethod::Gaussian => RefineMethod::Gaussian,
            crate::args::RefineMethod::Fixed => RefineMethod::Fixed,
        },
        prior: prior_options(o),
        fps,
        sigma,
        fixed_u,
        in_view_sigma,
    })
}

/// The patch grid of `args` for `cam`, with argument errors reported as bad input.
pub fn patch_grid(cam: &Camera, args: &GridArgs) -> Result<PatchGrid> {
    if args.patches == 0 || args.patch_size == 0 {
        return Err(bad_input!("--patches and --patch-size must be at least 1"));
    }
    if args.patches * args.patch_size > 4096 {
        return Err(bad_input!(
            "--patches × --patch-size = {} is larger than 4096",
            args.patches * args.patch_size
        ));
    }
    if !(args.half_extent.is_finite() && args.half_extent > 0.0 && args.half_extent < 10.0) {
        return Err(bad_input!(
            "--half-extent {} must lie in (0, 10)",
            args.half_extent
        ));
    }
    let spec = PatchGridSpec {
        patches: args.patches,
        patch_size: args.patch_size,
        half_extent: args.half_extent,
    };
    spec.build(cam)
        .map_err(|e| bad_input!("cannot build the patch grid: {e}"))
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    /// `refine` with no flags.
    fn refine_defaults() -> crate::args::RefineArgs {
        #[derive(Parser)]
        struct Refine {
            #[command(flatten)]
            args: crate::args::RefineArgs,
        }
        Refine::parse_from(["refine", "--input", "a.npz", "--out", "b.npz"]).args
    }

    #[test]
    fn the_flags_defaults_are_the_librarys() {
        let a = refine_defaults();
        let s = refiner_settings(
            a.method,
            &a.refine,
            a.fps,
            a.sigma,
            a.fixed_u,
            a.in_view_sigma,
        )
        .unwrap();
        assert_eq!(s, RefinerSettings::default());
    }

    #[test]
    fn refused_flags_are_named() {
        let a = refine_defaults();
        let e = |fps, sigma, in_view| {
            let method = crate::args::RefineMethod::Gaussian;
            refiner_settings(method, &a.refine, fps, sigma, None, in_view)
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            e(Some(0.0), None, None),
            "--fps 0 must be a positive frame rate"
        );
        assert_eq!(e(None, Some(-1.0), None), "--sigma -1 must be ≥ 0");
        assert_eq!(
            e(None, None, Some(f64::NAN)),
            "--in-view-sigma NaN must be ≥ 0"
        );
    }
}
