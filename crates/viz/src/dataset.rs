//! Previews of a synthetic dataset (`egomocap synth preview`): random frames with their labels
//! drawn, and hand crops with their joints projected through the crops' own frames.

use std::path::{Path, PathBuf};

use egomocap_skeleton::joints::{BODY_CHAINS, HAND_CHAINS};
use egomocap_synth::dataset::{read_meta, RenderSize, SequenceLabels};
use image::{Rgb, RgbImage};
use rand::SeedableRng;

use crate::draw;
use crate::error::{bad_input, Result, VizError};

/// An image file as 8-bit RGB; the error names the file.
pub fn read_image(path: &Path) -> Result<RgbImage> {
    let img = image::ImageReader::open(path)
        .map_err(|e| bad_input!("reading image {path:?}: {e}"))?
        .with_guessed_format()
        .map_err(|e| bad_input!("reading image {path:?}: {e}"))?
        .decode()
        .map_err(|e| bad_input!("decoding image {path:?}: {e}"))?;
    Ok(img.to_rgb8())
}

fn sequences(dir: &Path) -> Result<Vec<PathBuf>> {
    egomocap_synth::dataset::finished_sequences(dir).map_err(|e| bad_input!("{e}"))
}

/// Bones between visible joints and a dot per joint: visible in `colour`, hidden grey.
fn draw_labels(
    img: &mut RgbImage,
    pts: &[egomocap_geometry::Pixel],
    seen: &[bool],
    chains: &[&[usize]],
    colour: Rgb<u8>,
    radius: i32,
) {
    for chain in chains {
        for w in chain.windows(2) {
            if seen[w[0]] && seen[w[1]] {
                draw::polyline(img, &[pts[w[0]], pts[w[1]]], colour);
            }
        }
    }
    for (p, &v) in pts.iter().zip(seen) {
        draw::dot(img, *p, radius, if v { colour } else { Rgb([90, 90, 90]) });
    }
}

/// Frames of each finished sequence: its `.jpg` images, counted without reading its labels.
fn sequence_lengths(seqs: &[PathBuf]) -> Result<Vec<usize>> {
    seqs.iter()
        .map(|s| {
            let images = s.join("images");
            let mut count = 0;
            let unreadable =
                |e: std::io::Error| VizError::Failed(format!("reading {images:?}: {e}"));
            for entry in std::fs::read_dir(&images).map_err(unreadable)? {
                let entry = entry.map_err(unreadable)?;
                // A render being written lies beside the frames under a temporary name.
                if entry.path().extension().is_some_and(|e| e == "jpg") {
                    count += 1;
                }
            }
            Ok(count)
        })
        .collect()
}

/// The labels of the sequences `picks` draw from, each read once.
fn picked_labels(
    seqs: &[PathBuf],
    picks: &[(usize, usize)],
) -> Result<std::collections::BTreeMap<usize, SequenceLabels>> {
    let mut labels = std::collections::BTreeMap::new();
    for &(s, f) in picks {
        if let std::collections::btree_map::Entry::Vacant(e) = labels.entry(s) {
            e.insert(
                SequenceLabels::read(&seqs[s].join("labels.npz")).map_err(|e| bad_input!("{e}"))?,
            );
        }
        if f >= labels[&s].frames() {
            return Err(bad_input!(
                "{:?}: frame {f} has an image but no labels (labels.npz holds {} frames)",
                seqs[s],
                labels[&s].frames()
            ));
        }
    }
    Ok(labels)
}

/// One random frame `(sequence, frame)` of each of `count` (at least one) random non-empty
/// sequences, in the dataset's order; of every sequence when it has no more.
pub fn pick_one_per_sequence(lengths: &[usize], count: usize, seed: u64) -> Vec<(usize, usize)> {
    use rand::Rng;
    let full: Vec<usize> = (0..lengths.len()).filter(|&s| lengths[s] > 0).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut chosen: Vec<usize> = if count.max(1) >= full.len() {
        full
    } else {
        rand::seq::index::sample(&mut rng, full.len(), count.max(1))
            .into_iter()
            .map(|i| full[i])
            .collect()
    };
    chosen.sort_unstable();
    chosen
        .into_iter()
        .map(|s| (s, rng.gen_range(0..lengths[s])))
        .collect()
}

