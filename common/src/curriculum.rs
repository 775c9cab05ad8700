//! The paper's curriculum: training starts on the easy virtual car and moves to the next
//! tier once the goal rate over the most recent episodes at the current tier reaches a
//! threshold (60 %). One [`Curriculum`] decides for the whole fleet (the launcher's
//! coordinator runs it); actors report episodes and follow the tier it announces.
//!
//! Messages (little-endian, layouts in `docs/wire.md`):
//! - [`EpisodeReport`], actor → coordinator, one per finished episode (`DEADEPIS`);
//! - [`TierAnnouncement`], coordinator → actors, repeated a few times a second so that
//!   late or restarted actors pick it up (`DEADTIER`).

use crate::scenario::Tier;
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
    /// Off: the fleet stays at `start`.
    pub enabled: bool,
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        Self {
            threshold: 0.6,
            window: 200,
            start: Tier::Easy,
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
        if full && self.goal_rate() >= self.cfg.threshold {
            let next = match self.tier {
                Tier::Easy => Tier::Medium,
                Tier::Medium | Tier::Hard => Tier::Hard,
            };
            if next != self.tier {
                self.tier = next;
                self.recent.clear();
                self.goals_in_window = 0;
                return Some(next);
            }
        }
        None
    }
}

pub const EPISODE_MAGIC: [u8; 8] = *b"DEADEPIS";
pub const TIER_MAGIC: [u8; 8] = *b"DEADTIER";
/// 2: tier announcements carry the coordinator's incarnation (32 bytes).
pub const FLEET_PROTOCOL_VERSION: u16 = 2;
/// Size of an episode report.
pub const EPISODE_REPORT_SIZE: usize = 56;
/// Size of a tier announcement.
pub const TIER_ANNOUNCEMENT_SIZE: usize = 32;

/// Why a fleet message was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FleetMessageError {
    #[error("{what}: {len} bytes, expected {expected}")]
    Size {
        what: &'static str,
        len: usize,
        expected: usize,
    },
    #[error("{what}: bad magic or protocol version")]
    Header { what: &'static str },
    #[error("{what}: unknown tier code {code}")]
    Tier { what: &'static str, code: u8 },
}

fn tier_from(what: &'static str, code: u8) -> Result<Tier, FleetMessageError> {
    Tier::ALL
        .get(code as usize)
        .copied()
        .ok_or(FleetMessageError::Tier { what, code })
}

fn check(
    what: &'static str,
    b: &[u8],
    magic: &[u8; 8],
    expected: usize,
) -> Result<(), FleetMessageError> {
    if b.len() != expected {
        return Err(FleetMessageError::Size {
            what,
            len: b.len(),
            expected,
        });
    }
    if &b[..8] != magic || b[8..10] != FLEET_PROTOCOL_VERSION.to_le_bytes() {
        return Err(FleetMessageError::Header { what });
    }
    Ok(())
}

/// One finished training episode, as an actor reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeReport {
    pub actor_id: u32,
    pub episode_id: u64,
    pub tier: Tier,
    pub reached_goal: bool,
    pub crashed: bool,
    pub truncated: bool,
    pub steps: u32,
    pub collisions: u32,
    pub episode_return: f64,
    /// Policy version that acted at the episode's last step.
    pub policy_version: u64,
}

