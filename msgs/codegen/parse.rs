//! Build-time parser of ROS 2 `.msg` files (the subset this package uses).
//!
//! Supported: primitive fields, `string`, nested message types (`Type` for the same package or
//! `pkg/Type`), unbounded sequences `T[]`, bounded sequences `T[<=N]`, fixed arrays `T[N]`,
//! constants of integer, float and bool type, and default values of integer, float and bool
//! fields (upstream `geometry_msgs/Quaternion` has `float64 w 1`). Other default values,
//! `wstring` and bounded strings are rejected with an error rather than silently
//! mis-generated. Field names that are Rust keywords (`visualization_msgs/Marker` has `type`)
//! become raw identifiers (`r#type`) in Rust; serde still calls them by their `.msg` name.

use std::fmt;

/// A primitive ROS 2 type, with its `.msg` spelling and its Rust spelling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Primitive {
    pub msg: &'static str,
    pub rust: &'static str,
}

/// `.msg` primitive type → Rust type (`byte` and `char` are both octets in ROS 2).
const PRIMITIVES: &[(&str, &str)] = &[
    ("bool", "bool"),
    ("byte", "u8"),
    ("char", "u8"),
    ("int8", "i8"),
    ("uint8", "u8"),
    ("int16", "i16"),
    ("uint16", "u16"),
    ("int32", "i32"),
    ("uint32", "u32"),
    ("int64", "i64"),
    ("uint64", "u64"),
    ("float32", "f32"),
    ("float64", "f64"),
];

/// Rust keywords: such a field name is emitted as a raw identifier (`r#type`).
pub const RUST_KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern", "false", "fn",
    "for", "gen", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return", "self",
    "static", "struct", "super", "trait", "true", "type", "unsafe", "use", "where", "while", "yield", "abstract",
    "become", "box", "do", "final", "macro", "override", "priv", "try", "typeof", "unsized", "virtual",
];

/// Keywords that cannot be raw identifiers, so cannot be field names at all.
const NOT_RAW: &[&str] = &["crate", "self", "super"];

/// The Rust spelling of a field name: raw (`r#type`) when it is a keyword.
pub fn rust_field_name(name: &str) -> String {
    if RUST_KEYWORDS.contains(&name) { format!("r#{name}") } else { name.to_string() }
}

fn primitive(name: &str) -> Option<Primitive> {
    PRIMITIVES.iter().find(|(m, _)| *m == name).map(|&(msg, rust)| Primitive { msg, rust })
}

/// The element type of a field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    Primitive(Primitive),
    String,
    /// A nested message type; `package` is filled in from the context when omitted.
    Message {
        package: String,
        name: String,
    },
}

/// How many elements a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arity {
    Single,
    /// `T[N]`: a fixed array, no length on the wire.
    Fixed(usize),
    /// `T[]`: a sequence, u32 count on the wire.
    Sequence,
    /// `T[<=N]`: a sequence of at most N elements (the same on the wire).
    Bounded(usize),
}

#[derive(Debug, Clone)]
pub struct Field {
    pub name: String,
    /// The type exactly as written in the file (whitespace removed), e.g. `Position2D[20]`.
    pub type_text: String,
    pub base: BaseType,
    pub arity: Arity,
    /// A Rust literal for the field's default value, when the `.msg` gives one (`float64 w 1`).
    pub default: Option<String>,
    pub doc: Vec<String>,
}

#[derive(Debug, Clone)]
pub struct Constant {
    pub name: String,
    pub ty: Primitive,
    /// A Rust literal for the value, already validated against the type.
    pub rust_value: String,
    pub doc: Vec<String>,
}

/// One parsed `.msg` file.
#[derive(Debug, Clone)]
pub struct MsgSpec {
    pub package: String,
    pub name: String,
    /// The file's full text, verbatim (it goes into the rosbag2 schema).
    pub text: String,
    /// The comment block at the top of the file.
    pub doc: Vec<String>,
    pub constants: Vec<Constant>,
    pub fields: Vec<Field>,
}

impl MsgSpec {
    /// `pkg/Type` names of the nested message types, as rosbag2 spells them (sorted, unique).
    pub fn dependencies(&self) -> std::collections::BTreeSet<String> {
        self.fields
            .iter()
            .filter_map(|f| match &f.base {
                BaseType::Message { package, name } => Some(format!("{package}/{name}")),
                _ => None,
            })
            .collect()
    }
}

