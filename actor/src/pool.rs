//! The actor's training scenarios: a pool of instances of the current tier drawn from
//! the training seed stream (never the benchmark's), each actor from its own range of
//! indices, with the oldest instance replaced by a fresh one every few episodes. A
//! `review` fraction of the draws comes from the tiers below the current one.

use deadend_common::pool::PoolConfig;
use deadend_common::sim::env::Task;
use deadend_common::sim::vec_env::mix;
use deadend_common::world::generator::{GeneratorConfig, generate_instance, instance_specs};
use deadend_common::world::scenario::{Scenario, Tier};
use deadend_common::world::seeds::Stream;
use std::sync::Arc;

/// Bits of the instance index below the actor number: 2⁴⁰ instances per actor.
const ACTOR_SHIFT: u32 = 40;

pub struct TrainingPool {
    seed: u64,
    actor_id: u32,
    generator: GeneratorConfig,
    tier: Tier,
    /// Fraction of draws from the tiers below `tier` ([`PoolConfig::review`]).
    review: f64,
    /// Which tiers train under the randomised conditions ([`PoolConfig::conditions_scale`]).
    settings: PoolConfig,
    /// Next index to draw, within this actor's range.
    next: u64,
    scenarios: Vec<Arc<Scenario>>,
    tasks: Vec<Arc<Task>>,
    oldest: usize,
    failures: u64,
}

impl TrainingPool {
    /// A pool of `pool.size` instances of `tier` (size ≥ 1), `pool.review` of them
    /// from the tiers below it.
    pub fn new(
        seed: u64,
        actor_id: u32,
        generator: GeneratorConfig,
        tier: Tier,
        pool: &PoolConfig,
    ) -> Self {
        let size = pool.size;
        let mut pool = Self {
            seed,
            actor_id,
            generator,
            tier,
            review: pool.review,
            settings: *pool,
            next: 0,
            scenarios: Vec::with_capacity(size),
            tasks: Vec::with_capacity(size),
            oldest: 0,
            failures: 0,
        };
        while pool.scenarios.len() < size.max(1) {
            let s = pool.draw();
            pool.tasks.push(Arc::new(pool.task_of(&s)));
            pool.scenarios.push(Arc::new(s));
        }
        pool
    }

    /// The tier the instance at `index` is drawn at: a passed one for a `review`
    /// fraction of the indices (a hash of seed and index decides, so it is
    /// deterministic), the current one otherwise.
    fn tier_for(&self, index: u64) -> Tier {
        let passed = self.tier.index();
        if passed == 0 || self.review <= 0.0 {
            return self.tier;
        }
        let h = mix(self.seed ^ 0x7E71_E5EE, index, 0);
        // The top 53 bits as a uniform in [0, 1); the low bits pick the passed tier.
        if ((h >> 11) as f64 / (1u64 << 53) as f64) < self.review {
            Tier::ALL[(h % passed as u64) as usize]
        } else {
            self.tier
        }
    }

    /// The next instance from this actor's index range, at [`Self::tier_for`] its
    /// index; indices the generator gives up on are skipped (and counted).
    fn draw(&mut self) -> Scenario {
        loop {
            let index = ((self.actor_id as u64) << ACTOR_SHIFT) | self.next;
            self.next += 1;
            let spec = instance_specs(
                Stream::Training,
                self.seed,
                index,
                1,
                Some(self.tier_for(index)),
                None,
                &self.generator,
            )[0];
            match generate_instance(&spec, &self.generator) {
                Ok(s) => return s,
                Err(e) => {
                    self.failures += 1;
                    tracing::warn!(index, error = %e, "training instance skipped");
                }
            }
        }
    }

    /// The simulator's task for `s`, told how much of the randomised conditions its tier
    /// trains under.
    fn task_of(&self, s: &Scenario) -> Task {
        Task::from_scenario(s).with_conditions_scale(self.settings.conditions_scale(s.tier))
    }

    pub fn tier(&self) -> Tier {
        self.tier
    }
    /// The simulator's task at pool index `i`.
    pub fn task(&self, i: usize) -> &Arc<Task> {
        &self.tasks[i]
    }
    pub fn tasks(&self) -> Vec<Arc<Task>> {
        self.tasks.clone()
    }
    pub fn scenario(&self, i: usize) -> &Arc<Scenario> {
        &self.scenarios[i]
    }
    pub fn len(&self) -> usize {
        self.scenarios.len()
    }
    pub fn is_empty(&self) -> bool {
        self.scenarios.is_empty()
    }
    /// Instances drawn so far (the pool's and replacements).
    pub fn drawn(&self) -> u64 {
        self.next
    }
    /// Indices the generator gave up on.
    pub fn failures(&self) -> u64 {
        self.failures
    }

