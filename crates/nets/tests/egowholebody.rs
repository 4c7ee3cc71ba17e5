//! `train body --data egowholebody:ROOT`: EgoWholeBody's training labels as a training source,
//! on the fixture scripts/make-benchmark-fixtures.py writes (crates/data/tests/fixtures/benchmark/
//! egowholebody_train: the new nested label format, two entries without their image). The
//! expected frames, skips and joints are the script's, computed in numpy by joint name.

use std::path::{Path, PathBuf};

use egomocap_geometry::{FisheyeCamera, OcamCalib};
use egomocap_nets::config::BodyNetConfig;
use egomocap_nets::data::{load_batch, Tokeniser};
use egomocap_nets::source::{open_sources, DataSource, EgoWholeBody, TrainingSource};
use egomocap_skeleton::Joint;
use serde_json::Value;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/tests/fixtures/benchmark")
}

fn expected() -> Value {
    let text = std::fs::read_to_string(fixtures().join("expected.json")).unwrap();
    serde_json::from_str::<Value>(&text).unwrap()["egowholebody-train"].clone()
}

/// The fixture in `to`, its (empty) images replaced by 256² pictures the loader can read.
fn with_pictures(to: &Path) {
    let from = fixtures().join("egowholebody_train");
    std::fs::create_dir_all(to).unwrap();
    std::fs::copy(
        from.join("renderpeople_mixamo_labels.pkl"),
        to.join("renderpeople_mixamo_labels.pkl"),
    )
    .unwrap();
    for f in expected()["frames"].as_array().unwrap() {
        let rel = f["image"]
            .as_str()
            .unwrap()
            .strip_prefix("egowholebody_train/")
            .unwrap();
        let path = to.join(rel);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        image::RgbImage::from_pixel(256, 256, image::Rgb([90, 120, 150]))
            .save_with_format(&path, image::ImageFormat::Jpeg)
            .unwrap();
    }
}

#[test]
fn a_batch_of_egowholebody_has_the_labelled_joints_and_skips_the_missing_images() {
    let want = expected();
    let tmp = tempfile::tempdir().unwrap();
    with_pictures(tmp.path());
    let cam = OcamCalib::builtin_01_12();
    let src = EgoWholeBody::open(tmp.path(), cam.clone()).unwrap();
    let frames = want["frames"].as_array().unwrap();
    assert_eq!(src.len(), frames.len());
    // The skipped entries are the script's (entry numbers in the original's flattened order).
    let skipped: Vec<(usize, String, i64)> = src
        .skipped()
        .iter()
        .map(|s| (s.entry, s.sequence.clone(), s.frame_id))
        .collect();
    let want_skipped: Vec<(usize, String, i64)> = want["skipped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["entry"].as_u64().unwrap() as usize,
                s["sequence"].as_str().unwrap().to_owned(),
                s["frame_id"].as_i64().unwrap(),
            )
        })
        .collect();
    assert_eq!(skipped, want_skipped);
    let warnings = src.warnings().join("\n");
    assert!(
        warnings.contains("2 of 7 entries left out") && warnings.contains("entry 1 "),
        "{warnings}"
    );

    let config = BodyNetConfig::preset("tiny").unwrap();
    let tok = Tokeniser::new(&config.input, &cam).unwrap();
    let all: Vec<usize> = (0..src.len()).collect();
    let batch = load_batch(&src, &tok, &all, None, None).unwrap();
    assert_eq!(batch.size, frames.len());
    assert_eq!(
        batch.tokens.len(),
        frames.len() * tok.token_len() * config.input.patches().pow(2)
    );
    for (i, body) in want["body"].as_array().unwrap().iter().enumerate() {
        for (k, q) in body.as_array().unwrap().iter().enumerate() {
            let q: Vec<f64> = q
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            for (c, want) in q.iter().enumerate() {
                let got = f64::from(batch.joints[45 * i + 3 * k + c]);
                assert!(
                    (got - want).abs() < 1e-6,
                    "frame {i} joint {k}: {got} vs {want}"
                );
            }
            // Each joint's pixel lies on its ray: unprojected at the joint's distance, it is
            // the joint again.
            let uv = egomocap_geometry::Pixel::new(
                f64::from(batch.uv[30 * i + 2 * k]),
                f64::from(batch.uv[30 * i + 2 * k + 1]),
            );
            let joint = Joint::new(q[0], q[1], q[2]);
            let back = cam.unproject(uv, joint.norm()).unwrap();
            assert!(
                (back - joint).norm() < 1e-3,
                "frame {i} joint {k}: {back} vs {joint}"
            );
        }
    }

    // As `--data egowholebody:ROOT`, beside nothing else, it is the same source.
    let arg: DataSource = format!("egowholebody:{}", tmp.path().display())
        .parse()
        .unwrap();
    let opened = open_sources(&[arg]).unwrap();
    assert_eq!(opened.len(), src.len());
    assert_eq!(opened.sample(3).unwrap(), src.sample(3).unwrap());
    assert!(opened.describe().starts_with("egowholebody:"));
}
