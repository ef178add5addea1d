//! Topic-by-topic comparison of two bags: the engine of `socialdrive bag diff` and
//! `socialdrive regress`.
//!
//! The k-th message of a topic in one bag is compared with the k-th of the same topic in the
//! other. Messages of this suite's types (and `rosgraph_msgs/msg/Clock`) are decoded and walked
//! field by field: every numeric field's absolute deviation is measured (its maximum over the
//! topic is reported per field, array indices folded: `vehicles[].x`), and a deviation above the
//! field's tolerance, a differing non-numeric value or a differing array length is a
//! difference; the first one per topic is reported with the message index, its log time, the
//! full field path and both values, and the field that deviates most is named (header stamps
//! left out unless asked: [`DiffOptions::include_stamps`]). Messages of other types are
//! compared byte for byte.
//! Floating-point NaN decodes as `null` (JSON has no NaN), so NaN equals NaN and differs from
//! any number.

use std::collections::BTreeMap;
use std::fmt;

use serde_json::Value;
use socialdrive_msgs::{RosMessage, from_cdr};

use crate::error::BagError;
use crate::reader::{BagReader, RawMessage};

/// Tolerances [same unit as the field] of numeric fields. A field's tolerance is that of the
/// most specific rule that matches it: `TOPIC:PATH`, then `PATH` (array indices folded, e.g.
/// `vehicles[].x`), then the field's own name (`x`), then the default.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tolerances {
    /// For fields no rule names (default 0: exact).
    pub default: f64,
    /// `(pattern, tolerance)`.
    pub rules: Vec<(String, f64)>,
}

impl Tolerances {
    /// Every field exact.
    pub fn exact() -> Self {
        Self::default()
    }

    /// From command-line specs: `ABS` (the default for every field) or `PATTERN=ABS`, e.g.
    /// `1e-9`, `x=0.01`, `vehicles[].speed=0.1`, `/simulator/step:r_ego=1e-6`.
    pub fn parse(specs: &[String]) -> Result<Self, String> {
        let mut t = Self::exact();
        for spec in specs {
            let (pattern, value) = match spec.rsplit_once('=') {
                Some((p, v)) => (Some(p.trim()), v.trim()),
                None => (None, spec.trim()),
            };
            let tol: f64 = value.parse().map_err(|_| {
                format!(
                    "--tolerance `{spec}`: `{value}` is not a number (expected ABS or FIELD=ABS, e.g. 1e-9 or x=0.01)"
                )
            })?;
            if !tol.is_finite() || tol < 0.0 {
                return Err(format!("--tolerance `{spec}`: the tolerance must be finite and >= 0"));
            }
            match pattern {
                None => t.default = tol,
                Some("") => return Err(format!("--tolerance `{spec}`: empty field name before `=`")),
                Some(p) => t.rules.push((p.to_owned(), tol)),
            }
        }
        Ok(t)
    }

    /// The tolerance of field `path` (indices folded) of `topic`.
    pub fn for_field(&self, topic: &str, path: &str) -> f64 {
        let leaf = path.rsplit('.').next().unwrap_or(path).trim_end_matches("[]");
        let qualified = format!("{topic}:{path}");
        for candidate in [qualified.as_str(), path, leaf] {
            if let Some((_, t)) = self.rules.iter().rev().find(|(p, _)| p == candidate) {
                return *t;
            }
        }
        self.default
    }
}

/// What to compare.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DiffOptions {
    /// Only these topics (default: every topic of either bag).
    pub topics: Option<Vec<String>>,
    /// Tolerances of numeric fields (default: exact).
    pub tolerances: Tolerances,
    /// Drop a message identical to the one before it on its topic, in both bags (a recording
    /// of the synchronous mode holds re-published messages twice in a row).
    pub drop_repeats: bool,
    /// Compare log times too (as field `<log_time>`, in ns); off by default since a recording
    /// logs receive times.
    pub log_times: bool,
    /// Let header stamps (fields under a `stamp`, e.g. `header.stamp.nanosec`) be the largest
    /// deviation of their topic. Off by default: between two runs the stamps of the k-th
    /// messages differ by up to a second in `nanosec` (9.3e8), which would hide the positional
    /// deviations a user looks for. Stamps are measured and compared either way.
    pub include_stamps: bool,
}

