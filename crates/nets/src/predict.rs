//! Running a trained body network on frames: loading weights (a file, or the model shipped
//! inside the binary), batching, both uncertainties, evaluation against labels.

use std::path::Path;

use burn::tensor::{Device, Tensor, TensorData};
use egomocap_geometry::OcamCalib;
use egomocap_skeleton::metrics::{
    joint_errors, ray_split, visibility_split, RaySplit, SequenceMetrics, SkeletonKind,
    VisibilitySplit,
};
use egomocap_skeleton::Joint;
use egomocap_synth::reader::Dataset;
use ndarray::{Array2, Array3};
use rayon::prelude::*;

pub use crate::config::check_network_camera;
use crate::config::{BodyNetConfig, HeadConfig, JOINTS};
use crate::data::{frame_joints, frame_sample, read_network_input, DataError, Tokeniser};
use crate::heatmap::OcamRays;
use crate::model::BodyNet;
use crate::posefile::Poses;
use crate::train::{load_weights, load_weights_bytes, TrainError};
use crate::uncertainty::{flat_spread, reference_hm, spearman};

/// A loaded network ready to run.
pub struct BodyModel {
    pub config: BodyNetConfig,
    net: BodyNet,
    tok: Tokeniser,
    /// Set by [`BodyModel::with_flip_test`].
    flip: bool,
    /// Set by [`BodyModel::with_roll_test`], radians (0 = off).
    roll: f64,
    /// The views averaged besides the plain one: each virtual camera's rays in this camera's
    /// frame (`V`, orthogonal; a reflection for mirror views) and its tokeniser.
    views: Vec<(nalgebra::Matrix3<f64>, Tokeniser)>,
    camera: OcamCalib,
    rays: OcamRays,
    device: Device,
    /// The sampling grid read from the configuration's `sampling_grid` file (an imported
    /// official checkpoint's `patches_2d`), used for frames of the trained camera.
    grid: Option<Vec<f32>>,
}

/// One frame's prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Camera frame, metres.
    pub joints: [Joint; JOINTS],
    /// Full-resolution pixels (NaN for the MLP head, which has no image position).
    pub uv: [[f32; 2]; JOINTS],
    /// Spread-based uncertainty in [0, 1] (1 = flat heatmap); 0.5 for the MLP head.
    pub uncertainty: [f32; JOINTS],
    /// The reference's "HM" value (§3.7; larger = more confident); NaN for the MLP head.
    pub hm: [f32; JOINTS],
}

impl BodyModel {
    /// The model shipped with egomocap.
    pub fn shipped() -> Result<Self, TrainError> {
        let (config, weights) = crate::shipped::Role::Body.shipped().map(|s| (s.config, s.weights)).ok_or_else(|| {
            TrainError::Invalid(
                "this build has no shipped body model (models/body-small-deep/); pass --weights and --config".into(),
            )
        })?;
        let config = BodyNetConfig::from_json(config, "models/body-small-deep/config.json")
            .map_err(|e| TrainError::Invalid(e.to_string()))?;
        let device = crate::compute::device();
        let net = load_weights_bytes(&config, weights, &device)?;
        Self::with_net(config, net, device, None)
    }

    /// A trained network at `path` — a run or model folder, its `model.safetensors`, or a
    /// checkpoint's `model.bpk` ([`crate::train::existing_run_files`]) — with the run's
    /// `config.json`, or `config` where given. Errors name the missing or unreadable file.
    pub fn load(path: &Path, config: Option<&Path>) -> Result<Self, TrainError> {
        let (config, weights) = crate::train::existing_run_files(path, config)?;
        Self::from_files(&config, &weights)
    }

    /// A configuration and its weights (safetensors, or a checkpoint's `.bpk`), with the
    /// sampling grid file the configuration names, beside it.
    pub fn from_files(config_path: &Path, weights: &Path) -> Result<Self, TrainError> {
        let text = std::fs::read_to_string(config_path).map_err(|e| TrainError::Io {
            path: config_path.to_path_buf(),
            message: e.to_string(),
        })?;
        let config = BodyNetConfig::from_json(&text, &config_path.display().to_string())
            .map_err(|e| TrainError::Invalid(e.to_string()))?;
        let grid = match &config.sampling_grid {
            None => None,
            Some(name) => Some(read_grid(
                &config_path.parent().unwrap_or(Path::new(".")).join(name),
                &config,
            )?),
        };
        let device = crate::compute::device();
        let net = load_weights(&config, weights, &device)?;
        Self::with_net(config, net, device, grid)
    }

