//! The OCamCalib toolbox's `calib_results.txt` (Scaramuzza's MATLAB toolbox and its C/Python
//! ports): five sections of numbers, each after `#` comment lines, in this order —
//!
//! 1. the DIRECT polynomial (`ocam_model.ss`, used by `cam2world`): its length, then the
//!    coefficients of ρ⁰, ρ¹, …;
//! 2. the inverse polynomial (`ocam_model.invpol`, used by `world2cam`): its length, then the
//!    coefficients of θ⁰, θ¹, …;
//! 3. the centre as **row, column** (`xc`, `yc`), 0-based;
//! 4. the affine parameters `c`, `d`, `e`;
//! 5. the image size as **height, width**.
//!
//! The toolbox's camera axes are (row, column, z) with z along `ss(ρ)`, negative in front of
//! the lens; this crate's are (column, row, −z), a proper rotation of them, so the polynomials
//! carry over unchanged (`ss` is `polynomialC2W`, `invpol` is `polynomialW2C`) and only the
//! centre, the size and the stretch change order ([`OcamCalib::with_stretch`]).

use super::{CalibrationError, FisheyeCamera, ImageTransform, OcamCalib};
use crate::Pixel;

const SECTIONS: [&str; 5] = [
    "the DIRECT polynomial (ocam_model.ss: length, then coefficients)",
    "the inverse polynomial (ocam_model.invpol: length, then coefficients)",
    "the centre (row, column)",
    "the affine parameters (c, d, e)",
    "the image size (height, width)",
];

/// Whether `text` looks like a `calib_results.txt` rather than JSON: its first character that
/// is not white space is not `{`.
pub fn looks_like_ocam_txt(text: &str) -> bool {
    text.trim_start().chars().next().is_some_and(|c| c != '{')
}

impl OcamCalib {
    /// Parses the OCamCalib toolbox's `calib_results.txt` (module docs); `name` becomes the
    /// camera's name. Lines starting with `#` are comments; the numbers are read in order, the
    /// polynomials' lengths saying where each ends, so blank lines and line breaks do not
    /// matter. Errors name the line and the section.
    pub fn from_ocam_txt_str(text: &str, name: &str) -> Result<Self, CalibrationError> {
        let mut numbers = Numbers::new(text)?;
        let ss = numbers.polynomial(0)?;
        let invpol = numbers.polynomial(1)?;
        let centre = numbers.take(2, 2)?;
        let affine = numbers.take(3, 3)?;
        let size = numbers.take(4, 2)?;
        numbers.finish()?;
        let size = super::ocam::image_size_from([size[1], size[0]])?;
        // Row/column → column/row: the centre, and the stretch [c d; e 1] on (row, column),
        // which on (column, row) reads u = x + e·y, v = d·x + c·y.
        OcamCalib::new(
            name,
            size,
            Pixel::new(centre[1], centre[0]),
            ss,
            invpol,
            None,
        )?
        .with_stretch([affine[0], affine[1], affine[2]])
    }
}

impl OcamCalib {
    /// The toolbox's `calib_results.txt` of this camera (the module docs' layout), numbers
    /// written so that [`OcamCalib::from_ocam_txt_str`] reads them back exactly. Only the
    /// calibrated radius is not kept: the file has no field for it, and a reader takes half the
    /// smaller image side.
    pub fn to_ocam_txt(&self) -> String {
        let list = |v: &[f64]| {
            let numbers: Vec<String> = v.iter().map(|c| format!("{c:e}")).collect();
            format!("{} {}", v.len(), numbers.join(" "))
        };
        let c = self.principal_point();
        let [sc, sd, se] = self.stretch();
        let (w, h) = self.image_size();
        format!(
            "#polynomial coefficients for the DIRECT mapping function (ocam_model.ss in MATLAB). \
             These are used by cam2world\n\n{}\n\n\
             #polynomial coefficients for the inverse mapping function (ocam_model.invpol in \
             MATLAB). These are used by world2cam\n\n{}\n\n\
             #center: \"row\" and \"column\", starting from 0 (C convention)\n\n{:e} {:e}\n\n\
             #affine parameters \"c\", \"d\", \"e\"\n\n{sc:e} {sd:e} {se:e}\n\n\
             #image size: \"height\" and \"width\"\n\n{h} {w}\n",
            list(self.c2w()),
            list(self.w2c()),
            c.y,
            c.x,
        )
    }

