//! MakeHuman's macro parameters and a seeded sampler of adult subjects.

use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// MakeHuman's macro sliders, each in [0, 1] with default 0.5 (the races default to 1/3 each).
///
/// Only adults are supported: the baby and child targets are not shipped, so `age` must be
/// ≥ 0.5 (25 years; [`Shape::age_years`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape {
    /// 0 = female, 1 = male.
    pub gender: f64,
    /// 0.5 = 25 years, 1 = 90 years (linear in between).
    pub age: f64,
    /// 0 = min, 0.5 = average, 1 = max muscle.
    pub muscle: f64,
    /// 0 = min, 0.5 = average, 1 = max weight (body mass, not a skinning weight).
    pub weight: f64,
    /// 0 = MakeHuman's dwarf, 0.5 = average, 1 = its giant. The resulting height also depends on
    /// the other sliders; see [`crate::BodyModel::with_height_cm`].
    pub height: f64,
    /// 0 = uncommon, 0.5 = regular, 1 = ideal proportions.
    pub proportions: f64,
    /// Breast size (female targets only): 0 = min, 0.5 = average, 1 = max cup.
    pub cupsize: f64,
    /// Breast firmness (female targets only).
    pub firmness: f64,
    /// African, Asian and Caucasian proportions; rescaled to sum to 1.
    pub races: [f64; 3],
}

impl Default for Shape {
    /// MakeHuman's default human: every slider 0.5, races 1/3 each.
    fn default() -> Shape {
        Shape {
            gender: 0.5,
            age: 0.5,
            muscle: 0.5,
            weight: 0.5,
            height: 0.5,
            proportions: 0.5,
            cupsize: 0.5,
            firmness: 0.5,
            races: [1.0 / 3.0; 3],
        }
    }
}

impl Shape {
    /// The value of macro variable `name` (the names of `macro.json`); `race` has none.
    pub fn value(&self, name: &str) -> Option<f64> {
        Some(match name {
            "gender" => self.gender,
            "age" => self.age,
            "muscle" => self.muscle,
            "weight" => self.weight,
            "height" => self.height,
            "proportions" => self.proportions,
            "cupsize" => self.cupsize,
            "firmness" => self.firmness,
            // The race words are weighted from `races`; the slider value is unused.
            "race" => 0.0,
            _ => return None,
        })
    }

    /// Checks every slider is finite and in [0, 1], age ≥ 0.5, and the races are non-negative
    /// with a positive sum.
    pub fn validate(&self) -> Result<()> {
        let sliders = [
            ("gender", self.gender),
            ("age", self.age),
            ("muscle", self.muscle),
            ("weight", self.weight),
            ("height", self.height),
            ("proportions", self.proportions),
            ("cupsize", self.cupsize),
            ("firmness", self.firmness),
        ];
        for (n, v) in sliders {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::Shape(format!("{n} = {v} is outside [0, 1]")));
            }
        }
        if self.age < 0.5 {
            return Err(Error::Shape(format!(
                "age = {} ({:.0} years) needs the baby/child targets, which are not shipped; use age ≥ 0.5 (25 years)",
                self.age,
                1.0 + 48.0 * self.age
            )));
        }
        if self.races.iter().any(|r| !(r.is_finite() && *r >= 0.0))
            || self.races.iter().sum::<f64>() <= 0.0
        {
            return Err(Error::Shape(format!(
                "races = {:?} must be non-negative with a positive sum",
                self.races
            )));
        }
        Ok(())
    }

    /// Age in years by MakeHuman's scale (25 + 130 · (age − 0.5) for adults).
    pub fn age_years(&self) -> f64 {
        if self.age >= 0.5 {
            25.0 + 130.0 * (self.age - 0.5)
        } else {
            1.0 + 48.0 * self.age
        }
    }
}

/// A seeded sampler of adult subjects: gender near one end (a coin, then within 0.15 of 0 or 1),
/// age 25–70 years, muscle, weight and proportions around average, random race mix, and a body
/// height drawn uniformly from [`SubjectSampler::height_cm`] that the height slider is solved for.
#[derive(Debug, Clone)]
pub struct SubjectSampler {
    rng: ChaCha8Rng,
    /// Range of standing heights (skin Y extent, centimetres) drawn uniformly.
    pub height_cm: (f64, f64),
}

impl SubjectSampler {
    /// A sampler of heights 150–200 cm; the same seed gives the same subjects.
    pub fn new(seed: u64) -> SubjectSampler {
        SubjectSampler {
            rng: ChaCha8Rng::seed_from_u64(seed),
            height_cm: (150.0, 200.0),
        }
    }

    /// The next subject: its shape and its height in centimetres (skin Y extent of the morphed
    /// rest mesh).
    pub fn sample(&mut self, model: &crate::BodyModel) -> Result<(Shape, f64)> {
        let r = &mut self.rng;
        let male = r.gen_bool(0.5);
        let g = r.gen_range(0.0..0.15);
        let races = [
            r.gen_range(0.0..1.0),
            r.gen_range(0.0..1.0),
            r.gen_range(0.0..1.0),
        ];
        let shape = Shape {
            gender: if male { 1.0 - g } else { g },
            age: r.gen_range(0.5..0.85),
            muscle: r.gen_range(0.25..0.75),
            weight: r.gen_range(0.2..0.8),
            height: 0.5,
            proportions: r.gen_range(0.3..0.9),
            cupsize: r.gen_range(0.3..0.7),
            firmness: r.gen_range(0.3..0.7),
            // Keeps the sum positive (an all-zero draw would be refused).
            races: races.map(|x| x + 1e-3),
        };
        let cm = r.gen_range(self.height_cm.0..=self.height_cm.1);
        model.with_height_cm(&shape, cm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_refuses_children_and_out_of_range() {
        assert!(Shape::default().validate().is_ok());
        let e = Shape {
            age: 0.3,
            ..Shape::default()
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(e.contains("age = 0.3") && e.contains("not shipped"), "{e}");
        assert!(Shape {
            weight: 1.2,
            ..Shape::default()
        }
        .validate()
        .is_err());
        assert!(Shape {
            races: [0.0; 3],
            ..Shape::default()
        }
        .validate()
        .is_err());
        assert!(Shape {
            muscle: f64::NAN,
            ..Shape::default()
        }
        .validate()
        .is_err());
    }

    #[test]
    fn age_in_years() {
        let a = |age| Shape {
            age,
            ..Shape::default()
        };
        assert_eq!(a(0.5).age_years(), 25.0);
        assert_eq!(a(1.0).age_years(), 90.0);
    }
}
