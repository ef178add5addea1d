//! A node's parameters on ROS 2's parameter services, as `ros2 param` uses them:
//! `~/list_parameters`, `~/get_parameters`, `~/get_parameter_types`, `~/describe_parameters`,
//! `~/set_parameters`, `~/set_parameters_atomically` (`rcl_interfaces`, the "enhanced" RPC
//! mapping of Jazzy's default RMW, Fast DDS: the reply carries the request's sample identity)
//! and `/parameter_events`.
//!
//! [`ParamTable`] is the logic, without DDS: every effective parameter with its value, a
//! description (the params file's comment, with its unit) and the range the config's
//! validation checks; a set is refused for an undeclared or read-only parameter (with the
//! reason), for a value of another type, and for a value the params file would refuse (the
//! same message, from the same loader: the set is checked as one more `-p` override).
//! [`ParamServices`] serves a table from a thread of its own and hands accepted changes to the
//! node ([`ParamServices::changes`]); a request that does not decode is logged and dropped by
//! the service layer, never a panic.

use crate::context::RosNode;
use anyhow::Context as _;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{MessageTypeName, Name, ServiceTypeName};
use socialdrive_params::{Constraint, ParamValue};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;
use tracing::{info, warn};

/// One declared parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    pub name: String,
    pub value: ParamValue,
    /// What it is, with its unit (from the config's documentation).
    pub description: String,
    /// The numeric rule its validation applies, if any.
    pub constraint: Option<Constraint>,
    /// `None`: can be set while the node runs; `Some(reason)`: read-only, and why.
    pub read_only: Option<String>,
    /// Handled by the parameter services themselves, not by the node's config.
    pub local: Option<LocalParam>,
}

/// A parameter every node has, outside its config, that the services check and apply
/// themselves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LocalParam {
    /// `log_level`: the process's log filter ([`crate::logging`]).
    LogLevel,
}

/// The name of the log filter parameter.
pub const LOG_LEVEL: &str = "log_level";

impl LocalParam {
    fn check(self, value: &ParamValue) -> Result<(), String> {
        match (self, value) {
            (LocalParam::LogLevel, ParamValue::String(d)) => crate::logging::check(d),
            (LocalParam::LogLevel, _) => Err("log_level is a string".into()),
        }
    }

    fn apply(self, value: &ParamValue) -> Result<(), String> {
        match (self, value) {
            (LocalParam::LogLevel, ParamValue::String(d)) => crate::logging::set(d),
            (LocalParam::LogLevel, _) => Err("log_level is a string".into()),
        }
    }
}

/// The `log_level` parameter: the process's log filter, settable when this crate set up the
/// logging ([`crate::logging::init`], as every node's command does).
pub fn log_level_spec() -> ParamSpec {
    let current = crate::logging::current();
    ParamSpec {
        name: LOG_LEVEL.to_owned(),
        value: ParamValue::String(current.clone().unwrap_or_default()),
        description: "The log filter, as RUST_LOG and --log-level give it (e.g. `debug`, \
                      `info,socialdrive_ros=debug`); a new value takes effect at once."
            .to_owned(),
        constraint: None,
        read_only: current.is_none().then(|| crate::logging::NOT_RELOADABLE.to_owned()),
        local: Some(LocalParam::LogLevel),
    }
}

/// The reason given for parameters that only take effect when the node starts.
pub const AT_START_ONLY: &str = "read at start-up only; restart the node with -p to change it";

/// Checks a set as the params file would: the `(dotted name, YAML value)` overrides on top of
/// the node's own sources; the error is the loader's message.
pub type CheckFn = Box<dyn Fn(&[(String, String)]) -> Result<(), String> + Send>;

/// The node's parameters and the rules for changing them.
pub struct ParamTable {
    specs: BTreeMap<String, ParamSpec>,
    check: CheckFn,
    /// Every accepted set so far, as overrides (later ones are checked on top of them).
    accepted: Vec<(String, String)>,
}

impl ParamTable {
    pub fn new(specs: Vec<ParamSpec>, check: CheckFn) -> Self {
        Self { specs: specs.into_iter().map(|s| (s.name.clone(), s)).collect(), check, accepted: Vec::new() }
    }

    /// Declares one more parameter (replacing one of the same name).
    pub fn declare(&mut self, spec: ParamSpec) {
        self.specs.insert(spec.name.clone(), spec);
    }

