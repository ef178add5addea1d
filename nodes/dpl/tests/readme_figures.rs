//! Every DPL figure the READMEs quote comes from the JSON shipped beside the weights
//! (`models/dpl/bench.json`, `eval.json`, the sidecar `dpl.safetensors.json`), and this test
//! fails when a README and its file disagree. The shipped policy's README is checked the same
//! way: its choice of seed rests on the DPL model's policy validations.
//!
//! A figure carries a marker right after it (units and `**` may sit in between), invisible
//! when the Markdown is rendered:
//!
//! ```text
//! 0.717<!--dpl eval.json probes[inputs=latent;target=style;probe=knn15].accuracy-->
//! 2.47 s<!--dpl bench.json timings[what=train step, batch 1024;preset=paper;gru=fused].p50_ms /1000-->
//! ```
//!
//! A path is `.`-separated keys; `[k=v;k=v]` picks the array element whose fields match,
//! `[i]` an index (negative from the end); a trailing `/F` or `*F` scales the value. The
//! quoted figure must equal the value rounded to the digits shown. Every number in the
//! tables of `models/dpl/README.md` (but their first column) and in the DPL rows of the root
//! README's "Measured" table must carry a marker.

use serde_json::Value;
use std::path::{Path, PathBuf};

const MARK: &str = "<!--dpl ";

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(path)
}

fn load_json(file: &str) -> Value {
    let path = repo("models/dpl").join(file);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `a.b[k=v;k2=v2].c[-1]` applied to `v`.
fn resolve<'a>(mut v: &'a Value, path: &str) -> Result<&'a Value, String> {
    for segment in split_outside_brackets(path) {
        let (key, selector) = match segment.find('[') {
            Some(i) if segment.ends_with(']') => (&segment[..i], Some(&segment[i + 1..segment.len() - 1])),
            _ => (segment, None),
        };
        if !key.is_empty() {
            v = v.get(key).ok_or_else(|| format!("no key `{key}`"))?;
        }
        if let Some(sel) = selector {
            let items = v.as_array().ok_or_else(|| format!("`{key}` is not an array"))?;
            v = match sel.parse::<i64>() {
                Ok(i) => {
                    let at = if i < 0 { items.len() as i64 + i } else { i };
                    items.get(at as usize).ok_or_else(|| format!("`{key}[{i}]` is out of range"))?
                }
                Err(_) => {
                    let wanted: Vec<(&str, &str)> = sel
                        .split(';')
                        .map(|kv| kv.split_once('=').ok_or_else(|| format!("selector `{kv}` lacks `=`")))
                        .collect::<Result<_, _>>()?;
                    let matches = |item: &Value| {
                        wanted.iter().all(|(k, want)| match item.get(*k) {
                            Some(Value::String(s)) => s == want,
                            Some(other) => other.as_f64().is_some_and(|x| want.parse::<f64>() == Ok(x)),
                            None => false,
                        })
                    };
                    let mut found = items.iter().filter(|i| matches(i));
                    let first = found.next().ok_or_else(|| format!("no element of `{key}` matches [{sel}]"))?;
                    if found.next().is_some() {
                        return Err(format!("several elements of `{key}` match [{sel}]"));
                    }
                    first
                }
            };
        }
    }
    Ok(v)
}

