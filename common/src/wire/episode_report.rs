//! Episode reports (actor → curriculum coordinator), one per finished training episode.
//! The error and version here are shared with [`super::tier_announcement`], the
//! coordinator's other message.

use super::{WireMessage, header_bytes, le, read_header};
use crate::world::scenario::Tier;

pub const EPISODE_MAGIC: [u8; 8] = *b"DEADEPIS";
/// 2: tier announcements carry the coordinator's incarnation (32 bytes).
pub const FLEET_PROTOCOL_VERSION: u16 = 2;
/// Size of an episode report.
pub const EPISODE_REPORT_SIZE: usize = 56;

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

pub(super) fn tier_from(what: &'static str, code: u8) -> Result<Tier, FleetMessageError> {
    Tier::ALL
        .get(code as usize)
        .copied()
        .ok_or(FleetMessageError::Tier { what, code })
}

/// Checks `M`'s exact size, then its magic and version.
pub(super) fn check<M: WireMessage>(b: &[u8], expected: usize) -> Result<(), FleetMessageError> {
    if b.len() != expected {
        return Err(FleetMessageError::Size {
            what: M::WHAT,
            len: b.len(),
            expected,
        });
    }
    read_header::<M>(b, expected).map_err(|_| FleetMessageError::Header { what: M::WHAT })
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
        b[..10].copy_from_slice(&header_bytes::<Self>());
        b[10] = self.tier.index();
        b[11] = self.reached_goal as u8 | (self.crashed as u8) << 1 | (self.truncated as u8) << 2;
        le::put_u32(&mut b, 12, self.actor_id);
        le::put_u64(&mut b, 16, self.episode_id);
        le::put_u32(&mut b, 24, self.steps);
        le::put_u32(&mut b, 28, self.collisions);
        le::put_f64(&mut b, 32, self.episode_return);
        le::put_u64(&mut b, 40, self.policy_version);
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, FleetMessageError> {
        check::<Self>(b, EPISODE_REPORT_SIZE)?;
        let u32_at = |o: usize| le::u32_at(b, o);
        let u64_at = |o: usize| le::u64_at(b, o);
        Ok(Self {
            tier: tier_from(Self::WHAT, b[10])?,
            reached_goal: b[11] & 1 != 0,
            crashed: b[11] & 2 != 0,
            truncated: b[11] & 4 != 0,
            actor_id: u32_at(12),
            episode_id: u64_at(16),
            steps: u32_at(24),
            collisions: u32_at(28),
            episode_return: le::f64_at(b, 32),
            policy_version: u64_at(40),
        })
    }
}

impl WireMessage for EpisodeReport {
    const WHAT: &'static str = "episode report";
    const MAGIC: [u8; 8] = EPISODE_MAGIC;
    const VERSION: u16 = FLEET_PROTOCOL_VERSION;
    type Error = FleetMessageError;
    fn encode(&self) -> Vec<u8> {
        self.to_bytes().to_vec()
    }
    fn decode(b: &[u8]) -> Result<Self, FleetMessageError> {
        Self::from_bytes(b)
    }
}
