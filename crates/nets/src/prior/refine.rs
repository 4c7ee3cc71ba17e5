//! Uncertainty-aware refinement with the motion prior (the paper's Eq. 6–7, reference-method
//! §5.6): at each denoising step the predicted x̂₀ is pulled towards the observation,
//! x̂₀ ← x̂₀ + w (x_obs − x̂₀) with w = sigmoid(k (t − T u)) per dimension, then the sampler
//! steps. Trusted joints (small u) keep w ≈ 1 until the last steps; untrusted ones let the
//! prior take over early. Any sequence length: overlapping windows, blended where they meet.
//! The baselines share the interface: Gaussian smoothing over time, and the same refinement
//! with one u for every joint.

use burn::tensor::activation::sigmoid;
use burn::tensor::{Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::data::window_of;
use super::denoiser::push_observation_row;
use super::features::{Normalisation, Representation, WholeBody, LEFT, RIGHT, WHOLE};
use super::model::PriorModel;

/// How the denoising steps are taken.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampler {
    /// Every step from the start step down to 0 with the DDPM posterior (the original).
    Ancestral,
    /// `passes` evenly spaced steps with DDIM updates. `eta` scales the fresh noise of each
    /// step: 0 is deterministic DDIM, 1 gives each jump the variance of the DDPM posterior
    /// over the skipped steps. η = 1 is the default: measured on the held-out bench
    /// (docs/motion-prior.md), deterministic jumps lost 3 % MPJPE against the full sampler,
    /// stochastic ones 0.2 %.
    Strided { passes: usize, eta: f64 },
}

/// Where the sampler starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Init {
    /// Pure N(0, I), as the original (§9.4); the observation only enters through the blend.
    Noise,
    /// The observation noised to the start step, q(x_t | x_obs).
    Observation,
}

/// How per-joint uncertainties U ∈ [0, 1] become the blend's u.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mapping {
    /// The paper: u = scale · U (its formula u = 0.05 (1 − HM) with HM ∈ [0, 1]: scale 0.05).
    Paper { scale: f64 },
    /// The public code (§5.3): confidence c = 1 − U, u = 0.005 (1 − c / max c) with the
    /// maximum over the window, separately for the body and each hand.
    Code,
    /// The no-uncertainty baseline: one u for every joint.
    Fixed { u: f64 },
}

/// Refinement settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefineSettings {
    /// First denoising step (the original: 100, i.e. t = 99 down to 0).
    pub start_step: usize,
    /// Sigmoid slope k (the original: 0.1).
    pub k: f64,
    pub sampler: Sampler,
    pub init: Init,
    pub mapping: Mapping,
    pub seed: u64,
    /// Windows per denoiser pass.
    pub batch: usize,
    /// Independent samples per window, averaged (1 = the original). The sampler's output is
    /// one draw from the prior's posterior; their mean estimates the posterior mean, which has
    /// the lower expected joint error, and averages out the per-frame sampling noise.
    #[serde(default = "one")]
    pub samples: usize,
    /// Whether x̂₀ is pulled towards the observation at each step (Eq. 6–7). Off, only a
    /// conditioned prior sees the observation, through its input.
    #[serde(default = "yes")]
    pub blend: bool,
    /// Whether a conditioned prior is given the observation (off: it samples as the
    /// unconditional prior it also is). Unconditional priors ignore it.
    #[serde(default = "yes")]
    pub observe: bool,
}

fn one() -> usize {
    1
}

fn yes() -> bool {
    true
}

impl Default for RefineSettings {
    fn default() -> Self {
        RefineSettings {
            start_step: 100,
            k: 0.1,
            sampler: Sampler::Ancestral,
            init: Init::Observation,
            mapping: Mapping::Paper { scale: 0.05 },
            seed: 0,
            batch: 8,
            samples: 1,
            blend: true,
            observe: true,
        }
    }
}

impl RefineSettings {
    /// egomocap's recommended settings: the mean of 4 stochastic 20-pass samples (80 denoiser
    /// passes per window instead of the original's 100). On the held-out bench it refines
    /// better than the original sampler (docs/motion-prior.md); [`Default`] is the original.
    pub fn recommended() -> Self {
        RefineSettings {
            sampler: Sampler::Strided {
                passes: 20,
                eta: 1.0,
            },
            samples: 4,
            ..Self::default()
        }
    }
}

