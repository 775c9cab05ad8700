//! The `zenoh` backend: one zenoh session per process, TCP links to the endpoints named
//! in the config, multicast scouting off. Publishers drop under congestion instead of
//! blocking. Subscribers queue up to `queue_depth` messages and then drop, never holding
//! the link back: one session carries every topic of a process over one link, so a
//! subscriber that blocked zenoh's receive task would starve the others (a shard whose
//! transitions queue filled while it waited for the learner's credits stopped hearing
//! the credits, and a 64-actor fleet stalled for good).

use super::{TransportError, ZenohConfig, ZenohMode};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, TryRecvError, sync_channel};
use std::time::Duration;
use zenoh::Wait;
use zenoh::handlers::{RingChannel, RingChannelHandler};
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;

fn err(what: &'static str) -> impl FnOnce(String) -> TransportError {
    move |detail| TransportError::Zenoh { what, detail }
}

/// The zenoh config for `cfg` in a fleet whose topics live under `namespace`, as
/// JSON5. Everything not named keeps zenoh's default, except that nothing is discovered
/// by multicast and nothing listens unless asked.
pub fn zenoh_config_json(cfg: &ZenohConfig, namespace: &str) -> String {
    let mode = match cfg.mode {
        ZenohMode::Peer => "peer",
        ZenohMode::Client => "client",
        ZenohMode::Router => "router",
    };
    let mut config = serde_json::json!({
        "mode": mode,
        "listen": { "endpoints": cfg.listen },
        "connect": { "endpoints": cfg.connect },
        "scouting": {
            "multicast": { "enabled": false },
            // Gossip only travels over links we opened, and advertises only our endpoints.
            "gossip": { "enabled": true },
        },
    });
    if let Some(tls) = &cfg.tls {
        let path = |p: &std::path::Path| p.to_string_lossy().into_owned();
        config["transport"] = serde_json::json!({ "link": {
            // Only TLS links: a peer that speaks plain TCP finds nothing to talk to.
            "protocols": ["tls"],
            "tls": {
                "root_ca_certificate": path(&tls.ca),
                "listen_certificate": path(&tls.certificate),
                "listen_private_key": path(&tls.private_key),
                "connect_certificate": path(&tls.certificate),
                "connect_private_key": path(&tls.private_key),
                "enable_mtls": true,
                // Fleet hosts connect by address; the authority and the common name
                // (the role, which access control reads) are what is checked.
                "verify_name_on_connect": false,
            },
        }});
    }
    if cfg.access_control {
        config["access_control"] = crate::net::access::access_control_json(namespace);
    }
    config.to_string()
}

pub(super) struct ZenohNode {
    session: zenoh::Session,
}

impl ZenohNode {
    pub(super) fn open(cfg: &ZenohConfig, namespace: &str) -> Result<Self, TransportError> {
        if cfg.access_control && (cfg.tls.is_none() || cfg.mode != ZenohMode::Router) {
            return Err(TransportError::Config(
                "zenoh access_control needs router mode and tls (it reads the roles from the peers' certificates)".into(),
            ));
        }
        if let Some(tls) = &cfg.tls {
            for (what, p) in [
                ("ca", &tls.ca),
                ("certificate", &tls.certificate),
                ("private_key", &tls.private_key),
            ] {
                if !p.is_file() {
                    return Err(TransportError::Config(format!(
                        "zenoh tls.{what}: {} is not a file (deploy/certs.sh makes them)",
                        p.display()
                    )));
                }
            }
            if let Some(e) = cfg
                .listen
                .iter()
                .chain(&cfg.connect)
                .find(|e| !e.starts_with("tls/"))
            {
                return Err(TransportError::Config(format!(
                    "zenoh endpoint {e:?}: with tls every endpoint is tls/HOST:PORT"
                )));
            }
        }
        if cfg.mode == ZenohMode::Client && cfg.connect.is_empty() {
            return Err(TransportError::Config(
                "zenoh client mode needs at least one `connect` endpoint".into(),
            ));
        }
        for e in cfg.listen.iter().chain(&cfg.connect) {
            if !e.contains('/') {
                return Err(TransportError::Config(format!(
                    "zenoh endpoint {e:?} must look like tcp/127.0.0.1:7447"
                )));
            }
        }
        let config = zenoh::Config::from_json5(&zenoh_config_json(cfg, namespace))
            .map_err(|e| err("config rejected")(e.to_string()))?;
        let session = zenoh::open(config)
            .wait()
            .map_err(|e| err("session open failed")(e.to_string()))?;
        Ok(Self { session })
    }

    pub(super) fn publisher(&self, key: &str) -> Result<ZenohPublisher, TransportError> {
        let publisher = self
            .session
            .declare_publisher(key.to_string())
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| err("publisher declaration failed")(format!("{key}: {e}")))?;
        Ok(ZenohPublisher {
            publisher,
            buf: Vec::new(),
        })
    }

    /// A subscriber holding up to `queue_depth` messages. When full, a FIFO one drops
    /// the message arriving (counted in `overflowed`); a ring one (`newest_only`) drops
    /// its oldest, for topics where only the newest matters. Neither blocks zenoh's
    /// receive task, which the session's other subscribers share.
    pub(super) fn subscriber(
        &self,
        key: &str,
        queue_depth: usize,
        newest_only: bool,
    ) -> Result<ZenohSubscriber, TransportError> {
        let declared = self.session.declare_subscriber(key.to_string());
        let failed = |e: zenoh::Error| err("subscriber declaration failed")(format!("{key}: {e}"));
        Ok(if newest_only {
            ZenohSubscriber::Ring(
                declared
                    .with(RingChannel::new(queue_depth))
                    .wait()
                    .map_err(failed)?,
            )
        } else {
            // zenoh's own FifoChannel blocks its callback when full: hence this queue.
            let (tx, rx) = sync_channel(queue_depth);
            let overflowed = Arc::new(AtomicU64::new(0));
            let count = overflowed.clone();
            let subscriber = declared
                .callback(move |sample: Sample| {
                    if tx.try_send(sample).is_err() {
                        count.fetch_add(1, Ordering::Relaxed);
                    }
                })
                .wait()
                .map_err(failed)?;
            ZenohSubscriber::Fifo {
                _subscriber: subscriber,
                queue: rx,
                overflowed,
            }
        })
    }
}