    /// Every declared name, sorted.
    pub fn names(&self) -> Vec<String> {
        self.specs.keys().cloned().collect()
    }

    pub fn get(&self, name: &str) -> Option<&ParamSpec> {
        self.specs.get(name)
    }

    /// `ListParameters`: the names under `prefixes` (all when empty) with fewer than `depth`
    /// dots below the prefix (0: any depth), and the prefixes of those names.
    pub fn list(&self, prefixes: &[String], depth: u64) -> (Vec<String>, Vec<String>) {
        let mut names = Vec::new();
        let mut found = BTreeSet::new();
        for name in self.specs.keys() {
            let below = if prefixes.is_empty() {
                Some(name.as_str())
            } else {
                prefixes.iter().find_map(|p| {
                    if name == p { Some("") } else { name.strip_prefix(p.as_str()).and_then(|r| r.strip_prefix('.')) }
                })
            };
            let Some(rest) = below else { continue };
            if depth != 0 && rest.matches('.').count() as u64 >= depth {
                continue;
            }
            names.push(name.clone());
            if let Some((prefix, _)) = name.rsplit_once('.') {
                found.insert(prefix.to_owned());
            }
        }
        (names, found.into_iter().collect())
    }

    /// Why setting `name` to `value` is refused before checking the value itself.
    fn refusal(&self, name: &str, value: &ParamValue) -> Option<String> {
        let Some(spec) = self.specs.get(name) else {
            return Some(format!("parameter `{name}` is not declared by this node"));
        };
        if let Some(reason) = &spec.read_only {
            return Some(format!("parameter `{name}` is read-only: {reason}"));
        }
        if std::mem::discriminant(&spec.value) != std::mem::discriminant(value) {
            return Some(format!(
                "parameter `{name}` is of type {}, setting it to {} is not allowed",
                spec.value.type_name(),
                value.type_name()
            ));
        }
        None
    }

    fn local(&self, name: &str) -> Option<LocalParam> {
        self.specs.get(name).and_then(|s| s.local)
    }

    fn check_values(&self, params: &[(String, ParamValue)]) -> Result<Vec<(String, String)>, String> {
        for (name, value) in params {
            if let Some(why) = self.refusal(name, value) {
                return Err(why);
            }
            if let Some(local) = self.local(name) {
                local.check(value).map_err(|e| format!("parameter `{name}`: {e}"))?;
            }
        }
        let mut overrides = self.accepted.clone();
        overrides.extend(params.iter().filter(|(n, _)| self.local(n).is_none()).map(|(n, v)| (n.clone(), v.to_yaml())));
        (self.check)(&overrides)?;
        Ok(overrides)
    }

    /// `SetParametersAtomically`: all of `params` or none; `Ok` carries the accepted values.
    pub fn set_all(&mut self, params: &[(String, ParamValue)]) -> Result<(), String> {
        let overrides = self.check_values(params)?;
        for (name, value) in params {
            if let Some(local) = self.local(name) {
                local.apply(value).map_err(|e| format!("parameter `{name}`: {e}"))?;
            }
        }
        self.accepted = overrides;
        for (name, value) in params {
            if let Some(spec) = self.specs.get_mut(name) {
                spec.value = value.clone();
            }
        }
        Ok(())
    }

    /// `SetParameters`: each of `params` in turn (a refused one leaves the others).
    pub fn set_each(&mut self, params: &[(String, ParamValue)]) -> Vec<Result<(), String>> {
        params.iter().map(|p| self.set_all(std::slice::from_ref(p))).collect()
    }
}

/// `rcl_interfaces/msg/ParameterValue` of a value.
pub fn to_raw(value: &ParamValue) -> raw::ParameterValue {
    let mut v = raw::ParameterValue {
        ptype: raw::ParameterType::NOT_SET,
        boolean_value: false,
        int_value: 0,
        double_value: 0.0,
        string_value: String::new(),
        byte_array: Vec::new(),
        bool_array: Vec::new(),
        int_array: Vec::new(),
        double_array: Vec::new(),
        string_array: Vec::new(),
    };
    match value {
        ParamValue::Bool(b) => (v.ptype, v.boolean_value) = (raw::ParameterType::BOOL, *b),
        ParamValue::Integer(i) => (v.ptype, v.int_value) = (raw::ParameterType::INTEGER, *i),
        ParamValue::Double(x) => (v.ptype, v.double_value) = (raw::ParameterType::DOUBLE, *x),
        ParamValue::String(s) => (v.ptype, v.string_value) = (raw::ParameterType::STRING, s.clone()),
        ParamValue::BoolArray(a) => (v.ptype, v.bool_array) = (raw::ParameterType::BOOL_ARRAY, a.clone()),
        ParamValue::IntegerArray(a) => (v.ptype, v.int_array) = (raw::ParameterType::INTEGER_ARRAY, a.clone()),
        ParamValue::DoubleArray(a) => (v.ptype, v.double_array) = (raw::ParameterType::DOUBLE_ARRAY, a.clone()),
        ParamValue::StringArray(a) => (v.ptype, v.string_array) = (raw::ParameterType::STRING_ARRAY, a.clone()),
    }
    v
}

