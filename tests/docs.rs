//! The repository stands alone: no file points outside it, every relative link in its Markdown
//! resolves inside it, and the design it implements is here (docs/DESIGN.md) with the paper
//! cited.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The tracked files (`git ls-files`), or every file outside `target/` and `.git/` where the
/// tree is not a git checkout (a source tarball).
fn tracked_files() -> Vec<PathBuf> {
    if let Ok(out) = Command::new("git").arg("-C").arg(root()).args(["ls-files", "-z"]).output()
        && out.status.success()
    {
        return out
            .stdout
            .split(|b| *b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| root().join(String::from_utf8_lossy(p).as_ref()))
            .collect();
    }
    let mut files = Vec::new();
    let mut dirs = vec![root().to_path_buf()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap().flatten() {
            let path = entry.path();
            let name = entry.file_name();
            if path.is_dir() {
                if name != "target" && name != ".git" {
                    dirs.push(path);
                }
            } else {
                files.push(path);
            }
        }
    }
    files
}

#[test]
fn no_file_points_outside_the_repository() {
    // Built from pieces so that this file does not match itself.
    let needles = [format!("..{}shared", '/'), format!("shared{}DESIGN", '/')];
    let mut hits = Vec::new();
    let files = tracked_files();
    assert!(files.len() > 50, "only {} files found", files.len());
    for file in &files {
        let Ok(bytes) = std::fs::read(file) else { continue };
        let text = String::from_utf8_lossy(&bytes);
        for (n, line) in text.lines().enumerate() {
            if needles.iter().any(|needle| line.contains(needle.as_str())) {
                hits.push(format!("{}:{}: {}", file.strip_prefix(root()).unwrap().display(), n + 1, line.trim()));
            }
        }
    }
    assert!(hits.is_empty(), "files pointing outside the repository:\n{}", hits.join("\n"));
}

/// The targets of `[text](target)` links in `markdown`.
fn link_targets(markdown: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = markdown;
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        if let Some(end) = rest.find(')') {
            out.push(rest[..end].to_string());
            rest = &rest[end..];
        }
    }
    out
}

#[test]
fn every_relative_markdown_link_resolves_inside_the_repository() {
    let mut broken = Vec::new();
    let root = root().canonicalize().unwrap();
    for file in tracked_files().iter().filter(|f| f.extension().is_some_and(|e| e == "md")) {
        let text = std::fs::read_to_string(file).unwrap();
        for target in link_targets(&text) {
            let path = target.split('#').next().unwrap_or("");
            if path.is_empty() || path.contains("://") || path.starts_with("mailto:") {
                continue;
            }
            let inside = file.parent().unwrap().join(path).canonicalize().is_ok_and(|p| p.starts_with(&root));
            if !inside {
                broken.push(format!("{}: ({target})", file.strip_prefix(&root).unwrap_or(file).display()));
            }
        }
    }
    assert!(broken.is_empty(), "links that do not resolve inside the repository:\n{}", broken.join("\n"));
}

#[test]
fn the_design_is_here_with_the_paper_cited_and_the_decision_rate_stated() {
    let design = std::fs::read_to_string(root().join("docs/DESIGN.md")).unwrap();
    for needle in [
        "Towards\nSocially Responsive Autonomous Vehicles: A Reinforcement Learning Framework with Driving Priors\nand Coordination Awareness",
        "Jiaqi Liu, Donghao Zhou, Peng Hang, Ying Ni and Jian Sun",
        "The AV decides at\n  5 Hz, every 3 physics steps",
    ] {
        let flat = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
        assert!(flat(&design).contains(&flat(needle)), "docs/DESIGN.md does not say: {}", flat(needle));
    }
    // Each outside figure is numbered and says how it was obtained.
    let rows: Vec<&str> = design
        .lines()
        .filter(|l| l.starts_with("| P") || l.starts_with("| H") || l.starts_with("| C") || l.starts_with("| R"))
        .collect();
    assert!(rows.len() >= 10, "{} figure rows", rows.len());
    for row in rows {
        assert_eq!(
            row.matches(" | ").count(),
            2,
            "a figure row needs a number, a figure and how it was obtained: {row}"
        );
    }
}
