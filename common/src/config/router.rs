//! The zenoh router's settings (`deadend-router --config`): where it listens and serves
//! `/metrics`. A fleet across hosts runs one; every role there connects to it.

use super::transport::ZenohTls;
use super::{ConfigError, DEFAULT_METRICS_ADDR};
use serde::{Deserialize, Serialize};

/// Everything the router process needs; every default is the value shown.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RouterConfig {
    /// zenoh endpoints to listen on, e.g. `tcp/10.0.0.1:7447` (`tcp/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// `/metrics` address ("127.0.0.1:0").
    pub metrics_addr: String,
    /// The fleet's topic prefix ("deadend"), which its access rules name.
    pub namespace: String,
    /// Mutual TLS (none: plain TCP). With it the router listens on `tls/` endpoints,
    /// accepts only peers whose certificate the fleet's authority signed, and lets each
    /// role, read from its certificate's common name, publish and receive only its own
    /// topics (`deadend_common::net::access`, docs/results.md "Access").
    pub tls: Option<ZenohTls>,
}

impl Default for RouterConfig {
    fn default() -> Self {
        Self {
            listen: vec!["tcp/127.0.0.1:7447".into()],
            metrics_addr: DEFAULT_METRICS_ADDR.into(),
            namespace: "deadend".into(),
            tls: None,
        }
    }
}

impl RouterConfig {
    /// Refuses settings the router cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.listen.is_empty() {
            return Err(ConfigError::new(
                "router",
                "listen needs at least one endpoint, e.g. tcp/127.0.0.1:7447",
            ));
        }
        Ok(())
    }
}

/// The router's command-line flags (over `--config FILE`, over the defaults).
#[derive(Debug, Clone, Default, clap::Parser, Serialize)]
#[command(
    name = "deadend-router",
    about = "The zenoh router of a fleet across hosts: every role connects to it, and it \
             routes every topic to every subscriber whatever host it is on. Multicast \
             scouting is off; peers find it only by the endpoint they are given."
)]
pub struct RouterFlags {
    /// TOML file with the router's settings (`listen`, `metrics_addr`).
    #[arg(long)]
    #[serde(skip)]
    pub config: Option<std::path::PathBuf>,
    /// Endpoint to listen on, e.g. tcp/10.0.0.1:7447 (repeatable; default
    /// tcp/127.0.0.1:7447).
    #[arg(long)]
    #[serde(rename = "listen", skip_serializing_if = "Vec::is_empty")]
    pub listen: Vec<String>,
    /// Address of the Prometheus /metrics endpoint (default 127.0.0.1:0: loopback, a
    /// free port, announced on the ready line).
    #[arg(long)]
    #[serde(rename = "metrics_addr", skip_serializing_if = "Option::is_none")]
    pub metrics_addr: Option<String>,
}
