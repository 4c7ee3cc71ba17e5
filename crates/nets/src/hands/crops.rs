//! Hand crops as network samples: read from a synthetic dataset made with `--hand-crops`,
//! left hands mirrored to right ones, normalised like the body network's input.

use egomocap_geometry::preprocess::{Preprocess, IMAGENET_MEAN, IMAGENET_STD};
use egomocap_geometry::{HandBox, HandCrop, Pixel};
use egomocap_skeleton::Joint;
use egomocap_synth::hand_crops::{joints_in_crop, BoxJitter, MIN_VISIBLE_JOINTS};
use egomocap_synth::reader::{Dataset, FrameRef};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::pose_net::HAND_JOINTS;
use crate::data::{read_rgb, DataError};

/// Left (0) or right (1), the order of the dataset's crop arrays.
pub const LEFT: usize = 0;
/// See [`LEFT`].
pub const RIGHT: usize = 1;

/// One hand crop, as the right-hand network sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct HandSample {
    /// RGB8, row-major, `crop² · 3`; a left hand's columns are reversed.
    pub pixels: Vec<u8>,
    /// Joints relative to the wrist in the crop frame, metres, `21 × 3`; a left hand's x is
    /// negated (the mirror of its columns).
    pub joints: [f32; HAND_JOINTS * 3],
    /// The wrist in the crop frame (x right, y down, z along the crop's central ray; from the
    /// camera's optical centre), metres; a left hand's x is negated. The crop shows the
    /// tangent plane at unit distance, so a point q of the crop frame appears at crop
    /// coordinates `(q_x, q_y) / (q_z · half_extent)` ∈ [−1, 1] from edge pixel to edge pixel.
    pub wrist: [f32; 3],
    /// The crop's half-extent h on the tangent plane at unit distance (`HandCrop::half_extent`).
    pub half_extent: f32,
    /// [`LEFT`] or [`RIGHT`].
    pub side: usize,
    /// Each joint visible: inside the image circle and not hidden by the body (the
    /// generator's per-joint visibility).
    pub visible: [bool; HAND_JOINTS],
    /// The frame the crop belongs to.
    pub frame: FrameRef,
}

impl HandSample {
    /// At least [`MIN_VISIBLE_JOINTS`] of the 21 joints visible: the label of a hand in view
    /// (`egomocap_synth::hand_crops::in_view`).
    pub fn in_view(&self) -> bool {
        in_view_joints(&self.visible)
    }

    /// Joint `j` in the crop frame (from the optical centre, see [`HandSample::wrist`]), metres.
    pub fn crop_point(&self, j: usize) -> [f64; 3] {
        std::array::from_fn(|k| f64::from(self.joints[j * 3 + k] + self.wrist[k]))
    }

    /// Where joint `j` appears in the crop, crop coordinates (edge pixels at ±1). A joint
    /// behind the camera's plane (depth under 1 mm) is divided by 1 mm instead.
    pub fn crop_coordinates(&self, j: usize) -> [f64; 2] {
        let (q, h) = (self.crop_point(j), f64::from(self.half_extent));
        let z = q[2].max(1e-3);
        [q[0] / z / h, q[1] / z / h]
    }

    /// Visible joints that the crop shows: in front of the camera, their crop coordinates
    /// inside [−1, 1]². A crop cut where a detector misplaced the box can miss a hand in view.
    pub fn visible_joints_in_crop(&self) -> usize {
        (0..HAND_JOINTS)
            .filter(|&j| self.visible[j] && self.crop_point(j)[2] > 1e-3)
            .filter(|&j| self.crop_coordinates(j).iter().all(|c| c.abs() <= 1.0))
            .count()
    }

    /// In view ([`HandSample::in_view`]) and at least [`MIN_VISIBLE_JOINTS`] of its visible
    /// joints inside the crop: what the crop itself can show (`train hand-pose
    /// --presence-in-crop`).
    pub fn shown_in_crop(&self) -> bool {
        self.in_view() && self.visible_joints_in_crop() >= MIN_VISIBLE_JOINTS
    }
}

/// Which crops to keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    /// Hands in view (the pose network's training and evaluation set, as the bar).
    InView,
    /// Every hand that has a crop.
    All,
}

