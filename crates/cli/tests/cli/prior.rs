//! The motion prior: `train prior`, `refine`, `eval prior`.

use std::path::Path;

use ndarray::Array3;

use crate::*;

/// `train prior` arguments for a two-step run into `out`: `lead` (e.g. `--init` and its
/// prior, at indices 2 and 3), tiny sizes, then the corpus options.
fn short_prior_training<'a>(lead: &[&'a str], out: &'a str, corpus: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["train", "prior"];
    args.extend(lead);
    args.extend([
        "--out",
        out,
        "--sequences",
        "4",
        "--frames",
        "12",
        "--steps",
        "2",
        "--batch",
        "2",
        "--validate-every",
        "2",
        "--val-windows",
        "2",
    ]);
    args.extend(corpus);
    args
}

#[test]
fn train_prior_refine_and_eval_prior_work_together() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("prior");
    let jog = shared("mocap/deepmimic/humanoid3d_jog.txt");
    let walk = shared("mocap/deepmimic/humanoid3d_stealthy_walk.txt");
    let corpus = [
        "--motions",
        &jog,
        &walk,
        "--test-clips",
        "humanoid3d_jog.txt",
        "--test-hands",
        "none.csv",
    ];
    let mut args = vec![
        "train",
        "prior",
        "--preset",
        "tiny",
        "--out",
        p(&run),
        "--sequences",
        "4",
        "--frames",
        "12",
        "--steps",
        "3",
        "--batch",
        "2",
        "--validate-every",
        "3",
        "--val-windows",
        "2",
    ];
    args.extend(corpus);
    // Stopped after step 2 of 3 (the option every training command shares), asked again
    // (nothing to do), then resumed to the end.
    let stopped = [args.clone(), vec!["--stop-after", "2"]].concat();
    for said in ["stopped after step 2", "nothing to do"] {
        let o = egomocap(&stopped, "");
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stderr(&o).contains(said), "{}", stderr(&o));
        assert!(!run.join("model.safetensors").exists());
    }
    let o = egomocap(&args, "");
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["prior.json", "model.safetensors", "loss.png", "log.jsonl"] {
        assert!(run.join(f).exists(), "{f}");
    }
    // A body-only pose file of two 10-frame sequences.
    let poses = dir.path().join("poses.npz");
    // The same poses in a file that records its frame rate.
    let poses60 = dir.path().join("poses60.npz");
    // And with hands whose in-view flags jump, for the in-view smoothing.
    let hands60 = dir.path().join("hands60.npz");
    let files = [
        (&poses, None, false),
        (&poses60, Some(60f32), false),
        (&hands60, Some(60f32), true),
    ];
    for (file, fps, hands) in files {
        let mut npz = ndarray_npy::NpzWriter::new(std::fs::File::create(file).unwrap());
        let body = ndarray::Array3::<f32>::from_shape_fn((20, 15, 3), |(f, j, c)| {
            [0.01 * j as f32, 0.3, 0.5][c] + 0.002 * f as f32
        });
        npz.add_array("body", &body).unwrap();
        npz.add_array(
            "body_uncertainty",
            &ndarray::Array2::<f32>::from_elem((20, 15), 0.2),
        )
        .unwrap();
        if let Some(fps) = fps {
            npz.add_array("fps", &ndarray::arr0(fps)).unwrap();
        }
        if hands {
            for side in ["left", "right"] {
                let hand = ndarray::Array3::<f32>::from_elem((20, 21, 3), 0.4);
                npz.add_array(format!("{side}_hand"), &hand).unwrap();
                let flags = ndarray::Array1::from_shape_fn(20, |f| (f % 3 == 0) as u8 as f32);
                npz.add_array(format!("{side}_hand_in_view"), &flags)
                    .unwrap();
            }
        }
        npz.finish().unwrap();
    }
    let out = dir.path().join("refined.npz");
    let refine_with = |weights: &Path, extra: &[&str]| -> serde_json::Value {
        let mut args = vec![
            "refine",
            "--input",
            p(&poses),
            "--out",
            p(&out),
            "--weights",
            p(weights),
            "--steps",
            "4",
            "--json",
        ];
        args.extend(extra);
        let o = egomocap(&args, "");
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str(&stdout(&o)).unwrap()
    };
    // A file at 60 frames/s is refined at the prior's rate and comes back with all its frames.
    let v = refine_with(&run, &["--fps", "60"]);
    assert_eq!(v["frames"], 20);
    assert_eq!(v["fps"], 60.0);
    assert!(v["prior_fps"].as_f64().unwrap() > 0.0, "{v}");
    let by_flag = std::fs::read(&out).unwrap();
    // A file that records 60 frames/s is refined as --fps 60 refines it, and says so.
    let o = egomocap(
        &[
            "refine",
            "--input",
            p(&poses60),
            "--out",
            p(&out),
            "--weights",
            p(&run),
            "--steps",
            "4",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("at 60 frames/s"), "{}", stderr(&o));
    let mut a = ndarray_npy::NpzReader::new(std::io::Cursor::new(by_flag)).unwrap();
    let mut b = ndarray_npy::NpzReader::new(std::fs::File::open(&out).unwrap()).unwrap();
    let (x, y): (ndarray::Array3<f32>, ndarray::Array3<f32>) =
        (a.by_name("body").unwrap(), b.by_name("body").unwrap());
    assert_eq!(x, y);
    let fps: ndarray::Array0<f32> = b.by_name("fps").unwrap();
    assert_eq!(fps.into_scalar(), 60.0);
    // The in-view smoothing's default σ is one frame of the prior's rate: 2 frames at 60/s.
    let in_view = |extra: &[&str]| -> ndarray::Array1<f32> {
        let mut args = vec!["refine", "--input", p(&hands60), "--out", p(&out)];
        args.extend(["--method", "gaussian"]);
        args.extend(extra);
        let o = egomocap(&args, "");
        assert!(o.status.success(), "{}", stderr(&o));
        let mut n = ndarray_npy::NpzReader::new(std::fs::File::open(&out).unwrap()).unwrap();
        n.by_name("left_hand_in_view").unwrap()
    };
    let default = in_view(&[]);
    assert_eq!(default, in_view(&["--in-view-sigma", "2"]));
    assert_ne!(default, in_view(&["--in-view-sigma", "1"]));
    let v = refine_with(&run, &[]);
    assert_eq!(v["frames"], 20);
    assert_eq!(v["fps"], v["prior_fps"]);
    let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&out).unwrap()).unwrap();
    let refined: ndarray::Array3<f32> = npz.by_name("body").unwrap();
    let input: ndarray::Array3<f32> = npz.by_name("body_input").unwrap();
    assert_eq!(refined.shape(), &[20, 15, 3]);
    assert!(refined.iter().all(|x| x.is_finite()));
    assert!((input[[3, 2, 1]] - 0.306).abs() < 1e-6);
    // No hands in, no hands out.
    assert!(npz
        .by_name::<ndarray::OwnedRepr<f32>, ndarray::Ix3>("left_hand")
        .is_err());
    let o = egomocap(
        &[
            "refine",
            "--input",
            p(&poses),
            "--out",
            p(&out),
            "--method",
            "gaussian",
            "--sigma",
            "1.5",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // Bad input: exit code 2 and a message that says what is wrong.
    let refused = |input: &Path, weights: &Path, extra: &[&str], says: &str| {
        let mut args = vec!["refine", "--input", p(input), "--out", p(&out)];
        args.extend(["--weights", p(weights)]);
        args.extend(extra);
        let o = egomocap(&args, "");
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(says), "{}", stderr(&o));
    };
    // A missing input, named.
    refused(Path::new("nope.npz"), &run, &[], "nope.npz");
    // Missing weights: named, not their absent prior.json.
    let missing = dir.path().join("no-prior.safetensors");
    let says = format!("{}: no such file or folder", missing.display());
    refused(&poses, &missing, &[], &says);
    // A first step outside the prior's schedule, or none: refused, not clamped.
    refused(&poses, &run, &["--steps", "1001"], "1..=1000");
    refused(&poses, &run, &["--steps", "0"], "--steps");
    refused(
        &poses,
        &run,
        &["--fps", "0"],
        "--fps 0 must be a positive frame rate",
    );
    // Every method on the held-out clip, one table.
    let eval_prior = |weights: &Path, extra: &[&str]| -> serde_json::Value {
        let mut args = vec![
            "eval",
            "prior",
            "--weights",
            p(weights),
            "--sequences",
            "2",
            "--val-sequences",
            "2",
            "--frames",
            "12",
            "--steps",
            "3",
            "--fast-passes",
            "2",
            "--json",
        ];
        args.extend(corpus);
        args.extend(extra);
        let o = egomocap(&args, "");
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str(&stdout(&o)).unwrap()
    };
    let v = eval_prior(&run, &[]);
    let methods = v["methods"].as_array().unwrap();
    // input, Gaussian, fixed u, diffusion, fast, the two mean-of-4 rows, the code mapping
    // (and the paper's scale 0.05 unless the tuned scale is 0.05).
    assert!((8..=9).contains(&methods.len()), "{methods:?}");
    assert_eq!(methods[0]["method"], "input");
    let mean = methods
        .iter()
        .find(|m| m["method"] == "diffusion fast, mean of 4")
        .expect("a mean-of-4 row");
    assert_eq!(mean["denoiser_passes_per_window"], 8);
    assert!(methods
        .iter()
        .all(|m| m["body_mpjpe_mm"].as_f64().unwrap() > 0.0));
    // The input error's slow parts: the constant one is no larger than the error itself (the
    // norm of a mean is at most the mean of the norms), and none is zero.
    let input = methods[0]["body_mpjpe_mm"].as_f64().unwrap();
    let slow = &v["input_slow_error_mm"];
    for key in ["sigma_4_frames", "sigma_16_frames", "constant_per_sequence"] {
        assert!(slow[key].as_f64().unwrap() > 0.0, "{key}: {slow}");
    }
    assert!(
        slow["constant_per_sequence"].as_f64().unwrap() <= input + 1e-9,
        "{slow}"
    );

    // An observation-conditioned prior grown from this one: `--init` with an unconditional
    // preset is refused; with a conditioned configuration it trains, refines without the
    // blend, and `eval prior` adds its own rows.
    let cond_config = dir.path().join("tiny-conditioned.json");
    let mut c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("prior.json")).unwrap()).unwrap();
    c["config"]["conditioned"] = serde_json::Value::Bool(true);
    std::fs::write(&cond_config, c["config"].to_string()).unwrap();
    let grown = dir.path().join("grown");
    let args = short_prior_training(&["--init", p(&run)], p(&grown), &corpus);
    let o = egomocap(&[args.clone(), vec!["--preset", "tiny"]].concat(), "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("not conditioned"), "{}", stderr(&o));
    let missing = dir.path().join("no-such-prior");
    let mut elsewhere = args.clone();
    elsewhere[3] = p(&missing);
    let o = egomocap(&[elsewhere, vec!["--preset", p(&cond_config)]].concat(), "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no-such-prior"), "{}", stderr(&o));
    let o = egomocap(&[args, vec!["--preset", p(&cond_config)]].concat(), "");
    assert!(o.status.success(), "{}", stderr(&o));
    let v = refine_with(&grown, &["--no-blend"]);
    assert_eq!(v["frames"], 20);
    let v = eval_prior(&grown, &["--fast-only"]);
    let names: Vec<&str> = v["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["method"].as_str().unwrap())
        .collect();
    for want in [
        "observed from T, no blend, fast, mean of 4",
        "observed from step 3, no blend, fast, mean of 4",
        "unobserved (null condition), fast, mean of 4",
    ] {
        assert!(names.contains(&want), "{names:?}");
    }

    // An anchored one (v-predicting, so trained from nothing): it trains and refines from the
    // observation and from noise, and its output is finite.
    let anchored_config = dir.path().join("tiny-anchored.json");
    c["config"]["anchored"] = serde_json::Value::Bool(true);
    c["config"]["prediction"] = serde_json::Value::String("v".into());
    std::fs::write(&anchored_config, c["config"].to_string()).unwrap();
    let anchored = dir.path().join("anchored");
    let args = short_prior_training(&["--preset", p(&anchored_config)], p(&anchored), &corpus);
    let o = egomocap(&args, "");
    assert!(o.status.success(), "{}", stderr(&o));
    for extra in [&["--no-blend"][..], &["--no-blend", "--init", "noise"][..]] {
        let v = refine_with(&anchored, extra);
        assert_eq!(v["frames"], 20);
        let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&out).unwrap()).unwrap();
        let refined: ndarray::Array3<f32> = npz.by_name("body").unwrap();
        assert!(refined.iter().all(|x| x.is_finite()));
    }
}