    /// Replaces the oldest instance with a new one.
    pub fn refresh_one(&mut self) {
        let s = self.draw();
        self.tasks[self.oldest] = Arc::new(self.task_of(&s));
        self.scenarios[self.oldest] = Arc::new(s);
        self.oldest = (self.oldest + 1) % self.scenarios.len();
    }

    /// Regenerates the whole pool at `tier`.
    pub fn switch_tier(&mut self, tier: Tier) {
        self.tier = tier;
        for _ in 0..self.scenarios.len() {
            self.refresh_one();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_instances_are_per_actor_deterministic_and_follow_the_tier() {
        let g = GeneratorConfig::default();
        let three = PoolConfig {
            size: 3,
            ..PoolConfig::default()
        };
        let a = TrainingPool::new(5, 0, g, Tier::Easy, &three);
        let b = TrainingPool::new(5, 0, g, Tier::Easy, &three);
        let other = TrainingPool::new(5, 1, g, Tier::Easy, &three);
        for i in 0..3 {
            assert_eq!(a.scenario(i), b.scenario(i), "same seed, same instances");
            assert_ne!(a.scenario(i).obstacles, other.scenario(i).obstacles);
            assert_eq!(a.scenario(i).stream, Stream::Training);
            assert_eq!(a.scenario(i).tier, Tier::Easy);
        }
        let mut c = a;
        c.refresh_one();
        assert_ne!(c.scenario(0), b.scenario(0));
        assert_eq!(c.scenario(1), b.scenario(1));
        c.switch_tier(Tier::Hard);
        assert!((0..3).all(|i| c.scenario(i).tier == Tier::Hard));
        assert_eq!(c.len(), 3);
    }

    #[test]
    fn review_draws_that_fraction_from_the_passed_tiers_alone() {
        let g = GeneratorConfig::default();
        let cfg = |review| PoolConfig {
            size: 120,
            review,
            ..PoolConfig::default()
        };
        let tiers = |p: &TrainingPool| (0..p.len()).map(|i| p.scenario(i).tier).collect::<Vec<_>>();
        // At easy nothing is below: review changes nothing.
        let easy = TrainingPool::new(5, 0, g, Tier::Easy, &cfg(0.5));
        assert!(tiers(&easy).iter().all(|t| *t == Tier::Easy));
        let mixed = TrainingPool::new(5, 0, g, Tier::Hard, &cfg(0.25));
        let t = tiers(&mixed);
        let below = t.iter().filter(|t| **t != Tier::Hard).count();
        // 120 draws at 25 %: 30 expected, σ ≈ 4.7.
        assert!(
            (15..=45).contains(&below),
            "{below} of 120 from passed tiers"
        );
        assert!(t.contains(&Tier::Easy) && t.contains(&Tier::Medium));
        assert!(t.iter().all(|t| *t <= Tier::Hard));
        let again = TrainingPool::new(5, 0, g, Tier::Hard, &cfg(0.25));
        assert_eq!(tiers(&again), t, "the same seed draws the same tiers");
    }

    #[test]
    fn tiers_past_the_conditions_last_tier_train_the_ideal_robot() {
        let g = GeneratorConfig::default();
        let cfg = |last| PoolConfig {
            size: 40,
            review: 0.5,
            conditions_last_tier: last,
            ..PoolConfig::default()
        };
        let scales = |p: &TrainingPool| {
            (0..p.len())
                .map(|i| (p.scenario(i).tier, p.task(i).conditions_scale))
                .collect::<Vec<_>>()
        };
        let mut split = TrainingPool::new(5, 0, g, Tier::Tight, &cfg(Some(Tier::Hard)));
        let s = scales(&split);
        assert!(
            s.iter().any(|(t, _)| *t == Tier::Tight) && s.iter().any(|(t, _)| *t <= Tier::Hard)
        );
        for (tier, scale) in &s {
            assert_eq!(
                *scale,
                if *tier > Tier::Hard { 0.0 } else { 1.0 },
                "{tier:?}"
            );
        }
        // Refreshed and regenerated instances keep the rule.
        split.switch_tier(Tier::Extreme);
        for (tier, scale) in scales(&split) {
            assert_eq!(scale, if tier > Tier::Hard { 0.0 } else { 1.0 }, "{tier:?}");
        }
        // Unset, every tier trains under the conditions, the instances unchanged.
        let all = TrainingPool::new(5, 0, g, Tier::Tight, &cfg(None));
        assert!(scales(&all).iter().all(|(_, scale)| *scale == 1.0));
        assert_eq!(
            scales(&all).iter().map(|(t, _)| *t).collect::<Vec<_>>(),
            s.iter().map(|(t, _)| *t).collect::<Vec<_>>()
        );
    }
}
