//! The pixel-aligned 3D heatmap head (reference-method §3): deconvolutions to a J × D × H × W
//! volume per image, one softmax per joint over all its voxels, soft-argmax (the expectation of
//! the voxel index along each axis), voxel → full-resolution pixel and metres as §3.4, and the
//! fisheye unprojection to camera-frame joints — all differentiable, so the 3D MPJPE loss trains
//! the whole network.

use burn::module::{Module, Param};
use burn::nn::conv::{ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Initializer};
use burn::tensor::activation::{relu, softmax};
use burn::tensor::{Device, Tensor, TensorData};
use egomocap_geometry::OcamCalib;

use crate::config::JOINTS;

/// One ConvTranspose2d(k4, s2, p1, no bias) + BatchNorm + ReLU stage.
#[derive(Module, Debug)]
pub(crate) struct Upsample {
    pub(crate) deconv: ConvTranspose2d,
    pub(crate) norm: BatchNorm,
}

/// The head.
#[derive(Module, Debug)]
pub struct HeatmapHead {
    pub(crate) stages: Vec<Upsample>,
    /// A learned scale of the logits before the softmax (one scalar, starting at 1 = the
    /// original's head). BatchNorm leaves the logits at unit scale and a softmax over 32k
    /// voxels of unit-scale values is nearly flat; one scalar can sharpen all joints at once.
    /// (Starting it at 4 trained worse: 288 vs 251 mm validation MPJPE after 600 / 500 steps.)
    sharpness: Param<Tensor<1>>,
    depth_bins: usize,
    max_depth_m: f64,
}

/// Initial value of [`HeatmapHead`]'s logit scale.
pub const INITIAL_SHARPNESS: f32 = 1.0;

/// What the head computes for a batch of B images.
#[derive(Debug, Clone)]
pub struct HeatmapOut {
    /// Camera-frame joints, metres, `(B, J, 3)`.
    pub joints: Tensor<3>,
    /// Full-resolution pixels `(B, J, 2)`.
    pub uv: Tensor<3>,
    /// Distance to the optical centre, metres, `(B, J)`.
    pub depth: Tensor<2>,
    /// Soft-argmax position (x̂ column, ŷ row, ẑ depth bin), voxels, `(B, J, 3)`.
    pub voxel: Tensor<3>,
    /// Spread of each joint's softmax about its mean, `sqrt(var x + var y + var z)`, voxels,
    /// `(B, J)` (one of the two uncertainties, see `uncertainty`).
    pub spread: Tensor<2>,
    /// The logits `(B, J, D, H, W)`: the ReLU output times the learned scale (the reference's
    /// "raw heatmap" up to that factor).
    pub logits: Tensor<5>,
    /// Their softmax over each joint's voxels `(B, J, D, H, W)` ([`joint_softmax`]): what the
    /// soft-argmax averages, and what [`voxel_cross_entropy`] reuses.
    pub probs: Tensor<5>,
}

impl HeatmapHead {
    /// A head on a `width`-channel N×N feature map; `channels` per stage, the last J × D.
    pub fn new(
        width: usize,
        channels: &[usize],
        depth_bins: usize,
        max_depth_m: f64,
        device: &Device,
    ) -> Self {
        let mut cin = width;
        let stages = channels
            .iter()
            .map(|&cout| {
                let s = Upsample {
                    deconv: ConvTranspose2dConfig::new([cin, cout], [4, 4])
                        .with_stride([2, 2])
                        .with_padding([1, 1])
                        .with_bias(false)
                        .with_initializer(Initializer::Normal {
                            mean: 0.0,
                            std: 0.001,
                        })
                        .init(device),
                    norm: BatchNormConfig::new(cout).init(device),
                };
                cin = cout;
                s
            })
            .collect();
        HeatmapHead {
            stages,
            sharpness: Param::from_tensor(Tensor::from_data(
                TensorData::new(vec![INITIAL_SHARPNESS], [1]),
                device,
            )),
            depth_bins,
            max_depth_m,
        }
    }

