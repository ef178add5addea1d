//! `NAME:=VALUE`, the one parser of ROS 2's assignment syntax (`-p name:=value`, `-r from:=to`)
//! for every command line of the project.

/// What is wrong with an assignment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AssignmentError {
    /// No `:=` in it.
    NotAnAssignment,
    /// Nothing before the `:=`.
    EmptyName,
}

/// Splits `NAME:=VALUE` at its first `:=`; the name must not be empty, the value may be.
pub fn split_assignment(s: &str) -> Result<(&str, &str), AssignmentError> {
    match s.split_once(":=") {
        None => Err(AssignmentError::NotAnAssignment),
        Some(("", _)) => Err(AssignmentError::EmptyName),
        Some(kv) => Ok(kv),
    }
}

/// [`split_assignment`] as owned strings, with the error as a message quoting `s` (for clap's
/// `value_parser`).
pub fn parse_assignment(s: &str) -> Result<(String, String), String> {
    match split_assignment(s) {
        Ok((k, v)) => Ok((k.to_owned(), v.to_owned())),
        Err(AssignmentError::NotAnAssignment) => Err(format!("`{s}`: expected NAME:=VALUE")),
        Err(AssignmentError::EmptyName) => Err(format!("`{s}`: empty parameter name before `:=`")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assignments_split_at_the_first_separator() {
        assert_eq!(split_assignment("a.b:=1.5"), Ok(("a.b", "1.5")));
        assert_eq!(split_assignment("x:="), Ok(("x", "")));
        assert_eq!(split_assignment("node:__ns:=/a:=b"), Ok(("node:__ns", "/a:=b")));
        assert_eq!(split_assignment("a=1"), Err(AssignmentError::NotAnAssignment));
        assert_eq!(split_assignment(":=1"), Err(AssignmentError::EmptyName));
        assert_eq!(parse_assignment("a=1").unwrap_err(), "`a=1`: expected NAME:=VALUE");
        assert!(parse_assignment(":=1").unwrap_err().contains("empty parameter name"));
    }
}
