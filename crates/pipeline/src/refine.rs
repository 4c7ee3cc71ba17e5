//! Refinement over time (the paper's motion prior, §3.4, or a baseline), between pose files
//! and the refiner: a pose file's sequence as the refiner's [`Observation`] (hands hung at the
//! body's wrists, as the hands stage attaches them), the refined whole bodies written back
//! into a copy of the file, and the in-view probabilities smoothed over time.
//!
//! Every position is in the camera frame, metres; uncertainties are in [0, 1]; frame rates in
//! frames/s. The prior learned motion at its own rate (the shipped one: 30 frames/s): frames at
//! another rate are resampled to it, refined, and interpolated back at their own times.

use std::path::Path;

use egomocap_nets::posefile::Poses;
use egomocap_nets::prior::features::{WholeBody, LEFT, RIGHT, WHOLE};
use egomocap_nets::prior::refine::{gaussian_smooth, gaussian_smooth_series, refine};
use egomocap_nets::prior::resample::{
    back_to_source, resample_observation, resampled_times, same_rate,
};
use egomocap_nets::prior::{Init, Mapping, Observation, PriorModel, RefineSettings, Sampler};
use egomocap_nets::{config::JOINTS, hands::HAND_JOINTS};

use crate::error::{bad_input, PipelineError};
use crate::hands::WRISTS;
use crate::resume::{PartialPoses, RunEnd, RunEvent};

/// The refinement methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RefineMethod {
    /// The motion prior, trusting each joint by its uncertainty (the paper).
    #[default]
    Diffusion,
    /// Gaussian smoothing over time.
    Gaussian,
    /// The motion prior with one blend weight u for every joint (no uncertainty).
    Fixed,
}

/// How uncertainties become the prior's blend weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MappingKind {
    /// The paper: u = scale · uncertainty.
    Paper,
    /// The public code: u = 0.005 (1 − c / max c), c = 1 − uncertainty.
    Code,
}

/// The prior's sampling settings, as `egomocap refine` takes them ([`Default`]: its
/// defaults, the recommended ones of docs/motion-prior.md).
#[derive(Debug, Clone, PartialEq)]
pub struct PriorOptions {
    /// First denoising step, 1 to the prior's T (the original: 100).
    pub start_step: usize,
    /// Denoiser passes per window with the fast strided (DDIM) sampler; 0 = every step (the
    /// original's ancestral sampler).
    pub passes: usize,
    /// Fresh-noise scale η of the fast sampler's jumps (0 = deterministic DDIM).
    pub eta: f64,
    /// Independent samples per window, averaged.
    pub samples: usize,
    pub mapping: MappingKind,
    /// u = scale · uncertainty with [`MappingKind::Paper`]; `None`: the prior's recommended
    /// scale, else the paper's 0.05.
    pub scale: Option<f64>,
    /// Sigmoid slope k of the blend weight.
    pub k: f64,
    pub init: Init,
    pub seed: u64,
    /// Windows per denoiser pass.
    pub batch: usize,
    /// Pull the samples towards the observation (Eq. 6–7).
    pub blend: bool,
    /// Show a conditioned prior the observation (off: its unconditional mode).
    pub observe: bool,
}

impl Default for PriorOptions {
    fn default() -> Self {
        PriorOptions {
            start_step: 100,
            passes: 20,
            eta: 1.0,
            samples: 4,
            mapping: MappingKind::Paper,
            scale: None,
            k: 0.1,
            init: Init::Observation,
            seed: 0,
            batch: 8,
            blend: true,
            observe: true,
        }
    }
}

impl PriorOptions {
    /// The refiner's settings, with `mapping` (which [`PriorOptions::mapping_for`] gives).
    pub fn settings(&self, mapping: Mapping) -> RefineSettings {
        RefineSettings {
            start_step: self.start_step,
            k: self.k,
            sampler: if self.passes == 0 {
                Sampler::Ancestral
            } else {
                Sampler::Strided {
                    passes: self.passes,
                    eta: self.eta,
                }
            },
            init: self.init,
            mapping,
            seed: self.seed,
            batch: self.batch,
            samples: self.samples,
            blend: self.blend,
            observe: self.observe,
        }
    }