/// The largest deviation of one numeric field over a topic.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FieldDeviation {
    /// The field path, indices folded (`vehicles[].x`).
    pub field: String,
    /// Largest absolute deviation.
    pub max_deviation: f64,
    /// Its tolerance.
    pub tolerance: f64,
    /// Log time [ns] (first bag) of the message where the largest deviation was found.
    pub at_log_time_ns: u64,
}

/// The first difference on a topic.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FirstDifference {
    /// Index of the message on its topic (from 0).
    pub index: usize,
    /// Its log time in the first bag [ns] (in the second when the first has no such message).
    pub log_time_ns: u64,
    /// Its header stamp [ns], when the message has one.
    pub stamp_ns: Option<u64>,
    /// The full field path (`vehicles[3].x`), `<count>` when one bag has fewer messages,
    /// `<bytes>` for undecoded types.
    pub field: String,
    /// The value in the first bag.
    pub a: String,
    /// The value in the second bag.
    pub b: String,
}

/// One topic's comparison.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TopicDiff {
    pub topic: String,
    /// Type in the first bag (empty when absent there).
    pub type_a: String,
    /// Type in the second bag (empty when absent there).
    pub type_b: String,
    /// Messages compared in the first bag (after dropping repeats).
    pub count_a: usize,
    /// Messages compared in the second bag.
    pub count_b: usize,
    /// Every numeric field's largest deviation, by field path.
    pub fields: Vec<FieldDeviation>,
    /// The field with the largest deviation relative to its tolerance (exceeding ones first),
    /// header stamps left out unless [`DiffOptions::include_stamps`]; `None` when every
    /// candidate deviates by 0.
    pub largest_deviation: Option<FieldDeviation>,
    /// The first difference, if any.
    pub first_difference: Option<FirstDifference>,
}

impl TopicDiff {
    /// Same type, same count, no difference beyond the tolerances.
    pub fn same(&self) -> bool {
        self.type_a == self.type_b && self.count_a == self.count_b && self.first_difference.is_none()
    }

    /// [`TopicDiff::largest_deviation`].
    pub fn worst_field(&self) -> Option<&FieldDeviation> {
        self.largest_deviation.as_ref()
    }
}

/// Whether the (folded) field path is a header stamp's: a `stamp` on the way, as in
/// `header.stamp.sec` or `markers[].header.stamp.nanosec`.
pub fn is_stamp(field: &str) -> bool {
    field.split('.').any(|part| part.trim_end_matches("[]") == "stamp")
}

/// The field of `fields` with the largest deviation relative to its tolerance (exceeding ones
/// first), stamps only when `include_stamps`.
fn largest_deviation(fields: &[FieldDeviation], include_stamps: bool) -> Option<FieldDeviation> {
    let over = |f: &FieldDeviation| f.max_deviation > f.tolerance;
    fields
        .iter()
        .filter(|f| f.max_deviation > 0.0 && (include_stamps || !is_stamp(&f.field)))
        .max_by(|x, y| over(x).cmp(&over(y)).then(x.max_deviation.total_cmp(&y.max_deviation)))
        .cloned()
}

/// Two bags compared, topic by topic (sorted by name).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BagDiff {
    pub topics: Vec<TopicDiff>,
}

impl BagDiff {
    /// No topic differs.
    pub fn same(&self) -> bool {
        self.topics.iter().all(TopicDiff::same)
    }

    /// The topics that differ.
    pub fn differing(&self) -> impl Iterator<Item = &TopicDiff> {
        self.topics.iter().filter(|t| !t.same())
    }
}