/// The crop side of a dataset, or an error saying how to make crops.
pub fn crop_side(ds: &Dataset) -> Result<usize, DataError> {
    ds.meta.settings.hand_crops.map(|c| c.size).ok_or_else(|| {
        DataError::Dataset(format!(
            "{}: no hand crops; make the dataset with `egomocap synth --hand-crops 64 ...`",
            ds.root.display()
        ))
    })
}

/// Reverses the columns of a `side × side` RGB8 image.
pub fn mirror_columns(pixels: &[u8], side: usize) -> Vec<u8> {
    let mut out = vec![0u8; pixels.len()];
    for r in 0..side {
        for c in 0..side {
            let (src, dst) = ((r * side + c) * 3, (r * side + side - 1 - c) * 3);
            out[dst..dst + 3].copy_from_slice(&pixels[src..src + 3]);
        }
    }
    out
}

/// The global indices of every `every`-th frame of `ds` (0, every, 2·every, …): the frames the
/// loaders below choose, in their order.
pub fn chosen_frames(ds: &Dataset, every: usize) -> Vec<usize> {
    (0..ds.len()).step_by(every.max(1)).collect()
}

/// Loads every `every`-th frame's crops (both hands) that `keep` accepts, in parallel.
/// Errors name the unreadable file.
pub fn load_samples(ds: &Dataset, keep: Keep, every: usize) -> Result<Vec<HandSample>, DataError> {
    let side = crop_side(ds)?;
    // (frame, side, visible joints) of every crop to read.
    let jobs: Vec<(FrameRef, usize, [bool; HAND_JOINTS])> = chosen_frames(ds, every)
        .into_iter()
        .filter_map(|g| ds.frame(g))
        .flat_map(|f| [(f, LEFT), (f, RIGHT)])
        .filter_map(|(f, s)| {
            let labels = ds.labels(f.sequence);
            let has_box = labels
                .crops
                .as_ref()
                .is_some_and(|c| c.half_extent[[f.frame, s]] > 0.0);
            let vis = if s == LEFT {
                &labels.left_hand_visible
            } else {
                &labels.right_hand_visible
            };
            let visible = visible_joints(&vis.row(f.frame).to_vec());
            (has_box && (keep == Keep::All || in_view_joints(&visible))).then_some((f, s, visible))
        })
        .collect();
    jobs.par_iter()
        .map(|&(f, s, visible)| {
            let path = ds.hand_crop_path(f, s);
            let img = read_rgb(&path)?;
            if img.width() as usize != side || img.height() as usize != side {
                return Err(DataError::Image {
                    path,
                    message: format!(
                        "{}×{} pixels, the dataset's crops are {side}²",
                        img.width(),
                        img.height()
                    ),
                });
            }
            let labels = ds.labels(f.sequence);
            let c = labels.crops.as_ref().expect("filtered on crops");
            let mut joints = [0f32; HAND_JOINTS * 3];
            for j in 0..HAND_JOINTS {
                for k in 0..3 {
                    joints[j * 3 + k] = c.joints[[f.frame, s, j, k]];
                }
            }
            let hand = if s == LEFT {
                &labels.left_hand
            } else {
                &labels.right_hand
            };
            // Rᵀ p₀: R's columns are the crop axes in the camera frame.
            let mut wrist = [0f32; 3];
            for (k, w) in wrist.iter_mut().enumerate() {
                *w = (0..3)
                    .map(|i| c.rotation[[f.frame, s, i, k]] * hand[[f.frame, 0, i]])
                    .sum();
            }
            let mut pixels = img.into_raw();
            if s == LEFT {
                pixels = mirror_columns(&pixels, side);
                for j in 0..HAND_JOINTS {
                    joints[j * 3] = -joints[j * 3];
                }
                wrist[0] = -wrist[0];
            }
            Ok(HandSample {
                pixels,
                joints,
                wrist,
                half_extent: c.half_extent[[f.frame, s]],
                side: s,
                visible,
                frame: f,
            })
        })
        .collect()
}

/// The generator's per-joint visibility row as flags.
fn visible_joints(row: &[f32]) -> [bool; HAND_JOINTS] {
    std::array::from_fn(|j| row.get(j).is_some_and(|v| *v > 0.5))
}

