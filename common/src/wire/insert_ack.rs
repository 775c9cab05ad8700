//! Insert acknowledgements (shard → actors): for each actor, the last transition batch
//! the shard has stored. Over zenoh, where a send never learns whether the shard took
//! the batch, actors keep at most a window of unacknowledged batches in flight, so they
//! follow the shard's rate limiter as they do over iceoryx2 (where a full queue refuses
//! the send) instead of flooding the network with batches nobody stores.

use super::le::{u32_at, u64_at};
use super::sample_batch::{PROTOCOL_VERSION, ProtocolError};
use super::{WireMessage, header_bytes, le, read_header};

pub const INSERT_ACK_MAGIC: [u8; 8] = *b"DEADACKS";
const ACK_HEADER_SIZE: usize = 32;
/// Actors one acknowledgement can name: the shard tracks at most this many senders.
pub const MAX_ACKED_SENDERS: usize = 4096;

/// "Stored through batch `seq`" for each actor that sent to this shard in this epoch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InsertAck {
    pub shard: u32,
    /// The shard process's epoch: a new one (a restarted shard) restarts every window.
    pub epoch: u64,
    /// (actor id, sequence number of the newest batch of that actor stored).
    pub stored_through: Vec<(u32, u32)>,
    /// The shard had read every batch that had reached it and held none back when it
    /// sent this: a batch an actor sent well before and that is not stored was lost on
    /// the way (flag bit 0 at offset 28; zero from shards that predate it).
    pub caught_up: bool,
}

impl InsertAck {
    pub fn to_bytes(&self) -> Vec<u8> {
        let n = self.stored_through.len();
        let mut b = vec![0u8; ACK_HEADER_SIZE + 8 * n];
        b[..10].copy_from_slice(&header_bytes::<Self>());
        le::put_u32(&mut b, 12, self.shard);
        le::put_u64(&mut b, 16, self.epoch);
        le::put_u32(&mut b, 24, n as u32);
        le::put_u32(&mut b, 28, u32::from(self.caught_up));
        for (i, &(actor, seq)) in self.stored_through.iter().enumerate() {
            let o = ACK_HEADER_SIZE + 8 * i;
            le::put_u32(&mut b, o, actor);
            le::put_u32(&mut b, o + 4, seq);
        }
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, ProtocolError> {
        const WHAT: &str = InsertAck::WHAT;
        read_header::<Self>(b, ACK_HEADER_SIZE)?;
        let count = u32_at(b, 24);
        // Checked against the message's own length before anything is allocated.
        let expected = ACK_HEADER_SIZE + 8 * count as usize;
        if b.len() != expected || count as usize > MAX_ACKED_SENDERS {
            return Err(ProtocolError::Length {
                what: WHAT,
                count,
                expected,
                actual: b.len(),
            });
        }
        Ok(Self {
            shard: u32_at(b, 12),
            epoch: u64_at(b, 16),
            stored_through: b[ACK_HEADER_SIZE..]
                .chunks_exact(8)
                .map(|c| (u32_at(c, 0), u32_at(c, 4)))
                .collect(),
            caught_up: u32_at(b, 28) & 1 != 0,
        })
    }

    /// The newest stored batch of `actor`, if this acknowledgement names it.
    pub fn for_actor(&self, actor: u32) -> Option<u32> {
        self.stored_through
            .iter()
            .find(|&&(a, _)| a == actor)
            .map(|&(_, s)| s)
    }
}

impl WireMessage for InsertAck {
    const WHAT: &'static str = "insert acknowledgement";
    const MAGIC: [u8; 8] = INSERT_ACK_MAGIC;
    const VERSION: u16 = PROTOCOL_VERSION;
    type Error = ProtocolError;
    fn encode(&self) -> Vec<u8> {
        self.to_bytes()
    }
    fn decode(b: &[u8]) -> Result<Self, ProtocolError> {
        Self::from_bytes(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn acknowledgements_round_trip_and_refusals() {
        let a = InsertAck {
            shard: 1,
            epoch: 77,
            stored_through: vec![(0, 5), (3, u32::MAX)],
            caught_up: true,
        };
        let b = a.to_bytes();
        assert_eq!(b.len(), 32 + 16);
        assert_eq!(InsertAck::from_bytes(&b).unwrap(), a);
        // An acknowledgement of a shard that predates the flag reads as not caught up.
        let mut old = b.clone();
        le::put_u32(&mut old, 28, 0);
        assert!(!InsertAck::from_bytes(&old).unwrap().caught_up);
        assert_eq!(a.for_actor(3), Some(u32::MAX));
        assert_eq!(a.for_actor(2), None);
        assert!(InsertAck::from_bytes(&b[..40]).is_err());
        // A count that the length does not carry is refused, not allocated.
        let mut huge = b.clone();
        le::put_u32(&mut huge, 24, u32::MAX);
        assert!(matches!(
            InsertAck::from_bytes(&huge),
            Err(ProtocolError::Length { .. })
        ));
        let mut magic = b;
        magic[0] = b'X';
        assert!(InsertAck::from_bytes(&magic).is_err());
    }
}
