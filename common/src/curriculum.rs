//! The paper's curriculum: training starts on the easy virtual car and moves to the next
//! tier once the goal rate over the most recent episodes at the current tier reaches a
//! threshold (60 %). One [`Curriculum`] decides for the whole fleet (the launcher's
//! coordinator runs it); actors report episodes and follow the tier it announces.
//!
//! Its messages are [`crate::wire::episode_report`] (actor → coordinator, one per
//! finished episode) and [`crate::wire::tier_announcement`] (coordinator → actors,
//! repeated a few times a second so that late or restarted actors pick it up).

use crate::world::scenario::Tier;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Curriculum settings; every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurriculumConfig {
    /// Move on when the goal rate over the window reaches this (0.6, the paper's).
    pub threshold: f64,
    /// Episodes at the current tier the goal rate is taken over (200).
    pub window: usize,
    /// Tier training starts at (easy).
    pub start: Tier,
    /// The tightest tier it moves on to (hard, the paper's last; "tight" or "extreme"
    /// continue past it, issue 13).
    pub last: Tier,
    /// Off: the fleet stays at `start`.
    pub enabled: bool,
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        Self {
            threshold: 0.6,
            window: 200,
            start: Tier::Easy,
            last: Tier::Hard,
            enabled: true,
        }
    }
}

/// The fleet's tier and the recent outcomes it is judged on.
#[derive(Debug, Clone)]
pub struct Curriculum {
    cfg: CurriculumConfig,
    tier: Tier,
    recent: VecDeque<bool>,
    goals_in_window: usize,
}

impl Curriculum {
    pub fn new(cfg: CurriculumConfig) -> Self {
        Self {
            tier: cfg.start,
            recent: VecDeque::with_capacity(cfg.window.max(1)),
            goals_in_window: 0,
            cfg,
        }
    }

    pub fn tier(&self) -> Tier {
        self.tier
    }

    /// Goal rate over the episodes in the window so far (0 when empty).
    pub fn goal_rate(&self) -> f64 {
        if self.recent.is_empty() {
            0.0
        } else {
            self.goals_in_window as f64 / self.recent.len() as f64
        }
    }

    /// Episodes in the window so far.
    pub fn window_len(&self) -> usize {
        self.recent.len()
    }

    /// Counts one finished episode played at `tier`; returns the new tier when this
    /// episode completes a full window whose goal rate reaches the threshold. Episodes
    /// from another tier (actors that had not switched yet) do not count.
    pub fn record(&mut self, tier: Tier, reached_goal: bool) -> Option<Tier> {
        if tier != self.tier || !self.cfg.enabled {
            return None;
        }
        let window = self.cfg.window.max(1);
        if self.recent.len() == window && self.recent.pop_front() == Some(true) {
            self.goals_in_window -= 1;
        }
        self.recent.push_back(reached_goal);
        self.goals_in_window += reached_goal as usize;
        let full = self.recent.len() == window;
        if full
            && self.goal_rate() >= self.cfg.threshold
            && let Some(next) = self.tier.next().filter(|t| *t <= self.cfg.last)
        {
            self.tier = next;
            self.recent.clear();
            self.goals_in_window = 0;
            return Some(next);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(window: usize) -> CurriculumConfig {
        CurriculumConfig {
            window,
            ..Default::default()
        }
    }

    #[test]
    fn advances_only_on_a_full_window_at_the_threshold() {
        let mut c = Curriculum::new(cfg(10));
        // 6 goals in the first 6 episodes: rate 1.0, but the window is not full yet.
        for _ in 0..6 {
            assert_eq!(c.record(Tier::Easy, true), None);
        }
        // 3 misses: 6/9, still not full.
        for _ in 0..3 {
            assert_eq!(c.record(Tier::Easy, false), None);
        }
        // A 10th miss: 6/10 = 0.6 reaches the threshold.
        assert_eq!(c.record(Tier::Easy, false), Some(Tier::Medium));
        assert_eq!(c.tier(), Tier::Medium);
        assert_eq!(c.window_len(), 0);
    }

    #[test]
    fn below_threshold_slides_and_other_tiers_do_not_count() {
        let mut c = Curriculum::new(cfg(10));
        for k in 0..30 {
            // 5 of every 10: rate 0.5 stays below 0.6 however long it runs.
            assert_eq!(c.record(Tier::Easy, k % 2 == 0), None);
        }
        assert!((c.goal_rate() - 0.5).abs() < 1e-12);
        // Late reports from a harder tier do not move the easy window.
        for _ in 0..20 {
            assert_eq!(c.record(Tier::Hard, true), None);
        }
        assert_eq!(c.window_len(), 10);
        // The sliding window: successes push misses out until 6/10.
        let mut moved = None;
        for _ in 0..10 {
            moved = moved.or(c.record(Tier::Easy, true));
        }
        assert_eq!(moved, Some(Tier::Medium));
    }

    #[test]
    fn hard_is_the_last_tier_and_disabled_never_moves() {
        let mut c = Curriculum::new(CurriculumConfig {
            start: Tier::Hard,
            ..cfg(3)
        });
        for _ in 0..10 {
            assert_eq!(c.record(Tier::Hard, true), None);
        }
        let mut off = Curriculum::new(CurriculumConfig {
            enabled: false,
            ..cfg(3)
        });
        for _ in 0..10 {
            assert_eq!(off.record(Tier::Easy, true), None);
        }
        assert_eq!(off.tier(), Tier::Easy);
    }

    #[test]
    fn a_later_last_tier_continues_past_hard_and_stops_there() {
        let mut c = Curriculum::new(CurriculumConfig {
            start: Tier::Hard,
            last: Tier::Extreme,
            ..cfg(3)
        });
        let mut moves = Vec::new();
        for _ in 0..20 {
            let tier = c.tier();
            moves.extend(c.record(tier, true));
        }
        assert_eq!(moves, vec![Tier::Tight, Tier::Extreme]);
        let mut to_tight = Curriculum::new(CurriculumConfig {
            start: Tier::Medium,
            last: Tier::Tight,
            ..cfg(3)
        });
        for _ in 0..20 {
            let tier = to_tight.tier();
            to_tight.record(tier, true);
        }
        assert_eq!(to_tight.tier(), Tier::Tight);
    }
}
