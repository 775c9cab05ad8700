//! deadend's shared core: the Ackermann simulator with its 360° LiDAR, the paper's 45-D
//! observation and rewards, and the generator of guaranteed-escapable dead ends with its
//! exports (JSON, SDF, SVG).
//!
//! The folders are the layers, each using only those above it:
//!
//! ```text
//! geometry, atomic_file, failpoint       plain helpers
//! config/ every role's settings (data)
//! sim/    the simulator                   world/  the dead ends (generator, exports)
//! policy  the actor network in pure Rust  pool, curriculum  what training draws and when
//! wire/   every message layout            net/    transports, replay client, /metrics,
//!                                                 checkpoint store, lifecycle lines
//! ```
//!
//! With the `net` feature it also carries the transports (iceoryx2, zenoh), the
//! learner's replay client and the `/metrics` server that every role shares; it never
//! carries learning code.

pub mod atomic_file;
pub mod config;
pub mod curriculum;
pub mod failpoint;
pub mod geometry;
pub mod net;
pub mod policy;
pub mod pool;
pub mod sim;
#[cfg(any(test, feature = "testkit"))]
pub mod testkit;
pub mod wire;
pub mod world;

pub use sim::env::{DeadEndEnv, EnvConfig, StepOutcome};

/// Logs of every deadend process: `tracing` to stderr, filtered by `RUST_LOG`
/// (default: info, zenoh's own chatter at warn), so stdout stays free for the JSON
/// `ready`/`stopped` lines and tables. Colours only on a terminal: a fleet's role
/// logs are files that people grep.
pub fn init_logging() {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,zenoh=warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
}
pub use geometry::{Pose, Vec2};
pub use sim::kinematics::{Command, RobotSpec};
pub use sim::observation::OBS_DIM;
pub use world::scenario::Scenario;
