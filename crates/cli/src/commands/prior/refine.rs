//! `egomocap refine`: a pose file refined over time (`egomocap_pipeline::refine`), resumable.

use std::time::Instant;

use anyhow::{Context, Result};
use egomocap_nets::posefile::Poses;
use egomocap_pipeline::refine::{content_hash, Refiner};
use egomocap_pipeline::resume::RunEnd;
use serde_json::json;

use crate::args::RefineArgs;
use crate::bad_input;
use crate::progress::{on_run_event, plain_bar, say_run_stopped};

pub fn refine_file(args: &RefineArgs) -> Result<()> {
    let poses = Poses::read(&args.input).map_err(|e| bad_input!("{e}"))?;
    let settings = crate::load::refiner_settings(
        args.method,
        &args.refine,
        args.fps,
        args.sigma,
        args.fixed_u,
        args.in_view_sigma,
    )?;
    let prior = crate::load::refine_prior(args.method, &args.refine)?;
    let refiner = Refiner::new(&settings, prior.as_ref(), poses.fps)?;
    let (fps, prior_fps, resample) = (refiner.fps, refiner.prior_fps, refiner.resamples());
    let seqs = poses.sequences();
    // The key of a resumed run: this input file's bytes and every setting.
    let bytes =
        std::fs::read(&args.input).with_context(|| format!("reading {}", args.input.display()))?;
    let key = format!(
        "refine {} in {:?}\n{:016x}\n{:?}\n{:?}\nsigma {:?}, fixed u {:?}, in-view sigma {}, fps {fps}",
        args.input.display(),
        std::env::current_dir().ok(),
        content_hash(&bytes),
        args.method,
        args.refine,
        args.sigma,
        args.fixed_u,
        refiner.in_view_sigma
    );
    let bar = plain_bar(poses.frames() as u64);
    let clock = Instant::now();
    let end = refiner.refine_resumably(
        &poses,
        &args.out,
        key,
        args.stop_after,
        &mut on_run_event(&bar),
    );
    bar.finish_and_clear();
    let out = match end? {
        RunEnd::Finished(out) => out,
        RunEnd::Stopped { frames_done, dir } => {
            say_run_stopped(frames_done, &dir, &args.out);
            return Ok(());
        }
    };
    let secs = clock.elapsed().as_secs_f64();
    let moved: f64 = out
        .body
        .iter()
        .zip(poses.body.iter())
        .map(|(a, b)| f64::from((a - b).abs()))
        .sum::<f64>()
        / poses.body.len().max(1) as f64;
    if args.json {
        println!(
            "{}",
            json!({
                "frames": poses.frames(),
                "sequences": seqs.len(),
                "method": format!("{:?}", args.method).to_lowercase(),
                "seconds": secs,
                "mean_abs_change_mm": moved * 1000.0,
                "fps": fps,
                "prior_fps": prior_fps,
                "out": args.out.display().to_string(),
            })
        );
    } else {
        let rate = if resample {
            format!(" at {fps} frames/s, resampled to the prior's {prior_fps}")
        } else {
            String::new()
        };
        eprintln!(
            "refined {} frames in {}{rate} in {secs:.1} s (mean change {:.1} mm per coordinate); wrote {}",
            poses.frames(),
            crate::report::count(seqs.len(), "sequence"),
            moved * 1000.0,
            args.out.display()
        );
    }
    Ok(())
}