/// [`HandSample::in_view`] of flags.
fn in_view_joints(visible: &[bool; HAND_JOINTS]) -> bool {
    visible.iter().filter(|v| **v).count() >= MIN_VISIBLE_JOINTS
}

/// Where [`load_input_crops`] places each hand's box.
#[derive(Debug, Clone, Copy)]
pub enum CropBoxes<'a> {
    /// The bounding square of the true 2D keypoints × 1.3, jittered like a detector's box
    /// (seeded per frame and hand). A hidden hand is cut where its true keypoints project.
    Jittered(BoxJitter),
    /// The bounding square of given keypoints × `enlarge` — a detector's, as the whole-body
    /// pipeline's first pass cuts its crops. `keypoints[i]` (`[left, right]`, calibrated
    /// pixels) belongs to the i-th of [`chosen_frames`].
    Detected {
        keypoints: &'a [[[Pixel; HAND_JOINTS]; 2]],
        enlarge: f64,
    },
}

/// Crops cut from every `every`-th frame's 256² render the way the whole-body pipeline cuts
/// them — the tangent-plane crop of the hand's box, sampled bilinearly from the network input
/// (`HandCrop::sample`) — for the hands `keep` accepts, the boxes placed by `boxes`; labels
/// are the true joints in the crop frame. Left hands mirrored, as [`load_samples`]. This is the
/// data of the pipeline, where the rendered crops of [`load_samples`] are sharper than a crop
/// resampled from a 256² image. An error when `boxes` gives another number of frames than
/// `every` chooses.
pub fn load_input_crops(
    ds: &Dataset,
    keep: Keep,
    every: usize,
    side: usize,
    boxes: CropBoxes,
    seed: u64,
) -> Result<Vec<HandSample>, DataError> {
    let camera = ds.camera();
    let to_input = Preprocess::default().input_transform();
    let chosen = chosen_frames(ds, every);
    if let CropBoxes::Detected { keypoints, .. } = boxes {
        if keypoints.len() != chosen.len() {
            return Err(DataError::Dataset(format!(
                "{}: {} frames of detected keypoints for the {} frames chosen (every {every})",
                ds.root.display(),
                keypoints.len(),
                chosen.len()
            )));
        }
    }
    // (position among the chosen frames, global index, frame).
    let frames: Vec<(usize, usize, FrameRef)> = chosen
        .iter()
        .enumerate()
        .filter_map(|(i, &g)| ds.frame(g).map(|f| (i, g, f)))
        .collect();
    let per_frame: Vec<Vec<HandSample>> = frames
        .par_iter()
        .map(|&(i, g, f)| {
            let labels = ds.labels(f.sequence);
            let hands = [
                (
                    &labels.left_hand,
                    &labels.left_hand_uv,
                    &labels.left_hand_visible,
                ),
                (
                    &labels.right_hand,
                    &labels.right_hand_uv,
                    &labels.right_hand_visible,
                ),
            ];
            let chosen: Vec<(usize, [bool; HAND_JOINTS])> = (0..2)
                .map(|s| (s, visible_joints(&hands[s].2.row(f.frame).to_vec())))
                .filter(|(_, v)| keep == Keep::All || in_view_joints(v))
                .collect();
            if chosen.is_empty() {
                return Ok(Vec::new());
            }
            let img = crate::data::read_network_input(&ds.image_path(f))?;
            let mut out = Vec::new();
            for (s, visible) in chosen {
                let (xyz, uv, _) = hands[s];
                let hand_box = match boxes {
                    CropBoxes::Jittered(jitter) => {
                        let keypoints: Vec<Pixel> = (0..HAND_JOINTS)
                            .map(|j| {
                                Pixel::new(
                                    f64::from(uv[[f.frame, j, 0]]),
                                    f64::from(uv[[f.frame, j, 1]]),
                                )
                            })
                            .collect();
                        if keypoints
                            .iter()
                            .any(|k| !(k.x.is_finite() && k.y.is_finite()))
                        {
                            continue;
                        }
                        let mut rng = ChaCha8Rng::seed_from_u64(seed);
                        rng.set_stream(2 * g as u64 + s as u64);
                        jitter.apply(&keypoints, &mut rng)
                    }
                    CropBoxes::Detected { keypoints, enlarge } => {
                        HandBox::from_keypoints(&keypoints[i][s], enlarge)
                    }
                };
                let Some(hand_box) = hand_box else {
                    continue;
                };
                let Ok(crop) = HandCrop::new(&camera, &hand_box, side) else {
                    continue;
                };
                let hand: [Joint; HAND_JOINTS] = std::array::from_fn(|j| {
                    Joint::new(
                        f64::from(xyz[[f.frame, j, 0]]),
                        f64::from(xyz[[f.frame, j, 1]]),
                        f64::from(xyz[[f.frame, j, 2]]),
                    )
                });
                let rotation = crop.frame.rotation();
                let local = joints_in_crop(&rotation, &hand);
                let w = rotation.transpose() * hand[0];
                let mirror = if s == LEFT { -1.0 } else { 1.0 };
                let mut joints = [0f32; HAND_JOINTS * 3];
                for (j, p) in local.iter().enumerate() {
                    joints[3 * j] = (mirror * p.x) as f32;
                    joints[3 * j + 1] = p.y as f32;
                    joints[3 * j + 2] = p.z as f32;
                }
                let mut pixels = crop.sample(&img, Some(&to_input));
                if s == LEFT {
                    pixels = mirror_columns(&pixels, side);
                }
                out.push(HandSample {
                    pixels,
                    joints,
                    wrist: [(mirror * w.x) as f32, w.y as f32, w.z as f32],
                    half_extent: crop.half_extent as f32,
                    side: s,
                    visible,
                    frame: f,
                });
            }
            Ok(out)
        })
        .collect::<Result<_, DataError>>()?;
    Ok(per_frame.into_iter().flatten().collect())
}

