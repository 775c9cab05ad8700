//! Transport settings, shared by every role: which backend, the topic namespace, the
//! message limits and the zenoh endpoints (`net::transport` opens them).

use serde::{Deserialize, Serialize};

/// Which transport carries the messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// iceoryx2 shared memory between processes of one host (the default).
    #[default]
    Ipc,
    /// zenoh over TCP, for processes on several hosts.
    Zenoh,
}

/// zenoh's role for this process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ZenohMode {
    /// Talks directly to the peers it connects to or that connect to it (the default).
    #[default]
    Peer,
    /// Talks through the router or peer named in `connect`.
    Client,
    /// Routes between every session connected to it, whatever host each is on: the
    /// hub of a fleet across hosts (`deadend-router`).
    Router,
}

/// zenoh settings. Multicast scouting is always off: peers are found only through the
/// endpoints named here.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZenohConfig {
    /// `peer` or `client` (peer).
    pub mode: ZenohMode,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447` (none: this process only
    /// connects out and opens no port).
    pub listen: Vec<String>,
    /// Endpoints to connect to, e.g. a shard's `tcp/127.0.0.1:7447` (none).
    pub connect: Vec<String>,
    /// Mutual TLS (none: plain TCP). With it the endpoints are `tls/HOST:PORT`; this
    /// process shows its certificate to every peer and accepts only peers whose
    /// certificate the same authority signed (`deploy/certs.sh` makes them).
    pub tls: Option<ZenohTls>,
    /// Router mode only: enforce each role's rights by the common name of its TLS
    /// certificate (false). What each role may publish and receive is listed in
    /// docs/hosts.md ("Access"); anything else is refused, anyone else has no rights.
    /// Needs `tls`.
    pub access_control: bool,
}

/// The files of this process's mutual TLS, as PEM.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohTls {
    /// The certificate authority that signs every certificate of the fleet.
    pub ca: std::path::PathBuf,
    /// This process's certificate; its common name is its role (`actor`, `shard`, ...).
    pub certificate: std::path::PathBuf,
    /// That certificate's private key (PKCS#8).
    pub private_key: std::path::PathBuf,
}

impl ZenohTls {
    /// The files `deploy/certs.sh DIR` writes for `role`.
    pub fn in_dir(dir: &std::path::Path, role: &str) -> Self {
        Self {
            ca: dir.join("ca.pem"),
            certificate: dir.join(format!("{role}.pem")),
            private_key: dir.join(format!("{role}.key")),
        }
    }
}

/// Transport settings, shared by every role; every default is the value shown.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TransportConfig {
    /// `ipc` or `zenoh` (ipc).
    pub backend: Backend,
    /// Prefix of every topic, so that several runs can share a host ("deadend").
    pub namespace: String,
    /// Largest message on the data topics, in bytes (1 MiB: a batch of 2,500
    /// transitions). iceoryx2 sizes its shared memory from it.
    pub max_message_bytes: usize,
    /// Messages a subscriber holds before newer ones are dropped (64).
    pub queue_depth: usize,
    pub zenoh: ZenohConfig,
}

impl Default for TransportConfig {
    fn default() -> Self {
        Self {
            backend: Backend::Ipc,
            namespace: "deadend".into(),
            max_message_bytes: 1 << 20,
            queue_depth: 64,
            zenoh: ZenohConfig::default(),
        }
    }
}

/// The transport's command-line flags, shared by every role binary (`#[command(flatten)]`
/// and `#[serde(flatten)]` in its clap struct); each sets the `transport.*` key named.
#[derive(Debug, Clone, Default, clap::Args, Serialize)]
pub struct TransportFlags {
    /// Transport: `ipc` (iceoryx2, this host) or `zenoh` (TCP).
    #[arg(long, value_enum)]
    #[serde(rename = "transport.backend")]
    pub backend: Option<Backend>,
    /// Topic prefix; the processes of one run share it, separate runs on one host differ.
    #[arg(long)]
    #[serde(rename = "transport.namespace")]
    pub namespace: Option<String>,
    /// zenoh mode (`peer` or `client`).
    #[arg(long, value_enum)]
    #[serde(rename = "transport.zenoh.mode")]
    pub zenoh_mode: Option<ZenohMode>,
    /// zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(long)]
    #[serde(
        rename = "transport.zenoh.listen",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub listen: Vec<String>,
    /// zenoh endpoint to connect to, e.g. a shard's tcp/127.0.0.1:7447 (repeatable).
    #[arg(long)]
    #[serde(
        rename = "transport.zenoh.connect",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub connect: Vec<String>,
}