    /// A network built in memory (an imported official checkpoint, [`crate::official`]) with
    /// its sampling grid values (`None`: computed from the camera).
    pub fn from_parts(
        config: BodyNetConfig,
        net: BodyNet,
        grid: Option<Vec<f32>>,
    ) -> Result<Self, TrainError> {
        Self::with_net(config, net, crate::compute::device(), grid)
    }

    fn with_net(
        config: BodyNetConfig,
        net: BodyNet,
        device: Device,
        grid: Option<Vec<f32>>,
    ) -> Result<Self, TrainError> {
        let camera = config.trained_camera();
        let tok = tokeniser_for(&config, grid.as_deref(), &camera)?;
        Ok(BodyModel {
            config,
            net,
            tok,
            flip: false,
            roll: 0.0,
            views: Vec::new(),
            rays: OcamRays::new(&camera),
            camera,
            device,
            grid,
        })
    }

    /// The same network for frames of another camera: the tangent-plane patch grid (FisheyeViT)
    /// and the unprojection of the heatmap's (u, v, d) to 3D are rebuilt from `camera`; the
    /// weights stay. The preprocessing of §1.5 (disc mask, 1024² centre crop, 4× reduction) and
    /// the voxel-to-pixel mapping of §3.4 are those of a 1280×1024 image, so the calibration
    /// must be of that size ([`check_network_camera`]).
    pub fn with_camera(mut self, camera: &OcamCalib) -> Result<Self, TrainError> {
        check_network_camera(camera).map_err(TrainError::Invalid)?;
        let grid = self
            .grid
            .as_deref()
            .filter(|_| *camera == self.config.trained_camera());
        self.tok = tokeniser_for(&self.config, grid, camera)?;
        self.camera = camera.clone();
        self.rays = OcamRays::new(camera);
        self.views = self.averaged_views()?;
        Ok(self)
    }

    /// The camera whose frames it takes now: the one it was trained with
    /// ([`BodyNetConfig::trained_camera`]) until [`BodyModel::with_camera`] sets another.
    pub fn camera(&self) -> &OcamCalib {
        &self.camera
    }

    /// Test-time flip averaging: every frame is also predicted as its mirror image (the
    /// tangent patches of the world mirrored left–right, `PatchGrid::mirrored`, exact for any
    /// principal point), that pose mirrored back with left and right swapped, and the two
    /// averaged — joints, uncertainties and HM; the pixels are the average joints' projections.
    /// Twice the compute. Errors for the plain-ViT input, which has no exact mirror.
    pub fn with_flip_test(mut self, on: bool) -> Result<Self, TrainError> {
        self.flip = on;
        self.views = self.averaged_views()?;
        Ok(self)
    }

    /// Test-time roll averaging: every frame is also predicted as seen by the camera rolled by
    /// ±`degrees` about its optical axis (FisheyeViT's tokens sampled through
    /// `PatchGrid::viewed_through` with `PatchGrid::roll`: exact for any principal point),
    /// those poses turned back, and the views averaged as with [`BodyModel::with_flip_test`].
    /// With both on, every roll is also mirrored: six views (plain, mirror, each roll and its
    /// mirror), equal weights. Three times the compute (six with the flip); 0 turns it off.
    /// Errors for the plain-ViT input and for angles outside 0..=45°.
    pub fn with_roll_test(mut self, degrees: f64) -> Result<Self, TrainError> {
        if !(degrees.is_finite() && (0.0..=45.0).contains(&degrees)) {
            return Err(TrainError::Invalid(format!(
                "roll test of {degrees}°: must be between 0 and 45"
            )));
        }
        self.roll = degrees.to_radians();
        self.views = self.averaged_views()?;
        Ok(self)
    }

    /// The extra views that the flip and roll settings ask for, for the current camera.
    fn averaged_views(&self) -> Result<Vec<(nalgebra::Matrix3<f64>, Tokeniser)>, TrainError> {
        use egomocap_geometry::PatchGrid;
        let mirrors: &[bool] = if self.flip { &[false, true] } else { &[false] };
        let rolls: Vec<f64> = if self.roll > 0.0 {
            vec![0.0, self.roll, -self.roll]
        } else {
            vec![0.0]
        };
        let mirror = PatchGrid::mirror();
        let mut out = Vec::new();
        for &m in mirrors {
            for &r in &rolls {
                if !m && r == 0.0 {
                    continue;
                }
                let roll = PatchGrid::roll(r);
                let view = if m { mirror * roll } else { roll };
                let tok = Tokeniser::viewed_through(&self.config.input, &self.camera, &view)?
                    .ok_or_else(|| {
                        TrainError::Invalid(format!(
                            "preset {}: flip and roll averaging need the fisheye (tangent-patch) \
                             input",
                            self.config.name
                        ))
                    })?;
                out.push((view, tok));
            }
        }
        Ok(out)
    }