/// An exact geometric augmentation of a crop (`side²` RGB8): the tangent plane turned by
/// `angle` radians about the crop's central ray and zoomed by `zoom` (> 1 shows less of it).
/// Turning the tangent plane about its axis *is* a 3D rotation about the ray, so the joints turn
/// with it, `R_z(angle)`, and zooming only changes the half-extent h, so the metric joints stay.
/// Output pixel offset o (from the centre) samples the input at `R(−angle) o / zoom`
/// (bilinear, black outside).
pub fn turn_and_zoom(sample: &HandSample, side: usize, angle: f64, zoom: f64) -> HandSample {
    let (sin, cos) = angle.sin_cos();
    let c = (side as f64 - 1.0) / 2.0;
    let px = &sample.pixels;
    let at = |x: i64, y: i64, k: usize| -> f64 {
        if x < 0 || y < 0 || x >= side as i64 || y >= side as i64 {
            0.0
        } else {
            f64::from(px[(y as usize * side + x as usize) * 3 + k])
        }
    };
    let mut pixels = vec![0u8; px.len()];
    for y in 0..side {
        for x in 0..side {
            let (ox, oy) = ((x as f64 - c) / zoom, (y as f64 - c) / zoom);
            let (sx, sy) = (cos * ox + sin * oy + c, -sin * ox + cos * oy + c);
            let (x0, y0) = (sx.floor(), sy.floor());
            let (fx, fy) = (sx - x0, sy - y0);
            let (x0, y0) = (x0 as i64, y0 as i64);
            for k in 0..3 {
                let v = (1.0 - fy) * ((1.0 - fx) * at(x0, y0, k) + fx * at(x0 + 1, y0, k))
                    + fy * ((1.0 - fx) * at(x0, y0 + 1, k) + fx * at(x0 + 1, y0 + 1, k));
                pixels[(y * side + x) * 3 + k] = v.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    let mut joints = sample.joints;
    let mut wrist = sample.wrist;
    for j in joints
        .chunks_exact_mut(3)
        .chain(std::iter::once(&mut wrist[..]))
    {
        let (a, b) = (f64::from(j[0]), f64::from(j[1]));
        j[0] = (cos * a - sin * b) as f32;
        j[1] = (sin * a + cos * b) as f32;
    }
    HandSample {
        pixels,
        joints,
        wrist,
        half_extent: (f64::from(sample.half_extent) / zoom) as f32,
        ..sample.clone()
    }
}

/// RGB8 crop → planar `3 × side²` ImageNet-normalised input, optionally with the body
/// network's photometric augmentation.
pub fn normalise(pixels: &[u8], augment: Option<&mut ChaCha8Rng>) -> Vec<f32> {
    let n = pixels.len() / 3;
    let mut lin: Vec<[f32; 3]> = pixels
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]].map(|v| f32::from(v) / 255.0))
        .collect();
    if let Some(rng) = augment {
        crate::data::photometric(&mut lin, rng);
    }
    let mut out = vec![0f32; 3 * n];
    for (i, px) in lin.iter().enumerate() {
        for c in 0..3 {
            out[c * n + i] = (px[c] - IMAGENET_MEAN[c]) / IMAGENET_STD[c];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand of 21 visible joints, wrist 0.5 m down the crop's central ray, half-extent 0.2:
    /// a joint at wrist-relative x appears at crop x = x / 0.5 / 0.2 = 10·x.
    fn hand_with_joints_at(xs: &[f32]) -> HandSample {
        HandSample {
            pixels: vec![0; 3],
            joints: std::array::from_fn(|k| if k % 3 == 0 { xs[k / 3] } else { 0.0 }),
            wrist: [0.0, 0.0, 0.5],
            half_extent: 0.2,
            side: RIGHT,
            visible: [true; HAND_JOINTS],
            frame: FrameRef {
                sequence: 0,
                frame: 0,
            },
        }
    }

    #[test]
    fn a_crop_shows_the_visible_joints_inside_its_square() {
        // Seven joints at crop x = 0 or 0.95 (inside), fourteen at 1.05 or −1.5 (outside).
        let mut xs = [0.105f32; HAND_JOINTS];
        xs[..6].fill(0.0);
        xs[6] = 0.095;
        xs[7..12].fill(-0.15);
        let mut hand = hand_with_joints_at(&xs);
        assert_eq!(hand.visible_joints_in_crop(), 7);
        assert!(hand.in_view() && hand.shown_in_crop());
        // A hidden joint inside does not count, and six shown are too few.
        hand.visible[6] = false;
        assert_eq!(hand.visible_joints_in_crop(), 6);
        assert!(hand.in_view() && !hand.shown_in_crop());
        // The crop's rows count as its columns: the same hand moved down by 1.05 crop heights.
        let mut low = hand_with_joints_at(&[0.0; HAND_JOINTS]);
        low.wrist[1] = 0.105;
        assert_eq!(low.visible_joints_in_crop(), 0);
        // A hand with too few visible joints is not shown, wherever they are.
        let mut hidden = hand_with_joints_at(&[0.0; HAND_JOINTS]);
        hidden.visible = std::array::from_fn(|j| j < MIN_VISIBLE_JOINTS - 1);
        assert_eq!(hidden.visible_joints_in_crop(), MIN_VISIBLE_JOINTS - 1);
        assert!(!hidden.shown_in_crop());
    }

    /// One procedural sequence of `frames` frames in `dir`, its rendered crops 32² cut on the
    /// exact keypoint boxes (no jitter).
    fn procedural_dataset(dir: &std::path::Path, frames: usize) -> Dataset {
        use egomocap_synth::dataset::*;
        let mut settings = SynthSettings::procedural_only(1, frames, 11, 1, false);
        settings.hand_crops = Some(egomocap_synth::hand_crops::HandCropSettings {
            size: 32,
            jitter: 0.0,
        });
        write_or_check_meta(dir, &settings).unwrap();
        let rays = ray_table(&settings).unwrap();
        let (imgs, labels, info) = generate_sequence(&settings, &[], &[], &rays, 0);
        write_sequence(dir, 0, &imgs, &labels, &info).unwrap();
        Dataset::open(dir).unwrap()
    }

    #[test]
    fn crops_cut_from_the_input_match_the_rendered_ones() {
        // A dataset whose rendered crops use the exact keypoint box (no jitter): cutting the
        // same box from the 256² render must give the generator's labels and nearly its pixels.
        let dir = tempfile::tempdir().unwrap();
        let ds = procedural_dataset(dir.path(), 8);
        let rendered = load_samples(&ds, Keep::InView, 1).unwrap();
        let cut = load_input_crops(
            &ds,
            Keep::InView,
            1,
            32,
            CropBoxes::Jittered(BoxJitter::Uniform { share: 0.0 }),
            0,
        )
        .unwrap();
        assert!(!cut.is_empty(), "the procedural clip shows hands");
        assert_eq!(rendered.len(), cut.len());
        let mut diff = 0f64;
        for (r, c) in rendered.iter().zip(&cut) {
            assert_eq!((r.frame, r.side), (c.frame, c.side));
            for (a, b) in r.joints.iter().zip(&c.joints) {
                assert!((a - b).abs() < 1e-5, "{a} vs {b}");
            }
            diff += r
                .pixels
                .iter()
                .zip(&c.pixels)
                .map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs())
                .sum::<f64>()
                / r.pixels.len() as f64;
        }
        // JPEG, anti-aliasing and the 256² input's resolution differ; a misplaced or unmirrored
        // crop would differ by far more.
        let mean = diff / cut.len() as f64;
        assert!(mean < 8.0, "mean difference {mean} levels");
    }

    #[test]
    fn detected_keypoints_place_the_box_the_pipeline_cuts() {
        // Given the true keypoints as "detections" with the reference's 1.3, the crops must be
        // those of the unjittered true box; given keypoints shifted right by a quarter of the
        // box, each crop's wrist label must move left in the crop frame (its x shrinks).
        let dir = tempfile::tempdir().unwrap();
        let ds = procedural_dataset(dir.path(), 6);
        let every = 2;
        let truth: Vec<[[Pixel; HAND_JOINTS]; 2]> = (0..ds.len())
            .step_by(every)
            .map(|g| {
                let f = ds.frame(g).unwrap();
                let l = ds.labels(f.sequence);
                std::array::from_fn(|h| {
                    let uv = if h == LEFT {
                        &l.left_hand_uv
                    } else {
                        &l.right_hand_uv
                    };
                    std::array::from_fn(|j| {
                        Pixel::new(
                            f64::from(uv[[f.frame, j, 0]]),
                            f64::from(uv[[f.frame, j, 1]]),
                        )
                    })
                })
            })
            .collect();
        let jittered = load_input_crops(
            &ds,
            Keep::InView,
            every,
            32,
            CropBoxes::Jittered(BoxJitter::Uniform { share: 0.0 }),
            7,
        )
        .unwrap();
        let detected = |keypoints: &[[[Pixel; HAND_JOINTS]; 2]]| {
            load_input_crops(
                &ds,
                Keep::InView,
                every,
                32,
                CropBoxes::Detected {
                    keypoints,
                    enlarge: egomocap_geometry::HAND_BOX_ENLARGE,
                },
                7,
            )
            .unwrap()
        };
        let same = detected(&truth);
        assert!(!same.is_empty(), "the procedural clip shows hands");
        assert_eq!(same, jittered);
        let shifted: Vec<[[Pixel; HAND_JOINTS]; 2]> = truth
            .iter()
            .map(|k| k.map(|hand| hand.map(|p| p + Pixel::new(12.0, 0.0))))
            .collect();
        let moved = detected(&shifted);
        assert_eq!(moved.len(), same.len());
        for (a, b) in same.iter().zip(&moved) {
            // The crop frame turns with the box, so compare the wrist's direction: x / z.
            let (xa, xb) = (a.wrist[0] / a.wrist[2], b.wrist[0] / b.wrist[2]);
            let towards = if a.side == LEFT { 1.0 } else { -1.0 }; // left crops are mirrored
            assert!(
                towards * (xb - xa) > 0.0,
                "{:?} side {}: wrist x/z {xa} -> {xb}",
                a.frame,
                a.side
            );
        }
        let e = load_input_crops(
            &ds,
            Keep::InView,
            every,
            32,
            CropBoxes::Detected {
                keypoints: &truth[1..],
                enlarge: 1.3,
            },
            7,
        )
        .expect_err("a count mismatch is refused");
        assert!(
            e.to_string().contains("frames of detected keypoints"),
            "{e}"
        );
    }

    #[test]
    fn mirroring_reverses_columns_and_twice_is_identity() {
        let px: Vec<u8> = (0..2 * 2 * 3).map(|v| v as u8).collect();
        let m = mirror_columns(&px, 2);
        assert_eq!(m, vec![3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8]);
        assert_eq!(mirror_columns(&m, 2), px);
    }

    #[test]
    fn a_turned_crop_shows_each_joint_where_its_turned_label_projects() {
        // A crop whose only bright pixels are the projections of the joints (wrist at `w` in the
        // crop frame, half-extent h): after turn_and_zoom the bright pixels must sit at the
        // projections of R_z(angle)·p with half-extent h / zoom — the turned labels plus the
        // turned wrist, an independent pinhole projection.
        let side = 64;
        let h = 0.25;
        let w = [0.01f64, -0.02, 0.5];
        let rel: Vec<[f64; 3]> = vec![[0.0, 0.0, 0.0], [0.05, 0.03, 0.01], [-0.04, 0.06, -0.02]];
        let project = |p: [f64; 3], h: f64| {
            let s = (side - 1) as f64;
            (
                (p[0] / p[2] / h / 2.0 + 0.5) * s,
                (p[1] / p[2] / h / 2.0 + 0.5) * s,
            )
        };
        let mut pixels = vec![0u8; side * side * 3];
        let mut joints = [0f32; HAND_JOINTS * 3];
        for (j, r) in rel.iter().enumerate() {
            let (x, y) = project([w[0] + r[0], w[1] + r[1], w[2] + r[2]], h);
            let (x, y) = (x.round() as usize, y.round() as usize);
            for dy in 0..2 {
                for dx in 0..2 {
                    pixels[((y + dy) * side + x + dx) * 3] = 255;
                }
            }
            for k in 0..3 {
                joints[j * 3 + k] = r[k] as f32;
            }
        }
        let sample = HandSample {
            pixels,
            joints,
            wrist: w.map(|v| v as f32),
            half_extent: h as f32,
            side: RIGHT,
            visible: [true; HAND_JOINTS],
            frame: FrameRef {
                sequence: 0,
                frame: 0,
            },
        };
        let (angle, zoom) = (0.7f64, 1.15);
        let out = turn_and_zoom(&sample, side, angle, zoom);
        let turn = |p: [f64; 3]| {
            let (s, c) = angle.sin_cos();
            [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]]
        };
        let tw = turn(w);
        for (got, want) in out.wrist.iter().zip(tw) {
            assert!((f64::from(*got) - want).abs() < 1e-6, "the wrist turns too");
        }
        assert!((f64::from(out.half_extent) - h / zoom).abs() < 1e-7);
        for (j, r) in rel.iter().enumerate() {
            let tr: Vec<f64> = (0..3).map(|k| f64::from(out.joints[j * 3 + k])).collect();
            let want = turn(*r);
            for k in 0..3 {
                assert!(
                    (tr[k] - want[k]).abs() < 1e-6,
                    "joint {j}: label {tr:?} vs {want:?}"
                );
            }
            let (x, y) = project([tw[0] + tr[0], tw[1] + tr[1], tw[2] + tr[2]], h / zoom);
            // The turned 2×2 dot (its centre half a pixel right and down of the projection).
            let (cx, cy) = (x + 0.5, y + 0.5);
            let mut best = 0u8;
            for yy in (cy - 1.5).round() as i64..=(cy + 1.5).round() as i64 {
                for xx in (cx - 1.5).round() as i64..=(cx + 1.5).round() as i64 {
                    best = best.max(out.pixels[((yy as usize) * side + xx as usize) * 3]);
                }
            }
            assert!(
                best > 100,
                "joint {j}: no bright pixel near ({cx:.1}, {cy:.1})"
            );
        }
        // Nothing bright far from every joint.
        let bright = out.pixels.chunks(3).filter(|p| p[0] > 100).count();
        assert!(bright <= 3 * 9, "{bright} bright pixels");
        // No turn, no zoom: the same sample.
        assert_eq!(turn_and_zoom(&sample, side, 0.0, 1.0), sample);
    }

    #[test]
    fn normalised_planes_follow_imagenet_statistics() {
        let px = vec![255u8, 0, 128, 0, 255, 0];
        let x = normalise(&px, None);
        assert_eq!(x.len(), 6);
        assert!((x[0] - (1.0 - IMAGENET_MEAN[0]) / IMAGENET_STD[0]).abs() < 1e-6);
        assert!((x[1] + IMAGENET_MEAN[0] / IMAGENET_STD[0]).abs() < 1e-6);
        assert!((x[3] - (1.0 - IMAGENET_MEAN[1]) / IMAGENET_STD[1]).abs() < 1e-6);
    }
}
