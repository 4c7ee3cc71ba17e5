//! `egomocap undistort`: the mosaic of undistorted FisheyeViT patches, and the patch outlines on
//! the fisheye image.

use std::path::Path;

use anyhow::Result;
use egomocap_geometry::preprocess::Preprocess;
use egomocap_geometry::PatchGrid;
use image::RgbImage;

use crate::args::UndistortArgs;
use crate::bad_input;
use crate::io::{self, Camera};
use egomocap_viz::draw;
use egomocap_viz::undistort::{mosaic, overlay, preprocess_for, PatchSource};

pub fn run(args: &UndistortArgs) -> Result<()> {
    let cam = io::camera(&args.calib)?;
    let grid = crate::load::patch_grid(&cam, &args.grid)?;
    let image = io::read_image(&args.image)?;
    let pre = preprocess_for(&cam)?;
    let masked = pre
        .crop_circle(&image)
        .map_err(|e| bad_input!("{:?}: {e}", args.image))?;
    let source = match args.source {
        crate::args::PatchSource::Network => PatchSource::Network,
        crate::args::PatchSource::Full => PatchSource::Full,
    };
    let mosaic = mosaic(&pre, &masked, &grid, source);
    io::write_png(&args.out, &draw::zoom(&mosaic, args.zoom))?;
    eprintln!(
        "wrote {:?} ({}×{} patches)",
        args.out, grid.spec.patches, grid.spec.patches
    );
    if let Some(path) = &args.overlay {
        let path = path.clone().unwrap_or_else(|| overlay_path_for(&args.out));
        write_overlay(&path, &cam, &pre, &image, &grid)?;
    }
    Ok(())
}

/// `dir/name.png` → `dir/name_overlay.png`.
fn overlay_path_for(out: &Path) -> std::path::PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    out.with_file_name(format!("{stem}_overlay.png"))
}

fn write_overlay(
    path: &Path,
    cam: &Camera,
    pre: &Preprocess,
    image: &RgbImage,
    grid: &PatchGrid,
) -> Result<()> {
    io::write_png(path, &overlay(cam, pre, image, grid))?;
    eprintln!("wrote {path:?}");
    Ok(())
}
