//! Reward functions, chosen by name. `paper` (the default) is the paper's:
//! r = 500·1[goal] − 100·1[collision] − 500·1[crash] + |v| + |ω| + v·cos θ.
//! Its shaping pays up to ≈ 5.6 per step, so 500 steps of circling out-earn the goal.
//! `progress` replaces the shaping with the decrease of goal distance, which telescopes
//! over an episode (a closed loop earns nothing) and a small per-step cost.

use serde::{Deserialize, Serialize};

/// Which reward to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardKind {
    /// The paper's terminal terms plus |v| + |ω| + v·cos θ.
    #[default]
    Paper,
    /// Terminal terms plus `progress_scale`·(d_{t−1} − d_t) − `time_penalty`.
    Progress,
}

impl std::str::FromStr for RewardKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(Self::Paper),
            "progress" => Ok(Self::Progress),
            other => Err(format!(
                "unknown reward `{other}` (expected paper or progress)"
            )),
        }
    }
}

/// Reward configuration; every value has the default shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Which shaping (default `paper`).
    pub kind: RewardKind,
    /// Paid on reaching the goal (default 500).
    pub goal: f64,
    /// Paid on every step whose move was blocked by an obstacle (default −100).
    pub collision: f64,
    /// Paid on the step that ends the episode as a crash, instead of `collision`
    /// (default −500).
    pub crash: f64,
    /// `progress` only: reward per metre of goal distance gained (default 10).
    pub progress_scale: f64,
    /// `progress` only: cost of every step (default 0.05).
    pub time_penalty: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            kind: RewardKind::Paper,
            goal: 500.0,
            collision: -100.0,
            crash: -500.0,
            progress_scale: 10.0,
            time_penalty: 0.05,
        }
    }
}

/// What happened in one step, as the reward sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepEvents {
    /// Commanded speed v and yaw rate ω of this step.
    pub v: f64,
    pub omega: f64,
    /// θ after the step (angle from heading to goal).
    pub theta: f64,
    /// Goal distance before and after the step.
    pub distance_before: f64,
    pub distance_after: f64,
    pub collided: bool,
    pub crashed: bool,
    pub reached_goal: bool,
}

impl RewardConfig {
    pub fn reward(&self, e: &StepEvents) -> f64 {
        let shaping = match self.kind {
            // |v| + |ω| + v·cos θ
            RewardKind::Paper => e.v.abs() + e.omega.abs() + e.v * e.theta.cos(),
            // k·(d_{t−1} − d_t) − c
            RewardKind::Progress => {
                self.progress_scale * (e.distance_before - e.distance_after) - self.time_penalty
            }
        };
        let terminal = if e.crashed {
            self.crash
        } else if e.collided {
            self.collision
        } else if e.reached_goal {
            self.goal
        } else {
            0.0
        };
        shaping + terminal
    }
}
