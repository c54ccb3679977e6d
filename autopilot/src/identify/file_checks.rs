//! What an experiment file must hold before identification reads it: arrays as long as `d`,
//! finite numbers, a sample period and an excitation period the loop can have run at, a plane
//! named `x` or `y` (it goes into output file names), and loop and excitation records that
//! describe a loop that could have run. Identification indexes the arrays by `d`'s length,
//! clamps by `u_max` and sizes its segments by `period / ts`: each check here stands in front of
//! one of those.

use crate::params::P;
use ballbot_control::identify::experiment::{
    Experiment, InnerRecord, LoopRecord, MultisineRecord, PlaneRecord,
};

/// The experiment format this build reads.
pub const VERSION: u32 = 1;
/// The longest excitation period accepted, s (an hour; the paper's is 100 s).
pub const PERIOD_MAX: f64 = 3600.0;
/// How far `period / ts` and `frequency * period` may be from whole numbers (the lines of a
/// periodic multisine fall on DFT bins of one period).
const WHOLE_TOLERANCE: f64 = 1e-3;

/// A field of an experiment that identification cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct InvalidField {
    /// Where: `ts`, `planes[1] (y).u[17]`, ...
    pub field: String,
    /// What is wrong and what is allowed.
    pub reason: String,
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> InvalidField {
    InvalidField {
        field: field.into(),
        reason: reason.into(),
    }
}

/// A finite number within `[min, max]`.
fn within(field: &str, value: f64, min: f64, max: f64, unit: &str) -> Result<(), InvalidField> {
    if value.is_finite() && value >= min && value <= max {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("{value} is outside {min} to {max} {unit}"),
        ))
    }
}

fn finite(field: &str, value: f64) -> Result<(), InvalidField> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, format!("{value} is not a finite number")))
    }
}

fn finite_all<'a>(field: &str, values: impl Iterator<Item = &'a f64>) -> Result<(), InvalidField> {
    // The field's name is written only for the value that is wrong.
    for (i, v) in values.enumerate() {
        if !v.is_finite() {
            finite(&format!("{field}[{i}]"), *v)?;
        }
    }
    Ok(())
}

/// Checks every field identification reads (see the module's documentation).
///
/// # Errors
/// The first field that is wrong, with the value and what is allowed.
pub fn validate(experiment: &Experiment) -> Result<(), InvalidField> {
    experiment.validate()
}

/// The checks, on the experiment and each of its parts.
trait Checks {
    fn validate(&self) -> Result<(), InvalidField>;
    fn validate_plane(&self, at: &str, record: &PlaneRecord) -> Result<(), InvalidField>;
    fn validate_multisine(&self, at: &str, m: &MultisineRecord) -> Result<(), InvalidField>;
}

impl Checks for Experiment {
    fn validate(&self) -> Result<(), InvalidField> {
        if self.version != VERSION {
            return Err(invalid(
                "version",
                format!(
                    "{} is not a format this build reads ({VERSION})",
                    self.version
                ),
            ));
        }
        // A recording is made at the loop rate: the sample period is one of LOOP_HZ's.
        let hz = P::LOOP_HZ.spec();
        within(
            "ts",
            self.ts,
            1.0 / hz.max,
            1.0 / hz.min,
            "s (LOOP_HZ's range)",
        )?;
        let r = P::BALL_RADIUS.spec();
        within("ball_radius", self.ball_radius, r.min, r.max, r.unit)?;
        within(
            "period",
            self.period,
            100.0 * self.ts,
            PERIOD_MAX,
            "s (100 samples to an hour)",
        )?;
        let samples = self.period / self.ts;
        if (samples - samples.round()).abs() > WHOLE_TOLERANCE {
            return Err(invalid(
                "period",
                format!(
                    "{} s is {samples} samples of ts = {} s: it must be a whole number",
                    self.period, self.ts
                ),
            ));
        }
        if self.planes.is_empty() {
            return Err(invalid("planes", "no plane was recorded"));
        }
        for (i, record) in self.planes.iter().enumerate() {
            if !matches!(record.plane.as_str(), "x" | "y") {
                return Err(invalid(
                    format!("planes[{i}].plane"),
                    format!("{:?} is not a plane: x or y", record.plane),
                ));
            }
            if self.planes[..i].iter().any(|r| r.plane == record.plane) {
                return Err(invalid(
                    format!("planes[{i}].plane"),
                    format!("plane {} is recorded twice", record.plane),
                ));
            }
            let at = format!("planes[{i}] ({})", record.plane);
            self.validate_plane(&at, record)?;
        }
        Ok(())
    }

