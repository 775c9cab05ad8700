//! A fleet across hosts (`[network]` in the fleet file, docs/hosts.md): which host runs
//! which roles, and the zenoh router every role connects to. `deadend-fleet --host NAME`
//! starts that host's part; one command per host brings the fleet up.
//!
//! ```toml
//! namespace = "fleet-a"                 # required: every host must use the same
//! [network]
//! router = "tcp/10.77.0.1:7447"         # where deadend-router listens
//! [[network.hosts]]
//! name = "trainer"
//! address = "10.77.0.1"                 # metrics bind here (default 127.0.0.1)
//! roles = ["router", "shards", "learner"]
//! [[network.hosts]]
//! name = "actors-1"
//! actors = [0, 1]
//! ```

use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// A role a host can run besides actors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HostRole {
    /// `deadend-router`, listening on `network.router`.
    Router,
    /// Every replay shard.
    Shards,
    /// The learner, with the curriculum coordinator and the run's budget.
    Learner,
    /// The evaluator: it pulls each new checkpoint from the learner over zenoh.
    Evaluator,
}

/// One host of the fleet.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Host {
    /// The name `deadend-fleet --host` takes.
    pub name: String,
    /// The address this host's processes bind `/metrics` to, for a Prometheus on
    /// another host (none: 127.0.0.1, this host only).
    #[serde(default)]
    pub address: Option<String>,
    /// Roles besides actors (none).
    #[serde(default)]
    pub roles: BTreeSet<HostRole>,
    /// Actor ids this host runs, each in 0..actors.count (none).
    #[serde(default)]
    pub actors: Vec<u32>,
}

impl Host {
    pub fn runs(&self, role: HostRole) -> bool {
        self.roles.contains(&role)
    }

    /// Where this host's processes serve `/metrics` (a free port on its address).
    pub fn metrics_addr(&self) -> String {
        format!("{}:0", self.address.as_deref().unwrap_or("127.0.0.1"))
    }
}

/// The hosts and the router (`[network]`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    /// The router's endpoint, e.g. `tcp/10.77.0.1:7447`: it listens there, every other
    /// process connects there (zenoh client mode, multicast scouting off).
    pub router: String,
    pub hosts: Vec<Host>,
    /// Folder of `deploy/certs.sh`'s files (none: plain TCP). With it every link is
    /// mutual TLS, each process shows its role's certificate, and the router lets each
    /// role publish and receive only its own topics (docs/results.md "Access"); `router` is then
    /// a `tls/HOST:PORT` endpoint.
    #[serde(default)]
    pub certificates: Option<std::path::PathBuf>,
}

/// Why a `[network]` section cannot work.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid [network]: {0}")]
pub struct NetworkError(pub String);

impl NetworkConfig {
    /// Every role on exactly one host (the evaluator on at most one), every actor id of
    /// 0..`actors` on exactly one, host names unique, the router a `tcp/` endpoint.
    pub fn validate(&self, actors: u32, evaluator: bool) -> Result<(), NetworkError> {
        let bad = |m: String| Err(NetworkError(m));
        let scheme = if self.certificates.is_some() {
            "tls"
        } else {
            "tcp"
        };
        if !self.router.starts_with(&format!("{scheme}/")) || !self.router[4..].contains(':') {
            return bad(format!(
                "router {:?} must be a {scheme} endpoint like {scheme}/10.0.0.1:7447{}",
                self.router,
                if scheme == "tls" {
                    " (certificates are set)"
                } else {
                    " (tls/ needs certificates)"
                }
            ));
        }
        let mut names = BTreeSet::new();
        for h in &self.hosts {
            if h.name.is_empty() || !names.insert(h.name.as_str()) {
                return bad(format!("host name {:?} is empty or repeated", h.name));
            }
        }
        for role in [
            HostRole::Router,
            HostRole::Shards,
            HostRole::Learner,
            HostRole::Evaluator,
        ] {
            let n = self.hosts.iter().filter(|h| h.runs(role)).count();
            let wanted = match role {
                HostRole::Evaluator if !evaluator => 0..=0,
                HostRole::Evaluator => 0..=1,
                _ => 1..=1,
            };
            if !wanted.contains(&n) {
                return bad(format!(
                    "{} hosts run the {role:?} role; it needs {}",
                    n,
                    if *wanted.end() == 0 {
                        "none (the evaluator is disabled)".to_string()
                    } else if *wanted.start() == 0 {
                        "at most one".to_string()
                    } else {
                        "exactly one".to_string()
                    }
                ));
            }
        }
        for id in 0..actors {
            let n = self.hosts.iter().filter(|h| h.actors.contains(&id)).count();
            if n != 1 {
                return bad(format!("actor {id} is on {n} hosts; it needs exactly one"));
            }
        }
        if let Some(h) = self
            .hosts
            .iter()
            .find(|h| h.actors.iter().any(|&a| a >= actors))
        {
            return bad(format!(
                "host {} names an actor id ≥ actors.count ({actors})",
                h.name
            ));
        }
        Ok(())
    }

