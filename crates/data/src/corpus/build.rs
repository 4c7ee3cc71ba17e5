//! `mocap corpus build`: every motion file under the given folders read, checked, resampled
//! to [`CORPUS_FPS`], near-duplicates collapsed and split by subject.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use egomocap_skeleton::mocap::body15::{check_scale, extract_with, resample, BodyTrack, JointMap};
use egomocap_skeleton::mocap::{load_motion, LoadOptions};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rayon::prelude::*;

use super::dedup::{descriptor, is_duplicate};
use super::kinds::kind_of;
use super::{
    Clip, Corpus, CorpusError, Duplicate, Manifest, Rejected, Split, CORPUS_FPS, FORMAT, VERSION,
};

/// What `corpus build` reads and how it splits.
#[derive(Debug, Clone)]
pub struct BuildOptions {
    /// Folders searched (recursively) for `*.bvh`, `*.fbx`, `*.amc` and DeepMimic
    /// `humanoid3d_*.txt` clips.
    pub from: Vec<PathBuf>,
    /// Seed of the subject split.
    pub seed: u64,
    /// Target share of the minutes in the validation and test splits.
    pub validation_share: f64,
    pub test_share: f64,
    /// Subjects put in the test / validation split whatever the draw.
    pub test_subjects: Vec<String>,
    pub validation_subjects: Vec<String>,
    /// For skeletons the recogniser does not know.
    pub joint_map: Option<JointMap>,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            from: Vec::new(),
            seed: 0,
            validation_share: 0.1,
            test_share: 0.12,
            test_subjects: Vec::new(),
            validation_subjects: Vec::new(),
            joint_map: None,
        }
    }
}

/// Clips shorter than this are left out (listed as rejected): too short for a sequence.
const MIN_SECONDS: f64 = 1.0;

/// Leading frames that differ from the next by more than this mean bone angle are a rest
/// pose a converter put before the motion (cgspeed's and iClone's T-pose frame 0).
const REST_FRAME_DEG: f64 = 15.0;

