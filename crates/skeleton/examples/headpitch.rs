use egomocap_skeleton::mocap::body15::extract;
use egomocap_skeleton::mocap::bvh::{Bvh, BvhUnits};
fn main() {
    for f in std::env::args().skip(1) {
        let m = Bvh::from_path(&f).unwrap().to_motion(BvhUnits::Auto, &f);
        let t = extract(&m).unwrap();
        let n = t.head_forward.len();
        let mut el: Vec<f64> = t
            .head_forward
            .iter()
            .map(|v| v.y.asin().to_degrees())
            .collect();
        // torso lean: neck - pelvis direction elevation
        let lean: Vec<f64> = t
            .body
            .iter()
            .map(|b| {
                let p = (b[7] + b[11]) / 2.0;
                let d = (b[0] - p).normalize();
                d.y.asin().to_degrees()
            })
            .collect();
        let neckhead: Vec<f64> = t
            .body
            .iter()
            .zip(&t.head)
            .map(|(b, h)| {
                let d = (h - b[0]).normalize();
                d.y.asin().to_degrees()
            })
            .collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        println!("{f}: frames {n} head-forward elevation mean {:.1} ; torso elevation mean {:.1}; neck->head elevation {:.1}", mean(&el), mean(&lean), mean(&neckhead));
        el.sort_by(f64::total_cmp);
        println!(
            "  forward elevation p5 {:.1} p50 {:.1} p95 {:.1}",
            el[n / 20],
            el[n / 2],
            el[n * 19 / 20]
        );
    }
}
