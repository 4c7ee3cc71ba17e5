//! The dataset's folder: sequences written atomically, `meta.json` written or checked.

use std::path::Path;

use rayon::prelude::*;

use super::{
    io_err, DatasetError, FrameImages, Meta, SequenceLabels, SynthSettings, BUILTIN_CALIBRATION,
    FORMAT_VERSION,
};

/// Folder name of sequence `index`.
pub fn sequence_name(index: usize) -> String {
    format!("seq_{index:05}")
}

/// Writes one finished sequence atomically (temporary folder, then rename).
pub fn write_sequence(
    dir: &Path,
    index: usize,
    images: &[FrameImages],
    labels: &SequenceLabels,
    info: &serde_json::Value,
) -> Result<(), DatasetError> {
    let name = sequence_name(index);
    let tmp = dir.join(format!(".{name}.tmp"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io_err(&tmp))?;
    }
    let img_dir = tmp.join("images");
    std::fs::create_dir_all(&img_dir).map_err(io_err(&img_dir))?;
    // Encoding in parallel: the last sequences of a run would otherwise encode alone on one
    // core (JPEG is about 15 % of the generator's work).
    let frame_path = |f: usize| img_dir.join(format!("{f:06}.jpg"));
    // The sequence's camera may encode at its own quality (`SynthSettings::lens`), recorded in
    // its info.json: reading it from there keeps the record and the encoding one value.
    let quality = info
        .pointer("/lens/jpeg_quality")
        .and_then(serde_json::Value::as_u64)
        .and_then(|q| u8::try_from(q).ok())
        .filter(|q| (1..=100).contains(q))
        .unwrap_or(JPEG_QUALITY);
    let jpegs: Vec<Vec<u8>> = images
        .par_iter()
        .enumerate()
        .map(|(f, img)| encode_jpeg(&img.rgb, &frame_path(f), quality))
        .collect::<Result<_, _>>()?;
    for (f, (img, jpeg)) in images.iter().zip(&jpegs).enumerate() {
        let p = frame_path(f);
        std::fs::write(&p, jpeg).map_err(io_err(&p))?;
        let png = |folder: &str,
                   save: &dyn Fn(&Path) -> image::ImageResult<()>|
         -> Result<(), DatasetError> {
            let d = tmp.join(folder);
            std::fs::create_dir_all(&d).map_err(io_err(&d))?;
            let p = d.join(format!("{f:06}.png"));
            save(&p).map_err(|e| DatasetError::Invalid {
                path: p.clone(),
                message: e.to_string(),
            })
        };
        if let Some(depth) = &img.depth_mm {
            png("depth", &|p| depth.save(p))?;
        }
        if let Some(parts) = &img.parts {
            png("segmentation", &|p| parts.save(p))?;
        }
        if let Some(hands) = &img.hands {
            for (name, crop) in ["left", "right"].iter().zip(hands) {
                let d = tmp.join("hands").join(name);
                std::fs::create_dir_all(&d).map_err(io_err(&d))?;
                let p = d.join(format!("{f:06}.jpg"));
                std::fs::write(&p, encode_jpeg(crop, &p, quality)?).map_err(io_err(&p))?;
            }
        }
    }
    labels.write(&tmp.join("labels.npz"))?;
    let info_path = tmp.join("info.json");
    std::fs::write(
        &info_path,
        serde_json::to_string_pretty(info).expect("JSON value"),
    )
    .map_err(io_err(&info_path))?;
    let dest = dir.join(&name);
    std::fs::rename(&tmp, &dest).map_err(io_err(&dest))
}

/// JPEG quality of the frames (4:2:0 chroma) unless the sequence's camera sets its own.
pub const JPEG_QUALITY: u8 = 95;

/// Encodes a frame as JPEG in memory (the `jpeg-encoder` crate: about 4× faster than `image`'s
/// encoder here, which was 9 % of the generator's time).
fn encode_jpeg(rgb: &image::RgbImage, path: &Path, quality: u8) -> Result<Vec<u8>, DatasetError> {
    let mut bytes = Vec::new();
    let invalid = |e: jpeg_encoder::EncodingError| DatasetError::Invalid {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let (w, h) = (
        u16::try_from(rgb.width()).map_err(|_| DatasetError::Invalid {
            path: path.to_path_buf(),
            message: format!("{} pixels is too wide for JPEG", rgb.width()),
        })?,
        u16::try_from(rgb.height()).map_err(|_| DatasetError::Invalid {
            path: path.to_path_buf(),
            message: format!("{} pixels is too high for JPEG", rgb.height()),
        })?,
    );
    jpeg_encoder::Encoder::new(&mut bytes, quality)
        .encode(rgb.as_raw(), w, h, jpeg_encoder::ColorType::Rgb)
        .map_err(invalid)?;
    Ok(bytes)
}

/// Whether sequence `index` is already complete in `dir`.
pub fn sequence_done(dir: &Path, index: usize) -> bool {
    dir.join(sequence_name(index)).join("labels.npz").exists()
}

/// Writes `meta.json`, or checks that an existing one has the same settings (resuming).
pub fn write_or_check_meta(dir: &Path, settings: &SynthSettings) -> Result<(), DatasetError> {
    settings.check().map_err(DatasetError::Settings)?;
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let path = dir.join("meta.json");
    let meta = Meta {
        format_version: FORMAT_VERSION,
        calibration: match &settings.camera {
            None => BUILTIN_CALIBRATION.into(),
            Some(c) => format!("{} (in settings.camera)", c.name()),
        },
        settings: settings.clone(),
    };
    if path.exists() {
        let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        let old: Meta = serde_json::from_str(&text).map_err(|e| DatasetError::Invalid {
            path: path.clone(),
            message: e.to_string(),
        })?;
        if old != meta {
            return Err(DatasetError::Invalid { path, message: "a dataset with other settings is already here; choose another --out or delete it".into() });
        }
        return Ok(());
    }
    let tmp = dir.join(".meta.json.tmp");
    std::fs::write(
        &tmp,
        serde_json::to_string_pretty(&meta).expect("serialisable"),
    )
    .map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, &path).map_err(io_err(&path))
}

