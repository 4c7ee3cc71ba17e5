//! From images to network inputs: ImageNet normalisation, photometric augmentation, the
//! FisheyeViT patch gather (or the plain-ViT regular patches), and a background batch loader.
//!
//! The patch gather runs here, on the CPU in the loader threads, with the precomputed bilinear
//! plan of `egomocap-geometry` (0.63 ms per frame, measured), not inside the network: it has no
//! weights and the same numbers result (`grid_sample`, bilinear, zero padding, align_corners).

use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver};

use egomocap_geometry::preprocess::{IMAGENET_MEAN, IMAGENET_STD};
use egomocap_geometry::sampling::BilinearPlan;
use egomocap_geometry::{OcamCalib, PatchGridSpec};
use egomocap_skeleton::Joint;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::config::{InputConfig, INPUT_SIDE, JOINTS};
use crate::source::TrainingSource;
pub use crate::source::{frame_joints, frame_sample, frame_uv, DataError};

/// Image → tokens for one input configuration.
#[derive(Debug, Clone)]
pub struct Tokeniser {
    input: InputConfig,
    plan: Option<BilinearPlan>,
    /// Inside the reference disc mask (§1.5), per 256² input pixel.
    disc: Vec<bool>,
}

impl Tokeniser {
    /// The tokeniser of `input` for `camera` (the 256² crop of its 1280×1024 image).
    pub fn new(input: &InputConfig, camera: &OcamCalib) -> Result<Self, DataError> {
        Self::build(input, camera, None)
    }

    /// The tokeniser that shows FisheyeViT the mirror image of the world (x → −x in the camera
    /// frame; `PatchGrid::mirrored`), for test-time flip averaging; `None` for the plain-ViT
    /// input, whose regular patches of the distorted image have no exact mirror.
    pub fn mirrored(input: &InputConfig, camera: &OcamCalib) -> Result<Option<Self>, DataError> {
        Self::viewed_through(input, camera, &egomocap_geometry::PatchGrid::mirror())
    }

    /// The tokeniser that shows FisheyeViT what a virtual camera with the same lens and rays
    /// `view · ray` sees (`PatchGrid::viewed_through`; `PatchGrid::roll` for a camera rolled
    /// about its optical axis), for test-time view averaging; `None` for the plain-ViT input.
    pub fn viewed_through(
        input: &InputConfig,
        camera: &OcamCalib,
        view: &nalgebra::Matrix3<f64>,
    ) -> Result<Option<Self>, DataError> {
        match input {
            InputConfig::Fisheye { .. } => Self::build(input, camera, Some(view)).map(Some),
            InputConfig::Plain { .. } => Ok(None),
        }
    }

    /// `view`: the virtual camera's rays in this camera's frame (`None`: the camera itself).
    fn build(
        input: &InputConfig,
        camera: &OcamCalib,
        view: Option<&nalgebra::Matrix3<f64>>,
    ) -> Result<Self, DataError> {
        let plan = match *input {
            InputConfig::Fisheye {
                patches,
                patch_size,
                half_extent,
            } => {
                let grid = PatchGridSpec {
                    patches,
                    patch_size,
                    half_extent,
                }
                .build(camera)
                .and_then(|g| match view {
                    None => Ok(g),
                    Some(v) => g.viewed_through(camera, v),
                })
                .map_err(|e| DataError::Dataset(format!("patch grid: {e}")))?;
                let points = grid.input_indices(INPUT_SIDE as u32);
                Some(BilinearPlan::new(&points, INPUT_SIDE, INPUT_SIDE))
            }
            InputConfig::Plain { .. } => None,
        };
        Ok(Tokeniser {
            input: *input,
            plan,
            disc: disc(),
        })
    }