    pub fn host(&self, name: &str) -> Result<&Host, NetworkError> {
        self.hosts.iter().find(|h| h.name == name).ok_or_else(|| {
            NetworkError(format!(
                "no host {name:?}; the file names {}",
                self.hosts
                    .iter()
                    .map(|h| h.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three_hosts() -> NetworkConfig {
        toml::from_str(
            r#"
            router = "tcp/10.77.0.1:7447"
            [[hosts]]
            name = "trainer"
            address = "10.77.0.1"
            roles = ["router", "shards", "learner"]
            [[hosts]]
            name = "actors"
            actors = [0, 1]
            [[hosts]]
            name = "eval"
            roles = ["evaluator"]
            "#,
        )
        .unwrap()
    }

    #[test]
    fn every_role_and_actor_on_one_host() {
        let n = three_hosts();
        n.validate(2, true).unwrap();
        assert_eq!(n.host("trainer").unwrap().metrics_addr(), "10.77.0.1:0");
        assert_eq!(n.host("actors").unwrap().metrics_addr(), "127.0.0.1:0");
        let e = n.host("nowhere").unwrap_err().to_string();
        assert!(e.contains("trainer, actors, eval"), "{e}");
        // Actor 2 on no host; the evaluator where it is disabled; two learners.
        assert!(n.validate(3, true).unwrap_err().0.contains("actor 2"));
        assert!(n.validate(2, false).unwrap_err().0.contains("Evaluator"));
        let mut two = n.clone();
        two.hosts[2].roles.insert(HostRole::Learner);
        assert!(two.validate(2, true).unwrap_err().0.contains("Learner"));
        let mut udp = n;
        udp.router = "udp/10.0.0.1:7447".into();
        assert!(udp.validate(2, true).unwrap_err().0.contains("tcp"));
        let typo: Result<NetworkConfig, _> =
            toml::from_str("router = \"tcp/a:1\"\n[[hosts]]\nname = \"x\"\nrole = []\n");
        assert!(typo.unwrap_err().to_string().contains("role"));
    }

    #[test]
    fn the_shipped_hosts_file_starts_on_each_of_its_hosts() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../hosts.toml");
        let mut cfg: crate::config::FleetConfig =
            deadend_common::config::file::load(Some(&path)).unwrap();
        for h in ["trainer", "actors-1", "eval"] {
            cfg.this_host = Some(h.into());
            cfg.validate().unwrap();
        }
        assert_eq!(cfg.actor_ids(), Vec::<u32>::new());
        assert!(cfg.runs(HostRole::Evaluator) && !cfg.runs(HostRole::Learner));
        // An env-step budget on the learner's host, whose actors run elsewhere, would
        // never end the run: refused there, by key; an actors' host may keep its own.
        cfg.budget.env_steps = Some(4_800_000);
        cfg.this_host = Some("trainer".into());
        let e = cfg.validate().unwrap_err().to_string();
        assert!(
            e.contains("budget.env_steps") && e.contains("trainer"),
            "{e}"
        );
        cfg.this_host = Some("actors-1".into());
        cfg.validate().unwrap();
        cfg.budget.env_steps = None;
        cfg.this_host = None;
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("--host"), "{e}");
        cfg.this_host = Some("nowhere".into());
        assert!(cfg.validate().unwrap_err().to_string().contains("nowhere"));
        cfg.namespace = None;
        cfg.this_host = Some("trainer".into());
        assert!(
            cfg.validate()
                .unwrap_err()
                .to_string()
                .contains("namespace")
        );
    }
}
