//! Faults on purpose (`deadend-fleet run --chaos SEED`, off by default): while the fleet
//! trains, a seeded schedule sends SIGKILL to one of its own processes every
//! `min_interval_s`–`max_interval_s` seconds, now and then to two at once; the
//! supervisor then restarts each by its role's rule, as after any crash. Every kill is
//! a line of `RUN/chaos.jsonl` (seconds since the start, role, pid), what a report of
//! the time and updates each kind of kill cost reads.
//!
//! ```text
//!  start ── 30–90 s ──▶ kill actor-1 ── 30–90 s ──▶ kill shard-0 + learner ── …
//! ```
//!
//! The schedule (the waits, whether one or two, which of the running roles) depends on
//! the seed alone; when each kill lands in the training depends on the machine.

use crate::config::{ChaosConfig, ChaosRole};
use crate::roles::{Roles, Slot};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::path::{Path, PathBuf};

/// The seeded draws of a chaos schedule, apart from the processes they hit.
#[derive(Debug)]
pub struct ChaosSchedule {
    rng: Xoshiro256PlusPlus,
    min: f64,
    max: f64,
    pair_share: f64,
}

impl ChaosSchedule {
    pub fn new(seed: u64, cfg: &ChaosConfig) -> Self {
        Self {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xC4A0_5EED),
            min: cfg.min_interval_s,
            max: cfg.max_interval_s,
            pair_share: cfg.pair_share,
        }
    }

    /// Seconds until the next kill.
    pub fn wait(&mut self) -> f64 {
        if self.max > self.min {
            self.rng.random_range(self.min..=self.max)
        } else {
            self.min
        }
    }

    /// Which of `n` candidates the next kill takes: one, or with `pair_share` two
    /// different ones (fewer when there are fewer).
    pub fn victims(&mut self, n: usize) -> Vec<usize> {
        if n == 0 {
            return Vec::new();
        }
        let first = self.rng.random_range(0..n);
        if n == 1 || self.rng.random::<f64>() >= self.pair_share {
            return vec![first];
        }
        let second = (first + self.rng.random_range(1..n)) % n;
        vec![first, second]
    }
}

/// A running fleet's chaos: its schedule, when the next kill is due (seconds on the
/// clock of `progress.jsonl`), and its log.
pub(crate) struct Chaos {
    schedule: ChaosSchedule,
    roles: Vec<ChaosRole>,
    next: f64,
    log: PathBuf,
}

fn role_of(slot: Slot) -> ChaosRole {
    match slot {
        Slot::Router => ChaosRole::Router,
        Slot::Shard(_) => ChaosRole::Shard,
        Slot::Learner => ChaosRole::Learner,
        Slot::Evaluator => ChaosRole::Evaluator,
        Slot::Actor(_) => ChaosRole::Actor,
    }
}

impl Chaos {
    /// The fleet's chaos, when its config has a seed, starting at `now` on the run's
    /// clock.
    pub(crate) fn new(cfg: &ChaosConfig, run_dir: &Path, now: f64) -> Option<Self> {
        let seed = cfg.seed?;
        let mut schedule = ChaosSchedule::new(seed, cfg);
        let next = now + schedule.wait();
        tracing::warn!(
            seed,
            first_kill_s = next,
            "chaos on: processes of this fleet will be killed with SIGKILL"
        );
        Some(Self {
            schedule,
            roles: cfg.roles.clone(),
            next,
            log: run_dir.join("chaos.jsonl"),
        })
    }

    /// When a kill is due at `now` (seconds since the fleet started): SIGKILL to one or
    /// two of the running roles it may take, each logged; the supervisor's next walk
    /// restarts them.
    pub(crate) fn tick(&mut self, roles: &mut Roles, now: f64) -> anyhow::Result<()> {
        if now < self.next {
            return Ok(());
        }
        self.next = now + self.schedule.wait();
        let candidates: Vec<Slot> = roles
            .slots()
            .into_iter()
            .filter(|s| self.roles.contains(&role_of(*s)))
            .collect();
        for k in self.schedule.victims(candidates.len()) {
            let p = roles.get(candidates[k]);
            let pid = p.kill_now()?;
            let line = serde_json::json!({"t_s": now, "role": p.spec.name,
                "kind": role_of(candidates[k]), "pid": pid, "restarts_before": p.restarts});
            tracing::warn!(role = %p.spec.name, pid, "chaos: SIGKILL");
            crate::run_folder::append_line(&self.log, &line)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> ChaosConfig {
        ChaosConfig {
            seed: Some(3),
            ..ChaosConfig::default()
        }
    }

    #[test]
    fn the_schedule_depends_on_the_seed_alone_and_keeps_to_its_bounds() {
        let cfg = config();
        let draw = |seed| {
            let mut s = ChaosSchedule::new(seed, &cfg);
            (0..200)
                .map(|_| (s.wait(), s.victims(7)))
                .collect::<Vec<_>>()
        };
        let (a, b, c) = (draw(3), draw(3), draw(4));
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!(a.iter().all(|(w, _)| (30.0..=90.0).contains(w)));
        let pairs = a.iter().filter(|(_, v)| v.len() == 2).count();
        // pair_share 0.2 of 200: about 40.
        assert!((20..=60).contains(&pairs), "{pairs} pairs");
        assert!(a.iter().all(|(_, v)| v.iter().all(|&i| i < 7)));
        assert!(
            a.iter()
                .filter(|(_, v)| v.len() == 2)
                .all(|(_, v)| v[0] != v[1])
        );
        // Every candidate is hit sometime.
        for i in 0..7 {
            assert!(
                a.iter().any(|(_, v)| v.contains(&i)),
                "candidate {i} never hit"
            );
        }
        let mut s = ChaosSchedule::new(1, &cfg);
        assert!(s.victims(0).is_empty());
        assert_eq!(s.victims(1), [0]);
    }
}
