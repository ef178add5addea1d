//! The XML documents of an SROS2-style keystore: the domain governance (what is protected and
//! how) and one enclave's permissions (what it may publish and subscribe to). Both follow the
//! OMG DDS Security 1.1 schemas that RustDDS's built-in access-control plugin parses; they are
//! signed with the permissions CA afterwards (see [`super::keystore`]).

use std::fmt::Write as _;

/// Highest ROS 2 domain id; the documents cover domains 0..=this.
const MAX_DOMAIN: u16 = crate::context::MAX_DOMAIN_ID;

/// The governance: only authenticated participants may join; discovery and liveliness are
/// encrypted, and every topic (`*`) has read and write access control with encrypted metadata
/// and payloads, as in sros2's default governance. Unlike sros2 (`SIGN`), whole RTPS messages
/// are encrypted too: RustDDS also announces each topic on the builtin `DCPSTopic`, which DDS
/// Security gives no secure counterpart, so with `SIGN` topic and type names would cross the
/// network in the clear.
pub fn governance_xml() -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>0</min><max>{MAX_DOMAIN}</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#
    )
}

/// What one enclave may do. DDS topic names (`rt/planner/control`) or DDS globs (`rt/*`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnclavePolicy {
    /// Topics the enclave may not publish on (checked before the allow rule).
    pub deny_publish: Vec<String>,
    /// Topics the enclave may not subscribe to.
    pub deny_subscribe: Vec<String>,
    /// Validity of the grant from its creation [days].
    pub validity_days: u32,
}

impl Default for EnclavePolicy {
    /// Everything allowed for ten years (the enclave certificate's validity too).
    fn default() -> Self {
        Self { deny_publish: Vec::new(), deny_subscribe: Vec::new(), validity_days: 3650 }
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn topics(kind: &str, list: &[String]) -> String {
    let mut s = format!("        <{kind}>\n          <topics>\n");
    for t in list {
        let _ = writeln!(s, "            <topic>{}</topic>", escape(t));
    }
    s + &format!("          </topics>\n        </{kind}>\n")
}

/// The permissions of the enclave whose certificate subject is `CN=<enclave>`: the deny rules
/// of `policy` first (DDS scans the rules in order, the first that matches decides), then
/// publish and subscribe on every topic, default DENY. `not_before_unix` [s since the Unix
/// epoch, UTC] starts the validity.
pub fn permissions_xml(enclave: &str, policy: &EnclavePolicy, not_before_unix: u64) -> String {
    let domains = format!("        <domains><id_range><min>0</min><max>{MAX_DOMAIN}</max></id_range></domains>\n");
    let mut deny = String::new();
    if !policy.deny_publish.is_empty() || !policy.deny_subscribe.is_empty() {
        deny += "      <deny_rule>\n";
        deny += &domains;
        if !policy.deny_publish.is_empty() {
            deny += &topics("publish", &policy.deny_publish);
        }
        if !policy.deny_subscribe.is_empty() {
            deny += &topics("subscribe", &policy.deny_subscribe);
        }
        deny += "      </deny_rule>\n";
    }
    let all = ["*".to_owned()];
    let not_after = not_before_unix + u64::from(policy.validity_days) * 86_400;
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{name}">
      <subject_name>CN={name}</subject_name>
      <validity>
        <not_before>{nb}</not_before>
        <not_after>{na}</not_after>
      </validity>
{deny}      <allow_rule>
{domains}{publish}{subscribe}      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#,
        name = escape(enclave),
        nb = xsd_date_time(not_before_unix),
        na = xsd_date_time(not_after),
        publish = topics("publish", &all),
        subscribe = topics("subscribe", &all),
    )
}

/// `YYYY-MM-DDThh:mm:ssZ` (XSD dateTime, UTC) of `unix` [s since the epoch].
pub fn xsd_date_time(unix: u64) -> String {
    // Out of chrono's range (after the year 262142) only for a clock gone wrong: the epoch.
    let date = i64::try_from(unix).ok().and_then(|s| chrono::DateTime::from_timestamp(s, 0)).unwrap_or_default();
    date.format("%Y-%m-%dT%H:%M:%SZ").to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_utc_xsd_date_times() {
        assert_eq!(xsd_date_time(0), "1970-01-01T00:00:00Z");
        assert_eq!(xsd_date_time(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(xsd_date_time(1_798_761_599), "2026-12-31T23:59:59Z");
    }

    #[test]
    fn deny_rules_come_before_the_allow_rule() {
        let p = EnclavePolicy { deny_publish: vec!["rt/planner/control".into()], ..Default::default() };
        let x = permissions_xml("/intruder", &p, 0);
        let deny = x.find("<deny_rule>").expect("a deny rule");
        let allow = x.find("<allow_rule>").expect("an allow rule");
        assert!(deny < allow, "{x}");
        assert!(x[deny..allow].contains("<publish>") && x[deny..allow].contains("<topic>rt/planner/control</topic>"));
        assert!(!x[deny..allow].contains("<subscribe>"), "subscribing stays allowed: {x}");
        assert!(x.contains("<subject_name>CN=/intruder</subject_name>"));
        assert!(x.contains("<not_after>1979-12-30T00:00:00Z</not_after>"), "3650 days: {x}");
        let open = permissions_xml("/sim", &EnclavePolicy::default(), 0);
        assert!(!open.contains("deny_rule"));
    }
}
