//! `egomocap eval prior`: every refinement method on the simulated and the recorded benches.

use anyhow::Result;
use egomocap_nets::prior::data::{Corpus, CorpusSettings};
use egomocap_nets::prior::features::WholeBody;
use egomocap_nets::prior::simulate::{error_autocorrelation, slow_error};
use egomocap_nets::prior::{Mapping, RefineSettings, Sampler};
use egomocap_pipeline::bench::{
    passes, prediction_benches, run_bench, simulated_bench, SLOW_ERROR_SIGMAS,
};
use egomocap_pipeline::refine::{mapping_name, Method};
use serde_json::json;

use crate::args::{EvalPriorArgs, MappingArg};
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
    let observed: Vec<Vec<WholeBody>> = test.observed.iter().map(|o| o.poses.clone()).collect();
    let autocorrelation = error_autocorrelation(&observed, &test.truth);
    eprintln!("input error autocorrelation (lag 1 frame): {autocorrelation:.3}");
    // How much of the input's error no smoothing over time can reach (an oracle on the truth).
    let slow = SLOW_ERROR_SIGMAS.map(|sigma| slow_error(&observed, &test.truth, sigma) * 1000.0);
    eprintln!(
        "input body error left if its part faster than σ = 4 / 16 frames were removed exactly: \
         {:.1} / {:.1} mm; its constant part per sequence: {:.1} mm",
        slow[0], slow[1], slow[2]
    );
    // Every row says its own sampler and sample count; `--passes` and `--samples` do not apply.
    let base = RefineSettings {
        samples: 1,
        ..crate::load::prior_options(&args.refine).settings(Mapping::Code)
    };
    // Tune on the tuning bench: the baselines' σ and u, and (unless given) the scale of the
    // paper mapping; the prior's settings with the fast sampler.
    let fast = Sampler::Strided {
        passes: args.fast_passes,
        eta: args.refine.eta,
    };
    let tune_grid = |grid: &[f64], make: &dyn Fn(f64) -> Method, what: &str| -> f64 {
        let mut best = (f64::MAX, grid[0]);
        for &x in grid {
            let (s, _) = run_bench(Some(&model), &tune, make(x), &base);
            if s.body_mpjpe < best.0 {
                best = (s.body_mpjpe, x);
            }
        }
        eprintln!("{what} = {} (tuning MPJPE {:.1} mm)", best.1, best.0);
        best.1
    };
    let sigma = tune_grid(
        &[0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0],
        &Method::Gaussian,
        "Gaussian σ (frames)",
    );
    let fixed_u = tune_grid(
        &[0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3],
        &|u| Method::Prior(Mapping::Fixed { u }, fast),
        "fixed u",
    );
    let scale = match args.refine.scale {
        Some(s) => s,
        None => tune_grid(
            &[0.03, 0.05, 0.07, 0.1, 0.13, 0.17, 0.2, 0.3, 0.5],
            &|scale| Method::Prior(Mapping::Paper { scale }, fast),
            "paper-mapping scale",
        ),
    };
    let mapping = match args.refine.mapping {
        MappingArg::Paper => Mapping::Paper { scale },
        MappingArg::Code => Mapping::Code,
    };
    let mut methods: Vec<(String, Method)> = vec![
        ("input".into(), Method::Input),
        (format!("gaussian σ={sigma}"), Method::Gaussian(sigma)),
        (
            format!("fixed u={fixed_u}"),
            Method::Prior(Mapping::Fixed { u: fixed_u }, Sampler::Ancestral),
        ),
        (
            format!("diffusion ({})", mapping_name(mapping)),
            Method::Prior(mapping, Sampler::Ancestral),
        ),
        (
            format!(
                "diffusion fast ({} passes, η={})",
                args.fast_passes, args.refine.eta
            ),
            Method::Prior(mapping, fast),
        ),
    ];
    if mapping != (Mapping::Paper { scale: 0.05 }) {
        methods.push((
            "diffusion (paper, scale 0.05)".into(),
            Method::Prior(Mapping::Paper { scale: 0.05 }, Sampler::Ancestral),
        ));
    }
    if mapping != Mapping::Code {
        methods.push((
            "diffusion (code mapping)".into(),
            Method::Prior(Mapping::Code, Sampler::Ancestral),
        ));
    }
    if args.fast_only {
        methods.retain(|(_, m)| !matches!(m, Method::Prior(_, Sampler::Ancestral)));
    }
    // One sample per row, except the mean-of-K rows: `--mean-of` fast samples averaged, with
    // and without the uncertainty (K = 4 is `refine`'s default).
    let mut methods: Vec<(String, Method, usize)> =
        methods.into_iter().map(|(n, m)| (n, m, 1)).collect();
    if args.mean_of > 1 {
        let k = args.mean_of;
        let at = methods.len().min(5);
        methods.insert(
            at,
            (
                format!("fixed u={fixed_u}, fast, mean of {k}"),
                Method::Prior(Mapping::Fixed { u: fixed_u }, fast),
                k,
            ),
        );
        methods.insert(
            at + 1,
            (
                format!("diffusion fast, mean of {k}"),
                Method::Prior(mapping, fast),
                k,
            ),
        );
    }
    if model.net.is_conditioned() {
        // The conditioned prior's own ways: the observation through its input only, from
        // pure noise and from the start step; and its unconditional mode, as the rows above.
        let k = args.mean_of.max(1);
        let big_t = config.diffusion_steps;
        methods.push((
            format!("observed from T, no blend, fast, mean of {k}"),
            Method::Observed {
                start: big_t,
                sampler: fast,
            },
            k,
        ));
        methods.push((
            format!(
                "observed from step {}, no blend, fast, mean of {k}",
                base.start_step
            ),
            Method::Observed {
                start: base.start_step,
                sampler: fast,
            },
            k,
        ));
        methods.push((
            format!("unobserved (null condition), fast, mean of {k}"),
            Method::Unobserved(mapping, fast),
            k,
        ));
    }
    let mut rows = Vec::new();
    for (name, m, k) in &methods {
        eprintln!("running {name}");
        let s = RefineSettings {
            samples: *k,
            ..base.clone()
        };
        let (score, t) = run_bench(Some(&model), &test, *m, &s);
        let p = passes(*m, &base, config.diffusion_steps).map(|p| p * k);
        rows.push((name.clone(), p, score, t));
    }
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
                "start_step": base.start_step,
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
