//! The build script's `.msg` parser on inputs the real files do not exercise.

#[allow(dead_code)]
#[path = "../codegen/parse.rs"]
mod parse;

use parse::{Arity, BaseType, parse_msg, parse_srv};

fn parse(text: &str) -> Result<parse::MsgSpec, String> {
    parse_msg("pkg_a", "Thing", text, "Thing.msg").map_err(|e| e.to_string())
}

#[test]
fn parses_fields_constants_and_arrays() {
    let spec = parse(
        "# Top doc.\n\nint16 LIMIT = -3 # a limit\nfloat64 GAIN=0.5\n\
         other_pkg/Other[<=4] bounded\nLocal[2] fixed\nstring name  # [m] comment\n",
    )
    .unwrap();
    assert_eq!(spec.doc, ["Top doc."]);
    assert_eq!(spec.constants.len(), 2);
    assert_eq!((spec.constants[0].name.as_str(), spec.constants[0].rust_value.as_str()), ("LIMIT", "-3"));
    assert_eq!(spec.constants[0].doc, ["a limit"]);
    assert_eq!(spec.constants[1].rust_value, "0.5");
    let f = &spec.fields;
    assert_eq!(f.len(), 3);
    assert_eq!(f[0].arity, Arity::Bounded(4));
    assert_eq!(f[0].base, BaseType::Message { package: "other_pkg".into(), name: "Other".into() });
    assert_eq!(f[1].arity, Arity::Fixed(2));
    assert_eq!(f[1].base, BaseType::Message { package: "pkg_a".into(), name: "Local".into() });
    assert_eq!(f[2].base, BaseType::String);
    assert_eq!(f[2].doc, ["[m] comment"]);
    let deps: Vec<String> = spec.dependencies().into_iter().collect();
    assert_eq!(deps, ["other_pkg/Other", "pkg_a/Local"]);
}

#[test]
fn rejects_what_it_cannot_generate() {
    for (text, why) in [
        ("string s abc\n", "default values are supported only"),
        ("uint8[] xs [1]\n", "default values are supported only"),
        ("uint8 x 3 4\n", "default values are supported only"),
        ("uint8 x 256\n", "does not fit uint8"),
        ("uint8 UPPER_field\n", "not a valid field name"),
        ("uint8 bad__name\n", "not a valid field name"),
        ("uint8 self\n", "cannot be a raw identifier"),
        ("uint8 X=256\n", "does not fit uint8"),
        ("uint32 X=-1\n", "does not fit uint32"),
        ("string S=abc\n", "not supported"),
        ("wstring w\n", "wstring"),
        ("string<=5 s\n", "bounded strings"),
        ("float64[33] big\n", "outside 1..=32"),
        ("float64[x] bad\n", "bad array size"),
        ("lower/case t\n", "not a valid message type"),
        ("uint8 a\nuint8 a\n", "duplicate"),
        ("uint8\n", "expected `type name`"),
    ] {
        let err = parse(text).expect_err(text);
        assert!(err.contains(why), "{text:?}: {err}");
        assert!(err.starts_with("Thing.msg:"), "{err}");
    }
}

#[test]
fn defaults_and_keyword_fields() {
    // As upstream `geometry_msgs/Quaternion` and `visualization_msgs/Marker` write them.
    let spec = parse("float64 x 0\nfloat64 w 1\nbool on true\nint32 type\n").unwrap();
    let defaults: Vec<Option<&str>> = spec.fields.iter().map(|f| f.default.as_deref()).collect();
    assert_eq!(defaults, [Some("0.0"), Some("1.0"), Some("true"), None]);
    assert_eq!(spec.fields[3].name, "type");
    assert_eq!(parse::rust_field_name("type"), "r#type");
    assert_eq!(parse::rust_field_name("x"), "x");
}

#[test]
fn a_srv_splits_into_request_and_response_at_its_separator() {
    let text = "# doc\nuint64 DEPTH=0\nstring[] prefixes\n---\nint32 answer\n";
    let (request, response) = parse_srv("p", "Ask", text, "Ask.srv").unwrap();
    assert_eq!((request.name.as_str(), response.name.as_str()), ("Ask_Request", "Ask_Response"));
    assert_eq!(request.fields.len(), 1);
    assert_eq!(request.constants[0].name, "DEPTH");
    assert_eq!(response.fields[0].name, "answer");
    // An empty response (as in std_srvs/Empty) is a struct without fields.
    let (_, empty) = parse_srv("p", "Go", "bool now\n---\n", "Go.srv").unwrap();
    assert!(empty.fields.is_empty());
    let e = parse_srv("p", "Bad", "int32 a\n", "Bad.srv").unwrap_err();
    assert!(e.message.contains("`---`"), "{}", e.message);
    let e = parse_srv("p", "Bad", "int32 a\n---\nint32 b\n---\nint32 c\n", "Bad.srv").unwrap_err();
    assert!(e.message.contains("more than one"), "{}", e.message);
    // An error in the response names its line in the file.
    let e = parse_srv("p", "Bad", "int32 a\n---\nint32 b\nfloat99 c\n", "Bad.srv").unwrap_err();
    assert_eq!(e.line, 4, "{}", e.message);
}
