//! Reward functions, chosen by name. `paper` is the paper's:
//! r = 500·1[goal] − 100·1[collision] − 500·1[crash] + |v| + |ω| + v·cos θ.
//! Its shaping pays up to ≈ 5.6 per step, so 500 steps of circling out-earn the goal.
//! `progress` (the default, chosen by measurement: docs/experiments/README.md) replaces the
//! shaping with the decrease of goal distance, which telescopes over an episode (a
//! closed loop earns nothing), a small per-step cost, and terminal terms scaled to it:
//! r = 10·1[goal] − 3·1[collision] − 5·1[crash] + 10·(d_{t−1} − d_t) − 0.05
//! (collision −3 rather than −1: fewer collisions on the validation slice, docs/experiments/README.md).
//! The terminal terms left unset take the chosen kind's values.

use serde::{Deserialize, Serialize};

/// Which reward to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardKind {
    /// The paper's terminal terms (500, −100, −500) plus |v| + |ω| + v·cos θ.
    Paper,
    /// Terminal terms (10, −3, −5) plus `progress_scale`·(d_{t−1} − d_t) − `time_penalty`.
    #[default]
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
    /// Which shaping (default `progress`).
    pub kind: RewardKind,
    /// Paid on reaching the goal (none: the kind's, 10 for `progress`, 500 for `paper`).
    pub goal: Option<f64>,
    /// Paid on every step whose move was blocked by an obstacle (none: −3 for
    /// `progress`, −100 for `paper`).
    pub collision: Option<f64>,
    /// Paid on the step that ends the episode as a crash, instead of `collision`
    /// (none: −5 for `progress`, −500 for `paper`).
    pub crash: Option<f64>,
    /// `progress` only: reward per metre of goal distance gained (default 10).
    pub progress_scale: f64,
    /// `progress` only: cost of every step (default 0.05).
    pub time_penalty: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            kind: RewardKind::Progress,
            goal: None,
            collision: None,
            crash: None,
            progress_scale: 10.0,
            time_penalty: 0.05,
        }
    }
}

impl RewardKind {
    /// The terminal terms (goal, collision, crash) this kind is defined with.
    pub fn terminal_terms(self) -> (f64, f64, f64) {
        match self {
            Self::Paper => (500.0, -100.0, -500.0),
            Self::Progress => (10.0, -3.0, -5.0),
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
    /// The paper's reward with its own terminal terms.
    pub fn paper() -> Self {
        Self {
            kind: RewardKind::Paper,
            ..Self::default()
        }
    }

    /// The terminal terms in force: those set, else the kind's.
    pub fn terminal_terms(&self) -> (f64, f64, f64) {
        let (g, c, x) = self.kind.terminal_terms();
        (
            self.goal.unwrap_or(g),
            self.collision.unwrap_or(c),
            self.crash.unwrap_or(x),
        )
    }

    pub fn reward(&self, e: &StepEvents) -> f64 {
        let shaping = match self.kind {
            // |v| + |ω| + v·cos θ
            RewardKind::Paper => e.v.abs() + e.omega.abs() + e.v * e.theta.cos(),
            // k·(d_{t−1} − d_t) − c
            RewardKind::Progress => {
                self.progress_scale * (e.distance_before - e.distance_after) - self.time_penalty
            }
        };
        let (goal, collision, crash) = self.terminal_terms();
        let terminal = if e.crashed {
            crash
        } else if e.collided {
            collision
        } else if e.reached_goal {
            goal
        } else {
            0.0
        };
        shaping + terminal
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terminal_terms_follow_the_kind_unless_set() {
        assert_eq!(RewardConfig::default().terminal_terms(), (10.0, -3.0, -5.0));
        assert_eq!(
            RewardConfig::paper().terminal_terms(),
            (500.0, -100.0, -500.0)
        );
        let custom = RewardConfig {
            crash: Some(-7.0),
            ..RewardConfig::paper()
        };
        assert_eq!(custom.terminal_terms(), (500.0, -100.0, -7.0));
        let toml_paper: RewardConfig = toml::from_str("kind = \"paper\"").unwrap();
        assert_eq!(toml_paper.terminal_terms(), (500.0, -100.0, -500.0));
        assert!(toml::from_str::<RewardConfig>("gaol = 3.0").is_err());
    }
}
