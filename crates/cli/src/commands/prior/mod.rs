//! `egomocap train prior`, `egomocap refine` and `egomocap eval prior`: the motion prior's
//! training, the refinement of pose files, and the comparison of every refinement method.

mod eval;
mod refine;
mod train;

pub use eval::eval;
pub use refine::refine_file;
pub(crate) use refine::Refiner;
pub use train::{prior_loss_curve, train};

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use egomocap_nets::posefile::Poses;
use egomocap_nets::prior::data::{whole_body_of, Corpus, CorpusSettings};
use egomocap_nets::prior::features::{WholeBody, LEFT, RIGHT, WHOLE};
use egomocap_nets::prior::refine::{gaussian_smooth, gaussian_smooth_series, refine};
use egomocap_nets::prior::simulate::{
    error_autocorrelation, score, simulate, slow_error, ErrorModel, MotionScores,
};
use egomocap_nets::prior::train::{
    read_prior_log, train_prior_with, ConditionTraining, PriorTrainEnd, PriorTrainSettings,
    RecordedCorpus,
};
use egomocap_nets::prior::{
    Init, Mapping, Observation, PriorConfig, PriorModel, RefineSettings, Sampler,
};
use egomocap_pipeline::score::labelled_frames;
use egomocap_synth::dataset::MotionSource;
use egomocap_synth::hand::HandClip;
use egomocap_synth::reader::Dataset;
use serde_json::json;

use crate::args::{
    EvalPriorArgs, InitArg, MappingArg, MotionCorpusArgs, RefineArgs, RefineMethod, RefineOptions,
    TrainPriorArgs,
};
use crate::bad_input;

/// The prior asked for, with the first step checked against its schedule.
pub(super) fn load_prior(o: &RefineOptions) -> Result<PriorModel> {
    let model = match &o.weights {
        Some(w) => PriorModel::load(w).map_err(|e| bad_input!("{e}"))?,
        None => PriorModel::shipped().map_err(|e| bad_input!("{e}"))?,
    };
    let big_t = model.meta.config.diffusion_steps;
    if o.steps > big_t {
        return Err(bad_input!(
            "--steps {}: the prior's schedule has {big_t} steps; the first step lies in 1..={big_t}",
            o.steps
        ));
    }
    Ok(model)
}

pub(super) fn settings(o: &RefineOptions, mapping: Mapping) -> RefineSettings {
    RefineSettings {
        start_step: o.steps,
        k: o.k,
        sampler: if o.passes == 0 {
            Sampler::Ancestral
        } else {
            Sampler::Strided {
                passes: o.passes,
                eta: o.eta,
            }
        },
        init: match o.init {
            InitArg::Observation => Init::Observation,
            InitArg::Noise => Init::Noise,
        },
        mapping,
        seed: o.seed,
        batch: o.batch,
        samples: o.samples,
        blend: !o.no_blend,
        observe: !o.unobserved,
    }
}

/// The mapping asked for; the paper mapping's scale defaults to the prior's recommended one
/// (tuned when it was shipped), else the paper's 0.05.
pub(super) fn uncertainty_mapping(o: &RefineOptions, model: Option<&PriorModel>) -> Mapping {
    match o.mapping {
        MappingArg::Paper => Mapping::Paper {
            scale: o.scale.unwrap_or_else(|| {
                model
                    .and_then(|m| m.meta.recommended.as_ref())
                    .map_or(0.05, |r| r.scale)
            }),
        },
        MappingArg::Code => Mapping::Code,
    }
}

pub(super) fn mapping_name(m: Mapping) -> String {
    match m {
        Mapping::Paper { scale } => format!("paper, scale {scale}"),
        Mapping::Code => "code mapping".into(),
        Mapping::Fixed { u } => format!("fixed u {u}"),
    }
}

/// One sequence of a pose file as the refiner's observation.
pub(super) fn observation(p: &Poses, range: std::ops::Range<usize>) -> Observation {
    let hands = p.left_hand.is_some() && p.right_hand.is_some();
    let mut poses = Vec::with_capacity(range.len());
    let mut unc = Vec::with_capacity(range.len());
    for f in range {
        let mut q = [[0f32; 3]; WHOLE];
        let mut u = [0.5f32; WHOLE];
        for j in 0..15 {
            q[j] = [p.body[[f, j, 0]], p.body[[f, j, 1]], p.body[[f, j, 2]]];
            u[j] = p.body_uncertainty[[f, j]];
        }
        for (first, h, hu, wrist) in [
            (LEFT, &p.left_hand, &p.left_hand_uncertainty, 6),
            (RIGHT, &p.right_hand, &p.right_hand_uncertainty, 3),
        ] {
            for k in 0..21 {
                q[first + k] = match h {
                    // Hands hang at the body's wrists (as the hand stage attaches them).
                    Some(h) => [
                        h[[f, k, 0]] - h[[f, 0, 0]] + q[wrist][0],
                        h[[f, k, 1]] - h[[f, 0, 1]] + q[wrist][1],
                        h[[f, k, 2]] - h[[f, 0, 2]] + q[wrist][2],
                    ],
                    None => q[wrist],
                };
                if let Some(hu) = hu {
                    u[first + k] = hu[[f, k]];
                }
            }
            u[first] = u[wrist];
        }
        poses.push(q);
        unc.push(u);
    }
    Observation {
        poses,
        uncertainty: unc,
        hands_missing: !hands,
    }
}

/// Runs one refinement method on one observation.
#[derive(Debug, Clone, Copy)]
pub(super) enum Method {
    Input,
    Gaussian(f64),
    Prior(Mapping, Sampler),
    /// A conditioned prior shown the observation through its input only (no blend), started
    /// at `start` (from pure noise when that is T).
    Observed {
        start: usize,
        sampler: Sampler,
    },
    /// A conditioned prior in its unconditional mode, blended as `Prior`.
    Unobserved(Mapping, Sampler),
}

/// The refinement settings of a prior method (`None` for the input and Gaussian smoothing).
pub(super) fn prior_settings(
    method: Method,
    base: &RefineSettings,
    steps: usize,
) -> Option<RefineSettings> {
    let (mapping, sampler) = match method {
        Method::Input | Method::Gaussian(_) => return None,
        Method::Prior(m, s) | Method::Unobserved(m, s) => (m, s),
        Method::Observed { sampler, .. } => (base.mapping, sampler),
    };
    let mut s = RefineSettings {
        mapping,
        sampler,
        ..base.clone()
    };
    match method {
        Method::Observed { start, .. } => {
            s.start_step = start;
            s.init = if start >= steps {
                Init::Noise
            } else {
                Init::Observation
            };
            s.blend = false;
            s.observe = true;
        }
        Method::Unobserved(..) => s.observe = false,
        _ => {}
    }
    Some(s)
}

pub(super) fn run_method(
    model: Option<&PriorModel>,
    ob: &Observation,
    method: Method,
    base: &RefineSettings,
) -> Vec<WholeBody> {
    match method {
        Method::Input => ob.poses.clone(),
        Method::Gaussian(s) => gaussian_smooth(&ob.poses, s),
        _ => {
            let model = model.expect("the prior methods have a model");
            let s = prior_settings(method, base, model.meta.config.diffusion_steps)
                .expect("a prior method");
            refine(model, ob, &s)
        }
    }
}