/// `count` (at least one) distinct frames `(sequence, frame)` of sequences `lengths` frames
/// long, drawn with `seed`, in the dataset's order; every frame when it has no more.
pub fn pick_frames(lengths: &[usize], count: usize, seed: u64) -> Vec<(usize, usize)> {
    let all: Vec<(usize, usize)> = lengths
        .iter()
        .enumerate()
        .flat_map(|(s, &n)| (0..n).map(move |f| (s, f)))
        .collect();
    let count = count.max(1);
    if count >= all.len() {
        return all;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut chosen = rand::seq::index::sample(&mut rng, all.len(), count).into_vec();
    chosen.sort_unstable();
    chosen.into_iter().map(|i| all[i]).collect()
}

/// A contact sheet of `frames` random frames of the dataset `dir` (drawn with `seed`; with
/// `one_per_sequence` one frame of as many sequences), each with its labels drawn — yellow
/// body, cyan left hand, orange right hand, hidden joints grey — and scaled to `tile` pixels
/// wide when given. Returns the sheet and the frames on it.
pub fn preview(
    dir: &Path,
    frames: usize,
    seed: u64,
    tile: Option<u32>,
    one_per_sequence: bool,
) -> Result<(RgbImage, usize)> {
    let meta = read_meta(dir).map_err(|e| bad_input!("{e}"))?;
    let seqs = sequences(dir)?;
    let lengths = sequence_lengths(&seqs)?;
    let picks = if one_per_sequence {
        pick_one_per_sequence(&lengths, frames, seed)
    } else {
        pick_frames(&lengths, frames, seed)
    };
    let all = picked_labels(&seqs, &picks)?;
    let mut tiles = Vec::new();
    for (s, f) in picks {
        let (seq, labels) = (&seqs[s], &all[&s]);
        let img_path = seq.join("images").join(format!("{f:06}.jpg"));
        let mut img = read_image(&img_path)?;
        // Full-resolution pixel → this image's pixel.
        let to_img = |u: f32, v: f32| -> egomocap_geometry::Pixel {
            match meta.settings.size {
                RenderSize::Crop256 => egomocap_geometry::Pixel::new(
                    (f64::from(u) - 128.0 + 0.5) / 4.0 - 0.5,
                    (f64::from(v) + 0.5) / 4.0 - 0.5,
                ),
                RenderSize::Full => egomocap_geometry::Pixel::new(f64::from(u), f64::from(v)),
            }
        };
        let scale = if meta.settings.size == RenderSize::Full {
            4
        } else {
            1
        };
        let draw_set = |img: &mut RgbImage,
                        uv: &ndarray::Array3<f32>,
                        vis: &ndarray::Array2<f32>,
                        chains: &[&[usize]],
                        colour: Rgb<u8>| {
            let pts: Vec<egomocap_geometry::Pixel> = (0..uv.shape()[1])
                .map(|j| to_img(uv[[f, j, 0]], uv[[f, j, 1]]))
                .collect();
            let seen: Vec<bool> = vis.row(f).iter().map(|v| *v > 0.5).collect();
            draw_labels(img, &pts, &seen, chains, colour, scale);
        };
        draw_set(
            &mut img,
            &labels.body_uv,
            &labels.body_visible,
            &BODY_CHAINS,
            Rgb([255, 255, 60]),
        );
        draw_set(
            &mut img,
            &labels.left_hand_uv,
            &labels.left_hand_visible,
            &HAND_CHAINS,
            Rgb([60, 255, 255]),
        );
        draw_set(
            &mut img,
            &labels.right_hand_uv,
            &labels.right_hand_visible,
            &HAND_CHAINS,
            Rgb([255, 120, 60]),
        );
        let name = seq
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into());
        if let Some(side) = tile {
            let h = (u64::from(img.height()) * u64::from(side) / u64::from(img.width())) as u32;
            img = image::imageops::resize(
                &img,
                side,
                h.max(1),
                image::imageops::FilterType::Triangle,
            );
        }
        crate::chart::label(&mut img, 4, 4, &format!("{name} frame {f}"));
        tiles.push(img);
    }
    let sheet = draw::contact_sheet(&tiles, 4, Rgb([25, 25, 25]));
    let caption = [
        format!("{}: {} random frames", dir.display(), tiles.len()),
        "labels: yellow body, cyan left hand, orange right hand; grey dots hidden joints".into(),
    ];
    let lines: Vec<&str> = caption.iter().map(String::as_str).collect();
    Ok((crate::chart::with_caption(&sheet, &lines), tiles.len()))
}

