//! `egomocap train prior`: the motion corpus and the training run.

use super::eval::paired_sequences;
use super::*;

/// Training and test motions: the clips named in `--test-clips` (and hand takes in
/// `--test-hands`) go to the test side only.
pub(super) struct Motions {
    pub(super) train: Vec<MotionSource>,
    pub(super) train_hands: Vec<HandClip>,
    pub(super) test: Vec<MotionSource>,
    pub(super) test_hands: Vec<HandClip>,
}

pub(super) fn hand_file_name(clip: &HandClip) -> String {
    let path = clip.source.split(" (").next().unwrap_or(&clip.source);
    Path::new(path)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

pub(super) fn motions(args: &MotionCorpusArgs) -> Result<Motions> {
    let corpus = match &args.corpus {
        Some(dir) => {
            use egomocap_data::corpus::Split;
            let corpus = egomocap_data::corpus::Corpus::read(dir)?;
            let train = egomocap_synth::dataset::corpus_sources(&corpus, Split::Train)
                .map_err(|e| bad_input!("{}: {e}", dir.display()))?;
            let test = egomocap_synth::dataset::corpus_clips(&corpus, Split::Test);
            Some((train, test))
        }
        None => None,
    };
    let all = match &corpus {
        Some(_) => Vec::new(),
        None => crate::commands::synth::load_sources(&args.motions)?,
    };
    let hand_paths = if args.hands.is_empty() {
        let d = PathBuf::from("../shared/data/hands/leap");
        if d.exists() {
            vec![d]
        } else {
            vec![]
        }
    } else {
        args.hands.clone()
    };
    let hands = crate::commands::synth::load_hand_clips(&hand_paths, args.leap_wrist.into())?;
    let (test, train): (Vec<_>, Vec<_>) = match corpus {
        Some((train, test)) => (test, train),
        None => all
            .into_iter()
            .partition(|s| args.test_clips.iter().any(|t| t == &s.name)),
    };
    let (test_hands, train_hands): (Vec<_>, Vec<_>) = hands
        .into_iter()
        .partition(|h| args.test_hands.contains(&hand_file_name(h)));
    if train.is_empty() {
        return Err(bad_input!(
            "every motion is a --test-clips clip; nothing is left to train on"
        ));
    }
    Ok(Motions {
        train,
        train_hands,
        test,
        test_hands,
    })
}

pub(super) fn names(s: &[MotionSource]) -> Vec<String> {
    s.iter().map(|m| m.name.clone()).collect()
}

pub(super) fn hand_names(h: &[HandClip]) -> Vec<String> {
    let mut v: Vec<String> = h.iter().map(hand_file_name).collect();
    v.dedup();
    v
}

pub fn train(args: &TrainPriorArgs) -> Result<()> {
    let config = PriorConfig::load(&args.preset).map_err(|e| bad_input!("{e}"))?;
    if args.init.is_some() && !config.conditioned {
        return Err(bad_input!(
            "--init grows a conditioned prior (--preset small-conditioned, or a configuration \
             with \"conditioned\": true) from an unconditional one; preset {} is not conditioned",
            args.preset
        ));
    }
    if let Some(init) = args.init.as_ref().filter(|p| !p.exists()) {
        return Err(bad_input!(
            "--init {}: no such prior (a model folder, or its model.safetensors)",
            init.display()
        ));
    }
    for (name, v) in [
        ("--null-share", args.null_share),
        ("--recorded-share", args.recorded_share),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(bad_input!("{name} must be in [0, 1], not {v}"));
        }
    }
    crate::commands::train::check_schedule(
        args.steps,
        args.batch,
        args.checkpoint_every,
        args.validate_every,
        args.lr,
    )?;
    let recorded = match args.recorded.as_slice() {
        [] => None,
        [poses, data] => {
            if !config.conditioned {
                return Err(bad_input!(
                    "--recorded trains a conditioned prior; preset {} is not conditioned",
                    args.preset
                ));
            }
            let (truth, observed, _) = paired_sequences(poses, data, config.fps)?;
            eprintln!(
                "{} recorded sequences ({} frames) from {}",
                truth.len(),
                truth.iter().map(|t| t.len()).sum::<usize>(),
                poses.display()
            );
            Some(RecordedCorpus {
                truth: Corpus {
                    names: vec![poses.display().to_string(); truth.len()],
                    sequences: truth,
                },
                observed,
            })
        }
        more => {
            return Err(bad_input!(
                "--recorded takes one pose file and its dataset, given once; got {} paths",
                more.len()
            ))
        }
    };
    let m = motions(&args.corpus)?;
    if m.test.is_empty() {
        return Err(bad_input!(
            "none of --test-clips {:?} is among the motions; the validation loss needs held-out clips",
            args.corpus.test_clips
        ));
    }
    let corpus = CorpusSettings {
        sequences: args.sequences,
        frames: args.frames,
        fps: config.fps,
        procedural: args.corpus.procedural,
        seed: args.seed,
    };
    let settings = PriorTrainSettings {
        steps: args.steps,
        batch: args.batch,
        lr: args.lr,
        warmup_steps: args.warmup.min(args.steps),
        final_lr_share: 0.01,
        seed: args.seed,
        checkpoint_every: args.checkpoint_every,
        validate_every: args.validate_every,
        validation_windows: args.val_windows,
        val_corpus: CorpusSettings {
            sequences: (args.sequences / 10).max(8),
            procedural: 0.0,
            seed: args.seed.wrapping_add(1000),
            ..corpus.clone()
        },
        corpus,
        motions: names(&m.train),
        val_motions: names(&m.test),
        hand_takes: hand_names(&m.train_hands),
        val_hand_takes: hand_names(&m.test_hands),
        conditioning: config.conditioned.then(|| ConditionTraining {
            null_share: args.null_share,
            recorded_share: if recorded.is_some() {
                args.recorded_share
            } else {
                0.0
            },
            recorded: args
                .recorded
                .iter()
                .map(|p| p.display().to_string())
                .collect(),
            ..ConditionTraining::default()
        }),
        init: args.init.as_ref().map(|p| p.display().to_string()),
    };
    let bar = crate::commands::train::step_bar(args.steps);
    let shown = crate::commands::train::Bar::with_unit(bar.clone(), "");
    let Some(progress) =
        crate::commands::train::StopAfter::new(&shown, args.stop_after, args.steps, &args.out)?
    else {
        return Ok(());
    };
    let end = train_prior_with(
        &config,
        &settings,
        &m.train,
        &m.train_hands,
        &m.test,
        &m.test_hands,
        recorded.as_ref(),
        &args.out,
        &progress,
    )
    .with_context(|| format!("training {}", args.out.display()))?;
    bar.finish();
    if let PriorTrainEnd::Stopped(step) = end {
        crate::commands::train::say_stopped(step);
        return Ok(());
    }
    let png = prior_loss_curve(&args.out, &args.out)?;
    eprintln!(
        "wrote {} and {}",
        args.out.join("model.safetensors").display(),
        png.display()
    );
    Ok(())
}

/// Draws `run`'s log as `out/loss.png` (training loss per step, validation loss dots).
pub fn prior_loss_curve(run: &Path, out: &Path) -> Result<PathBuf> {
    let log = read_prior_log(run)?;
    let train: Vec<(f64, f64)> = log
        .iter()
        .filter_map(|e| e.loss.map(|l| (e.step as f64, l)))
        .collect();
    let val: Vec<(f64, f64)> = log
        .iter()
        .filter_map(|e| e.val_loss.map(|l| (e.step as f64, l)))
        .collect();
    let png = out.join("loss.png");
    let text = crate::commands::train::LogKind::Prior.text();
    crate::io::write_png(
        &png,
        &crate::commands::train::loss_curve(&train, &val, 1e-3, text),
    )?;
    Ok(png)
}
