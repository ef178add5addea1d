//! Reading params files and `-p` overrides into one parameter tree, then into a typed config.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_norway::{Mapping, Value};

use crate::{ParamsError, ParamsErrors, Validate, Validator};

/// Source name used for errors about values given as `-p key:=value` overrides.
pub const OVERRIDE_SOURCE: &str = "-p override";
/// Source name used by [`from_yaml_str`] callers that have no better name.
pub const STRING_SOURCE: &str = "<string>";
/// Source name for errors about values that no file or override set (they came from `Default`).
pub const DEFAULTS_SOURCE: &str = "<defaults>";
/// An empty file list for [`load`], whose `impl AsRef<Path>` cannot be inferred from `&[]`.
pub const NO_FILES: &[&str] = &[];

/// The merged `ros__parameters` tree plus, per dotted key, the source that set it last.
#[derive(Default)]
struct Tree {
    root: Mapping,
    provenance: BTreeMap<String, String>,
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() { key.to_owned() } else { format!("{prefix}.{key}") }
}

fn key_string(k: &Value) -> Option<String> {
    match k {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}

/// Deep-merges `src` into `dst` (maps key by key, anything else replaces), recording the source
/// of each written key in `prov` when given.
fn merge(dst: &mut Mapping, prefix: &str, src: Mapping, source: &str, mut prov: Option<&mut BTreeMap<String, String>>) {
    for (k, v) in src {
        let ks = key_string(&k).unwrap_or_default();
        let full = join(prefix, &ks);
        if let Some(p) = prov.as_deref_mut() {
            p.insert(full.clone(), source.to_owned());
        }
        match (dst.get_mut(&k), v) {
            (Some(Value::Mapping(d)), Value::Mapping(s)) => {
                merge(d, &full, s, source, prov.as_deref_mut());
            }
            (_, v) => {
                if let Some(p) = prov.as_deref_mut() {
                    let dot = format!("{full}.");
                    let idx = format!("{full}[");
                    p.retain(|key, _| !key.starts_with(&dot) && !key.starts_with(&idx));
                }
                match v {
                    Value::Mapping(s) => {
                        let mut fresh = Mapping::new();
                        merge(&mut fresh, &full, s, source, prov.as_deref_mut());
                        dst.insert(k, Value::Mapping(fresh));
                    }
                    other => {
                        dst.insert(k, other);
                    }
                }
            }
        }
    }
}

/// Splits a dotted key into its non-empty segments.
fn split_key(key: &str) -> Option<Vec<&str>> {
    let segs: Vec<&str> = key.split('.').collect();
    if segs.iter().any(|s| s.is_empty()) { None } else { Some(segs) }
}

/// Wraps `value` in maps so that it sits at `segs` (`["a", "b"]`, v -> `{a: {b: v}}`).
fn nest(segs: &[&str], value: Value) -> Mapping {
    let mut v = value;
    for seg in segs[1..].iter().rev() {
        let mut m = Mapping::new();
        m.insert(Value::String((*seg).to_owned()), v);
        v = Value::Mapping(m);
    }
    let mut m = Mapping::new();
    m.insert(Value::String(segs[0].to_owned()), v);
    m
}

/// Turns keys into strings and expands dotted keys (`a.b: 1` -> `a: {b: 1}`), recursively.
fn normalize(m: Mapping, source: &str, prefix: &str) -> Result<Mapping, ParamsError> {
    let mut out = Mapping::new();
    for (k, v) in m {
        let Some(ks) = key_string(&k) else {
            return Err(ParamsError::new(
                source,
                prefix,
                format!("parameter names must be strings, found key {}", short_yaml(&k)),
            ));
        };
        let full = join(prefix, &ks);
        let Some(segs) = split_key(&ks) else {
            return Err(ParamsError::new(source, full, "empty segment in dotted parameter name"));
        };
        let v = match v {
            Value::Mapping(inner) => Value::Mapping(normalize(inner, source, &full)?),
            other => other,
        };
        merge(&mut out, "", nest(&segs, v), source, None);
    }
    Ok(out)
}

fn short_yaml(v: &Value) -> String {
    serde_norway::to_string(v).map(|s| s.trim_end().to_owned()).unwrap_or_else(|_| "?".into())
}

/// True if `text` matches glob `pat`, where `*` matches any run of characters.
fn glob(pat: &str, text: &str) -> bool {
    let (p, t): (Vec<char>, Vec<char>) = (pat.chars().collect(), text.chars().collect());
    let (mut pi, mut ti) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while ti < t.len() {
        if pi < p.len() && p[pi] == '*' {
            star = Some((pi, ti));
            pi += 1;
        } else if pi < p.len() && p[pi] == t[ti] {
            pi += 1;
            ti += 1;
        } else if let Some((sp, st)) = star {
            pi = sp + 1;
            ti = st + 1;
            star = Some((sp, st + 1));
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

fn tokens(name: &str) -> Vec<&str> {
    name.strip_prefix('/').unwrap_or(name).split('/').collect()
}

/// Whether a params-file top-level key (`/**`, `node`, `/ns/node`, `/**/node`, `/ns/*_ctrl`)
/// selects the node with fully qualified name `node_fqn`, as rclcpp matches them: a name without
/// a leading `/` is taken as absolute (`node` is `/node`), `*` matches within one path token and
/// a `**` token matches any number (zero included) of tokens.
pub fn node_matches(pattern: &str, node_fqn: &str) -> bool {
    let p = tokens(pattern);
    let f = tokens(node_fqn);
    // ok[i][j]: p[i..] matches f[j..]
    let mut ok = vec![vec![false; f.len() + 1]; p.len() + 1];
    ok[p.len()][f.len()] = true;
    for i in (0..p.len()).rev() {
        for j in (0..=f.len()).rev() {
            ok[i][j] = if p[i] == "**" {
                ok[i + 1][j] || (j < f.len() && ok[i][j + 1])
            } else {
                j < f.len() && glob(p[i], f[j]) && ok[i + 1][j + 1]
            };
        }
    }
    ok[0][0]
}

/// Accumulates files and overrides into a [`Tree`], collecting errors.
#[derive(Default)]
struct Loader {
    tree: Tree,
    errors: Vec<ParamsError>,
}

impl Loader {
    fn add(&mut self, params: Mapping, source: &str) {
        let prov = &mut self.tree.provenance;
        merge(&mut self.tree.root, "", params, source, Some(prov));
    }

    fn add_text(&mut self, text: &str, source: &str, node_fqn: &str) {
        let doc: Value = match serde_norway::from_str(text) {
            Ok(v) => v,
            Err(e) => {
                let mut msg = format!("invalid YAML: {e}");
                if let (Some(loc), false) = (e.location(), msg.contains(" line ")) {
                    msg.push_str(&format!(" at line {} column {}", loc.line(), loc.column()));
                }
                self.errors.push(ParamsError::new(source, "", msg));
                return;
            }
        };
        let top = match doc {
            Value::Null => return,
            Value::Mapping(m) => m,
            other => {
                self.errors.push(ParamsError::new(
                    source,
                    "",
                    format!("top level must be a map of node names (e.g. `/**:`), found {}", kind(&other)),
                ));
                return;
            }
        };
        for (name, entry) in top {
            let Some(name) = key_string(&name) else {
                self.errors.push(ParamsError::new(
                    source,
                    "",
                    format!("top-level key {} is not a node name", short_yaml(&name)),
                ));
                continue;
            };
            match self.entry_params(&name, entry, source) {
                Ok(params) if node_matches(&name, node_fqn) => self.add(params, source),
                Ok(_) => {}
                Err(e) => self.errors.push(e),
            }
        }
    }

    fn entry_params(&self, name: &str, entry: Value, source: &str) -> Result<Mapping, ParamsError> {
        let missing = || {
            ParamsError::new(
                source,
                "",
                format!(
                    "node entry `{name}` has no `ros__parameters` map (expected `{name}: {{ ros__parameters: {{ ... }} }}`)"
                ),
            )
        };
        let Value::Mapping(mut m) = entry else {
            return Err(missing());
        };
        let Some(params) = m.remove("ros__parameters") else {
            return Err(missing());
        };
        if let Some((k, _)) = m.iter().next() {
            return Err(ParamsError::new(
                source,
                "",
                format!("node entry `{name}`: unexpected key {} beside `ros__parameters`", short_yaml(k)),
            ));
        }
        let mut params = match params {
            Value::Null => return Ok(Mapping::new()),
            p @ Value::Mapping(_) => p,
            other => {
                return Err(ParamsError::new(
                    source,
                    "",
                    format!("node entry `{name}`: `ros__parameters` must be a map, found {}", kind(&other)),
                ));
            }
        };
        params.apply_merge().map_err(|e| ParamsError::new(source, "", format!("node entry `{name}`: {e}")))?;
        match params {
            Value::Mapping(p) => normalize(p, source, ""),
            _ => Ok(Mapping::new()),
        }
    }

    fn add_override(&mut self, key: &str, value: &str) {
        let Some(segs) = split_key(key) else {
            self.errors.push(ParamsError::new(
                OVERRIDE_SOURCE,
                key,
                "invalid parameter name (empty or with an empty dotted segment)",
            ));
            return;
        };
        let parsed = if value.trim().is_empty() {
            Ok(Value::String(value.to_owned()))
        } else {
            serde_norway::from_str::<Value>(value)
        };
        let parsed = match parsed {
            Ok(Value::Mapping(m)) => normalize(m, OVERRIDE_SOURCE, key).map(Value::Mapping),
            Ok(v) => Ok(v),
            Err(e) => Err(ParamsError::new(OVERRIDE_SOURCE, key, format!("cannot parse value `{value}` as YAML: {e}"))),
        };
        match parsed {
            Ok(v) => self.add(nest(&segs, v), OVERRIDE_SOURCE),
            Err(e) => self.errors.push(e),
        }
    }

    fn finish<T: DeserializeOwned + Default + Validate>(self) -> Result<T, ParamsErrors> {
        if !self.errors.is_empty() {
            return Err(ParamsErrors(self.errors));
        }
        let tree = self.tree;
        let value: T = if tree.root.is_empty() {
            T::default()
        } else {
            serde_path_to_error::deserialize(Value::Mapping(tree.root.clone())).map_err(|e| {
                let path = e.path().to_string();
                let key = if path == "." { String::new() } else { path };
                let source = tree.source_of(&key);
                ParamsError::new(source, key, e.into_inner().to_string())
            })?
        };
        let mut v = Validator::new();
        value.validate(&mut v);
        v.finish(DEFAULTS_SOURCE).map_err(|errs| {
            ParamsErrors(
                errs.into_iter()
                    .map(|mut e| {
                        e.source_name = tree.source_of(&e.key);
                        e
                    })
                    .collect(),
            )
        })?;
        Ok(value)
    }
}

impl Tree {
    /// The source that last set `key` or, failing that, its nearest ancestor; else `<defaults>`.
    fn source_of(&self, key: &str) -> String {
        let mut k = key;
        loop {
            if let Some(s) = self.provenance.get(k) {
                return s.clone();
            }
            match k.rfind(['.', '[']) {
                Some(i) => k = &k[..i],
                None => return DEFAULTS_SOURCE.to_owned(),
            }
        }
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a bool",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Sequence(_) => "a list",
        Value::Mapping(_) => "a map",
        Value::Tagged(_) => "a tagged value",
    }
}

fn absolute(node_fqn: &str) -> String {
    if node_fqn.starts_with('/') { node_fqn.to_owned() } else { format!("/{node_fqn}") }
}

/// Loads one node's parameters into `T`.
///
/// `files` are params files applied in order, then `overrides` (`("a.b.c", "value")`, the value
/// parsed as a YAML scalar/flow value as ROS 2 does for `-p a.b.c:=value`; an empty value is the
/// empty string). In each file the entries whose top-level key selects `node_fqn` (see
/// [`node_matches`]) are merged in file order, later wins, nested maps key by key. Dotted keys
/// inside `ros__parameters` are expanded into nested maps. Keys not set anywhere keep their
/// `T::default()` values (the config structs use `#[serde(default)]`); with nothing set at all
/// the result is `T::default()`. The result is then checked with [`Validate`].
///
/// Every file is read before giving up, so all unreadable / malformed files are reported; each
/// error names its file (or [`OVERRIDE_SOURCE`]) and dotted key.
pub fn load<T: DeserializeOwned + Default + Validate>(
    files: &[impl AsRef<Path>],
    overrides: &[(String, String)],
    node_fqn: &str,
) -> Result<T, ParamsErrors> {
    let fqn = absolute(node_fqn);
    let mut loader = Loader::default();
    for f in files {
        let path = f.as_ref();
        let name = path.display().to_string();
        match std::fs::read_to_string(path) {
            Ok(text) => loader.add_text(&text, &name, &fqn),
            Err(e) => loader.errors.push(ParamsError::new(name, "", format!("cannot read params file: {e}"))),
        }
    }
    for (k, v) in overrides {
        loader.add_override(k, v);
    }
    loader.finish()
}

/// Like [`load`] for one params file given as text; `source_name` (e.g. [`STRING_SOURCE`]) names
/// it in errors.
pub fn from_yaml_str<T: DeserializeOwned + Default + Validate>(
    text: &str,
    source_name: &str,
    node_fqn: &str,
) -> Result<T, ParamsErrors> {
    let mut loader = Loader::default();
    loader.add_text(text, source_name, &absolute(node_fqn));
    loader.finish()
}

/// Renders a config as a params file (`/**:` / `ros__parameters:` / nested keys), for
/// `--print-params` output and generated defaults files. Loading the text back with
/// [`from_yaml_str`] gives the same value.
pub fn to_params_yaml<T: Serialize>(value: &T) -> Result<String, ParamsError> {
    let err = |m: String| ParamsError::new("<serialize>", "", m);
    let params = serde_norway::to_value(value).map_err(|e| err(e.to_string()))?;
    if !matches!(params, Value::Mapping(_)) {
        return Err(err(format!("config must serialize to a map, not {}", kind(&params))));
    }
    let mut node = Mapping::new();
    node.insert("ros__parameters".into(), params);
    let mut root = Mapping::new();
    root.insert("/**".into(), Value::Mapping(node));
    serde_norway::to_string(&root).map_err(|e| err(e.to_string()))
}
