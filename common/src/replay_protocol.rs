//! The messages between replay shards and the learner (layouts in `docs/wire.md`):
//!
//! - [`SampleBatch`], shard → learner: drawn transitions with their insert keys and
//!   in-shard draw probabilities, numbered per shard run (`epoch`, `seq`);
//! - [`Credit`], learner → shard: "you may send batches up to `granted_until`", the
//!   flow control that lets shards stream ahead without flooding the learner;
//! - [`PriorityUpdate`], learner → shard: new priorities for sampled keys.
//!
//! All little-endian; each starts with an 8-byte magic and a schema version.

use crate::wire::{RECORD_SIZE, TransitionRecord};

pub const SAMPLE_MAGIC: [u8; 8] = *b"DEADSMPL";
pub const CREDIT_MAGIC: [u8; 8] = *b"DEADCRED";
pub const PRIORITY_MAGIC: [u8; 8] = *b"DEADPRIO";
/// 2: sample batches carry a flags word (prioritized sampling), 56-byte header.
pub const PROTOCOL_VERSION: u16 = 2;

/// Bytes before the keys of a sample batch.
pub const SAMPLE_HEADER_SIZE: usize = 56;
/// Sample batch flag: the shard samples by priority, so the learner owes it priority
/// updates (whatever the weights: with equal priorities they are all 1).
const FLAG_PRIORITIZED: u32 = 1;
/// Size of a credit message.
pub const CREDIT_SIZE: usize = 40;
const PRIORITY_HEADER_SIZE: usize = 16;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    #[error("{what}: message of {len} bytes is too short")]
    Truncated { what: &'static str, len: usize },
    #[error("{what}: bad magic {found:?}")]
    BadMagic { what: &'static str, found: [u8; 8] },
    #[error("{what}: protocol version {found}, this build speaks {PROTOCOL_VERSION}")]
    Version { what: &'static str, found: u16 },
    #[error("{what}: record size {found}, expected {RECORD_SIZE}")]
    RecordSize { what: &'static str, found: u16 },
    #[error("{what}: header announces {count} items ({expected} bytes) but {actual} bytes came")]
    Length {
        what: &'static str,
        count: u32,
        expected: usize,
        actual: usize,
    },
}

fn u16_at(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([b[o], b[o + 1]])
}
fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
}
fn u64_at(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().unwrap())
}
fn f32_at(b: &[u8], o: usize) -> f32 {
    f32::from_le_bytes(b[o..o + 4].try_into().unwrap())
}
fn f64_at(b: &[u8], o: usize) -> f64 {
    f64::from_le_bytes(b[o..o + 8].try_into().unwrap())
}

fn check_head(
    what: &'static str,
    b: &[u8],
    magic: [u8; 8],
    min: usize,
) -> Result<(), ProtocolError> {
    if b.len() < min {
        return Err(ProtocolError::Truncated { what, len: b.len() });
    }
    let found: [u8; 8] = b[..8].try_into().unwrap();
    if found != magic {
        return Err(ProtocolError::BadMagic { what, found });
    }
    let v = u16_at(b, 8);
    if v != PROTOCOL_VERSION {
        return Err(ProtocolError::Version { what, found: v });
    }
    Ok(())
}

/// Header fields of a sample batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleBatchHeader {
    /// Shard that drew it.
    pub shard: u32,
    /// Random per shard process run; a new epoch means the shard restarted.
    pub epoch: u64,
    /// Batch number within the epoch, from 0.
    pub seq: u64,
    /// Transitions the shard held when it drew the batch (the learner mixes shards in
    /// proportion to it).
    pub shard_size: u64,
    /// Items in the batch.
    pub count: u32,
    /// Prioritized replay's β (0 for uniform sampling).
    pub beta: f32,
    /// The shard samples by priority and wants priority updates.
    pub prioritized: bool,
}

