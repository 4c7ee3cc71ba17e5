//! `egomocap eval prior`: every refinement method on the simulated and the recorded benches.

use anyhow::Result;
use egomocap_nets::prior::data::{Corpus, CorpusSettings};
use egomocap_pipeline::bench::{compare, prediction_benches, simulated_bench, CompareOptions};
use serde_json::json;

use crate::args::EvalPriorArgs;
use crate::bad_input;
use crate::motions::{motions, names};

pub fn eval(args: &EvalPriorArgs) -> Result<()> {
    let model = crate::load::prior(&args.refine)?;
    let config = model.meta.config.clone();
    let (tune, test, source) = match (&args.predictions, &args.data) {
        (Some(p), Some(d)) => {
            let (a, b) = prediction_benches(p, d, config.fps)?;
            (
                a,
                b,
                format!(
                    "body-network predictions {} on {}",
                    p.display(),
                    d.display()
                ),
            )
        }
        _ => {
            let m = motions(&args.corpus)?;
            if m.test.is_empty() {
                return Err(bad_input!(
                    "none of --test-clips {:?} is among the motions",
                    args.corpus.test_clips
                ));
            }
            eprintln!(
                "drawing {} test and {} tuning sequences",
                args.sequences, args.val_sequences
            );
            let test_corpus = Corpus::draw(
                &CorpusSettings {
                    sequences: args.sequences,
                    frames: args.frames,
                    fps: config.fps,
                    procedural: 0.0,
                    seed: args.data_seed,
                },
                &m.test,
                &m.test_hands,
            );
            let tune_corpus = Corpus::draw(
                &CorpusSettings {
                    sequences: args.val_sequences,
                    frames: args.frames,
                    fps: config.fps,
                    procedural: args.corpus.procedural,
                    seed: args.data_seed.wrapping_add(1),
                },
                &m.train,
                &m.train_hands,
            );
            (
                simulated_bench(&tune_corpus, args.data_seed.wrapping_add(1)),
                simulated_bench(&test_corpus, args.data_seed),
                format!(
                    "held-out clips {:?} with simulated errors (seed {})",
                    names(&m.test),
                    args.data_seed
                ),
            )
        }
    };
    let options = CompareOptions {
        prior: crate::load::prior_options(&args.refine),
        fast_passes: args.fast_passes,
        mean_of: args.mean_of,
        fast_only: args.fast_only,
    };
    let c = compare(&model, &tune, &test, &options, &|line| eprintln!("{line}"));
    let (autocorrelation, slow, base_start) = (c.autocorrelation, c.slow_error_mm, c.start_step);
    let (sigma, fixed_u, scale) = (c.sigma, c.fixed_u, c.scale);
    let rows: Vec<_> = c
        .rows
        .into_iter()
        .map(|r| (r.name, r.passes, r.scores, r.seconds))
        .collect();
    let frames: usize = test.truth.iter().map(|t| t.len()).sum();
    let input = rows[0].2;
    if args.json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|(n, p, s, t)| {
                json!({
                    "method": n,
                    "body_mpjpe_mm": s.body_mpjpe,
                    "body_pa_mpjpe_mm": s.body_pa_mpjpe,
                    "hand_mpjpe_mm": test.hands.then_some(s.hand_mpjpe),
                    "body_accel_mm_per_frame2": s.body_accel,
                    "hand_accel_mm_per_frame2": test.hands.then_some(s.hand_accel),
                    "body_mpjpe_change_percent": 100.0 * (s.body_mpjpe / input.body_mpjpe - 1.0),
                    "denoiser_passes_per_window": p,
                    "seconds_per_196_frames": t,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "test_set": source,
                "sequences": test.truth.len(),
                "frames": frames,
                "window": config.window,
                "parameters": model.parameters(),
                "gflop_per_pass": config.flops() / 1e9,
                "start_step": base_start,
                "input_error_autocorrelation": autocorrelation,
                "input_slow_error_mm": {
                    "sigma_4_frames": slow[0],
                    "sigma_16_frames": slow[1],
                    "constant_per_sequence": slow[2],
                },
                "gaussian_sigma_frames": sigma,
                "fixed_u": fixed_u,
                "paper_scale": scale,
                "methods": v,
            }))?
        );
    } else {
        println!(
            "test set: {source}; {} sequences, {frames} frames",
            test.truth.len()
        );
        println!(
            "{:<34} {:>9} {:>9} {:>9} {:>8} {:>10} {:>10} {:>7} {:>9}",
            "method",
            "body mm",
            "change",
            "PA mm",
            "hand mm",
            "accel",
            "hand accel",
            "passes",
            "s/196 fr"
        );
        for (n, p, s, t) in &rows {
            let hand = |v: f64| {
                if test.hands {
                    format!("{v:.1}")
                } else {
                    "–".into()
                }
            };
            println!(
                "{:<34} {:>9.1} {:>8.1}% {:>9.1} {:>8} {:>10.2} {:>10} {:>7} {:>9.2}",
                n,
                s.body_mpjpe,
                100.0 * (s.body_mpjpe / input.body_mpjpe - 1.0),
                s.body_pa_mpjpe,
                hand(s.hand_mpjpe),
                s.body_accel,
                hand(s.hand_accel),
                p.map_or("–".into(), |p| p.to_string()),
                t
            );
        }
        println!("accel: acceleration error, mm/frame²");
    }
    Ok(())
}
