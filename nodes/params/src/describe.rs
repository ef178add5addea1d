//! A config as ROS 2 parameters: every leaf under its dotted name with a typed value
//! ([`flatten`]), the documentation of each key from a params file's comments ([`key_docs`]),
//! and the numeric ranges a config's [`Validate`] checks ([`constraints`]). The parameter
//! services of the nodes are built from these.

use std::collections::BTreeMap;

use serde::Serialize;
use serde_norway::Value;

use crate::Validate;
use crate::validate::Validator;

/// A parameter value, typed as ROS 2 types it (`rcl_interfaces/msg/ParameterType`).
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)] // the variants are ROS 2's parameter types, named as it names them
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The ROS 2 type name (`ros2 param describe` spelling): `bool`, `integer`, `double`, …
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::BoolArray(_) => "bool array",
            ParamValue::IntegerArray(_) => "integer array",
            ParamValue::DoubleArray(_) => "double array",
            ParamValue::StringArray(_) => "string array",
        }
    }

    /// The value as `-p name:=VALUE` text (a YAML flow value that loads back as this value).
    pub fn to_yaml(&self) -> String {
        fn list<T>(items: &[T], f: impl Fn(&T) -> String) -> String {
            format!("[{}]", items.iter().map(f).collect::<Vec<_>>().join(", "))
        }
        fn double(x: f64) -> String {
            if x.is_nan() {
                ".nan".into()
            } else if x.is_infinite() {
                if x > 0.0 { ".inf".into() } else { "-.inf".into() }
            } else if x.fract() == 0.0 && x.abs() < 1e15 {
                format!("{x:.1}")
            } else {
                format!("{x}")
            }
        }
        fn string(s: &str) -> String {
            // JSON string syntax is YAML flow syntax.
            serde_norway::to_string(s).map(|t| t.trim_end().to_owned()).unwrap_or_default()
        }
        match self {
            ParamValue::Bool(b) => b.to_string(),
            ParamValue::Integer(i) => i.to_string(),
            ParamValue::Double(x) => double(*x),
            ParamValue::String(s) => string(s),
            ParamValue::BoolArray(v) => list(v, |b| b.to_string()),
            ParamValue::IntegerArray(v) => list(v, |i| i.to_string()),
            ParamValue::DoubleArray(v) => list(v, |x| double(*x)),
            ParamValue::StringArray(v) => list(v, |s| string(s)),
        }
    }
}

/// Every leaf of `config` as `(dotted name, value)`, sorted by name. Maps nest
/// (`node.episodes`); lists become arrays (an empty list a string array, one of mixed or
/// nested values its YAML text as a string); null becomes the empty string.
pub fn flatten<T: Serialize>(config: &T) -> Result<Vec<(String, ParamValue)>, String> {
    let value = serde_norway::to_value(config).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    walk(&value, "", &mut out);
    out.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}

fn walk(value: &Value, prefix: &str, out: &mut Vec<(String, ParamValue)>) {
    let leaf = |v: ParamValue, out: &mut Vec<(String, ParamValue)>| out.push((prefix.to_owned(), v));
    match value {
        Value::Mapping(m) => {
            for (k, v) in m {
                let key = match k {
                    Value::String(s) => s.clone(),
                    other => serde_norway::to_string(other).map(|t| t.trim().to_owned()).unwrap_or_default(),
                };
                let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
                walk(v, &name, out);
            }
        }
        Value::Bool(b) => leaf(ParamValue::Bool(*b), out),
        Value::Number(n) => leaf(number(n), out),
        Value::String(s) => leaf(ParamValue::String(s.clone()), out),
        Value::Null => leaf(ParamValue::String(String::new()), out),
        Value::Sequence(items) => leaf(array(items), out),
        Value::Tagged(t) => walk(&t.value, prefix, out),
    }
}

fn number(n: &serde_norway::Number) -> ParamValue {
    match n.as_i64() {
        Some(i) if !n.is_f64() => ParamValue::Integer(i),
        _ => ParamValue::Double(n.as_f64().unwrap_or(f64::NAN)),
    }
}

fn array(items: &[Value]) -> ParamValue {
    if items.iter().all(Value::is_bool) && !items.is_empty() {
        return ParamValue::BoolArray(items.iter().filter_map(Value::as_bool).collect());
    }
    if !items.is_empty() && items.iter().all(|v| matches!(v, Value::Number(n) if !n.is_f64())) {
        return ParamValue::IntegerArray(items.iter().filter_map(Value::as_i64).collect());
    }
    if !items.is_empty() && items.iter().all(Value::is_number) {
        return ParamValue::DoubleArray(items.iter().filter_map(Value::as_f64).collect());
    }
    if items.iter().all(Value::is_string) {
        return ParamValue::StringArray(items.iter().filter_map(|v| v.as_str().map(str::to_owned)).collect());
    }
    ParamValue::String(serde_norway::to_string(items).map(|t| t.trim_end().to_owned()).unwrap_or_default())
}