    /// Features `(B, N², C)` of an N×N grid (token n = row·N + column) → joints.
    pub fn forward(&self, features: Tensor<3>, rays: &OcamRays) -> HeatmapOut {
        let [b, t, c] = features.dims();
        let n = (t as f64).sqrt().round() as usize;
        let mut x: Tensor<4> = features.swap_dims(1, 2).reshape([b, c, n, n]);
        for s in &self.stages {
            x = relu(s.norm.forward(s.deconv.forward(x)));
        }
        let [_, _, h, w] = x.dims();
        let d = self.depth_bins;
        let scale: Tensor<5> = self.sharpness.val().reshape([1, 1, 1, 1, 1]);
        let logits: Tensor<5> = x.reshape([b, JOINTS, d, h, w]) * scale;
        let probs = joint_softmax(logits.clone());
        let (voxel, spread) = soft_argmax_of(probs.clone());
        let mx = voxel.clone().narrow(2, 0, 1);
        let my = voxel.clone().narrow(2, 1, 1);
        let mz = voxel.clone().narrow(2, 2, 1);
        // §3.4: u = x̂/W·1024 + 128, v = ŷ/H·1024, d = ẑ·max/D.
        let u = mx.clone().mul_scalar(1024.0 / w as f64).add_scalar(128.0);
        let v = my.clone().mul_scalar(1024.0 / h as f64);
        let depth = mz.clone().mul_scalar(self.max_depth_m / d as f64);
        let joints = rays.unproject(u.clone(), v.clone(), depth.clone());
        HeatmapOut {
            joints,
            uv: Tensor::cat(vec![u, v], 2),
            depth: depth.reshape([b, JOINTS]),
            voxel,
            spread,
            logits,
            probs,
        }
    }
}

/// One softmax per joint over all voxels of `logits` `(B, J, D, H, W)`, then the expectation of
/// the voxel index along each axis: `(x̂ column, ŷ row, ẑ depth)` `(B, J, 3)` in voxels, and the
/// spread `sqrt(var x + var y + var z)` `(B, J)` in voxels.
pub fn soft_argmax(logits: Tensor<5>) -> (Tensor<3>, Tensor<2>) {
    soft_argmax_of(joint_softmax(logits))
}

/// One softmax per joint over all voxels of `logits` `(B, J, D, H, W)`.
pub fn joint_softmax(logits: Tensor<5>) -> Tensor<5> {
    let [b, j, d, h, w] = logits.dims();
    softmax(logits.reshape([b, j, d * h * w]), 2).reshape([b, j, d, h, w])
}

/// [`soft_argmax`] of the per-joint softmax `probs` ([`joint_softmax`]).
pub fn soft_argmax_of(probs: Tensor<5>) -> (Tensor<3>, Tensor<2>) {
    let [b, j, d, h, w] = probs.dims();
    let device = probs.device();
    // Marginals along each axis and their first two moments.
    let moments = |marginal: Tensor<3>, len: usize| {
        let idx: Tensor<3> = Tensor::<1>::from_data(
            TensorData::new((0..len).map(|i| i as f32).collect::<Vec<_>>(), [len]),
            &device,
        )
        .reshape([1, 1, len]);
        let mean = (marginal.clone() * idx.clone()).sum_dim(2); // (B, J, 1)
        let var = (marginal * (idx - mean.clone()).powf_scalar(2.0)).sum_dim(2);
        (mean, var)
    };
    let px: Tensor<3> = probs.clone().sum_dims(&[2, 3]).reshape([b, j, w]);
    let py: Tensor<3> = probs.clone().sum_dims(&[2, 4]).reshape([b, j, h]);
    let pz: Tensor<3> = probs.sum_dims(&[3, 4]).reshape([b, j, d]);
    let (mx, vx) = moments(px, w);
    let (my, vy) = moments(py, h);
    let (mz, vz) = moments(pz, d);
    let spread = (vx + vy + vz).clamp_min(0.0).sqrt().reshape([b, j]);
    (Tensor::cat(vec![mx, my, mz], 2), spread)
}

