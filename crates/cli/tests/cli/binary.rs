//! What holds for the whole binary: `--device`, the embedded models.

use std::process::Command;

use crate::*;

#[test]
fn a_device_this_build_lacks_is_refused_naming_the_feature() {
    let info = ["camera", "info"];
    says(
        &egomocap(&[&info[..], &["--device", "cpu"]].concat(), ""),
        true,
        "",
    );
    if !cfg!(feature = "cuda") {
        let o = egomocap(&["--device", "cuda:1", "camera", "info"], "");
        says(&o, false, "built without the `cuda` feature");
        says(&o, false, "--features cuda");
    }
    let o = egomocap(&["--device", "gpu", "camera", "info"], "");
    says(
        &o,
        false,
        "expected cpu, cuda, cuda:N (a GPU index) or wgpu",
    );
    if !cfg!(feature = "wgpu") {
        // The environment variable, for scripts that run many commands.
        let o = Command::new(env!("CARGO_BIN_EXE_egomocap"))
            .args(info)
            .env("EGOMOCAP_DEVICE", "wgpu")
            .output()
            .unwrap();
        says(&o, false, "--features wgpu");
    }
}

#[test]
fn models_lists_what_the_binary_embeds_and_prints_a_card() {
    let o = egomocap(&["models", "--json"], "");
    says(&o, true, "");
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let names: Vec<&str> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["model"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["body", "hand-detector", "hand-pose", "prior"]);
    // This repository ships all four: each counted from its safetensors header.
    for m in v.as_array().unwrap() {
        assert_eq!(m["embedded"], true, "{m}");
        assert!(m["parameters"].as_u64().unwrap() > 1_000_000, "{m}");
        assert!(m["weights_bytes"].as_u64().unwrap() > 4 * 1_000_000, "{m}");
    }
    assert_eq!(v[0]["preset"], "small-deep");
    let text = stdout(&egomocap(&["models"], ""));
    assert_eq!(text.matches(" parameters (+").count(), 4, "{text}");
    let card = egomocap(&["models", "--card", "body"], "");
    says(&card, true, "");
    assert!(
        stdout(&card).starts_with("# body-small-deep"),
        "{}",
        stdout(&card)
    );
    says(
        &egomocap(&["models", "--card", "feet"], ""),
        false,
        "possible values",
    );
}

#[test]
#[cfg(unix)]
fn a_reader_that_stops_early_ends_the_output_quietly() {
    // `egomocap models --card body | true`: the pipe closes at once, the next line written to
    // it is refused; that ends the process like any command-line tool's, without a panic.
    let dir = tempfile::tempdir().unwrap();
    let err = dir.path().join("stderr.txt");
    let script = format!(
        "'{}' models --card body 2>'{}' | true",
        env!("CARGO_BIN_EXE_egomocap"),
        err.display()
    );
    let o = Command::new("sh").args(["-c", &script]).output().unwrap();
    assert!(o.status.success());
    let e = std::fs::read_to_string(&err).unwrap();
    assert!(!e.contains("panicked"), "{e}");
}