/// Bytes of a sample batch of `count` items.
pub fn sample_batch_len(count: usize) -> usize {
    SAMPLE_HEADER_SIZE + count * (8 + 8 + RECORD_SIZE)
}

/// Writes a sample batch into `out` (`sample_batch_len(items.len())` bytes): header,
/// keys, probabilities, then records. `records(i)` gives item i's record.
pub fn encode_sample_batch<'a>(
    h: &SampleBatchHeader,
    keys: &[u64],
    probabilities: &[f64],
    records: impl Iterator<Item = &'a TransitionRecord>,
    out: &mut [u8],
) {
    let n = h.count as usize;
    assert!(keys.len() == n && probabilities.len() == n);
    assert_eq!(out.len(), sample_batch_len(n), "sample batch buffer size");
    out[..8].copy_from_slice(&SAMPLE_MAGIC);
    out[8..10].copy_from_slice(&PROTOCOL_VERSION.to_le_bytes());
    out[10..12].copy_from_slice(&(RECORD_SIZE as u16).to_le_bytes());
    out[12..16].copy_from_slice(&h.shard.to_le_bytes());
    out[16..24].copy_from_slice(&h.seq.to_le_bytes());
    out[24..32].copy_from_slice(&h.shard_size.to_le_bytes());
    out[32..36].copy_from_slice(&h.count.to_le_bytes());
    out[36..40].copy_from_slice(&h.beta.to_le_bytes());
    out[40..48].copy_from_slice(&h.epoch.to_le_bytes());
    let flags = if h.prioritized { FLAG_PRIORITIZED } else { 0 };
    out[48..52].copy_from_slice(&flags.to_le_bytes());
    out[52..56].fill(0);
    let (key_bytes, rest) = out[SAMPLE_HEADER_SIZE..].split_at_mut(8 * n);
    for (k, c) in keys.iter().zip(key_bytes.chunks_exact_mut(8)) {
        c.copy_from_slice(&k.to_le_bytes());
    }
    let (prob_bytes, rec_bytes) = rest.split_at_mut(8 * n);
    for (p, c) in probabilities.iter().zip(prob_bytes.chunks_exact_mut(8)) {
        c.copy_from_slice(&p.to_le_bytes());
    }
    let mut written = 0;
    for (r, c) in records.zip(rec_bytes.chunks_exact_mut(RECORD_SIZE)) {
        r.write_to(c);
        written += 1;
    }
    assert_eq!(written, n, "records iterator length");
}

/// A decoded sample batch.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleBatch {
    pub header: SampleBatchHeader,
    pub keys: Vec<u64>,
    pub probabilities: Vec<f64>,
    pub records: Vec<TransitionRecord>,
}

/// Decodes a sample batch, refusing anything that is not exactly one.
pub fn decode_sample_batch(b: &[u8]) -> Result<SampleBatch, ProtocolError> {
    const WHAT: &str = "sample batch";
    check_head(WHAT, b, SAMPLE_MAGIC, SAMPLE_HEADER_SIZE)?;
    let rs = u16_at(b, 10);
    if rs as usize != RECORD_SIZE {
        return Err(ProtocolError::RecordSize {
            what: WHAT,
            found: rs,
        });
    }
    let header = SampleBatchHeader {
        shard: u32_at(b, 12),
        seq: u64_at(b, 16),
        shard_size: u64_at(b, 24),
        count: u32_at(b, 32),
        beta: f32_at(b, 36),
        epoch: u64_at(b, 40),
        prioritized: u32_at(b, 48) & FLAG_PRIORITIZED != 0,
    };
    let n = header.count as usize;
    let expected = sample_batch_len(n);
    if b.len() != expected {
        return Err(ProtocolError::Length {
            what: WHAT,
            count: header.count,
            expected,
            actual: b.len(),
        });
    }
    let keys_at = SAMPLE_HEADER_SIZE;
    let probs_at = keys_at + 8 * n;
    let recs_at = probs_at + 8 * n;
    Ok(SampleBatch {
        header,
        keys: (0..n).map(|i| u64_at(b, keys_at + 8 * i)).collect(),
        probabilities: (0..n).map(|i| f64_at(b, probs_at + 8 * i)).collect(),
        records: b[recs_at..]
            .chunks_exact(RECORD_SIZE)
            .map(TransitionRecord::read_le)
            .collect(),
    })
}

