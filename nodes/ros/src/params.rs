//! How a node's parameters split into its sections. A node reads one parameter tree (its
//! params files and `-p` overrides): the standard `use_sim_time`, its own settings under
//! `node:`, and the scenario ([`SimConfig`]) at the top level, exactly as `config/sim.yaml`
//! writes it. Each part is loaded with `socialdrive_params::load` on the same sources, so every
//! error still names its file and full dotted key.

use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, IntoDeserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize};
use socialdrive_params::{Validate, Validator};
use socialdrive_sim::SimConfig;
use std::fmt;

/// Top-level keys that are not part of the scenario.
pub const NODE_KEYS: &[&str] = &["use_sim_time", "node"];

/// The node's own parameters: `use_sim_time` and the `node:` section (other keys are the
/// scenario's, checked by [`ScenarioParams`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct NodeParams<C> {
    /// Follow `/clock` instead of the wall clock (ROS 2's standard parameter).
    pub use_sim_time: bool,
    /// This node's settings.
    pub node: C,
}

impl<C: Validate> Validate for NodeParams<C> {
    fn validate(&self, v: &mut Validator) {
        v.nested("node", &self.node);
    }
}

/// The scenario, from the same tree, without [`NODE_KEYS`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScenarioParams(pub SimConfig);

impl Validate for ScenarioParams {
    fn validate(&self, v: &mut Validator) {
        self.0.validate(v);
    }
}

impl<'de> Deserialize<'de> for ScenarioParams {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        SimConfig::deserialize(WithoutKeys { inner: d, skip: NODE_KEYS }).map(ScenarioParams)
    }
}

/// Any config read from the top level of a node's tree, without [`NODE_KEYS`] (e.g. the
/// trainer node's `TrainerConfig`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopLevel<T>(pub T);

impl<T: Validate> Validate for TopLevel<T> {
    fn validate(&self, v: &mut Validator) {
        self.0.validate(v);
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for TopLevel<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        T::deserialize(WithoutKeys { inner: d, skip: NODE_KEYS }).map(TopLevel)
    }
}

/// A deserializer that hides some keys of a map from the visitor.
struct WithoutKeys<D> {
    inner: D,
    skip: &'static [&'static str],
}

impl<'de, D: Deserializer<'de>> Deserializer<'de> for WithoutKeys<D> {
    type Error = D::Error;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, D::Error> {
        self.inner.deserialize_any(SkipVisitor { inner: visitor, skip: self.skip })
    }

    fn deserialize_map<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, D::Error> {
        self.inner.deserialize_map(SkipVisitor { inner: visitor, skip: self.skip })
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, D::Error> {
        self.inner.deserialize_struct(name, fields, SkipVisitor { inner: visitor, skip: self.skip })
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option unit
        unit_struct newtype_struct seq tuple tuple_struct enum identifier ignored_any
    }
}

struct SkipVisitor<V> {
    inner: V,
    skip: &'static [&'static str],
}

impl<'de, V: Visitor<'de>> Visitor<'de> for SkipVisitor<V> {
    type Value = V::Value;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        self.inner.expecting(f)
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<V::Value, A::Error> {
        self.inner.visit_map(SkipMap { inner: map, skip: self.skip })
    }
}

struct SkipMap<A> {
    inner: A,
    skip: &'static [&'static str],
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for SkipMap<A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, A::Error> {
        loop {
            let Some(key) = self.inner.next_key::<String>()? else { return Ok(None) };
            if self.skip.contains(&key.as_str()) {
                self.inner.next_value::<IgnoredAny>()?;
                continue;
            }
            let d: de::value::StringDeserializer<A::Error> = key.into_deserializer();
            return seed.deserialize(d).map(Some);
        }
    }

    fn next_value_seed<S: DeserializeSeed<'de>>(&mut self, seed: S) -> Result<S::Value, A::Error> {
        self.inner.next_value_seed(seed)
    }
}

/// Loads `(node params, scenario)` of node `fqn` from params files and `-p` overrides.
pub fn load_node_params<C>(
    files: &[std::path::PathBuf],
    overrides: &[(String, String)],
    fqn: &str,
) -> Result<(NodeParams<C>, SimConfig), socialdrive_params::ParamsErrors>
where
    C: de::DeserializeOwned + Default + Validate,
{
    let node = socialdrive_params::load::<NodeParams<C>>(files, overrides, fqn)?;
    let scenario = socialdrive_params::load::<ScenarioParams>(files, overrides, fqn)?;
    Ok((node, scenario.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct Demo {
        /// [s]
        timeout: f64,
    }
    impl Default for Demo {
        fn default() -> Self {
            Self { timeout: 1.0 }
        }
    }
    impl Validate for Demo {
        fn validate(&self, v: &mut Validator) {
            v.positive("timeout", self.timeout, "s");
        }
    }

    fn ov(k: &str, v: &str) -> (String, String) {
        (k.to_owned(), v.to_owned())
    }

    #[test]
    fn node_section_use_sim_time_and_scenario_come_from_one_tree() {
        let (node, sim) = load_node_params::<Demo>(
            &[],
            &[ov("node.timeout", "0.25"), ov("use_sim_time", "true"), ov("seed", "42")],
            "/simulator",
        )
        .unwrap();
        assert_eq!(node.node.timeout, 0.25);
        assert!(node.use_sim_time);
        assert_eq!(sim.seed, 42);
    }

    #[test]
    fn errors_keep_their_dotted_keys() {
        let e = load_node_params::<Demo>(&[], &[ov("node.timeout", "-1")], "/n").unwrap_err().to_string();
        assert!(e.contains("node.timeout"), "{e}");
        let e = load_node_params::<Demo>(&[], &[ov("node.timout", "1")], "/n").unwrap_err().to_string();
        assert!(e.contains("timout"), "{e}");
        let e = load_node_params::<Demo>(&[], &[ov("traffic.arrival_rate", "fast")], "/n").unwrap_err().to_string();
        assert!(e.contains("traffic.arrival_rate"), "{e}");
        let e = load_node_params::<Demo>(&[], &[ov("sede", "1")], "/n").unwrap_err().to_string();
        assert!(e.contains("sede"), "{e}");
    }
}