/// A live queryable; dropping it stops answering.
pub(super) struct ZenohQueryServer {
    _queryable: zenoh::query::Queryable<()>,
}

/// Answers a query with bytes, or `None` for "not here".
pub(super) type QueryHandler = std::sync::Arc<dyn Fn(&str) -> Option<Vec<u8>> + Send + Sync>;

impl ZenohNode {
    /// Answers `get`s on `prefix/**`; the handler sees the key after `prefix/`.
    pub(super) fn serve(
        &self,
        prefix: &str,
        handler: QueryHandler,
    ) -> Result<ZenohQueryServer, TransportError> {
        let head = format!("{prefix}/");
        let queryable = self
            .session
            .declare_queryable(format!("{prefix}/**"))
            .callback(move |query| {
                let key = query.key_expr().clone();
                let rest = key.as_str().strip_prefix(&head).unwrap_or("");
                let _ = match handler(rest) {
                    Some(bytes) => query.reply(key.clone(), bytes).wait(),
                    None => query.reply_err(format!("nothing at {key}")).wait(),
                };
            })
            .wait()
            .map_err(|e| err("queryable declaration failed")(format!("{prefix}: {e}")))?;
        Ok(ZenohQueryServer {
            _queryable: queryable,
        })
    }

    /// The first reply to a `get` on `key` (`None`: an error reply, or none in time).
    pub(super) fn query(
        &self,
        key: &str,
        timeout: Duration,
    ) -> Result<Option<Vec<u8>>, TransportError> {
        let replies = self
            .session
            .get(key.to_string())
            .timeout(timeout)
            .wait()
            .map_err(|e| err("query failed")(format!("{key}: {e}")))?;
        if let Ok(reply) = replies.recv() {
            return Ok(reply
                .into_result()
                .ok()
                .map(|s| s.payload().to_bytes().into_owned()));
        }
        Ok(None)
    }
}

pub(super) struct ZenohPublisher {
    publisher: zenoh::pubsub::Publisher<'static>,
    buf: Vec<u8>,
}

impl ZenohPublisher {
    pub(super) fn has_receivers(&self) -> Result<bool, TransportError> {
        self.publisher
            .matching_status()
            .wait()
            .map(|m| m.matching())
            .map_err(|e| err("matching status failed")(e.to_string()))
    }

    pub(super) fn send_with(
        &mut self,
        len: usize,
        fill: impl FnOnce(&mut [u8]),
    ) -> Result<bool, TransportError> {
        self.buf.clear();
        self.buf.resize(len, 0);
        fill(&mut self.buf);
        // zenoh takes ownership of the buffer; the next message allocates a fresh one.
        let payload = std::mem::take(&mut self.buf);
        self.publisher
            .put(payload)
            .wait()
            .map_err(|e| err("put failed")(e.to_string()))?;
        Ok(true)
    }
}

pub(super) enum ZenohSubscriber {
    Fifo {
        _subscriber: zenoh::pubsub::Subscriber<()>,
        queue: Receiver<Sample>,
        overflowed: Arc<AtomicU64>,
    },
    Ring(zenoh::pubsub::Subscriber<RingChannelHandler<Sample>>),
}

impl ZenohSubscriber {
    /// Messages dropped on arrival because the queue was full (FIFO subscribers; a ring
    /// one overwrites its oldest and reports 0).
    pub(super) fn overflowed(&self) -> u64 {
        match self {
            Self::Fifo { overflowed, .. } => overflowed.load(Ordering::Relaxed),
            Self::Ring(_) => 0,
        }
    }

    pub(super) fn try_recv_with<R>(
        &mut self,
        f: impl FnOnce(&[u8]) -> R,
    ) -> Result<Option<R>, TransportError> {
        let got = match self {
            Self::Fifo { queue, .. } => match queue.try_recv() {
                Ok(s) => Some(s),
                Err(TryRecvError::Empty) => None,
                Err(TryRecvError::Disconnected) => return Err(closed()),
            },
            Self::Ring(s) => s
                .try_recv()
                .map_err(|e| err("receive failed")(e.to_string()))?,
        };
        Ok(got.map(|sample| f(&sample.payload().to_bytes())))
    }

    pub(super) fn recv_timeout_with<R>(
        &mut self,
        timeout: Duration,
        f: impl FnOnce(&[u8]) -> R,
    ) -> Result<Option<R>, TransportError> {
        let got = match self {
            Self::Fifo { queue, .. } => match queue.recv_timeout(timeout) {
                Ok(s) => Some(s),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => return Err(closed()),
            },
            Self::Ring(s) => s
                .recv_timeout(timeout)
                .map_err(|e| err("receive failed")(e.to_string()))?,
        };
        Ok(got.map(|sample| f(&sample.payload().to_bytes())))
    }
}

fn closed() -> TransportError {
    err("receive failed")("the subscriber's session is closed".into())
}
