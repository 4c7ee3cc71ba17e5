//! Pixel operations of the reference preprocessing that OpenCV provides there.

use image::RgbImage;

/// Bilinear resize with OpenCV's `INTER_LINEAR` pixel-centre convention:
/// source position `(x + 0.5)·(src/dst) − 0.5`, clamped at the borders, rounded half up.
///
/// For an exact integer reduction by 2k the result is bit-exact to OpenCV (every weight is a
/// multiple of 1/2); other factors may differ from OpenCV's 11-bit fixed-point arithmetic by 1.
pub fn resize_bilinear(src: &RgbImage, width: u32, height: u32) -> RgbImage {
    if (src.width() == 4 * width) && (src.height() == 4 * height) {
        return reduce_4x(src);
    }
    resize_bilinear_float(src, width, height)
}

/// The general path of [`resize_bilinear`], in f64 arithmetic.
pub(crate) fn resize_bilinear_float(src: &RgbImage, width: u32, height: u32) -> RgbImage {
    let xs = axis_taps(src.width(), width);
    let ys = axis_taps(src.height(), height);
    let raw = src.as_raw();
    let sw = src.width() as usize;
    let mut out = RgbImage::new(width, height);
    for (y, &(y0, y1, wy)) in ys.iter().enumerate() {
        for (x, &(x0, x1, wx)) in xs.iter().enumerate() {
            let px = |xx: usize, yy: usize, c: usize| f64::from(raw[(yy * sw + xx) * 3 + c]);
            let mut rgb = [0u8; 3];
            for (c, v) in rgb.iter_mut().enumerate() {
                let top = px(x0, y0, c) * (1.0 - wx) + px(x1, y0, c) * wx;
                let bottom = px(x0, y1, c) * (1.0 - wx) + px(x1, y1, c) * wx;
                *v = (top * (1.0 - wy) + bottom * wy + 0.5)
                    .floor()
                    .clamp(0.0, 255.0) as u8;
            }
            out.put_pixel(x as u32, y as u32, image::Rgb(rgb));
        }
    }
    out
}

fn axis_taps(src: u32, dst: u32) -> Vec<(usize, usize, f64)> {
    let scale = f64::from(src) / f64::from(dst);
    let last = src as usize - 1;
    (0..dst)
        .map(|x| {
            let pos = (f64::from(x) + 0.5) * scale - 0.5;
            let i0 = pos.floor();
            let frac = pos - i0;
            if i0 < 0.0 {
                (0, 0, 0.0)
            } else if i0 as usize >= last {
                (last, last, 0.0)
            } else {
                (i0 as usize, i0 as usize + 1, frac)
            }
        })
        .collect()
}

/// OpenCV `INTER_LINEAR` for an exact 4× reduction, in integers (reference-method §1.5 step 5):
/// `out[y,x] = (p[4y+1,4x+1] + p[4y+1,4x+2] + p[4y+2,4x+1] + p[4y+2,4x+2] + 2) >> 2`.
fn reduce_4x(src: &RgbImage) -> RgbImage {
    let (w, h) = (src.width() / 4, src.height() / 4);
    let sw = src.width() as usize;
    let raw = src.as_raw();
    let mut out = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h as usize {
        let r1 = (4 * y + 1) * sw;
        let r2 = (4 * y + 2) * sw;
        for x in 0..w as usize {
            let (c1, c2) = (4 * x + 1, 4 * x + 2);
            for c in 0..3 {
                let sum = u16::from(raw[(r1 + c1) * 3 + c])
                    + u16::from(raw[(r1 + c2) * 3 + c])
                    + u16::from(raw[(r2 + c1) * 3 + c])
                    + u16::from(raw[(r2 + c2) * 3 + c]);
                out.push(((sum + 2) >> 2) as u8);
            }
        }
    }
    RgbImage::from_raw(w, h, out).expect("size computed from the source")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upsampling_uses_pixel_centres_and_clamps_at_borders() {
        // [0, 100] → 4 px: source positions −0.25, 0.25, 0.75, 1.25 ⇒ 0, 25, 75, 100 (as cv2.resize).
        let src = RgbImage::from_raw(2, 1, vec![0, 0, 0, 100, 100, 100]).unwrap();
        let out = resize_bilinear(&src, 4, 1);
        let row: Vec<u8> = out.pixels().map(|p| p.0[0]).collect();
        assert_eq!(row, vec![0, 25, 75, 100]);
    }
}