/// Every message of `bag`, by topic (in log-time order), optionally without repeats.
fn by_topic(
    bag: &BagReader,
    wanted: Option<&[String]>,
    drop_repeats: bool,
) -> Result<BTreeMap<String, Vec<RawMessage>>, BagError> {
    let mut out: BTreeMap<String, Vec<RawMessage>> = BTreeMap::new();
    for t in bag.topics() {
        if wanted.is_none_or(|w| w.contains(&t.name)) {
            out.entry(t.name).or_default();
        }
    }
    for m in bag.raw_messages() {
        let m = m?;
        let Some(list) = out.get_mut(&m.topic) else { continue };
        if drop_repeats && list.last().is_some_and(|p| p.data == m.data) {
            continue;
        }
        list.push(m);
    }
    Ok(out)
}

/// Decodes a message of a known type into a JSON tree (`None`: a type this crate does not
/// know).
fn decode(type_name: &str, data: &[u8]) -> Option<Result<Value, String>> {
    fn go<M: RosMessage>(data: &[u8]) -> Result<Value, String> {
        let m: M = from_cdr(data).map_err(|e| e.to_string())?;
        serde_json::to_value(&m).map_err(|e| e.to_string())
    }
    use socialdrive_msgs::msg;
    macro_rules! known {
        ($($t:ty),*) => {
            $(if type_name == <$t as RosMessage>::TYPE_NAME { return Some(go::<$t>(data)); })*
        };
    }
    known!(
        socialdrive_msgs::rosgraph_msgs::Clock,
        msg::ControlCommand,
        msg::DrivingPriorArray,
        msg::GroundTruthArray,
        msg::HighLevelAction,
        msg::HvTrajectoryArray,
        msg::StepOutcome,
        msg::TrainerStatus,
        msg::VehicleStateArray,
        socialdrive_msgs::visualization_msgs::MarkerArray
    );
    None
}

/// `header.stamp` (or a Clock's `clock`) [ns].
fn stamp_of(v: &Value) -> Option<u64> {
    let t = v.pointer("/header/stamp").or_else(|| v.get("clock"))?;
    Some(t.get("sec")?.as_i64()? as u64 * 1_000_000_000 + t.get("nanosec")?.as_u64()?)
}

fn show(v: &Value) -> String {
    match v {
        Value::String(s) => format!("{s:?}"),
        Value::Array(a) => format!("[{} elements]", a.len()),
        Value::Object(_) => "{…}".into(),
        other => other.to_string(),
    }
}

struct Walk<'a> {
    topic: &'a str,
    tolerances: &'a Tolerances,
    log_time_ns: u64,
    fields: &'a mut BTreeMap<String, FieldDeviation>,
    /// The first difference in this message: (full path, a, b).
    first: Option<(String, String, String)>,
}

