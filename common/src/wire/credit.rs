//! Credits (learner → shard): the flow control that lets shards stream sample batches
//! ahead without flooding the learner.

use super::le::{u32_at, u64_at};
use super::sample_batch::{PROTOCOL_VERSION, ProtocolError};
use super::{WireMessage, header_bytes, le, read_header};

pub const CREDIT_MAGIC: [u8; 8] = *b"DEADCRED";
/// Size of a credit message.
pub const CREDIT_SIZE: usize = 40;

/// Flow control from the learner to one shard. The shard may send batch `seq` while
/// `seq < granted_until` for its own `epoch`; a credit naming another epoch (the learner
/// has not heard this shard run yet, or restarted) restarts the window from the shard's
/// next batch. Credits are cumulative, so a lost credit never stalls the stream; lost
/// batches, which the learner finds from the shard's status reports, are granted past.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Credit {
    pub shard: u32,
    /// The shard epoch the learner has heard (0: none yet).
    pub epoch: u64,
    /// One past the last batch number the shard may send.
    pub granted_until: u64,
    /// Batches the learner wants in flight.
    pub window: u32,
    /// Items per batch the learner wants.
    pub batch_size: u32,
}

impl Credit {
    pub fn to_bytes(&self) -> [u8; CREDIT_SIZE] {
        let mut b = [0u8; CREDIT_SIZE];
        b[..10].copy_from_slice(&header_bytes::<Self>());
        le::put_u32(&mut b, 12, self.shard);
        le::put_u64(&mut b, 16, self.epoch);
        le::put_u64(&mut b, 24, self.granted_until);
        le::put_u32(&mut b, 32, self.window);
        le::put_u32(&mut b, 36, self.batch_size);
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, ProtocolError> {
        const WHAT: &str = Credit::WHAT;
        read_header::<Self>(b, CREDIT_SIZE)?;
        if b.len() != CREDIT_SIZE {
            return Err(ProtocolError::Length {
                what: WHAT,
                count: 1,
                expected: CREDIT_SIZE,
                actual: b.len(),
            });
        }
        Ok(Self {
            shard: u32_at(b, 12),
            epoch: u64_at(b, 16),
            granted_until: u64_at(b, 24),
            window: u32_at(b, 32),
            batch_size: u32_at(b, 36),
        })
    }
}

impl WireMessage for Credit {
    const WHAT: &'static str = "credit";
    const MAGIC: [u8; 8] = CREDIT_MAGIC;
    const VERSION: u16 = PROTOCOL_VERSION;
    type Error = ProtocolError;
    fn encode(&self) -> Vec<u8> {
        self.to_bytes().to_vec()
    }
    fn decode(b: &[u8]) -> Result<Self, ProtocolError> {
        Self::from_bytes(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn credit_round_trip_and_refusals() {
        let c = Credit {
            shard: 1,
            epoch: 42,
            granted_until: 1 << 40,
            window: 4,
            batch_size: 256,
        };
        assert_eq!(Credit::from_bytes(&c.to_bytes()).unwrap(), c);
        let mut b = c.to_bytes();
        b[8] = 9;
        assert!(matches!(
            Credit::from_bytes(&b),
            Err(ProtocolError::Version { found: 9, .. })
        ));
        assert!(matches!(
            Credit::decode(&c.encode()[..CREDIT_SIZE - 1]),
            Err(ProtocolError::Truncated { .. })
        ));
    }
}
