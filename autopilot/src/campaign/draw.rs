//! Drawing the campaign's plants around a base plant: each physical parameter scaled by its
//! own factor, uniform in `[1 - spread, 1 + spread]`, from a seeded ChaCha stream per plant.

use std::collections::BTreeMap;

use hal::PlantParams;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// How the factors are distributed (as the report states it).
pub const DISTRIBUTION: &str = "uniform";

/// How many times a ball inertia factor is drawn again before it is clamped to the bound.
const INERTIA_REDRAWS: usize = 1000;

/// A ball's moment of inertia is at most a thin shell's, `2/3 m r^2` (all its mass at `r`).
pub const BALL_INERTIA_MAX_RATIO: f64 = 2.0 / 3.0;

/// A relative spread in (0, 1): each factor lies in `[1 - spread, 1 + spread]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Spread(f64);

impl Spread {
    /// A spread, if it is a finite number strictly between 0 and 1 (a factor must stay above
    /// zero for masses, inertias and time constants to stay physical).
    ///
    /// # Errors
    /// The value and what is allowed.
    pub fn new(value: f64) -> Result<Self, String> {
        if value.is_finite() && value > 0.0 && value < 1.0 {
            Ok(Self(value))
        } else {
            Err(format!(
                "{value} is not a spread: give a fraction strictly between 0 and 1, e.g. 0.25 \
                 (each factor is drawn in [1 - spread, 1 + spread])"
            ))
        }
    }

    /// The fraction.
    pub fn value(self) -> f64 {
        self.0
    }
}

impl std::str::FromStr for Spread {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let value: f64 = text
            .parse()
            .map_err(|_| format!("`{text}` is not a number: give a spread such as 0.25"))?;
        Self::new(value)
    }
}

/// One scaled value of a plant: its field in the plant file and how to reach it.
struct Scaled {
    field: &'static str,
    get: fn(&mut PlantParams) -> &mut f64,
}

/// The parameters the campaign varies, in the order their factors are drawn. The robot's
/// geometry (radii, wheel latitude, steps per revolution, trackball resolution) is what the
/// autopilot is told (`BALL_RADIUS`, `WHEEL_LAT_DEG`, `TRK_CPI`), so it stays the base plant's.
const SCALED: [Scaled; 12] = [
    Scaled {
        field: "ball.mass",
        get: |p| &mut p.ball.mass,
    },
    Scaled {
        field: "ball.inertia",
        get: |p| &mut p.ball.inertia,
    },
    Scaled {
        field: "wheel.inertia",
        get: |p| &mut p.wheel.inertia,
    },
    Scaled {
        field: "body.mass",
        get: |p| &mut p.body.mass,
    },
    Scaled {
        field: "body.com_height",
        get: |p| &mut p.body.com_height,
    },
    Scaled {
        field: "body.inertia",
        get: |p| &mut p.body.inertia,
    },
    Scaled {
        field: "friction.ball",
        get: |p| &mut p.friction.ball,
    },
    Scaled {
        field: "friction.body",
        get: |p| &mut p.friction.body,
    },
    Scaled {
        field: "motor.servo_time_constant",
        get: |p| &mut p.motor.servo_time_constant,
    },
    Scaled {
        field: "imu.tilt_sigma_deg",
        get: |p| &mut p.imu.tilt_sigma_deg,
    },
    Scaled {
        field: "imu.rate_sigma_dps",
        get: |p| &mut p.imu.rate_sigma_dps,
    },
    Scaled {
        field: "trackball.noise_counts",
        get: |p| &mut p.trackball.noise_counts,
    },
];

/// The plant-file fields the campaign scales.
pub fn scaled_fields() -> impl Iterator<Item = &'static str> {
    SCALED.iter().map(|s| s.field)
}

/// One drawn plant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DrawnPlant {
    /// Its place in the campaign, from 0.
    pub index: usize,
    /// The seed of its run's sensor noise (`ballbot sitl --seed`).
    pub seed: u64,
    /// The factor each scaled field was multiplied by.
    pub factors: BTreeMap<&'static str, f64>,
    /// Notes on values kept physical (a ball inertia drawn again, or clamped).
    pub notes: Vec<String>,
    /// The plant, every value.
    pub plant: PlantParams,
}

/// Plant `index` of a campaign seeded `seed` around `base`. Each plant has its own ChaCha8
/// stream (the campaign seed, stream `index`), so plant `i` is the same whatever the number of
/// plants, and the first 8 plants of a 50-plant campaign are the 8 of `--plants 8`.
pub fn draw_plant(base: &PlantParams, spread: Spread, seed: u64, index: usize) -> DrawnPlant {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64);
    let s = spread.value();
    let mut plant = base.clone();
    let mut factors = BTreeMap::new();
    for scaled in &SCALED {
        let factor = rng.random_range((1.0 - s)..=(1.0 + s));
        *(scaled.get)(&mut plant) *= factor;
        factors.insert(scaled.field, factor);
    }
    let mut notes = Vec::new();
    keep_ball_physical(base, s, &mut rng, &mut plant, &mut factors, &mut notes);
    // The sensor noise seed comes last so that adding a scaled field changes it visibly.
    let sim_seed = u64::from(rng.next_u32());
    DrawnPlant {
        index,
        seed: sim_seed,
        factors,
        notes,
        plant,
    }
}