impl Walk<'_> {
    fn differ(&mut self, path: &str, a: String, b: String) {
        if self.first.is_none() {
            self.first = Some((path.to_owned(), a, b));
        }
    }

    fn numeric(&mut self, path: &str, folded: &str, dev: f64, a: &Value, b: &Value) {
        let tolerance = self.tolerances.for_field(self.topic, folded);
        let entry = self.fields.entry(folded.to_owned()).or_insert_with(|| FieldDeviation {
            field: folded.to_owned(),
            max_deviation: 0.0,
            tolerance,
            at_log_time_ns: self.log_time_ns,
        });
        if dev > entry.max_deviation {
            entry.max_deviation = dev;
            entry.at_log_time_ns = self.log_time_ns;
        }
        if dev > tolerance {
            self.differ(path, show(a), show(b));
        }
    }

    fn walk(&mut self, a: &Value, b: &Value, path: &str, folded: &str) {
        match (a, b) {
            (Value::Number(x), Value::Number(y)) => {
                let dev = match (x.as_i64(), y.as_i64(), x.as_u64(), y.as_u64()) {
                    (Some(p), Some(q), _, _) => (i128::from(p) - i128::from(q)).unsigned_abs() as f64,
                    (_, _, Some(p), Some(q)) => p.abs_diff(q) as f64,
                    _ => (x.as_f64().unwrap_or(f64::NAN) - y.as_f64().unwrap_or(f64::NAN)).abs(),
                };
                self.numeric(path, folded, dev, a, b);
            }
            (Value::Object(x), Value::Object(y)) => {
                for (k, va) in x {
                    let (p, f) = if path.is_empty() {
                        (k.clone(), k.clone())
                    } else {
                        (format!("{path}.{k}"), format!("{folded}.{k}"))
                    };
                    match y.get(k) {
                        Some(vb) => self.walk(va, vb, &p, &f),
                        None => self.differ(&p, show(va), "(absent)".into()),
                    }
                }
            }
            (Value::Array(x), Value::Array(y)) => {
                if x.len() != y.len() {
                    self.differ(&format!("{path}.len()"), x.len().to_string(), y.len().to_string());
                }
                let f = format!("{folded}[]");
                for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                    self.walk(va, vb, &format!("{path}[{i}]"), &f);
                }
            }
            _ if a == b => {}
            _ => self.differ(path, show(a), show(b)),
        }
    }
}

/// Compares one topic's messages.
fn diff_topic(
    topic: &str,
    type_a: &str,
    type_b: &str,
    a: &[RawMessage],
    b: &[RawMessage],
    options: &DiffOptions,
) -> TopicDiff {
    let mut fields = BTreeMap::new();
    let mut first_difference = None;
    let decoded = type_a == type_b;
    for (index, (ma, mb)) in a.iter().zip(b).enumerate() {
        let mut walk = Walk {
            topic,
            tolerances: &options.tolerances,
            log_time_ns: ma.log_time_ns,
            fields: &mut fields,
            first: None,
        };
        let mut stamp_ns = None;
        if options.log_times {
            let dev = ma.log_time_ns.abs_diff(mb.log_time_ns) as f64;
            walk.numeric("<log_time>", "<log_time>", dev, &Value::from(ma.log_time_ns), &Value::from(mb.log_time_ns));
        }
        match (decoded.then(|| decode(type_a, &ma.data)).flatten(), decoded.then(|| decode(type_b, &mb.data)).flatten())
        {
            (Some(Ok(va)), Some(Ok(vb))) => {
                stamp_ns = stamp_of(&va);
                walk.walk(&va, &vb, "", "");
            }
            (Some(Err(e)), _) => walk.differ("<decode>", format!("undecodable: {e}"), String::new()),
            (_, Some(Err(e))) => walk.differ("<decode>", String::new(), format!("undecodable: {e}")),
            _ => {
                if ma.data != mb.data {
                    let at = ma
                        .data
                        .iter()
                        .zip(&mb.data)
                        .position(|(x, y)| x != y)
                        .unwrap_or(ma.data.len().min(mb.data.len()));
                    walk.differ(
                        "<bytes>",
                        format!("{} bytes", ma.data.len()),
                        format!("{} bytes, first difference at byte {at}", mb.data.len()),
                    );
                }
            }
        }
        if first_difference.is_none()
            && let Some((field, va, vb)) = walk.first.take()
        {
            first_difference =
                Some(FirstDifference { index, log_time_ns: ma.log_time_ns, stamp_ns, field, a: va, b: vb });
        }
    }
    if first_difference.is_none() && a.len() != b.len() {
        let index = a.len().min(b.len());
        let m = a.get(index).or_else(|| b.get(index)).expect("the longer side has it");
        let stamp_ns = decode(&m.type_name, &m.data).and_then(|v| v.ok()).and_then(|v| stamp_of(&v));
        first_difference = Some(FirstDifference {
            index,
            log_time_ns: m.log_time_ns,
            stamp_ns,
            field: "<count>".into(),
            a: format!("{} messages", a.len()),
            b: format!("{} messages", b.len()),
        });
    }
    let fields: Vec<FieldDeviation> = fields.into_values().collect();
    TopicDiff {
        topic: topic.to_owned(),
        type_a: type_a.to_owned(),
        type_b: type_b.to_owned(),
        count_a: a.len(),
        count_b: b.len(),
        largest_deviation: largest_deviation(&fields, options.include_stamps),
        fields,
        first_difference,
    }
}

