//! `egomocap eval benchmark`: the networks (or given predictions) on one of the paper's
//! evaluation sets, scored by `egomocap_data::benchmark` beside the paper's table.

use std::path::{Path, PathBuf};

use anyhow::Result;
use egomocap_data::benchmark::{
    Benchmark, BenchmarkError, BenchmarkKind, Layout, Predictions, Report, Table,
};
use egomocap_nets::posefile::Poses;
use egomocap_pipeline::frames::{for_each_batch, InputFrame};
use egomocap_pipeline::refine::{PriorOptions, Refiner, RefinerSettings};
use ndarray::{Array3, Array4, ArrayD, Axis};

use crate::args::EvalBenchmarkArgs;
use crate::bad_input;

/// What one row is scored on: the body `(F, 15, 3)` and the hands `(F, 2, 21, 3)`, metres.
struct Scored {
    body: Option<Array3<f64>>,
    hands: Option<Array4<f64>>,
}

pub fn run(args: &EvalBenchmarkArgs) -> Result<()> {
    let bench = open(args)?;
    if bench.frames.is_empty() {
        return Err(bad_input!(
            "{}: {} has no frames to score ({} labels skipped)",
            args.root.display(),
            args.set,
            bench.skipped.len()
        ));
    }
    let (single, refined, predicted_by) = match &args.predictions {
        Some(path) => {
            let (s, r) = from_file(&bench, args, path)?;
            (s, r, path.display().to_string())
        }
        None => from_networks(&bench, args)?,
    };
    // Predictions from a file are the user's input: a NaN in them is bad input.
    let given = args.predictions.is_some();
    let score = |s: Option<Scored>| -> Result<Option<Table>> {
        let Some(s) = s else { return Ok(None) };
        let p = Predictions {
            body: s.body.as_ref().map(|b| b.view()),
            hands: s.hands.as_ref().map(|h| h.view()),
        };
        match bench.score(&p) {
            Ok(t) => Ok(Some(t)),
            Err(e) if given || matches!(e, BenchmarkError::Predictions(_)) => {
                Err(bad_input!("{predicted_by}: {e}"))
            }
            Err(e) => Err(e.into()),
        }
    };
    let report = Report::new(
        &bench,
        predicted_by.clone(),
        score(single)?,
        score(refined)?,
    );
    print!("{}", report.to_text());
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)?;
        egomocap_data::atomic::write_atomic(path, |tmp| std::fs::write(tmp, &text))
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    }
    Ok(())
}

/// The set read from `--root` in the standard layout or `--layout`'s.
fn open(args: &EvalBenchmarkArgs) -> Result<Benchmark> {
    if !args.root.is_dir() {
        return Err(bad_input!("--root {}: not a folder", args.root.display()));
    }
    let bench = match &args.layout {
        None => Benchmark::open(args.set, &args.root),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| bad_input!("--layout {}: {e}", path.display()))?;
            let layout: Layout =
                serde_json::from_str(&text).map_err(|e| bad_input!("{}: {e}", path.display()))?;
            Benchmark::open_layout(args.set, &args.root, &layout)
        }
    };
    // Every error of the readers is about the files given: a missing or malformed file (a
    // pickle's names the file and the byte offset), labels that break the format.
    bench.map_err(|e| bad_input!("{e}"))
}

/// Whether the set is scored on the hands (and the hand networks run on it).
fn has_hands(kind: BenchmarkKind) -> bool {
    matches!(
        kind,
        BenchmarkKind::SceneEgoHands | BenchmarkKind::EgoWholeBodyTest
    )
}

/// A frame's name in a pose file: its image's path under the root.
fn frame_name(root: &Path, image: &Path) -> String {
    image
        .strip_prefix(root)
        .unwrap_or(image)
        .to_string_lossy()
        .replace('\\', "/")
}

/// The single-frame and refined rows of `--predictions` (and `--hand-predictions`).
fn from_file(
    bench: &Benchmark,
    args: &EvalBenchmarkArgs,
    path: &Path,
) -> Result<(Option<Scored>, Option<Scored>)> {
    let n = bench.frames.len();
    let is_npy = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    if !is_npy {
        if args.hand_predictions.is_some() {
            return Err(bad_input!(
                "--hand-predictions goes with a .npy body; a pose file carries its own hands"
            ));
        }
        let poses = Poses::read(path).map_err(|e| bad_input!("{e}"))?;
        check_names(bench, &args.root, &poses, path)?;
        return Ok(rows_of(bench.kind, &poses));
    }
    let body = read_array(path)?;
    let body = body
        .into_dimensionality::<ndarray::Ix3>()
        .ok()
        .filter(|b| b.shape() == [n, 15, 3])
        .ok_or_else(|| {
            bad_input!(
                "{}: the body must be ({n}, 15, 3): one pose per frame of {}",
                path.display(),
                bench.kind
            )
        })?;
    let hands = match &args.hand_predictions {
        None => None,
        Some(h) => Some(
            read_array(h)?
                .into_dimensionality::<ndarray::Ix4>()
                .ok()
                .filter(|a| a.shape() == [n, 2, 21, 3])
                .ok_or_else(|| {
                    bad_input!(
                        "{}: the hands must be ({n}, 2, 21, 3): left and right per frame of {}",
                        h.display(),
                        bench.kind
                    )
                })?,
        ),
    };
    Ok((
        Some(Scored {
            body: Some(body),
            hands,
        }),
        None,
    ))
}

/// A .npy array of floats (float64, float32 or float16), as float64; errors name the file.
/// NaN is read as it is: the scoring refuses one in predictions as bad input.
fn read_array(path: &Path) -> Result<ArrayD<f64>> {
    egomocap_npy::read_npy_f64(path, egomocap_npy::Finite::Allowed).map_err(|e| bad_input!("{e}"))
}

