//! `egomocap eval body` and `egomocap predict body`: the body network on frames.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use egomocap_geometry::preprocess::Preprocess;
use egomocap_nets::predict::{evaluate, predict_dataset, to_poses, BodyModel, Prediction};
use egomocap_skeleton::metrics::SkeletonKind;
use egomocap_synth::reader::Dataset;
use serde_json::json;

use crate::args::{BodyWeightsArgs, EvalBodyArgs, PredictBodyArgs};
use crate::bad_input;

/// The requested model: `--weights` + `--config`, or the shipped one.
pub fn load_model(args: &BodyWeightsArgs) -> Result<BodyModel> {
    if args.batch == 0 {
        return Err(bad_input!("--batch must be at least 1"));
    }
    match (&args.weights, &args.config) {
        (Some(w), Some(c)) => {
            for p in [w, c] {
                if !p.exists() {
                    return Err(bad_input!("{}: no such file", p.display()));
                }
            }
            BodyModel::from_files(c, w).map_err(|e| bad_input!("{e}"))
        }
        _ => Ok(BodyModel::shipped()?),
    }
}

fn bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {what} ({{per_sec}}, eta {{eta}})"
        ))
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar
}

pub fn eval(args: &EvalBodyArgs) -> Result<()> {
    let model = load_model(&args.model)?;
    let ds = Dataset::open(&args.data).map_err(|e| bad_input!("{e}"))?;
    if ds.is_empty() {
        return Err(bad_input!(
            "{}: the dataset has no frames",
            args.data.display()
        ));
    }
    let n = ds.len();
    let count = args.frames.unwrap_or(n).clamp(1, n);
    let frames: Vec<usize> = (0..count).map(|i| i * n / count).collect();
    let pb = bar(frames.len() as u64, "frames");
    let preds = predict_dataset(&model, &ds, &frames, args.model.batch, &|d| {
        pb.set_position(d as u64)
    })?;
    pb.finish_and_clear();
    let ev = evaluate(&ds, &frames, &preds)?;
    let unc = json!({
        "spearman_spread": ev.spearman_spread,
        "spearman_reference_hm": ev.spearman_reference,
        "note": "Spearman correlation between each joint's error and its uncertainty (the reference value negated); higher is better",
    });
    if args.json {
        let mut v = super::eval::to_json(&ev.metrics, SkeletonKind::Body);
        v["uncertainty"] = unc;
        v["model"] = json!(model.config.name);
        println!("{}", serde_json::to_string(&v)?);
    } else {
        print!("{}", super::eval::table(&ev.metrics, SkeletonKind::Body));
        let f = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.3}"));
        println!(
            "uncertainty vs. error (Spearman): spread {}, reference HM {}",
            f(ev.spearman_spread),
            f(ev.spearman_reference)
        );
    }
    Ok(())
}

/// Image files of a folder, sorted by name.
fn image_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png"))
        })
        .collect();
    files.sort();
    Ok(files)
}

/// A file as the 256² network input: 256² images as they are, calibrated-size frames through
/// the reference preprocessing (§1.5).
fn network_input(path: &Path) -> Result<image::RgbImage, String> {
    let img = image::open(path).map_err(|e| e.to_string())?.to_rgb8();
    if img.dimensions() == (256, 256) {
        return Ok(img);
    }
    let pre = Preprocess::for_image_size(img.dimensions())
        .ok_or_else(|| format!("{}×{} is taller than wide", img.width(), img.height()))?;
    if u64::from(img.width()) * 4 != u64::from(img.height()) * 5 {
        return Err(format!(
            "{}×{} does not have the 1280×1024 calibration's 5:4 aspect ratio",
            img.width(),
            img.height()
        ));
    }
    Ok(pre.run(&img).map_err(|e| e.to_string())?.input_rgb)
}

pub fn predict(args: &PredictBodyArgs) -> Result<()> {
    let model = load_model(&args.model)?;
    if !args.input.is_dir() {
        return Err(bad_input!("{}: not a folder", args.input.display()));
    }
    let (preds, names, bad) = if args.input.join("meta.json").exists() {
        let ds = Dataset::open(&args.input).map_err(|e| bad_input!("{e}"))?;
        let frames: Vec<usize> = (0..ds.len()).collect();
        let pb = bar(frames.len() as u64, "frames");
        let preds = predict_dataset(&model, &ds, &frames, args.model.batch, &|d| {
            pb.set_position(d as u64)
        })
        .map_err(|e| bad_input!("{e}"))?;
        pb.finish_and_clear();
        let names = frames
            .iter()
            .map(|&g| {
                let p = ds.image_path(ds.frame(g).expect("in range"));
                p.strip_prefix(&args.input)
                    .unwrap_or(&p)
                    .display()
                    .to_string()
            })
            .collect();
        (preds, names, Vec::new())
    } else {
        let files = image_files(&args.input)?;
        if files.is_empty() {
            return Err(bad_input!(
                "{}: no .jpg/.png images and no meta.json",
                args.input.display()
            ));
        }
        let pb = bar(files.len() as u64, "images");
        let mut preds: Vec<Prediction> = Vec::new();
        let mut names = Vec::new();
        let mut bad = Vec::new();
        for chunk in files.chunks(args.model.batch) {
            let mut images = Vec::new();
            for f in chunk {
                match network_input(f) {
                    Ok(img) => {
                        images.push(img);
                        names.push(
                            f.file_name()
                                .unwrap_or_default()
                                .to_string_lossy()
                                .to_string(),
                        );
                    }
                    Err(e) if args.skip_bad => bad.push(format!("{}: {e}", f.display())),
                    Err(e) => {
                        return Err(bad_input!(
                            "{}: {e} (nothing was written; --skip-bad skips such files)",
                            f.display()
                        ))
                    }
                }
            }
            preds.extend(model.predict_images(&images));
            pb.inc(chunk.len() as u64);
        }
        pb.finish_and_clear();
        (preds, names, bad)
    };
    if preds.is_empty() {
        return Err(bad_input!("no readable frame; nothing written"));
    }
    let poses = to_poses(&preds, names);
    poses.write(&args.out)?;
    if args.json {
        let v = json!({
            "frames": poses.frames,
            "body": preds.iter().map(|p| p.joints.iter().map(|j| [j.x, j.y, j.z]).collect::<Vec<_>>()).collect::<Vec<_>>(),
            "body_uncertainty": preds.iter().map(|p| p.uncertainty.to_vec()).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string(&v)?);
    }
    for b in &bad {
        eprintln!("skipped {b}");
    }
    eprintln!(
        "wrote {} ({} frames, model {})",
        args.out.display(),
        preds.len(),
        model.config.name
    );
    Ok(())
}