    fn validate_plane(&self, at: &str, record: &PlaneRecord) -> Result<(), InvalidField> {
        let n = record.d.len();
        for (name, len) in [
            ("x", record.x.len()),
            ("u", record.u.len()),
            ("error", record.error.len()),
            ("integral", record.integral.len()),
        ] {
            if len != n {
                return Err(invalid(
                    format!("{at}.{name}"),
                    format!("{len} samples where d has {n}: every array needs d's length"),
                ));
            }
        }
        finite_all(&format!("{at}.d"), record.d.iter())?;
        finite_all(&format!("{at}.x"), record.x.iter().flatten())?;
        finite_all(&format!("{at}.u"), record.u.iter())?;
        finite_all(&format!("{at}.error"), record.error.iter())?;
        finite_all(&format!("{at}.integral"), record.integral.iter())?;
        if let Some(controller) = &record.controller {
            validate_controller(&format!("{at}.controller"), controller)?;
        }
        if let Some(multisine) = &record.multisine {
            self.validate_multisine(&format!("{at}.multisine"), multisine)?;
        }
        Ok(())
    }

    fn validate_multisine(&self, at: &str, m: &MultisineRecord) -> Result<(), InvalidField> {
        within(
            &format!("{at}.alpha"),
            m.alpha,
            0.0,
            P::ID_ALPHA.spec().max,
            "",
        )?;
        finite_all(&format!("{at}.amplitudes"), m.amplitudes.iter())?;
        finite_all(&format!("{at}.phases"), m.phases.iter())?;
        let nyquist = 0.5 / self.ts;
        for (i, f) in m.frequencies.iter().enumerate() {
            let field = format!("{at}.frequencies[{i}]");
            // A line must sit on a DFT bin of one period, above zero and below Nyquist.
            let resolution = 1.0 / self.period;
            if !(f.is_finite() && *f >= resolution && *f < nyquist) {
                return Err(invalid(
                    field,
                    format!("{f} Hz is outside {resolution} to {nyquist} Hz (one bin to Nyquist)"),
                ));
            }
            let bin = f * self.period;
            if (bin - bin.round()).abs() > WHOLE_TOLERANCE {
                return Err(invalid(
                    field,
                    format!(
                        "{f} Hz is not a whole number of cycles in the period ({bin} in {} s)",
                        self.period
                    ),
                ));
            }
        }
        Ok(())
    }
}

