//! From the validated `[zenoh]` section to a `zenoh::Config`, and the router's access-control
//! rules for a face.
//!
//! Fixed here, whatever the file says: multicast scouting is off (peers are the configured
//! endpoints and nothing else; a mine network is not a place for discovery), the link lease is
//! the configured one with four keep-alives per lease, a droppable sample waits up to 20 ms for
//! room before it is dropped, and a listener requires client certificates (mutual TLS).
//!
//! # Access control (router, default deny)
//!
//! For face `F`, each support PC `P` (certificate common name = PC name) may
//! - put its own `shieldpose/F/P/{attitude,alarm,stats}` and declare its liveliness token
//!   `shieldpose/F/P/alive`;
//! - subscribe to and receive `shieldpose/F/P/target`, its own targets, and nothing else.
//!
//! Each commander (the surface's identities) may read everything under `shieldpose/F/**`
//! (subscriptions, liveliness) and put targets `shieldpose/F/*/target`. Nobody else may do
//! anything: a peer without a certificate of the face's CA does not get past the TLS handshake,
//! and a PC's certificate cannot read another PC's data or command any support.

use crate::keys::{ROOT, Stream};
use serde_json::{Value, json};
use shieldpose_config::zenoh::{Access, ZenohSection};

/// Zenoh's configuration for `section`, with access control for face `face` when the section
/// has an `[zenoh.access]` table.
///
/// # Errors
/// Zenoh's message when it refuses the generated configuration (a bug or an unusable path).
pub fn zenoh_config(section: &ZenohSection, face: &str) -> Result<zenoh::Config, String> {
    let json = config_json(section, face);
    zenoh::Config::from_json5(&json.to_string()).map_err(|e| format!("zenoh configuration: {e}"))
}

/// The JSON of [`zenoh_config`] (exposed for tests and for `--print-zenoh-config`).
pub fn config_json(section: &ZenohSection, face: &str) -> Value {
    let mut link = json!({ "tx": {
        "lease": section.lease_ms,
        "keep_alive": 4,
        // A droppable sample (an attitude) waits up to 20 ms for a free batch before it is
        // dropped (Zenoh's default: 1 ms). At 10 Hz that is a fifth of the period: a real
        // congestion still drops, a tx task that was not scheduled for a millisecond on a busy
        // support PC does not (the face benchmark lost 1 of 600 attitudes with the default).
        "queue": { "congestion_control": { "drop": { "wait_before_drop": 20_000 } } },
    } });
    if let Some(tls) = &section.tls {
        link["tls"] = json!({
            "root_ca_certificate": tls.ca,
            "listen_certificate": tls.cert,
            "listen_private_key": tls.key,
            "connect_certificate": tls.cert,
            "connect_private_key": tls.key,
            "enable_mtls": true,
            "verify_name_on_connect": true,
        });
    }
    let mut config = json!({
        "mode": section.mode.as_str(),
        "connect": {
            "endpoints": section.connect,
            // A client's open fails when no endpoint answers; the caller retries (`open_retrying`
            // in the bridge). Once connected, Zenoh reconnects by itself.
            "timeout_ms": 0,
            "exit_on_failure": false,
            "retry": { "period_init_ms": 500, "period_max_ms": 4000, "period_increase_factor": 2 },
        },
        "listen": { "endpoints": section.listen },
        "scouting": { "multicast": { "enabled": false } },
        "transport": { "link": link },
    });
    if let Some(access) = &section.access {
        config["access_control"] = access_control(face, access);
    }
    config
}

