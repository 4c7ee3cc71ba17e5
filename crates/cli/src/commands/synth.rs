//! `egomocap synth`: generate, preview and summarise synthetic egocentric datasets.

use anyhow::Result;
use egomocap_skeleton::mocap::leap::LeapWrist;
use egomocap_synth::dataset::{
    generate_sequence, ray_table, sequence_done, write_or_check_meta, write_sequence, BodyKind,
    RenderSize, SynthSettings,
};
use egomocap_synth::hand_crops::HandCropSettings;
use rayon::prelude::*;

use crate::args::{SynthArgs, SynthBody, SynthCommand, SynthGenerateArgs, SynthSize};
use crate::{bad_input, io};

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
        }) => {
            let (sheet, n) =
                egomocap_viz::dataset::preview(&dir, frames, seed, tile, one_per_sequence)?;
            io::write_png(&out, &sheet)?;
            eprintln!(
                "wrote {out:?}: {n} frames; dots: visible joints in colour, hidden ones grey"
            );
            Ok(())
        }
        Some(SynthCommand::Preview {
            dir,
            out,
            frames,
            seed,
            hands: true,
            ..
        }) => {
            let (sheet, n) = egomocap_viz::dataset::hand_preview(&dir, frames, seed)?;
            io::write_png(&out, &sheet)?;
            eprintln!(
                "wrote {out:?}: {n} crops (left, right per frame); visible joints in colour, hidden grey, red border: not in view"
            );
            Ok(())
        }
        Some(SynthCommand::Stats { dir }) => {
            let v = egomocap_synth::dataset::label_stats(&dir)?;
            println!("{}", serde_json::to_string_pretty(&v)?);
            Ok(())
        }
        Some(SynthCommand::Merge { shards, out }) => {
            let copied = egomocap_synth::dataset::merge_shards(&shards, &out)?;
            eprintln!(
                "merged {copied} sequences from {} shards into {out:?}",
                shards.len()
            );
            Ok(())
        }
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
        lens: args.lens,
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
