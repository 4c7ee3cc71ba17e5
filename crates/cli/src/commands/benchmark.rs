//! `egomocap eval benchmark`: the networks (or given predictions) on one of the paper's
//! evaluation sets, scored by `egomocap_data::benchmark` beside the paper's table.

use std::path::PathBuf;

use anyhow::Result;
use egomocap_data::benchmark::{Benchmark, BenchmarkError, Layout, Predictions, Report, Table};
use egomocap_nets::posefile::Poses;
use egomocap_pipeline::benchmark::{frames_of, has_hands, rows_from_file, rows_of, Scored};
use egomocap_pipeline::frames::for_each_batch;
use egomocap_pipeline::refine::{PriorOptions, Refiner, RefinerSettings};

use crate::args::EvalBenchmarkArgs;
use crate::bad_input;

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
            let (s, r) =
                rows_from_file(&bench, &args.root, path, args.hand_predictions.as_deref())?;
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
    let frames = frames_of(bench, &args.root);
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
