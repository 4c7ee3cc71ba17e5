//! The motion a sequence plays: a mocap clip resampled, mirrored and windowed, or a
//! procedural action, with its subject, rig and fingers.

use egomocap_skeleton::mocap::body15::BodyTrack;
use egomocap_skeleton::Joint;
use rand::Rng;

use super::MotionMix;
use crate::hand::HandClip;
use crate::motion::{ego_sequence, EgoFrame, SequenceSetup};
use crate::procedural::{self, PropNeed, ACTIONS, FACE_ACTIONS, LEG_ACTIONS};

/// A named motion the generator can draw from.
#[derive(Debug, Clone)]
pub struct MotionSource {
    pub name: String,
    pub track: BodyTrack,
}

pub use egomocap_skeleton::mocap::body15::resample;

/// The track mirrored left ↔ right (world x negated, left and right joints swapped).
pub fn mirror(track: &BodyTrack) -> BodyTrack {
    let m = |p: &Joint| Joint::new(-p.x, p.y, p.z);
    BodyTrack {
        body: track
            .body
            .iter()
            .map(egomocap_skeleton::joints::mirror_body)
            .collect(),
        head: track.head.iter().map(m).collect(),
        head_forward: track.head_forward.iter().map(m).collect(),
        head_up: track.head_up.iter().map(m).collect(),
        palm_normal: track
            .palm_normal
            .iter()
            .map(|h| [m(&h[1]), m(&h[0])])
            .collect(),
        hand_axis: track
            .hand_axis
            .iter()
            .map(|h| [m(&h[1]), m(&h[0])])
            .collect(),
        ..track.clone()
    }
}

/// One sequence's motion as drawn by the generator: the clip window (or procedural action),
/// the subject and rig, and the frames seen from the head-mounted camera.
#[derive(Debug, Clone)]
pub struct SampledMotion {
    /// The world-frame track (resampled, maybe mirrored, windowed).
    pub track: BodyTrack,
    /// Props a procedural action needs (a seat, a desk).
    pub needs: Vec<PropNeed>,
    /// Motion source name (`procedural:<action>` for procedural actions).
    pub name: String,
    /// First frame of the window in the resampled clip.
    pub start: usize,
    /// Speed factor of the resampling.
    pub speed: f64,
    pub mirrored: bool,
    pub setup: SequenceSetup,
    /// Whole-body frames in the camera frame.
    pub frames: Vec<EgoFrame>,
}

/// Draws a sequence's motion: with probability `procedural` (or when there are no `sources`)
/// a procedural action, else source `index % sources.len()` at a random speed (0.8–1.25),
/// mirrored half of the time, a random window of up to `frames` frames; then a random subject,
/// rig and finger motion. The generator and the motion-prior data share it, so both see the
/// same distribution.
pub fn sample_motion<R: Rng>(
    rng: &mut R,
    sources: &[MotionSource],
    hand_clips: &[HandClip],
    index: usize,
    frames: usize,
    fps: f64,
    mix: MotionMix,
) -> SampledMotion {
    let procedural = mix.procedural;
    let use_procedural =
        sources.is_empty() || (procedural > 0.0 && rng.gen_bool(procedural.clamp(0.0, 1.0)));
    if use_procedural {
        sample_procedural(rng, hand_clips, frames, fps, mix)
    } else {
        sample_mocap(
            rng,
            &sources[index % sources.len()],
            hand_clips,
            frames,
            fps,
        )
    }
}

