//! Range and rule checks on loaded configs, collecting every problem with its dotted key.

use crate::ParamsError;

/// A config that can check its own values.
///
/// Implementations call the [`Validator`] helpers with the field's key (relative to the current
/// [`section`](Validator::section)) and its unit, e.g.
/// `v.positive("time_headway", self.time_headway, "s")`.
pub trait Validate {
    /// Reports every invalid value to `v`.
    fn validate(&self, v: &mut Validator);
}

/// Collects validation errors, tracking the dotted key prefix of nested sections.
#[derive(Debug, Default)]
pub struct Validator {
    prefix: Vec<String>,
    errors: Vec<(String, String)>,
    constraints: Vec<crate::describe::Constraint>,
}

fn unit_suffix(unit: &str) -> String {
    if unit.is_empty() { String::new() } else { format!(" [{unit}]") }
}

impl Validator {
    /// An empty validator at the top level (no key prefix).
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs `f` with `name` appended to the key prefix (`idm` then `aggressive` gives keys
    /// `idm.aggressive.*`).
    pub fn section(&mut self, name: &str, f: impl FnOnce(&mut Validator)) {
        self.prefix.push(name.to_owned());
        f(self);
        self.prefix.pop();
    }

    /// Validates a nested config under section `name` (shorthand for `section` + `validate`).
    pub fn nested(&mut self, name: &str, value: &impl Validate) {
        self.section(name, |v| value.validate(v));
    }

    /// The full dotted key of `key` under the current section prefix.
    pub fn full_key(&self, key: &str) -> String {
        let mut parts: Vec<&str> = self.prefix.iter().map(String::as_str).collect();
        if !key.is_empty() {
            parts.push(key);
        }
        parts.join(".")
    }

    fn record(&mut self, key: &str, from: f64, to: f64, text: String) {
        let key = self.full_key(key);
        self.constraints.push(crate::describe::Constraint { key, from, to, text });
    }

    /// Every numeric rule checked so far (see [`crate::constraints`]).
    pub fn into_constraints(self) -> Vec<crate::describe::Constraint> {
        self.constraints
    }

    fn push(&mut self, key: &str, message: String) {
        let k = self.full_key(key);
        self.errors.push((k, message));
    }

    /// Requires `value` to be finite and > 0; `unit` (e.g. `"s"`) is shown in the message.
    pub fn positive(&mut self, key: &str, value: f64, unit: &str) {
        self.record(key, 0.0, f64::MAX, format!("> 0{}", unit_suffix(unit)));
        if !(value.is_finite() && value > 0.0) {
            let fin = if value.is_finite() { "" } else { "finite and " };
            self.push(key, format!("= {value}: must be {fin}> 0{}", unit_suffix(unit)));
        }
    }

    /// Requires `value` to be finite and >= 0.
    pub fn non_negative(&mut self, key: &str, value: f64, unit: &str) {
        self.record(key, 0.0, f64::MAX, format!(">= 0{}", unit_suffix(unit)));
        if !(value.is_finite() && value >= 0.0) {
            let fin = if value.is_finite() { "" } else { "finite and " };
            self.push(key, format!("= {value}: must be {fin}>= 0{}", unit_suffix(unit)));
        }
    }

    /// Requires `value` to be finite with `lo <= value <= hi`.
    pub fn in_range(&mut self, key: &str, value: f64, lo: f64, hi: f64, unit: &str) {
        self.record(key, lo, hi, format!("in [{lo}, {hi}]{}", unit_suffix(unit)));
        if !(value.is_finite() && lo <= value && value <= hi) {
            let fin = if value.is_finite() { "" } else { "finite and " };
            self.push(key, format!("= {value}: must be {fin}in [{lo}, {hi}]{}", unit_suffix(unit)));
        }
    }

    /// Requires an integer count to be > 0.
    pub fn positive_int(&mut self, key: &str, value: u64) {
        self.record(key, 1.0, f64::MAX, "> 0".to_owned());
        if value == 0 {
            self.push(key, format!("= {value}: must be > 0"));
        }
    }

    /// Free-form rule: reports `message` for `key` unless `ok`. `key` may be `""` to name the
    /// current section itself.
    pub fn check(&mut self, key: &str, ok: bool, message: impl Into<String>) {
        if !ok {
            self.push(key, message.into());
        }
    }

    /// True if no error has been reported so far.
    pub fn is_ok(&self) -> bool {
        self.errors.is_empty()
    }

    /// Ends validation: `Ok` if nothing was reported, else every error, attributed to
    /// `source_name`.
    pub fn finish(self, source_name: &str) -> Result<(), Vec<ParamsError>> {
        if self.errors.is_empty() {
            Ok(())
        } else {
            Err(self
                .errors
                .into_iter()
                .map(|(key, message)| ParamsError { source_name: source_name.to_owned(), key, message })
                .collect())
        }
    }
}
