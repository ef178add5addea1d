//! ROS 2 names: validation of node names and namespaces, topic name expansion
//! (`~/x` → `/ns/node/x`, relative `x` → `/ns/x`, absolute kept, `{node}` / `{ns}`
//! substitutions), remapping on the expanded names (rcl semantics: a rule's `from` and `to` are
//! expanded the same way; the first rule whose `from` equals the name wins) and the DDS topic
//! name (`rt` + the fully qualified name).

use crate::args::RemapRule;

/// A name that is not a valid ROS 2 name, with the reason.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid {what} `{name}`: {why}")]
pub struct NameError {
    pub what: &'static str,
    pub name: String,
    pub why: &'static str,
}

fn err(what: &'static str, name: &str, why: &'static str) -> NameError {
    NameError { what, name: name.to_owned(), why }
}

fn check_token(what: &'static str, full: &str, token: &str) -> Result<(), NameError> {
    if token.is_empty() {
        return Err(err(what, full, "empty token (repeated or trailing `/`)"));
    }
    if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(err(what, full, "only letters, digits and `_` are allowed between slashes"));
    }
    if token.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(err(what, full, "a token must not start with a digit"));
    }
    if token.contains("__") {
        return Err(err(what, full, "repeated underscores are not allowed"));
    }
    Ok(())
}

/// Checks a node's base name (`simulator`).
pub fn validate_node_name(name: &str) -> Result<(), NameError> {
    if name.is_empty() {
        return Err(err("node name", name, "must not be empty"));
    }
    if name.contains('/') {
        return Err(err("node name", name, "must not contain `/` (set the namespace with -r __ns:=/ns)"));
    }
    check_token("node name", name, name)
}

/// Normalises and checks a namespace: `""` and `/` are the root; `ns` becomes `/ns`.
pub fn normalize_namespace(ns: &str) -> Result<String, NameError> {
    if ns.is_empty() || ns == "/" {
        return Ok("/".to_owned());
    }
    let abs = if ns.starts_with('/') { ns.to_owned() } else { format!("/{ns}") };
    for t in abs[1..].split('/') {
        check_token("namespace", ns, t)?;
    }
    Ok(abs)
}

/// The fully qualified node name `/ns/node`.
pub fn node_fqn(namespace: &str, node: &str) -> String {
    if namespace == "/" { format!("/{node}") } else { format!("{namespace}/{node}") }
}

/// Expands `name` for node `node` in `namespace` (already normalised) and validates the result.
pub fn expand_topic_name(name: &str, namespace: &str, node: &str) -> Result<String, NameError> {
    let fqn = node_fqn(namespace, node);
    let substituted = name.replace("{node}", node).replace("{ns}", namespace).replace("{namespace}", namespace);
    let expanded = if substituted == "~" {
        fqn
    } else if let Some(rest) = substituted.strip_prefix("~/") {
        format!("{fqn}/{rest}")
    } else if substituted.starts_with('~') {
        return Err(err("topic name", name, "`~` must be followed by `/`"));
    } else if substituted.starts_with('/') {
        substituted.replace("//", "/")
    } else if namespace == "/" {
        format!("/{substituted}")
    } else {
        format!("{namespace}/{substituted}")
    };
    if expanded.contains(['{', '}']) {
        return Err(err("topic name", name, "unknown substitution (only {node} and {ns})"));
    }
    if expanded == "/" {
        return Err(err("topic name", name, "must not be empty"));
    }
    for t in expanded[1..].split('/') {
        check_token("topic name", name, t)?;
    }
    Ok(expanded)
}

/// The resolved topic name: expanded, then remapped by the first matching rule.
pub fn resolve_topic_name<'a>(
    name: &str,
    namespace: &str,
    node: &str,
    remaps: impl IntoIterator<Item = &'a RemapRule>,
) -> Result<String, NameError> {
    let expanded = expand_topic_name(name, namespace, node)?;
    for rule in remaps {
        if expand_topic_name(&rule.from, namespace, node)? == expanded {
            return expand_topic_name(&rule.to, namespace, node);
        }
    }
    Ok(expanded)
}

/// The DDS topic name ROS 2 uses for a resolved (absolute) topic name: `rt/…`.
pub fn dds_topic_name(resolved: &str) -> String {
    format!("rt{resolved}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_expand_as_rcl_expands_them() {
        assert_eq!(expand_topic_name("~/states", "/sim", "simulator").unwrap(), "/sim/simulator/states");
        assert_eq!(expand_topic_name("~/states", "/", "simulator").unwrap(), "/simulator/states");
        assert_eq!(expand_topic_name("states", "/a/b", "n").unwrap(), "/a/b/states");
        assert_eq!(expand_topic_name("states", "/", "n").unwrap(), "/states");
        assert_eq!(expand_topic_name("/clock", "/a", "n").unwrap(), "/clock");
        assert_eq!(expand_topic_name("{node}/x", "/a", "n").unwrap(), "/a/n/x");
        assert_eq!(dds_topic_name("/simulator/vehicle_states"), "rt/simulator/vehicle_states");
    }

    #[test]
    fn remaps_match_on_expanded_names_and_the_first_rule_wins() {
        let rule = |f: &str, t: &str| RemapRule { node: None, from: f.into(), to: t.into() };
        let rules = [rule("/ns/node/control", "/ctrl"), rule("~/control", "/other"), rule("states", "~/s")];
        assert_eq!(resolve_topic_name("~/control", "/ns", "node", &rules).unwrap(), "/ctrl");
        assert_eq!(resolve_topic_name("/ns/states", "/ns", "node", &rules).unwrap(), "/ns/node/s");
        assert_eq!(resolve_topic_name("/clock", "/ns", "node", &rules).unwrap(), "/clock");
    }

    #[test]
    fn invalid_names_say_why() {
        assert!(validate_node_name("9lives").unwrap_err().to_string().contains("start with a digit"));
        assert!(validate_node_name("a/b").is_err());
        assert!(validate_node_name("").is_err());
        assert_eq!(normalize_namespace("robot").unwrap(), "/robot");
        assert!(normalize_namespace("/a//b").unwrap_err().to_string().contains("empty token"));
        assert!(expand_topic_name("~x", "/", "n").unwrap_err().to_string().contains("`~` must be followed"));
        assert!(expand_topic_name("a-b", "/", "n").unwrap_err().to_string().contains("only letters"));
        assert!(expand_topic_name("x/", "/", "n").is_err());
    }
}
