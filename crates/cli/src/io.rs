//! Files in and out: calibrations, images, NumPy arrays. Every output is written to a temporary
//! file beside its destination and renamed into place, so a crash never leaves half a file.

use std::path::Path;

use anyhow::{Context, Result};
use egomocap_geometry::{
    load_camera, AnyCamera, FisheyeCamera, ImageTransform, OcamCalib, Resampled,
};
use egomocap_skeleton::Joint;
use image::RgbImage;
use ndarray::{Array3, ArrayD};

use crate::args::{CalibArgs, ViewArgs};
use crate::bad_input;

/// The camera a command works with: the calibrated model seen through the image's crop/resize.
pub type Camera = Resampled<AnyCamera>;

/// Loads `--calib` (or the built-in 01_12 camera) and applies `--crop` / `--resize`.
pub fn camera(args: &CalibArgs) -> Result<Camera> {
    let base = match &args.calib {
        Some(path) => load_camera(path)?,
        None => AnyCamera::Ocam(OcamCalib::builtin_01_12()),
    };
    let size = base.image_size();
    let mut transform = ImageTransform::resize(size, size);
    if let Some([x, y, w, h]) = args.crop {
        if w == 0 || h == 0 || x.saturating_add(w) > size.0 || y.saturating_add(h) > size.1 {
            return Err(bad_input!(
                "--crop {x},{y},{w},{h} does not fit the calibrated {}×{} image",
                size.0,
                size.1
            ));
        }
        transform = ImageTransform::crop((x, y), (w, h));
    }
    if let Some([w, h]) = args.resize {
        if w == 0 || h == 0 {
            return Err(bad_input!(
                "--resize {w},{h}: width and height must be positive"
            ));
        }
        transform = transform.then_resize((w, h));
    }
    Resampled::new(base, transform).map_err(|e| bad_input!("{e}"))
}

/// Writes through a temporary file in the destination's folder, then renames it into place.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating folder {dir:?}"))?;
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let result = write(&tmp).and_then(|()| {
        std::fs::rename(&tmp, path).with_context(|| format!("moving {tmp:?} to {path:?}"))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("writing {path:?}"))
}

/// Writes a PNG atomically.
pub fn write_png(path: &Path, image: &RgbImage) -> Result<()> {
    write_atomic(path, |tmp| {
        image
            .save_with_format(tmp, image::ImageFormat::Png)
            .map_err(anyhow::Error::from)
    })
}

/// Writes a run's loss curve as `dir/loss.png`; returns its path.
pub fn write_loss_curve(dir: &Path, curve: &RgbImage) -> Result<std::path::PathBuf> {
    let png = dir.join("loss.png");
    write_png(&png, curve)?;
    Ok(png)
}

/// Writes a `.npy` atomically.
pub fn write_npy<A: ndarray_npy::WritableElement>(path: &Path, array: &ArrayD<A>) -> Result<()> {
    write_atomic(path, |tmp| {
        ndarray_npy::write_npy(tmp, array).map_err(anyhow::Error::from)
    })
}

/// Reads an image as 8-bit RGB; the error names the file.
pub fn read_image(path: &Path) -> Result<RgbImage> {
    Ok(egomocap_viz::dataset::read_image(path)?)
}

/// Reads `(F, J, 3)` joints from a `.npy` of floats (float64, float32 or float16, as NumPy
/// saved them); a NaN or infinity is refused with its frame, joint and coordinate. Errors name
/// the file.
pub fn read_joints(path: &Path) -> Result<Vec<Vec<Joint>>> {
    if is_zip(path) {
        return Err(zip_hint(path));
    }
    // A header that claims more numbers than the file holds is refused before anything is
    // allocated for them (egomocap-npy checks it first).
    let array: Array3<f64> = egomocap_npy::read_npy_f64(path, egomocap_npy::Finite::Allowed)
        .map_err(|e| bad_input!("{e}: expected a NumPy .npy file of floats of shape (F, J, 3)"))?;
    if let Some(((f, j, c), v)) = array.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(bad_input!(
            "{}: frame {f} joint {j} is {v} (coordinate {c}, index [{f}, {j}, {c}]); joints \
             must be finite",
            path.display()
        ));
    }
    let (frames, joints, dims) = array.dim();
    if dims != 3 {
        return Err(bad_input!(
            "{path:?}: expected shape (F, J, 3), got ({frames}, {joints}, {dims})"
        ));
    }
    Ok(array
        .outer_iter()
        .map(|frame| {
            frame
                .outer_iter()
                .map(|j| Joint::new(j[0], j[1], j[2]))
                .collect()
        })
        .collect())
}

/// An `.npz` given where one `.npy` array belongs: the command that reads it.
fn zip_hint(path: &Path) -> anyhow::Error {
    bad_input!(
        "{path:?} is an .npz archive, not one .npy array: score a pose file with \
         `egomocap eval poses --pred FILE --data DATASET`, or save one of its arrays as .npy"
    )
}

/// Whether the file starts like a zip archive (NumPy's `.npz`).
fn is_zip(path: &Path) -> bool {
    use std::io::Read;
    let mut magic = [0u8; 4];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok_and(|()| magic == *b"PK\x03\x04")
}

/// Draws the pose file `args.pred` over its frames under `args.input`
/// (`egomocap_viz::sheet::PoseSheet`) and writes the sheet `args.out`, and with `args.each`
/// every frame's picture into that folder. Returns the frames on the sheet and how the
/// camera was chosen.
pub fn write_pose_sheet(args: &ViewArgs) -> Result<(usize, String)> {
    use rayon::prelude::*;
    let poses = egomocap_nets::posefile::Poses::read(&args.pred).map_err(|e| bad_input!("{e}"))?;
    let (camera, camera_name) =
        egomocap_pipeline::camera::frames_camera(args.calib.as_deref(), &args.input)?;
    let sheet = egomocap_viz::sheet::PoseSheet::new(
        &poses,
        &args.pred,
        &args.input,
        (camera, &camera_name),
        args.truth,
        args.side,
    )?;
    let (picture, tiles) = sheet.sheet(args.tiles as usize, &args.pred)?;
    write_png(&args.out, &picture)?;
    if let Some(dir) = &args.each {
        std::fs::create_dir_all(dir).map_err(|e| bad_input!("{}: {e}", dir.display()))?;
        let n = poses.frames();
        let bar = indicatif::ProgressBar::new(n as u64);
        (0..n).into_par_iter().try_for_each(|f| -> Result<()> {
            let name = poses.frames[f].replace(['/', '\\'], "_");
            let name = Path::new(&name).with_extension("png");
            write_png(&dir.join(name), &sheet.picture(f)?)?;
            bar.inc(1);
            Ok(())
        })?;
        bar.finish_and_clear();
        eprintln!("wrote {} pictures to {}", n, dir.display());
    }
    Ok((tiles, camera_name))
}
