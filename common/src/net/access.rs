//! Who may do what over zenoh (issue 15, "Access"): with mutual TLS every process shows
//! a certificate whose common name is its role, and the router, through which all
//! traffic of a fleet across hosts passes, enforces this table with zenoh's access
//! control. Everything not listed is refused, and a peer without a certificate from
//! the fleet's authority cannot connect at all.
//!
//! | role (common name) | publishes | receives | queries / serves |
//! |---|---|---|---|
//! | `actor` | transitions/I, episodes | weights, acks/I, curriculum | |
//! | `shard` | samples/I, acks/I | transitions/I, credits/I, priorities/I | |
//! | `learner` | weights, credits/I, priorities/I | samples/I, scores | serves checkpoints/** |
//! | `evaluator` | scores | | queries checkpoints/** |
//! | `coordinator` | curriculum | episodes | |
//!
//! So an actor's certificate cannot publish weights or priorities, and a shard's cannot
//! take the learner's place.

/// One role's rights, as key expressions under the namespace.
pub struct RoleRights {
    pub role: &'static str,
    pub publishes: &'static [&'static str],
    pub receives: &'static [&'static str],
    pub queries: &'static [&'static str],
    pub serves: &'static [&'static str],
}

pub const RIGHTS: &[RoleRights] = &[
    RoleRights {
        role: "actor",
        publishes: &["transitions/*", "episodes"],
        receives: &["weights", "acks/*", "curriculum"],
        queries: &[],
        serves: &[],
    },
    RoleRights {
        role: "shard",
        publishes: &["samples/*", "acks/*"],
        receives: &["transitions/*", "credits/*", "priorities/*"],
        queries: &[],
        serves: &[],
    },
    RoleRights {
        role: "learner",
        publishes: &["weights", "credits/*", "priorities/*"],
        receives: &["samples/*", "scores"],
        queries: &[],
        serves: &["checkpoints", "checkpoints/**"],
    },
    RoleRights {
        role: "evaluator",
        publishes: &["scores"],
        receives: &[],
        queries: &["checkpoints", "checkpoints/**"],
        serves: &[],
    },
    RoleRights {
        role: "coordinator",
        publishes: &["curriculum"],
        receives: &["episodes"],
        queries: &[],
        serves: &[],
    },
];

/// zenoh's `access_control` section for a router of the fleet whose topics live under
/// `namespace`: default deny, and per role the messages its rights need, in the
/// direction seen from the router (what the role sends in is ingress, what the router
/// hands it is egress).
pub fn access_control_json(namespace: &str) -> serde_json::Value {
    let keys =
        |rel: &[&str]| -> Vec<String> { rel.iter().map(|k| format!("{namespace}/{k}")).collect() };
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for r in RIGHTS {
        let mut ids = Vec::new();
        let mut rule = |what: &str, messages: &[&str], flow: &str, rel: &[&str]| {
            if rel.is_empty() {
                return;
            }
            let id = format!("{}-{what}-{flow}", r.role);
            rules.push(serde_json::json!({
                "id": id,
                "messages": messages,
                "flows": [flow],
                "permission": "allow",
                "key_exprs": keys(rel),
            }));
            ids.push(id);
        };
        rule("publish", &["put", "delete"], "ingress", r.publishes);
        // A publisher sends only once it has heard of a matching subscriber, so the
        // router may tell it of those.
        rule("audience", &["declare_subscriber"], "egress", r.publishes);
        rule("subscribe", &["declare_subscriber"], "ingress", r.receives);
        rule("receive", &["put", "delete"], "egress", r.receives);
        rule("query", &["query"], "ingress", r.queries);
        rule("servers", &["declare_queryable"], "egress", r.queries);
        rule("answers", &["reply"], "egress", r.queries);
        rule(
            "serve",
            &["declare_queryable", "reply"],
            "ingress",
            r.serves,
        );
        rule("asked", &["query"], "egress", r.serves);
        subjects.push(serde_json::json!({
            "id": r.role,
            "cert_common_names": [r.role],
        }));
        policies.push(serde_json::json!({
            "id": format!("{}-policy", r.role),
            "rules": ids,
            "subjects": [r.role],
        }));
    }
    serde_json::json!({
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

    #[test]
    fn zenoh_accepts_the_rules_and_actors_may_not_publish_weights() {
        let acl = access_control_json("run7");
        let config = serde_json::json!({
            "mode": "router",
            "scouting": {"multicast": {"enabled": false}},
            "access_control": acl,
        });
        zenoh::Config::from_json5(&config.to_string()).expect("zenoh parses the rules");
        let rules = acl["rules"].as_array().unwrap();
        let actor_puts: Vec<&str> = rules
            .iter()
            .filter(|r| r["id"] == "actor-publish-ingress")
            .flat_map(|r| r["key_exprs"].as_array().unwrap())
            .map(|k| k.as_str().unwrap())
            .collect();
        assert_eq!(actor_puts, ["run7/transitions/*", "run7/episodes"]);
        assert!(
            rules
                .iter()
                .filter(|r| r["id"].as_str().unwrap().starts_with("actor-")
                    && r["flows"][0] == "ingress"
                    && r["messages"].as_array().unwrap().iter().any(|m| m == "put"))
                .all(|r| !r["key_exprs"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|k| k == "run7/weights" || k == "run7/priorities/*")),
            "an actor may not send weights or priorities"
        );
    }
}