/// Flow control from the learner to one shard. The shard may send batch `seq` while
/// `seq < granted_until` for its own `epoch`; a credit naming another epoch (the learner
/// has not heard this shard run yet, or restarted) restarts the window from the shard's
/// next batch. Credits are cumulative, so a lost credit or a lost batch never stalls
/// the stream.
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
        b[..8].copy_from_slice(&CREDIT_MAGIC);
        b[8..10].copy_from_slice(&PROTOCOL_VERSION.to_le_bytes());
        b[12..16].copy_from_slice(&self.shard.to_le_bytes());
        b[16..24].copy_from_slice(&self.epoch.to_le_bytes());
        b[24..32].copy_from_slice(&self.granted_until.to_le_bytes());
        b[32..36].copy_from_slice(&self.window.to_le_bytes());
        b[36..40].copy_from_slice(&self.batch_size.to_le_bytes());
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, ProtocolError> {
        const WHAT: &str = "credit";
        check_head(WHAT, b, CREDIT_MAGIC, CREDIT_SIZE)?;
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

/// New priorities (insert key, priority = |TD error|) for one shard.
#[derive(Debug, Clone, PartialEq)]
pub struct PriorityUpdate {
    pub shard: u32,
    pub updates: Vec<(u64, f64)>,
}

impl PriorityUpdate {
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(PRIORITY_HEADER_SIZE + 16 * self.updates.len());
        b.extend_from_slice(&PRIORITY_MAGIC);
        b.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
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
        const WHAT: &str = "priority update";
        check_head(WHAT, b, PRIORITY_MAGIC, PRIORITY_HEADER_SIZE)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_batch_round_trip_and_refusals() {
        let mut recs = vec![TransitionRecord::zeroed(); 3];
        for (i, r) in recs.iter_mut().enumerate() {
            r.episode_id = i as u64;
            r.obs[0] = i as f32;
        }
        let h = SampleBatchHeader {
            shard: 2,
            epoch: 99,
            seq: 7,
            shard_size: 1000,
            count: 3,
            beta: 0.4,
            prioritized: true,
        };
        let keys = [5, 6, 7];
        let probs = [0.1, 0.2, 0.3];
        let mut out = vec![0u8; sample_batch_len(3)];
        encode_sample_batch(&h, &keys, &probs, recs.iter(), &mut out);
        let d = decode_sample_batch(&out).unwrap();
        assert_eq!(d.header, h);
        assert_eq!(d.keys, keys);
        assert_eq!(d.probabilities, probs);
        assert_eq!(d.records, recs);
        assert!(matches!(
            decode_sample_batch(&out[..out.len() - 8]),
            Err(ProtocolError::Length { .. })
        ));
        let mut bad = out.clone();
        bad[3] = 0;
        assert!(matches!(
            decode_sample_batch(&bad),
            Err(ProtocolError::BadMagic { .. })
        ));
        assert!(matches!(
            decode_sample_batch(&out[..10]),
            Err(ProtocolError::Truncated { .. })
        ));
    }

    #[test]
    fn credit_and_priorities_round_trip() {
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
        let p = PriorityUpdate {
            shard: 3,
            updates: vec![(1, 0.5), (u64::MAX, 2.0)],
        };
        assert_eq!(PriorityUpdate::from_bytes(3, &p.to_bytes()).unwrap(), p);
        assert!(PriorityUpdate::from_bytes(3, &p.to_bytes()[..20]).is_err());
    }
}
