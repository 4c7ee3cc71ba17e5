//! `egomocap patch-grid`: FisheyeViT's sampling grid as `(N·N, M, M, 2)` float64.

use anyhow::Result;
use egomocap_geometry::preprocess::Preprocess;
use egomocap_geometry::PatchGrid;
use ndarray::{ArrayD, IxDyn};

use crate::args::PatchGridArgs;
use crate::io;

pub fn run(args: &PatchGridArgs) -> Result<()> {
    let cam = io::camera(&args.calib)?;
    let grid = crate::load::patch_grid(&cam, &args.grid)?;
    let array = to_array(&grid, args.normalised);
    io::write_npy(&args.out, &array)?;
    if let Some(path) = &args.frames {
        io::write_npy(path, &frames_array(&grid))?;
    }
    eprintln!(
        "wrote {:?}: {} patches of {}×{} samples, l = {}",
        args.out,
        grid.frames.len(),
        grid.spec.patch_size,
        grid.spec.patch_size,
        grid.spec.half_extent
    );
    if let Some(line) = spacing_summary(&grid, Preprocess::default().input_side) {
        eprintln!("{line}");
    }
    Ok(())
}

/// One line on how finely the patches read the image: the median and 10–90 % range of the
/// patches' sample spacing (`PatchGrid::sample_spacing`) over the patches whose samples all
/// lie inside the image, in full-resolution pixels and in pixels of the `input_side`² network
/// input (the image's smaller side maps onto it). `None` when no patch lies wholly inside.
fn spacing_summary(grid: &PatchGrid, input_side: u32) -> Option<String> {
    let (w, h) = (f64::from(grid.image_size.0), f64::from(grid.image_size.1));
    let inside = |n: usize| {
        grid.patch(n)
            .iter()
            .all(|p| p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0)
    };
    let mut spacing: Vec<f64> = grid
        .sample_spacing()
        .into_iter()
        .enumerate()
        .filter(|&(n, _)| inside(n))
        .map(|(_, s)| s)
        .collect();
    if spacing.is_empty() {
        return None;
    }
    spacing.sort_by(f64::total_cmp);
    let at = |q: f64| spacing[(q * (spacing.len() - 1) as f64).round() as usize];
    let per_input = w.min(h) / f64::from(input_side);
    Some(format!(
        "samples {:.1} px apart in the median patch (10–90 %: {:.1}–{:.1}) over the {} patches inside the image: {:.2} px of the {input_side}² network input ({:.2}–{:.2})",
        at(0.5),
        at(0.1),
        at(0.9),
        spacing.len(),
        at(0.5) / per_input,
        at(0.1) / per_input,
        at(0.9) / per_input,
    ))
}

/// `[n, 3, 3]`: each patch's rotation `[right | down | ray]` (columns), camera frame.
pub fn frames_array(grid: &PatchGrid) -> ArrayD<f64> {
    let flat: Vec<f64> = grid
        .frames
        .iter()
        .flat_map(|f| {
            let r = f.rotation();
            (0..3).flat_map(move |row| (0..3).map(move |col| r[(row, col)]))
        })
        .collect();
    ArrayD::from_shape_vec(IxDyn(&[grid.frames.len(), 3, 3]), flat).expect("9 values per patch")
}

/// `[n, row, col, (u, v)]`, pixels or the reference's normalised values.
pub fn to_array(grid: &PatchGrid, normalised: bool) -> ArrayD<f64> {
    let (n, m) = (grid.spec.patches, grid.spec.patch_size);
    let values = if normalised {
        grid.normalised()
    } else {
        grid.pixels.clone()
    };
    let flat: Vec<f64> = values.iter().flat_map(|p| [p.x, p.y]).collect();
    ArrayD::from_shape_vec(IxDyn(&[n * n, m, m, 2]), flat).expect("N²·M²·2 values")
}