impl EpisodeReport {
    /// magic, version u16, tier u8, flags u8 (goal 1, crash 2, truncated 4), actor u32,
    /// episode u64, steps u32, collisions u32, return f64, policy version u64, zero u32.
    pub fn to_bytes(&self) -> [u8; EPISODE_REPORT_SIZE] {
        let mut b = [0u8; EPISODE_REPORT_SIZE];
        b[..8].copy_from_slice(&EPISODE_MAGIC);
        b[8..10].copy_from_slice(&FLEET_PROTOCOL_VERSION.to_le_bytes());
        b[10] = self.tier.index();
        b[11] = self.reached_goal as u8 | (self.crashed as u8) << 1 | (self.truncated as u8) << 2;
        b[12..16].copy_from_slice(&self.actor_id.to_le_bytes());
        b[16..24].copy_from_slice(&self.episode_id.to_le_bytes());
        b[24..28].copy_from_slice(&self.steps.to_le_bytes());
        b[28..32].copy_from_slice(&self.collisions.to_le_bytes());
        b[32..40].copy_from_slice(&self.episode_return.to_le_bytes());
        b[40..48].copy_from_slice(&self.policy_version.to_le_bytes());
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, FleetMessageError> {
        const WHAT: &str = "episode report";
        check(WHAT, b, &EPISODE_MAGIC, EPISODE_REPORT_SIZE)?;
        let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        let u64_at = |o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        Ok(Self {
            tier: tier_from(WHAT, b[10])?,
            reached_goal: b[11] & 1 != 0,
            crashed: b[11] & 2 != 0,
            truncated: b[11] & 4 != 0,
            actor_id: u32_at(12),
            episode_id: u64_at(16),
            steps: u32_at(24),
            collisions: u32_at(28),
            episode_return: f64::from_le_bytes(b[32..40].try_into().unwrap()),
            policy_version: u64_at(40),
        })
    }
}

/// The tier every actor should train at, numbered so that a receiver can tell a newer
/// decision from a repeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TierAnnouncement {
    pub tier: Tier,
    /// Tier changes so far in this run.
    pub changes: u32,
    /// Announcements sent so far (repeats included).
    pub seq: u64,
    /// Which coordinator sent it: rises with every (re)start, so that an actor takes a
    /// restarted coordinator's announcements although its `seq` starts again at 1.
    pub incarnation: u64,
}

impl TierAnnouncement {
    /// Whether this should replace an announcement of `(incarnation, seq)`.
    pub fn supersedes(&self, incarnation: u64, seq: u64) -> bool {
        (self.incarnation, self.seq) > (incarnation, seq)
    }

    /// magic, version u16, tier u8, zero u8, changes u32, seq u64, incarnation u64.
    pub fn to_bytes(&self) -> [u8; TIER_ANNOUNCEMENT_SIZE] {
        let mut b = [0u8; TIER_ANNOUNCEMENT_SIZE];
        b[..8].copy_from_slice(&TIER_MAGIC);
        b[8..10].copy_from_slice(&FLEET_PROTOCOL_VERSION.to_le_bytes());
        b[10] = self.tier.index();
        b[12..16].copy_from_slice(&self.changes.to_le_bytes());
        b[16..24].copy_from_slice(&self.seq.to_le_bytes());
        b[24..32].copy_from_slice(&self.incarnation.to_le_bytes());
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, FleetMessageError> {
        const WHAT: &str = "tier announcement";
        check(WHAT, b, &TIER_MAGIC, TIER_ANNOUNCEMENT_SIZE)?;
        Ok(Self {
            tier: tier_from(WHAT, b[10])?,
            changes: u32::from_le_bytes(b[12..16].try_into().unwrap()),
            seq: u64::from_le_bytes(b[16..24].try_into().unwrap()),
            incarnation: u64::from_le_bytes(b[24..32].try_into().unwrap()),
        })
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
    fn messages_round_trip_and_refuse_garbage() {
        let r = EpisodeReport {
            actor_id: 3,
            episode_id: 99,
            tier: Tier::Medium,
            reached_goal: true,
            crashed: false,
            truncated: true,
            steps: 123,
            collisions: 4,
            episode_return: -17.25,
            policy_version: 42,
        };
        assert_eq!(EpisodeReport::from_bytes(&r.to_bytes()), Ok(r));
        let t = TierAnnouncement {
            tier: Tier::Hard,
            changes: 2,
            seq: 77,
            incarnation: 5,
        };
        // A restarted coordinator (higher incarnation) wins over a higher seq.
        assert!(t.supersedes(4, 1_000));
        assert!(t.supersedes(5, 76) && !t.supersedes(5, 77) && !t.supersedes(6, 0));
        assert_eq!(TierAnnouncement::from_bytes(&t.to_bytes()), Ok(t));
        assert!(matches!(
            EpisodeReport::from_bytes(&t.to_bytes()),
            Err(FleetMessageError::Size { .. })
        ));
        let mut bad = t.to_bytes();
        bad[10] = 9;
        assert_eq!(
            TierAnnouncement::from_bytes(&bad),
            Err(FleetMessageError::Tier {
                what: "tier announcement",
                code: 9
            })
        );
        bad[0] = b'X';
        assert!(matches!(
            TierAnnouncement::from_bytes(&bad),
            Err(FleetMessageError::Header { .. })
        ));
    }
}
