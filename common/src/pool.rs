//! How many training instances an actor holds and how fast it renews them: the
//! scenario variety a run trains on. Plain data, so the fleet can write it into an
//! actor's config without linking the actor.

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
}

impl Default for PoolConfig {
    fn default() -> Self {
        Self {
            size: 128,
            refresh_every_steps: 2_000,
            review: 0.0,
        }
    }
}
