//! Where a BVH clip's actor looks: the elevation of the head's forward direction (degrees,
//! negative = below the horizon) over the clip, and the torso's lean. This is how the held-out
//! CMU 131_02 walk was found to look at the floor (docs/synthetic-data.md, head look).
//!
//! `cargo run --release -p egomocap-skeleton --example head_pitch -- ../shared/data/mocap/cmu/*.bvh`

use egomocap_skeleton::mocap::body15::extract;
use egomocap_skeleton::mocap::bvh::{Bvh, BvhUnits};

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for path in std::env::args().skip(1) {
        let motion = Bvh::from_path(&path)?.to_motion(BvhUnits::Auto, &path);
        let track = extract(&motion)?;
        let mut gaze: Vec<f64> = track
            .head_forward
            .iter()
            .map(|v| v.y.clamp(-1.0, 1.0).asin().to_degrees())
            .collect();
        if gaze.is_empty() {
            println!("{path}: no frames");
            continue;
        }
        gaze.sort_by(f64::total_cmp);
        let lean = track
            .body
            .iter()
            .map(|b| {
                let up = (b[0] - (b[7] + b[11]) / 2.0).normalize();
                up.y.clamp(-1.0, 1.0).asin().to_degrees()
            })
            .sum::<f64>()
            / track.body.len() as f64;
        println!(
            "{path}: {} frames; head forward elevation p5 {:.1}°, median {:.1}°, p95 {:.1}°; \
             mean torso elevation (mid-hip → neck) {lean:.1}°",
            gaze.len(),
            percentile(&gaze, 0.05),
            percentile(&gaze, 0.5),
            percentile(&gaze, 0.95)
        );
    }
    Ok(())
}