/// The voxel `(x̂ column, ŷ row, ẑ depth bin)` of a labelled full-resolution pixel `(u, v)` and
/// distance `depth` (metres) in a `[D, H, W]` grid: the inverse of §3.4's mapping in
/// [`HeatmapHead::forward`] (`u = x̂/W·1024 + 128`, `v = ŷ/H·1024`, `d = ẑ·max/D`).
pub fn label_voxel(u: f64, v: f64, depth: f64, grid: [usize; 3], max_depth_m: f64) -> [f64; 3] {
    let [d, h, w] = grid;
    [
        (u - 128.0) * w as f64 / 1024.0,
        v * h as f64 / 1024.0,
        depth * d as f64 / max_depth_m,
    ]
}

/// Per joint, the cross-entropy `−Σ t log softmax(logits)` of `logits` `(B, J, D, H, W)` (one
/// softmax over all voxels of a joint, as [`soft_argmax`]; `probs` is it, [`joint_softmax`])
/// against a normalised Gaussian target `t` of `sigma` voxels around `target` `(B, J, 3)`
/// (x̂, ŷ, ẑ voxels, [`label_voxel`]): `(B, J)`. The target is separable, `t = tz·ty·tx`, so
/// `Σ t·logits` is three contractions and no `(B, J, D, H, W)` target is built. Where the
/// soft-argmax loss alone gives every voxel a gradient only through the mean, this one tells
/// each voxel whether the joint is there.
///
/// The log-normaliser comes from the softmax the soft-argmax already computed, without a
/// second pass of exponentials over the volume (the training's largest after the matrix
/// products): at the peak voxel k, `p_k = exp(l_k − lse)`, so `lse = l_k − log p_k`, with
/// `p_k ≥ 1/(D·H·W)` far from underflow. Both are read at the same k, so the gradient is
/// exactly `softmax − t` (tested).
pub fn voxel_cross_entropy(
    logits: Tensor<5>,
    probs: Tensor<5>,
    target: Tensor<3>,
    sigma: f64,
) -> Tensor<2> {
    let [b, j, d, h, w] = logits.dims();
    let device = logits.device();
    let axis = |len: usize, k: usize| -> Tensor<3> {
        let idx: Tensor<3> = Tensor::<1>::from_data(
            TensorData::new((0..len).map(|i| i as f32).collect::<Vec<_>>(), [len]),
            &device,
        )
        .reshape([1, 1, len]);
        let g = (idx - target.clone().narrow(2, k, 1))
            .powf_scalar(2.0)
            .div_scalar(-2.0 * sigma * sigma)
            .exp();
        g.clone() / g.sum_dim(2).clamp_min(1e-30)
    };
    let (tx, ty, tz) = (axis(w, 0), axis(h, 1), axis(d, 2));
    let along_x: Tensor<4> = (logits.clone() * tx.reshape([b, j, 1, 1, w]))
        .sum_dim(4)
        .reshape([b, j, d, h]);
    let along_y: Tensor<3> = (along_x * ty.reshape([b, j, 1, h]))
        .sum_dim(3)
        .reshape([b, j, d]);
    let expected: Tensor<2> = (along_y * tz).sum_dim(2).reshape([b, j]);
    let flat: Tensor<3> = logits.reshape([b, j, d * h * w]);
    let at = flat.clone().detach().argmax(2);
    let peak = flat.gather(2, at.clone());
    let p_peak = probs.reshape([b, j, d * h * w]).gather(2, at);
    let lse: Tensor<2> = (peak - p_peak.log()).reshape([b, j]);
    lse - expected
}