/// The value a peer sent, or why it is not one (`NOT_SET`, a byte array, an unknown type).
pub fn from_raw(v: &raw::ParameterValue) -> Result<ParamValue, String> {
    Ok(match v.ptype {
        raw::ParameterType::BOOL => ParamValue::Bool(v.boolean_value),
        raw::ParameterType::INTEGER => ParamValue::Integer(v.int_value),
        raw::ParameterType::DOUBLE => ParamValue::Double(v.double_value),
        raw::ParameterType::STRING => ParamValue::String(v.string_value.clone()),
        raw::ParameterType::BOOL_ARRAY => ParamValue::BoolArray(v.bool_array.clone()),
        raw::ParameterType::INTEGER_ARRAY => ParamValue::IntegerArray(v.int_array.clone()),
        raw::ParameterType::DOUBLE_ARRAY => ParamValue::DoubleArray(v.double_array.clone()),
        raw::ParameterType::STRING_ARRAY => ParamValue::StringArray(v.string_array.clone()),
        raw::ParameterType::NOT_SET => return Err("deleting (NOT_SET) a parameter is not supported".into()),
        other => return Err(format!("parameter type {other} is not supported")),
    })
}

fn type_code(value: &ParamValue) -> u8 {
    to_raw(value).ptype
}

/// `rcl_interfaces/msg/ParameterDescriptor` of `name` (an undeclared name: type NOT_SET).
pub fn describe(table: &ParamTable, name: &str) -> raw::ParameterDescriptor {
    let Some(spec) = table.get(name) else {
        return raw::ParameterDescriptor {
            name: name.to_owned(),
            r#type: raw::ParameterType::NOT_SET,
            description: "not declared by this node".into(),
            additional_constraints: String::new(),
            read_only: true,
            dynamic_typing: false,
            floating_point_range: Vec::new(),
            integer_range: Vec::new(),
        };
    };
    let mut floating_point_range = Vec::new();
    let mut integer_range = Vec::new();
    let mut additional = Vec::new();
    if let Some(c) = &spec.constraint {
        additional.push(format!("must be {}", c.text));
        match spec.value {
            ParamValue::Double(_) => {
                floating_point_range.push(raw::FloatingPointRange { from_value: c.from, to_value: c.to, step: 0.0 })
            }
            ParamValue::Integer(_) => integer_range.push(raw::IntegerRange {
                from_value: c.from as i64,
                to_value: if c.to >= i64::MAX as f64 { i64::MAX } else { c.to as i64 },
                step: 0,
            }),
            _ => {}
        }
    }
    if let Some(reason) = &spec.read_only {
        additional.push(reason.clone());
    }
    raw::ParameterDescriptor {
        name: name.to_owned(),
        r#type: type_code(&spec.value),
        description: spec.description.clone(),
        additional_constraints: additional.join("; "),
        read_only: spec.read_only.is_some(),
        dynamic_typing: false,
        floating_point_range,
        integer_range,
    }
}

fn result(r: Result<(), String>) -> raw::SetParametersResult {
    match r {
        Ok(()) => raw::SetParametersResult { successful: true, reason: String::new() },
        Err(reason) => raw::SetParametersResult { successful: false, reason },
    }
}

/// The requested `(name, value)` pairs, or the first one that is not a value.
fn requested(params: &[raw::Parameter]) -> Vec<(String, Result<ParamValue, String>)> {
    params.iter().map(|p| (p.name.clone(), from_raw(&p.value))).collect()
}