/// [`sample_motion`]'s procedural action: drawn from the pool `mix` chooses, mirrored half of
/// the time, then the subject, rig and finger motion.
fn sample_procedural<R: Rng>(
    rng: &mut R,
    hand_clips: &[HandClip],
    frames: usize,
    fps: f64,
    mix: MotionMix,
) -> SampledMotion {
    let legs = mix.leg_actions > 0.0 && rng.gen_bool(mix.leg_actions.clamp(0.0, 1.0));
    // Drawn only when asked for, so that sets without face actions keep their frames.
    let face = !legs && mix.face_actions > 0.0 && rng.gen_bool(mix.face_actions.clamp(0.0, 1.0));
    let pool: &[procedural::Action] = if legs {
        &LEG_ACTIONS
    } else if face {
        &FACE_ACTIONS
    } else {
        &ACTIONS
    };
    let action = pool[rng.gen_range(0..pool.len())];
    let draw = |rng: &mut R| {
        let m = procedural::generate(rng, action, frames, fps);
        let mirrored = rng.gen_bool(0.5);
        let track = if mirrored { mirror(&m.track) } else { m.track };
        let setup = SequenceSetup::sample(rng, track.body.len(), fps, hand_clips);
        let seq = ego_sequence(&track, &setup);
        (track, m.props, mirrored, setup, seq)
    };
    let (mut track, mut props, mut mirrored, mut setup, mut seq) = draw(rng);
    if action == procedural::Action::Face {
        // The action keeps its hands clear of the mean camera; a subject's size or a mount can
        // still bring one into the lens, so such a draw is replaced (from the same stream, so
        // the sequence still repeats with the seed).
        for _ in 0..16 {
            if nearest_hand_joint(&seq) >= LENS_CLEARANCE {
                break;
            }
            (track, props, mirrored, setup, seq) = draw(rng);
        }
    }
    SampledMotion {
        track,
        needs: props,
        name: format!("procedural:{}", action.name()),
        start: 0,
        speed: 1.0,
        mirrored,
        setup,
        frames: seq,
    }
}

/// [`sample_motion`]'s mocap clip: `source` at a random speed (0.8–1.25), mirrored half of the
/// time, a random window of up to `frames` frames, then the subject, rig and finger motion.
fn sample_mocap<R: Rng>(
    rng: &mut R,
    source: &MotionSource,
    hand_clips: &[HandClip],
    frames: usize,
    fps: f64,
) -> SampledMotion {
    let speed = rng.gen_range(0.8..1.25);
    let mut track = resample(&source.track, fps, speed);
    let mirrored = rng.gen_bool(0.5);
    if mirrored {
        track = mirror(&track);
    }
    let total = track.body.len();
    let n = frames.min(total);
    let start = rng.gen_range(0..=total - n);
    let window = BodyTrack {
        body: track.body[start..start + n].to_vec(),
        head: track.head[start..start + n].to_vec(),
        head_orientation: track.head_orientation[start..start + n].to_vec(),
        head_forward: track.head_forward[start..start + n].to_vec(),
        head_up: track.head_up[start..start + n].to_vec(),
        palm_normal: track.palm_normal[start..start + n].to_vec(),
        hand_axis: track.hand_axis[start..start + n].to_vec(),
        ..track.clone()
    };
    let setup = SequenceSetup::sample(rng, window.body.len(), fps, hand_clips);
    let seq = ego_sequence(&window, &setup);
    SampledMotion {
        track: window,
        needs: Vec::new(),
        name: source.name.clone(),
        start,
        speed,
        mirrored,
        setup,
        frames: seq,
    }
}

/// Closest (metres) a hand joint of a face action may come to the camera's optical centre:
/// a real lens would be inside the hand.
pub const LENS_CLEARANCE: f64 = 0.03;

/// The smallest distance (metres) of any hand joint from the camera's optical centre over
/// `frames` (camera frame).
pub fn nearest_hand_joint(frames: &[EgoFrame]) -> f64 {
    frames
        .iter()
        .flat_map(|f| f.left_hand.iter().chain(&f.right_hand))
        .map(|p| p.norm())
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::deepmimic;

    #[test]
    fn mirroring_twice_is_the_identity_and_resampling_keeps_duration() {
        let t = deepmimic("jog");
        let back = mirror(&mirror(&t));
        assert_eq!(back.body, t.body);
        let r = resample(&t, 60.0, 1.0);
        let (d0, d1) = (
            (t.body.len() - 1) as f64 / t.fps,
            (r.body.len() - 1) as f64 / 60.0,
        );
        assert!((d0 - d1).abs() <= 1.0 / 60.0, "{d0} vs {d1}");
        assert!((r.body[0][3] - t.body[0][3]).norm() < 1e-12);
    }
}
