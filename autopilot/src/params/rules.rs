//! Rules between parameters. Each value is range-checked on its own by its declaration; these
//! are the combinations that are each in range but together break the loop. They are checked
//! when a parameter file loads ([`Params::from_toml`]) and on every change made while running
//! ([`Params::set_checked`]: PARAM_SET from a ground station, `set_param` from a mission), which
//! refuses the change and keeps the old value.

use super::{P, Params};

/// Wall time of one active-set iteration per squared QP variable, ns: Goldfarb-Idnani's update
/// of its `n x n` factor is `O(n^2)` per constraint added or dropped. The upper end of the
/// measured cold solve of the MPC's own QP; the measurements and why it is not a worst case
/// over all QPs are in `docs/reliability.md` and `BENCHMARKS.md`.
pub const ITERATION_NS_PER_VAR2: f64 = 1.4;

/// One rule between parameters.
#[derive(Debug, Clone, Copy)]
pub struct Rule {
    /// The parameters it ties together.
    pub names: &'static [P],
    /// The rule in a few words (at most 50 characters: it goes into a STATUSTEXT and an
    /// `Outcome::Denied`).
    pub text: &'static str,
    /// Why it holds.
    pub why: &'static str,
    holds: fn(&Params) -> bool,
}

/// Rules are told apart by their text.
impl PartialEq for Rule {
    fn eq(&self, other: &Self) -> bool {
        self.text == other.text
    }
}

impl Rule {
    /// Whether `params` keep it.
    pub fn holds(&self, params: &Params) -> bool {
        (self.holds)(params)
    }

