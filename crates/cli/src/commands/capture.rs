//! `egomocap capture`: frames to refined whole-body poses in one command — `predict
//! whole-body`, then `refine`, then (with `--sheet`) `view` — each stage run as its own command
//! would run it, with its defaults, so the pose files are those of the commands run one by one.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Parser;
use egomocap_nets::posefile::Poses;

use crate::args::{CaptureArgs, Cli};
use crate::bad_input;

pub fn run(args: &CaptureArgs) -> Result<()> {
    let raw = unrefined_path(&args.out);
    let frames: Vec<String> = super::body::input_frames(&args.input)?
        .into_iter()
        .map(|(_, name)| name)
        .collect();
    // A finished first stage is kept: the refinement and the sheet are quick, the networks not.
    // It must come from the same frames, the same camera and the same device.
    let made_with = first_stage_key(args)?;
    let key_path = raw.with_extension("json");
    let reuse = raw.is_file()
        && std::fs::read_to_string(&key_path).is_ok_and(|k| k == made_with)
        && Poses::read(&raw).is_ok_and(|p| {
            p.frames == frames
                || (args.skip_bad && !p.frames.is_empty() && in_order(&p.frames, &frames))
        });
    let with = |flag: &str, value: Option<&Path>| -> Vec<OsString> {
        value.map_or(vec![], |v| vec![flag.into(), v.into()])
    };
    // The frames' rate goes to both stages: recorded by `predict`, used by `refine`.
    let fps_args: Vec<OsString> = args
        .fps
        .map_or(vec![], |f| vec!["--fps".into(), f.to_string().into()]);
    if reuse {
        eprintln!(
            "1/{}: using the poses of every frame already in {} (delete it to predict again)",
            stages(args),
            raw.display()
        );
    } else {
        eprintln!(
            "1/{}: body and hands of {} frames",
            stages(args),
            frames.len()
        );
        let mut argv: Vec<OsString> = vec![
            "predict".into(),
            "whole-body".into(),
            "--input".into(),
            args.input.clone().into(),
            "--out".into(),
            raw.clone().into(),
        ];
        argv.extend(with("--calib", args.calib.as_deref()));
        if args.skip_bad {
            argv.push("--skip-bad".into());
        }
        argv.extend(fps_args.clone());
        stage(argv)?;
        crate::io::write_atomic(&key_path, |tmp| {
            std::fs::write(tmp, &made_with).map_err(anyhow::Error::from)
        })?;
    }
    eprintln!("2/{}: refined over time by the motion prior", stages(args));
    let mut argv: Vec<OsString> = vec![
        "refine".into(),
        "--input".into(),
        raw.clone().into(),
        "--out".into(),
        args.out.clone().into(),
    ];
    argv.extend(fps_args);
    stage(argv)?;
    if let Some(sheet) = &args.sheet {
        eprintln!("3/3: the contact sheet");
        let mut argv: Vec<OsString> = vec![
            "view".into(),
            "--pred".into(),
            args.out.clone().into(),
            "--input".into(),
            args.input.clone().into(),
            "--out".into(),
            sheet.clone().into(),
            "--side".into(),
        ];
        argv.extend(with("--calib", args.calib.as_deref()));
        stage(argv)?;
    }
    eprintln!(
        "wrote {} (refined; before refinement: {})",
        args.out.display(),
        raw.display()
    );
    Ok(())
}

/// What the first stage's poses depend on besides the frames, as the JSON kept beside them
/// (`<name>.unrefined.json`): the input folder, the calibration file's contents, the device.
fn first_stage_key(args: &CaptureArgs) -> Result<String> {
    let calib = match &args.calib {
        Some(c) => {
            Some(std::fs::read_to_string(c).map_err(|e| bad_input!("{}: {e}", c.display()))?)
        }
        None => None,
    };
    let input = std::fs::canonicalize(&args.input).unwrap_or_else(|_| args.input.clone());
    Ok(serde_json::to_string_pretty(&serde_json::json!({
        "input": input.display().to_string(),
        "calibration": calib,
        "device": egomocap_nets::compute::chosen().to_string(),
        "skip_bad": args.skip_bad,
    }))?)
}

fn stages(args: &CaptureArgs) -> usize {
    if args.sheet.is_some() {
        3
    } else {
        2
    }
}

/// Runs one stage as the command line would parse it (the device is already chosen).
fn stage(argv: Vec<OsString>) -> Result<()> {
    let cli = Cli::try_parse_from(std::iter::once(OsString::from("egomocap")).chain(argv))
        .map_err(|e| bad_input!("{e}"))?;
    super::run(cli.command)
}

/// Whether `part` is `all` with some names left out (as `--skip-bad` leaves out unreadable
/// frames), order kept.
fn in_order(part: &[String], all: &[String]) -> bool {
    let mut rest = all.iter();
    part.iter().all(|p| rest.any(|a| a == p))
}

/// `poses.npz` → `poses.unrefined.npz`, beside it.
pub fn unrefined_path(out: &Path) -> PathBuf {
    let stem = out
        .file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    out.with_file_name(format!("{stem}.unrefined.npz"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skipped_frames_keep_the_order() {
        let all: Vec<String> = ["a", "b", "c", "d"].map(String::from).to_vec();
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        assert!(in_order(&s(&["a", "c", "d"]), &all));
        assert!(in_order(&all, &all));
        assert!(!in_order(&s(&["c", "a"]), &all));
        assert!(!in_order(&s(&["a", "e"]), &all));
    }

    #[test]
    fn the_unrefined_file_sits_beside_the_output() {
        assert_eq!(
            unrefined_path(Path::new("out/poses.npz")),
            Path::new("out/poses.unrefined.npz")
        );
        assert_eq!(
            unrefined_path(Path::new("walk")),
            Path::new("walk.unrefined.npz")
        );
    }
}