/// Whether `p` is a motion file the corpus reads: `*.bvh`, `*.fbx`, `*.amc` or a DeepMimic
/// `humanoid3d_*.txt` clip (the folders also hold licence texts and character files).
pub fn is_motion_file(p: &Path) -> bool {
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let ext = p
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    matches!(ext.as_str(), "bvh" | "fbx" | "amc")
        || (ext == "txt" && name.starts_with("humanoid3d_"))
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), CorpusError> {
    let entries = std::fs::read_dir(dir).map_err(|source| CorpusError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    for e in entries {
        let p = e
            .map_err(|source| CorpusError::Io {
                path: dir.to_path_buf(),
                source,
            })?
            .path();
        if p.is_dir() {
            walk(&p, out)?;
        } else {
            out.push(p);
        }
    }
    Ok(())
}

/// A row of a `*MANIFEST*.csv` beside the motion files (DATA.md's format: path, subject, take,
/// description, …, licence, …).
#[derive(Debug, Clone, Default)]
struct ManifestRow {
    subject: String,
    description: String,
    licence: String,
}

/// The last two components of a path: how manifest rows and files are matched (the rows'
/// paths start at another root than the `--from` folder).
fn tail_key(p: &Path) -> String {
    let c: Vec<String> = p
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    c[c.len().saturating_sub(2)..].join("/")
}

fn read_manifests(files: &[PathBuf]) -> Result<HashMap<String, ManifestRow>, CorpusError> {
    let mut rows = HashMap::new();
    for p in files.iter().filter(|p| {
        p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"))
            && p.file_name().is_some_and(|n| {
                n.to_string_lossy()
                    .to_ascii_uppercase()
                    .contains("MANIFEST")
            })
    }) {
        let mut reader = csv::Reader::from_path(p)
            .map_err(|e| CorpusError::invalid(p, format!("cannot read the manifest: {e}")))?;
        let headers = reader
            .headers()
            .map_err(|e| CorpusError::invalid(p, e.to_string()))?
            .clone();
        let col = |name: &str| headers.iter().position(|h| h == name);
        let Some(path_col) = col("path") else {
            return Err(CorpusError::invalid(p, "the manifest has no `path` column"));
        };
        let (subject, description, licence) = (col("subject"), col("description"), col("licence"));
        for (line, record) in reader.records().enumerate() {
            let r =
                record.map_err(|e| CorpusError::invalid(p, format!("line {}: {e}", line + 2)))?;
            let get = |c: Option<usize>| c.and_then(|c| r.get(c)).unwrap_or("").to_string();
            rows.insert(
                tail_key(Path::new(r.get(path_col).unwrap_or(""))),
                ManifestRow {
                    subject: get(subject),
                    description: get(description),
                    licence: get(licence),
                },
            );
        }
    }
    Ok(rows)
}

/// `NN_MM` file stems are CMU takes of subject NN.
fn cmu_subject(stem: &str) -> Option<String> {
    let mut parts = stem.split('_');
    let (a, b) = (parts.next()?, parts.next()?);
    let digits = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    (digits(a) && digits(b.get(..2.min(b.len()))?)).then(|| format!("CMU-{:0>2}", a))
}

/// The licence files of the clip's folder or the folders above it, up to `root`.
fn folder_licence(file: &Path, root: &Path) -> Option<String> {
    let mut dir = file.parent();
    while let Some(d) = dir {
        if d.join("CMU-TERMS.txt").exists() {
            return Some("CMU terms (CMU-TERMS.txt)".into());
        }
        let mut names: Vec<PathBuf> = std::fs::read_dir(d)
            .ok()?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name().is_some_and(|n| {
                    n.to_string_lossy()
                        .to_ascii_uppercase()
                        .starts_with("LICENSE")
                })
            })
            .collect();
        names.sort();
        if let Some(first) = names.first() {
            let text = std::fs::read_to_string(first).unwrap_or_default();
            let line = text
                .lines()
                .map(str::trim)
                .find(|l| !l.is_empty())
                .unwrap_or("");
            return Some(format!(
                "{line} ({})",
                first.file_name().unwrap_or_default().to_string_lossy()
            ));
        }
        if d == root {
            break;
        }
        dir = d.parent();
    }
    None
}

/// A clip read and checked, before duplicates and the split.
struct Read {
    clip: Clip,
    track: BodyTrack,
}

fn mean_angle(a: &BodyTrack, i: usize, j: usize) -> f64 {
    use egomocap_skeleton::joints::BODY_PARENTS;
    (1..15)
        .map(|b| {
            let u = (a.body[i][b] - a.body[i][BODY_PARENTS[b]]).normalize();
            let v = (a.body[j][b] - a.body[j][BODY_PARENTS[b]]).normalize();
            u.dot(&v).clamp(-1.0, 1.0).acos()
        })
        .sum::<f64>()
        .to_degrees()
        / 14.0
}

fn drop_rest_frames(track: &mut BodyTrack) -> usize {
    let mut k = 0;
    while k + 2 < track.body.len() && mean_angle(track, k, k + 1) > REST_FRAME_DEG {
        k += 1;
    }
    if k > 0 {
        track.body.drain(..k);
        track.head.drain(..k);
        track.head_orientation.drain(..k);
        track.head_forward.drain(..k);
        track.head_up.drain(..k);
        track.palm_normal.drain(..k);
        track.hand_axis.drain(..k);
    }
    k
}

/// Moves the clip so that its lowest ankle over all frames is at y = 0.
fn put_on_floor(track: &mut BodyTrack) {
    let lowest = track
        .body
        .iter()
        .flat_map(|f| [f[9].y, f[13].y])
        .fold(f64::INFINITY, f64::min);
    if lowest.is_finite() {
        for f in &mut track.body {
            for j in f.iter_mut() {
                j.y -= lowest;
            }
        }
        for h in &mut track.head {
            h.y -= lowest;
        }
    }
}

