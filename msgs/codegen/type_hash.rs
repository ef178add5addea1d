//! Build-time RIHS01 type hashes (REP 2011), as `rosidl_generator_type_description` computes
//! them: SHA-256 over the JSON of the type description without default values, i.e.
//!
//! `{"type_description": T, "referenced_type_descriptions": [R, ...]}` with
//! `T = {"type_name": "pkg/msg/Type", "fields": [F, ...]}`,
//! `F = {"name": ..., "type": {"type_id": N, "capacity": N, "string_capacity": N,
//! "nested_type_name": "pkg/msg/Type" or ""}}`, the referenced types (every nested type,
//! transitively) sorted by name, keys in that order, separators `", "` and `": "` (Python's
//! `json.dumps(..., separators=(', ', ': '))`). Type ids are those of
//! `type_description_interfaces/msg/FieldType`; `.msg` `char` is IDL `uint8`, `byte` is
//! `octet`. A message with no fields gets rosidl's one `uint8
//! structure_needs_at_least_one_member`.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use sha2::{Digest, Sha256};

use crate::emit::Specs;
use crate::parse::{Arity, BaseType, MsgSpec};

/// `type_description_interfaces/msg/FieldType` ids of the element types.
fn element_type_id(base: &BaseType) -> Result<u8, String> {
    Ok(match base {
        BaseType::Message { .. } => 1,
        BaseType::String => 17,
        BaseType::Primitive(p) => match p.msg {
            "int8" => 2,
            "uint8" | "char" => 3,
            "int16" => 4,
            "uint16" => 5,
            "int32" => 6,
            "uint32" => 7,
            "int64" => 8,
            "uint64" => 9,
            "float32" => 10,
            "float64" => 11,
            "bool" => 15,
            "byte" => 16,
            other => return Err(format!("no RIHS01 type id for `{other}`")),
        },
    })
}

fn full_name(package: &str, name: &str) -> String {
    format!("{package}/msg/{name}")
}

/// The JSON of one type description's `{"type_name": ..., "fields": [...]}`.
fn describe(spec: &MsgSpec) -> Result<String, String> {
    let mut fields = Vec::new();
    for f in &spec.fields {
        let base = element_type_id(&f.base)?;
        let (offset, capacity) = match f.arity {
            Arity::Single => (0, 0),
            Arity::Fixed(n) => (48, n),
            Arity::Bounded(n) => (96, n),
            Arity::Sequence => (144, 0),
        };
        let nested = match &f.base {
            BaseType::Message { package, name } => full_name(package, name),
            _ => String::new(),
        };
        fields.push(format!(
            "{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": {capacity}, \"string_capacity\": 0, \
             \"nested_type_name\": \"{nested}\"}}}}",
            f.name,
            base + offset
        ));
    }
    if fields.is_empty() {
        fields.push(
            "{\"name\": \"structure_needs_at_least_one_member\", \"type\": {\"type_id\": 3, \"capacity\": 0, \
             \"string_capacity\": 0, \"nested_type_name\": \"\"}}"
                .to_owned(),
        );
    }
    let mut out = String::new();
    let _ = write!(
        out,
        "{{\"type_name\": \"{}\", \"fields\": [{}]}}",
        full_name(&spec.package, &spec.name),
        fields.join(", ")
    );
    Ok(out)
}

/// The hashed JSON of `root` (see the module docs).
pub fn hashed_json(root: &MsgSpec, specs: &Specs) -> Result<String, String> {
    // Every nested type, transitively, keyed (and so sorted) by its full name.
    let mut referenced: BTreeMap<String, &MsgSpec> = BTreeMap::new();
    let mut todo: Vec<&MsgSpec> = vec![root];
    while let Some(spec) = todo.pop() {
        for dep in spec.dependencies() {
            let dep_spec =
                specs.get(&dep).ok_or_else(|| format!("{}/{}: unknown dependency `{dep}`", spec.package, spec.name))?;
            if referenced.insert(full_name(&dep_spec.package, &dep_spec.name), dep_spec).is_none() {
                todo.push(dep_spec);
            }
        }
    }
    let refs = referenced.values().map(|s| describe(s)).collect::<Result<Vec<_>, _>>()?;
    Ok(format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        describe(root)?,
        refs.join(", ")
    ))
}

/// `RIHS01_` + the SHA-256 of [`hashed_json`] in lowercase hex.
pub fn type_hash(root: &MsgSpec, specs: &Specs) -> Result<String, String> {
    let digest = Sha256::digest(hashed_json(root, specs)?.as_bytes());
    let mut out = String::from("RIHS01_");
    for b in digest.iter() {
        let _ = write!(out, "{b:02x}");
    }
    Ok(out)
}