/// The OCamCalib unprojection of reference-method §1.2 as tensor operations, so that gradients
/// flow from 3D joints back to the soft-argmax: `ray = normalise(x, y, −Σ cᵢ ρⁱ)` with
/// `(x, y) = (u − cx, v − cy)`, taken back through the camera's affine stretch when it has one
/// ([`OcamCalib::with_stretch`]).
#[derive(Debug, Clone)]
pub struct OcamRays {
    centre: (f64, f64),
    c2w: Vec<f64>,
    stretch: Option<[f64; 3]>,
}

impl OcamRays {
    pub fn new(camera: &OcamCalib) -> Self {
        let c = camera.principal_point();
        OcamRays {
            centre: (c.x, c.y),
            c2w: camera.c2w().to_vec(),
            stretch: (camera.stretch() != egomocap_geometry::NO_STRETCH).then(|| camera.stretch()),
        }
    }

    /// [`OcamRays::unproject`] of one pixel `(u, v)` at distance `d` metres, in float64 (no
    /// gradient, so no offset at the principal point): the camera-frame point, metres.
    pub fn unproject_f64(&self, u: f64, v: f64, d: f64) -> [f64; 3] {
        let (x, y) = (u - self.centre.0, v - self.centre.1);
        let (x, y) = match self.stretch {
            None => (x, y),
            Some([c, dd, e]) => {
                let det = c - dd * e;
                ((c * x - e * y) / det, (y - dd * x) / det)
            }
        };
        let rho = x.hypot(y);
        let z = -self.c2w.iter().rev().fold(0.0, |acc, &c| acc * rho + c);
        let scale = d / (x * x + y * y + z * z).sqrt();
        [x * scale, y * scale, z * scale]
    }