    /// The FisheyeViT tokeniser that samples at the grid values `grid` as an official
    /// checkpoint stores them (`patches_2d`, `(N², M, M, 2)` row-major, `(g_x, g_y)` per
    /// sample, §2.3) instead of a grid computed from a camera: `grid_sample(align_corners=True)`
    /// reads 256² input index `(g + 1)/2·255`, bilinear, zero outside (§2.4). The error says
    /// when the grid does not fit `input`.
    pub fn from_grid_values(input: &InputConfig, grid: &[f32]) -> Result<Self, DataError> {
        let InputConfig::Fisheye {
            patches,
            patch_size,
            ..
        } = *input
        else {
            return Err(DataError::Dataset(
                "a sampling grid needs the fisheye (tangent-patch) input".into(),
            ));
        };
        let want = patches * patches * patch_size * patch_size * 2;
        if grid.len() != want {
            return Err(DataError::Dataset(format!(
                "the sampling grid has {} values, the input ({patches}² patches of \
                 {patch_size}² samples) needs {want}",
                grid.len()
            )));
        }
        let scale = (INPUT_SIDE as f64 - 1.0) / 2.0;
        let points: Vec<egomocap_geometry::Pixel> = grid
            .chunks_exact(2)
            .map(|g| {
                egomocap_geometry::Pixel::new(
                    (f64::from(g[0]) + 1.0) * scale,
                    (f64::from(g[1]) + 1.0) * scale,
                )
            })
            .collect();
        Ok(Tokeniser {
            input: *input,
            plan: Some(BilinearPlan::new(&points, INPUT_SIDE, INPUT_SIDE)),
            disc: disc(),
        })
    }

    /// Numbers per token (3·M²).
    pub fn token_len(&self) -> usize {
        self.input.token_len(INPUT_SIDE)
    }

    /// Tokens of a planar normalised `3 × 256 × 256` input: `N² × 3·M²`, each token's numbers
    /// in (channel, row, column) order.
    pub fn tokens(&self, planar: &[f32]) -> Vec<f32> {
        match (&self.plan, self.input) {
            (Some(plan), InputConfig::Fisheye { patch_size, .. }) => {
                plan.sample_planar_grouped(planar, patch_size * patch_size)
            }
            (_, input) => {
                let n = input.patches();
                let m = INPUT_SIDE / n;
                let plane = INPUT_SIDE * INPUT_SIDE;
                let mut out = Vec::with_capacity(3 * plane);
                for j in 0..n {
                    for i in 0..n {
                        for c in 0..3 {
                            for r in 0..m {
                                let row = (j * m + r) * INPUT_SIDE + i * m;
                                out.extend_from_slice(
                                    &planar[c * plane + row..c * plane + row + m],
                                );
                            }
                        }
                    }
                }
                out
            }
        }
    }

    /// A 256² RGB image → planar normalised input, optionally photometrically augmented with
    /// `rng`; pixels outside the disc mask are black before normalisation, as §1.5.
    pub fn normalise(&self, rgb: &image::RgbImage, augment: Option<&mut ChaCha8Rng>) -> Vec<f32> {
        let plane = INPUT_SIDE * INPUT_SIDE;
        let mut lin: Vec<[f32; 3]> = rgb
            .pixels()
            .map(|p| p.0.map(|v| f32::from(v) / 255.0))
            .collect();
        if let Some(rng) = augment {
            photometric(&mut lin, rng);
        }
        let mut out = vec![0.0f32; 3 * plane];
        for (i, px) in lin.iter().enumerate() {
            let px = if self.disc[i] { *px } else { [0.0; 3] };
            for c in 0..3 {
                out[c * plane + i] = (px[c] - IMAGENET_MEAN[c]) / IMAGENET_STD[c];
            }
        }
        out
    }
}

/// The reference disc mask (§1.5) per 256² input pixel: input pixel x ↔ u = 4x + 1.5 + 128,
/// y ↔ v = 4y + 1.5; inside when (u−640)² + (v−512)² ≤ 509².
fn disc() -> Vec<bool> {
    (0..INPUT_SIDE * INPUT_SIDE)
        .map(|i| {
            let (x, y) = ((i % INPUT_SIDE) as f64, (i / INPUT_SIDE) as f64);
            let (u, v) = (4.0 * x + 1.5 + 128.0, 4.0 * y + 1.5);
            (u - 640.0).powi(2) + (v - 512.0).powi(2) <= 509.0f64.powi(2)
        })
        .collect()
}

