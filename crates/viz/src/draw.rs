//! Drawing helpers for the pictures the commands write.

use egomocap_geometry::Pixel;
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_line_segment_mut};

/// A fully saturated colour of hue `h` in [0, 1).
pub fn hue(h: f64) -> Rgb<u8> {
    let h6 = (h.rem_euclid(1.0)) * 6.0;
    let x = 1.0 - ((h6 % 2.0) - 1.0).abs();
    let (r, g, b) = match h6 as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    let to = |c: f64| (c * 255.0).round() as u8;
    Rgb([to(r), to(g), to(b)])
}

/// Draws a polyline through `points`; segments with a non-finite end are skipped.
pub fn polyline(img: &mut RgbImage, points: &[Pixel], colour: Rgb<u8>) {
    for w in points.windows(2) {
        if w.iter()
            .all(|p| p.iter().all(|c| c.is_finite() && c.abs() < 1e6))
        {
            draw_line_segment_mut(
                img,
                (w[0].x as f32, w[0].y as f32),
                (w[1].x as f32, w[1].y as f32),
                colour,
            );
        }
    }
}

/// A filled dot of `radius` pixels.
pub fn dot(img: &mut RgbImage, at: Pixel, radius: i32, colour: Rgb<u8>) {
    if at.iter().all(|c| c.is_finite() && c.abs() < 1e6) {
        draw_filled_circle_mut(
            img,
            (at.x.round() as i32, at.y.round() as i32),
            radius,
            colour,
        );
    }
}

/// Enlarges an image by an integer factor, nearest neighbour.
pub fn zoom(img: &RgbImage, factor: u32) -> RgbImage {
    if factor <= 1 {
        return img.clone();
    }
    image::imageops::resize(
        img,
        img.width() * factor,
        img.height() * factor,
        image::imageops::FilterType::Nearest,
    )
}

/// Tiles of one size laid out in a near-square grid with `gap` pixels between and around them.
pub fn contact_sheet(tiles: &[RgbImage], gap: u32, background: Rgb<u8>) -> RgbImage {
    let cols = (tiles.len() as f64).sqrt().ceil().max(1.0) as u32;
    grid(tiles, cols, gap, background)
}

/// Tiles of one size laid out row by row in `cols` columns, `gap` pixels between and around them.
pub fn grid(tiles: &[RgbImage], cols: u32, gap: u32, background: Rgb<u8>) -> RgbImage {
    let (tw, th) = tiles.first().map_or((1, 1), |t| t.dimensions());
    let cols = cols.max(1);
    let rows = (tiles.len() as u32).div_ceil(cols).max(1);
    let mut out =
        RgbImage::from_pixel(cols * (tw + gap) + gap, rows * (th + gap) + gap, background);
    for (i, t) in tiles.iter().enumerate() {
        let (x, y) = (
            gap + (i as u32 % cols) * (tw + gap),
            gap + (i as u32 / cols) * (th + gap),
        );
        image::imageops::replace(&mut out, t, i64::from(x), i64::from(y));
    }
    out
}

/// Where pixel `p` of an image lands in its `zoom`× enlargement ([`zoom`]): image pixel x
/// covers tile pixels [z·x, z·x + z), so centres map to centres.
pub fn zoomed(p: Pixel, zoom: u32) -> Pixel {
    let z = f64::from(zoom);
    Pixel::new((p.x + 0.5) * z - 0.5, (p.y + 0.5) * z - 0.5)
}

/// Draws a skeleton's `chains` (joint indices, e.g. `BODY_CHAINS`) onto `tile`, a `zoom`×
/// enlargement of the image `camera` describes: each joint (camera frame, metres) is
/// projected, and joints the camera cannot project break their chain there. `bold`: lines two
/// pixels wide and a dot on each joint (a body); else one pixel, no dots (a hand's small bones).
pub fn skeleton<C: egomocap_geometry::FisheyeCamera>(
    tile: &mut RgbImage,
    camera: &C,
    zoom: u32,
    joints: &[egomocap_skeleton::Joint],
    chains: &[&[usize]],
    colour: Rgb<u8>,
    bold: bool,
) {
    let px: Vec<Option<Pixel>> = joints
        .iter()
        .map(|j| camera.project(*j).ok().map(|p| zoomed(p, zoom)))
        .collect();
    skeleton_at(tile, &px, chains, colour, bold);
}

/// Draws `chains` between joints already placed on `tile` (`None`: not drawable, breaking its
/// chain there); `bold` as [`skeleton`].
pub fn skeleton_at(
    tile: &mut RgbImage,
    px: &[Option<Pixel>],
    chains: &[&[usize]],
    colour: Rgb<u8>,
    bold: bool,
) {
    let offsets: &[Pixel] = if bold {
        for p in px.iter().flatten() {
            dot(tile, *p, 2, colour);
        }
        // Two pixels wide, so that the lines survive a viewer's downscaling.
        &[
            Pixel::new(0.0, 0.0),
            Pixel::new(1.0, 0.0),
            Pixel::new(0.0, 1.0),
        ]
    } else {
        &[Pixel::new(0.0, 0.0)]
    };
    for chain in chains {
        for seg in chain.windows(2) {
            if let (Some(a), Some(b)) = (px[seg[0]], px[seg[1]]) {
                for d in offsets {
                    polyline(tile, &[a + *d, b + *d], colour);
                }
            }
        }
    }
}