    /// The roll of [`BodyModel::with_roll_test`], degrees (0 = off).
    pub fn roll_test(&self) -> f64 {
        self.roll.to_degrees()
    }

    /// Whether [`BodyModel::with_flip_test`] is on.
    pub fn flip_test(&self) -> bool {
        self.flip
    }

    /// Predicts 256² network-input images (RGB), all in one batch (with flip or roll
    /// averaging, each other view in a batch of its own).
    pub fn predict_images(&self, images: &[image::RgbImage]) -> Vec<Prediction> {
        let plain = self.predict_tokens(&self.tok, images);
        if self.views.is_empty() {
            return plain;
        }
        let views: Vec<Vec<Prediction>> = self
            .views
            .iter()
            .map(|(v, tok)| {
                let seen = self.predict_tokens(tok, images);
                seen.iter().map(|p| turned_back(p, v)).collect()
            })
            .collect();
        plain
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let all: Vec<&Prediction> = std::iter::once(p)
                    .chain(views.iter().map(|v| &v[i]))
                    .collect();
                average_views(&all, &self.camera)
            })
            .collect()
    }

    fn predict_tokens(&self, tok: &Tokeniser, images: &[image::RgbImage]) -> Vec<Prediction> {
        if images.is_empty() {
            return Vec::new();
        }
        let tokens: Vec<f32> = images
            .par_iter()
            .flat_map_iter(|img| tok.tokens(&tok.normalise(img, None)))
            .collect();
        let b = images.len();
        let k = self.tok.token_len();
        let t = tokens.len() / (b * k);
        let x = Tensor::<3>::from_data(TensorData::new(tokens, [b, t, k]), &self.device);
        let out = self.net.forward(x, &self.rays);
        let joints = out.joints.into_data().try_to_vec::<f32>().expect("f32");
        let mut preds: Vec<Prediction> = (0..b)
            .map(|i| Prediction {
                joints: std::array::from_fn(|j| {
                    let q = (i * JOINTS + j) * 3;
                    Joint::new(joints[q].into(), joints[q + 1].into(), joints[q + 2].into())
                }),
                uv: [[f32::NAN; 2]; JOINTS],
                uncertainty: [0.5; JOINTS],
                hm: [f32::NAN; JOINTS],
            })
            .collect();
        if let (
            Some(h),
            HeadConfig::Heatmap {
                blur_sigma_voxels, ..
            },
        ) = (out.heatmap, &self.config.head)
        {
            // The softmax volume is the training loss's; freed before the logits are read.
            drop(h.probs);
            let uv = h.uv.into_data().try_to_vec::<f32>().expect("f32");
            let spread = h.spread.into_data().try_to_vec::<f32>().expect("f32");
            let voxel = h.voxel.into_data().try_to_vec::<f32>().expect("f32");
            let [_, _, d, hh, w] = h.logits.dims();
            let logits = h.logits.into_data().try_to_vec::<f32>().expect("f32");
            let vol = d * hh * w;
            let flat = flat_spread([d, hh, w]);
            let (uv, spread, voxel) = if self.config.exact_soft_argmax {
                self.exact_soft_argmax(&logits, [d, hh, w], &mut preds)
            } else {
                (uv, spread, voxel)
            };
            let hms: Vec<f32> = (0..b * JOINTS)
                .into_par_iter()
                .map(|q| {
                    let v = [voxel[3 * q], voxel[3 * q + 1], voxel[3 * q + 2]];
                    reference_hm(
                        &logits[q * vol..(q + 1) * vol],
                        [d, hh, w],
                        v,
                        *blur_sigma_voxels,
                    )
                })
                .collect();
            for (i, p) in preds.iter_mut().enumerate() {
                for j in 0..JOINTS {
                    let q = i * JOINTS + j;
                    p.uv[j] = [uv[2 * q], uv[2 * q + 1]];
                    p.uncertainty[j] = (spread[q] / flat).clamp(0.0, 1.0);
                    p.hm[j] = hms[q];
                }
            }
        }
        preds
    }
}

