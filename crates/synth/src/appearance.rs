//! How a subject looks: skin, clothes, hair. Colours are linear RGB in [0, 1].

use rand::Rng;

/// Linear RGB colour in [0, 1].
pub type Colour = [f32; 3];

/// Clothing below the waist.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bottom {
    Trousers,
    Shorts,
    Skirt,
}

/// A procedural surface pattern.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    Solid,
    /// Stripes `period` metres apart along the surface's first axis, second colour `colour`.
    Stripes {
        period: f64,
        colour: Colour,
    },
    /// Checks of `size` metres.
    Checks {
        size: f64,
        colour: Colour,
    },
}

/// Skin, clothes and hair of one subject.
#[derive(Debug, Clone, PartialEq)]
pub struct Appearance {
    pub skin: Colour,
    pub shirt: Colour,
    pub shirt_pattern: Pattern,
    pub long_sleeves: bool,
    pub bottom: Bottom,
    pub bottom_colour: Colour,
    pub shoes: Colour,
    pub hair: Colour,
    /// Hair covering the back of the head down to the neck.
    pub long_hair: bool,
}

fn lerp(a: Colour, b: Colour, t: f32) -> Colour {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn random_colour<R: Rng>(rng: &mut R) -> Colour {
    // Saturated and muted colours alike, never pure black or white.
    let base: Colour = [
        rng.gen_range(0.05..0.95),
        rng.gen_range(0.05..0.95),
        rng.gen_range(0.05..0.95),
    ];
    let grey = (base[0] + base[1] + base[2]) / 3.0;
    lerp(base, [grey; 3], rng.gen_range(0.0..0.7))
}

impl Appearance {
    /// A random appearance. Skin tones span the human range, from very light to very dark.
    pub fn sample<R: Rng>(rng: &mut R) -> Self {
        let light: Colour = [0.93, 0.76, 0.64];
        let dark: Colour = [0.22, 0.13, 0.08];
        let skin = lerp(light, dark, rng.gen_range(0.0..1.0));
        let shirt = random_colour(rng);
        let shirt_pattern = match rng.gen_range(0..4) {
            0 => Pattern::Stripes {
                period: rng.gen_range(0.02..0.08),
                colour: random_colour(rng),
            },
            1 => Pattern::Checks {
                size: rng.gen_range(0.02..0.06),
                colour: random_colour(rng),
            },
            _ => Pattern::Solid,
        };
        let bottom = match rng.gen_range(0..6) {
            0 => Bottom::Shorts,
            1 => Bottom::Skirt,
            _ => Bottom::Trousers,
        };
        let hair_tones: [Colour; 5] = [
            [0.05, 0.04, 0.03],
            [0.25, 0.15, 0.08],
            [0.55, 0.4, 0.2],
            [0.8, 0.7, 0.45],
            [0.6, 0.6, 0.6],
        ];
        Appearance {
            skin,
            shirt,
            shirt_pattern,
            long_sleeves: rng.gen_bool(0.5),
            bottom,
            bottom_colour: random_colour(rng),
            shoes: lerp([0.05; 3], random_colour(rng), rng.gen_range(0.0..0.6)),
            hair: hair_tones[rng.gen_range(0..hair_tones.len())],
            long_hair: rng.gen_bool(0.3),
        }
    }
}