/// Reads `meta.json`.
pub fn read_meta(dir: &Path) -> Result<Meta, DatasetError> {
    let path = dir.join("meta.json");
    if !path.exists() {
        let message = if dir.is_dir() {
            "not a synthetic dataset: it has no meta.json (`egomocap synth --out DIR` makes one)"
        } else {
            "no such folder"
        };
        return Err(DatasetError::Invalid {
            path: dir.to_path_buf(),
            message: message.into(),
        });
    }
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    let meta: Meta = serde_json::from_str(&text).map_err(|e| DatasetError::Invalid {
        path: path.clone(),
        message: e.to_string(),
    })?;
    if meta.format_version != FORMAT_VERSION {
        return Err(DatasetError::Invalid {
            path,
            message: format!(
                "format version {} (this egomocap reads {FORMAT_VERSION})",
                meta.format_version
            ),
        });
    }
    Ok(meta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::test_settings::{settings, sources};
    use egomocap_geometry::{FisheyeCamera, OcamCalib};
    use egomocap_skeleton::Joint;

    use crate::dataset::{generate_sequence, ray_table};
    #[test]
    fn same_seed_same_bytes_and_labels_round_trip() {
        let (s, src) = (settings(), sources());
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        for d in [&a, &b] {
            write_or_check_meta(d, &s).unwrap();
            let rays = ray_table(&s).unwrap();
            for i in 0..s.sequences {
                let (imgs, labels, info) = generate_sequence(&s, &src, &[], &rays, i);
                write_sequence(d, i, &imgs, &labels, &info).unwrap();
            }
        }
        for i in 0..2 {
            let name = sequence_name(i);
            for file in [
                "depth/000003.png",
                "segmentation/000003.png",
                "labels.npz",
                "info.json",
                "images/000000.jpg",
                "images/000005.jpg",
            ] {
                let (x, y) = (
                    std::fs::read(a.join(&name).join(file)).unwrap(),
                    std::fs::read(b.join(&name).join(file)).unwrap(),
                );
                assert!(
                    x == y,
                    "{name}/{file} differs between two runs with one seed"
                );
            }
        }
        // Depth and segmentation agree: body pixels are nearer than 2 m, and nothing-hit is 0.
        let depth = image::open(a.join("seq_00000/depth/000000.png"))
            .unwrap()
            .to_luma16();
        let parts = image::open(a.join("seq_00000/segmentation/000000.png"))
            .unwrap()
            .to_luma8();
        let mut body_pixels = 0;
        for (d, p) in depth.pixels().zip(parts.pixels()) {
            if (1..=14).contains(&p.0[0]) {
                body_pixels += 1;
                assert!(
                    d.0[0] > 0 && d.0[0] < 2000,
                    "a body pixel {} mm away",
                    d.0[0]
                );
            }
            if p.0[0] == 0 {
                assert_eq!(d.0[0], 0);
            }
        }
        assert!(body_pixels > 1000);
        let labels = SequenceLabels::read(&a.join("seq_00000/labels.npz")).unwrap();
        let (_, again, _) = generate_sequence(&s, &src, &[], &ray_table(&s).unwrap(), 0);
        assert_eq!(labels, again);
        assert_eq!(labels.frames(), 6);
        // 3D labels reproject to the 2D labels through the camera model.
        let cam = OcamCalib::builtin_01_12();
        for f in 0..6 {
            for j in 0..15 {
                let p = Joint::new(
                    labels.body[[f, j, 0]].into(),
                    labels.body[[f, j, 1]].into(),
                    labels.body[[f, j, 2]].into(),
                );
                let px = cam.project(p).unwrap();
                assert!(
                    (px.x - f64::from(labels.body_uv[[f, j, 0]])).abs() < 0.01
                        && (px.y - f64::from(labels.body_uv[[f, j, 1]])).abs() < 0.01
                );
            }
        }
        // Resuming with other settings is refused.
        let mut other = s.clone();
        other.frames = 7;
        assert!(write_or_check_meta(&a, &other).is_err());
        assert_eq!(read_meta(&a).unwrap().settings, s);
    }
}
