//! Build-time Rust code emitter: one module body per ROS package, plus the type registry.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use crate::parse::{Arity, BaseType, Field, MsgSpec, rust_field_name};

/// rosbag2's separator line before each appended dependency: exactly 80 `=`.
const SEPARATOR: &str = "================================================================================";

/// All parsed specs, keyed by `pkg/Type` (rosbag2's dependency spelling).
pub type Specs = BTreeMap<String, MsgSpec>;

/// Rust module path that holds the types of a ROS package.
pub fn module_of(package: &str) -> Result<&'static str, String> {
    match package {
        "socialdrive_msgs" => Ok("crate::msg"),
        "std_msgs" => Ok("crate::std_msgs"),
        "builtin_interfaces" => Ok("crate::builtin_interfaces"),
        "rosgraph_msgs" => Ok("crate::rosgraph_msgs"),
        "geometry_msgs" => Ok("crate::geometry_msgs"),
        "sensor_msgs" => Ok("crate::sensor_msgs"),
        "visualization_msgs" => Ok("crate::visualization_msgs"),
        other => Err(format!("no Rust module for ROS package `{other}`")),
    }
}

/// The rosbag2 `ros2msg` schema of `root`: its text, then each dependency not yet written
/// (depth first, a type's dependencies in sorted `pkg/Type` order, as rosbag2's `std::set`
/// gives them) as `"\n" + 80 '=' + "\nMSG: pkg/Type\n" + text`.
pub fn schema_text(root: &MsgSpec, specs: &Specs) -> Result<String, String> {
    fn append(spec: &MsgSpec, specs: &Specs, seen: &mut BTreeSet<String>, depth: usize) -> Result<String, String> {
        if depth == 0 {
            return Err(format!("dependency cycle through {}/{}", spec.package, spec.name));
        }
        let mut out = spec.text.clone();
        for dep in spec.dependencies() {
            if seen.insert(dep.clone()) {
                let dep_spec = specs
                    .get(&dep)
                    .ok_or_else(|| format!("{}/{}: unknown dependency `{dep}`", spec.package, spec.name))?;
                write!(out, "\n{SEPARATOR}\nMSG: {dep}\n").map_err(|e| e.to_string())?;
                out.push_str(&append(dep_spec, specs, seen, depth - 1)?);
            }
        }
        Ok(out)
    }
    append(root, specs, &mut BTreeSet::new(), 64)
}

/// A `#[doc = ...]` attribute; `[`/`]` outside code spans are escaped so rustdoc does not
/// read units such as `[m/s]` as links.
fn doc_attr(out: &mut String, indent: &str, line: &str) {
    let mut escaped = String::with_capacity(line.len());
    let mut in_code = false;
    for c in line.chars() {
        if c == '`' {
            in_code = !in_code;
        }
        if !in_code && (c == '[' || c == ']') {
            escaped.push('\\');
        }
        escaped.push(c);
    }
    // Bare URLs become autolinks (rustdoc warns about bare ones).
    let linked: Vec<String> = escaped
        .split(' ')
        .map(|word| {
            if word.starts_with("http://") || word.starts_with("https://") {
                let url = word.trim_end_matches(['.', ',', ';', ')']);
                format!("<{url}>{}", &word[url.len()..])
            } else {
                word.to_string()
            }
        })
        .collect();
    let _ = writeln!(out, "{indent}#[doc = {:?}]", format!(" {}", linked.join(" ")));
}

fn rust_type(field: &Field) -> Result<String, String> {
    let elem = match &field.base {
        BaseType::Primitive(p) => p.rust.to_string(),
        BaseType::String => "::std::string::String".to_string(),
        BaseType::Message { package, name } => format!("{}::{name}", module_of(package)?),
    };
    Ok(match field.arity {
        Arity::Single => elem,
        Arity::Fixed(n) => format!("[{elem}; {n}]"),
        Arity::Sequence | Arity::Bounded(_) => format!("::std::vec::Vec<{elem}>"),
    })
}