/// The pose file's frames are the set's, in order: each name is the image's path under the
/// root, or its end (a file name, as `predict` names the frames of a folder).
fn check_names(bench: &Benchmark, root: &Path, poses: &Poses, path: &Path) -> Result<()> {
    if poses.frames() != bench.frames.len() {
        return Err(bad_input!(
            "{}: {} frames, but {} has {} (frames: {})",
            path.display(),
            poses.frames(),
            bench.kind,
            bench.frames.len(),
            skipped_note(bench)
        ));
    }
    for (i, (name, f)) in poses.frames.iter().zip(&bench.frames).enumerate() {
        let want = frame_name(root, &f.image);
        if *name != want && !want.ends_with(&format!("/{name}")) {
            return Err(bad_input!(
                "{}: frame {i} is {name:?}, but the set's frame {i} is {want:?} ({} frame {})",
                path.display(),
                f.sequence,
                f.frame_id
            ));
        }
    }
    Ok(())
}

fn skipped_note(bench: &Benchmark) -> String {
    format!("the labels left out, {}, have no row", bench.skipped.len())
}

fn f64_array(a: &Array3<f32>) -> Array3<f64> {
    a.mapv(f64::from)
}

/// Both hands of a pose file as `(F, 2, 21, 3)`, where it has both.
fn hands_of(p: &Poses) -> Option<Array4<f64>> {
    let (l, r) = (p.left_hand.as_ref()?, p.right_hand.as_ref()?);
    ndarray::stack(Axis(1), &[l.view(), r.view()])
        .ok()
        .map(|h| h.mapv(f64::from))
}

/// A pose file's rows: a refined file (with `body_input`) gives the single-frame row from its
/// input and the refined one from its poses; any other file the single-frame row. A refined
/// file keeps no single-frame hands, so the hand set has no single-frame row from it.
fn rows_of(kind: BenchmarkKind, p: &Poses) -> (Option<Scored>, Option<Scored>) {
    let hands = hands_of(p).filter(|_| has_hands(kind));
    let this = Scored {
        body: Some(f64_array(&p.body)),
        hands,
    };
    match &p.body_input {
        None => (Some(this), None),
        Some(input) => {
            let single = (kind != BenchmarkKind::SceneEgoHands).then(|| Scored {
                body: Some(f64_array(input)),
                hands: None,
            });
            (single, Some(this))
        }
    }
}

/// The networks over the set's frames, in order, and (`--refine`) the motion prior over each
/// sequence.
fn from_networks(
    bench: &Benchmark,
    args: &EvalBenchmarkArgs,
) -> Result<(Option<Scored>, Option<Scored>, String)> {
    let hands = has_hands(bench.kind);
    let body = crate::load::body_model(&args.model)?;
    let stage = match hands {
        true => Some(crate::load::hand_stage(&args.hands, &args.detector)?),
        false => None,
    };
    let (pipeline, camera_name) =
        crate::load::for_frames(body, stage, args.calib.as_deref(), &args.root)?;
    let frames: Vec<InputFrame> = bench
        .frames
        .iter()
        .map(|f| InputFrame {
            path: f.image.clone(),
            name: frame_name(&args.root, &f.image),
        })
        .collect();
    let mut parts = Vec::new();
    let pb = crate::progress::bar(frames.len() as u64, "frames");
    for_each_batch::<anyhow::Error>(&frames, args.model.batch, false, 0, |b| {
        if let Some(fb) = b.frames {
            parts.push(pipeline.predict_poses(&fb)?);
        }
        pb.set_position(b.frames_done as u64);
        Ok(true)
    })?;
    pb.finish_and_clear();
    let poses = Poses::concat(&parts).map_err(|e| anyhow::anyhow!("{e}"))?;
    let shown = |w: &Option<PathBuf>| {
        w.as_ref()
            .map_or_else(|| "shipped".to_owned(), |p| p.display().to_string())
    };
    let mut by = format!(
        "body network {} ({}), camera {camera_name}",
        pipeline.body().config.name,
        shown(&args.model.weights)
    );
    if hands {
        by += &format!(
            ", hand network {}, detector {}",
            shown(&args.hands.hand_weights),
            shown(&args.detector.detector_weights)
        );
    }
    let (single, _) = rows_of(bench.kind, &poses);
    let mut written = poses.clone();
    let refined = if args.refine {
        if let Some(fps) = args.fps.filter(|f| !(f.is_finite() && *f > 0.0)) {
            return Err(bad_input!("--fps {fps} must be a positive frame rate"));
        }
        let mut prior_options = PriorOptions {
            seed: args.prior_seed,
            ..PriorOptions::default()
        };
        if let Some(k) = args.prior_samples {
            prior_options.samples = k;
        }
        let settings = RefinerSettings {
            prior: prior_options,
            fps: args.fps,
            ..RefinerSettings::default()
        };
        let prior = egomocap_pipeline::refine::load_prior(args.prior_weights.as_deref())?;
        let refiner = Refiner::new(&settings, Some(&prior), poses.fps)?;
        let out = refiner.refine_all(&poses);
        by += &format!(", prior {}", shown(&args.prior_weights));
        let (_, refined) = rows_of(bench.kind, &out);
        written = out;
        refined
    } else {
        None
    };
    if let Some(path) = &args.write_predictions {
        written.write(path).map_err(|e| anyhow::anyhow!("{e}"))?;
        eprintln!("wrote {} ({} frames)", path.display(), written.frames());
    }
    Ok((single, refined, by))
}