/// Brightness ×0.65–1.35, contrast ×0.7–1.3, saturation ×0.6–1.4, channel gains ±10 %, noise
/// σ ≤ 0.03, all clamped to [0, 1] (values are display-referred, as the JPEGs are).
pub(crate) fn photometric(px: &mut [[f32; 3]], rng: &mut ChaCha8Rng) {
    let brightness = rng.gen_range(0.65..1.35f32);
    let contrast = rng.gen_range(0.7..1.3f32);
    let saturation = rng.gen_range(0.6..1.4f32);
    let gains = [0; 3].map(|_| rng.gen_range(0.9..1.1f32));
    let sigma = rng.gen_range(0.0..0.03f32);
    let mean = px.iter().map(|p| (p[0] + p[1] + p[2]) / 3.0).sum::<f32>() / px.len().max(1) as f32;
    for p in px.iter_mut() {
        let grey = (p[0] + p[1] + p[2]) / 3.0;
        for c in 0..3 {
            let mut v = grey + (p[c] - grey) * saturation;
            v = mean + (v - mean) * contrast;
            v *= brightness * gains[c];
            if sigma > 0.0 {
                // Irwin–Hall(4) approximation of a normal draw: cheap and bounded.
                let u: f32 = (0..4).map(|_| rng.gen::<f32>()).sum::<f32>() - 2.0;
                v += u * sigma * 1.732;
            }
            p[c] = v.clamp(0.0, 1.0);
        }
    }
}

/// A frame as the networks see it: the 256² input, and the disc-masked frame itself when it
/// has the built-in camera's calibrated size 1280×1024 (the hand crops are cut from it).
#[derive(Debug, Clone)]
pub struct NetworkFrame {
    pub input: image::RgbImage,
    pub calibrated: Option<image::RgbImage>,
}

/// An image as the network input: a 256² image as it is, a calibrated-size frame (5:4, e.g.
/// 1280×1024) through the reference preprocessing (§1.5). The error says what is wrong with
/// the size.
pub fn network_frame(rgb: image::RgbImage) -> Result<NetworkFrame, String> {
    if rgb.dimensions() == (INPUT_SIDE as u32, INPUT_SIDE as u32) {
        return Ok(NetworkFrame {
            input: rgb,
            calibrated: None,
        });
    }
    if u64::from(rgb.width()) * 4 != u64::from(rgb.height()) * 5 {
        return Err(format!(
            "{}×{} is neither the 256² network input nor a 5:4 frame of the calibration (for \
             frames of another shape, crop them to 5:4 and pass the crop's camera: `egomocap \
             camera export --crop X,Y,W,H --resize 1280,1024`, docs/cli.md)",
            rgb.width(),
            rgb.height()
        ));
    }
    let pre = egomocap_geometry::preprocess::Preprocess::for_image_size(rgb.dimensions())
        .ok_or_else(|| "taller than wide".to_string())?;
    let out = pre.run(&rgb).map_err(|e| e.to_string())?;
    Ok(NetworkFrame {
        input: out.input_rgb,
        calibrated: (rgb.dimensions() == (1280, 1024)).then_some(out.masked),
    })
}

/// Reads a frame as the 256² network input ([`network_frame`]): a 256² image (a `synth --size
/// 256` render) as it is, a full frame (`--size full`) through the reference preprocessing, so
/// that training and evaluation read either kind of dataset as `predict` does (each read of a
/// full frame resamples it, so training on such a set is slower). Errors name the file.
pub fn read_network_input(path: &Path) -> Result<image::RgbImage, DataError> {
    read_network_frame(path).map(|f| f.input)
}

/// Reads a frame as the networks see it ([`network_frame`]): the input, and the calibrated
/// frame when it has the built-in camera's size. Errors name the file.
pub fn read_network_frame(path: &Path) -> Result<NetworkFrame, DataError> {
    network_frame(read_rgb(path)?).map_err(|message| DataError::Image {
        path: path.to_path_buf(),
        message,
    })
}

/// The augmentation random stream of item `i` of a batch whose augmentation is seeded with
/// `(seed, first stream)`; `None` when the batch is not augmented.
pub fn augment_stream(augment_seed: Option<(u64, u64)>, i: usize) -> Option<ChaCha8Rng> {
    augment_seed.map(|(seed, pos)| {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(pos + i as u64);
        r
    })
}