    /// The same lens for an image made from the calibrated one by `transform` (a crop, then a
    /// resize), as an OCamCalib model of its own whose pixels are the derived image's: the
    /// centre moves as the pixels do (`ImageTransform::forward`), the polynomials are those of
    /// the lens scaled by the horizontal factor `s` (`ss[i]·s^(1−i)`, `invpol[i]·s`), and a
    /// resize that scales the rows by `r` times more than the columns multiplies the stretch's
    /// `c` and `d` by `r`. Exact: its rays are the [`super::Resampled`] camera's. Errors if the
    /// transform is degenerate.
    pub fn transformed(&self, transform: &ImageTransform) -> Result<Self, CalibrationError> {
        let t = transform;
        t.check()
            .map_err(|e| CalibrationError::field("transform", e.to_string()))?;
        let (sx, sy) = t.scale();
        let r = sy / sx;
        let c2w = self
            .c2w()
            .iter()
            .enumerate()
            .map(|(i, c)| c * sx.powi(1 - i as i32))
            .collect();
        let w2c = self.w2c().iter().map(|c| c * sx).collect();
        let [c, d, e] = self.stretch();
        OcamCalib::new(
            format!(
                "{} (resampled to {}×{})",
                self.name(),
                t.output.0,
                t.output.1
            ),
            t.output,
            t.forward(self.principal_point()),
            c2w,
            w2c,
            Some(self.valid_radius() * sx),
        )?
        .with_stretch([c * r, d * r, e])
    }
}

/// The file's numbers in order, each with its line.
struct Numbers {
    values: Vec<(usize, f64)>,
    next: usize,
}

impl Numbers {
    fn new(text: &str) -> Result<Self, CalibrationError> {
        let mut values = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let trimmed = line.trim();
            if trimmed.starts_with('#') {
                continue;
            }
            for token in trimmed.split_whitespace() {
                match token.parse::<f64>() {
                    Ok(v) if v.is_finite() => values.push((i + 1, v)),
                    _ => {
                        return Err(syntax(format!(
                            "line {}: {token:?} is not a finite number (an OCamCalib \
                             calib_results.txt holds {}, after # comment lines)",
                            i + 1,
                            SECTIONS.join("; ")
                        )))
                    }
                }
            }
        }
        Ok(Numbers { values, next: 0 })
    }

    /// The next `n` numbers, for section `k`.
    fn take(&mut self, k: usize, n: usize) -> Result<Vec<f64>, CalibrationError> {
        let end = self.next + n;
        if end > self.values.len() {
            let after = match self.values.last() {
                Some((line, _)) => format!("the file ends at line {line}"),
                None => "the file has no numbers".to_string(),
            };
            return Err(syntax(format!(
                "{} needs {n} numbers, but {after} after {} of them",
                SECTIONS[k],
                self.values.len() - self.next
            )));
        }
        let taken = self.values[self.next..end]
            .iter()
            .map(|&(_, v)| v)
            .collect();
        self.next = end;
        Ok(taken)
    }

    /// A length, then that many coefficients, for section `k`.
    fn polynomial(&mut self, k: usize) -> Result<Vec<f64>, CalibrationError> {
        let line = self.values.get(self.next).map(|&(line, _)| line);
        let length = self.take(k, 1)?[0];
        if length.fract() != 0.0 || !(1.0..=64.0).contains(&length) {
            return Err(syntax(format!(
                "line {}: {} starts with its length, a whole number from 1 to 64, got {length}",
                line.unwrap_or(0),
                SECTIONS[k]
            )));
        }
        self.take(k, length as usize)
    }

    fn finish(&self) -> Result<(), CalibrationError> {
        match self.values.get(self.next) {
            None => Ok(()),
            Some((line, v)) => Err(syntax(format!(
                "line {line}: {v} comes after the last section, {}; the polynomials' lengths \
                 may be wrong",
                SECTIONS[4]
            ))),
        }
    }
}

fn syntax(message: String) -> CalibrationError {
    CalibrationError::Syntax {
        path: None,
        message,
    }
}
