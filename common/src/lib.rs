//! deadend's shared core: the Ackermann simulator with its 360° LiDAR, the paper's 45-D
//! observation and rewards, and the generator of guaranteed-escapable dead ends with its
//! exports (JSON, SDF, SVG).
//!
//! One concept per module; the crate carries no learning or transport code.

pub mod atomic_file;
pub mod env;
pub mod export;
pub mod gaussian;
pub mod generator;
pub mod geometry;
pub mod kinematics;
pub mod lidar;
pub mod observation;
pub mod obstacles;
pub mod reward;
pub mod scenario;
pub mod scenario_io;
pub mod seeds;
pub mod vec_env;
pub mod verify;
pub mod wire;
pub mod world_cli;

pub use env::{DeadEndEnv, EnvConfig, StepOutcome};
pub use geometry::{Pose, Vec2};
pub use kinematics::{Command, RobotSpec};
pub use observation::OBS_DIM;
pub use scenario::Scenario;