fn validate_controller(at: &str, c: &LoopRecord) -> Result<(), InvalidField> {
    let outer = P::BAL_K_Y.spec();
    for (i, k) in c.k.iter().enumerate() {
        within(&format!("{at}.k[{i}]"), *k, outer.min, outer.max, "")?;
    }
    let u = P::BAL_U_MAX.spec();
    within(&format!("{at}.u_max"), c.u_max, u.min, u.max, u.unit)?;
    let gain = |name: &str, value: f64, p: P| {
        let s = p.spec();
        within(&format!("{at}.inner.{name}"), value, s.min, s.max, s.unit)
    };
    match c.inner {
        InnerRecord::Pid { kp, ki, kd } => {
            gain("kp", kp, P::BAL_KP)?;
            gain("ki", ki, P::BAL_KI)?;
            gain("kd", kd, P::BAL_KD)?;
        }
        InnerRecord::P { kp } => gain("kp", kp, P::ID_KP)?,
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ballbot_control::identify::multisine::{Multisine, Phases};

    /// A small valid experiment: 2 periods of 1 s at 200 Hz, one plane.
    fn valid() -> Experiment {
        let n = 400;
        let ms = Multisine::paper(4.0, 0, Phases::Zero);
        let mut multisine = MultisineRecord::from(ms);
        multisine.frequencies = [1.0, 2.0, 3.0, 4.0, 5.0];
        Experiment {
            version: VERSION,
            ts: 0.005,
            ball_radius: 0.1085,
            period: 1.0,
            planes: vec![PlaneRecord {
                plane: "y".into(),
                controller: Some(LoopRecord {
                    k: [0.0, 2.0, 1.1, 0.05],
                    inner: InnerRecord::Pid {
                        kp: 4000.0,
                        ki: 40000.0,
                        kd: 0.0,
                    },
                    u_max: 8000.0,
                }),
                multisine: Some(multisine),
                d: vec![0.0; n],
                x: vec![[0.0; 4]; n],
                u: vec![0.0; n],
                error: vec![0.0; n],
                integral: vec![0.0; n],
            }],
        }
    }

    /// Breaks `valid()` with `edit` and returns the refusal.
    fn refusal(edit: impl FnOnce(&mut Experiment)) -> InvalidField {
        let mut e = valid();
        edit(&mut e);
        e.validate().expect_err("refused")
    }

    fn assert_names(err: &InvalidField, field: &str, reason: &str) {
        assert_eq!(err.field, field, "{err}");
        assert!(err.reason.contains(reason), "{err}");
    }

    #[test]
    fn a_valid_experiment_passes() {
        valid().validate().unwrap();
    }

    #[test]
    fn an_array_shorter_than_d_is_refused_by_name_and_plane() {
        let err = refusal(|e| e.planes[0].u.truncate(10));
        assert_names(&err, "planes[0] (y).u", "10 samples where d has 400");
        let err = refusal(|e| e.planes[0].x.pop().map(drop).unwrap());
        assert_names(&err, "planes[0] (y).x", "399 samples");
        let err = refusal(|e| e.planes[0].integral.push(0.0));
        assert_names(&err, "planes[0] (y).integral", "401 samples");
        let err = refusal(|e| e.planes[0].error.clear());
        assert_names(&err, "planes[0] (y).error", "0 samples");
    }

    #[test]
    fn a_negative_nan_or_zero_u_max_is_refused() {
        for bad in [-1.0, 0.0, f64::NAN, f64::INFINITY] {
            let err = refusal(|e| e.planes[0].controller.as_mut().unwrap().u_max = bad);
            assert_names(
                &err,
                "planes[0] (y).controller.u_max",
                "outside 100 to 100000",
            );
        }
    }

    #[test]
    fn a_zero_negative_or_absurd_sample_period_is_refused() {
        for bad in [0.0, -0.005, f64::NAN, 1e-9, 5.0] {
            let err = refusal(|e| e.ts = bad);
            assert_names(&err, "ts", "LOOP_HZ's range");
        }
    }

    #[test]
    fn a_period_of_too_few_samples_or_a_fraction_of_one_is_refused() {
        let err = refusal(|e| e.period = 0.1);
        assert_names(&err, "period", "100 samples to an hour");
        let err = refusal(|e| e.period = 1e300);
        assert_names(&err, "period", "100 samples to an hour");
        let err = refusal(|e| e.period = 1.0025);
        assert_names(&err, "period", "whole number");
    }

    #[test]
    fn a_plane_other_than_x_or_y_is_refused_before_it_names_a_file() {
        for bad in ["z", "Y", "../../etc/passwd", ""] {
            let err = refusal(|e| e.planes[0].plane = bad.into());
            assert_names(&err, "planes[0].plane", "x or y");
        }
        let err = refusal(|e| {
            let again = e.planes[0].clone();
            e.planes.push(again);
        });
        assert_names(&err, "planes[1].plane", "twice");
        let err = refusal(|e| e.planes.clear());
        assert_names(&err, "planes", "no plane");
    }

    #[test]
    fn a_non_finite_sample_is_refused_with_its_index() {
        let err = refusal(|e| e.planes[0].d[17] = f64::NAN);
        assert_names(&err, "planes[0] (y).d[17]", "not a finite");
        let err = refusal(|e| e.planes[0].x[2][3] = f64::INFINITY);
        assert_names(&err, "planes[0] (y).x[11]", "not a finite");
        let err = refusal(|e| e.ball_radius = f64::NAN);
        assert_names(&err, "ball_radius", "outside");
    }

    #[test]
    fn a_controller_that_could_not_have_run_is_refused() {
        let err = refusal(|e| {
            e.planes[0].controller.as_mut().unwrap().inner = InnerRecord::P { kp: -5.0 }
        });
        assert_names(&err, "planes[0] (y).controller.inner.kp", "outside 0 to");
        let err = refusal(|e| e.planes[0].controller.as_mut().unwrap().k[1] = f64::NAN);
        assert_names(&err, "planes[0] (y).controller.k[1]", "outside -100 to 100");
        let err = refusal(|e| {
            e.planes[0].controller.as_mut().unwrap().inner = InnerRecord::Pid {
                kp: 1.0,
                ki: 1e300,
                kd: 0.0,
            }
        });
        assert_names(&err, "planes[0] (y).controller.inner.ki", "outside");
    }

    #[test]
    fn a_multisine_off_its_bins_or_past_nyquist_is_refused() {
        let err = refusal(|e| e.planes[0].multisine.as_mut().unwrap().frequencies[2] = 150.0);
        assert_names(&err, "planes[0] (y).multisine.frequencies[2]", "Nyquist");
        let err = refusal(|e| e.planes[0].multisine.as_mut().unwrap().frequencies[0] = 1.5);
        assert_names(
            &err,
            "planes[0] (y).multisine.frequencies[0]",
            "whole number",
        );
        let err = refusal(|e| e.planes[0].multisine.as_mut().unwrap().frequencies[4] = 0.0);
        assert_names(&err, "planes[0] (y).multisine.frequencies[4]", "one bin");
        let err = refusal(|e| e.planes[0].multisine.as_mut().unwrap().alpha = -1.0);
        assert_names(&err, "planes[0] (y).multisine.alpha", "outside 0 to 100");
        let err = refusal(|e| e.planes[0].multisine.as_mut().unwrap().phases[1] = f64::NAN);
        assert_names(&err, "planes[0] (y).multisine.phases[1]", "not a finite");
    }

    #[test]
    fn an_unknown_version_is_refused() {
        let err = refusal(|e| e.version = 7);
        assert_names(&err, "version", "7 is not a format");
    }
}