/// What the refiner sees of one sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Per frame, camera frame, metres. When `hands_missing`, the hand rows are ignored.
    pub poses: Vec<WholeBody>,
    /// Per frame and joint, in [0, 1] (0 = trust fully).
    pub uncertainty: Vec<[f32; WHOLE]>,
    /// No hand estimates: the prior fills the hands in from the body alone.
    pub hands_missing: bool,
}

/// Window starts covering `n` frames with windows of `len` overlapping by about half; the last
/// window ends at the last frame. One start (0) when `n ≤ len`.
pub fn window_starts(n: usize, len: usize) -> Vec<usize> {
    if n <= len {
        return vec![0];
    }
    let stride = (len / 2).max(1);
    let mut s: Vec<usize> = (0..=n - len).step_by(stride).collect();
    if *s.last().expect("n > len") != n - len {
        s.push(n - len);
    }
    s
}

/// Blend weight of frame `i` of a window of `len`: a triangle, highest in the middle, so that
/// each frame leans on the window that sees most context around it.
fn blend_weight(i: usize, len: usize) -> f32 {
    (i + 1).min(len - i) as f32
}

/// Standard normal numbers (Box–Muller) from `rng`.
fn normals(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
        let u2: f64 = rng.gen();
        let r = (-2.0 * u1.ln()).sqrt();
        let a = std::f64::consts::TAU * u2;
        out.push((r * a.cos()) as f32);
        out.push((r * a.sin()) as f32);
    }
    out.truncate(n);
    out
}

/// Per-dimension u of a window (`len × dims`).
fn window_u(model: &PriorModel, unc: &[[f32; WHOLE]], mapping: Mapping) -> Vec<f32> {
    let repr = model.meta.config.representation;
    let groups = [(0, LEFT), (LEFT, RIGHT), (RIGHT, WHOLE)];
    let mut max_conf = [0f32; 3];
    if mapping == Mapping::Code {
        for u in unc {
            for (g, &(a, b)) in groups.iter().enumerate() {
                for v in &u[a..b] {
                    max_conf[g] = max_conf[g].max(1.0 - v);
                }
            }
        }
    }
    let mut out = Vec::with_capacity(unc.len() * repr.dims());
    for u in unc {
        let mut per_joint = [0f32; WHOLE];
        for (j, p) in per_joint.iter_mut().enumerate() {
            let v = u[j].clamp(0.0, 1.0);
            *p = match mapping {
                Mapping::Paper { scale } => (scale as f32) * v,
                Mapping::Fixed { u } => u as f32,
                Mapping::Code => {
                    let g = groups
                        .iter()
                        .position(|&(a, b)| j >= a && j < b)
                        .expect("57");
                    let m = max_conf[g];
                    if m > 0.0 {
                        0.005 * (1.0 - (1.0 - v) / m)
                    } else {
                        0.005
                    }
                }
            };
        }
        out.extend(repr.per_dimension(&per_joint));
    }
    out
}

