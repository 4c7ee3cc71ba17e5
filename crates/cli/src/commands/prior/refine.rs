//! `egomocap refine`: a pose file refined over time, resumable.

use super::*;
use egomocap_nets::prior::resample::{
    back_to_source, resample_observation, resampled_times, same_rate,
};

/// A 64-bit FNV-1a hash of `bytes`: whether a resumed run reads the same input file.
pub(super) fn content_hash(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// How a pose file is refined: the prior, the method with its settings, and the frame rates.
pub(crate) struct Refiner {
    model: Option<PriorModel>,
    method: Method,
    base: RefineSettings,
    /// The pose file's rate and the prior's, frames/s.
    pub(crate) fps: f64,
    pub(crate) prior_fps: f64,
    /// The file's rate as told or recorded (`None`: taken to be the prior's).
    pub(crate) known_fps: Option<f64>,
    /// σ in frames of the in-view probabilities' smoothing.
    in_view_sigma: f64,
}

impl Refiner {
    /// The refinement `method` with `options`, for frames at `fps` (else `poses`' own rate,
    /// else the prior's).
    pub(crate) fn new(
        method: RefineMethod,
        options: &RefineOptions,
        poses: &Poses,
        fps: Option<f64>,
        sigma: Option<f64>,
        fixed_u: Option<f64>,
        in_view_sigma: Option<f64>,
    ) -> Result<Refiner> {
        // The Gaussian baseline needs no prior, but takes its tuned σ from one when there is one.
        let model = match (method, &options.weights) {
            (RefineMethod::Gaussian, None) => PriorModel::shipped().ok(),
            _ => Some(load_prior(options)?),
        };
        let recommended = model.as_ref().and_then(|m| m.meta.recommended.clone());
        let prior_fps = model.as_ref().map_or(30.0, |m| m.meta.config.fps);
        // Told, else the file's own, else taken to be the prior's.
        let known_fps = fps.or(poses.fps.map(f64::from));
        let fps = known_fps.unwrap_or(prior_fps);
        if !(fps.is_finite() && fps > 0.0) {
            return Err(bad_input!("--fps {fps} must be a positive frame rate"));
        }
        // The default σ is a time (one frame of the prior's rate), so that it means the same at
        // any frame rate.
        let in_view_sigma = in_view_sigma.unwrap_or(fps / prior_fps);
        if !(in_view_sigma.is_finite() && in_view_sigma >= 0.0) {
            return Err(bad_input!("--in-view-sigma {in_view_sigma} must be ≥ 0"));
        }
        let method = match method {
            RefineMethod::Gaussian => {
                let sigma = sigma.unwrap_or(recommended.as_ref().map_or(2.0, |r| r.gaussian_sigma));
                if !(sigma.is_finite() && sigma >= 0.0) {
                    return Err(bad_input!("--sigma {sigma} must be ≥ 0"));
                }
                Method::Gaussian(sigma)
            }
            RefineMethod::Fixed => Method::Prior(
                Mapping::Fixed {
                    u: fixed_u.unwrap_or(recommended.as_ref().map_or(0.01, |r| r.fixed_u)),
                },
                Sampler::Ancestral,
            ),
            RefineMethod::Diffusion => Method::Prior(
                uncertainty_mapping(options, model.as_ref()),
                Sampler::Ancestral,
            ),
        };
        let base = settings(options, Mapping::Code);
        let method = match method {
            Method::Prior(m, _) => Method::Prior(m, base.sampler),
            other => other,
        };
        Ok(Refiner {
            model,
            method,
            base,
            fps,
            prior_fps,
            known_fps,
            in_view_sigma,
        })
    }

    /// Whether the frames are resampled to the prior's rate.
    pub(crate) fn resamples(&self) -> bool {
        !same_rate(self.fps, self.prior_fps)
    }

    /// `out`, a copy of `poses` ready for refinement ([`Refiner::output`]), with the frames
    /// `r` (sequence `i` of the file) refined.
    pub(crate) fn refine_sequence(
        &self,
        poses: &Poses,
        i: usize,
        r: std::ops::Range<usize>,
        out: &mut Poses,
    ) {
        let ob = observation(poses, r.clone());
        let s = RefineSettings {
            seed: self.base.seed.wrapping_add(i as u64),
            ..self.base.clone()
        };
        let model = self.model.as_ref();
        let refined = if self.resamples() {
            let at = resampled_times(r.len(), self.fps, self.prior_fps);
            let at_prior = run_method(model, &resample_observation(&ob, &at), self.method, &s);
            back_to_source(&at_prior, &at, r.len())
        } else {
            run_method(model, &ob, self.method, &s)
        };
        for (k, f) in r.clone().enumerate() {
            for (j, p) in refined[k].iter().take(15).enumerate() {
                for (c, v) in p.iter().enumerate() {
                    out.body[[f, j, c]] = *v;
                }
            }
            for (first, h) in [(LEFT, &mut out.left_hand), (RIGHT, &mut out.right_hand)] {
                if let Some(h) = h {
                    for q in 0..21 {
                        for c in 0..3 {
                            h[[f, q, c]] = refined[k][first + q][c];
                        }
                    }
                }
            }
        }
        for (flags, smoothed) in [
            (&poses.left_hand_in_view, &mut out.left_hand_in_view),
            (&poses.right_hand_in_view, &mut out.right_hand_in_view),
        ] {
            if let (Some(flags), Some(smoothed)) = (flags, smoothed) {
                let series = flags.slice(ndarray::s![r.clone()]).to_vec();
                let s = gaussian_smooth_series(&series, self.in_view_sigma);
                smoothed
                    .slice_mut(ndarray::s![r.clone()])
                    .assign(&ndarray::Array1::from(s));
            }
        }
    }

    /// The copy of `poses` that [`Refiner::refine_sequence`] refines in place: the network's
    /// estimate kept as `body_input`.
    pub(crate) fn output(&self, poses: &Poses) -> Poses {
        let mut out = poses.clone();
        // A refined file refined again keeps the network's estimate as its input.
        out.body_input = Some(
            poses
                .body_input
                .clone()
                .unwrap_or_else(|| poses.body.clone()),
        );
        // The refined body no longer matches the heatmap's pixels.
        out.body_uv = None;
        out.fps = self.known_fps.map(|f| f as f32);
        out
    }

    /// Every sequence of `poses` ([`Poses::sequences`]) refined.
    pub(crate) fn refine_all(&self, poses: &Poses) -> Poses {
        let mut out = self.output(poses);
        for (i, r) in poses.sequences().into_iter().enumerate() {
            self.refine_sequence(poses, i, r, &mut out);
        }
        out
    }
}

pub fn refine_file(args: &RefineArgs) -> Result<()> {
    let poses = Poses::read(&args.input).map_err(|e| bad_input!("{e}"))?;
    let refiner = Refiner::new(
        args.method,
        &args.refine,
        &poses,
        args.fps,
        args.sigma,
        args.fixed_u,
        args.in_view_sigma,
    )?;
    let (fps, prior_fps, resample) = (refiner.fps, refiner.prior_fps, refiner.resamples());
    let in_view_sigma = refiner.in_view_sigma;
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
        in_view_sigma
    );
    let mut partial = crate::commands::partial::PartialPoses::open(&args.out, key)?;
    let bar = indicatif::ProgressBar::new(poses.frames() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} frames (eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_position(partial.frames_done() as u64);
    let clock = Instant::now();
    let mut out = refiner.output(&poses);
    for (i, r) in seqs.iter().enumerate() {
        if r.end <= partial.frames_done() {
            continue;
        }
        refiner.refine_sequence(&poses, i, r.clone(), &mut out);
        partial.push(Some(out.slice(r.clone())), r.end, Vec::new())?;
        bar.set_position(r.end as u64);
        if args.stop_after.is_some_and(|n| r.end as u64 >= n) && r.end < poses.frames() {
            bar.finish_and_clear();
            return partial.stop();
        }
    }
    bar.finish_and_clear();
    let (out, _) = partial.finish(None)?;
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
            crate::commands::count(seqs.len(), "sequence"),
            moved * 1000.0,
            args.out.display()
        );
    }
    Ok(())
}