/// The documentation of the shipped params files, `config/*.yaml` (the comment above each key).
pub mod docs {
    pub const SIM: &str = include_str!("../../../config/sim.yaml");
    pub const SIMULATOR: &str = include_str!("../../../config/simulator.yaml");
    pub const PLANNER: &str = include_str!("../../../config/planner.yaml");
    pub const DPL: &str = include_str!("../../../config/dpl.yaml");
    pub const TRAINER: &str = include_str!("../../../config/trainer.yaml");
}

/// The table of a node's effective parameters `params` (dotted names), documented by the
/// params files `doc_texts` (see [`docs`]), with the ranges `constraints`, where only the
/// names in `settable` may change at run time.
pub fn node_table(
    params: Vec<(String, ParamValue)>,
    constraints: &BTreeMap<String, Constraint>,
    doc_texts: &[&str],
    settable: &[&str],
    check: CheckFn,
) -> ParamTable {
    let mut docs = BTreeMap::new();
    for text in doc_texts {
        docs.extend(socialdrive_params::key_docs(text));
    }
    let specs = params
        .into_iter()
        .map(|(name, value)| {
            let constraint = constraints.get(&name).cloned();
            let mut description = docs.get(&name).cloned().unwrap_or_else(|| "(not documented)".to_owned());
            if let Some(c) = &constraint {
                description.push_str(&format!(" Range: {}.", c.text));
            }
            let read_only = (!settable.contains(&name.as_str())).then(|| AT_START_ONLY.to_owned());
            ParamSpec { name, value, description, constraint, read_only, local: None }
        })
        .collect();
    ParamTable::new(specs, check)
}

/// The reason given for the bag recorder's and player's parameters, which are their
/// command-line options.
pub const COMMAND_LINE_ONLY: &str =
    "a command-line option, read at start-up only; restart with the option to change it";

/// A table of read-only parameters `(name, value, description)`: the recorder's and the
/// player's, whose settings are their command-line options (shown as parameters so that
/// `ros2 param list / get / describe` work on them as on rosbag2's nodes).
pub fn read_only_table(params: Vec<(&str, ParamValue, &str)>) -> ParamTable {
    let specs = params
        .into_iter()
        .map(|(name, value, description)| ParamSpec {
            name: name.to_owned(),
            value,
            description: description.to_owned(),
            constraint: None,
            read_only: Some(COMMAND_LINE_ONLY.to_owned()),
            local: None,
        })
        .collect();
    // Every set is refused as read-only before it reaches the check.
    ParamTable::new(specs, Box::new(|_| Ok(())))
}

type Srv<Q, R> = ros2_client::dds::Server<Q, R>;

struct Servers {
    list: Srv<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    get: Srv<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    types: Srv<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    describe: Srv<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
    set: Srv<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    set_atomically: Srv<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    events: ros2_client::dds::Publisher<raw::ParameterEvent>,
}

/// The parameter services of one node, served from their own thread while this lives.
pub struct ParamServices {
    changes: mpsc::Receiver<(String, ParamValue)>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// How often the thread looks for requests.
const POLL: Duration = Duration::from_millis(5);

impl ParamServices {
    /// Creates the services of `node` over `table`, with `log_level` added, and starts
    /// serving them.
    pub fn start(node: &mut RosNode, mut table: ParamTable) -> anyhow::Result<Self> {
        table.declare(log_level_spec());
        let fqn = node.fqn().to_owned();
        let qos = crate::qos::services();
        let inner = node.inner_mut();
        let mapping = ros2_client::dds::ServiceMapping::Enhanced;
        let name = |s: &str| Name::new(&fqn, s).map_err(|e| anyhow::anyhow!("service {fqn}/{s}: {e}"));
        let ty = |s: &str| ServiceTypeName::new("rcl_interfaces", s);
        let ctx = |s: &str| format!("creating the service {fqn}/{s}");
        let servers = Servers {
            list: inner
                .create_server(mapping, &name("list_parameters")?, &ty("ListParameters"), qos.clone(), qos.clone())
                .with_context(|| ctx("list_parameters"))?,
            get: inner
                .create_server(mapping, &name("get_parameters")?, &ty("GetParameters"), qos.clone(), qos.clone())
                .with_context(|| ctx("get_parameters"))?,
            types: inner
                .create_server(
                    mapping,
                    &name("get_parameter_types")?,
                    &ty("GetParameterTypes"),
                    qos.clone(),
                    qos.clone(),
                )
                .with_context(|| ctx("get_parameter_types"))?,
            describe: inner
                .create_server(
                    mapping,
                    &name("describe_parameters")?,
                    &ty("DescribeParameters"),
                    qos.clone(),
                    qos.clone(),
                )
                .with_context(|| ctx("describe_parameters"))?,
            set: inner
                .create_server(mapping, &name("set_parameters")?, &ty("SetParameters"), qos.clone(), qos.clone())
                .with_context(|| ctx("set_parameters"))?,
            set_atomically: inner
                .create_server(
                    mapping,
                    &name("set_parameters_atomically")?,
                    &ty("SetParametersAtomically"),
                    qos.clone(),
                    qos.clone(),
                )
                .with_context(|| ctx("set_parameters_atomically"))?,
            events: {
                let events_qos = crate::qos::parameter_events();
                let topic = inner
                    .create_topic(
                        &Name::new("/", "parameter_events").map_err(|e| anyhow::anyhow!("/parameter_events: {e}"))?,
                        MessageTypeName::new("rcl_interfaces", "ParameterEvent"),
                        &events_qos,
                    )
                    .context("creating /parameter_events")?;
                inner.create_publisher(&topic, Some(events_qos)).context("creating a /parameter_events publisher")?
            },
        };
        let (tx, changes) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name(format!("params{fqn}"))
                .spawn(move || serve(servers, table, &fqn, &tx, &stop))?
        };
        Ok(Self { changes, stop, thread: Some(thread) })
    }