struct Found<'a> {
    path: PathBuf,
    root: &'a Path,
}

fn read_one(
    found: &Found,
    rows: &HashMap<String, ManifestRow>,
    characters: &[PathBuf],
    map: Option<&JointMap>,
) -> Result<Read, String> {
    let p = &found.path;
    let ext = p
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let format = if ext == "txt" {
        "deepmimic".to_string()
    } else {
        ext
    };
    let beside = p.with_file_name("char_humanoid3d.txt");
    let character = if format == "deepmimic" && !beside.exists() {
        characters.first().cloned()
    } else {
        None
    };
    let options = LoadOptions {
        character,
        ..Default::default()
    };
    let motion = load_motion(p, &options).map_err(|e| e.to_string())?;
    let original_fps = motion.fps;
    let mut track = extract_with(&motion, map).map_err(|e| e.to_string())?;
    let scale = check_scale(&mut track);
    let trimmed = drop_rest_frames(&mut track);
    let mut track = resample(&track, CORPUS_FPS, 1.0);
    put_on_floor(&mut track);
    if track
        .body
        .iter()
        .flatten()
        .any(|j| !j.iter().all(|v| v.is_finite()))
    {
        return Err("a joint position is not finite".into());
    }
    let seconds = track.body.len() as f64 / CORPUS_FPS;
    if seconds < MIN_SECONDS {
        return Err(format!(
            "{seconds:.2} s long, under the {MIN_SECONDS} s a clip needs"
        ));
    }
    let id = p
        .strip_prefix(found.root)
        .unwrap_or(p)
        .to_string_lossy()
        .into_owned();
    let stem = p
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let row = rows.get(&tail_key(p));
    let (subject, subject_from) = match row.filter(|r| !r.subject.is_empty()) {
        Some(r) => (r.subject.clone(), "manifest"),
        None => match cmu_subject(&stem) {
            Some(s) => (s, "cmu-file-name"),
            None if format == "deepmimic" => ("DeepMimic".to_string(), "format"),
            None => (
                p.parent()
                    .and_then(|d| d.file_name())
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                "folder",
            ),
        },
    };
    let licence = match row.filter(|r| !r.licence.is_empty()) {
        Some(r) => r.licence.clone(),
        None => folder_licence(p, found.root).unwrap_or_else(|| {
            if subject_from == "cmu-file-name" {
                "CMU terms (by the CMU take name; no licence file beside it)".into()
            } else if format == "deepmimic" {
                "MIT (DeepMimic; no licence file beside it)".into()
            } else {
                "unknown: no manifest row or licence file".into()
            }
        }),
    };
    let description = row
        .map(|r| r.description.clone())
        .filter(|d| !d.is_empty())
        .unwrap_or_else(|| stem.clone());
    let kind = match kind_of(&description) {
        "other" => kind_of(&stem),
        k => k,
    }
    .to_string();
    let family = track.profile.to_string();
    Ok(Read {
        clip: Clip {
            id,
            source: p.clone(),
            format,
            family,
            subject,
            subject_from: subject_from.to_string(),
            licence,
            kind,
            description,
            original_fps,
            frames: track.body.len(),
            scale,
            split: Split::Train,
            start: 0,
            trimmed_rest_frames: trimmed,
        },
        track,
    })
}

