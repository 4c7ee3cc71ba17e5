//! Charts with a title, labelled axes, tick values and a legend: the loss curves of every
//! training command and the demo's per-frame errors. Text is drawn with DejaVu Sans Mono,
//! embedded in the binary (licence: `assets/DejaVuSansMono-LICENSE.txt`), so the pictures need
//! no system font.

use ab_glyph::{FontRef, PxScale};
use egomocap_geometry::Pixel;
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_rect_mut, draw_hollow_rect_mut, draw_text_mut, text_size};
use imageproc::rect::Rect;

use crate::draw::{dot, polyline};

static FONT: &[u8] = include_bytes!("../assets/DejaVuSansMono.ttf");

/// The embedded font, parsed once (every tick value and label draws with it).
fn font() -> &'static FontRef<'static> {
    static PARSED: std::sync::OnceLock<FontRef<'static>> = std::sync::OnceLock::new();
    PARSED.get_or_init(|| FontRef::try_from_slice(FONT).expect("the embedded font parses"))
}

/// How values map to an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    /// Logarithmic; values below the chart's floor are drawn at it.
    Log,
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    Line,
    Dots,
}

/// One series: `(x, y)` points, drawn in `colour`, named `label` in the legend.
#[derive(Debug, Clone)]
pub struct Series<'a> {
    pub label: &'a str,
    pub points: Vec<(f64, f64)>,
    pub colour: Rgb<u8>,
    pub mark: Mark,
}

/// A chart; [`Chart::render`] draws it.
#[derive(Debug, Clone)]
pub struct Chart<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub y_scale: Scale,
    /// Smallest value drawn on a log scale (ignored on a linear one).
    pub log_floor: f64,
    pub series: Vec<Series<'a>>,
}

const WIDTH: u32 = 900;
const HEIGHT: u32 = 500;
const LEFT: f64 = 80.0;
const RIGHT: f64 = 25.0;
const TOP: f64 = 60.0;
const BOTTOM: f64 = 55.0;
const TICK_PX: f32 = 14.0;
const LABEL_PX: f32 = 16.0;
const TITLE_PX: f32 = 19.0;
const INK: Rgb<u8> = Rgb([40, 40, 40]);
const GRID: Rgb<u8> = Rgb([225, 225, 225]);

/// The smallest of 1, 2, 5 × 10^k that is at least `raw` (> 0).
fn nice_step(raw: f64) -> f64 {
    let base = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * base)
        .find(|s| *s >= raw * (1.0 - 1e-12))
        .unwrap_or(10.0 * base)
}

/// Ticks of a linear axis covering `lo..=hi`, about six of them: the axis range widened to
/// whole steps, and the tick values.
pub fn linear_ticks(lo: f64, hi: f64) -> (f64, f64, Vec<f64>) {
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 1.0, lo + 1.0)
    };
    let step = nice_step((hi - lo) / 6.0);
    let (a, b) = ((lo / step).floor(), (hi / step).ceil());
    let ticks = (0..=(b - a) as i64)
        .map(|k| (a + k as f64) * step)
        .collect();
    (a * step, b * step, ticks)
}

/// Ticks of a log axis covering `lo..=hi` (both > 0): the range widened to whole decades, and
/// the ticks — every decade, plus 2 and 5 times each when the range spans at most two decades.
pub fn log_ticks(lo: f64, hi: f64) -> (f64, f64, Vec<f64>) {
    let a = lo.log10().floor();
    let b = hi.log10().ceil().max(a + 1.0);
    let fine = b - a <= 2.0;
    let mut ticks = Vec::new();
    for k in (a as i32)..=(b as i32) {
        let d = 10f64.powi(k);
        ticks.push(d);
        if fine && f64::from(k) < b {
            ticks.extend([2.0 * d, 5.0 * d]);
        }
    }
    (10f64.powf(a), 10f64.powf(b), ticks)
}

