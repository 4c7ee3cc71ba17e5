//! What FisheyeViT sees of a fisheye image: the mosaic of its undistorted tangent-plane
//! patches, their outlines on the fisheye image, and single patches sampled finely enough to
//! inspect their straight edges.

use egomocap_geometry::preprocess::{Preprocess, IMAGENET_MEAN, IMAGENET_STD};
use egomocap_geometry::sampling::{rgb_samples_to_image, BilinearPlan};
use egomocap_geometry::{AnyCamera, FisheyeCamera, PatchGrid, Pixel, Resampled, TangentFrame};
use image::{Rgb, RgbImage};

use crate::draw;
use crate::error::{bad_input, Result};

/// A calibrated camera seen through the image's crop and resize.
pub type Camera = Resampled<AnyCamera>;

/// Where the patches are sampled from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PatchSource {
    /// The preprocessed 256² network input, exactly as the network samples it.
    Network,
    /// The full-resolution masked image.
    Full,
}

/// The reference preprocessing for the camera's image size.
pub fn preprocess_for(cam: &Camera) -> Result<Preprocess> {
    let size = cam.image_size();
    Preprocess::for_image_size(size).ok_or_else(|| {
        bad_input!(
            "the camera's image is {}×{}: FisheyeViT needs images at least as wide as tall",
            size.0,
            size.1
        )
    })
}

/// The N×N mosaic of M×M patches: patch n = j·N + i at column i, row j.
pub fn mosaic(
    pre: &Preprocess,
    masked: &RgbImage,
    grid: &PatchGrid,
    source: PatchSource,
) -> RgbImage {
    let (n, m) = (grid.spec.patches, grid.spec.patch_size);
    let samples: Vec<[f32; 3]> = match source {
        PatchSource::Full => BilinearPlan::new(
            &grid.pixels,
            masked.width() as usize,
            masked.height() as usize,
        )
        .sample_rgb(masked),
        PatchSource::Network => {
            // Exactly what the network sees: the normalised 256² input sampled at the reference's
            // indices, zero padding in normalised space (the ImageNet mean colour), shown as RGB.
            let input = pre.normalise(&pre.crop_and_resize(masked));
            let side = pre.input_side as usize;
            let plan = BilinearPlan::new(&grid.input_indices(pre.input_side), side, side);
            let patches = plan.sample_planar_grouped(&input, m * m);
            (0..grid.pixels.len())
                .map(|idx| {
                    let (patch, s) = (idx / (m * m), idx % (m * m));
                    std::array::from_fn(|c| {
                        let v = patches[(patch * 3 + c) * m * m + s];
                        (v * IMAGENET_STD[c] + IMAGENET_MEAN[c]) * 255.0
                    })
                })
                .collect()
        }
    };
    let side = (n * m) as u32;
    let mut layout = vec![[0.0f32; 3]; samples.len()];
    for (idx, s) in samples.iter().enumerate() {
        let (patch, r, k) = (idx / (m * m), (idx / m) % m, idx % m);
        let (i, j) = (patch % n, patch / n);
        layout[(j * m + r) * n * m + i * m + k] = *s;
    }
    rgb_samples_to_image(&layout, side, side)
}

/// The fisheye image with every patch centre, the outline of every second patch in each
/// direction, and the disc mask's rim.
pub fn overlay(cam: &Camera, pre: &Preprocess, image: &RgbImage, grid: &PatchGrid) -> RgbImage {
    let (w, h) = cam.image_size();
    let mut img = if image.dimensions() == (w, h) {
        image.clone()
    } else {
        egomocap_geometry::image_ops::resize_bilinear(image, w, h)
    };
    // Dim the picture so the outlines stand out.
    for p in img.pixels_mut() {
        for c in p.0.iter_mut() {
            *c = (u16::from(*c) * 3 / 5) as u8;
        }
    }
    let rim: Vec<Pixel> = (0..=360)
        .map(|d| {
            let a = f64::from(d).to_radians();
            let (cx, cy) = pre.mask_centre;
            Pixel::new(
                cx as f64 + pre.mask_radius as f64 * a.cos(),
                cy as f64 + pre.mask_radius as f64 * a.sin(),
            )
        })
        .collect();
    draw::polyline(&mut img, &rim, Rgb([128, 128, 128]));
    let (n, m) = (grid.spec.patches, grid.spec.patch_size);
    for patch in 0..n * n {
        let (i, j) = (patch % n, patch / n);
        let (centre, _) = grid.spec.centre_and_up((w, h), i, j);
        let colour = draw::hue(i as f64 / n as f64 * 0.85 + if j % 2 == 0 { 0.0 } else { 0.07 });
        draw::dot(&mut img, centre, 2, colour);
        // Neighbouring patches overlap (±11.3° each, 12° apart for the paper's grid): outline
        // every second patch in each direction so that the outlines stay readable.
        if i % 2 == 1 || j % 2 == 1 {
            continue;
        }
        let px = grid.patch(patch);
        let at = |r: usize, k: usize| px[r * m + k];
        let mut outline: Vec<Pixel> = (0..m).map(|k| at(0, k)).collect();
        outline.extend((0..m).map(|r| at(r, m - 1)));
        outline.extend((0..m).rev().map(|k| at(m - 1, k)));
        outline.extend((0..m).rev().map(|r| at(r, 0)));
        draw::polyline(&mut img, &outline, colour);
    }
    img
}

/// A contact sheet of selected patches (`(i, j)` = patch column, row) of `grid`'s shape, each
/// sampled at `side × side` from the full-resolution image, so straight edges can be inspected.
pub fn detail_sheet(
    cam: &Camera,
    masked: &RgbImage,
    grid: &PatchGrid,
    picks: &[(usize, usize)],
    side: usize,
) -> Result<RgbImage> {
    let mut tiles = Vec::with_capacity(picks.len());
    for &(i, j) in picks {
        let (centre, up) = grid.spec.centre_and_up(cam.image_size(), i, j);
        let (frame, _) = TangentFrame::from_centre_and_up(cam, centre, up)
            .map_err(|e| bad_input!("patch ({i}, {j}): {e}"))?;
        let pixels = frame
            .grid(cam, grid.spec.half_extent, side, side)
            .map_err(|e| bad_input!("patch ({i}, {j}): {e}"))?;
        let samples = BilinearPlan::new(&pixels, masked.width() as usize, masked.height() as usize)
            .sample_rgb(masked);
        tiles.push(rgb_samples_to_image(&samples, side as u32, side as u32));
    }
    Ok(draw::contact_sheet(&tiles, 6, Rgb([40, 40, 40])))
}