#[derive(Debug)]
pub struct ParseError {
    pub file: String,
    pub line: usize,
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.file, self.line, self.message)
    }
}

fn is_field_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_lowercase())
        && s.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        && !s.contains("__")
        && !s.ends_with('_')
}

fn is_constant_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_uppercase())
        && s.chars().all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
}

fn is_type_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_uppercase()) && s.chars().all(|c| c.is_ascii_alphanumeric())
}

fn is_package_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_lowercase())
        && s.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

/// Splits `T`, `T[]`, `T[N]`, `T[<=N]` into the element type and arity.
fn parse_arity(type_text: &str) -> Result<(&str, Arity), String> {
    let Some(open) = type_text.find('[') else {
        return Ok((type_text, Arity::Single));
    };
    let inner = type_text[open + 1..].strip_suffix(']').ok_or_else(|| format!("malformed array type `{type_text}`"))?;
    let arity = if inner.is_empty() {
        Arity::Sequence
    } else if let Some(bound) = inner.strip_prefix("<=") {
        Arity::Bounded(bound.parse::<usize>().map_err(|_| format!("bad sequence bound in `{type_text}`"))?)
    } else {
        let n = inner.parse::<usize>().map_err(|_| format!("bad array size in `{type_text}`"))?;
        if n == 0 || n > 32 {
            return Err(format!("array size {n} in `{type_text}` is outside 1..=32 (serde's array support)"));
        }
        Arity::Fixed(n)
    };
    Ok((&type_text[..open], arity))
}

fn parse_base(elem: &str, package: &str) -> Result<BaseType, String> {
    if let Some(p) = primitive(elem) {
        return Ok(BaseType::Primitive(p));
    }
    match elem {
        "string" => return Ok(BaseType::String),
        "wstring" => return Err("wstring is not supported".into()),
        _ if elem.starts_with("string<=") || elem.starts_with("wstring<=") => {
            return Err(format!("bounded strings are not supported: `{elem}`"));
        }
        _ => {}
    }
    let (pkg, name) = match elem.split_once('/') {
        Some((pkg, name)) => (pkg, name),
        None => (package, elem),
    };
    if !is_package_name(pkg) || !is_type_name(name) {
        return Err(format!("`{elem}` is not a valid message type"));
    }
    Ok(BaseType::Message { package: pkg.to_string(), name: name.to_string() })
}

/// Validates a constant's value and renders it as a Rust literal.
fn constant_literal(ty: Primitive, value: &str) -> Result<String, String> {
    let bad = || format!("constant value `{value}` does not fit {}", ty.msg);
    match ty.rust {
        "bool" => match value {
            "true" | "True" | "1" => Ok("true".into()),
            "false" | "False" | "0" => Ok("false".into()),
            _ => Err(bad()),
        },
        "f32" | "f64" => {
            let v: f64 = value.parse().map_err(|_| bad())?;
            if !v.is_finite() {
                return Err(bad());
            }
            Ok(format!("{v:?}"))
        }
        rust => {
            let v: i128 = value.parse().map_err(|_| bad())?;
            let (lo, hi): (i128, i128) = match rust {
                "i8" => (i8::MIN.into(), i8::MAX.into()),
                "u8" => (0, u8::MAX.into()),
                "i16" => (i16::MIN.into(), i16::MAX.into()),
                "u16" => (0, u16::MAX.into()),
                "i32" => (i32::MIN.into(), i32::MAX.into()),
                "u32" => (0, u32::MAX.into()),
                "i64" => (i64::MIN.into(), i64::MAX.into()),
                _ => (0, u64::MAX.into()),
            };
            if v < lo || v > hi {
                return Err(bad());
            }
            Ok(v.to_string())
        }
    }
}

fn comment_text(c: &str) -> String {
    c.trim_start_matches('#').trim().to_string()
}

