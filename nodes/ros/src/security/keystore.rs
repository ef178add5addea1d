//! `socialdrive security create-keystore` / `create-enclave`: an SROS2-style keystore made with
//! the `openssl` command-line tool, as sros2's own scripts did before its Python port.
//!
//! ```text
//! KEYSTORE/
//!   public/   ca.cert.pem identity_ca.cert.pem permissions_ca.cert.pem
//!   private/  ca.key.pem  identity_ca.key.pem  permissions_ca.key.pem
//!   enclaves/ governance.xml governance.p7s
//!   enclaves/<enclave path>/
//!             cert.pem key.pem identity_ca.cert.pem permissions_ca.cert.pem
//!             governance.p7s permissions.xml permissions.p7s
//! ```
//!
//! One self-signed CA (EC P-256, SHA-256) serves as identity and permissions CA (sros2 does the
//! same; the three names are copies here, links in sros2). An enclave gets its own P-256 key
//! (unencrypted PKCS#8: RustDDS reads no password-protected keys), a certificate with subject
//! `CN=<enclave path>` signed by the CA, and its permissions signed by the CA as S/MIME
//! (`openssl smime -sign -text`, clear-signed).

use super::documents::{self, EnclavePolicy};
use super::{SecurityError, validate_enclave_name};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The CA's subject common name.
const CA_CN: &str = "socialdrive keystore CA";

fn io(what: String) -> impl FnOnce(std::io::Error) -> SecurityError {
    move |e| SecurityError::Io { what, source: e }
}

/// Runs `openssl ARGS` and fails with its stderr if it does.
fn openssl(args: &[&std::ffi::OsStr]) -> Result<(), SecurityError> {
    let line = || args.iter().map(|a| a.to_string_lossy()).collect::<Vec<_>>().join(" ");
    let out = Command::new("openssl")
        .args(args)
        .env_remove("OPENSSL_CONF")
        .output()
        .map_err(|e| SecurityError::Openssl { command: line(), message: format!("cannot run `openssl`: {e}") })?;
    if !out.status.success() {
        let message = String::from_utf8_lossy(&out.stderr).trim().to_owned();
        return Err(SecurityError::Openssl { command: line(), message });
    }
    Ok(())
}

macro_rules! os {
    ($($a:expr),* $(,)?) => { &[$(std::ffi::OsStr::new($a)),*] };
}

/// An OpenSSL config that fixes the subject (`CN = cn`, UTF-8) and names the extensions
/// sections `ca` and `enclave`, so that the result does not depend on the system's
/// `openssl.cnf`.
fn write_config(path: &Path, cn: &str) -> Result<(), SecurityError> {
    let text = format!(
        "[req]\nprompt = no\nstring_mask = utf8only\nutf8 = yes\ndistinguished_name = dn\n\
         [dn]\nCN = {cn}\n\
         [ca]\nbasicConstraints = critical, CA:true\nkeyUsage = critical, keyCertSign, cRLSign, digitalSignature\n\
         subjectKeyIdentifier = hash\n\
         [enclave]\nbasicConstraints = critical, CA:false\nkeyUsage = critical, digitalSignature, keyAgreement\n\
         subjectKeyIdentifier = hash\nauthorityKeyIdentifier = keyid\n"
    );
    std::fs::write(path, text).map_err(io(format!("writing {}", path.display())))
}

fn new_key(path: &Path) -> Result<(), SecurityError> {
    openssl(os!["genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256", "-out", path.as_os_str()])?;
    restrict(path)
}

/// Private keys readable by their owner only.
fn restrict(path: &Path) -> Result<(), SecurityError> {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
        .map_err(io(format!("restricting {}", path.display())))
}

/// Signs `input` with the keystore's permissions CA into the S/MIME file `output`.
fn sign(keystore: &Path, input: &Path, output: &Path) -> Result<(), SecurityError> {
    let cert = keystore.join("public/permissions_ca.cert.pem");
    let key = keystore.join("private/permissions_ca.key.pem");
    openssl(os![
        "smime",
        "-sign",
        "-text",
        "-in",
        input.as_os_str(),
        "-out",
        output.as_os_str(),
        "-signer",
        cert.as_os_str(),
        "-inkey",
        key.as_os_str(),
    ])
}

fn copy(from: &Path, to: &Path) -> Result<(), SecurityError> {
    std::fs::copy(from, to).map(|_| ()).map_err(io(format!("copying {} to {}", from.display(), to.display())))
}

/// Days a certificate is valid [d].
const CERT_DAYS: &str = "3650";

