//! DDS Security with SROS2's conventions: RustDDS's built-in authentication, access-control
//! and cryptographic plugins, configured from an sros2-style keystore.
//!
//! Environment (as rcl reads it):
//! - `ROS_SECURITY_ENABLE`: `true` turns security on; `false` or unset leaves it off.
//! - `ROS_SECURITY_STRATEGY`: `Enforce` — a node whose enclave is missing or incomplete
//!   refuses to start, naming what is missing; `Permissive` (the default) — it warns and runs
//!   unsecured.
//! - `ROS_SECURITY_KEYSTORE`: the keystore directory (see [`keystore`] for its layout).
//! - `ROS_SECURITY_ENCLAVE_OVERRIDE`: the enclave of every node of the process, before the
//!   node's `--ros-args --enclave /path` (default `/`).
//!
//! The enclave `/a/b` lives in `KEYSTORE/enclaves/a/b/` and must hold [`ENCLAVE_FILES`].
//! Any other value of the first two variables is an error, not silently "off".

pub mod documents;
pub mod keystore;

pub use documents::EnclavePolicy;
pub use keystore::{create_enclave, create_keystore};

use std::path::{Path, PathBuf};
use tracing::warn;

/// The files RustDDS's built-in plugins read from an enclave directory (ROS's names).
pub const ENCLAVE_FILES: [&str; 6] =
    ["identity_ca.cert.pem", "cert.pem", "key.pem", "permissions_ca.cert.pem", "governance.p7s", "permissions.p7s"];

/// Why security could not be set up; each names the variable, file or command at fault.
#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    #[error("ROS_SECURITY_ENABLE=`{0}`: expected `true` or `false`")]
    BadEnable(String),
    #[error("ROS_SECURITY_STRATEGY=`{0}`: expected `Enforce` or `Permissive`")]
    BadStrategy(String),
    #[error(
        "enclave name `{0}`: expected an absolute path of segments of letters, digits and `_` (e.g. `/socialdrive/planner`)"
    )]
    BadEnclaveName(String),
    #[error("ROS_SECURITY_STRATEGY=Enforce: ROS_SECURITY_KEYSTORE is not set")]
    NoKeystore,
    #[error(
        "ROS_SECURITY_STRATEGY=Enforce: enclave `{enclave}` in {} lacks {}",
        dir.display(),
        missing.join(", ")
    )]
    IncompleteEnclave { enclave: String, dir: PathBuf, missing: Vec<String> },
    #[error("{} is not a keystore (no {missing}): run `socialdrive security create-keystore` first", keystore.display())]
    NotAKeystore { keystore: PathBuf, missing: String },
    #[error("{} exists already: refusing to overwrite a keystore", .0.display())]
    Exists(PathBuf),
    #[error("{what}: {source}")]
    Io { what: String, source: std::io::Error },
    #[error("`openssl {command}` failed: {message}")]
    Openssl { command: String, message: String },
}

/// What to do when the enclave cannot be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Refuse to start.
    Enforce,
    /// Warn and run unsecured.
    Permissive,
}

/// The security variables of the environment, parsed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SecuritySettings {
    pub enabled: bool,
    pub strategy: Strategy,
    pub keystore: Option<PathBuf>,
    pub enclave_override: Option<String>,
}

/// An enclave that [`SecuritySettings::resolve`] found complete.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Enclave {
    /// `/a/b`.
    pub name: String,
    /// `KEYSTORE/enclaves/a/b`.
    pub dir: PathBuf,
}

/// Checks that `name` is `/` or `/seg/seg…` with segments of `[A-Za-z0-9_]` (no `..`: the name
/// becomes a path below the keystore).
pub fn validate_enclave_name(name: &str) -> Result<(), SecurityError> {
    let bad = || SecurityError::BadEnclaveName(name.to_owned());
    if name == "/" {
        return Ok(());
    }
    let rest = name.strip_prefix('/').ok_or_else(bad)?;
    if rest.split('/').all(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_')) {
        Ok(())
    } else {
        Err(bad())
    }
}

/// The directory of enclave `name` in `keystore` (`name` validated).
pub fn enclave_dir(keystore: &Path, name: &str) -> PathBuf {
    let mut d = keystore.join("enclaves");
    for seg in name.split('/').filter(|s| !s.is_empty()) {
        d.push(seg);
    }
    d
}