fn emit_struct(out: &mut String, spec: &MsgSpec, specs: &Specs) -> Result<(), String> {
    let type_name = format!("{}/msg/{}", spec.package, spec.name);
    for line in &spec.doc {
        doc_attr(out, "", line);
    }
    if !spec.doc.is_empty() {
        doc_attr(out, "", "");
    }
    doc_attr(out, "", &format!("ROS 2 type `{type_name}`, generated from `{}.msg`.", spec.name));
    // A type with `.msg` default values gets its own `Default` (upstream's, e.g. a unit
    // quaternion); the others derive it (zeros, empty strings and sequences).
    let has_defaults = spec.fields.iter().any(|f| f.default.is_some());
    if has_defaults {
        out.push_str("#[derive(Debug, Clone, PartialEq, ::serde::Serialize, ::serde::Deserialize)]\n");
    } else {
        out.push_str("#[derive(Debug, Clone, PartialEq, Default, ::serde::Serialize, ::serde::Deserialize)]\n");
    }
    let _ = writeln!(out, "pub struct {} {{", spec.name);
    for field in &spec.fields {
        for line in &field.doc {
            doc_attr(out, "    ", line);
        }
        match &field.default {
            Some(d) => doc_attr(out, "    ", &format!("`.msg`: `{} {} {d}`", field.type_text, field.name)),
            None => doc_attr(out, "    ", &format!("`.msg`: `{} {}`", field.type_text, field.name)),
        }
        let _ = writeln!(out, "    pub {}: {},", rust_field_name(&field.name), rust_type(field)?);
    }
    out.push_str("}\n\n");

    if has_defaults {
        let _ = writeln!(out, "impl ::core::default::Default for {} {{", spec.name);
        out.push_str("    fn default() -> Self {\n        Self {\n");
        for field in &spec.fields {
            let value = field.default.clone().unwrap_or_else(|| "::core::default::Default::default()".to_string());
            let _ = writeln!(out, "            {}: {value},", rust_field_name(&field.name));
        }
        out.push_str("        }\n    }\n}\n\n");
    }

    if !spec.constants.is_empty() {
        let _ = writeln!(out, "impl {} {{", spec.name);
        for c in &spec.constants {
            for line in &c.doc {
                doc_attr(out, "    ", line);
            }
            doc_attr(out, "    ", &format!("`.msg`: `{} {}={}`", c.ty.msg, c.name, c.rust_value));
            let _ = writeln!(out, "    pub const {}: {} = {};", c.name, c.ty.rust, c.rust_value);
        }
        out.push_str("}\n\n");
    }

    let fields: Vec<String> = spec.fields.iter().map(|f| format!("({:?}, {:?})", f.name, f.type_text)).collect();
    let _ = writeln!(out, "impl crate::RosMessage for {} {{", spec.name);
    let _ = writeln!(out, "    const PACKAGE: &'static str = {:?};", spec.package);
    let _ = writeln!(out, "    const NAME: &'static str = {:?};", spec.name);
    let _ = writeln!(out, "    const TYPE_NAME: &'static str = {type_name:?};");
    let _ = writeln!(out, "    const FIELDS: &'static [(&'static str, &'static str)] = &[{}];", fields.join(", "));
    let _ = writeln!(out, "    const MSG_TEXT: &'static str = {:?};", spec.text);
    let _ = writeln!(out, "    const SCHEMA_TEXT: &'static str = {:?};", schema_text(spec, specs)?);
    let _ = writeln!(out, "    const TYPE_HASH: &'static str = {:?};", crate::type_hash::type_hash(spec, specs)?);
    out.push_str("}\n\n");
    Ok(())
}

/// The body of the Rust module for `package`.
pub fn emit_package(package: &str, specs: &Specs) -> Result<String, String> {
    let mut out = format!("// @generated by msgs/build.rs from the `{package}` .msg files. Do not edit.\n\n");
    for spec in specs.values().filter(|s| s.package == package) {
        emit_struct(&mut out, spec, specs)?;
    }
    Ok(out)
}

/// The registry: one `crate::TypeInfo` per type, sorted by type name.
pub fn emit_registry(specs: &Specs) -> Result<String, String> {
    let mut out = String::from("// @generated by msgs/build.rs. Do not edit.\n\n");
    out.push_str("/// Every message type of this crate, sorted by `TYPE_NAME`.\n");
    out.push_str("pub(crate) const ALL_TYPES: &[crate::TypeInfo] = &[\n");
    let mut sorted: Vec<&MsgSpec> = specs.values().collect();
    sorted.sort_by_key(|s| format!("{}/msg/{}", s.package, s.name));
    for spec in sorted {
        let path = format!("{}::{}", module_of(&spec.package)?, spec.name);
        let _ = writeln!(
            out,
            "    crate::TypeInfo {{ type_name: <{path} as crate::RosMessage>::TYPE_NAME, \
             dds_type_name: {:?}, schema_text: <{path} as crate::RosMessage>::SCHEMA_TEXT, \
             type_hash: <{path} as crate::RosMessage>::TYPE_HASH }},",
            format!("{}::msg::dds_::{}_", spec.package, spec.name)
        );
    }
    out.push_str("];\n");
    Ok(out)
}