    /// `NAME = value, ...` of its parameters in `params`.
    pub fn values(&self, params: &Params) -> String {
        self.names
            .iter()
            .map(|p| format!("{} = {}", p.spec().name, params.get(*p)))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Worst-case wall time of one active-set solve's budget, s, for the given horizon, constraint
/// horizon and iteration budget (see [`ITERATION_NS_PER_VAR2`]).
pub fn active_set_budget_seconds(horizon: f64, bounded: f64, iterations: f64) -> f64 {
    let variables = horizon.round() + 3.0 * bounded.round().min(horizon.round());
    iterations.round() * variables * variables * ITERATION_NS_PER_VAR2 * 1e-9
}

fn whole(x: f64) -> bool {
    (x - x.round()).abs() <= 1e-6 * x.abs().max(1.0)
}

/// Every rule.
pub const RULES: &[Rule] = &[
    Rule {
        names: &[P::MPC_LPF_HZ, P::LOOP_HZ],
        text: "MPC_LPF_HZ must be at most LOOP_HZ / 4",
        why: "the Butterworth runs at LOOP_HZ; its pre-warp tan(pi fc / fs) reaches 1 at a \
              quarter of the rate and infinity at half (a double pole at -1 for 50 Hz at \
              100 Hz, an output of about zero past half)",
        holds: |p| p.get(P::MPC_LPF_HZ) <= p.get(P::LOOP_HZ) / 4.0,
    },
    Rule {
        names: &[P::MPC_DT, P::LOOP_HZ],
        text: "MPC_DT * LOOP_HZ must be a whole number >= 1",
        why: "the MPC solves every MPC_DT * LOOP_HZ ticks, and its predictor is lifted over \
              that many ticks",
        holds: |p| {
            let ticks = p.get(P::MPC_DT) * p.get(P::LOOP_HZ);
            ticks >= 1.0 - 1e-9 && whole(ticks)
        },
    },
    Rule {
        names: &[P::MPC_NC, P::MPC_N],
        text: "MPC_NC must be at most MPC_N",
        why: "the state bounds hold on the first MPC_NC steps of an MPC_N-step horizon",
        holds: |p| p.get(P::MPC_NC) <= p.get(P::MPC_N),
    },
    Rule {
        names: &[P::MPC_AS_ITER, P::MPC_N, P::MPC_NC, P::LOOP_HZ],
        text: "MPC_AS_ITER*(MPC_N+3MPC_NC)^2*1.4ns<=0.5/LOOP_HZ",
        why: "the MPC solves inline in one tick: one active-set budget (iterations of O(n^2) \
              on n = MPC_N + 3 MPC_NC variables, 1.4 ns per n^2 measured) must fit half the \
              tick period 1 / LOOP_HZ",
        holds: |p| {
            active_set_budget_seconds(p.get(P::MPC_N), p.get(P::MPC_NC), p.get(P::MPC_AS_ITER))
                <= 0.5 / p.get(P::LOOP_HZ)
        },
    },
    Rule {
        names: &[P::FS_HAL_TO_MS, P::LOOP_HZ],
        text: "FS_HAL_TO_MS must be at least 2 frames (2/LOOP_HZ)",
        why: "a frame timeout shorter than two frame periods fires on every frame that is on time",
        holds: |p| p.get(P::FS_HAL_TO_MS) >= 2000.0 / p.get(P::LOOP_HZ),
    },
    Rule {
        names: &[P::ARM_TILT_DEG, P::FS_TILT_DEG],
        text: "ARM_TILT_DEG must be below FS_TILT_DEG",
        why: "arming at a tilt the tilt failsafe trips at falls at once",
        holds: |p| p.get(P::ARM_TILT_DEG) < p.get(P::FS_TILT_DEG),
    },
    Rule {
        names: &[P::MPC_TILT_MAX, P::FS_TILT_DEG],
        text: "MPC_TILT_MAX must be below FS_TILT_DEG",
        why: "the MPC would plan tilts the tilt failsafe trips at",
        holds: |p| p.get(P::MPC_TILT_MAX) < p.get(P::FS_TILT_DEG),
    },
    Rule {
        names: &[P::MIS_SPEED, P::MPC_SPEED_MAX],
        text: "MIS_SPEED must be at most MPC_SPEED_MAX",
        why: "a mission leg faster than the MPC's speed bound cannot be followed",
        holds: |p| p.get(P::MIS_SPEED) <= p.get(P::MPC_SPEED_MAX),
    },
];

/// The first rule `params` break.
pub fn first_broken(params: &Params) -> Option<&'static Rule> {
    RULES.iter().find(|r| !r.holds(params))
}

/// The first rule involving `p` that `params` break (a change of `p` is judged by its rules).
pub fn broken_by(params: &Params, p: P) -> Option<&'static Rule> {
    RULES
        .iter()
        .find(|r| r.names.contains(&p) && !r.holds(params))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ParamError;

    #[test]
    fn the_defaults_keep_every_rule_and_each_text_fits_a_statustext() {
        let params = Params::default();
        for rule in RULES {
            assert!(
                rule.holds(&params),
                "{}: {}",
                rule.text,
                rule.values(&params)
            );
            assert!(rule.text.len() <= 50, "{} is too long", rule.text);
            for p in rule.names {
                assert!(
                    rule.text.contains(p.spec().name),
                    "{} names {:?}",
                    rule.text,
                    p
                );
            }
        }
    }

    #[test]
    fn the_default_active_set_budget_is_about_a_millisecond() {
        // MPC_AS_ITER's description says ~1 ms; the rule's model must agree with it.
        let s = active_set_budget_seconds(40.0, 10.0, 140.0);
        assert!((0.5e-3..1.5e-3).contains(&s), "{s}");
    }

    /// Sets `changes` in order with [`Params::set_checked`]; returns the first refusal.
    fn set_all(changes: &[(P, f64)]) -> (Params, Result<(), ParamError>) {
        let mut params = Params::default();
        for &(p, v) in changes {
            if let Err(e) = params.set_checked(p, v) {
                return (params, Err(e));
            }
        }
        (params, Ok(()))
    }