/// Assigns whole subjects to the test and validation splits: first the named ones, then, in
/// a seeded order, any subject that still fits its split's share of the minutes (overshooting
/// it by at most half); the rest train.
fn split_subjects(
    minutes: &BTreeMap<String, f64>,
    options: &BuildOptions,
) -> BTreeMap<String, Split> {
    let total: f64 = minutes.values().sum();
    let mut out: BTreeMap<String, Split> =
        minutes.keys().map(|s| (s.clone(), Split::Train)).collect();
    let mut used = [0.0f64; 3];
    for (names, split) in [
        (&options.test_subjects, Split::Test),
        (&options.validation_subjects, Split::Validation),
    ] {
        for s in names {
            if let Some(m) = minutes.get(s) {
                out.insert(s.clone(), split);
                used[split as usize] += m;
            }
        }
    }
    let mut order: Vec<&String> = minutes.keys().filter(|s| out[*s] == Split::Train).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(options.seed);
    order.shuffle(&mut rng);
    for (split, share) in [
        (Split::Test, options.test_share),
        (Split::Validation, options.validation_share),
    ] {
        let target = share * total;
        for s in &order {
            let m = minutes[*s];
            if out[*s] == Split::Train
                && used[split as usize] < target
                && used[split as usize] + m <= 1.5 * target
            {
                out.insert((*s).clone(), split);
                used[split as usize] += m;
            }
        }
    }
    out
}

