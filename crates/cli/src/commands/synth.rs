//! `egomocap synth`: generate, preview and summarise synthetic egocentric datasets.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use egomocap_skeleton::joints::{BODY_CHAINS, BODY_NAMES, HAND_CHAINS};
use egomocap_skeleton::mocap::leap::LeapWrist;
use egomocap_synth::dataset::{
    generate_sequence, ray_table, read_meta, sequence_done, sequence_name, write_or_check_meta,
    write_sequence, BodyKind, RenderSize, SequenceLabels, SynthSettings, BUILTIN_CALIBRATION,
};
use egomocap_synth::hand_crops::HandCropSettings;
use image::{Rgb, RgbImage};
use rand::SeedableRng;
use rayon::prelude::*;
use serde_json::json;

use crate::args::{SynthArgs, SynthBody, SynthCommand, SynthGenerateArgs, SynthSize};
use crate::{bad_input, io};
use egomocap_viz::draw;

pub fn run(args: SynthArgs) -> Result<()> {
    match args.command {
        Some(SynthCommand::Preview {
            dir,
            out,
            frames,
            seed,
            hands: false,
            tile,
            one_per_sequence,
        }) => preview(&dir, &out, frames, seed, tile, one_per_sequence),
        Some(SynthCommand::Preview {
            dir,
            out,
            frames,
            seed,
            hands: true,
            ..
        }) => hand_preview(&dir, &out, frames, seed),
        Some(SynthCommand::Stats { dir }) => stats(&dir),
        Some(SynthCommand::Merge { shards, out }) => merge(&shards, &out),
        None => generate(&args.generate),
    }
}

fn generate(args: &SynthGenerateArgs) -> Result<()> {
    let out = args
        .out
        .clone()
        .ok_or_else(|| bad_input!("--out DIR is required"))?;
    if args.sequences == 0 || args.frames == 0 {
        return Err(bad_input!("--sequences and --frames must be at least 1"));
    }
    if !(0.0..=1.0).contains(&args.procedural) {
        return Err(bad_input!(
            "--procedural {} must be a share between 0 and 1",
            args.procedural
        ));
    }
    for (name, v) in [
        ("--head-look", args.head_look),
        ("--limb-jitter", args.limb_jitter),
        ("--finger-jitter", args.finger_jitter),
        ("--random-grips", args.random_grips),
        ("--leg-actions", args.leg_actions),
        ("--face-actions", args.face_actions),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(bad_input!("{name} {v} must be a share between 0 and 1"));
        }
    }
    if !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(bad_input!("--fps {} must be positive", args.fps));
    }
    if !(0.0..0.5).contains(&args.crop_jitter) {
        return Err(bad_input!(
            "--crop-jitter {} must be in [0, 0.5)",
            args.crop_jitter
        ));
    }
    let camera = match &args.calib {
        None => None,
        Some(path) => {
            let camera = crate::load::ocam(path)?;
            // The built-in camera given as its file leaves meta.json as it was without --calib.
            (camera != egomocap_geometry::OcamCalib::builtin_01_12()).then_some(camera)
        }
    };
    let (sources, motion_names) = match &args.corpus {
        Some(dir) => crate::motions::corpus_sources(
            &egomocap_data::corpus::Corpus::read(dir)?,
            dir,
            args.split,
        )?,
        None => {
            let sources = crate::motions::load_sources(&args.motions)?;
            let names = sources.iter().map(|s| s.name.clone()).collect();
            (sources, names)
        }
    };
    let leap_wrist = LeapWrist::from(args.leap_wrist);
    let hand_clips = crate::motions::load_hand_clips(&args.hands, leap_wrist)?;
    let settings = SynthSettings {
        sequences: args.sequences,
        frames: args.frames,
        seed: args.seed,
        size: match args.size {
            SynthSize::Crop256 => RenderSize::Crop256,
            SynthSize::Full => RenderSize::Full,
        },
        samples: args.samples as usize,
        fps: args.fps,
        motions: motion_names,
        hand_takes: hand_clips.iter().map(|c| c.source.clone()).collect(),
        depth: args.depth,
        segmentation: args.segmentation,
        procedural: args.procedural,
        head_look: args.head_look,
        limb_jitter: args.limb_jitter,
        finger_jitter: args.finger_jitter,
        random_grips: args.random_grips,
        leap_wrist,
        leg_actions: args.leg_actions,
        face_actions: args.face_actions,
        effects: !args.no_effects,
        hand_crops: args.hand_crops.map(|size| HandCropSettings {
            size: size as usize,
            jitter: args.crop_jitter,
        }),
        camera,
        body: match args.body {
            SynthBody::Capsules => BodyKind::Capsules,
            SynthBody::Mesh => BodyKind::Mesh,
        },
    };
    if let Err(e) = settings.check() {
        return Err(match &args.calib {
            Some(path) => bad_input!("--calib {}: {e}", path.display()),
            None => bad_input!("{e}"),
        });
    }
    if settings.body == BodyKind::Mesh {
        // Before meta.json is written: a missing body model names its folder.
        egomocap_synth::mesh::shared_model().map_err(|e| bad_input!("--body mesh: {e}"))?;
    }
    write_or_check_meta(&out, &settings)?;
    let (shard, shards) = args.shard.map_or((0, 1), |(k, n)| (k - 1, n));
    let mine: Vec<usize> = (0..settings.sequences)
        .filter(|i| i % shards == shard)
        .collect();
    let todo: Vec<usize> = mine
        .iter()
        .copied()
        .filter(|&i| !sequence_done(&out, i))
        .collect();
    let done = mine.len() - todo.len();
    if done > 0 {
        eprintln!(
            "resuming: {done} of {} sequences already complete",
            mine.len()
        );
    }
    let rays = ray_table(&settings)?;
    let bar = indicatif::ProgressBar::new(todo.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} sequences ({per_sec}, eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let start = std::time::Instant::now();
    let frames: usize = todo
        .par_iter()
        .map(|&i| -> Result<usize> {
            let (images, labels, info) =
                generate_sequence(&settings, &sources, &hand_clips, &rays, i);
            write_sequence(&out, i, &images, &labels, &info)?;
            bar.inc(1);
            Ok(images.len())
        })
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .sum();
    bar.finish();
    let secs = start.elapsed().as_secs_f64();
    eprintln!(
        "wrote {frames} frames in {} to {out:?} ({:.1} frames/s including encoding)",
        crate::report::count(todo.len(), "sequence"),
        frames as f64 / secs.max(1e-9)
    );
    Ok(())
}

