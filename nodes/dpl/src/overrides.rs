//! Which parameters a user set, and whether the command honours them: every `-p` key a `dpl`
//! command does not read, and every set value that the command replaces by another (the data
//! set's own data config, the weights' own model config), is refused with an error naming the
//! key, the value asked for and the one that would have been used.

use serde::Serialize;
use serde_json::{Map, Value};

/// The fields of a config section as a JSON map.
fn fields<T: Serialize>(section: &T) -> Map<String, Value> {
    match serde_json::to_value(section) {
        Ok(Value::Object(m)) => m,
        _ => Map::new(),
    }
}

/// The keys of `section` (e.g. `data`) that the user set: named by a `-p section.key:=…`
/// override, or (from a params file) different from the default.
pub fn set_keys<T: Serialize + Default>(section_name: &str, user: &T, overrides: &[(String, String)]) -> Vec<String> {
    let (user, default) = (fields(user), fields(&T::default()));
    let prefix = format!("{section_name}.");
    user.iter()
        .filter(|(k, v)| {
            let named = overrides.iter().any(|(o, _)| o.strip_prefix(&prefix).is_some_and(|rest| rest == k.as_str()));
            named || default.get(*k) != Some(*v)
        })
        .map(|(k, _)| k.clone())
        .collect()
}

/// `-p` overrides outside the sections `command` reads, as one error naming them.
pub fn refuse_unread(command: &str, overrides: &[(String, String)], reads: &[&str]) -> anyhow::Result<()> {
    let unread: Vec<&str> = overrides
        .iter()
        .map(|(k, _)| k.as_str())
        .filter(|k| !reads.iter().any(|s| k.split('.').next() == Some(*s)))
        .collect();
    if unread.is_empty() {
        return Ok(());
    }
    let reads: Vec<String> = reads.iter().map(|s| format!("{s}.*")).collect();
    anyhow::bail!("{command} does not read {} (it reads {})", quoted(&unread), reads.join(", "))
}

/// The set keys of `section_name` whose values differ from what `used` (coming from `source`)
/// holds, as one error; `Ok` if every set value is the one used.
pub fn refuse_replaced<T: Serialize + Default>(
    section_name: &str,
    user: &T,
    overrides: &[(String, String)],
    used: &T,
    source: &str,
) -> anyhow::Result<()> {
    let (u, w) = (fields(user), fields(used));
    let conflicts: Vec<String> = set_keys(section_name, user, overrides)
        .into_iter()
        .filter(|k| u.get(k) != w.get(k))
        .map(|k| format!("`{section_name}.{k}` = {} ({source} has {})", show(u.get(&k)), show(w.get(&k))))
        .collect();
    if conflicts.is_empty() {
        return Ok(());
    }
    anyhow::bail!("these parameters would have no effect: {}", conflicts.join("; "))
}

/// `base` with every key of `section_name` the user set taken from `user`.
pub fn overlay<T: Serialize + Default + serde::de::DeserializeOwned>(
    section_name: &str,
    base: &T,
    user: &T,
    overrides: &[(String, String)],
) -> anyhow::Result<T> {
    let mut merged = fields(base);
    let u = fields(user);
    for k in set_keys(section_name, user, overrides) {
        if let Some(v) = u.get(&k) {
            merged.insert(k, v.clone());
        }
    }
    Ok(serde_json::from_value(Value::Object(merged))?)
}

fn show(v: Option<&Value>) -> String {
    v.map_or_else(|| "nothing".into(), Value::to_string)
}

fn quoted(keys: &[&str]) -> String {
    keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::DataConfig;

    fn ov(k: &str, v: &str) -> (String, String) {
        (k.into(), v.into())
    }

    #[test]
    fn set_keys_are_the_named_and_the_changed_ones() {
        let user = DataConfig { seed: 9, ..DataConfig::default() };
        let mut keys = set_keys("data", &user, &[ov("data.min_valid", "5")]);
        keys.sort();
        assert_eq!(keys, vec!["min_valid", "seed"]);
        assert!(set_keys("data", &DataConfig::default(), &[ov("train.seed", "3")]).is_empty());
    }

    #[test]
    fn replaced_values_are_refused_with_both_values() {
        let user = DataConfig { test_fraction: 0.3, ..DataConfig::default() };
        let used = DataConfig { test_fraction: 0.1, episodes: 50, ..DataConfig::default() };
        let e = refuse_replaced("data", &user, &[], &used, "data set d").unwrap_err().to_string();
        assert!(e.contains("`data.test_fraction` = 0.3 (data set d has 0.1)"), "{e}");
        // Setting what is used anyway is fine; so is leaving a key alone that the source changes.
        let same = DataConfig { test_fraction: 0.1, ..DataConfig::default() };
        assert!(refuse_replaced("data", &same, &[], &used, "d").is_ok());
        // Naming the default explicitly counts as setting it.
        let e = refuse_replaced("data", &DataConfig::default(), &[ov("data.episodes", "10000")], &used, "d");
        assert!(e.unwrap_err().to_string().contains("`data.episodes` = 10000 (d has 50)"));
    }

    #[test]
    fn overlay_takes_the_set_keys_from_the_user() {
        let base = DataConfig { seed: 4, episodes: 20, ..DataConfig::default() };
        let user = DataConfig { seed: 11, ..DataConfig::default() };
        let merged = overlay("data", &base, &user, &[]).unwrap();
        assert_eq!((merged.seed, merged.episodes), (11, 20));
    }

    #[test]
    fn unread_overrides_are_named() {
        let e = refuse_unread("dpl data", &[ov("data.seed", "1"), ov("train.kl_weight", "1")], &["data"]);
        assert_eq!(e.unwrap_err().to_string(), "dpl data does not read `train.kl_weight` (it reads data.*)");
        assert!(refuse_unread("dpl data", &[ov("data.seed", "1")], &["data"]).is_ok());
    }
}