fn split_outside_brackets(path: &str) -> Vec<&str> {
    let (mut out, mut depth, mut start) = (Vec::new(), 0, 0);
    for (i, c) in path.char_indices() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            '.' if depth == 0 => {
                out.push(&path[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&path[start..]);
    out
}

/// The number that ends `before` (ignoring a short unit, spaces and `*`), as
/// (value, decimals shown, its text).
fn trailing_number(before: &str) -> Option<(f64, usize, String)> {
    let trimmed = before.trim_end_matches(|c: char| c.is_alphabetic() || c == ' ' || c == '*' || c == '%');
    let start = trimmed
        .char_indices()
        .rev()
        .take_while(|(_, c)| c.is_ascii_digit() || *c == '.' || *c == ',')
        .last()
        .map(|(i, _)| i)?;
    let text = trimmed[start..].trim_start_matches(',');
    let decimals = text.split_once('.').map_or(0, |(_, d)| d.len());
    let value = text.replace(',', "").parse().ok()?;
    Some((value, decimals, text.to_string()))
}

/// One marked figure that disagrees with its file, or is malformed: a message.
fn check_marker(readme: &Path, line_no: usize, before: &str, marker: &str) -> Result<(), String> {
    let at = format!("{}:{}", readme.display(), line_no + 1);
    let (shown, decimals, text) =
        trailing_number(before).ok_or_else(|| format!("{at}: no number before `{marker}`"))?;
    let mut words = marker.split_whitespace();
    let file = words.next().ok_or_else(|| format!("{at}: empty marker"))?;
    let rest: Vec<&str> = words.collect();
    let (path, scale) = match rest.last() {
        Some(s) if s.starts_with('/') || s.starts_with('*') => {
            let f: f64 = s[1..].parse().map_err(|_| format!("{at}: bad scale `{s}`"))?;
            (rest[..rest.len() - 1].join(" "), if s.starts_with('/') { 1.0 / f } else { f })
        }
        _ => (rest.join(" "), 1.0),
    };
    let json = load_json(file);
    let value = resolve(&json, &path).map_err(|e| format!("{at}: {file} {path}: {e}"))?;
    let value = value.as_f64().ok_or_else(|| format!("{at}: {file} {path} is {value}, not a number"))? * scale;
    let tolerance = 0.5 * 10f64.powi(-(decimals as i32)) + 1e-9 * value.abs();
    if (shown - value).abs() > tolerance {
        return Err(format!("{at}: README says {text}, {file} {path} gives {value} (to {decimals} decimals)"));
    }
    Ok(())
}

/// All markers of a README: (checked, errors).
fn check_readme(path: &str) -> (usize, Vec<String>) {
    let full = repo(path);
    let text = std::fs::read_to_string(&full).unwrap();
    let (mut checked, mut errors) = (0, Vec::new());
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        let mut consumed = 0;
        while let Some(i) = rest.find(MARK) {
            let Some(end) = rest[i..].find("-->") else {
                errors.push(format!("{path}:{}: unclosed marker", n + 1));
                break;
            };
            let marker = rest[i + MARK.len()..i + end].trim();
            // The number must be in the text since the previous marker.
            let before = &line[consumed..consumed + i];
            if let Err(e) = check_marker(Path::new(path), n, before, marker) {
                errors.push(e);
            }
            checked += 1;
            consumed += i + end + 3;
            rest = &line[consumed..];
        }
    }
    (checked, errors)
}

/// Numbers in `cell` not followed by a marker.
fn unmarked_numbers(cell: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut text = cell;
    while !text.is_empty() {
        // Drop markers and what they mark, then look for any digit left.
        let (head, tail) = match text.find(MARK) {
            Some(i) => {
                let end = text[i..].find("-->").map_or(text.len(), |e| i + e + 3);
                (strip_last_number(&text[..i]), &text[end..])
            }
            None => (text.to_string(), ""),
        };
        if has_number(&head) {
            out.push(head.trim().to_string());
        }
        text = tail;
    }
    out
}

/// Whether `text` holds a number: a word that starts with a digit (`f32`, `x86-64` are
/// names, not figures).
fn has_number(text: &str) -> bool {
    text.split(|c: char| c.is_whitespace() || c == ',' || c == ';')
        .map(|w| w.trim_start_matches(|c: char| "([*~≤≥<>±−-".contains(c)))
        .any(|w| w.starts_with(|c: char| c.is_ascii_digit()))
}

fn strip_last_number(before: &str) -> String {
    match trailing_number(before) {
        Some((_, _, t)) => {
            let trimmed = before.trim_end_matches(|c: char| c.is_alphabetic() || c == ' ' || c == '*' || c == '%');
            trimmed[..trimmed.len() - t.len()].to_string()
        }
        None => before.to_string(),
    }
}

/// Table cells (but the first) with a number but no marker, in lines picked by `row`; a
/// table's header (the line above its `| ---` line) is not a row.
fn unmarked_cells(path: &str, row: impl Fn(&str) -> bool) -> Vec<String> {
    let text = std::fs::read_to_string(repo(path)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (n, &line) in lines.iter().enumerate() {
        let header = lines.get(n + 1).is_some_and(|next| next.starts_with("| ---"));
        let is_row = line.starts_with('|') && !line.starts_with("| ---") && !header && row(line);
        if !is_row {
            continue;
        }
        for cell in line.split('|').skip(2) {
            for number in unmarked_numbers(cell) {
                out.push(format!("{path}:{}: `{number}` has no marker", n + 1));
            }
        }
    }
    out
}

#[test]
fn readme_figures_match_the_shipped_json() {
    let mut all = Vec::new();
    let mut total = 0;
    for readme in ["models/dpl/README.md", "nodes/dpl/README.md", "models/policy/pa-ppo/README.md", "README.md"] {
        let (n, errors) = check_readme(readme);
        eprintln!("{readme}: {n} figures checked");
        total += n;
        all.extend(errors);
    }
    assert!(total >= 30, "only {total} marked figures: were the markers lost?");
    assert!(all.is_empty(), "README figures that disagree with their JSON:\n{}", all.join("\n"));
}

#[test]
fn dpl_tables_quote_no_figure_without_its_source() {
    // Every table of the model's README.
    let mut missing = unmarked_cells("models/dpl/README.md", |_| true);
    // The root README's Measured rows about the DPL.
    missing.extend(unmarked_cells("README.md", |l| l.starts_with("| DPL")));
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}

#[test]
fn the_checker_catches_a_wrong_figure() {
    let json: Value = serde_json::json!({"t": [{"what": "a, b", "ms": 2.345}, {"what": "c", "ms": 9.0}], "x": 0.8751});
    let v = |p: &str| resolve(&json, p).unwrap().as_f64().unwrap();
    assert_eq!(v("t[what=a, b].ms"), 2.345);
    assert_eq!(v("t[-1].ms"), 9.0);
    assert!(resolve(&json, "t[what=z].ms").is_err());
    assert_eq!(trailing_number("p50 **1,234.5** ms"), Some((1234.5, 1, "1,234.5".to_string())));
    assert_eq!(trailing_number("(0.88"), Some((0.88, 2, "0.88".to_string())));
    assert_eq!(unmarked_numbers(" 0.71<!--dpl eval.json x--> (chance 0.36) "), vec!["(chance 0.36)".to_string()]);
    assert!(unmarked_numbers(" **0.875**<!--dpl eval.json x--> ").is_empty());
    assert!(unmarked_numbers(" weights, f32, x86-64 ").is_empty());
    assert_eq!(unmarked_numbers(" 15-NN ").len(), 1);
}