/// A tick value with as many decimals as the spacing `step` needs ("0.2", "150", "1e-3" style
/// values as "0.001").
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = (-step.abs().log10().floor()).max(0.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

fn text(img: &mut RgbImage, x: f64, y: f64, px: f32, s: &str, colour: Rgb<u8>) {
    draw_text_mut(
        img,
        colour,
        x as i32,
        y as i32,
        PxScale::from(px),
        font(),
        s,
    );
}

fn text_width(px: f32, s: &str) -> f64 {
    f64::from(text_size(PxScale::from(px), font(), s).0)
}

impl Chart<'_> {
    /// The chart as a 900 × 500 picture.
    pub fn render(&self) -> RgbImage {
        let (w, h) = (f64::from(WIDTH), f64::from(HEIGHT));
        let mut img = RgbImage::from_pixel(WIDTH, HEIGHT, Rgb([255, 255, 255]));
        let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
        let points: Vec<(f64, f64)> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().filter(finite).copied())
            .collect();
        let fold = |f: fn(f64, f64) -> f64, start: f64, pick: fn(&(f64, f64)) -> f64| {
            points.iter().map(pick).fold(start, f)
        };
        let (x_lo, x_hi) = if points.is_empty() {
            (0.0, 1.0)
        } else {
            (
                fold(f64::min, f64::INFINITY, |p| p.0),
                fold(f64::max, f64::NEG_INFINITY, |p| p.0),
            )
        };
        // The x axis spans the data exactly (steps, frames), with the round ticks inside it.
        let (x_lo, x_hi) = if x_hi > x_lo {
            (x_lo, x_hi)
        } else {
            (x_lo - 1.0, x_lo + 1.0)
        };
        let x_ticks: Vec<f64> = linear_ticks(x_lo, x_hi)
            .2
            .into_iter()
            .filter(|t| (x_lo - 1e-9..=x_hi + 1e-9).contains(t))
            .collect();
        let floor = self.log_floor.max(f64::MIN_POSITIVE);
        let (y_lo, y_hi, y_ticks) = match self.y_scale {
            Scale::Linear => {
                let lo = fold(f64::min, 0.0, |p| p.1);
                let hi = fold(f64::max, lo + 1e-9, |p| p.1);
                linear_ticks(lo, hi)
            }
            Scale::Log => {
                let lo = fold(f64::min, f64::INFINITY, |p| p.1).max(floor);
                let hi = fold(f64::max, floor, |p| p.1);
                log_ticks(lo.min(hi), hi)
            }
        };
        let (px0, px1, py0, py1) = (LEFT, w - RIGHT, TOP, h - BOTTOM);
        let to_x = |x: f64| px0 + (px1 - px0) * (x - x_lo) / (x_hi - x_lo);
        let to_y = |y: f64| match self.y_scale {
            Scale::Linear => py1 - (py1 - py0) * (y - y_lo) / (y_hi - y_lo),
            Scale::Log => {
                py1 - (py1 - py0) * (y.max(floor).log10() - y_lo.log10())
                    / (y_hi.log10() - y_lo.log10())
            }
        };
        // Grid and tick values.
        let y_step = match self.y_scale {
            Scale::Linear => y_ticks.get(1).map_or(1.0, |t| t - y_ticks[0]),
            Scale::Log => f64::NAN,
        };
        for &t in &y_ticks {
            let y = to_y(t);
            polyline(&mut img, &[Pixel::new(px0, y), Pixel::new(px1, y)], GRID);
            let s = tick_label(t, if y_step.is_nan() { t } else { y_step });
            let x = px0 - 8.0 - text_width(TICK_PX, &s);
            text(&mut img, x, y - 8.0, TICK_PX, &s, INK);
        }
        let x_step = match x_ticks.as_slice() {
            [a, b, ..] => b - a,
            _ => x_hi - x_lo,
        };
        for &t in &x_ticks {
            let x = to_x(t);
            polyline(
                &mut img,
                &[Pixel::new(x, py1), Pixel::new(x, py1 + 5.0)],
                INK,
            );
            let s = tick_label(t, x_step);
            text(
                &mut img,
                x - text_width(TICK_PX, &s) / 2.0,
                py1 + 8.0,
                TICK_PX,
                &s,
                INK,
            );
        }
        polyline(
            &mut img,
            &[
                Pixel::new(px0, py0),
                Pixel::new(px0, py1),
                Pixel::new(px1, py1),
            ],
            INK,
        );
        // Labels.
        text(&mut img, 8.0, py0 - 26.0, LABEL_PX, self.y_label, INK);
        let xl = (px0 + px1) / 2.0 - text_width(LABEL_PX, self.x_label) / 2.0;
        text(&mut img, xl, h - 26.0, LABEL_PX, self.x_label, INK);
        let tl = w / 2.0 - text_width(TITLE_PX, self.title) / 2.0;
        text(&mut img, tl, 10.0, TITLE_PX, self.title, Rgb([0, 0, 0]));
        // Data.
        let mut drawn = Vec::new();
        for s in &self.series {
            let pts: Vec<Pixel> = s
                .points
                .iter()
                .filter(finite)
                .map(|&(x, y)| Pixel::new(to_x(x), to_y(y)))
                .collect();
            match s.mark {
                Mark::Line => polyline(&mut img, &pts, s.colour),
                Mark::Dots => pts.iter().for_each(|p| dot(&mut img, *p, 4, s.colour)),
            }
            drawn.extend(pts);
        }
        self.legend(&mut img, (px0, py0, px1, py1), &drawn);
        img
    }

    /// Names and marks of the series, boxed in the corner of the plot `area` (x0, y0, x1, y1,
    /// pixels) that hides the fewest of the `drawn` points.
    fn legend(&self, img: &mut RgbImage, area: (f64, f64, f64, f64), drawn: &[Pixel]) {
        let named: Vec<&Series> = self.series.iter().filter(|s| !s.label.is_empty()).collect();
        if named.is_empty() {
            return;
        }
        let line_h = 20.0;
        let wide = named
            .iter()
            .map(|s| text_width(TICK_PX, s.label))
            .fold(0.0, f64::max);
        let (bw, bh) = (wide + 50.0, line_h * named.len() as f64 + 10.0);
        let (x0, y0) = legend_corner(drawn, area, bw, bh);
        let rect = Rect::at(x0 as i32, y0 as i32).of_size(bw as u32, bh as u32);
        draw_filled_rect_mut(img, rect, Rgb([255, 255, 255]));
        draw_hollow_rect_mut(img, rect, Rgb([190, 190, 190]));
        for (i, s) in named.iter().enumerate() {
            let y = y0 + 5.0 + line_h * i as f64 + line_h / 2.0;
            match s.mark {
                Mark::Line => {
                    for dy in [-0.5, 0.5] {
                        let p = [Pixel::new(x0 + 8.0, y + dy), Pixel::new(x0 + 34.0, y + dy)];
                        polyline(img, &p, s.colour);
                    }
                }
                Mark::Dots => dot(img, Pixel::new(x0 + 21.0, y), 4, s.colour),
            }
            text(img, x0 + 42.0, y - 8.0, TICK_PX, s.label, INK);
        }
    }
}

