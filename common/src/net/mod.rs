//! What every role shares on the network side: the transports (iceoryx2 on one host,
//! zenoh across hosts), the learner's replay client, the `/metrics` server, the
//! checkpoint store, the lifecycle lines a supervisor reads and the rate limit on
//! logging a peer's repeated faults. The transports, the client and the server need
//! the `net` feature.

#[cfg(feature = "net")]
pub mod access;
pub mod checkpoint_retention;
pub mod checkpoint_store;
pub mod lifecycle;
pub mod log_every;
#[cfg(feature = "net")]
pub mod metrics;
#[cfg(feature = "net")]
pub mod metrics_http;
#[cfg(feature = "net")]
pub mod replay_client;
#[cfg(feature = "net")]
pub mod router;
#[cfg(feature = "net")]
pub mod transport;