/// Parses one `.srv` file of `package` named `name`: its request and its response, each a
/// message `Name_Request` / `Name_Response` (the names rosidl gives them), split at the line
/// `---`.
pub fn parse_srv(package: &str, name: &str, text: &str, file: &str) -> Result<(MsgSpec, MsgSpec), ParseError> {
    let mut parts = text.split_inclusive('\n');
    let mut request = String::new();
    let mut separator_line = None;
    for (i, line) in parts.by_ref().enumerate() {
        if line.trim_end() == "---" {
            separator_line = Some(i + 1);
            break;
        }
        request.push_str(line);
    }
    let Some(separator_line) = separator_line else {
        return Err(ParseError {
            file: file.to_string(),
            line: 1,
            message: "no `---` line between request and response".into(),
        });
    };
    let response: String = parts.collect();
    if response.lines().any(|l| l.trim_end() == "---") {
        return Err(ParseError {
            file: file.to_string(),
            line: separator_line,
            message: "more than one `---` line".into(),
        });
    }
    let shift = |mut e: ParseError| {
        e.line += separator_line;
        e
    };
    Ok((
        parse_msg(package, &format!("{name}_Request"), &request, file)?,
        parse_msg(package, &format!("{name}_Response"), &response, file).map_err(shift)?,
    ))
}

/// Parses one `.msg` file of `package` named `name` (the file stem).
pub fn parse_msg(package: &str, name: &str, text: &str, file: &str) -> Result<MsgSpec, ParseError> {
    let mut spec = MsgSpec {
        package: package.to_string(),
        name: name.to_string(),
        text: text.to_string(),
        doc: Vec::new(),
        constants: Vec::new(),
        fields: Vec::new(),
    };
    let mut pending_doc: Vec<String> = Vec::new();
    let mut in_header = true;
    let mut seen_names = std::collections::BTreeSet::new();

    for (i, raw) in text.lines().enumerate() {
        let err = |message: String| ParseError { file: file.to_string(), line: i + 1, message };
        let (code, comment) = match raw.find('#') {
            Some(idx) => (&raw[..idx], Some(&raw[idx..])),
            None => (raw, None),
        };
        let code = code.trim();
        if code.is_empty() {
            match comment {
                Some(c) if in_header => spec.doc.push(comment_text(c)),
                Some(c) => pending_doc.push(comment_text(c)),
                None => {
                    // A blank line ends the file's header block and any pending comment block.
                    if !spec.doc.is_empty() {
                        in_header = false;
                    }
                    pending_doc.clear();
                }
            }
            continue;
        }
        in_header = false;
        // A trailing comment documents its line; otherwise the comment block just above does.
        let block = std::mem::take(&mut pending_doc);
        let doc = match comment {
            Some(c) => vec![comment_text(c)],
            None => block,
        };

        let (type_text, rest) =
            code.split_once(char::is_whitespace).ok_or_else(|| err(format!("expected `type name`, got `{code}`")))?;
        let rest = rest.trim();

        if let Some((cname, value)) = rest.split_once('=') {
            let cname = cname.trim();
            let value = value.trim();
            if !is_constant_name(cname) {
                return Err(err(format!("`{cname}` is not a valid constant name")));
            }
            let ty = primitive(type_text)
                .ok_or_else(|| err(format!("constants of type `{type_text}` are not supported")))?;
            let rust_value = constant_literal(ty, value).map_err(err)?;
            if !seen_names.insert(cname.to_string()) {
                return Err(err(format!("duplicate name `{cname}`")));
            }
            spec.constants.push(Constant { name: cname.to_string(), ty, rust_value, doc });
            continue;
        }

        let mut words = rest.split_whitespace();
        let fname = words.next().unwrap_or_default();
        let default_text: Vec<&str> = words.collect();
        if !is_field_name(fname) {
            return Err(err(format!("`{fname}` is not a valid field name")));
        }
        if NOT_RAW.contains(&fname) {
            return Err(err(format!("field name `{fname}` is a Rust keyword that cannot be a raw identifier")));
        }
        if !seen_names.insert(fname.to_string()) {
            return Err(err(format!("duplicate name `{fname}`")));
        }
        let (elem, arity) = parse_arity(type_text).map_err(err)?;
        let base = parse_base(elem, package).map_err(err)?;
        let default = match (default_text.as_slice(), &base, arity) {
            ([], _, _) => None,
            ([value], BaseType::Primitive(p), Arity::Single) => Some(constant_literal(*p, value).map_err(err)?),
            _ => {
                return Err(err(format!(
                    "default values are supported only for single integer, float and bool fields: `{code}`"
                )));
            }
        };
        spec.fields.push(Field {
            name: fname.to_string(),
            type_text: type_text.to_string(),
            base,
            arity,
            default,
            doc,
        });
    }
    Ok(spec)
}