impl SecuritySettings {
    /// From `ROS_SECURITY_ENABLE`, `ROS_SECURITY_STRATEGY`, `ROS_SECURITY_KEYSTORE` and
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE` (empty values count as unset).
    pub fn from_env() -> Result<Self, SecurityError> {
        let get = |k: &str| std::env::var(k).ok().filter(|v| !v.trim().is_empty());
        Self::from_vars(
            get("ROS_SECURITY_ENABLE").as_deref(),
            get("ROS_SECURITY_STRATEGY").as_deref(),
            get("ROS_SECURITY_KEYSTORE").as_deref(),
            get("ROS_SECURITY_ENCLAVE_OVERRIDE").as_deref(),
        )
    }

    /// From the values of those variables (`None`: unset).
    pub fn from_vars(
        enable: Option<&str>,
        strategy: Option<&str>,
        keystore: Option<&str>,
        enclave_override: Option<&str>,
    ) -> Result<Self, SecurityError> {
        let enabled = match enable.map(str::trim) {
            None => false,
            Some(v) if v.eq_ignore_ascii_case("true") => true,
            Some(v) if v.eq_ignore_ascii_case("false") => false,
            Some(v) => return Err(SecurityError::BadEnable(v.to_owned())),
        };
        let strategy = match strategy.map(str::trim) {
            None => Strategy::Permissive,
            Some(v) if v.eq_ignore_ascii_case("enforce") => Strategy::Enforce,
            Some(v) if v.eq_ignore_ascii_case("permissive") => Strategy::Permissive,
            Some(v) => return Err(SecurityError::BadStrategy(v.to_owned())),
        };
        let enclave_override = enclave_override.map(|e| e.trim().to_owned());
        if let Some(e) = &enclave_override {
            validate_enclave_name(e)?;
        }
        Ok(Self { enabled, strategy, keystore: keystore.map(PathBuf::from), enclave_override })
    }

    /// The enclave of a node whose `--enclave` is `enclave_arg` (default `/`), or `None` to run
    /// unsecured: security off, or `Permissive` and the enclave unusable (with a warning).
    /// Under `Enforce` an unusable enclave is an error naming the missing files.
    pub fn resolve(&self, enclave_arg: Option<&str>) -> Result<Option<Enclave>, SecurityError> {
        if !self.enabled {
            return Ok(None);
        }
        let name = self.enclave_override.as_deref().or(enclave_arg).unwrap_or("/").to_owned();
        validate_enclave_name(&name)?;
        let problem = match &self.keystore {
            None => SecurityError::NoKeystore,
            Some(ks) => {
                let dir = enclave_dir(ks, &name);
                let missing: Vec<String> =
                    ENCLAVE_FILES.iter().filter(|f| !dir.join(f).is_file()).map(|f| f.to_string()).collect();
                if missing.is_empty() {
                    return Ok(Some(Enclave { name, dir }));
                }
                SecurityError::IncompleteEnclave { enclave: name, dir, missing }
            }
        };
        match self.strategy {
            Strategy::Enforce => Err(problem),
            Strategy::Permissive => {
                let reason = problem.to_string().replace("ROS_SECURITY_STRATEGY=Enforce: ", "");
                warn!("ROS_SECURITY_STRATEGY=Permissive: running unsecured ({reason})");
                Ok(None)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variables_parse_and_bad_values_are_named() {
        let s = SecuritySettings::from_vars(Some("true"), Some("Enforce"), Some("/ks"), None).unwrap();
        assert!(s.enabled);
        assert_eq!(s.strategy, Strategy::Enforce);
        assert_eq!(s.keystore.as_deref(), Some(Path::new("/ks")));
        let d = SecuritySettings::from_vars(None, None, None, None).unwrap();
        assert!(!d.enabled);
        assert_eq!(d.strategy, Strategy::Permissive, "rcl's default");
        assert_eq!(d.resolve(Some("/x")).unwrap(), None);
        let err = |e: Option<&str>, s: Option<&str>, o: Option<&str>| {
            SecuritySettings::from_vars(e, s, None, o).unwrap_err().to_string()
        };
        assert!(err(Some("yes"), None, None).contains("ROS_SECURITY_ENABLE=`yes`"));
        assert!(err(None, Some("Strict"), None).contains("ROS_SECURITY_STRATEGY=`Strict`"));
        assert!(err(None, None, Some("/a/../b")).contains("enclave name `/a/../b`"));
    }

    #[test]
    fn enclave_names_are_absolute_paths_of_plain_segments() {
        for ok in ["/", "/planner", "/socialdrive/sim_1"] {
            assert!(validate_enclave_name(ok).is_ok(), "{ok}");
        }
        for bad in ["", "planner", "/a/", "//a", "/a/../b", "/a b", "/a-b"] {
            assert!(validate_enclave_name(bad).is_err(), "{bad}");
        }
        assert_eq!(enclave_dir(Path::new("/ks"), "/a/b"), Path::new("/ks/enclaves/a/b"));
        assert_eq!(enclave_dir(Path::new("/ks"), "/"), Path::new("/ks/enclaves"));
    }

    #[test]
    fn enforce_names_what_is_missing_and_permissive_runs_unsecured() {
        let ks = tempfile::tempdir().unwrap();
        let dir = enclave_dir(ks.path(), "/planner");
        std::fs::create_dir_all(&dir).unwrap();
        for f in &ENCLAVE_FILES[..4] {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        let ks_str = ks.path().to_str().unwrap();
        let enforce = SecuritySettings::from_vars(Some("true"), Some("Enforce"), Some(ks_str), None).unwrap();
        let e = enforce.resolve(Some("/planner")).unwrap_err().to_string();
        assert!(e.contains("enclave `/planner`") && e.ends_with("lacks governance.p7s, permissions.p7s"), "{e}");
        let e = enforce.resolve(None).unwrap_err().to_string();
        assert!(e.contains("enclave `/`") && e.contains("identity_ca.cert.pem, cert.pem, key.pem"), "{e}");
        let no_ks = SecuritySettings::from_vars(Some("true"), Some("Enforce"), None, None).unwrap();
        assert!(no_ks.resolve(None).unwrap_err().to_string().contains("ROS_SECURITY_KEYSTORE is not set"));
        let permissive = SecuritySettings { strategy: Strategy::Permissive, ..enforce.clone() };
        assert_eq!(permissive.resolve(Some("/planner")).unwrap(), None);
        for f in &ENCLAVE_FILES[4..] {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        let found = enforce.resolve(Some("/planner")).unwrap().unwrap();
        assert_eq!(found, Enclave { name: "/planner".into(), dir: dir.clone() });
        // The override wins over the node's --enclave.
        let over = SecuritySettings { enclave_override: Some("/other".into()), ..enforce };
        assert!(over.resolve(Some("/planner")).unwrap_err().to_string().contains("enclave `/other`"));
    }
}