/// The comment block directly above each key of a params file, by dotted key below
/// `ros__parameters` (`node.episodes` → `Episodes to run …; 0 = until shutdown [-].`), lines
/// joined by spaces. Keys without a comment are absent. Only block-style YAML is read (the
/// shipped `config/*.yaml`).
pub fn key_docs(text: &str) -> BTreeMap<String, String> {
    let mut docs = BTreeMap::new();
    // (indent, key) of the open maps; the parameters start below `ros__parameters`.
    let mut stack: Vec<(usize, String)> = Vec::new();
    let mut pending: Vec<String> = Vec::new();
    for line in text.lines() {
        let trimmed = line.trim_start();
        let indent = line.len() - trimmed.len();
        if let Some(comment) = trimmed.strip_prefix('#') {
            pending.push(comment.trim().to_owned());
            continue;
        }
        if trimmed.is_empty() {
            pending.clear();
            continue;
        }
        let Some((key, _)) = trimmed.split_once(':') else {
            pending.clear();
            continue;
        };
        while stack.last().is_some_and(|(i, _)| *i >= indent) {
            stack.pop();
        }
        stack.push((indent, key.trim().trim_matches('"').to_owned()));
        if let Some(pos) = stack.iter().position(|(_, k)| k == "ros__parameters") {
            let path: Vec<&str> = stack[pos + 1..].iter().map(|(_, k)| k.as_str()).collect();
            if !path.is_empty() && !pending.is_empty() {
                docs.insert(path.join("."), pending.join(" "));
            }
        }
        pending.clear();
    }
    docs
}

/// A numeric rule that [`Validate`] checks on one key.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraint {
    /// The dotted key.
    pub key: String,
    /// Smallest allowed value (inclusive as far as ROS 2's ranges go).
    pub from: f64,
    /// Largest allowed value (`f64::MAX` when unbounded above).
    pub to: f64,
    /// The rule in the words of the validation message, e.g. `> 0 [s]`, `in [0, 1.57] [rad]`.
    pub text: String,
}

/// The numeric rules `config`'s [`Validate`] applies, by dotted key (every rule, whether the
/// current value passes it or not).
pub fn constraints<T: Validate>(config: &T) -> BTreeMap<String, Constraint> {
    let mut v = Validator::new();
    config.validate(&mut v);
    v.into_constraints().into_iter().map(|c| (c.key.clone(), c)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Node {
        episodes: u32,
        real_time_factor: f64,
        control_topic: String,
        flags: Vec<bool>,
        weights: Vec<f64>,
        none: Vec<String>,
    }

    #[derive(Serialize)]
    struct Params {
        use_sim_time: bool,
        node: Node,
    }

    #[test]
    fn every_leaf_gets_its_dotted_name_and_ros_type() {
        let p = Params {
            use_sim_time: false,
            node: Node {
                episodes: 3,
                real_time_factor: 1.0,
                control_topic: "/planner/control".into(),
                flags: vec![true],
                weights: vec![0.5, 2.0],
                none: vec![],
            },
        };
        let flat = flatten(&p).unwrap();
        let names: Vec<&str> = flat.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "node.control_topic",
                "node.episodes",
                "node.flags",
                "node.none",
                "node.real_time_factor",
                "node.weights",
                "use_sim_time"
            ]
        );
        assert_eq!(flat[1].1, ParamValue::Integer(3));
        assert_eq!(flat[4].1, ParamValue::Double(1.0));
        assert_eq!(flat[0].1, ParamValue::String("/planner/control".into()));
        assert_eq!(flat[2].1, ParamValue::BoolArray(vec![true]));
        assert_eq!(flat[3].1, ParamValue::StringArray(vec![]));
        assert_eq!(flat[5].1, ParamValue::DoubleArray(vec![0.5, 2.0]));
        assert_eq!(flat[6].1, ParamValue::Bool(false));
    }

    #[test]
    fn values_render_as_yaml_that_loads_back() {
        assert_eq!(ParamValue::Double(1.0).to_yaml(), "1.0");
        assert_eq!(ParamValue::Double(0.25).to_yaml(), "0.25");
        assert_eq!(ParamValue::Integer(-3).to_yaml(), "-3");
        assert_eq!(ParamValue::DoubleArray(vec![1.0, 0.5]).to_yaml(), "[1.0, 0.5]");
        for s in ["rule", "a: b", "", "true", "1.5", "it's"] {
            let text = ParamValue::String(s.into()).to_yaml();
            let back: String = serde_norway::from_str(&text).unwrap();
            assert_eq!(back, s, "{text}");
        }
    }

    #[test]
    fn comments_above_a_key_document_it() {
        let text = "/simulator:\n  ros__parameters:\n    # Follow /clock.\n    use_sim_time: false\n    node:\n      # Episodes to run;\n      # 0 = until shutdown [-].\n      episodes: 1\n\n      synchronous: true\n      # Sim time per wall time [-].\n      real_time_factor: 1.0\n";
        let docs = key_docs(text);
        assert_eq!(docs["use_sim_time"], "Follow /clock.");
        assert_eq!(docs["node.episodes"], "Episodes to run; 0 = until shutdown [-].");
        assert_eq!(docs["node.real_time_factor"], "Sim time per wall time [-].");
        assert!(!docs.contains_key("node.synchronous"));
        assert!(!docs.contains_key("node"));
    }

    struct Checked {
        rate: f64,
        phi: f64,
    }
    impl Validate for Checked {
        fn validate(&self, v: &mut Validator) {
            v.section("node", |v| {
                v.positive("rate", self.rate, "Hz");
                v.in_range("phi", self.phi, 0.0, 1.5, "rad");
            });
        }
    }

    #[test]
    fn constraints_are_recorded_whether_or_not_the_value_passes() {
        let c = constraints(&Checked { rate: -1.0, phi: 0.5 });
        assert_eq!(c["node.rate"].text, "> 0 [Hz]");
        assert_eq!((c["node.rate"].from, c["node.rate"].to), (0.0, f64::MAX));
        assert_eq!(c["node.phi"].text, "in [0, 1.5] [rad]");
        assert_eq!((c["node.phi"].from, c["node.phi"].to), (0.0, 1.5));
    }
}
