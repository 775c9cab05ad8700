//! Sample batches (shard → learner): drawn transitions with their insert keys and
//! in-shard draw probabilities, numbered per shard run (`epoch`, `seq`). The error and
//! version here are shared with [`super::credit`] and [`super::priority_update`], the
//! other messages between shards and the learner.

use super::le::{f32_at, f64_at, u16_at, u32_at, u64_at};
use super::transition::{RECORD_SIZE, TransitionRecord};
use super::{HeaderError, WireMessage, header_bytes, le, read_header};

pub const SAMPLE_MAGIC: [u8; 8] = *b"DEADSMPL";
/// 2: sample batches carry a flags word (prioritized sampling), 56-byte header.
pub const PROTOCOL_VERSION: u16 = 2;

/// Bytes before the keys of a sample batch.
pub const SAMPLE_HEADER_SIZE: usize = 56;
/// Sample batch flag: the shard samples by priority, so the learner owes it priority
/// updates (whatever the weights: with equal priorities they are all 1).
const FLAG_PRIORITIZED: u32 = 1;

/// Why a message between a shard and the learner was refused.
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
    #[error("{what}: {detail}")]
    Value { what: &'static str, detail: String },
}

impl From<HeaderError> for ProtocolError {
    fn from(e: HeaderError) -> Self {
        match e {
            HeaderError::Truncated { what, len, .. } => ProtocolError::Truncated { what, len },
            HeaderError::BadMagic { what, found } => ProtocolError::BadMagic { what, found },
            HeaderError::Version { what, found, .. } => ProtocolError::Version { what, found },
        }
    }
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
    out[..10].copy_from_slice(&header_bytes::<SampleBatch>());
    le::put_u16(out, 10, RECORD_SIZE as u16);
    le::put_u32(out, 12, h.shard);
    le::put_u64(out, 16, h.seq);
    le::put_u64(out, 24, h.shard_size);
    le::put_u32(out, 32, h.count);
    le::put_f32(out, 36, h.beta);
    le::put_u64(out, 40, h.epoch);
    let flags = if h.prioritized { FLAG_PRIORITIZED } else { 0 };
    le::put_u32(out, 48, flags);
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

/// The shard encodes straight into a transport loan with [`encode_sample_batch`]; this
/// is the owned form.
impl WireMessage for SampleBatch {
    const WHAT: &'static str = "sample batch";
    const MAGIC: [u8; 8] = SAMPLE_MAGIC;
    const VERSION: u16 = PROTOCOL_VERSION;
    type Error = ProtocolError;
    fn encode(&self) -> Vec<u8> {
        let mut out = vec![0u8; sample_batch_len(self.keys.len())];
        encode_sample_batch(
            &self.header,
            &self.keys,
            &self.probabilities,
            self.records.iter(),
            &mut out,
        );
        out
    }
    fn decode(b: &[u8]) -> Result<Self, ProtocolError> {
        decode_sample_batch(b)
    }
}

/// Decodes a sample batch, refusing anything that is not exactly one.
pub fn decode_sample_batch(b: &[u8]) -> Result<SampleBatch, ProtocolError> {
    const WHAT: &str = SampleBatch::WHAT;
    read_header::<SampleBatch>(b, SAMPLE_HEADER_SIZE)?;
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
}
