//! Tier announcements (curriculum coordinator → actors): the tier every actor should
//! train at, numbered so that a receiver can tell a newer decision from a repeat.

use super::episode_report::{FLEET_PROTOCOL_VERSION, FleetMessageError, check, tier_from};
use super::{WireMessage, header_bytes, le};
use crate::world::scenario::Tier;

pub const TIER_MAGIC: [u8; 8] = *b"DEADTIER";
/// Size of a tier announcement.
pub const TIER_ANNOUNCEMENT_SIZE: usize = 32;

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
        b[..10].copy_from_slice(&header_bytes::<Self>());
        b[10] = self.tier.index();
        le::put_u32(&mut b, 12, self.changes);
        le::put_u64(&mut b, 16, self.seq);
        le::put_u64(&mut b, 24, self.incarnation);
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, FleetMessageError> {
        check::<Self>(b, TIER_ANNOUNCEMENT_SIZE)?;
        Ok(Self {
            tier: tier_from(Self::WHAT, b[10])?,
            changes: le::u32_at(b, 12),
            seq: le::u64_at(b, 16),
            incarnation: le::u64_at(b, 24),
        })
    }
}

impl WireMessage for TierAnnouncement {
    const WHAT: &'static str = "tier announcement";
    const MAGIC: [u8; 8] = TIER_MAGIC;
    const VERSION: u16 = FLEET_PROTOCOL_VERSION;
    type Error = FleetMessageError;
    fn encode(&self) -> Vec<u8> {
        self.to_bytes().to_vec()
    }
    fn decode(b: &[u8]) -> Result<Self, FleetMessageError> {
        Self::from_bytes(b)
    }
}

#[cfg(test)]
mod tests {
    use super::super::episode_report::EpisodeReport;
    use super::*;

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
