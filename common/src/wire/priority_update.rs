//! Priority updates (learner → shard): new priorities, |TD error|, for sampled keys.

use super::le::{f64_at, u32_at, u64_at};
use super::sample_batch::{PROTOCOL_VERSION, ProtocolError};
use super::{WireMessage, header_bytes, read_header};

pub const PRIORITY_MAGIC: [u8; 8] = *b"DEADPRIO";
const PRIORITY_HEADER_SIZE: usize = 16;

/// New priorities (insert key, priority = |TD error|) for one shard.
#[derive(Debug, Clone, PartialEq)]
pub struct PriorityUpdate {
    pub shard: u32,
    pub updates: Vec<(u64, f64)>,
}

impl PriorityUpdate {
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(PRIORITY_HEADER_SIZE + 16 * self.updates.len());
        b.extend_from_slice(&header_bytes::<Self>());
        b.extend_from_slice(&[0, 0]);
        b.extend_from_slice(&(self.updates.len() as u32).to_le_bytes());
        // The shard is implied by the topic; it is repeated in the keys' owner check.
        for (k, p) in &self.updates {
            b.extend_from_slice(&k.to_le_bytes());
            b.extend_from_slice(&p.to_le_bytes());
        }
        b
    }

    pub fn from_bytes(shard: u32, b: &[u8]) -> Result<Self, ProtocolError> {
        const WHAT: &str = PriorityUpdate::WHAT;
        read_header::<Self>(b, PRIORITY_HEADER_SIZE)?;
        let count = u32_at(b, 12);
        let expected = PRIORITY_HEADER_SIZE + 16 * count as usize;
        if b.len() != expected {
            return Err(ProtocolError::Length {
                what: WHAT,
                count,
                expected,
                actual: b.len(),
            });
        }
        let updates = b[PRIORITY_HEADER_SIZE..]
            .chunks_exact(16)
            .map(|c| (u64_at(c, 0), f64_at(c, 8)))
            .collect();
        Ok(Self { shard, updates })
    }
}

/// Decoded without a topic, the shard reads 0; [`PriorityUpdate::from_bytes`] takes the
/// shard the topic names.
impl WireMessage for PriorityUpdate {
    const WHAT: &'static str = "priority update";
    const MAGIC: [u8; 8] = PRIORITY_MAGIC;
    const VERSION: u16 = PROTOCOL_VERSION;
    type Error = ProtocolError;
    fn encode(&self) -> Vec<u8> {
        self.to_bytes()
    }
    fn decode(b: &[u8]) -> Result<Self, ProtocolError> {
        Self::from_bytes(0, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn priorities_round_trip_and_refusals() {
        let p = PriorityUpdate {
            shard: 3,
            updates: vec![(1, 0.5), (u64::MAX, 2.0)],
        };
        assert_eq!(PriorityUpdate::from_bytes(3, &p.to_bytes()).unwrap(), p);
        assert!(PriorityUpdate::from_bytes(3, &p.to_bytes()[..20]).is_err());
        let mut long = p.to_bytes();
        long.extend_from_slice(&[0; 16]);
        assert!(matches!(
            PriorityUpdate::decode(&long),
            Err(ProtocolError::Length { count: 2, .. })
        ));
    }
}
