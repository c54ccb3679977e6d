//! The parameters as a ground station sees them: the declared parameters in declaration order
//! (the index of PARAM_VALUE), kept in step with the core by the hub's events, and a PARAM_SET
//! checked against the declaration before it goes to the core, so a refusal can name the range.

use link::gcs::ParamStore;

use crate::params::{ALL, P, Params};

/// The ground station's copy of the parameters.
#[derive(Debug, Clone)]
pub struct ParamMirror {
    values: Params,
}

impl ParamMirror {
    /// A mirror of `values`.
    pub fn new(values: Params) -> Self {
        Self { values }
    }

    /// The parameter at `index`.
    pub fn param(index: usize) -> Option<P> {
        ALL.get(index).copied()
    }

    /// The index of a parameter.
    pub fn index(p: P) -> usize {
        p as usize
    }

    /// The values.
    pub fn values(&self) -> &Params {
        &self.values
    }

    /// Notes a value the core accepted.
    pub fn accepted(&mut self, p: P, value: f64) {
        // The core checked it; a value it holds is always within the declaration.
        let _ = self.values.set(p, value);
    }

    /// Checks a value against the declaration and the rules between parameters (the core
    /// checks again).
    ///
    /// # Errors
    /// The text for a STATUSTEXT: the name, the value and the allowed range.
    pub fn check(&self, p: P, value: f64) -> Result<(), String> {
        let mut probe = self.values.clone();
        probe.set_checked(p, value).map_err(|e| match e {
            crate::ParamError::OutOfRange {
                name,
                min,
                max,
                unit,
                ..
            } => format!("{name}: {value} outside {min} to {max} {unit}"),
            // The rule names both parameters and fits a STATUSTEXT.
            crate::ParamError::Combination { rule, .. } => rule.text.to_string(),
            other => other.to_string(),
        })
    }
}

/// The parameters that differ between `from` and `to`, in an order in which each change keeps
/// every rule between parameters when made one at a time (a file that lowers LOOP_HZ and
/// MPC_LPF_HZ together must lower the filter first). Where no such order exists the rest follow
/// in declaration order (and the core refuses the first that breaks a rule).
pub fn change_order(from: &Params, to: &Params) -> Vec<P> {
    let mut probe = from.clone();
    let mut left: Vec<P> = ALL
        .iter()
        .copied()
        .filter(|p| from.get(*p) != to.get(*p))
        .collect();
    let mut order = Vec::with_capacity(left.len());
    while !left.is_empty() {
        match left
            .iter()
            .position(|p| probe.set_checked(*p, to.get(*p)).is_ok())
        {
            Some(i) => order.push(left.remove(i)),
            None => {
                order.append(&mut left);
            }
        }
    }
    order
}

impl ParamStore for ParamMirror {
    fn count(&self) -> usize {
        ALL.len()
    }

    fn name(&self, index: usize) -> Option<&str> {
        Self::param(index).map(|p| p.spec().name)
    }

    fn index_of(&self, name: &str) -> Option<usize> {
        P::from_name(name).map(Self::index)
    }

    fn value(&self, index: usize) -> Option<f32> {
        Self::param(index).map(|p| self.values.get(p) as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_follow_the_declarations() {
        let mirror = ParamMirror::new(Params::default());
        assert_eq!(mirror.count(), ALL.len());
        for (i, p) in ALL.iter().enumerate() {
            assert_eq!(mirror.index_of(p.spec().name), Some(i));
            assert_eq!(mirror.name(i), Some(p.spec().name));
        }
        assert!(mirror.name(ALL.len()).is_none());
    }

    #[test]
    fn a_refusal_names_the_range() {
        let mirror = ParamMirror::new(Params::default());
        let why = mirror.check(P::LOOP_HZ, 5.0).unwrap_err();
        assert!(
            why.contains("LOOP_HZ") && why.contains("50") && why.contains("1000"),
            "{why}"
        );
        assert!(why.len() <= 50, "fits a STATUSTEXT: {why}");
        assert!(mirror.check(P::LOOP_HZ, 100.0).is_ok());
    }

    #[test]
    fn a_file_is_applied_in_an_order_that_keeps_the_rules() {
        // GIVEN MPC_LPF_HZ = 40 at LOOP_HZ = 200, and a file with 20 at 100
        let mut from = Params::default();
        from.set(P::MPC_LPF_HZ, 40.0).unwrap();
        let mut to = Params::default();
        to.set(P::LOOP_HZ, 100.0).unwrap();
        to.set(P::MPC_LPF_HZ, 20.0).unwrap();
        to.set(P::BAL_KP, 3000.0).unwrap();
        // WHEN ordered
        let order = change_order(&from, &to);
        // THEN the filter comes down before the loop rate, and each step keeps the rules
        assert_eq!(order.len(), 3);
        let at = |p| order.iter().position(|q| *q == p).unwrap();
        assert!(at(P::MPC_LPF_HZ) < at(P::LOOP_HZ), "{order:?}");
        let mut probe = from.clone();
        for p in order {
            probe.set_checked(p, to.get(p)).unwrap();
        }
        assert_eq!(probe, to);
    }

    #[test]
    fn a_refused_combination_names_both_parameters_and_the_rule() {
        // PARAM_SET MPC_LPF_HZ = 50 at LOOP_HZ = 100: each in range, together a pole at -1.
        let mut values = Params::default();
        values.set(P::LOOP_HZ, 100.0).unwrap();
        let mirror = ParamMirror::new(values);
        let why = mirror.check(P::MPC_LPF_HZ, 50.0).unwrap_err();
        assert_eq!(why, "MPC_LPF_HZ must be at most LOOP_HZ / 4");
        assert_eq!(mirror.values().get(P::MPC_LPF_HZ), 1.0, "nothing changed");
    }
}