/// The access-control table for face `face` (module docs).
pub fn access_control(face: &str, access: &Access) -> Value {
    let pub_streams = [Stream::Attitude, Stream::Alarm, Stream::Stats];
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for pc in &access.pcs {
        let own = |s: Stream| format!("{ROOT}/{face}/{pc}/{s}");
        rules.push(json!({
            "id": format!("{pc}-publishes"),
            "messages": ["put", "delete"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": pub_streams.map(own),
        }));
        rules.push(json!({
            "id": format!("{pc}-alive"),
            "messages": ["liveliness_token"],
            "flows": ["ingress", "egress"],
            "permission": "allow",
            "key_exprs": [own(Stream::Alive)],
        }));
        rules.push(json!({
            "id": format!("{pc}-targets"),
            "messages": ["declare_subscriber", "put"],
            "flows": ["ingress", "egress"],
            "permission": "allow",
            "key_exprs": [own(Stream::Target)],
        }));
        // The surface's subscriptions are announced to the publishers (so that they send at all);
        // the announcement carries the subscriber's key expression, not data.
        rules.push(json!({
            "id": format!("{pc}-sees-subscribers"),
            "messages": ["declare_subscriber"],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": [format!("{ROOT}/{face}/**")],
        }));
        subjects.push(json!({ "id": format!("pc-{pc}"), "cert_common_names": [pc] }));
        policies.push(json!({
            "id": format!("policy-{pc}"),
            "rules": [format!("{pc}-publishes"), format!("{pc}-alive"), format!("{pc}-targets"), format!("{pc}-sees-subscribers")],
            "subjects": [format!("pc-{pc}")],
        }));
    }
    if !access.commanders.is_empty() {
        rules.push(json!({
            "id": "commanders-read",
            "messages": ["put", "delete", "declare_subscriber", "liveliness_token", "declare_liveliness_subscriber", "liveliness_query", "query", "reply"],
            "flows": ["ingress", "egress"],
            "permission": "allow",
            "key_exprs": [format!("{ROOT}/{face}/**")],
        }));
        subjects.push(json!({ "id": "commanders", "cert_common_names": access.commanders }));
        policies.push(json!({ "id": "policy-commanders", "rules": ["commanders-read"], "subjects": ["commanders"] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use shieldpose_config::zenoh::{TlsFiles, ZenohMode};

    fn router() -> ZenohSection {
        ZenohSection {
            mode: ZenohMode::Router,
            connect: vec![],
            listen: vec!["quic/127.0.0.1:7447".into()],
            lease_ms: 1000,
            tls: Some(TlsFiles { ca: "ca.pem".into(), cert: "s.pem".into(), key: "s.key".into() }),
            access: Some(Access { commanders: vec!["surface".into()], pcs: vec!["pc1".into(), "pc2".into()] }),
        }
    }

    #[test]
    fn zenoh_accepts_the_generated_router_and_client_configs() {
        zenoh_config(&router(), "panel1").unwrap();
        let client = ZenohSection {
            mode: ZenohMode::Client,
            connect: vec!["tcp/127.0.0.1:7447".into()],
            listen: vec![],
            lease_ms: 500,
            tls: None,
            access: None,
        };
        zenoh_config(&client, "panel1").unwrap();
    }

    #[test]
    fn a_pc_may_publish_only_its_own_streams() {
        let acl = access_control("panel1", router().access.as_ref().unwrap());
        let rule = acl["rules"].as_array().unwrap().iter().find(|r| r["id"] == "pc1-publishes").unwrap();
        assert_eq!(
            rule["key_exprs"],
            json!(["shieldpose/panel1/pc1/attitude", "shieldpose/panel1/pc1/alarm", "shieldpose/panel1/pc1/stats"])
        );
        assert_eq!(acl["default_permission"], "deny");
        // No rule lets a PC put a target (only receive its own).
        for r in acl["rules"].as_array().unwrap() {
            let id = r["id"].as_str().unwrap();
            if id.starts_with("pc") && r["flows"].as_array().unwrap().contains(&json!("ingress")) {
                for k in r["key_exprs"].as_array().unwrap() {
                    let k = k.as_str().unwrap();
                    assert!(!k.ends_with("/target") || id.ends_with("-targets"), "{id}: {k}");
                }
            }
        }
    }
}