    /// The mapping asked for; the paper mapping's scale defaults to `model`'s recommended one
    /// (tuned when it was shipped), else the paper's 0.05.
    pub fn mapping_for(&self, model: Option<&PriorModel>) -> Mapping {
        match self.mapping {
            MappingKind::Paper => Mapping::Paper {
                scale: self.scale.unwrap_or_else(|| {
                    model
                        .and_then(|m| m.meta.recommended.as_ref())
                        .map_or(0.05, |r| r.scale)
                }),
            },
            MappingKind::Code => Mapping::Code,
        }
    }
}

/// The prior of `weights` (a run or model folder, or its model.safetensors), else the shipped
/// one.
pub fn load_prior(weights: Option<&Path>) -> Result<PriorModel, PipelineError> {
    match weights {
        Some(w) => PriorModel::load(w),
        None => PriorModel::shipped(),
    }
    .map_err(|e| bad_input!("{e}"))
}

/// A mapping as the tables name it.
pub fn mapping_name(m: Mapping) -> String {
    match m {
        Mapping::Paper { scale } => format!("paper, scale {scale}"),
        Mapping::Code => "code mapping".into(),
        Mapping::Fixed { u } => format!("fixed u {u}"),
    }
}

/// The frames `range` of a pose file (one of its sequences) as the refiner's observation: the
/// 15 body joints, then each hand's 21 joints hung at the body's wrist (the hands stage's
/// wrist-relative joints moved there), or the wrist itself where the file has no hands
/// (`hands_missing`: the prior fills them in). A hand's wrist takes the body wrist's
/// uncertainty; a joint without an estimate, 0.5.
pub fn observation(p: &Poses, range: std::ops::Range<usize>) -> Observation {
    let hands = p.left_hand.is_some() && p.right_hand.is_some();
    let mut poses = Vec::with_capacity(range.len());
    let mut unc = Vec::with_capacity(range.len());
    for f in range {
        let mut q = [[0f32; 3]; WHOLE];
        let mut u = [0.5f32; WHOLE];
        for j in 0..JOINTS {
            q[j] = [p.body[[f, j, 0]], p.body[[f, j, 1]], p.body[[f, j, 2]]];
            u[j] = p.body_uncertainty[[f, j]];
        }
        for (first, h, hu, wrist) in [
            (LEFT, &p.left_hand, &p.left_hand_uncertainty, WRISTS[0]),
            (RIGHT, &p.right_hand, &p.right_hand_uncertainty, WRISTS[1]),
        ] {
            for k in 0..HAND_JOINTS {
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

/// Writes refined whole bodies (one per frame of `range`) into the pose file `out`: its body
/// and, where it has them, its hands.
pub fn write_refined(out: &mut Poses, range: std::ops::Range<usize>, refined: &[WholeBody]) {
    for (k, f) in range.enumerate() {
        for (j, p) in refined[k].iter().take(JOINTS).enumerate() {
            for (c, v) in p.iter().enumerate() {
                out.body[[f, j, c]] = *v;
            }
        }
        for (first, h) in [(LEFT, &mut out.left_hand), (RIGHT, &mut out.right_hand)] {
            if let Some(h) = h {
                for q in 0..HAND_JOINTS {
                    for c in 0..3 {
                        h[[f, q, c]] = refined[k][first + q][c];
                    }
                }
            }
        }
    }
}

/// One refinement method with its own settings, as `eval prior` compares them.
#[derive(Debug, Clone, Copy)]
pub enum Method {
    /// The observation as it is.
    Input,
    /// Gaussian smoothing over time, σ in frames.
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

/// The refinement settings of a prior method (`None` for the input and Gaussian smoothing);
/// `steps` is the prior's T.
pub fn prior_settings(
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

/// Runs one refinement method on one observation; the prior methods need `model`.
pub fn run_method(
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

/// What a pose file is refined with ([`Refiner::new`]); [`Default`]: `egomocap refine`'s
/// defaults.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RefinerSettings {
    pub method: RefineMethod,
    pub prior: PriorOptions,
    /// The frames' rate, frames/s; `None`: the pose file's own, else the prior's.
    pub fps: Option<f64>,
    /// Gaussian σ in frames of the prior's rate ([`RefineMethod::Gaussian`]); `None`: the
    /// prior's tuned value, else 2.
    pub sigma: Option<f64>,
    /// The one u of [`RefineMethod::Fixed`]; `None`: the prior's tuned value, else 0.01.
    pub fixed_u: Option<f64>,
    /// σ in frames of the file of each hand's in-view probability's smoothing (0 = off);
    /// `None`: one frame of the prior's rate.
    pub in_view_sigma: Option<f64>,
}

/// How a pose file is refined: the prior, the method with its settings, and the frame rates.
pub struct Refiner<'a> {
    model: Option<&'a PriorModel>,
    method: Method,
    base: RefineSettings,
    /// The pose file's rate and the prior's, frames/s.
    pub fps: f64,
    pub prior_fps: f64,
    /// The file's rate as told or recorded (`None`: taken to be the prior's).
    pub known_fps: Option<f64>,
    /// σ in frames of the in-view probabilities' smoothing.
    pub in_view_sigma: f64,
}

impl<'a> Refiner<'a> {
    /// The refinement `settings` for a pose file recorded at `file_fps`, with `prior` (which
    /// [`load_prior`] loads; the Gaussian baseline needs none, but takes its tuned σ from one).
    pub fn new(
        settings: &RefinerSettings,
        prior: Option<&'a PriorModel>,
        file_fps: Option<f32>,
    ) -> Result<Refiner<'a>, PipelineError> {
        let model = prior;
        if settings.method != RefineMethod::Gaussian && model.is_none() {
            return Err(PipelineError::Failed(format!(
                "refinement {:?} needs a motion prior",
                settings.method
            )));
        }
        if let Some(m) = model.filter(|_| settings.method != RefineMethod::Gaussian) {
            let big_t = m.meta.config.diffusion_steps;
            let first = settings.prior.start_step;
            if !(1..=big_t).contains(&first) {
                return Err(bad_input!(
                    "first denoising step {first}: the prior's schedule has {big_t} steps; \
                     the first step lies in 1..={big_t}"
                ));
            }
        }
        let recommended = model.and_then(|m| m.meta.recommended.clone());
        let prior_fps = model.map_or(30.0, |m| m.meta.config.fps);
        // Told, else the file's own, else taken to be the prior's.
        let known_fps = settings.fps.or(file_fps.map(f64::from));
        let fps = known_fps.unwrap_or(prior_fps);
        if !(fps.is_finite() && fps > 0.0) {
            return Err(bad_input!(
                "frame rate {fps}: must be a positive number of frames/s"
            ));
        }
        // The default σ is a time (one frame of the prior's rate), so that it means the same at
        // any frame rate.
        let in_view_sigma = settings.in_view_sigma.unwrap_or(fps / prior_fps);
        if !(in_view_sigma.is_finite() && in_view_sigma >= 0.0) {
            return Err(bad_input!("in-view σ {in_view_sigma}: must be ≥ 0"));
        }
        let base = settings.prior.settings(Mapping::Code);
        let method = match settings.method {
            RefineMethod::Gaussian => {
                let sigma = settings
                    .sigma
                    .unwrap_or(recommended.as_ref().map_or(2.0, |r| r.gaussian_sigma));
                if !(sigma.is_finite() && sigma >= 0.0) {
                    return Err(bad_input!("Gaussian σ {sigma}: must be ≥ 0"));
                }
                Method::Gaussian(sigma)
            }
            RefineMethod::Fixed => Method::Prior(
                Mapping::Fixed {
                    u: settings
                        .fixed_u
                        .unwrap_or(recommended.as_ref().map_or(0.01, |r| r.fixed_u)),
                },
                base.sampler,
            ),
            RefineMethod::Diffusion => {
                Method::Prior(settings.prior.mapping_for(model), base.sampler)
            }
        };
        Ok(Refiner {
            model,
            method,
            base,
            fps,
            prior_fps,
            known_fps,
            in_view_sigma,
        })
    }

    /// Whether the frames are resampled to the prior's rate.
    pub fn resamples(&self) -> bool {
        !same_rate(self.fps, self.prior_fps)
    }

    /// The refined whole bodies of one observation at the file's rate (sequence `i` of the
    /// file: its seed is the settings' plus `i`).
    pub fn refine_observation(&self, ob: &Observation, i: usize) -> Vec<WholeBody> {
        let s = RefineSettings {
            seed: self.base.seed.wrapping_add(i as u64),
            ..self.base.clone()
        };
        let model = self.model;
        let n = ob.poses.len();
        if self.resamples() {
            let at = resampled_times(n, self.fps, self.prior_fps);
            let at_prior = run_method(model, &resample_observation(ob, &at), self.method, &s);
            back_to_source(&at_prior, &at, n)
        } else {
            run_method(model, ob, self.method, &s)
        }
    }

    /// `out`, a copy of `poses` ready for refinement ([`Refiner::output`]), with the frames
    /// `r` (sequence `i` of the file) refined and their in-view probabilities smoothed.
    pub fn refine_sequence(
        &self,
        poses: &Poses,
        i: usize,
        r: std::ops::Range<usize>,
        out: &mut Poses,
    ) {
        let refined = self.refine_observation(&observation(poses, r.clone()), i);
        write_refined(out, r.clone(), &refined);
        for (flags, smoothed) in [
            (&poses.left_hand_in_view, &mut out.left_hand_in_view),
            (&poses.right_hand_in_view, &mut out.right_hand_in_view),
        ] {
            if let (Some(flags), Some(smoothed)) = (flags, smoothed) {
                let series = flags.slice(ndarray::s![r.clone()]).to_vec();
                let s = gaussian_smooth_series(&series, self.in_view_sigma);
                smoothed
                    .slice_mut(ndarray::s![r.clone()])
                    .assign(&ndarray::Array1::from(s));
            }
        }
    }

    /// The copy of `poses` that [`Refiner::refine_sequence`] refines in place: the network's
    /// estimate kept as `body_input`, the body's pixels dropped (the refined body no longer
    /// matches the heatmap's), the rate as known.
    pub fn output(&self, poses: &Poses) -> Poses {
        let mut out = poses.clone();
        // A refined file refined again keeps the network's estimate as its input.
        out.body_input = Some(
            poses
                .body_input
                .clone()
                .unwrap_or_else(|| poses.body.clone()),
        );
        out.body_uv = None;
        out.fps = self.known_fps.map(|f| f as f32);
        out
    }

    /// Every sequence of `poses` ([`Poses::sequences`]) refined.
    pub fn refine_all(&self, poses: &Poses) -> Poses {
        let mut out = self.output(poses);
        for (i, r) in poses.sequences().into_iter().enumerate() {
            self.refine_sequence(poses, i, r, &mut out);
        }
        out
    }

    /// [`Refiner::refine_all`] written into the pose file `out` resumably (`crate::resume`):
    /// the sequences an interrupted run of the same `key` saved are kept, and with
    /// `stop_after` it stops after the sequence that reaches that many frames. `on_event`
    /// hears of a resumption and of each sequence.
    pub fn refine_resumably(
        &self,
        poses: &Poses,
        out: &Path,
        key: String,
        stop_after: Option<u64>,
        on_event: &mut dyn FnMut(RunEvent),
    ) -> Result<RunEnd<Poses>, PipelineError> {
        let mut partial = PartialPoses::open(out, key)?;
        let total = poses.frames();
        if partial.frames_done() > 0 {
            on_event(RunEvent::Resumed {
                frames_done: partial.frames_done(),
                parts: partial.saved_parts(),
                dir: partial.dir(),
            });
        }
        on_event(RunEvent::Progress {
            done: partial.frames_done(),
            total,
        });
        let mut refined = self.output(poses);
        for (i, r) in poses.sequences().into_iter().enumerate() {
            if r.end <= partial.frames_done() {
                continue;
            }
            self.refine_sequence(poses, i, r.clone(), &mut refined);
            partial.push(Some(refined.slice(r.clone())), r.end, Vec::new())?;
            on_event(RunEvent::Progress { done: r.end, total });
            if stop_after.is_some_and(|n| r.end as u64 >= n) && r.end < total {
                let dir = partial.dir().to_path_buf();
                let frames_done = partial.stop()?;
                return Ok(RunEnd::Stopped { frames_done, dir });
            }
        }
        let (refined, _) = partial.finish(None)?;
        Ok(RunEnd::Finished(refined))
    }
}

/// A 64-bit FNV-1a hash of `bytes` (for resume keys: whether a resumed run reads the same
/// input file), written out here because the standard library's hasher may change between
/// Rust releases and a key is compared with one an earlier run saved.
pub fn content_hash(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array1, Array2, Array3};

    /// Two frames with a body, hands 1 cm right of some wrist, and their uncertainties.
    fn two_frames() -> Poses {
        let mut p = Poses::body_only(
            Array3::from_shape_fn((2, JOINTS, 3), |(f, j, c)| (f * 100 + j * 3 + c) as f32),
            Array2::from_elem((2, JOINTS), 0.25),
            vec!["a.png".into(), "b.png".into()],
        );
        let hand = Array3::from_shape_fn((2, HAND_JOINTS, 3), |(f, k, c)| {
            (1000 + f) as f32 + if c == 0 { 0.01 * k as f32 } else { 0.0 }
        });
        p.left_hand = Some(hand.clone());
        p.right_hand = Some(hand);
        p.left_hand_uncertainty = Some(Array2::from_elem((2, HAND_JOINTS), 0.75));
        p.right_hand_in_view = Some(Array1::from(vec![1.0, 0.0]));
        p
    }

    #[test]
    fn the_hands_hang_at_the_body_wrists_and_come_back_where_they_were_written() {
        let p = two_frames();
        let ob = observation(&p, 1..2);
        assert!(!ob.hands_missing);
        assert_eq!(ob.poses.len(), 1);
        let q = &ob.poses[0];
        let wrist_left = [p.body[[1, 6, 0]], p.body[[1, 6, 1]], p.body[[1, 6, 2]]];
        assert_eq!(q[LEFT], wrist_left);
        // The fifth joint keeps its offset from the hand's own wrist.
        assert!((q[LEFT + 5][0] - (wrist_left[0] + 0.05)).abs() < 1e-4);
        assert_eq!(
            q[RIGHT],
            [p.body[[1, 3, 0]], p.body[[1, 3, 1]], p.body[[1, 3, 2]]]
        );
        // Uncertainties: the file's, the wrist's for a hand's wrist, 0.5 where none is given.
        let u = &ob.uncertainty[0];
        assert_eq!((u[0], u[LEFT], u[LEFT + 1]), (0.25, 0.25, 0.75));
        assert_eq!((u[RIGHT], u[RIGHT + 1]), (0.25, 0.5));
        // Written back: body and hands where the file has them.
        let mut out = p.clone();
        let moved: Vec<WholeBody> = ob
            .poses
            .iter()
            .map(|w| w.map(|[x, y, z]| [x + 1.0, y, z]))
            .collect();
        write_refined(&mut out, 1..2, &moved);
        assert_eq!(out.body[[1, 6, 0]], wrist_left[0] + 1.0);
        assert_eq!(out.body[[0, 6, 0]], p.body[[0, 6, 0]]);
        assert_eq!(
            out.left_hand.as_ref().unwrap()[[1, 0, 0]],
            wrist_left[0] + 1.0
        );
        // A body-only file: the hands are missing, their rows the wrists.
        let body = Poses::body_only(p.body.clone(), p.body_uncertainty.clone(), p.frames);
        let ob = observation(&body, 0..2);
        assert!(ob.hands_missing);
        assert_eq!(ob.poses[0][RIGHT + 20], ob.poses[0][WRISTS[1]]);
    }

    #[test]
    fn the_gaussian_baseline_smooths_the_in_view_flags_and_keeps_the_input() {
        let p = two_frames();
        let settings = RefinerSettings {
            method: RefineMethod::Gaussian,
            sigma: Some(0.0),
            in_view_sigma: Some(1.0),
            ..RefinerSettings::default()
        };
        let r = Refiner::new(&settings, None, Some(30.0)).unwrap();
        assert!(!r.resamples());
        let out = r.refine_all(&p);
        // σ 0 leaves the poses; the input is kept, the pixels dropped.
        assert_eq!(out.body, p.body);
        assert_eq!(out.body_input.as_ref(), Some(&p.body));
        assert!(out.body_uv.is_none());
        let v = out.right_hand_in_view.unwrap();
        assert!(
            v[0] < 1.0 && v[1] > 0.0 && (v[0] + v[1] - 1.0).abs() < 1e-5,
            "{v}"
        );
        // A frame rate that is no rate is refused; so is the prior's method without a prior.
        let e = Refiner::new(&settings, None, Some(0.0)).err().unwrap();
        assert!(
            e.is_bad_input() && e.to_string().contains("frame rate 0"),
            "{e}"
        );
        let e = Refiner::new(&RefinerSettings::default(), None, None)
            .err()
            .unwrap();
        assert!(!e.is_bad_input(), "{e}");
    }

    #[test]
    fn the_content_hash_is_fnv1a() {
        // FNV-1a 64 of the empty input is its offset basis; of "a", the published value.
        assert_eq!(content_hash(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(content_hash(b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