/// Builds the corpus from `options.from`; `progress(done, total)` is called as files are read.
pub fn build(
    options: &BuildOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Corpus, CorpusError> {
    let mut files = Vec::new();
    let mut found = Vec::new();
    for root in &options.from {
        if !root.is_dir() {
            return Err(CorpusError::invalid(root, "is not a folder"));
        }
        let mut here = Vec::new();
        walk(root, &mut here)?;
        here.sort();
        for p in &here {
            if is_motion_file(p) {
                found.push(Found {
                    path: p.clone(),
                    root,
                });
            }
        }
        files.extend(here);
    }
    if found.is_empty() {
        return Err(CorpusError::invalid(
            options.from.first().map_or(Path::new("."), |p| p.as_path()),
            "no motion files (*.bvh, *.fbx, *.amc, humanoid3d_*.txt) in the given folders",
        ));
    }
    let rows = read_manifests(&files)?;
    let characters: Vec<PathBuf> = files
        .iter()
        .filter(|p| p.file_name().is_some_and(|n| n == "char_humanoid3d.txt"))
        .cloned()
        .collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<Result<Read, Rejected>> = found
        .par_iter()
        .map(|f| {
            let r = read_one(f, &rows, &characters, options.joint_map.as_ref()).map_err(|reason| {
                Rejected {
                    path: f.path.clone(),
                    reason,
                }
            });
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(n, found.len());
            r
        })
        .collect();
    let mut read = Vec::new();
    let mut rejected = Vec::new();
    for r in results {
        match r {
            Ok(r) => read.push(r),
            Err(e) => rejected.push(e),
        }
    }
    // Duplicates: a clip is kept unless one kept before it (higher original rate first, then
    // the path order) is the same take.
    let mut order: Vec<usize> = (0..read.len()).collect();
    order.sort_by(|&a, &b| {
        read[b]
            .clip
            .original_fps
            .total_cmp(&read[a].clip.original_fps)
            .then_with(|| read[a].clip.id.cmp(&read[b].clip.id))
    });
    let descriptors: Vec<_> = read.par_iter().map(|r| descriptor(&r.track)).collect();
    let mut kept: Vec<usize> = Vec::new();
    let mut duplicates = Vec::new();
    for &i in &order {
        let copy = kept
            .par_iter()
            .filter_map(|&k| {
                let (dup, deg, corr) = is_duplicate(&descriptors[i], &descriptors[k]);
                dup.then_some((deg, corr, k))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        match copy {
            Some((deg, corr, k)) => duplicates.push(Duplicate {
                id: read[i].clip.id.clone(),
                of: read[k].clip.id.clone(),
                distance_deg: deg,
                change_correlation: corr,
            }),
            None => kept.push(i),
        }
    }
    kept.sort_by(|&a, &b| read[a].clip.id.cmp(&read[b].clip.id));
    let mut minutes = BTreeMap::<String, f64>::new();
    for &k in &kept {
        *minutes.entry(read[k].clip.subject.clone()).or_default() += read[k].clip.seconds() / 60.0;
    }
    let splits = split_subjects(&minutes, options);
    let mut clips = Vec::with_capacity(kept.len());
    let mut tracks = Vec::with_capacity(kept.len());
    let mut start = 0;
    let mut by_index: Vec<Option<Read>> = read.into_iter().map(Some).collect();
    for k in kept {
        let Read { mut clip, track } = by_index[k].take().expect("kept once");
        clip.split = splits[&clip.subject];
        clip.start = start;
        start += clip.frames;
        clips.push(clip);
        tracks.push(track);
    }
    duplicates.sort_by(|a, b| a.id.cmp(&b.id));
    rejected.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(Corpus {
        manifest: Manifest {
            format: FORMAT.into(),
            version: VERSION,
            fps: CORPUS_FPS,
            split_seed: options.seed,
            validation_share: options.validation_share,
            test_share: options.test_share,
            sources: options.from.clone(),
            clips,
            duplicates,
            rejected,
        },
        tracks,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cmu_take_names_give_their_subject() {
        assert_eq!(cmu_subject("07_01").as_deref(), Some("CMU-07"));
        assert_eq!(cmu_subject("131_02").as_deref(), Some("CMU-131"));
        assert_eq!(cmu_subject("60_01_scaled").as_deref(), Some("CMU-60"));
        assert_eq!(cmu_subject("01_01_cmu").as_deref(), Some("CMU-01"));
        assert_eq!(cmu_subject("humanoid3d_jog"), None);
        assert_eq!(cmu_subject("Male1_A1"), None);
    }

    #[test]
    fn subjects_split_whole_by_their_minutes_and_the_seed() {
        let minutes: BTreeMap<String, f64> = (0..20)
            .map(|i| (format!("S{i}"), 1.0 + (i % 3) as f64))
            .collect();
        let total: f64 = minutes.values().sum();
        let options = BuildOptions {
            seed: 7,
            test_subjects: vec!["S3".into()],
            ..Default::default()
        };
        let a = split_subjects(&minutes, &options);
        assert_eq!(
            a,
            split_subjects(&minutes, &options),
            "same seed, same split"
        );
        assert_eq!(a["S3"], Split::Test);
        for (split, share) in [(Split::Test, 0.12), (Split::Validation, 0.1)] {
            let m: f64 = a
                .iter()
                .filter(|(_, s)| **s == split)
                .map(|(n, _)| minutes[n])
                .sum();
            assert!(
                m >= share * total && m <= 1.5 * share * total + 3.0,
                "{split:?}: {m} of {total}"
            );
        }
        let b = split_subjects(
            &minutes,
            &BuildOptions {
                seed: 8,
                ..options.clone()
            },
        );
        assert_ne!(a, b, "another seed, another split");
    }
}

#[cfg(test)]
mod shared_data_tests {
    use super::*;

    fn shared(rel: &str) -> PathBuf {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/data")
            .join(rel);
        assert!(
            p.exists(),
            "this test needs the shared mocap data at {p:?} (see ../shared/data/DATA.md)"
        );
        p
    }

    #[test]
    fn a_corpus_collapses_copies_lists_bad_files_and_reads_back_as_written() {
        let dir = tempfile::tempdir().unwrap();
        let from = dir.path().join("motions");
        std::fs::create_dir_all(from.join("rig-b")).unwrap();
        for f in ["01_01.bvh", "01.asf", "01_01.amc", "131_01.bvh"] {
            std::fs::copy(shared(&format!("mocap/cmu/{f}")), from.join(f)).unwrap();
        }
        // The same take again under another folder: a copy.
        std::fs::copy(
            shared("mocap/cmu/131_01.bvh"),
            from.join("rig-b/131_01.bvh"),
        )
        .unwrap();
        std::fs::write(from.join("broken.bvh"), "HIERARCHY\nROOT hips\n{\n").unwrap();
        let options = BuildOptions {
            from: vec![from.clone()],
            test_subjects: vec!["CMU-131".into()],
            ..Default::default()
        };
        let corpus = build(&options, &|_, _| {}).unwrap();
        let m = &corpus.manifest;
        let ids: Vec<&str> = m.clips.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(ids, ["01_01.bvh", "131_01.bvh"], "{:?}", m.duplicates);
        let dups: Vec<(&str, &str)> = m
            .duplicates
            .iter()
            .map(|d| (d.id.as_str(), d.of.as_str()))
            .collect();
        assert_eq!(
            dups,
            [
                ("01_01.amc", "01_01.bvh"),
                ("rig-b/131_01.bvh", "131_01.bvh")
            ]
        );
        assert_eq!(m.rejected.len(), 1);
        assert!(m.rejected[0].path.ends_with("broken.bvh"));
        assert!(
            m.rejected[0].reason.contains("broken.bvh"),
            "{}",
            m.rejected[0].reason
        );
        // Subjects from the CMU take names, split whole.
        assert_eq!(m.clips[0].subject, "CMU-01");
        assert_eq!(m.clips[1].split, Split::Test);
        // 30 frames/s: 131_01 is 994 frames at 120 (8.28 s).
        assert_eq!(m.clips[1].frames, 993 / 4 + 1);
        let lowest = corpus.tracks[1]
            .body
            .iter()
            .flat_map(|f| [f[9].y, f[13].y])
            .fold(f64::MAX, f64::min);
        assert!(lowest.abs() < 1e-9, "lowest ankle {lowest}");
        let out = dir.path().join("corpus");
        corpus.write(&out).unwrap();
        let back = Corpus::read(&out).unwrap();
        assert_eq!(back.manifest, corpus.manifest);
        for (a, b) in back.tracks.iter().zip(&corpus.tracks) {
            assert_eq!(a.body.len(), b.body.len());
            for (fa, fb) in a.body.iter().zip(&b.body) {
                for (ja, jb) in fa.iter().zip(fb) {
                    assert!((ja - jb).norm() < 1e-6, "float32 storage");
                }
            }
        }
        // Same inputs, same bytes.
        let again = dir.path().join("again");
        build(&options, &|_, _| {}).unwrap().write(&again).unwrap();
        for f in ["manifest.json", "tracks.npz"] {
            assert_eq!(
                std::fs::read(out.join(f)).unwrap(),
                std::fs::read(again.join(f)).unwrap(),
                "{f}"
            );
        }
        // The float arrays re-saved as float64 (as NumPy's `np.savez` of `.astype(float)`
        // writes them): the same corpus.
        let wide = dir.path().join("float64");
        std::fs::create_dir_all(&wide).unwrap();
        std::fs::copy(out.join("manifest.json"), wide.join("manifest.json")).unwrap();
        let z = egomocap_npy::Npz::open(&out.join("tracks.npz")).unwrap();
        let file = std::fs::File::create(wide.join("tracks.npz")).unwrap();
        let mut w = ndarray_npy::NpzWriter::new(file);
        for name in z.names() {
            if name == "clip_start" {
                let a: ndarray::Array1<i64> = z.array(name).unwrap();
                w.add_array(name, &a).unwrap();
            } else {
                let a: ndarray::ArrayD<f32> = z.array(name).unwrap();
                w.add_array(name, &a.mapv(f64::from)).unwrap();
            }
        }
        w.finish().unwrap();
        let read_wide = Corpus::read(&wide).unwrap();
        assert_eq!(read_wide.manifest, back.manifest);
        for (a, b) in read_wide.tracks.iter().zip(&back.tracks) {
            assert_eq!(a.body, b.body);
        }
        // A damaged corpus is refused by name.
        std::fs::write(out.join("manifest.json"), "{}").unwrap();
        let err = Corpus::read(&out).unwrap_err().to_string();
        assert!(err.contains("manifest.json"), "{err}");
    }
}