    /// The changes accepted since the last call, in order.
    pub fn changes(&self) -> Vec<(String, ParamValue)> {
        self.changes.try_iter().collect()
    }
}

impl Drop for ParamServices {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.thread.take() {
            let _ = h.join();
        }
    }
}

fn serve(s: Servers, mut table: ParamTable, fqn: &str, tx: &mpsc::Sender<(String, ParamValue)>, stop: &AtomicBool) {
    let publish = |changed: &[(String, ParamValue)]| {
        if changed.is_empty() {
            return;
        }
        let event = raw::ParameterEvent {
            stamp: ros2_client::builtin_interfaces::Time::now(),
            node: fqn.to_owned(),
            new_parameters: Vec::new(),
            changed_parameters: changed
                .iter()
                .map(|(name, value)| raw::Parameter { name: name.clone(), value: to_raw(value) })
                .collect(),
            deleted_parameters: Vec::new(),
        };
        if let Err(e) = s.events.publish(event) {
            warn!(node = fqn, "publishing a parameter event: {e:?}");
        }
        for c in changed {
            info!(node = fqn, parameter = %c.0, value = %c.1.to_yaml(), "parameter set");
            // The services applied the log level themselves; the node gets its own changes.
            if c.0 != LOG_LEVEL {
                let _ = tx.send(c.clone());
            }
        }
    };
    let reply_err = |what: &str, e: &dyn std::fmt::Debug| warn!(node = fqn, "{what}: {e:?}");
    while !stop.load(Ordering::SeqCst) {
        let mut busy = false;
        match s.list.receive_request() {
            Ok(Some((id, req))) => {
                busy = true;
                let (names, prefixes) = table.list(&req.prefixes, req.depth);
                let resp = rcl::ListParametersResponse { result: rcl::ListParametersResult { names, prefixes } };
                s.list.send_response(id, resp).unwrap_or_else(|e| reply_err("list_parameters reply", &e));
            }
            Ok(None) => {}
            Err(e) => reply_err("a list_parameters request that does not decode", &e),
        }
        match s.get.receive_request() {
            Ok(Some((id, req))) => {
                busy = true;
                let values = req
                    .names
                    .iter()
                    .map(|n| table.get(n).map_or_else(from_raw_not_set, |spec| to_raw(&spec.value)))
                    .collect();
                s.get
                    .send_response(id, rcl::GetParametersResponse { values })
                    .unwrap_or_else(|e| reply_err("get_parameters reply", &e));
            }
            Ok(None) => {}
            Err(e) => reply_err("a get_parameters request that does not decode", &e),
        }
        match s.types.receive_request() {
            Ok(Some((id, req))) => {
                busy = true;
                let values = req
                    .names
                    .iter()
                    .map(|n| table.get(n).map_or(raw::ParameterType::NOT_SET, |spec| type_code(&spec.value)))
                    .collect();
                s.types
                    .send_response(id, rcl::GetParameterTypesResponse { values })
                    .unwrap_or_else(|e| reply_err("get_parameter_types reply", &e));
            }
            Ok(None) => {}
            Err(e) => reply_err("a get_parameter_types request that does not decode", &e),
        }
        match s.describe.receive_request() {
            Ok(Some((id, req))) => {
                busy = true;
                let values = req.names.iter().map(|n| describe(&table, n)).collect();
                s.describe
                    .send_response(id, rcl::DescribeParametersResponse { values })
                    .unwrap_or_else(|e| reply_err("describe_parameters reply", &e));
            }
            Ok(None) => {}
            Err(e) => reply_err("a describe_parameters request that does not decode", &e),
        }
        match s.set.receive_request() {
            Ok(Some((id, req))) => {
                busy = true;
                let mut changed = Vec::new();
                let results = requested(&req.parameter)
                    .into_iter()
                    .map(|(name, value)| {
                        let r = value.and_then(|v| {
                            let p = (name, v);
                            table.set_all(std::slice::from_ref(&p)).map(|()| changed.push(p))
                        });
                        result(r)
                    })
                    .collect();
                s.set
                    .send_response(id, rcl::SetParametersResponse { results })
                    .unwrap_or_else(|e| reply_err("set_parameters reply", &e));
                publish(&changed);
            }
            Ok(None) => {}
            Err(e) => reply_err("a set_parameters request that does not decode", &e),
        }
        match s.set_atomically.receive_request() {
            Ok(Some((id, req))) => {
                busy = true;
                let params: Result<Vec<(String, ParamValue)>, String> = requested(&req.parameter)
                    .into_iter()
                    .map(|(n, v)| v.map(|v| (n.clone(), v)).map_err(|e| format!("parameter `{n}`: {e}")))
                    .collect();
                let r = params.and_then(|p| table.set_all(&p).map(|()| p));
                let changed = r.as_ref().map_or_else(|_| Vec::new(), Clone::clone);
                s.set_atomically
                    .send_response(id, rcl::SetParametersAtomicallyResponse { result: result(r.map(|_| ())) })
                    .unwrap_or_else(|e| reply_err("set_parameters_atomically reply", &e));
                publish(&changed);
            }
            Ok(None) => {}
            Err(e) => reply_err("a set_parameters_atomically request that does not decode", &e),
        }
        if !busy {
            std::thread::sleep(POLL);
        }
    }
}