#[test]
fn refine_stops_after_a_sequence_and_the_same_command_writes_the_same_file() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("poses.npz");
    let frames: Vec<String> = (0..40)
        .map(|i| {
            format!(
                "{}/images/{:06}.jpg",
                if i < 20 { "a" } else { "b" },
                i % 20
            )
        })
        .collect();
    let body = Array3::from_shape_fn((40, 15, 3), |(i, j, c)| {
        0.3 * c as f32 + 0.05 * j as f32 + 0.02 * ((i * 7 + j) % 5) as f32
    });
    let mut poses =
        egomocap_nets::posefile::Poses::body_only(body, ndarray::Array2::zeros((40, 15)), frames);
    // One frame's in-view flag drops out: smoothed over its sequence by default.
    let mut flags = ndarray::Array1::ones(40);
    flags[10] = 0.0;
    poses.left_hand_in_view = Some(flags);
    poses.write(&input).unwrap();
    let refine = |out: &Path, extra: &[&str]| {
        let mut args = vec!["refine", "--input", p(&input), "--out", p(out)];
        args.extend(["--method", "gaussian"]);
        args.extend_from_slice(extra);
        egomocap(&args, "")
    };
    let whole = dir.path().join("whole.npz");
    says(
        &refine(&whole, &[]),
        true,
        "refined 40 frames in 2 sequences",
    );
    let flags = |file: &Path| -> ndarray::Array1<f32> {
        let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(file).unwrap()).unwrap();
        npz.by_name("left_hand_in_view").unwrap()
    };
    // σ = 1 frame: 1 − 1 / (1 + 2e^-1/2 + 2e^-2 + 2e^-9/2) at the dip, its neighbours lowered,
    // the other sequence untouched.
    let smoothed = flags(&whole);
    assert!((smoothed[10] - 0.600_950).abs() < 1e-5, "{smoothed}");
    assert!(smoothed[9] < 1.0 && smoothed[11] < 1.0 && smoothed[25] == 1.0);
    let raw = dir.path().join("raw.npz");
    says(&refine(&raw, &["--in-view-sigma", "0"]), true, "refined");
    assert_eq!(flags(&raw), flags(&input));
    // Stopped within the first sequence: it ends there, the refined frames kept.
    let part = dir.path().join("part.npz");
    let kept = dir.path().join("part.npz.partial");
    says(
        &refine(&part, &["--stop-after", "5"]),
        true,
        "stopped after 20 input frames",
    );
    assert!(!part.exists() && kept.join("progress.json").exists());
    says(
        &refine(&part, &["--sigma", "3"]),
        false,
        "other inputs or settings",
    );
    says(&refine(&part, &[]), true, "resuming after 20 input frames");
    assert_eq!(
        std::fs::read(&part).unwrap(),
        std::fs::read(&whole).unwrap()
    );
    assert!(!kept.exists());
}