/// A contact sheet of hand crops (left and right of `frames` random frames), zoomed 3×, with
/// their joints projected through the crop's own frame: visible in colour, hidden grey; a red
/// border marks a hand that is not in view (fewer than 7 visible joints). Returns the sheet
/// and the crops on it.
pub fn hand_preview(dir: &Path, frames: usize, seed: u64) -> Result<(RgbImage, usize)> {
    let meta = read_meta(dir).map_err(|e| bad_input!("{e}"))?;
    if meta.settings.hand_crops.is_none() {
        return Err(bad_input!(
            "{dir:?} has no hand crops (make it with `egomocap synth --hand-crops 64 ...`)"
        ));
    }
    let seqs = sequences(dir)?;
    let picks = pick_frames(&sequence_lengths(&seqs)?, frames, seed);
    let all = picked_labels(&seqs, &picks)?;
    let mut tiles = Vec::new();
    for (s, f) in picks {
        let (seq, labels) = (&seqs[s], &all[&s]);
        let crops = labels
            .crops
            .as_ref()
            .ok_or_else(|| bad_input!("{:?} has no crop labels", seq.join("labels.npz")))?;
        for (side, name) in ["left", "right"].iter().enumerate() {
            let img = read_image(&seq.join("hands").join(name).join(format!("{f:06}.jpg")))?;
            let size = img.width() as f64;
            let zoom = 3;
            let mut big = draw::zoom(&img, zoom);
            let (hand, vis) = if side == 0 {
                (&labels.left_hand, &labels.left_hand_visible)
            } else {
                (&labels.right_hand, &labels.right_hand_visible)
            };
            let h = f64::from(crops.half_extent[[f, side]]);
            if h > 0.0 {
                let r =
                    nalgebra::Matrix3::from_fn(|a, c| f64::from(crops.rotation[[f, side, a, c]]));
                let pts: Vec<egomocap_geometry::Pixel> = (0..21)
                    .map(|j| {
                        let p = nalgebra::Vector3::from_fn(|k, _| f64::from(hand[[f, j, k]]));
                        let q = r.transpose() * p;
                        let at = |x: f64| {
                            ((x / q.z / h / 2.0 + 0.5) * (size - 1.0) + 0.5) * f64::from(zoom) - 0.5
                        };
                        egomocap_geometry::Pixel::new(at(q.x), at(q.y))
                    })
                    .collect();
                let colour = if side == 0 {
                    Rgb([60, 255, 255])
                } else {
                    Rgb([255, 120, 60])
                };
                let seen: Vec<bool> = vis.row(f).iter().map(|v| *v > 0.5).collect();
                draw_labels(&mut big, &pts, &seen, &HAND_CHAINS, colour, 2);
            }
            let row = vis.row(f).to_vec();
            if !egomocap_synth::hand_crops::in_view(&row) {
                let (w, hgt) = big.dimensions();
                for x in 0..w {
                    for y in [0, 1, hgt - 2, hgt - 1] {
                        big.put_pixel(x, y, Rgb([220, 30, 30]));
                    }
                }
                for y in 0..hgt {
                    for x in [0, 1, w - 2, w - 1] {
                        big.put_pixel(x, y, Rgb([220, 30, 30]));
                    }
                }
            }
            tiles.push(big);
        }
    }
    Ok((
        draw::contact_sheet(&tiles, 4, Rgb([25, 25, 25])),
        tiles.len(),
    ))
}

#[cfg(test)]
mod tests {
    use super::{pick_frames, pick_one_per_sequence};

    #[test]
    fn one_frame_per_sequence_picks_distinct_sequences_in_order() {
        let lengths = [5, 0, 3, 7, 1, 4];
        let picks = pick_one_per_sequence(&lengths, 3, 9);
        assert_eq!(picks.len(), 3);
        assert!(picks.windows(2).all(|w| w[0].0 < w[1].0));
        assert!(picks.iter().all(|&(s, f)| s != 1 && f < lengths[s]));
        // More asked than there are non-empty sequences: each of them once.
        let all = pick_one_per_sequence(&lengths, 50, 9);
        assert_eq!(
            all.iter().map(|p| p.0).collect::<Vec<_>>(),
            vec![0, 2, 3, 4, 5]
        );
        assert_eq!(pick_one_per_sequence(&lengths, 3, 9), picks);
    }

    #[test]
    fn previews_pick_distinct_frames_in_order() {
        let picks = pick_frames(&[5, 0, 3, 8], 10, 7);
        assert_eq!(picks.len(), 10);
        assert!(picks.windows(2).all(|w| w[0] < w[1]), "{picks:?}");
        assert!(picks.iter().all(|&(s, f)| s != 1 && f < [5, 0, 3, 8][s]));
        assert_eq!(picks, pick_frames(&[5, 0, 3, 8], 10, 7));
        assert_ne!(picks, pick_frames(&[5, 0, 3, 8], 10, 8));
        // Fewer frames than asked for: all of them, once.
        assert_eq!(pick_frames(&[2, 1], 16, 0), vec![(0, 0), (0, 1), (1, 0)]);
        assert_eq!(pick_frames(&[4], 0, 0).len(), 1);
    }
}