fn from_raw_not_set() -> raw::ParameterValue {
    let mut v = to_raw(&ParamValue::Bool(false));
    v.ptype = raw::ParameterType::NOT_SET;
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(name: &str, value: ParamValue, read_only: bool) -> ParamSpec {
        ParamSpec {
            name: name.into(),
            value,
            description: format!("{name} [s]"),
            constraint: Some(Constraint { key: name.into(), from: 0.0, to: f64::MAX, text: ">= 0 [-]".into() }),
            read_only: read_only.then(|| AT_START_ONLY.to_owned()),
            local: None,
        }
    }

    /// A table whose check refuses negative values of `node.real_time_factor`, with the
    /// loader's style of message, and records what it was asked.
    /// Every set of overrides the check was asked about.
    type Seen = Arc<std::sync::Mutex<Vec<Vec<(String, String)>>>>;

    fn table() -> (ParamTable, Seen) {
        let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
        let log = seen.clone();
        let check: CheckFn = Box::new(move |ov: &[(String, String)]| {
            log.lock().unwrap().push(ov.to_vec());
            match ov.iter().rev().find(|(k, _)| k == "node.real_time_factor") {
                Some((_, v)) if v.starts_with('-') => {
                    Err(format!("-p override: parameter `node.real_time_factor` = {v}: must be >= 0 [-]"))
                }
                _ => Ok(()),
            }
        });
        let t = ParamTable::new(
            vec![
                spec("node.real_time_factor", ParamValue::Double(1.0), false),
                spec("node.episodes", ParamValue::Integer(1), true),
                spec("seed", ParamValue::Integer(0), true),
                spec("layout.lane_width", ParamValue::Double(4.0), true),
            ],
            check,
        );
        (t, seen)
    }

    #[test]
    fn list_filters_by_prefix_and_depth() {
        let (t, _) = table();
        let (names, prefixes) = t.list(&[], 0);
        assert_eq!(names, ["layout.lane_width", "node.episodes", "node.real_time_factor", "seed"]);
        assert_eq!(prefixes, ["layout", "node"]);
        let (names, _) = t.list(&[], 1);
        assert_eq!(names, ["seed"]);
        let (names, prefixes) = t.list(&["node".into()], 1);
        assert_eq!(names, ["node.episodes", "node.real_time_factor"]);
        assert_eq!(prefixes, ["node"]);
    }

    #[test]
    fn a_settable_parameter_takes_a_valid_value_and_refuses_one_out_of_range() {
        let (mut t, seen) = table();
        let set = |t: &mut ParamTable, v: f64| t.set_each(&[("node.real_time_factor".into(), ParamValue::Double(v))]);
        assert_eq!(set(&mut t, 0.0), [Ok(())]);
        assert_eq!(t.get("node.real_time_factor").unwrap().value, ParamValue::Double(0.0));
        assert_eq!(seen.lock().unwrap().last().unwrap(), &[("node.real_time_factor".to_owned(), "0.0".to_owned())]);
        let r = set(&mut t, -2.0);
        assert_eq!(r, [Err("-p override: parameter `node.real_time_factor` = -2.0: must be >= 0 [-]".to_owned())]);
        assert_eq!(t.get("node.real_time_factor").unwrap().value, ParamValue::Double(0.0), "unchanged");
    }

    #[test]
    fn read_only_undeclared_and_mistyped_sets_are_refused_with_the_reason() {
        let (mut t, seen) = table();
        let r = t.set_each(&[("node.episodes".into(), ParamValue::Integer(3))]);
        assert_eq!(r, [Err(format!("parameter `node.episodes` is read-only: {AT_START_ONLY}"))]);
        let r = t.set_each(&[("node.nope".into(), ParamValue::Integer(3))]);
        assert_eq!(r, [Err("parameter `node.nope` is not declared by this node".to_owned())]);
        let r = t.set_each(&[("node.real_time_factor".into(), ParamValue::Integer(2))]);
        assert_eq!(
            r,
            [Err(
                "parameter `node.real_time_factor` is of type double, setting it to integer is not allowed".to_owned()
            )]
        );
        assert!(seen.lock().unwrap().is_empty(), "refused before the value check");
    }

    #[test]
    fn atomic_sets_apply_all_or_nothing() {
        let (mut t, _) = table();
        let ok = ("node.real_time_factor".to_owned(), ParamValue::Double(2.0));
        let bad = ("node.episodes".to_owned(), ParamValue::Integer(2));
        assert!(t.set_all(&[ok.clone(), bad]).is_err());
        assert_eq!(t.get("node.real_time_factor").unwrap().value, ParamValue::Double(1.0));
        assert_eq!(t.set_all(&[ok]), Ok(()));
        assert_eq!(t.get("node.real_time_factor").unwrap().value, ParamValue::Double(2.0));
    }

    #[test]
    fn descriptors_carry_type_description_range_and_read_only() {
        let (t, _) = table();
        let d = describe(&t, "node.real_time_factor");
        assert_eq!(d.r#type, raw::ParameterType::DOUBLE);
        assert_eq!(d.description, "node.real_time_factor [s]");
        assert!(!d.read_only);
        assert_eq!(d.floating_point_range.len(), 1);
        assert_eq!(d.floating_point_range[0].from_value, 0.0);
        assert_eq!(d.additional_constraints, "must be >= 0 [-]");
        let d = describe(&t, "node.episodes");
        assert!(d.read_only);
        assert_eq!(d.integer_range[0].to_value, i64::MAX);
        assert_eq!(describe(&t, "missing").r#type, raw::ParameterType::NOT_SET);
    }

    #[test]
    fn values_round_trip_through_the_wire_type_and_bad_ones_are_errors() {
        for v in [
            ParamValue::Bool(true),
            ParamValue::Integer(-4),
            ParamValue::Double(0.5),
            ParamValue::String("rule".into()),
            ParamValue::DoubleArray(vec![1.0, 2.0]),
            ParamValue::StringArray(vec!["a".into()]),
        ] {
            assert_eq!(from_raw(&to_raw(&v)), Ok(v));
        }
        assert!(from_raw(&from_raw_not_set()).is_err());
        let mut bytes = to_raw(&ParamValue::Bool(false));
        bytes.ptype = raw::ParameterType::BYTE_ARRAY;
        assert!(from_raw(&bytes).is_err());
        bytes.ptype = 77;
        assert_eq!(from_raw(&bytes), Err("parameter type 77 is not supported".to_owned()));
    }
}
