//! A private directory per fuzzing process, for doors that take a path (bag reader, params
//! files, weights with their sidecar). On a tmpfs when there is one: every execution writes
//! its input there.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// `$SOCIALDRIVE_FUZZ_SCRATCH`, else `/dev/shm`, else the temp dir; then
/// `socialdrive-fuzz-<pid>` (`fuzz/run.sh` removes them afterwards).
pub fn dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let base = std::env::var_os("SOCIALDRIVE_FUZZ_SCRATCH").map(PathBuf::from).unwrap_or_else(|| {
            let shm = Path::new("/dev/shm");
            if shm.is_dir() { shm.to_path_buf() } else { std::env::temp_dir() }
        });
        let dir = base.join(format!("socialdrive-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("scratch dir {}: {e}", dir.display()));
        dir
    })
}

/// Writes `bytes` to `name` in the scratch directory (a fresh sub-directory `sub` when given,
/// emptied first) and returns the path.
pub fn write(sub: Option<&str>, name: &str, bytes: &[u8]) -> PathBuf {
    let dir = match sub {
        Some(s) => {
            let d = dir().join(s);
            let _ = std::fs::remove_dir_all(&d);
            std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("scratch dir {}: {e}", d.display()));
            d
        }
        None => dir().to_path_buf(),
    };
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
    path
}
