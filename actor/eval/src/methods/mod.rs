//! The methods the evaluator compares. Each acts in the same simulator under the same
//! rules: it sees the LiDAR scan, its odometry (pose relative to the start), the goal
//! in the start frame and the paper's 45-D observation, and answers an action in
//! [−1, 1]² at 10 Hz. A method may keep memory across the steps of an episode.

pub mod ftg;
pub mod hybrid_astar;
pub mod learned;
#[cfg(feature = "onnx")]
pub mod onnx;
#[cfg(not(feature = "onnx"))]
#[path = "onnx_absent.rs"]
pub mod onnx;
pub mod seed_replay;
pub mod teb;

use deadend_common::OBS_DIM;
use deadend_common::geometry::{Pose, Vec2};
use deadend_common::world::scenario::Scenario;

/// What a method senses at one step.
#[derive(Debug, Clone, Copy)]
pub struct Sensing<'a> {
    /// Ranges, m, beam i at i·360°/n counter-clockwise from straight ahead (+∞: none).
    pub ranges: &'a [f32],
    /// Pose relative to the start pose (odometry).
    pub odom: Pose,
    /// The goal in the start frame.
    pub goal: Vec2,
    /// The paper's observation vector (what the learned policy sees).
    pub obs: &'a [f32; OBS_DIM],
    /// Steps taken so far in the episode.
    pub step: u32,
}

/// A policy or planner under evaluation.
pub trait Method: Send {
    /// Starts an episode on `scenario`. Only seed replay may read its controls; the
    /// oracle-map planner its obstacles; every other method ignores it.
    fn reset(&mut self, scenario: &Scenario);
    /// The action (v̂, δ̂) for this step.
    fn act(&mut self, s: &Sensing) -> [f32; 2];
}

/// Nav2's back-up recovery for the planners: a moving command after which the pose did
/// not change hit something (the simulator refuses a colliding step), so the robot
/// backs away the other way, straight, for a few steps before planning afresh.
#[derive(Debug, Clone, Default)]
pub struct CollisionRecovery {
    steps: u32,
    last: Option<(Pose, [f32; 2])>,
    left: u32,
    command: [f32; 2],
}

impl CollisionRecovery {
    /// Backs away for `steps` steps after each collision.
    pub fn new(steps: u32) -> Self {
        Self {
            steps,
            ..Self::default()
        }
    }

    pub fn reset(&mut self) {
        *self = Self::new(self.steps);
    }

    /// Looks at the new pose; true when a collision just started a recovery (the
    /// caller then drops its plan).
    pub fn observe(&mut self, odom: &Pose) -> bool {
        let Some((pose, cmd)) = self.last else {
            return false;
        };
        let moved = (pose.position() - odom.position()).norm() > 1e-9
            || (pose.theta - odom.theta).abs() > 1e-9;
        if !moved && cmd[0] != 0.0 && self.left == 0 && self.steps > 0 {
            self.left = self.steps;
            self.command = [-cmd[0].signum() * 0.3, 0.0];
            return true;
        }
        false
    }

    /// The recovery command while one runs.
    pub fn command(&mut self) -> Option<[f32; 2]> {
        (self.left > 0).then(|| {
            self.left -= 1;
            self.command
        })
    }

    /// Records the command sent at `odom`.
    pub fn sent(&mut self, odom: Pose, action: [f32; 2]) {
        self.last = Some((odom, action));
    }
}

/// `p` (world frame) in the frame of `origin`.
pub fn relative_pose(origin: &Pose, p: &Pose) -> Pose {
    let d = (p.position() - origin.position()).rotate(-origin.theta);
    Pose {
        x: d.x,
        y: d.y,
        theta: deadend_common::geometry::wrap_angle(p.theta - origin.theta),
    }
}

/// `p` (world frame) in the frame of `origin`.
pub fn relative_point(origin: &Pose, p: Vec2) -> Vec2 {
    (p - origin.position()).rotate(-origin.theta)
}