/// Creates a keystore in `dir` (created if missing, refused if it already holds one): the CA
/// and the signed governance. Returns the paths written.
pub fn create_keystore(dir: &Path) -> Result<Vec<PathBuf>, SecurityError> {
    let public = dir.join("public");
    let private = dir.join("private");
    let enclaves = dir.join("enclaves");
    if public.join("ca.cert.pem").exists() {
        return Err(SecurityError::Exists(public.join("ca.cert.pem")));
    }
    for d in [&public, &private, &enclaves] {
        std::fs::create_dir_all(d).map_err(io(format!("creating {}", d.display())))?;
    }
    let config = private.join("ca.cnf");
    write_config(&config, CA_CN)?;
    let key = private.join("ca.key.pem");
    let cert = public.join("ca.cert.pem");
    new_key(&key)?;
    openssl(os![
        "req",
        "-x509",
        "-new",
        "-sha256",
        "-days",
        CERT_DAYS,
        "-key",
        key.as_os_str(),
        "-config",
        config.as_os_str(),
        "-extensions",
        "ca",
        "-out",
        cert.as_os_str(),
    ])?;
    let mut written = vec![cert.clone(), key.clone()];
    for role in ["identity_ca", "permissions_ca"] {
        let c = public.join(format!("{role}.cert.pem"));
        let k = private.join(format!("{role}.key.pem"));
        copy(&cert, &c)?;
        copy(&key, &k)?;
        restrict(&k)?;
        written.extend([c, k]);
    }
    let gov_xml = enclaves.join("governance.xml");
    std::fs::write(&gov_xml, documents::governance_xml()).map_err(io(format!("writing {}", gov_xml.display())))?;
    let gov = enclaves.join("governance.p7s");
    sign(dir, &gov_xml, &gov)?;
    written.extend([gov_xml, gov]);
    Ok(written)
}

/// Creates enclave `name` (`/a/b`) in keystore `keystore` with the permissions of `policy`:
/// `KEYSTORE/enclaves/a/b/` with the six files RustDDS reads (and `permissions.xml`). An
/// existing enclave is replaced. Returns the enclave's directory.
pub fn create_enclave(keystore: &Path, name: &str, policy: &EnclavePolicy) -> Result<PathBuf, SecurityError> {
    validate_enclave_name(name)?;
    for f in ["public/ca.cert.pem", "private/ca.key.pem", "enclaves/governance.p7s"] {
        if !keystore.join(f).is_file() {
            return Err(SecurityError::NotAKeystore { keystore: keystore.to_owned(), missing: f.to_owned() });
        }
    }
    let dir = super::enclave_dir(keystore, name);
    std::fs::create_dir_all(&dir).map_err(io(format!("creating {}", dir.display())))?;
    let config = dir.join("req.cnf");
    write_config(&config, name)?;
    let key = dir.join("key.pem");
    let csr = dir.join("req.csr");
    let cert = dir.join("cert.pem");
    new_key(&key)?;
    openssl(os!["req", "-new", "-key", key.as_os_str(), "-config", config.as_os_str(), "-out", csr.as_os_str()])?;
    let serial = keystore.join("private/ca.srl");
    openssl(os![
        "x509",
        "-req",
        "-sha256",
        "-days",
        CERT_DAYS,
        "-in",
        csr.as_os_str(),
        "-CA",
        keystore.join("public/identity_ca.cert.pem").as_os_str(),
        "-CAkey",
        keystore.join("private/identity_ca.key.pem").as_os_str(),
        "-CAserial",
        serial.as_os_str(),
        "-CAcreateserial",
        "-extfile",
        config.as_os_str(),
        "-extensions",
        "enclave",
        "-out",
        cert.as_os_str(),
    ])?;
    for f in [&csr, &config] {
        std::fs::remove_file(f).map_err(io(format!("removing {}", f.display())))?;
    }
    for f in ["identity_ca.cert.pem", "permissions_ca.cert.pem"] {
        copy(&keystore.join("public").join(f), &dir.join(f))?;
    }
    copy(&keystore.join("enclaves/governance.p7s"), &dir.join("governance.p7s"))?;
    // An hour back: a peer whose clock is a little behind still accepts the grant.
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let not_before = now.saturating_sub(3600);
    let perm_xml = dir.join("permissions.xml");
    std::fs::write(&perm_xml, documents::permissions_xml(name, policy, not_before))
        .map_err(io(format!("writing {}", perm_xml.display())))?;
    sign(keystore, &perm_xml, &dir.join("permissions.p7s"))?;
    Ok(dir)
}