/// Runs the sampler on a batch of windows: `obs` and `u` are `(B, L, F)` row-major
/// (normalised features, per-dimension u), `cond` the conditioned denoiser's observation
/// rows `(B, L, condition_dims)`; returns x̂₀ at t = 0, `(B, L, F)`.
fn sample_windows(
    model: &PriorModel,
    obs: Vec<f32>,
    u: Vec<f32>,
    cond: Option<Vec<f32>>,
    rngs: &mut [ChaCha8Rng],
    s: &RefineSettings,
) -> Vec<f32> {
    let c = &model.meta.config;
    let (l, f) = (c.window, c.representation.dims());
    let b = rngs.len();
    let dev = &model.device;
    let sch = &model.schedule;
    let big_t = c.diffusion_steps as f64;
    let start = s.start_step.clamp(1, c.diffusion_steps);
    let tensor = |v: Vec<f32>| Tensor::<3>::from_data(TensorData::new(v, [b, l, f]), dev);
    let noise =
        |rngs: &mut [ChaCha8Rng]| tensor(rngs.iter_mut().flat_map(|r| normals(r, l * f)).collect());
    let obs = tensor(obs);
    let u = tensor(u);
    let cond =
        cond.map(|v| Tensor::<3>::from_data(TensorData::new(v, [b, l, c.condition_dims()]), dev));
    let first = start - 1;
    let mut x = match s.init {
        Init::Noise => noise(rngs),
        Init::Observation => {
            let ab = f64::from(sch.alpha_bar[first]);
            obs.clone().mul_scalar(ab.sqrt()) + noise(rngs).mul_scalar((1.0 - ab).sqrt())
        }
    };
    let steps: Vec<usize> = match s.sampler {
        Sampler::Ancestral => (0..start).rev().collect(),
        Sampler::Strided { passes, .. } => {
            let p = passes.clamp(1, start);
            if p == 1 {
                vec![first]
            } else {
                let mut v: Vec<usize> = (0..p)
                    .map(|i| {
                        ((first as f64) * (p - 1 - i) as f64 / (p - 1) as f64).round() as usize
                    })
                    .collect();
                v.dedup();
                v
            }
        }
    };
    for (i, &t) in steps.iter().enumerate() {
        let out = model
            .net
            .forward_observed(x.clone(), &vec![t; b], cond.clone());
        let ab = vec![sch.alpha_bar[t]; b];
        let x0 = match (&cond, c.anchored) {
            // The observed features are the anchor (`obs` holds them, normalised).
            (Some(_), true) => c.prediction.x0_anchored(out, x.clone(), &ab, obs.clone()),
            _ => c.prediction.x0(out, x.clone(), &ab),
        };
        let x0 = if s.blend {
            let w = sigmoid(
                u.clone()
                    .mul_scalar(-s.k * big_t)
                    .add_scalar(s.k * t as f64),
            );
            x0.clone() + (obs.clone() - x0) * w
        } else {
            x0
        };
        x = match s.sampler {
            Sampler::Ancestral => {
                let mean =
                    x0.mul_scalar(f64::from(sch.coef1[t])) + x.mul_scalar(f64::from(sch.coef2[t]));
                if t > 0 {
                    mean + noise(rngs).mul_scalar(f64::from(sch.sigma[t]))
                } else {
                    mean
                }
            }
            Sampler::Strided { eta, .. } => match steps.get(i + 1) {
                Some(&next) => {
                    let (a, an) = (f64::from(sch.alpha_bar[t]), f64::from(sch.alpha_bar[next]));
                    let eps = (x - x0.clone().mul_scalar(a.sqrt())).div_scalar((1.0 - a).sqrt());
                    let var = ddim_variance(a, an, eta);
                    let mean = x0.mul_scalar(an.sqrt()) + eps.mul_scalar((1.0 - an - var).sqrt());
                    if var > 0.0 {
                        mean + noise(rngs).mul_scalar(var.sqrt())
                    } else {
                        mean
                    }
                }
                None => x0,
            },
        };
    }
    x.into_data().try_to_vec::<f32>().expect("f32 samples")
}

/// Variance of the fresh noise of a DDIM jump from ᾱ = `a` to ᾱ' = `an` (Song et al. 2021,
/// Eq. 16): σ² = η² (1−ᾱ')/(1−ᾱ) (1 − ᾱ/ᾱ'), at most 1 − ᾱ'.
fn ddim_variance(a: f64, an: f64, eta: f64) -> f64 {
    (eta * eta * (1.0 - an) / (1.0 - a) * (1.0 - a / an)).clamp(0.0, 1.0 - an)
}

/// Noise streams reserved per sample: sample k of window w draws from stream
/// `w + 1 + k · SAMPLE_STREAMS`.
const SAMPLE_STREAMS: u64 = 1 << 32;

/// Per frame of a sequence, normalised features and per-joint uncertainties.
pub type ObservedFeatures = (Vec<Vec<f32>>, Vec<[f32; WHOLE]>);

/// What the refiner (and a conditioned prior in training) sees of an observation: per frame
/// the normalised features and the per-joint uncertainties. Without hand estimates the hands
/// are the mean hand (relative features 0) at the body's wrists, with U = 1.
pub fn observed_features(
    ob: &Observation,
    repr: Representation,
    norm: &Normalisation,
) -> ObservedFeatures {
    let (ls, rs) = repr.hand_starts();
    let mut unc = ob.uncertainty.clone();
    if ob.hands_missing {
        for u in unc.iter_mut() {
            u[LEFT + 1..].iter_mut().for_each(|v| *v = 1.0);
            u[LEFT] = u[6];
            u[RIGHT] = u[3];
        }
    }
    let feats = ob
        .poses
        .iter()
        .map(|p| {
            let mut v = repr.encode(p);
            norm.apply(&mut v);
            if ob.hands_missing {
                // The mean hand, relative to its wrist.
                v[ls..ls + 60].iter_mut().for_each(|x| *x = 0.0);
                v[rs..rs + 60].iter_mut().for_each(|x| *x = 0.0);
            }
            v
        })
        .collect();
    (feats, unc)
}