impl BodyModel {
    /// The soft-argmax of every joint of `logits` (`(B·J) × d·h·w`) in float64, its pixels,
    /// depths and joints as [`crate::heatmap::HeatmapHead::forward`] maps them (§3.4), also in
    /// float64; the joints are written into `preds`, and `(uv, spread, voxel)` returned in the
    /// layout of the head's tensors.
    fn exact_soft_argmax(
        &self,
        logits: &[f32],
        dims: [usize; 3],
        preds: &mut [Prediction],
    ) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let [d, h, w] = dims;
        let vol = d * h * w;
        let HeadConfig::Heatmap { max_depth_m, .. } = &self.config.head else {
            unreachable!("only a heatmap head has a soft-argmax")
        };
        let max_depth_m = *max_depth_m;
        let found: Vec<crate::exact_soft_argmax::SoftArgmax> = logits
            .par_chunks(vol)
            .map(|l| crate::exact_soft_argmax::soft_argmax_f64(l, dims))
            .collect();
        let (mut uv, mut spread, mut voxel) = (Vec::new(), Vec::new(), Vec::new());
        for (q, s) in found.iter().enumerate() {
            let [x, y, z] = s.voxel;
            let u = x * 1024.0 / w as f64 + 128.0;
            let v = y * 1024.0 / h as f64;
            let depth = z * max_depth_m / d as f64;
            let p = self.rays.unproject_f64(u, v, depth);
            preds[q / JOINTS].joints[q % JOINTS] = Joint::new(p[0], p[1], p[2]);
            uv.extend([u as f32, v as f32]);
            spread.push(s.spread as f32);
            voxel.extend(s.voxel.map(|c| c as f32));
        }
        (uv, spread, voxel)
    }
}

/// The tokeniser of `config` for frames of `camera`: sampling at `grid`'s values where given
/// ([`Tokeniser::from_grid_values`]), else at the grid computed from the camera.
fn tokeniser_for(
    config: &BodyNetConfig,
    grid: Option<&[f32]>,
    camera: &OcamCalib,
) -> Result<Tokeniser, TrainError> {
    Ok(match grid {
        Some(g) => Tokeniser::from_grid_values(&config.input, g)?,
        None => Tokeniser::new(&config.input, camera)?,
    })
}

/// The sampling grid file `path` of `config` ([`BodyNetConfig::sampling_grid`]): a float32
/// `.npy` of shape `(N², M, M, 2)`, finite. Errors name the file.
fn read_grid(path: &Path, config: &BodyNetConfig) -> Result<Vec<f32>, TrainError> {
    let fail = |message: String| TrainError::Io {
        path: path.to_path_buf(),
        message,
    };
    let a: ndarray::Array4<f32> =
        egomocap_npy::read_npy(path).map_err(|e| TrainError::Invalid(e.to_string()))?;
    let n = config.input.patches();
    let m = config.input.patch_size(crate::config::INPUT_SIDE);
    if a.shape() != [n * n, m, m, 2].as_slice() {
        return Err(fail(format!(
            "sampling grid of shape {:?}; configuration {} needs ({}, {m}, {m}, 2)",
            a.shape(),
            config.name,
            n * n
        )));
    }
    let values: Vec<f32> = a.iter().copied().collect();
    if let Some(at) = values.iter().position(|v| !v.is_finite()) {
        return Err(fail(format!("sampling grid value {at} is not finite")));
    }
    Ok(values)
}

/// The prediction of a virtual camera with rays `view · ray` in this camera's terms: joints
/// `view · q`, and where `view` is a reflection (det < 0) the mirror world's left and right
/// swapped back (`BODY_MIRROR`); pixels NaN ([`average_views`] re-projects).
fn turned_back(p: &Prediction, view: &nalgebra::Matrix3<f64>) -> Prediction {
    use egomocap_skeleton::joints::BODY_MIRROR;
    let reflection = view.determinant() < 0.0;
    let from = |i: usize| if reflection { BODY_MIRROR[i] } else { i };
    Prediction {
        joints: std::array::from_fn(|i| view * p.joints[from(i)]),
        uv: [[f32::NAN; 2]; JOINTS],
        uncertainty: std::array::from_fn(|i| p.uncertainty[from(i)]),
        hm: std::array::from_fn(|i| p.hm[from(i)]),
    }
}

/// The equal-weight average of one frame's views, all in this camera's terms, the first the
/// plain one: joints, uncertainties and HM averaged, pixels the average joints' projections
/// through `camera` (NaN where it has none or the plain view has none: the MLP head).
fn average_views(views: &[&Prediction], camera: &OcamCalib) -> Prediction {
    use egomocap_geometry::FisheyeCamera;
    let n = views.len() as f64;
    let joints: [Joint; JOINTS] =
        std::array::from_fn(|i| views.iter().map(|v| v.joints[i]).sum::<Joint>() / n);
    let uv = std::array::from_fn(|i| match camera.project(joints[i]) {
        Ok(u) if views[0].uv[i][0].is_finite() => [u.x as f32, u.y as f32],
        _ => [f32::NAN; 2],
    });
    let mean = |f: &dyn Fn(&Prediction) -> f32| views.iter().map(|v| f(v)).sum::<f32>() / n as f32;
    Prediction {
        joints,
        uv,
        uncertainty: std::array::from_fn(|i| mean(&|v| v.uncertainty[i])),
        hm: std::array::from_fn(|i| mean(&|v| v.hm[i])),
    }
}

