//! deadend's shared core: the Ackermann simulator with its 360° LiDAR, the paper's 45-D
//! observation and rewards, and the generator of guaranteed-escapable dead ends with its
//! exports (JSON, SDF, SVG).
//!
//! One concept per module. With the `net` feature it also carries the transports
//! (iceoryx2, zenoh), the learner's replay client and the `/metrics` server that every
//! role shares; it never carries learning code.

pub mod atomic_file;
pub mod checkpoint_store;
pub mod config_file;
pub mod curriculum;
pub mod env;
pub mod export;
pub mod gaussian;
pub mod generator;
pub mod geometry;
pub mod kinematics;
pub mod lidar;
#[cfg(feature = "net")]
pub mod metrics_http;
pub mod observation;
pub mod obstacles;
pub mod pendulum;
pub mod policy;
pub mod pool;
#[cfg(feature = "net")]
pub mod replay_client;
pub mod replay_protocol;
pub mod reward;
pub mod scenario;
pub mod scenario_io;
pub mod seeds;
#[cfg(feature = "net")]
pub mod transport;
pub mod vec_env;
pub mod verify;
pub mod wire;
pub mod world_cli;

pub use env::{DeadEndEnv, EnvConfig, StepOutcome};

/// Logs of every deadend process: `tracing` to stderr, filtered by `RUST_LOG`
/// (default: info, zenoh's own chatter at warn), so stdout stays free for the JSON
/// `ready`/`stopped` lines and tables.
pub fn init_logging() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,zenoh=warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
}
pub use geometry::{Pose, Vec2};
pub use kinematics::{Command, RobotSpec};
pub use observation::OBS_DIM;
pub use scenario::Scenario;
