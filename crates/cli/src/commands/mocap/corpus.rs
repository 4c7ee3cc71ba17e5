//! `egomocap mocap corpus build | stats`.

use std::path::Path;

use anyhow::{Context, Result};
use egomocap_data::corpus::{self, BuildOptions, Corpus, Split, Stats};
use egomocap_skeleton::mocap::body15::JointMap;
use image::{Rgb, RgbImage};

use crate::args::CorpusCommand;
use crate::io;
use egomocap_viz::chart as plot;

pub fn run(cmd: CorpusCommand) -> Result<()> {
    match cmd {
        CorpusCommand::Build {
            from,
            out,
            seed,
            test_share,
            validation_share,
            test_subjects,
            validation_subjects,
            joint_map,
        } => {
            let joint_map = joint_map.as_deref().map(JointMap::from_path).transpose()?;
            let options = BuildOptions {
                from,
                seed,
                validation_share,
                test_share,
                test_subjects,
                validation_subjects,
                joint_map,
            };
            let started = std::time::Instant::now();
            let bar = indicatif::ProgressBar::new(0);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{msg} {wide_bar} {pos}/{len} files")
                    .expect("valid template"),
            );
            bar.set_message("reading motion files");
            let corpus = corpus::build(&options, &|done, total| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            })?;
            bar.finish_and_clear();
            corpus
                .write(&out)
                .with_context(|| format!("writing the corpus {out:?}"))?;
            let bytes: u64 = ["manifest.json", "tracks.npz"]
                .iter()
                .filter_map(|f| std::fs::metadata(out.join(f)).ok())
                .map(|m| m.len())
                .sum();
            let s = Stats::of(&corpus);
            println!(
                "{out:?}: {} clips, {:.1} min, {} subjects ({:.1} MB) in {:.1} s; {} copies of one take left out, {} files rejected",
                s.clips,
                s.minutes,
                s.subjects,
                bytes as f64 / 1e6,
                started.elapsed().as_secs_f64(),
                s.duplicates,
                s.rejected
            );
            for r in &corpus.manifest.rejected {
                println!("  rejected {}: {}", r.path.display(), r.reason);
            }
            print_splits(&s);
            Ok(())
        }
        CorpusCommand::Stats { corpus, plot, json } => {
            let c = Corpus::read(&corpus)?;
            let s = Stats::of(&c);
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                print_stats(&c, &s);
            }
            if let Some(p) = plot {
                draw_map(&c, &p)?;
                println!("pose-space map: {p:?}");
            }
            Ok(())
        }
    }
}

fn print_table(title: &str, rows: &std::collections::BTreeMap<String, corpus::Tally>) {
    println!("\n{title:<28} {:>6} {:>8}", "clips", "minutes");
    let mut v: Vec<_> = rows.iter().collect();
    v.sort_by(|a, b| b.1.minutes.total_cmp(&a.1.minutes));
    for (k, t) in v {
        println!("{k:<28} {:>6} {:>8.2}", t.clips, t.minutes);
    }
}

fn print_splits(s: &Stats) {
    for split in Split::ALL {
        let name = split.name();
        let t = s.by_split.get(name).cloned().unwrap_or_default();
        let kinds = s
            .kind_by_split
            .get(name)
            .map(|k| {
                let mut v: Vec<_> = k.iter().collect();
                v.sort_by(|a, b| b.1.total_cmp(a.1));
                v.iter()
                    .map(|(k, m)| format!("{k} {m:.1}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            })
            .unwrap_or_default();
        let subjects = s.subjects_by_split.get(name).map_or(0, Vec::len);
        println!(
            "  {name:<10} {:>4} clips {:>6.1} min {subjects:>3} subjects: {kinds}",
            t.clips, t.minutes
        );
    }
}

fn print_stats(c: &Corpus, s: &Stats) {
    println!(
        "{} clips, {:.1} min, {} subjects; {} copies left out, {} files rejected (manifest.json lists them)",
        s.clips, s.minutes, s.subjects, s.duplicates, s.rejected
    );
    print_table("source", &s.by_source);
    print_table("kind of motion", &s.by_kind);
    print_table("naming family", &s.by_family);
    println!(
        "\n{:<28} {:>9} {:>16} {:>14}",
        "shoulders by family", "angle (°)", "neck above (cm)", "neck–shoulder"
    );
    for (family, l) in &s.shoulders_by_family {
        println!(
            "{family:<28} {:>9.1} {:>16.1} {:>11.1} cm",
            l.angle_deg,
            100.0 * l.neck_above_shoulders_m,
            100.0 * l.neck_to_shoulder_m
        );
    }
    println!("  (angle between neck → shoulder and hips → neck; above 90° the shoulders are below the neck point)");
    println!("\nsplits (by subject):");
    print_splits(s);
    for split in [Split::Validation, Split::Test] {
        let list = s
            .subjects_by_split
            .get(split.name())
            .cloned()
            .unwrap_or_default();
        println!("  {} subjects: {}", split.name(), list.join(", "));
    }
    let missing: Vec<&str> = corpus::KINDS
        .iter()
        .map(|(k, _)| *k)
        .filter(|k| *k != "other" && !s.by_kind.contains_key(*k))
        .collect();
    if !missing.is_empty() {
        println!("\nno recorded motion of kind: {}", missing.join(", "));
    }
    let _ = c;
}

/// Split colours on the map: train grey-blue, validation orange, test red.
fn colour(split: Split) -> Rgb<u8> {
    match split {
        Split::Train => Rgb([90, 140, 200]),
        Split::Validation => Rgb([240, 160, 40]),
        Split::Test => Rgb([220, 40, 40]),
    }
}

fn draw_map(c: &Corpus, path: &Path) -> Result<()> {
    let (points, share) = corpus::pose_embedding(c, 10);
    let (w, h) = (1000u32, 800u32);
    let mut img = RgbImage::from_pixel(w, h, Rgb([250, 250, 250]));
    if points.is_empty() {
        anyhow::bail!("the corpus has too few frames to map");
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y, _) in &points {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    let margin = 40.0;
    let sx = (f64::from(w) - 2.0 * margin) / (x1 - x0).max(1e-9);
    let sy = (f64::from(h) - 2.0 * margin - 40.0) / (y1 - y0).max(1e-9);
    // Train first, so the held-out splits' points are drawn on top.
    for split in Split::ALL {
        for (x, y, s) in points.iter().filter(|p| p.2 == split) {
            let _ = s;
            let px = (margin + (x - x0) * sx) as i32;
            let py = (f64::from(h) - margin - (y - y0) * sy) as i32;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    let (a, b) = (px + dx, py + dy);
                    if a >= 0 && b >= 0 && (a as u32) < w && (b as u32) < h {
                        img.put_pixel(a as u32, b as u32, colour(split));
                    }
                }
            }
        }
    }
    plot::label(
        &mut img,
        10,
        8,
        &format!(
            "pose space: the first two principal components ({:.0} % of the variance) of every 10th frame; train blue, validation orange, test red",
            share * 100.0
        ),
    );
    io::write_png(path, &img)
}
