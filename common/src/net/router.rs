//! The `deadend-router` process: a zenoh session in router mode that every role of a
//! fleet across hosts connects to. zenoh peers do not forward for each other, so without
//! it a learner and an actor that both reach a shard never hear each other (issue 14's
//! probe: 0 weights crossed); a router routes every key to every subscriber.
//!
//! ```text
//!   host A: shards, learner ──┐
//!   host B: actors ───────────┼──▶ deadend-router (tcp/ADDR:7447)
//!   host C: evaluator ────────┘
//! ```

use crate::config::router::RouterConfig;
use crate::config::transport::{Backend, TransportConfig, ZenohConfig, ZenohMode};
use crate::net::lifecycle::{Event, announce};
use crate::net::metrics::RoleMetrics;
use crate::net::metrics_http::MetricsServer;
use crate::net::transport::Transport;
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouterReady {
    pub metrics: SocketAddr,
    /// The endpoints it listens on.
    pub listen: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouterStopped {
    pub seconds: f64,
}

pub type RouterEvent = Event<RouterReady, RouterStopped>;

/// Routes until `stop` is set; announces its ready and stopped lines on stdout.
pub fn run(cfg: RouterConfig, stop: Arc<AtomicBool>) -> anyhow::Result<RouterStopped> {
    cfg.validate()?;
    let t0 = Instant::now();
    let transport = Transport::open(&TransportConfig {
        backend: Backend::Zenoh,
        namespace: cfg.namespace.clone(),
        zenoh: ZenohConfig {
            mode: ZenohMode::Router,
            listen: cfg.listen.clone(),
            connect: Vec::new(),
            access_control: cfg.tls.is_some(),
            tls: cfg.tls.clone(),
        },
        ..TransportConfig::default()
    })?;
    let metrics = RoleMetrics::new("router", &[])?;
    let up = metrics.int_gauge(crate::net::metrics::names::router::UP)?;
    up.set(1);
    let server = MetricsServer::start(&cfg.metrics_addr, metrics.registry.clone())?;
    tracing::info!(listen = ?cfg.listen, metrics = %server.addr(), tls = cfg.tls.is_some(), access_control = cfg.tls.is_some(), "router up");
    announce(&RouterEvent::Ready(RouterReady {
        metrics: server.addr(),
        listen: cfg.listen.clone(),
    }));
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(50));
    }
    // Closing the session says goodbye on every link, one by one: with 128 actors on a
    // loaded host that took 2.6 s. The router keeps nothing, so it gives the close a
    // second and then exits anyway (the peers see their links drop either way).
    let closing = std::thread::spawn(move || drop(transport));
    let deadline = Instant::now() + Duration::from_secs(1);
    while !closing.is_finished() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    let stopped = RouterStopped {
        seconds: t0.elapsed().as_secs_f64(),
    };
    announce(&RouterEvent::Stopped(stopped.clone()));
    Ok(stopped)
}
