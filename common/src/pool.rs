//! How many training instances an actor holds and how fast it renews them: the
//! scenario variety a run trains on. Plain data, so the fleet can write it into an
//! actor's config without linking the actor.

use crate::world::scenario::Tier;
use serde::{Deserialize, Serialize};

/// Training scenarios: a pool of the current tier drawn from the training stream,
/// refreshed as the actor steps so it keeps seeing new dead ends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PoolConfig {
    /// Instances in the pool (128).
    pub size: usize,
    /// Env steps (summed over envs) between replacing the oldest instance with a new
    /// one (2,000; 0: never). At this spacing a 128-instance pool is renewed every
    /// 256,000 steps; the fleet summary's "scenario generation" column shows what the
    /// refreshes cost per env step.
    pub refresh_every_steps: u64,
    /// Fraction of the instances drawn from the tiers below the current one, uniformly
    /// among them (0.0: the current tier alone). A curriculum that goes past `hard`
    /// otherwise forgets the looser tiers (issue 13: the tight run scored 91 % on the
    /// default benchmark). Their episodes are reported at their own tier, so the
    /// curriculum's window at the current tier does not count them.
    pub review: f64,
    /// The tightest tier whose episodes run the randomised conditions of
    /// `[actors.env.conditions]`; instances of tighter tiers (reviewed or current) run
    /// the ideal robot (none: every tier). At 2–4 cm a side a real robot's errors are of
    /// the order of the clearance itself, and training the robot's randomisation there
    /// held the ideal robot back too (docs/experiments/2026-12-23-robot.md,
    /// `tight-robot-s0`); "hard" keeps the robot to the paper's tiers.
    pub conditions_last_tier: Option<Tier>,
}

impl PoolConfig {
    /// The share of the randomised conditions' ranges an instance of `tier` trains
    /// under: 1 up to [`Self::conditions_last_tier`], 0 (the ideal robot) past it.
    pub fn conditions_scale(&self, tier: Tier) -> f64 {
        match self.conditions_last_tier {
            Some(last) if tier > last => 0.0,
            _ => 1.0,
        }
    }
}

impl Default for PoolConfig {
    fn default() -> Self {
        Self {
            size: 128,
            refresh_every_steps: 2_000,
            review: 0.0,
            conditions_last_tier: None,
        }
    }
}