/// Predictions as a pose file.
pub fn to_poses(preds: &[Prediction], frames: Vec<String>) -> Poses {
    let f = preds.len();
    let mut body = Array3::zeros((f, JOINTS, 3));
    let mut uv = Array3::zeros((f, JOINTS, 2));
    let mut unc = Array2::zeros((f, JOINTS));
    let mut hm = Array2::zeros((f, JOINTS));
    for (i, p) in preds.iter().enumerate() {
        for j in 0..JOINTS {
            for c in 0..3 {
                body[[i, j, c]] = p.joints[j][c] as f32;
            }
            uv[[i, j, 0]] = p.uv[j][0];
            uv[[i, j, 1]] = p.uv[j][1];
            unc[[i, j]] = p.uncertainty[j];
            hm[[i, j]] = p.hm[j];
        }
    }
    let mut out = Poses::body_only(body, unc, frames);
    out.body_uv = Some(uv);
    out.body_hm = Some(hm);
    out
}

/// Predicts frames `frames` of a dataset in batches; `progress` is called after each batch with
/// the number of frames done.
pub fn predict_dataset(
    model: &BodyModel,
    ds: &Dataset,
    frames: &[usize],
    batch: usize,
    progress: &dyn Fn(usize),
) -> Result<Vec<Prediction>, DataError> {
    if *model.camera() != ds.camera() {
        return Err(DataError::Dataset(format!(
            "{} was rendered through camera \"{}\", and the model takes frames of \"{}\": \
             give it the dataset's camera (BodyModel::with_camera)",
            ds.root.display(),
            ds.camera().name(),
            model.camera().name()
        )));
    }
    let mut out = Vec::with_capacity(frames.len());
    for chunk in frames.chunks(batch.max(1)) {
        let images = chunk
            .par_iter()
            .map(|&g| read_network_input(&frame_sample(ds, g)?.0))
            .collect::<Result<Vec<_>, _>>()?;
        out.extend(model.predict_images(&images));
        progress(out.len());
    }
    Ok(out)
}

/// Evaluation of a model on a dataset.
#[derive(Debug, Clone)]
pub struct BodyEvaluation {
    pub metrics: SequenceMetrics,
    /// Spearman correlation between each joint's error and the spread uncertainty (higher is
    /// better).
    pub spearman_spread: Option<f64>,
    /// Spearman correlation between each joint's error and −HM (the reference value negated so
    /// that both say "larger = less trustworthy").
    pub spearman_reference: Option<f64>,
    /// The same metrics per motion source (the sequences' `info.json` "motion"; `unknown`
    /// where a sequence names none), sorted by name: which motions the network generalises to.
    pub by_motion: Vec<MotionScore>,
    /// The errors along and across each joint's ray (metres).
    pub ray: RaySplit,
    /// The errors of the joints labelled visible and of the hidden ones (metres).
    pub visibility: VisibilitySplit,
}

/// Body metrics over the frames of one motion source.
#[derive(Debug, Clone)]
pub struct MotionScore {
    /// A mocap file's name (`131_02.bvh`) or `procedural:<action>`.
    pub motion: String,
    /// Sequences of this motion among the evaluated frames.
    pub sequences: usize,
    pub metrics: SequenceMetrics,
}

