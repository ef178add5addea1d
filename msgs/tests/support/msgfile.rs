//! An independent reading of the `.msg` files (deliberately not the build script's parser),
//! and rosbag2's schema algorithm re-implemented from its C++ source, for cross-checking the
//! generated code.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

pub const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "string",
];

/// One `.msg` file as read by the tests.
#[derive(Debug, Clone)]
pub struct MsgFile {
    pub package: String,
    pub name: String,
    pub text: String,
    /// `(name, type)` of the fields, in file order.
    pub fields: Vec<(String, String)>,
    /// `(type, NAME, value)` of the constants.
    pub constants: Vec<(String, String, String)>,
}

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read_dir(package: &str, dir: &Path, out: &mut BTreeMap<String, MsgFile>) {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "msg"))
        .collect();
    paths.sort();
    for path in paths {
        let name = path.file_stem().unwrap().to_str().unwrap().to_string();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut fields = Vec::new();
        let mut constants = Vec::new();
        for line in text.lines() {
            let code = line.split('#').next().unwrap().trim();
            if code.is_empty() {
                continue;
            }
            let words: Vec<&str> = code.split_whitespace().collect();
            if code.contains('=') {
                let (lhs, value) = code.split_once('=').unwrap();
                let mut lhs = lhs.split_whitespace();
                let ty = lhs.next().unwrap();
                let cname = lhs.next().unwrap();
                constants.push((ty.to_string(), cname.to_string(), value.trim().to_string()));
            } else {
                // `type name`, or `type name default` (upstream's `float64 w 1`).
                assert!(matches!(words.len(), 2 | 3), "{package}/{name}: unexpected line `{line}`");
                fields.push((words[1].to_string(), words[0].to_string()));
            }
        }
        let key = format!("{package}/{name}");
        out.insert(key, MsgFile { package: package.to_string(), name, text, fields, constants });
    }
}

/// Every `.msg` file this crate generates from, keyed `pkg/Type`.
pub fn all_msg_files() -> BTreeMap<String, MsgFile> {
    let root = manifest_dir();
    let mut out = BTreeMap::new();
    read_dir("socialdrive_msgs", &root.join("msg"), &mut out);
    for pkg in ["std_msgs", "builtin_interfaces", "rosgraph_msgs", "geometry_msgs", "sensor_msgs", "visualization_msgs"]
    {
        read_dir(pkg, &root.join("std_interfaces").join(pkg).join("msg"), &mut out);
    }
    out
}

/// Splits `Type[...]` into (`Type`, `Some("...")`).
pub fn split_array(ty: &str) -> (&str, Option<&str>) {
    match ty.find('[') {
        Some(i) => (&ty[..i], Some(&ty[i + 1..ty.len() - 1])),
        None => (ty, None),
    }
}

/// rosbag2's `parse_msg_dependencies`: the regex `(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+`
/// over the raw text, i.e. each line's leading type token that is not a primitive, qualified
/// with the package when it has no `/`; collected into a sorted set.
pub fn rosbag2_dependencies(text: &str, package: &str) -> BTreeSet<String> {
    let mut deps = BTreeSet::new();
    for line in text.lines() {
        let line = line.trim_start();
        let token_len = line.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '/')).unwrap_or(line.len());
        if token_len == 0 {
            continue;
        }
        let token = &line[..token_len];
        let mut rest = &line[token_len..];
        if rest.starts_with('[') {
            match rest.find(']') {
                Some(end) => rest = &rest[end + 1..],
                None => continue,
            }
        }
        if !rest.starts_with(char::is_whitespace) || PRIMITIVES.contains(&token) {
            continue;
        }
        deps.insert(if token.contains('/') { token.to_string() } else { format!("{package}/{token}") });
    }
    deps
}

/// rosbag2's `LocalMessageDefinitionSource::get_full_text` for format MSG.
pub fn rosbag2_full_text(root: &str, files: &BTreeMap<String, MsgFile>) -> String {
    fn append(key: &str, files: &BTreeMap<String, MsgFile>, seen: &mut BTreeSet<String>) -> String {
        let file = &files[key];
        let mut result = file.text.clone();
        for dep in rosbag2_dependencies(&file.text, &file.package) {
            if seen.insert(dep.clone()) {
                result.push('\n');
                result.push_str(&"=".repeat(80));
                result.push_str("\nMSG: ");
                result.push_str(&dep);
                result.push('\n');
                result.push_str(&append(&dep, files, seen));
            }
        }
        result
    }
    append(root, files, &mut BTreeSet::new())
}