/// Refines one sequence with the prior.
pub fn refine(model: &PriorModel, ob: &Observation, s: &RefineSettings) -> Vec<WholeBody> {
    let n = ob.poses.len();
    if n == 0 {
        return vec![];
    }
    let c = &model.meta.config;
    let (l, f) = (c.window, c.representation.dims());
    let repr = c.representation;
    let norm = &model.meta.normalisation;
    let (feats, unc) = observed_features(ob, repr, norm);
    let starts = window_starts(n, l);
    // One job per (window, sample); its noise stream depends on those two alone, so the result
    // does not depend on the batching, and sample 0 of window w uses stream w + 1 as before.
    let jobs: Vec<(usize, u64)> = (0..s.samples.max(1))
        .flat_map(|k| {
            starts
                .iter()
                .enumerate()
                .map(move |(w, &st)| (st, w as u64 + 1 + k as u64 * SAMPLE_STREAMS))
        })
        .collect();
    let conditioned = model.net.is_conditioned() && s.observe;
    let mut acc = vec![0f32; n * f];
    let mut wsum = vec![0f32; n];
    for chunk in jobs.chunks(s.batch.max(1)) {
        let mut obs = Vec::with_capacity(chunk.len() * l * f);
        let mut u = Vec::with_capacity(chunk.len() * l * f);
        let mut rngs = Vec::with_capacity(chunk.len());
        let mut cond = conditioned.then(Vec::new);
        for &(st, stream) in chunk {
            let unc_w = window_of(&unc, st, l);
            for (fr, un) in window_of(&feats, st, l).into_iter().zip(&unc_w) {
                if let Some(c) = cond.as_mut() {
                    push_observation_row(c, &fr, un);
                }
                obs.extend(fr);
            }
            u.extend(window_u(model, &unc_w, s.mapping));
            let mut r = ChaCha8Rng::seed_from_u64(s.seed);
            r.set_stream(stream);
            rngs.push(r);
        }
        let out = sample_windows(model, obs, u, cond, &mut rngs, s);
        for (k, &(st, _)) in chunk.iter().enumerate() {
            for i in 0..l {
                let frame = st + i;
                if frame >= n {
                    break;
                }
                let w = blend_weight(i, l);
                let src = &out[(k * l + i) * f..(k * l + i + 1) * f];
                for (a, v) in acc[frame * f..(frame + 1) * f].iter_mut().zip(src) {
                    *a += w * v;
                }
                wsum[frame] += w;
            }
        }
    }
    (0..n)
        .map(|i| {
            let mut v: Vec<f32> = acc[i * f..(i + 1) * f]
                .iter()
                .map(|a| a / wsum[i])
                .collect();
            norm.invert(&mut v);
            repr.decode(&v)
        })
        .collect()
}

/// Gaussian smoothing over time of every joint coordinate, σ in frames; near the ends the
/// kernel is renormalised over the frames that exist. σ = 0 returns the input.
pub fn gaussian_smooth(poses: &[WholeBody], sigma: f64) -> Vec<WholeBody> {
    if sigma <= 0.0 || poses.is_empty() {
        return poses.to_vec();
    }
    let mut out = poses.to_vec();
    for j in 0..WHOLE {
        for c in 0..3 {
            let series: Vec<f32> = poses.iter().map(|p| p[j][c]).collect();
            for (o, v) in out.iter_mut().zip(gaussian_smooth_series(&series, sigma)) {
                o[j][c] = v;
            }
        }
    }
    out
}