    /// Pixels `u`, `v` and distances `d` (all `(B, J, 1)`) → camera-frame points `(B, J, 3)`.
    pub fn unproject(&self, u: Tensor<3>, v: Tensor<3>, d: Tensor<3>) -> Tensor<3> {
        let x = u.sub_scalar(self.centre.0);
        let y = v.sub_scalar(self.centre.1);
        let (x, y) = match self.stretch {
            None => (x, y),
            Some([c, dd, e]) => {
                let det = c - dd * e;
                (
                    (x.clone().mul_scalar(c) - y.clone().mul_scalar(e)).div_scalar(det),
                    (y - x.mul_scalar(dd)).div_scalar(det),
                )
            }
        };
        // A tiny offset keeps the gradient of ρ finite at the principal point.
        let rho = (x.clone().powf_scalar(2.0) + y.clone().powf_scalar(2.0))
            .add_scalar(1e-9)
            .sqrt();
        let mut poly = rho.zeros_like();
        for &c in self.c2w.iter().rev() {
            poly = poly * rho.clone() + c;
        }
        let z = poly.neg();
        let norm =
            (x.clone().powf_scalar(2.0) + y.clone().powf_scalar(2.0) + z.clone().powf_scalar(2.0))
                .sqrt();
        let scale = d / norm;
        Tensor::cat(vec![x * scale.clone(), y * scale.clone(), z * scale], 2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn device() -> Device {
        Device::flex()
    }

    fn scalar(v: f32) -> Tensor<3> {
        Tensor::<3>::from_data(TensorData::new(vec![v], [1, 1, 1]), &device())
    }

    /// `rays` unprojects pixel `(u, v)` at `d` metres to `d` times the geometry crate's ray of
    /// `camera`.
    fn assert_unprojects_as(rays: &OcamRays, camera: &OcamCalib, (u, v): (f64, f64), d: f32) {
        use egomocap_geometry::{FisheyeCamera, Pixel};
        let ray = camera.pixel_to_ray(Pixel::new(u, v)).unwrap();
        let p = rays
            .unproject(scalar(u as f32), scalar(v as f32), scalar(d))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for k in 0..3 {
            assert!(
                (f64::from(p[k]) - f64::from(d) * ray[k]).abs() < 1e-5,
                "({u}, {v}): {p:?} vs {ray:?}"
            );
        }
    }

    #[test]
    fn unprojection_matches_the_reference_check_value() {
        // §3.4: voxel (32, 32, 32) of 64³ → pixel (640, 512), d = 1 → (0.0867, −0.0530, 0.9948).
        let cam = OcamCalib::builtin_01_12();
        let rays = OcamRays::new(&cam);
        let p = rays
            .unproject(scalar(640.0), scalar(512.0), scalar(1.0))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for (got, want) in p.iter().zip([0.0867, -0.0530, 0.9948]) {
            assert!((got - want).abs() < 6e-5, "{p:?}");
        }
        // And agrees with the geometry crate's model away from the centre.
        assert_unprojects_as(&rays, &cam, (300.0, 800.0), 1.3);
    }

    #[test]
    fn a_stretched_camera_unprojects_through_its_stretch() {
        use egomocap_geometry::{FisheyeCamera, Pixel};
        let plain = OcamCalib::builtin_01_12();
        let cam = plain.clone().with_stretch([1.012, 0.006, -0.009]).unwrap();
        let rays = OcamRays::new(&cam);
        for px in [(300.0, 800.0), (1000.0, 150.0)] {
            let moved = cam.pixel_to_ray(Pixel::new(px.0, px.1)).unwrap()
                - plain.pixel_to_ray(Pixel::new(px.0, px.1)).unwrap();
            assert!(moved.norm() > 1e-3, "the stretch must matter here");
            assert_unprojects_as(&rays, &cam, px, 1.3);
        }
    }

    #[test]
    fn label_voxel_inverts_the_reference_mapping() {
        // §3.4's check value: voxel (32, 32, 32) of 64³ ↔ pixel (640, 512), 1 m of 2 m.
        let v = label_voxel(640.0, 512.0, 1.0, [64, 64, 64], 2.0);
        assert_eq!(v, [32.0, 32.0, 32.0]);
        let v = label_voxel(128.0, 1024.0, 2.0, [32, 16, 8], 2.0);
        assert_eq!(v, [0.0, 16.0, 32.0]);
    }

    #[test]
    fn voxel_cross_entropy_matches_a_brute_force_sum() {
        let (b, j, d, h, w) = (2, 2, 3, 4, 5);
        let n = b * j * d * h * w;
        // Deterministic, uneven logits.
        let logits: Vec<f32> = (0..n)
            .map(|i| ((i * 37 % 23) as f32 - 11.0) * 0.3)
            .collect();
        let target = vec![
            2.2f32, 1.0, 0.5, //
            0.0, 3.0, 2.0, //
            4.5, 0.2, 1.7, //
            1.0, 1.9, 0.0,
        ];
        let sigma = 0.8;
        let l = Tensor::<5>::from_data(TensorData::new(logits.clone(), [b, j, d, h, w]), &device());
        let got = voxel_cross_entropy(
            l.clone(),
            joint_softmax(l),
            Tensor::<3>::from_data(TensorData::new(target.clone(), [b, j, 3]), &device()),
            sigma,
        )
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
        for q in 0..b * j {
            let l = &logits[q * d * h * w..(q + 1) * d * h * w];
            let (tx, ty, tz) = (
                target[3 * q] as f64,
                target[3 * q + 1] as f64,
                target[3 * q + 2] as f64,
            );
            let mut t = vec![0.0f64; d * h * w];
            for z in 0..d {
                for y in 0..h {
                    for x in 0..w {
                        let r2 = (x as f64 - tx).powi(2)
                            + (y as f64 - ty).powi(2)
                            + (z as f64 - tz).powi(2);
                        t[(z * h + y) * w + x] = (-r2 / (2.0 * sigma * sigma)).exp();
                    }
                }
            }
            let tsum: f64 = t.iter().sum();
            let lse = l.iter().map(|&v| (v as f64).exp()).sum::<f64>().ln();
            let ce: f64 = t
                .iter()
                .zip(l)
                .map(|(t, &v)| -(t / tsum) * (v as f64 - lse))
                .sum();
            assert!(
                (f64::from(got[q]) - ce).abs() < 1e-4,
                "joint {q}: {} vs {ce}",
                got[q]
            );
        }
    }

    #[test]
    fn voxel_cross_entropy_has_the_gradient_softmax_minus_target() {
        // d/dl [log Σ exp l − Σ t l] = softmax(l) − t for a normalised t; with ties at the
        // maximum (joint 0 has its peak value three times) and without.
        let (j, d, h, w) = (2, 2, 3, 4);
        let n = d * h * w;
        let mut logits: Vec<f32> = (0..j * n)
            .map(|i| ((i * 13 % 19) as f32 - 9.0) * 0.25)
            .collect();
        let top = logits[..n].iter().cloned().fold(f32::MIN, f32::max);
        logits[3] = top;
        logits[17] = top;
        logits[n - 1] = top;
        let target = vec![1.3f32, 0.4, 0.7, 3.0, 2.0, 0.0];
        let sigma = 0.9;
        let ad = device().autodiff();
        let l = Tensor::<5>::from_data(TensorData::new(logits.clone(), [1, j, d, h, w]), &ad)
            .require_grad();
        let t = Tensor::<3>::from_data(TensorData::new(target.clone(), [1, j, 3]), &ad);
        let ce = voxel_cross_entropy(l.clone(), joint_softmax(l.clone()), t, sigma);
        let grads = ce.sum().backward();
        let got = l
            .grad(&grads)
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for q in 0..j {
            let lq = &logits[q * n..(q + 1) * n];
            let z: f64 = lq.iter().map(|&v| f64::from(v).exp()).sum();
            let g = |x: usize, c: usize| {
                (-(x as f64 - f64::from(target[3 * q + c])).powi(2) / (2.0 * sigma * sigma)).exp()
            };
            let t_of = |i: usize| g(i % w, 0) * g(i / w % h, 1) * g(i / (w * h), 2);
            let tsum: f64 = (0..n).map(t_of).sum();
            for (i, &v) in lq.iter().enumerate() {
                let want = f64::from(v).exp() / z - t_of(i) / tsum;
                let have = f64::from(got[q * n + i]);
                assert!(
                    (have - want).abs() < 1e-5,
                    "joint {q} voxel {i}: {have} vs {want}"
                );
            }
        }
    }

    #[test]
    fn soft_argmax_finds_a_peak_and_the_spread_of_a_flat_volume() {
        let (d, h, w) = (4, 6, 8);
        let mut v = vec![0.0f32; 2 * d * h * w];
        // Joint 0: a sharp peak at (x 5, y 2, z 3); joint 1: flat.
        v[(3 * h + 2) * w + 5] = 40.0;
        let logits = Tensor::<5>::from_data(TensorData::new(v, [1, 2, d, h, w]), &device());
        let (vox, spread) = soft_argmax(logits);
        let vox = vox.into_data().try_to_vec::<f32>().unwrap();
        let spread = spread.into_data().try_to_vec::<f32>().unwrap();
        for (got, want) in vox[..3].iter().zip([5.0, 2.0, 3.0]) {
            assert!((got - want).abs() < 1e-4, "{vox:?}");
        }
        assert!(spread[0] < 1e-3);
        // Uniform: means (n − 1)/2, variances (n² − 1)/12 per axis.
        for (got, want) in vox[3..].iter().zip([3.5, 2.5, 1.5]) {
            assert!((got - want).abs() < 1e-4, "{vox:?}");
        }
        let var: f32 = [w, h, d].iter().map(|&n| (n * n - 1) as f32 / 12.0).sum();
        assert!((spread[1] - var.sqrt()).abs() < 1e-4, "{spread:?}");
    }
}