/// The top-left pixel of a `bw × bh` box in a corner of the plot `area` (x0, y0, x1, y1), 8
/// pixels in from its edges: the corner whose box covers the fewest of `points`, in the order
/// top right, top left, bottom right, bottom left on ties.
fn legend_corner(points: &[Pixel], area: (f64, f64, f64, f64), bw: f64, bh: f64) -> (f64, f64) {
    let (x0, y0, x1, y1) = area;
    let corners = [
        (x1 - bw - 8.0, y0 + 8.0),
        (x0 + 8.0, y0 + 8.0),
        (x1 - bw - 8.0, y1 - bh - 8.0),
        (x0 + 8.0, y1 - bh - 8.0),
    ];
    let covered = |&(cx, cy): &(f64, f64)| {
        points
            .iter()
            .filter(|p| (cx..=cx + bw).contains(&p.x) && (cy..=cy + bh).contains(&p.y))
            .count()
    };
    corners
        .iter()
        .min_by_key(|c| covered(c))
        .copied()
        .unwrap_or(corners[0])
}

/// `img` under a dark strip with one line of white text per entry of `lines` (a contact
/// sheet's legend).
pub fn with_caption(img: &RgbImage, lines: &[&str]) -> RgbImage {
    let line_h = 24u32;
    // A line wider than the picture (a one-frame sheet, a long path) breaks at its spaces.
    let room = img.width().saturating_sub(20).max(1);
    let lines: Vec<String> = lines
        .iter()
        .flat_map(|l| wrapped(l, room, LABEL_PX))
        .collect();
    let strip = line_h * lines.len() as u32 + 10;
    let mut out = RgbImage::from_pixel(img.width(), img.height() + strip, Rgb([20, 20, 20]));
    image::imageops::replace(&mut out, img, 0, i64::from(strip));
    for (i, l) in lines.iter().enumerate() {
        let y = 6.0 + f64::from(line_h) * i as f64;
        text(&mut out, 10.0, y, LABEL_PX, l, Rgb([245, 245, 245]));
    }
    out
}