    fn assert_refused(changes: &[(P, f64)], rule: &str) {
        let (params, result) = set_all(changes);
        let err = result.expect_err("refused");
        let text = err.to_string();
        assert!(text.contains(rule), "{text}");
        let (last, _) = changes[changes.len() - 1];
        let before = set_all(&changes[..changes.len() - 1]).0;
        assert_eq!(params.get(last), before.get(last), "the old value is kept");
        // Both names and their values are in the message.
        let r = RULES.iter().find(|r| r.text.contains(rule)).unwrap();
        for p in r.names {
            assert!(text.contains(&format!("{} = ", p.spec().name)), "{text}");
        }
    }

    #[test]
    fn a_butterworth_at_or_past_a_quarter_of_the_loop_rate_is_refused() {
        // The two cases: a double pole at -1, and an output of about zero.
        assert_refused(
            &[
                (P::MPC_LPF_HZ, 20.0),
                (P::LOOP_HZ, 100.0),
                (P::MPC_LPF_HZ, 50.0),
            ],
            "MPC_LPF_HZ must be at most LOOP_HZ / 4",
        );
        // Lowering the loop rate under a filter is refused just the same.
        assert_refused(
            &[(P::MPC_LPF_HZ, 40.0), (P::LOOP_HZ, 100.0)],
            "MPC_LPF_HZ must be at most LOOP_HZ / 4",
        );
        assert!(
            set_all(&[(P::MPC_LPF_HZ, 25.0), (P::LOOP_HZ, 100.0)])
                .1
                .is_ok()
        );
    }

    #[test]
    fn a_horizon_and_budget_that_blow_the_tick_are_refused() {
        assert_refused(
            &[(P::MPC_N, 200.0)],
            "MPC_AS_ITER*(MPC_N+3MPC_NC)^2*1.4ns<=0.5/LOOP_HZ",
        );
        assert_refused(
            &[(P::MPC_AS_ITER, 10000.0)],
            "MPC_AS_ITER*(MPC_N+3MPC_NC)^2*1.4ns<=0.5/LOOP_HZ",
        );
        assert_refused(
            &[(P::LOOP_HZ, 1000.0)],
            "MPC_AS_ITER*(MPC_N+3MPC_NC)^2*1.4ns<=0.5/LOOP_HZ",
        );
        // With a smaller budget first, the long horizon fits.
        assert!(
            set_all(&[(P::MPC_AS_ITER, 30.0), (P::MPC_N, 200.0)])
                .1
                .is_ok()
        );
    }

    #[test]
    fn the_other_combinations_are_refused() {
        assert_refused(&[(P::MPC_NC, 50.0)], "MPC_NC must be at most MPC_N");
        assert_refused(
            &[(P::MPC_DT, 0.0125)],
            "MPC_DT * LOOP_HZ must be a whole number",
        );
        assert_refused(
            &[(P::LOOP_HZ, 333.0)],
            "MPC_DT * LOOP_HZ must be a whole number",
        );
        assert_refused(
            &[(P::FS_HAL_TO_MS, 5.0)],
            "FS_HAL_TO_MS must be at least 2 frames",
        );
        assert_refused(
            &[(P::ARM_TILT_DEG, 20.0)],
            "ARM_TILT_DEG must be below FS_TILT_DEG",
        );
        assert_refused(
            &[(P::FS_TILT_DEG, 2.0)],
            "ARM_TILT_DEG must be below FS_TILT_DEG",
        );
        assert_refused(
            &[(P::MPC_TILT_MAX, 20.0)],
            "MPC_TILT_MAX must be below FS_TILT_DEG",
        );
        assert_refused(
            &[(P::MIS_SPEED, 0.5)],
            "MIS_SPEED must be at most MPC_SPEED_MAX",
        );
    }

    #[test]
    fn a_file_that_breaks_a_rule_is_refused_with_both_names_and_the_rule() {
        let err = Params::from_toml("LOOP_HZ = 100\nMPC_LPF_HZ = 50\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("MPC_LPF_HZ = 50")
                && err.contains("LOOP_HZ = 100")
                && err.contains("at most LOOP_HZ / 4"),
            "{err}"
        );
        // The order of the lines does not matter: the whole file is judged.
        assert!(Params::from_toml("MPC_LPF_HZ = 20\nLOOP_HZ = 100\n").is_ok());
    }
}
