//! The simulator: Ackermann kinematics, obstacles and collisions, the 360° LiDAR, the
//! paper's 45-D observation and rewards, one dead-end episode ([`env`]) under a real
//! robot's [`conditions`] and [`actuator`]s, many stepped together ([`vec_env`]); the
//! Gaussian noise they draw; and Pendulum-v1, the learner's proof problem.

pub mod actuator;
pub mod conditions;
pub mod env;
pub mod gaussian;
pub mod kinematics;
pub mod lidar;
pub mod observation;
pub mod obstacles;
pub mod onboard;
pub mod pendulum;
pub mod privileged;
pub mod reward;
pub mod vec_env;
pub(crate) mod wall_faces;