/// `line` broken at spaces into pieces at most `width` pixels wide at `px` (a word wider than
/// that stays whole on its own line); an empty line stays one empty line.
fn wrapped(line: &str, width: u32, px: f32) -> Vec<String> {
    let fits = |s: &str| text_size(PxScale::from(px), font(), s).0 <= width;
    let mut out: Vec<String> = Vec::new();
    let mut current = String::new();
    for word in line.split(' ') {
        let candidate = if current.is_empty() {
            word.to_string()
        } else {
            format!("{current} {word}")
        };
        if current.is_empty() || fits(&candidate) {
            current = candidate;
        } else {
            out.push(std::mem::replace(&mut current, word.to_string()));
        }
    }
    out.push(current);
    out
}

/// Writes `s` at (`x`, `y`) (top left, pixels) in white on a dark box, readable on any image.
pub fn label(img: &mut RgbImage, x: i32, y: i32, s: &str) {
    let (w, h) = text_size(PxScale::from(TICK_PX), font(), s);
    let rect = Rect::at(x, y).of_size(w + 8, h + 8);
    draw_filled_rect_mut(img, rect, Rgb([20, 20, 20]));
    text(
        img,
        f64::from(x + 4),
        f64::from(y + 2),
        TICK_PX,
        s,
        Rgb([245, 245, 245]),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn captions_wider_than_the_picture_break_at_spaces() {
        let caption =
            "poses.npz: 1 of 1 frames; body red, hands orange (dark: flagged out of view)";
        let pieces = wrapped(caption, 300, LABEL_PX);
        assert!(pieces.len() >= 2, "{pieces:?}");
        assert_eq!(pieces.join(" "), caption);
        for p in &pieces {
            assert!(
                text_size(PxScale::from(LABEL_PX), font(), p).0 <= 300,
                "{p:?}"
            );
        }
        assert_eq!(
            wrapped(caption, 10_000, LABEL_PX),
            vec![caption.to_string()]
        );
        assert_eq!(wrapped("", 300, LABEL_PX), vec![String::new()]);
        let one_word = wrapped(
            "/a/very/long/path/without/any/space/in/it.npz ok",
            50,
            LABEL_PX,
        );
        assert_eq!(one_word[0], "/a/very/long/path/without/any/space/in/it.npz");
        // The strip grows by a line per piece.
        let img = RgbImage::new(320, 10);
        let one = with_caption(&img, &["short"]).height();
        assert_eq!(
            with_caption(&img, &[caption]).height(),
            one + 24 * (pieces.len() as u32 - 1)
        );
    }

    #[test]
    fn linear_ticks_are_round_steps_covering_the_range() {
        // 157 / 6 = 26.2 → the next of 1, 2, 5 × 10^k is 50.
        assert_eq!(
            linear_ticks(0.0, 157.0),
            (0.0, 200.0, vec![0.0, 50.0, 100.0, 150.0, 200.0])
        );
        let (lo, hi, t) = linear_ticks(0.0, 1.0);
        assert_eq!((lo, hi, t.len()), (0.0, 1.0, 6));
        assert!((t[1] - 0.2).abs() < 1e-12);
        // Steps 1 to 2,150: 2,150 / 6 = 358 → 500.
        assert_eq!(linear_ticks(1.0, 2150.0).2.last(), Some(&2500.0));
        // One value: a range around it.
        assert_eq!(linear_ticks(3.0, 3.0).0, 2.0);
    }

    #[test]
    fn the_legend_goes_to_the_emptiest_corner() {
        let area = (0.0, 0.0, 100.0, 100.0);
        let (bw, bh) = (30.0, 20.0);
        // No data: the top right, 8 pixels in.
        assert_eq!(legend_corner(&[], area, bw, bh), (62.0, 8.0));
        // Data along the top: a bottom corner, the right one first.
        let top: Vec<Pixel> = (0..100).map(|x| Pixel::new(f64::from(x), 15.0)).collect();
        assert_eq!(legend_corner(&top, area, bw, bh), (62.0, 72.0));
        // Data in the top right and the bottom right: the top left.
        let right: Vec<Pixel> = (0..100).map(|y| Pixel::new(80.0, f64::from(y))).collect();
        assert_eq!(legend_corner(&right, area, bw, bh), (8.0, 8.0));
    }

    #[test]
    fn log_ticks_are_decades_with_twos_and_fives_on_short_ranges() {
        assert_eq!(
            log_ticks(120.0, 900.0),
            (100.0, 1000.0, vec![100.0, 200.0, 500.0, 1000.0])
        );
        assert_eq!(
            log_ticks(0.05, 300.0),
            (0.01, 1000.0, vec![0.01, 0.1, 1.0, 10.0, 100.0, 1000.0])
        );
    }

    #[test]
    fn tick_labels_carry_the_decimals_of_their_step() {
        assert_eq!(tick_label(150.0, 50.0), "150");
        assert_eq!(tick_label(0.4, 0.2), "0.4");
        assert_eq!(tick_label(0.001, 0.001), "0.001");
        assert_eq!(tick_label(-0.0, 0.5), "0.0");
    }

    fn ink_in(img: &RgbImage, x: std::ops::Range<u32>, y: std::ops::Range<u32>) -> usize {
        y.flat_map(|y| x.clone().map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&c| c < 120))
            .count()
    }

    #[test]
    fn a_chart_draws_its_data_where_the_axes_say_and_writes_its_text() {
        let red = Rgb([230, 20, 20]);
        let chart = |title: &'static str| Chart {
            title,
            x_label: "frame",
            y_label: "MPJPE (mm)",
            y_scale: Scale::Linear,
            log_floor: 1.0,
            series: vec![Series {
                label: "body network",
                points: vec![(0.0, 0.0), (10.0, 100.0)],
                colour: red,
                mark: Mark::Line,
            }],
        };
        let img = chart("errors").render();
        assert_eq!(img.dimensions(), (WIDTH, HEIGHT));
        // The ticks run 0..10 and 0..100, so (5, 50) is the middle of the plot area.
        let (cx, cy) = (
            (LEFT + (f64::from(WIDTH) - RIGHT - LEFT) / 2.0) as u32,
            (TOP + (f64::from(HEIGHT) - BOTTOM - TOP) / 2.0) as u32,
        );
        let near_red = (cy - 2..cy + 3)
            .flat_map(|y| (cx - 2..cx + 3).map(move |x| (x, y)))
            .any(|(x, y)| *img.get_pixel(x, y) == red);
        assert!(near_red, "the line passes through the plot's centre");
        // The title is drawn at the top centre, and only when there is one.
        let title_ink = |img: &RgbImage| ink_in(img, WIDTH / 2 - 60..WIDTH / 2 + 60, 5..35);
        assert!(title_ink(&img) > 20);
        assert_eq!(title_ink(&chart("").render()), 0);
        // Tick values left of the y axis and under the x axis.
        assert!(
            ink_in(
                &img,
                20..(LEFT as u32 - 4),
                TOP as u32..HEIGHT - BOTTOM as u32
            ) > 50
        );
        assert!(ink_in(&img, LEFT as u32..WIDTH - 30, HEIGHT - 50..HEIGHT - 30) > 50);
    }

    #[test]
    fn a_caption_adds_a_strip_of_text_above_the_image() {
        let img = RgbImage::from_pixel(300, 100, Rgb([0, 200, 0]));
        let out = with_caption(&img, &["green: true", "red: predicted"]);
        assert_eq!(out.dimensions(), (300, 100 + 2 * 24 + 10));
        // The image is moved down unchanged; the strip holds light text.
        assert_eq!(*out.get_pixel(150, 58 + 50), Rgb([0, 200, 0]));
        let light = (0..58)
            .flat_map(|y| (0..300).map(move |x| (x, y)))
            .filter(|&(x, y)| out.get_pixel(x, y).0.iter().all(|&c| c > 200))
            .count();
        assert!(light > 50, "{light} text pixels");
    }

    #[test]
    fn a_log_chart_places_decades_evenly_and_floors_small_values() {
        let blue = Rgb([20, 20, 230]);
        let img = Chart {
            title: "",
            x_label: "",
            y_label: "",
            y_scale: Scale::Log,
            log_floor: 10.0,
            series: vec![Series {
                label: "",
                points: vec![(0.0, 1.0), (1.0, 1000.0)],
                colour: blue,
                mark: Mark::Dots,
            }],
        }
        .render();
        // The floor lifts 1 to 10: the axis runs 10..1000, the first dot sits on its bottom.
        let bottom = (f64::from(HEIGHT) - BOTTOM) as u32;
        assert_eq!(*img.get_pixel(LEFT as u32, bottom - 1), blue);
        assert_eq!(*img.get_pixel(WIDTH - RIGHT as u32, TOP as u32 + 1), blue);
    }
}