/// Reads an image file as RGB8. A JPEG or PNG that is cut short or structurally broken is an
/// error naming the file ([`egomocap_data::image_file::check_complete`]), not an image with
/// the missing rows filled in, as the JPEG decoder alone would give.
pub fn read_rgb(path: &Path) -> Result<image::RgbImage, DataError> {
    let err = |message: String| DataError::Image {
        path: path.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
    egomocap_data::image_file::check_complete(&bytes).map_err(err)?;
    let format = image::ImageFormat::from_path(path)
        .ok()
        .or_else(|| image::guess_format(&bytes).ok());
    let decoded = match format {
        Some(f) => image::load_from_memory_with_format(&bytes, f),
        None => image::load_from_memory(&bytes),
    };
    decoded
        .map(|i| i.to_rgb8())
        // The JPEG decoder ends its messages with a line break.
        .map_err(|e| err(e.to_string().trim_end().to_owned()))
}

/// One batch: tokens `(B, T, K)` and ground-truth joints `(B, 15, 3)` (metres, camera frame).
#[derive(Debug, Clone)]
pub struct Batch {
    pub size: usize,
    pub tokens: Vec<f32>,
    pub joints: Vec<f32>,
    /// Their full-resolution pixels `(B, 15, 2)` (the labels' `body_uv`).
    pub uv: Vec<f32>,
    /// Global frame indices.
    pub frames: Vec<usize>,
}

/// Mirror augmentation: a training frame shown as its mirror image (x → −x in the camera
/// frame) through the mirrored patch grid, with labels to match — each joint mirrored and left
/// and right swapped (`BODY_MIRROR`), its pixels the mirrored joint's projection. Exact for the
/// fisheye input only: the mirror world is sampled through the same lens, so no image is
/// flipped and the calibration's asymmetry (its centre is not the image centre) stays right.
#[derive(Debug, Clone)]
pub struct MirrorAugment {
    tok: Tokeniser,
    camera: OcamCalib,
}

impl MirrorAugment {
    /// The mirror augmentation of `input` for `camera`; `None` for the plain-ViT input.
    pub fn new(input: &InputConfig, camera: &OcamCalib) -> Result<Option<Self>, DataError> {
        Ok(
            Tokeniser::mirrored(input, camera)?.map(|tok| MirrorAugment {
                tok,
                camera: camera.clone(),
            }),
        )
    }

    /// The labels of the mirror world: joints `(15 × 3)` metres and pixels `(15 × 2)`. Errors
    /// when a mirrored joint has no projection (it then lies outside the lens's field of view).
    pub fn labels(&self, joints: &[f32; 45]) -> Result<([f32; 45], [f32; 30]), String> {
        use egomocap_geometry::FisheyeCamera;
        let pose: [Joint; JOINTS] = std::array::from_fn(|k| {
            Joint::new(
                joints[3 * k].into(),
                joints[3 * k + 1].into(),
                joints[3 * k + 2].into(),
            )
        });
        let mirrored = egomocap_skeleton::joints::mirror_body(&pose);
        let mut j = [0.0f32; 45];
        let mut uv = [0.0f32; 30];
        for (i, q) in mirrored.iter().enumerate() {
            for c in 0..3 {
                j[3 * i + c] = q[c] as f32;
            }
            let p = self
                .camera
                .project(*q)
                .map_err(|e| format!("mirrored joint {i}: {e}"))?;
            uv[2 * i] = p.x as f32;
            uv[2 * i + 1] = p.y as f32;
        }
        Ok((j, uv))
    }
}

/// Whether item `i` of a batch whose augmentation is seeded with `(seed, first stream)` is
/// mirrored: a fair coin from a generator of its own, so that turning mirroring on leaves the
/// photometric draws as they were.
pub fn mirror_coin((seed, pos): (u64, u64), i: usize) -> bool {
    let mut r = ChaCha8Rng::seed_from_u64(seed ^ 0x0031_7707);
    r.set_stream(pos + i as u64);
    r.gen_bool(0.5)
}

/// Loads the given frames into a batch (in parallel); `augment_seed` seeds each frame's
/// photometric augmentation from (seed, position in the stream) when training; with `mirror`
/// (and its seed, the same pair) about half the frames are their mirror image
/// ([`MirrorAugment`], [`mirror_coin`]).
pub fn load_batch(
    ds: &dyn TrainingSource,
    tok: &Tokeniser,
    frames: &[usize],
    augment_seed: Option<(u64, u64)>,
    mirror: Option<(&MirrorAugment, (u64, u64))>,
) -> Result<Batch, DataError> {
    let items: Vec<(Vec<f32>, [f32; 45], [f32; 30])> = frames
        .par_iter()
        .enumerate()
        .map(|(i, &g)| {
            let (path, joints) = ds.sample(g)?;
            let rgb = read_network_input(&path)?;
            let mut rng = augment_stream(augment_seed, i);
            let planar = tok.normalise(&rgb, rng.as_mut());
            match mirror.filter(|&(_, seed)| mirror_coin(seed, i)) {
                Some((m, _)) => {
                    let (j, uv) = m.labels(&joints).map_err(|e| {
                        DataError::Dataset(format!("frame {g} ({}): {e}", path.display()))
                    })?;
                    Ok((m.tok.tokens(&planar), j, uv))
                }
                None => Ok((tok.tokens(&planar), joints, ds.uv(g)?)),
            }
        })
        .collect::<Result<_, DataError>>()?;
    let mut batch = Batch {
        size: frames.len(),
        tokens: Vec::new(),
        joints: Vec::new(),
        uv: Vec::new(),
        frames: frames.to_vec(),
    };
    for (t, j, uv) in items {
        batch.tokens.extend_from_slice(&t);
        batch.joints.extend_from_slice(&j);
        batch.uv.extend_from_slice(&uv);
    }
    Ok(batch)
}

/// The frames of training step `step`: position k = step·B + i of an endless stream that walks
/// a fresh seeded permutation of all frames per epoch. Depends only on (seed, step), so a resumed
/// run sees exactly the batches an uninterrupted one would.
pub fn step_frames(seed: u64, frames: usize, batch: usize, step: u64) -> Vec<usize> {
    let mut cache: Option<(u64, Vec<usize>)> = None;
    (0..batch as u64)
        .map(|i| {
            let k = step * batch as u64 + i;
            let epoch = k / frames as u64;
            if cache.as_ref().is_none_or(|(e, _)| *e != epoch) {
                let mut perm: Vec<usize> = (0..frames).collect();
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(epoch + 1);
                for a in (1..perm.len()).rev() {
                    perm.swap(a, rng.gen_range(0..=a));
                }
                cache = Some((epoch, perm));
            }
            cache.as_ref().expect("filled above").1[(k % frames as u64) as usize]
        })
        .collect()
}

/// Batches of steps `first..last` loaded on a background thread, a few ahead.
pub fn prefetch(
    ds: std::sync::Arc<dyn TrainingSource>,
    tok: Tokeniser,
    seed: u64,
    batch: usize,
    steps: std::ops::Range<u64>,
    augment: bool,
    mirror: Option<MirrorAugment>,
) -> Receiver<Result<Batch, DataError>> {
    prefetch_steps(steps, move |step| {
        let frames = step_frames(seed, ds.len(), batch, step);
        let stream = (seed ^ 0x5eed, step * batch as u64);
        let photometric = augment.then_some(stream);
        load_batch(
            ds.as_ref(),
            &tok,
            &frames,
            photometric,
            mirror.as_ref().map(|m| (m, stream)),
        )
    })
}

/// `load(step)` for each of `steps` in order on a background thread, up to three ahead of the
/// consumer; stops after the first error (which it passes on) or when the receiver is dropped.
pub fn prefetch_steps<T: Send + 'static>(
    steps: std::ops::Range<u64>,
    load: impl Fn(u64) -> Result<T, DataError> + Send + 'static,
) -> Receiver<Result<T, DataError>> {
    let (tx, rx) = sync_channel(3);
    std::thread::spawn(move || {
        for step in steps {
            let b = load(step);
            let failed = b.is_err();
            if tx.send(b).is_err() || failed {
                return;
            }
        }
    });
    rx
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's input: 16×16 tangent patches of 16×16 samples, l = 0.2.
    fn paper_input() -> InputConfig {
        InputConfig::Fisheye {
            patches: 16,
            patch_size: 16,
            half_extent: 0.2,
        }
    }

    #[test]
    fn plain_tokens_are_the_image_cut_in_squares() {
        let tok = Tokeniser::new(
            &InputConfig::Plain { patches: 16 },
            &OcamCalib::builtin_01_12(),
        )
        .unwrap();
        let plane = INPUT_SIDE * INPUT_SIDE;
        let planar: Vec<f32> = (0..3 * plane).map(|i| i as f32).collect();
        let t = tok.tokens(&planar);
        assert_eq!(t.len(), 3 * plane);
        // Token 17 = patch row 1, column 1; its channel 2, row 3, column 4 is pixel (20, 19).
        let k = 17 * 768 + 2 * 256 + 3 * 16 + 4;
        assert_eq!(t[k], (2 * plane + 19 * 256 + 20) as f32);
    }

    #[test]
    fn fisheye_tokens_sample_the_tangent_patches() {
        let spec = paper_input();
        let cam = OcamCalib::builtin_01_12();
        let tok = Tokeniser::new(&spec, &cam).unwrap();
        // A linear ramp in x samples to the grid's own x positions (bilinear is exact on it).
        let plane = INPUT_SIDE * INPUT_SIDE;
        let planar: Vec<f32> = (0..3 * plane).map(|i| (i % INPUT_SIDE) as f32).collect();
        let t = tok.tokens(&planar);
        let grid = PatchGridSpec::default().build(&cam).unwrap();
        let idx = grid.input_indices(256);
        // Patch 136, sample (row 0, column 0), channel 0.
        let p = idx[136 * 256];
        assert!(
            (f64::from(t[136 * 768]) - p.x).abs() < 1e-3,
            "{} vs {}",
            t[136 * 768],
            p.x
        );
    }

    #[test]
    fn mirrored_tokens_of_a_symmetric_camera_are_the_tokens_of_the_flipped_input() {
        use egomocap_geometry::Pixel;
        // The 01_12 lens with its principal point on the line u = 640 that the patch centres
        // and the input crop are symmetric about: there the mirror image of the world is the
        // input flipped left–right, which the plain tokeniser then reads.
        let c = OcamCalib::builtin_01_12();
        let cam = c
            .with_principal_point(Pixel::new(640.0, c.principal_point().y))
            .unwrap();
        let spec = paper_input();
        let plain = Tokeniser::new(&spec, &cam).unwrap();
        let mirrored = Tokeniser::mirrored(&spec, &cam).unwrap().unwrap();
        let plane = INPUT_SIDE * INPUT_SIDE;
        let mut state = 12345u64;
        let planar: Vec<f32> = (0..3 * plane)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 40) as f32 / (1u64 << 24) as f32
            })
            .collect();
        let flipped: Vec<f32> = (0..3 * plane)
            .map(|i| {
                let (c, y, x) = (i / plane, (i % plane) / INPUT_SIDE, i % INPUT_SIDE);
                planar[c * plane + y * INPUT_SIDE + (INPUT_SIDE - 1 - x)]
            })
            .collect();
        let (a, b) = (mirrored.tokens(&planar), plain.tokens(&flipped));
        let worst = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f32::max);
        assert!(worst < 1e-4, "worst {worst}");
        // And the mirror is not the identity.
        let same = plain.tokens(&planar);
        assert!(a.iter().zip(&same).any(|(p, q)| (p - q).abs() > 0.1));
        assert!(
            Tokeniser::mirrored(&InputConfig::Plain { patches: 16 }, &cam)
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn dataset_frames_of_either_render_size_read_as_the_network_input() {
        let dir = tempfile::tempdir().unwrap();
        let full = image::RgbImage::from_fn(1280, 1024, |x, y| {
            image::Rgb([(x % 251) as u8, (y % 241) as u8, ((x + y) % 199) as u8])
        });
        let full_path = dir.path().join("full.png");
        full.save(&full_path).unwrap();
        let input = read_network_input(&full_path).unwrap();
        let expected = egomocap_geometry::preprocess::Preprocess::default()
            .run(&full)
            .unwrap()
            .input_rgb;
        assert_eq!(input.dimensions(), (256, 256));
        assert!(input == expected, "not the reference preprocessing's input");
        let small_path = dir.path().join("small.png");
        expected.save(&small_path).unwrap();
        assert!(read_network_input(&small_path).unwrap() == expected);
        let odd_path = dir.path().join("odd.png");
        image::RgbImage::new(640, 480).save(&odd_path).unwrap();
        let e = read_network_input(&odd_path).unwrap_err().to_string();
        assert!(e.contains("odd.png") && e.contains("640×480"), "{e}");
    }

    #[test]
    fn step_batches_cover_each_epoch_once_and_depend_on_the_step_only() {
        let (n, b) = (10, 4);
        let all: Vec<usize> = (0..5).flat_map(|s| step_frames(7, n, b, s)).collect();
        let mut first: Vec<usize> = all[..10].to_vec();
        first.sort();
        assert_eq!(first, (0..10).collect::<Vec<_>>());
        assert_eq!(step_frames(7, n, b, 3), all[12..16]);
        assert_ne!(step_frames(8, n, b, 0), step_frames(7, n, b, 0));
    }

    #[test]
    fn augmentation_changes_colours_inside_the_disc_only_and_repeats_per_seed() {
        let tok = Tokeniser::new(
            &InputConfig::Plain { patches: 16 },
            &OcamCalib::builtin_01_12(),
        )
        .unwrap();
        let img = image::RgbImage::from_pixel(256, 256, image::Rgb([120, 90, 60]));
        let plain = tok.normalise(&img, None);
        let mut r1 = ChaCha8Rng::seed_from_u64(3);
        let mut r2 = ChaCha8Rng::seed_from_u64(3);
        let a = tok.normalise(&img, Some(&mut r1));
        assert_eq!(a, tok.normalise(&img, Some(&mut r2)));
        let centre = 128 * 256 + 128;
        assert_ne!(a[centre], plain[centre]);
        // The corner is outside the disc: black, i.e. −mean/std.
        assert!((a[0] + IMAGENET_MEAN[0] / IMAGENET_STD[0]).abs() < 1e-6);
    }

    #[test]
    fn mirrored_labels_are_the_mirror_body_with_sides_swapped_and_pixels_reflected() {
        use egomocap_geometry::FisheyeCamera;
        use egomocap_skeleton::joints::BODY_MIRROR;
        let cam = OcamCalib::builtin_01_12();
        let spec = paper_input();
        let m = MirrorAugment::new(&spec, &cam).unwrap().unwrap();
        // A body below and in front of the camera, each joint somewhere else.
        let joints: [f32; 45] = std::array::from_fn(|q| {
            let k = (q / 3) as f32;
            match q % 3 {
                0 => 0.05 * k - 0.3,
                1 => 0.2 + 0.07 * k,
                _ => 0.3 + 0.02 * k,
            }
        });
        let (j, uv) = m.labels(&joints).unwrap();
        let cx = cam.principal_point().x;
        for i in 0..JOINTS {
            let from = BODY_MIRROR[i];
            assert_eq!(j[3 * i], -joints[3 * from]);
            assert_eq!(j[3 * i + 1], joints[3 * from + 1]);
            assert_eq!(j[3 * i + 2], joints[3 * from + 2]);
            // The lens is radially symmetric about its centre, so the mirror world's pixel is
            // the original's reflected about the vertical line through the centre.
            let p = cam
                .project(Joint::new(
                    joints[3 * from].into(),
                    joints[3 * from + 1].into(),
                    joints[3 * from + 2].into(),
                ))
                .unwrap();
            assert!(
                (f64::from(uv[2 * i]) - (2.0 * cx - p.x)).abs() < 1e-3,
                "joint {i}"
            );
            assert!((f64::from(uv[2 * i + 1]) - p.y).abs() < 1e-3, "joint {i}");
        }
        // Mirroring twice gives the body back.
        assert_eq!(m.labels(&j).unwrap().0, joints);
        // The plain-ViT input has no exact mirror.
        assert!(
            MirrorAugment::new(&InputConfig::Plain { patches: 16 }, &cam)
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn about_half_the_frames_are_mirrored_the_same_way_every_time() {
        let n = (0..2000).filter(|&i| mirror_coin((7, 40), i)).count();
        assert!((900..1100).contains(&n), "{n} of 2000");
        let a: Vec<bool> = (0..64).map(|i| mirror_coin((7, 40), i)).collect();
        let b: Vec<bool> = (0..64).map(|i| mirror_coin((7, 40), i)).collect();
        assert_eq!(a, b);
        // Another seed, other coins.
        let c: Vec<bool> = (0..64).map(|i| mirror_coin((8, 40), i)).collect();
        assert_ne!(a, c);
    }
}