/// A ball heavier in inertia than a thin shell of its mass is not a ball: draw the inertia's
/// factor again (up to [`INERTIA_REDRAWS`] times), then clamp it to the bound.
fn keep_ball_physical(
    base: &PlantParams,
    s: f64,
    rng: &mut ChaCha8Rng,
    plant: &mut PlantParams,
    factors: &mut BTreeMap<&'static str, f64>,
    notes: &mut Vec<String>,
) {
    let bound = |p: &PlantParams| BALL_INERTIA_MAX_RATIO * p.ball.mass * p.ball.radius.powi(2);
    let mut redraws = 0;
    while plant.ball.inertia > bound(plant) && redraws < INERTIA_REDRAWS {
        let factor = rng.random_range((1.0 - s)..=(1.0 + s));
        plant.ball.inertia = base.ball.inertia * factor;
        factors.insert("ball.inertia", factor);
        redraws += 1;
    }
    if plant.ball.inertia > bound(plant) {
        plant.ball.inertia = bound(plant);
        factors.insert("ball.inertia", plant.ball.inertia / base.ball.inertia);
        notes.push("ball.inertia clamped to a thin shell's 2/3 m r^2".to_string());
    } else if redraws > 0 {
        notes.push(format!(
            "ball.inertia drawn {} times: above a thin shell's 2/3 m r^2 before",
            redraws + 1
        ));
    }
}

/// `n` plants of a campaign.
pub fn draw_plants(base: &PlantParams, spread: Spread, seed: u64, n: usize) -> Vec<DrawnPlant> {
    (0..n).map(|i| draw_plant(base, spread, seed, i)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spread_outside_zero_to_one_is_refused_with_what_is_allowed() {
        for bad in ["0", "1", "-0.1", "1.5", "NaN", "inf", "a quarter"] {
            let err = bad.parse::<Spread>().unwrap_err();
            assert!(
                err.contains("0 and 1") || err.contains("not a number"),
                "{bad}: {err}"
            );
        }
        assert_eq!("0.25".parse::<Spread>().unwrap().value(), 0.25);
    }

    #[test]
    fn every_factor_lies_in_the_spread_and_every_plant_is_physical() {
        let base = PlantParams::default();
        let spread = Spread::new(0.25).unwrap();
        for drawn in draw_plants(&base, spread, 1, 200) {
            assert_eq!(drawn.factors.len(), SCALED.len());
            for (field, f) in &drawn.factors {
                assert!(
                    (0.75..=1.25).contains(f),
                    "plant {}: {field} x{f}",
                    drawn.index
                );
            }
            drawn.plant.validate("drawn").unwrap();
            let p = &drawn.plant;
            assert!(p.ball.inertia <= BALL_INERTIA_MAX_RATIO * p.ball.mass * p.ball.radius.powi(2));
            // What is not scaled is the base plant's.
            assert_eq!(p.ball.radius, base.ball.radius);
            assert_eq!(p.wheel.latitude_deg, base.wheel.latitude_deg);
            assert_eq!(p.imu.tilt_bias_deg, base.imu.tilt_bias_deg);
            assert!((p.body.mass / base.body.mass - drawn.factors["body.mass"]).abs() < 1e-12);
        }
    }

    #[test]
    fn the_same_seed_draws_the_same_plants_and_a_plant_does_not_depend_on_how_many() {
        let base = PlantParams::default();
        let spread = Spread::new(0.25).unwrap();
        let eight = draw_plants(&base, spread, 7, 8);
        assert_eq!(eight, draw_plants(&base, spread, 7, 8));
        assert_eq!(eight[..], draw_plants(&base, spread, 7, 50)[..8]);
        assert_ne!(eight, draw_plants(&base, spread, 8, 8));
        assert_ne!(eight[0].plant, eight[1].plant);
        assert_ne!(eight[0].seed, eight[1].seed);
    }

    #[test]
    fn a_wide_spread_keeps_the_ball_inside_a_thin_shell() {
        let base = PlantParams::default();
        let spread = Spread::new(0.9).unwrap();
        let plants = draw_plants(&base, spread, 3, 300);
        assert!(plants.iter().any(|d| !d.notes.is_empty()));
        for d in plants {
            let p = &d.plant;
            assert!(p.ball.inertia <= BALL_INERTIA_MAX_RATIO * p.ball.mass * p.ball.radius.powi(2));
            p.validate("drawn").unwrap();
        }
    }
}