/// Compares bag `a` with bag `b`, topic by topic.
pub fn diff_bags(a: &BagReader, b: &BagReader, options: &DiffOptions) -> Result<BagDiff, BagError> {
    let wanted = options.topics.as_deref();
    let ma = by_topic(a, wanted, options.drop_repeats)?;
    let mb = by_topic(b, wanted, options.drop_repeats)?;
    let mut names: Vec<&String> = ma.keys().chain(mb.keys()).collect();
    if let Some(w) = wanted {
        names.extend(w.iter());
    }
    names.sort();
    names.dedup();
    let type_of = |bag: &BagReader, t: &str| bag.topic(t).map(|i| i.type_name.clone()).unwrap_or_default();
    let empty = Vec::new();
    let topics = names
        .into_iter()
        .map(|t| {
            diff_topic(
                t,
                &type_of(a, t),
                &type_of(b, t),
                ma.get(t).unwrap_or(&empty),
                mb.get(t).unwrap_or(&empty),
                options,
            )
        })
        .collect();
    Ok(BagDiff { topics })
}

/// `s.nnnnnnnnn` from ns.
pub fn format_ns(ns: u64) -> String {
    format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000)
}

fn format_tol(t: f64) -> String {
    if t == 0.0 { "exact".into() } else { format!("≤ {t:e}") }
}

impl fmt::Display for FirstDifference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let stamp = self.stamp_ns.map(|s| format!(", stamp {} s", format_ns(s))).unwrap_or_default();
        write!(
            f,
            "message #{} (log time {} s{stamp}): {}: {} vs {}",
            self.index,
            format_ns(self.log_time_ns),
            self.field,
            self.a,
            self.b
        )
    }
}

impl fmt::Display for BagDiff {
    /// A table, one row per topic: counts, the largest deviation and the first difference.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let w = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(5).max(5);
        writeln!(
            f,
            "{:<w$}  {:>8}  {:>8}  {:<40}  result",
            "topic", "count A", "count B", "largest deviation (field, tolerance)"
        )?;
        for t in &self.topics {
            let worst = match t.worst_field() {
                Some(d) => format!("{} {:.3e} ({})", d.field, d.max_deviation, format_tol(d.tolerance)),
                None => "0".into(),
            };
            let result = if t.type_a != t.type_b {
                format!("DIFFERENT TYPES: {} vs {}", or_absent(&t.type_a), or_absent(&t.type_b))
            } else {
                match &t.first_difference {
                    None => "same".into(),
                    Some(d) => format!("DIFFERS at {d}"),
                }
            };
            writeln!(f, "{:<w$}  {:>8}  {:>8}  {:<40}  {result}", t.topic, t.count_a, t.count_b, worst)?;
        }
        Ok(())
    }
}

