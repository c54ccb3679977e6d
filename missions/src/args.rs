//! The vehicle functions' arguments: numbers (integer or float), names, option maps. Each
//! error names the function and the argument; the engine adds the line and column.

use rhai::{Dynamic, Map};

/// A finite number (a script's `2` and `2.0` are both numbers).
pub fn number(function: &str, argument: &str, value: &Dynamic) -> Result<f64, String> {
    let v = if let Ok(i) = value.as_int() {
        i as f64
    } else if let Ok(f) = value.as_float() {
        f
    } else {
        return Err(format!(
            "{function}: `{argument}` must be a number, not {}",
            value.type_name()
        ));
    };
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{function}: `{argument}` must be finite, not {v}"))
    }
}

/// A number within `[low, high]`.
pub fn number_in(
    function: &str,
    argument: &str,
    value: &Dynamic,
    low: f64,
    high: f64,
) -> Result<f64, String> {
    let v = number(function, argument, value)?;
    if (low..=high).contains(&v) {
        Ok(v)
    } else {
        Err(format!(
            "{function}: `{argument}` must be from {low} to {high}, not {v}"
        ))
    }
}

/// A number above zero and at most `high`.
pub fn positive(function: &str, argument: &str, value: &Dynamic, high: f64) -> Result<f64, String> {
    let v = number(function, argument, value)?;
    if v > 0.0 && v <= high {
        Ok(v)
    } else {
        Err(format!(
            "{function}: `{argument}` must be above 0 and at most {high}, not {v}"
        ))
    }
}

/// A string.
pub fn text(function: &str, argument: &str, value: &Dynamic) -> Result<String, String> {
    value
        .clone()
        .into_string()
        .map_err(|kind| format!("{function}: `{argument}` must be a string, not {kind}"))
}

/// A plane's name: "x" or "y".
pub fn plane(function: &str, argument: &str, value: &Dynamic) -> Result<String, String> {
    let name = text(function, argument, value)?;
    match name.as_str() {
        "x" | "y" => Ok(name),
        _ => Err(format!(
            "{function}: `{argument}` must be \"x\" or \"y\", not \"{name}\""
        )),
    }
}

/// The named options of a function (`#{speed: 0.1, dwell: 2}`), every key checked.
pub struct Options<'a> {
    function: &'a str,
    map: Map,
}

impl<'a> Options<'a> {
    /// The options; a key not in `known` is an error that lists the known ones.
    pub fn new(function: &'a str, value: &Dynamic, known: &[&str]) -> Result<Self, String> {
        let Some(map) = value.read_lock::<Map>().map(|m| m.clone()) else {
            return Err(format!(
                "{function}: the options must be a map like #{{{}: ...}}, not {}",
                known.first().copied().unwrap_or("name"),
                value.type_name()
            ));
        };
        if let Some(key) = map.keys().find(|k| !known.contains(&k.as_str())) {
            return Err(format!(
                "{function}: unknown option `{key}` (the options are {})",
                known.join(", ")
            ));
        }
        Ok(Self { function, map })
    }

    /// An option's value, if given.
    pub fn get(&self, key: &str) -> Option<&Dynamic> {
        self.map.get(key)
    }

    /// A number option within `[low, high]`, if given.
    pub fn number_in(&self, key: &str, low: f64, high: f64) -> Result<Option<f64>, String> {
        self.get(key)
            .map(|v| number_in(self.function, key, v, low, high))
            .transpose()
    }

    /// A required option.
    pub fn required(&self, key: &str) -> Result<&Dynamic, String> {
        self.get(key)
            .ok_or_else(|| format!("{}: the option `{key}` is missing", self.function))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_accept_integers_and_floats_and_name_the_argument() {
        assert_eq!(number("wait", "seconds", &Dynamic::from(2_i64)), Ok(2.0));
        assert_eq!(number("wait", "seconds", &Dynamic::from(0.5_f64)), Ok(0.5));
        let err = number("wait", "seconds", &Dynamic::from("soon")).unwrap_err();
        assert!(err.contains("wait: `seconds` must be a number"), "{err}");
        let err = positive("wait", "seconds", &Dynamic::from(-1_i64), 10.0).unwrap_err();
        assert!(err.contains("above 0"), "{err}");
    }

    #[test]
    fn unknown_options_are_named() {
        let mut map = Map::new();
        map.insert("sped".into(), Dynamic::from(1_i64));
        let err = Options::new("path", &Dynamic::from_map(map), &["speed", "dwell"])
            .err()
            .unwrap();
        assert!(err.contains("unknown option `sped`"), "{err}");
        assert!(err.contains("speed, dwell"), "{err}");
    }
}