/// Compares predictions with a dataset's labels.
pub fn evaluate(
    ds: &Dataset,
    frames: &[usize],
    preds: &[Prediction],
) -> Result<BodyEvaluation, DataError> {
    let mut pred = Vec::new();
    let mut gt = Vec::new();
    let (mut err, mut unc, mut hm) = (Vec::new(), Vec::new(), Vec::new());
    let mut visible: Vec<Vec<bool>> = Vec::new();
    // motion -> (sequences seen, indices into pred / gt)
    let mut groups: std::collections::BTreeMap<
        String,
        (std::collections::BTreeSet<usize>, Vec<usize>),
    > = Default::default();
    for (&g, p) in frames.iter().zip(preds) {
        let (_, truth) = frame_joints(ds, g)?;
        let seq = ds.frame(g).map_or(0, |r| r.sequence);
        let group = groups
            .entry(ds.motion(seq).unwrap_or("unknown").to_string())
            .or_default();
        group.0.insert(seq);
        group.1.push(pred.len());
        for (k, e) in joint_errors(&p.joints, &truth).into_iter().enumerate() {
            err.push(e);
            unc.push(f64::from(p.uncertainty[k]));
            hm.push(-f64::from(p.hm[k]));
        }
        pred.push(p.joints.to_vec());
        gt.push(truth);
        let r = ds.frame(g).expect("read above");
        let labels = ds.labels(r.sequence);
        visible.push(
            (0..JOINTS)
                .map(|k| labels.body_visible[[r.frame, k]] > 0.5)
                .collect(),
        );
    }
    let metrics = SequenceMetrics::evaluate(&pred, &gt, SkeletonKind::Body)
        .map_err(|e| DataError::Dataset(format!("evaluation: {e}")))?;
    let by_motion = groups
        .into_iter()
        .map(|(motion, (seqs, rows))| {
            let pick =
                |all: &[Vec<Joint>]| rows.iter().map(|&i| all[i].clone()).collect::<Vec<_>>();
            let metrics =
                SequenceMetrics::evaluate(&pick(&pred), &pick(&gt), SkeletonKind::Body)
                    .map_err(|e| DataError::Dataset(format!("evaluation of {motion}: {e}")))?;
            Ok(MotionScore {
                motion,
                sequences: seqs.len(),
                metrics,
            })
        })
        .collect::<Result<Vec<_>, DataError>>()?;
    let finite = hm.iter().all(|v| v.is_finite());
    Ok(BodyEvaluation {
        metrics,
        spearman_spread: spearman(&err, &unc),
        spearman_reference: if finite { spearman(&err, &hm) } else { None },
        by_motion,
        ray: ray_split(&pred, &gt),
        visibility: visibility_split(&pred, &gt, &visible),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use egomocap_geometry::{FisheyeCamera, Pixel};

    /// An asymmetric pose: joint i at (0.03 i − 0.2, 0.1 + 0.05 i, 0.6 + 0.02 i), with
    /// uncertainty i / 20 and HM i.
    fn asymmetric_prediction() -> Prediction {
        Prediction {
            joints: std::array::from_fn(|i| {
                let i = i as f64;
                Joint::new(0.03 * i - 0.2, 0.1 + 0.05 * i, 0.6 + 0.02 * i)
            }),
            uv: [[0.0; 2]; JOINTS],
            uncertainty: std::array::from_fn(|i| i as f32 / 20.0),
            hm: std::array::from_fn(|i| i as f32),
        }
    }

    #[test]
    fn flip_averaging_maps_the_mirror_prediction_back_with_left_and_right_swapped() {
        use egomocap_skeleton::joints::BODY_MIRROR;
        let cam = OcamCalib::builtin_01_12();
        let p = asymmetric_prediction();
        let joints = p.joints;
        // What a perfect network predicts for the mirror image of the same world, but 4 cm
        // further right in its own frame (so 4 cm further left once mirrored back).
        let mut m = p.clone();
        for i in 0..JOINTS {
            let q = joints[i];
            m.joints[BODY_MIRROR[i]] = Joint::new(-q.x + 0.04, q.y, q.z);
            m.uncertainty[BODY_MIRROR[i]] = p.uncertainty[i] + 0.1;
            m.hm[BODY_MIRROR[i]] = p.hm[i];
        }
        let mirror = |m: &Prediction| turned_back(m, &egomocap_geometry::PatchGrid::mirror());
        let a = average_views(&[&p, &mirror(&m)], &cam);
        for (i, &joint) in joints.iter().enumerate() {
            let want = joint - Joint::new(0.02, 0.0, 0.0);
            assert!((a.joints[i] - want).norm() < 1e-12, "joint {i}");
            assert!((a.uncertainty[i] - (p.uncertainty[i] + 0.05)).abs() < 1e-6);
            assert_eq!(a.hm[i], p.hm[i]);
            let u = egomocap_geometry::FisheyeCamera::project(&cam, want).unwrap();
            assert!((f64::from(a.uv[i][0]) - u.x).abs() < 1e-3);
            assert!((f64::from(a.uv[i][1]) - u.y).abs() < 1e-3);
        }
        // No pixels in, none out (the MLP head).
        let nan = Prediction {
            uv: [[f32::NAN; 2]; JOINTS],
            ..p.clone()
        };
        assert!(average_views(&[&nan, &mirror(&m)], &cam).uv[0][0].is_nan());
    }

    #[test]
    fn roll_averaging_turns_each_view_back_before_averaging() {
        let cam = OcamCalib::builtin_01_12();
        let p = asymmetric_prediction();
        let joints = p.joints;
        // A camera rolled by a sees the joints turned by −a about z (written out by hand);
        // a perfect network's rolled views, turned back, are the plain pose again.
        let view = |a: f64, err: f64| {
            let (s, c) = a.sin_cos();
            Prediction {
                joints: joints
                    .map(|q| Joint::new(c * q.x + s * q.y + err, -s * q.x + c * q.y, q.z)),
                uncertainty: p.uncertainty.map(|u| u + 0.3),
                ..p.clone()
            }
        };
        let a = 10f64.to_radians();
        let plus = turned_back(&view(a, 0.0), &egomocap_geometry::PatchGrid::roll(a));
        let minus = turned_back(&view(-a, 0.0), &egomocap_geometry::PatchGrid::roll(-a));
        for (i, joint) in joints.iter().enumerate() {
            assert!((plus.joints[i] - joint).norm() < 1e-12, "joint {i}");
            assert!((minus.joints[i] - joint).norm() < 1e-12, "joint {i}");
            assert!(plus.uv[i][0].is_nan());
        }
        let avg = average_views(&[&p, &plus, &minus], &cam);
        for (i, joint) in joints.iter().enumerate() {
            assert!((avg.joints[i] - joint).norm() < 1e-12);
            assert!((avg.uncertainty[i] - (p.uncertainty[i] + 0.2)).abs() < 1e-6);
            let u = cam.project(*joint).unwrap();
            assert!((f64::from(avg.uv[i][0]) - u.x).abs() < 1e-3);
        }
        // A mirrored and rolled camera (V = mirror · roll) sees joint i as its joint
        // BODY_MIRROR[i] at Vᵀ·q; turned back, the pose is the plain one again.
        use egomocap_skeleton::joints::BODY_MIRROR;
        let v = egomocap_geometry::PatchGrid::mirror() * egomocap_geometry::PatchGrid::roll(a);
        let mut seen = p.clone();
        for (i, joint) in joints.iter().enumerate() {
            seen.joints[BODY_MIRROR[i]] = v.transpose() * joint;
            seen.uncertainty[BODY_MIRROR[i]] = p.uncertainty[i];
        }
        let back = turned_back(&seen, &v);
        for (i, joint) in joints.iter().enumerate() {
            assert!(
                (back.joints[i] - joint).norm() < 1e-12,
                "mirrored joint {i}"
            );
            assert_eq!(back.uncertainty[i], p.uncertainty[i]);
        }
        // A view 3 cm off along its own x comes back 3 cm off along the turned x axis.
        let off = turned_back(&view(a, 0.03), &egomocap_geometry::PatchGrid::roll(a));
        let d = off.joints[0] - joints[0];
        assert!((d - Joint::new(0.03 * a.cos(), 0.03 * a.sin(), 0.0)).norm() < 1e-12);
    }

    #[test]
    fn roll_test_adds_two_views_and_refuses_bad_angles() {
        let img = test_image();
        let plain = untrained().predict_images(std::slice::from_ref(&img));
        let off = untrained().with_roll_test(0.0).unwrap();
        assert_eq!(off.roll_test(), 0.0);
        assert_eq!(off.predict_images(std::slice::from_ref(&img)), plain);
        let on = untrained().with_roll_test(12.0).unwrap();
        assert!((on.roll_test() - 12.0).abs() < 1e-9);
        let rolled = on.predict_images(std::slice::from_ref(&img));
        assert_ne!(rolled[0].joints, plain[0].joints);
        assert!(rolled[0]
            .joints
            .iter()
            .all(|j| j.iter().all(|v| v.is_finite())));
        assert_eq!(on.views.len(), 2);
        let both = untrained()
            .with_flip_test(true)
            .unwrap()
            .with_roll_test(12.0)
            .unwrap();
        assert_eq!(both.views.len(), 5, "mirror, two rolls and their mirrors");
        assert!(
            both.views
                .iter()
                .filter(|(v, _)| v.determinant() < 0.0)
                .count()
                == 3
        );
        // Another camera keeps the roll.
        let moved = on.with_camera(&shifted((1280, 1024))).unwrap();
        assert!((moved.roll_test() - 12.0).abs() < 1e-9);
        for bad in [-1.0, 46.0, f64::NAN] {
            let e = untrained().with_roll_test(bad).err().expect("refused");
            assert!(e.to_string().contains("between 0 and 45"), "{e}");
        }
    }

    #[test]
    fn evaluation_groups_the_frames_by_motion_source() {
        use egomocap_synth::dataset::*;
        let dir = tempfile::tempdir().unwrap();
        let settings = SynthSettings::procedural_only(3, 2, 5, 1, false);
        write_or_check_meta(dir.path(), &settings).unwrap();
        let rays = ray_table(&settings).unwrap();
        for i in 0..3 {
            let (imgs, labels, mut info) = generate_sequence(&settings, &[], &[], &rays, i);
            info["motion"] = serde_json::json!(if i == 1 { "b.bvh" } else { "a.bvh" });
            write_sequence(dir.path(), i, &imgs, &labels, &info).unwrap();
        }
        let ds = Dataset::open(dir.path()).unwrap();
        let frames: Vec<usize> = (0..ds.len()).collect();
        // Every joint off by 10 mm along x in motion a's frames and by 40 mm in b's.
        let preds: Vec<Prediction> = frames
            .iter()
            .map(|&g| {
                let (_, j) = frame_sample(&ds, g).unwrap();
                let dx = if ds.frame(g).unwrap().sequence == 1 {
                    0.04
                } else {
                    0.01
                };
                Prediction {
                    joints: std::array::from_fn(|k| {
                        Joint::new(
                            f64::from(j[3 * k]) + dx,
                            j[3 * k + 1].into(),
                            j[3 * k + 2].into(),
                        )
                    }),
                    uv: [[0.0; 2]; JOINTS],
                    uncertainty: [0.5; JOINTS],
                    hm: [0.5; JOINTS],
                }
            })
            .collect();
        let ev = evaluate(&ds, &frames, &preds).unwrap();
        // 4 frames at 10 mm, 2 at 40 mm.
        assert!(
            (ev.metrics.mpjpe - 0.02).abs() < 1e-6,
            "{}",
            ev.metrics.mpjpe
        );
        let got: Vec<(&str, usize, usize, f64)> = ev
            .by_motion
            .iter()
            .map(|m| {
                (
                    m.motion.as_str(),
                    m.sequences,
                    m.metrics.frames,
                    m.metrics.mpjpe,
                )
            })
            .collect();
        assert_eq!(got.len(), 2);
        assert_eq!((got[0].0, got[0].1, got[0].2), ("a.bvh", 2, 4));
        assert_eq!((got[1].0, got[1].1, got[1].2), ("b.bvh", 1, 2));
        assert!((got[0].3 - 0.01).abs() < 1e-6 && (got[1].3 - 0.04).abs() < 1e-6);
    }

    /// One untrained network for every test: the device's random generator is shared with the
    /// tests running beside, so seeding it again per call would not give the same weights.
    fn untrained() -> BodyModel {
        static NET: std::sync::OnceLock<BodyNet> = std::sync::OnceLock::new();
        let config = BodyNetConfig::preset("tiny").unwrap();
        let device = Device::flex();
        let net = NET
            .get_or_init(|| {
                device.seed(3);
                BodyNet::new(&config, &device)
            })
            .clone();
        BodyModel::with_net(config, net, device, None).unwrap()
    }

    fn shifted(size: (u32, u32)) -> OcamCalib {
        let b = OcamCalib::builtin_01_12();
        let c = b.principal_point();
        OcamCalib::new(
            "shifted",
            size,
            Pixel::new(c.x + 30.0, c.y - 20.0),
            b.c2w().to_vec(),
            b.w2c().to_vec(),
            None,
        )
        .unwrap()
    }

    fn test_image() -> image::RgbImage {
        image::RgbImage::from_fn(256, 256, |x, y| {
            image::Rgb([(x % 251) as u8, (y * 3 % 256) as u8, ((x + y) % 200) as u8])
        })
    }

    #[test]
    fn another_camera_unprojects_through_its_own_rays() {
        let img = test_image();
        let builtin = untrained().predict_images(std::slice::from_ref(&img));
        let cam = shifted((1280, 1024));
        let other = untrained()
            .with_camera(&cam)
            .unwrap()
            .predict_images(std::slice::from_ref(&img));
        assert_ne!(builtin[0].joints, other[0].joints);
        // Each joint lies on the new camera's ray through its predicted pixel, at its depth.
        for j in 0..JOINTS {
            let p = other[0].joints[j];
            let uv = other[0].uv[j];
            let ray = cam
                .pixel_to_ray(Pixel::new(uv[0].into(), uv[1].into()))
                .unwrap();
            let want = ray * p.norm();
            assert!((p - want).norm() < 1e-4, "joint {j}: {p:?} vs {want:?}");
        }
    }

    #[test]
    fn a_camera_of_another_size_is_refused_with_its_size() {
        let e = check_network_camera(&shifted((640, 512))).unwrap_err();
        assert!(e.contains("640×512") && e.contains("1280×1024"), "{e}");
        assert!(untrained().with_camera(&shifted((640, 512))).is_err());
        assert!(check_network_camera(&OcamCalib::builtin_01_12()).is_ok());
    }
}