fn or_absent(s: &str) -> &str {
    if s.is_empty() { "(absent)" } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerances_take_the_most_specific_rule() {
        let t = Tolerances::parse(&[
            "1e-9".into(),
            "x=0.5".into(),
            "vehicles[].x=0.1".into(),
            "/a:vehicles[].x=0.2".into(),
        ])
        .unwrap();
        assert_eq!(t.for_field("/a", "vehicles[].x"), 0.2);
        assert_eq!(t.for_field("/b", "vehicles[].x"), 0.1);
        assert_eq!(t.for_field("/b", "pose.x"), 0.5);
        assert_eq!(t.for_field("/b", "y"), 1e-9);
        assert_eq!(Tolerances::exact().for_field("/b", "y"), 0.0);
    }

    #[test]
    fn stamps_are_the_fields_under_a_stamp() {
        for f in ["header.stamp.sec", "header.stamp.nanosec", "markers[].header.stamp.nanosec", "stamp"] {
            assert!(is_stamp(f), "{f}");
        }
        for f in ["vehicles[].x", "clock.sec", "<log_time>", "stamped.x", "header.frame_id"] {
            assert!(!is_stamp(f), "{f}");
        }
    }

    #[test]
    fn the_largest_deviation_leaves_stamps_out_unless_asked() {
        let dev = |field: &str, max_deviation: f64, tolerance: f64| FieldDeviation {
            field: field.into(),
            max_deviation,
            tolerance,
            at_log_time_ns: 0,
        };
        let fields = [dev("header.stamp.nanosec", 9.3e8, 0.0), dev("vehicles[].x", 0.25, 0.0), dev("id", 0.0, 0.0)];
        assert_eq!(largest_deviation(&fields, false).unwrap().field, "vehicles[].x");
        assert_eq!(largest_deviation(&fields, true).unwrap().field, "header.stamp.nanosec");
        // A field over its tolerance comes before a larger one within it.
        let fields = [dev("y", 5.0, 10.0), dev("x", 0.25, 0.0)];
        assert_eq!(largest_deviation(&fields, false).unwrap().field, "x");
        // Only stamps deviate: nothing to show by default.
        assert_eq!(largest_deviation(&[dev("header.stamp.sec", 1.0, 0.0)], false), None);
    }

    #[test]
    fn bad_tolerances_are_refused_by_name() {
        let e = Tolerances::parse(&["x=fast".into()]).unwrap_err();
        assert!(e.contains("`x=fast`") && e.contains("`fast` is not a number"), "{e}");
        assert!(Tolerances::parse(&["-1".into()]).unwrap_err().contains(">= 0"));
        assert!(Tolerances::parse(&["=1".into()]).unwrap_err().contains("empty field name"));
    }

    #[test]
    fn the_walk_measures_numbers_and_names_the_first_difference() {
        let a = serde_json::json!({"v": [{"x": 1.0, "id": 3}, {"x": 2.0, "id": 4}], "flag": true});
        let b = serde_json::json!({"v": [{"x": 1.0, "id": 3}, {"x": 2.25, "id": 4}], "flag": false});
        let mut fields = BTreeMap::new();
        let tol = Tolerances::parse(&["x=0.5".into()]).unwrap();
        let mut w = Walk { topic: "/t", tolerances: &tol, log_time_ns: 7, fields: &mut fields, first: None };
        w.walk(&a, &b, "", "");
        // x deviates by 0.25, within its 0.5: the only difference is the flag.
        assert_eq!(w.first, Some(("flag".to_owned(), "true".to_owned(), "false".to_owned())));
        assert_eq!(fields["v[].x"].max_deviation, 0.25);
        assert_eq!(fields["v[].id"].max_deviation, 0.0);
        let mut fields = BTreeMap::new();
        let exact = Tolerances::exact();
        let mut w = Walk { topic: "/t", tolerances: &exact, log_time_ns: 7, fields: &mut fields, first: None };
        w.walk(&a, &b, "", "");
        // Fields are walked in name order: `flag` comes before `v`.
        assert_eq!(w.first, Some(("flag".to_owned(), "true".to_owned(), "false".to_owned())));
        let b = serde_json::json!({"v": [{"x": 1.0, "id": 3}, {"x": 2.25, "id": 4}], "flag": true});
        let mut fields = BTreeMap::new();
        let mut w = Walk { topic: "/t", tolerances: &exact, log_time_ns: 7, fields: &mut fields, first: None };
        w.walk(&a, &b, "", "");
        assert_eq!(w.first, Some(("v[1].x".to_owned(), "2.0".to_owned(), "2.25".to_owned())));
    }
}