/// Gaussian smoothing of one series over time (e.g. a hand's in-view probability), σ in
/// frames, the kernel renormalised near the ends; σ = 0 returns the input.
pub fn gaussian_smooth_series(x: &[f32], sigma: f64) -> Vec<f32> {
    if sigma <= 0.0 {
        return x.to_vec();
    }
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-r..=r)
        .map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let n = x.len() as isize;
    (0..n)
        .map(|i| {
            let (mut acc, mut wsum) = (0.0, 0.0);
            for d in -r..=r {
                let k = i + d;
                if (0..n).contains(&k) {
                    let w = kernel[(d + r) as usize];
                    wsum += w;
                    acc += w * f64::from(x[k as usize]);
                }
            }
            (acc / wsum) as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prior::denoiser::PriorConfig;
    use crate::prior::features::Representation;

    #[test]
    fn windows_cover_every_frame_and_end_at_the_last() {
        assert_eq!(window_starts(5, 8), vec![0]);
        assert_eq!(window_starts(8, 8), vec![0]);
        assert_eq!(window_starts(20, 8), vec![0, 4, 8, 12]);
        assert_eq!(window_starts(21, 8), vec![0, 4, 8, 12, 13]);
        for n in 1..60 {
            let s = window_starts(n, 8);
            let mut covered = vec![false; n];
            for st in &s {
                for c in covered.iter_mut().skip(*st).take(8) {
                    *c = true;
                }
            }
            assert!(covered.iter().all(|c| *c), "{n}");
        }
    }

    #[test]
    fn a_series_is_smoothed_with_the_kernel_renormalised_at_its_ends() {
        let x = [0.0, 0.0, 1.0, 0.0, 0.0];
        let y = gaussian_smooth_series(&x, 1.0);
        // Worked by hand: the centre keeps 1 / (1 + 2e^-1/2 + 2e^-2) (the ±3 taps fall off
        // the ends), the first frame e^-2 / (1 + e^-1/2 + e^-2 + e^-9/2).
        assert!((y[2] - 0.402_619).abs() < 1e-5, "{y:?}");
        assert!((y[0] - 0.077_203).abs() < 1e-5, "{y:?}");
        assert!((y[1] - y[3]).abs() < 1e-7 && (y[0] - y[4]).abs() < 1e-7);
        assert_eq!(gaussian_smooth_series(&x, 0.0), x);
        assert!(gaussian_smooth_series(&[], 1.0).is_empty());
    }

    #[test]
    fn gaussian_smoothing_keeps_lines_and_flattens_spikes() {
        let mut poses = vec![[[0f32; 3]; WHOLE]; 21];
        for (i, p) in poses.iter_mut().enumerate() {
            p[0] = [i as f32, 0.0, 0.0];
        }
        poses[10][1] = [0.0, 1.0, 0.0];
        let s = gaussian_smooth(&poses, 2.0);
        // A line stays a line away from the ends (symmetric kernel).
        for (i, p) in s.iter().enumerate().take(15).skip(6) {
            assert!((p[0][0] - i as f32).abs() < 1e-4);
        }
        // The spike of height 1 becomes the kernel's centre weight, 1 / (√(2π) σ) ≈ 0.1995.
        assert!((s[10][1][1] - 0.19947).abs() < 2e-3, "{}", s[10][1][1]);
        assert_eq!(gaussian_smooth(&poses, 0.0), poses);
    }

    fn tiny_model() -> PriorModel {
        PriorModel::untrained(PriorConfig::preset("tiny").unwrap(), 0.1)
    }

    fn observation(n: usize) -> Observation {
        let mut p = [[0f32; 3]; WHOLE];
        for (j, q) in p.iter_mut().enumerate() {
            *q = [0.01 * j as f32, 0.3, 0.5];
        }
        p[LEFT] = p[6];
        p[RIGHT] = p[3];
        Observation {
            poses: vec![p; n],
            uncertainty: vec![[0.0; WHOLE]; n],
            hands_missing: false,
        }
    }

    /// With w = 1 at every step (u = 0, k large) x̂₀ is the observation throughout: the
    /// output is the observation, whatever the untrained network says, for any length.
    #[test]
    fn full_trust_returns_the_observation() {
        let model = tiny_model();
        for n in [1, 5, 8, 19] {
            let ob = observation(n);
            for sampler in [
                Sampler::Ancestral,
                Sampler::Strided {
                    passes: 5,
                    eta: 1.0,
                },
            ] {
                let s = RefineSettings {
                    k: 50.0,
                    // u < 0 keeps w = 1 even at t = 0 (u = 0 would give w(0) = ½).
                    mapping: Mapping::Fixed { u: -0.01 },
                    sampler,
                    start_step: 20,
                    ..RefineSettings::default()
                };
                let out = refine(&model, &ob, &s);
                assert_eq!(out.len(), n);
                let tol = if sampler == Sampler::Ancestral {
                    2e-3
                } else {
                    1e-4
                };
                for (a, b) in out.iter().zip(&ob.poses) {
                    for j in 0..WHOLE {
                        for c in 0..3 {
                            // Ancestral: the last step scales x̂₀ by coef1[0] = 0.99947.
                            assert!((a[j][c] - b[j][c]).abs() < tol, "{sampler:?} {n}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_one_step_stochastic_jump_has_the_ddpm_posterior_variance() {
        // η = 1 over a single step must give the posterior σ_t of the schedule (its own
        // formula, β_t (1 − ᾱ_{t−1}) / (1 − ᾱ_t), tested against the reference table).
        let sch = crate::prior::schedule::Schedule::cosine(1000);
        for t in [1usize, 10, 99, 500] {
            let (a, an) = (f64::from(sch.alpha_bar[t]), f64::from(sch.alpha_bar[t - 1]));
            let var = ddim_variance(a, an, 1.0);
            let want = f64::from(sch.sigma[t]).powi(2);
            // The schedule is stored in f32: agreement to 0.1 %.
            assert!((var - want).abs() <= 1e-3 * want, "t {t}: {var} vs {want}");
            assert_eq!(ddim_variance(a, an, 0.0), 0.0);
        }
    }

    #[test]
    fn same_seed_same_output_other_seed_other_output() {
        let model = tiny_model();
        let ob = observation(12);
        let s = RefineSettings {
            mapping: Mapping::Fixed { u: 0.05 },
            start_step: 10,
            ..RefineSettings::default()
        };
        let a = refine(&model, &ob, &s);
        let b = refine(&model, &ob, &s);
        assert_eq!(a, b);
        let c = refine(
            &model,
            &ob,
            &RefineSettings {
                seed: 1,
                ..s.clone()
            },
        );
        assert_ne!(a, c);
        // Batching windows differently does not change the result.
        let d = refine(
            &model,
            &ob,
            &RefineSettings {
                batch: 1,
                ..s.clone()
            },
        );
        assert_eq!(a, d);
        // K samples: also batching-independent, and different from one sample.
        let k2 = RefineSettings {
            samples: 2,
            ..s.clone()
        };
        let e = refine(&model, &ob, &k2);
        assert_ne!(a, e);
        assert_eq!(e, refine(&model, &ob, &RefineSettings { batch: 3, ..k2 }));
    }

    #[test]
    fn the_mean_of_samples_is_the_mean_of_the_samples() {
        // Samples are independent draws: the mean of 4 has about a quarter of the variance of
        // one draw across seeds.
        let model = tiny_model();
        let ob = observation(12);
        let s = RefineSettings {
            mapping: Mapping::Fixed { u: 0.05 },
            start_step: 10,
            ..RefineSettings::default()
        };
        let flat = |v: &[WholeBody]| -> Vec<f64> {
            v.iter()
                .flat_map(|p| p.iter().flat_map(|j| j.iter().map(|x| f64::from(*x))))
                .collect()
        };
        let draws: Vec<Vec<f64>> = (0..6)
            .map(|seed| flat(&refine(&model, &ob, &RefineSettings { seed, ..s.clone() })))
            .collect();
        let means: Vec<Vec<f64>> = (0..6)
            .map(|seed| {
                flat(&refine(
                    &model,
                    &ob,
                    &RefineSettings {
                        seed: 100 + seed,
                        samples: 4,
                        ..s.clone()
                    },
                ))
            })
            .collect();
        let spread = |set: &[Vec<f64>]| -> f64 {
            let n = set[0].len();
            let mean: Vec<f64> = (0..n)
                .map(|i| set.iter().map(|v| v[i]).sum::<f64>() / set.len() as f64)
                .collect();
            set.iter()
                .map(|v| {
                    v.iter()
                        .zip(&mean)
                        .map(|(a, b)| (a - b).powi(2))
                        .sum::<f64>()
                })
                .sum::<f64>()
                / set.len() as f64
        };
        let (one, four) = (spread(&draws), spread(&means));
        assert!(
            four < 0.5 * one,
            "variance of 1-sample draws {one}, of 4-sample means {four}"
        );
    }

    #[test]
    fn the_code_mapping_is_the_originals() {
        let model = tiny_model();
        let mut unc = vec![[0.5f32; WHOLE]; 2];
        unc[1][0] = 0.0; // the body's most confident joint in the window: c = 1
        let u = window_u(&model, &unc, Mapping::Code);
        // Frame 1, neck: c / max c = 1 → u = 0.
        let f = model.meta.config.representation.dims();
        assert!(u[f].abs() < 1e-9);
        // Frame 0, neck: c = 0.5 → u = 0.005 · 0.5.
        assert!((u[0] - 0.0025).abs() < 1e-7);
        // Hands: every joint has c = 0.5 = the max → u = 0 (the original: hands always 0).
        assert!(u[48].abs() < 1e-9);
        let u = window_u(&model, &unc, Mapping::Paper { scale: 0.05 });
        assert!((u[0] - 0.025).abs() < 1e-7 && u[f].abs() < 1e-9);
        let _ = Representation::EgoCamera;
    }
}