fn sequences(dir: &Path) -> Result<Vec<PathBuf>> {
    let meta = read_meta(dir)?;
    let seqs: Vec<PathBuf> = (0..meta.settings.sequences)
        .map(|i| dir.join(sequence_name(i)))
        .filter(|p| p.join("labels.npz").exists())
        .collect();
    if seqs.is_empty() {
        return Err(bad_input!("{dir:?} has no finished sequences"));
    }
    Ok(seqs)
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
            for entry in
                std::fs::read_dir(&images).with_context(|| format!("reading {images:?}"))?
            {
                let entry = entry.with_context(|| format!("reading {images:?}"))?;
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
            e.insert(SequenceLabels::read(&seqs[s].join("labels.npz"))?);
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
fn pick_one_per_sequence(lengths: &[usize], count: usize, seed: u64) -> Vec<(usize, usize)> {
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
fn pick_frames(lengths: &[usize], count: usize, seed: u64) -> Vec<(usize, usize)> {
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

fn preview(
    dir: &Path,
    out: &Path,
    frames: usize,
    seed: u64,
    tile: Option<u32>,
    one_per_sequence: bool,
) -> Result<()> {
    let meta = read_meta(dir)?;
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
        let mut img = io::read_image(&img_path)?;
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
        egomocap_viz::chart::label(&mut img, 4, 4, &format!("{name} frame {f}"));
        tiles.push(img);
    }
    let sheet = draw::contact_sheet(&tiles, 4, Rgb([25, 25, 25]));
    let caption = [
        format!("{}: {} random frames", dir.display(), tiles.len()),
        "labels: yellow body, cyan left hand, orange right hand; grey dots hidden joints".into(),
    ];
    let lines: Vec<&str> = caption.iter().map(String::as_str).collect();
    io::write_png(out, &egomocap_viz::chart::with_caption(&sheet, &lines))?;
    eprintln!(
        "wrote {out:?}: {} frames; dots: visible joints in colour, hidden ones grey",
        tiles.len()
    );
    Ok(())
}

/// A contact sheet of hand crops (left and right of random frames), zoomed 3×, with their
/// joints projected through the crop's own frame: visible in colour, hidden grey; a red
/// border marks a hand that is not in view (fewer than 7 visible joints).
fn hand_preview(dir: &Path, out: &Path, frames: usize, seed: u64) -> Result<()> {
    let meta = read_meta(dir)?;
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
            let img = io::read_image(&seq.join("hands").join(name).join(format!("{f:06}.jpg")))?;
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
    io::write_png(out, &draw::contact_sheet(&tiles, 4, Rgb([25, 25, 25])))?;
    eprintln!(
        "wrote {out:?}: {} crops (left, right per frame); visible joints in colour, hidden grey, red border: not in view",
        tiles.len()
    );
    Ok(())
}

fn stats(dir: &Path) -> Result<()> {
    let camera = read_meta(dir)?
        .settings
        .camera
        .map(|c| c.name().to_string());
    let seqs = sequences(dir)?;
    let mut frames = 0usize;
    let mut vis_body = [0.0f64; 15];
    let (mut vis_left, mut vis_right) = (0.0f64, 0.0f64);
    let mut dist = [(f64::MAX, 0.0f64, f64::MIN); 15];
    for s in &seqs {
        let l = SequenceLabels::read(&s.join("labels.npz"))?;
        for f in 0..l.frames() {
            frames += 1;
            for j in 0..15 {
                vis_body[j] += f64::from(l.body_visible[[f, j]]);
                let d = (0..3)
                    .map(|k| f64::from(l.body[[f, j, k]]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                dist[j] = (dist[j].0.min(d), dist[j].1 + d, dist[j].2.max(d));
            }
            vis_left += (0..21)
                .map(|j| f64::from(l.left_hand_visible[[f, j]]))
                .sum::<f64>()
                / 21.0;
            vis_right += (0..21)
                .map(|j| f64::from(l.right_hand_visible[[f, j]]))
                .sum::<f64>()
                / 21.0;
        }
    }
    let n = frames as f64;
    let per_joint: Vec<_> = (0..15)
        .map(|j| json!({"joint": BODY_NAMES[j], "visible": vis_body[j] / n, "distance_m": {"min": dist[j].0, "mean": dist[j].1 / n, "max": dist[j].2}}))
        .collect();
    let camera = camera.unwrap_or_else(|| BUILTIN_CALIBRATION.into());
    let v = json!({"sequences": seqs.len(), "frames": frames, "camera": camera, "left_hand_visible": vis_left / n, "right_hand_visible": vis_right / n, "body": per_joint});
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}

/// `synth merge`: copies every shard's sequences into `out`, after checking that all shards
/// have one `meta.json` (the same settings) and that no sequence is in two of them; reports
/// sequences no shard has.
fn merge(shards: &[PathBuf], out: &Path) -> Result<()> {
    let meta = |d: &Path| -> Result<Vec<u8>> {
        std::fs::read(d.join("meta.json"))
            .map_err(|e| bad_input!("{}: not a dataset (meta.json: {e})", d.display()))
    };
    let first = meta(&shards[0])?;
    for s in &shards[1..] {
        if meta(s)? != first {
            return Err(bad_input!(
                "{} and {} were rendered with different settings (their meta.json differ)",
                shards[0].display(),
                s.display()
            ));
        }
    }
    let settings: egomocap_synth::dataset::Meta = serde_json::from_slice(&first)
        .map_err(|e| bad_input!("{}: meta.json: {e}", shards[0].display()))?;
    let total = settings.settings.sequences;
    if out.join("meta.json").exists() && meta(out)? != first {
        return Err(bad_input!(
            "{}: already a dataset with other settings",
            out.display()
        ));
    }
    std::fs::create_dir_all(out)?;
    egomocap_data::atomic::write_atomic(&out.join("meta.json"), |t| std::fs::write(t, &first))?;
    let mut from = vec![None::<&Path>; total];
    for s in shards {
        for (i, slot) in from.iter_mut().enumerate() {
            if sequence_done(s, i) {
                if let Some(other) = slot {
                    return Err(bad_input!(
                        "sequence {i} is in both {} and {}",
                        other.display(),
                        s.display()
                    ));
                }
                *slot = Some(s);
            }
        }
    }
    let mut copied = 0;
    for (i, src) in from.iter().enumerate() {
        let Some(src) = src else { continue };
        if sequence_done(out, i) {
            continue;
        }
        let name = egomocap_synth::dataset::sequence_name(i);
        let tmp = out.join(format!(".{name}.merge"));
        let _ = std::fs::remove_dir_all(&tmp);
        copy_tree(&src.join(&name), &tmp)?;
        std::fs::rename(&tmp, out.join(&name))?;
        copied += 1;
    }
    let missing: Vec<usize> = (0..total).filter(|&i| !sequence_done(out, i)).collect();
    eprintln!(
        "merged {copied} sequences from {} shards into {out:?}",
        shards.len()
    );
    if !missing.is_empty() {
        return Err(bad_input!(
            "{} of {total} sequences are in no shard (first: {})",
            missing.len(),
            missing[0]
        ));
    }
    Ok(())
}

fn copy_tree(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to)?;
    let mut entries: Vec<_> = std::fs::read_dir(from)?.collect::<std::io::Result<_>>()?;
    entries.sort_by_key(|e| e.path());
    for e in entries {
        let p = e.path();
        let target = to.join(e.file_name());
        if p.is_dir() {
            copy_tree(&p, &target)?;
        } else {
            std::fs::copy(&p, &target)?;
        }
    }
    Ok(())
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
