//! Transitions on the wire (actor → shard): a fixed-layout, little-endian record that
//! actors send in batches, with a header that lets a peer refuse a batch of another
//! layout instead of misreading it. `docs/wire.md` gives the byte layout for other
//! languages.
//!
//! The record is `#[repr(C)]` with explicit padding and no pointers, so a batch is a
//! plain byte image: shared-memory transports can hand it over without copying and
//! network transports can send the bytes as they are.

use super::{HeaderError, WireMessage, le, read_header};
use crate::sim::observation::OBS_DIM;
use crate::sim::privileged::{self, PRIVILEGED_BYTES};

/// Action dimension (v̂, δ̂).
pub const ACTION_DIM: usize = 2;
/// First eight bytes of every batch.
pub const BATCH_MAGIC: [u8; 8] = *b"DEADTRNS";
/// Bumped on any change of the header or record layout (2: the header carries the
/// sender's batch sequence number; 3: observations 46 wide, for the contact variant;
/// 4: the six bytes at offset 410, zero before, carry the episode's true conditions for a
/// privileged critic).
pub const SCHEMA_VERSION: u16 = 4;
/// The oldest schema still read: 3's records are 4's with the condition bytes zero,
/// which reads as "conditions unknown".
pub const OLDEST_SCHEMA_VERSION: u16 = 3;

/// One transition (s, a, r, s', terminated, truncated) with its provenance.
// Pod: the derive checks at compile time that the layout has no implicit padding and
// only plain-old-data fields, which is what makes the memory image the wire image.
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct TransitionRecord {
    /// Episode number within the actor (offset 0).
    pub episode_id: u64,
    /// Version of the policy that chose the action (offset 8).
    pub policy_version: u64,
    /// Sending actor (offset 16).
    pub actor_id: u32,
    /// Environment within the actor (offset 20).
    pub env_id: u32,
    /// Step within the episode, from 0 (offset 24).
    pub step: u32,
    /// Observation s (offset 28).
    pub obs: [f32; OBS_DIM],
    /// Action a = (v̂, δ̂) ∈ [−1, 1]² (offset 212).  Observations are [`OBS_DIM`] wide
    /// whatever the layout; a narrower one leaves its last slots zero.
    pub action: [f32; ACTION_DIM],
    /// Reward r (offset 220).
    pub reward: f32,
    /// Next observation s′ (the terminal one when the episode ended; offset 224).
    pub next_obs: [f32; OBS_DIM],
    /// 1 if the episode ended in a terminal state (goal or crash) (offset 408).
    pub terminated: u8,
    /// 1 if the episode was cut by the step limit (offset 409).
    pub truncated: u8,
    /// The episode's true conditions, training-only: what a privileged critic may see and
    /// no policy does (`sim::privileged`; all zero: unknown, as in schema 3) (offset 410).
    pub privileged: [u8; PRIVILEGED_BYTES],
}

/// Size of one record on the wire.
pub const RECORD_SIZE: usize = 416;
const _: () = assert!(std::mem::size_of::<TransitionRecord>() == RECORD_SIZE);
const _: () = assert!(std::mem::align_of::<TransitionRecord>() == 8);

/// Size of the batch header.
pub const HEADER_SIZE: usize = 24;

/// The batch header: magic, schema version, dimensions, record size, count and the
/// sender's batch sequence number (consecutive per actor, wrapping), from which a
/// receiver counts batches lost on the way.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchHeader {
    pub schema_version: u16,
    pub obs_dim: u16,
    pub action_dim: u16,
    pub record_size: u16,
    pub count: u32,
    pub seq: u32,
}

impl BatchHeader {
    pub fn current(count: usize, seq: u32) -> Self {
        Self {
            schema_version: SCHEMA_VERSION,
            obs_dim: OBS_DIM as u16,
            action_dim: ACTION_DIM as u16,
            record_size: RECORD_SIZE as u16,
            count: count as u32,
            seq,
        }
    }

    pub fn to_bytes(&self) -> [u8; HEADER_SIZE] {
        let mut b = [0u8; HEADER_SIZE];
        b[..8].copy_from_slice(&BATCH_MAGIC);
        le::put_u16(&mut b, 8, self.schema_version);
        le::put_u16(&mut b, 10, self.obs_dim);
        le::put_u16(&mut b, 12, self.action_dim);
        le::put_u16(&mut b, 14, self.record_size);
        le::put_u32(&mut b, 16, self.count);
        le::put_u32(&mut b, 20, self.seq);
        b
    }
}

/// Why a batch was refused. A refused batch is never partly stored.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("batch of {0} bytes is shorter than the {HEADER_SIZE}-byte header")]
    Truncated(usize),
    #[error("bad magic {0:?}: not a deadend transition batch")]
    BadMagic([u8; 8]),
    #[error("schema version {found}, this build reads {OLDEST_SCHEMA_VERSION} to {SCHEMA_VERSION}")]
    SchemaVersion { found: u16 },
    #[error(
        "layout mismatch: peer sends obs {obs}, action {action}, record {record} bytes; expected obs {OBS_DIM}, action {ACTION_DIM}, record {RECORD_SIZE}"
    )]
    Layout { obs: u16, action: u16, record: u16 },
    #[error(
        "header announces {count} records ({expected} bytes) but the batch carries {actual} bytes"
    )]
    Length {
        count: u32,
        expected: usize,
        actual: usize,
    },
}

impl From<HeaderError> for WireError {
    fn from(e: HeaderError) -> Self {
        match e {
            HeaderError::Truncated { len, .. } => WireError::Truncated(len),
            HeaderError::BadMagic { found, .. } => WireError::BadMagic(found),
            HeaderError::Version { found, .. } => WireError::SchemaVersion { found },
        }
    }
}

/// Why a single record is refused (counted by reason, never stored).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RejectReason {
    /// NaN or ±∞ in an observation, action or reward.
    NonFinite,
    /// Action outside [−1, 1]².
    ActionOutOfBounds,
    /// `terminated`/`truncated` not 0 or 1, or both set.
    BadFlags,
    /// Finite but far outside anything the simulator produces: an observation value
    /// beyond ±[`MAX_ABS_OBSERVATION`] or a reward beyond ±[`MAX_ABS_REWARD`].
    OutOfRange,
    /// The six condition bytes at the record's end are neither all zero nor a known
    /// encoding (a sender that does not write this layout). Named for schema 3, where
    /// they were padding, so that dashboards keep their label.
    BadPadding,
}

/// Largest |value| an observation may hold: its ranges are clipped at 4 m, cos and sin
/// lie in [−1, 1], the previous command is bounded by the robot, and the goal distance
/// of any instance is a few metres. A thousand leaves room for other robots and scenes.
pub const MAX_ABS_OBSERVATION: f32 = 1e3;
/// Largest |reward| of a step: the paper's terminal terms are ±500.
pub const MAX_ABS_REWARD: f32 = 1e4;

impl RejectReason {
    pub const ALL: [RejectReason; 5] = [
        RejectReason::NonFinite,
        RejectReason::ActionOutOfBounds,
        RejectReason::BadFlags,
        RejectReason::OutOfRange,
        RejectReason::BadPadding,
    ];
    pub fn name(self) -> &'static str {
        match self {
            RejectReason::NonFinite => "non_finite",
            RejectReason::ActionOutOfBounds => "action_out_of_bounds",
            RejectReason::BadFlags => "bad_flags",
            RejectReason::OutOfRange => "out_of_range",
            RejectReason::BadPadding => "bad_padding",
        }
    }
}

impl TransitionRecord {
    /// A zeroed record.
    pub fn zeroed() -> Self {
        Self {
            episode_id: 0,
            policy_version: 0,
            actor_id: 0,
            env_id: 0,
            step: 0,
            obs: [0.0; OBS_DIM],
            action: [0.0; ACTION_DIM],
            reward: 0.0,
            next_obs: [0.0; OBS_DIM],
            terminated: 0,
            truncated: 0,
            privileged: [0; PRIVILEGED_BYTES],
        }
    }

    /// Checks the values a learner would train on.
    pub fn validate(&self) -> Result<(), RejectReason> {
        // The good path in one pass without early exits, which vectorises: `|x| ≤ bound`
        // is false for NaN and ±∞ as well, so it covers finiteness too.
        let obs_ok = self
            .obs
            .iter()
            .chain(&self.next_obs)
            .fold(true, |ok, x| ok & (x.abs() <= MAX_ABS_OBSERVATION));
        let action_ok = self.action.iter().fold(true, |ok, a| ok & (a.abs() <= 1.0));
        let flags_ok =
            self.terminated <= 1 && self.truncated <= 1 && self.terminated + self.truncated <= 1;
        if obs_ok && action_ok && flags_ok && self.reward.abs() <= MAX_ABS_REWARD {
            return Ok(());
        }
        // Refused: name the reason, in this order.
        let finite = self
            .obs
            .iter()
            .chain(&self.next_obs)
            .chain(&self.action)
            .all(|x| x.is_finite())
            && self.reward.is_finite();
        if !finite {
            return Err(RejectReason::NonFinite);
        }
        if !action_ok {
            return Err(RejectReason::ActionOutOfBounds);
        }
        if !flags_ok {
            return Err(RejectReason::BadFlags);
        }
        Err(RejectReason::OutOfRange)
    }

    /// Reads one record of a batch (`bytes.len() == RECORD_SIZE`) and checks it, its
    /// condition bytes included: what a shard stores.
    pub fn read_checked(bytes: &[u8]) -> Result<Self, RejectReason> {
        if !privileged::valid(&bytes[RECORD_SIZE - PRIVILEGED_BYTES..]) {
            return Err(RejectReason::BadPadding);
        }
        let r = Self::read_le(bytes);
        r.validate().map(|()| r)
    }

    /// Writes the record's little-endian byte image into `out` (`RECORD_SIZE` bytes).
    pub fn write_to(&self, out: &mut [u8]) {
        assert_eq!(out.len(), RECORD_SIZE);
        #[cfg(target_endian = "little")]
        // On little-endian targets the memory image is the wire image.
        out.copy_from_slice(bytemuck::bytes_of(self));
        #[cfg(not(target_endian = "little"))]
        {
            let mut v = Vec::with_capacity(RECORD_SIZE);
            self.write_le(&mut v);
            out.copy_from_slice(&v);
        }
    }

    /// Writes the record's little-endian byte image.
    pub fn write_le(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.episode_id.to_le_bytes());
        out.extend_from_slice(&self.policy_version.to_le_bytes());
        out.extend_from_slice(&self.actor_id.to_le_bytes());
        out.extend_from_slice(&self.env_id.to_le_bytes());
        out.extend_from_slice(&self.step.to_le_bytes());
        for x in &self.obs {
            out.extend_from_slice(&x.to_le_bytes());
        }
        for x in &self.action {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.extend_from_slice(&self.reward.to_le_bytes());
        for x in &self.next_obs {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.push(self.terminated);
        out.push(self.truncated);
        out.extend_from_slice(&self.privileged);
    }

    /// Appends the wire images of `records` to `out`, each as [`Self::write_le`] writes
    /// it. On a little-endian machine the records' memory is that image (the layout is
    /// `Pod`, without implicit padding), so this is one copy: a shard's million records go out
    /// in about a tenth of the time field-by-field writes take.
    pub fn extend_le(records: &[Self], out: &mut Vec<u8>) {
        #[cfg(target_endian = "little")]
        out.extend_from_slice(bytemuck::cast_slice(records));
        #[cfg(not(target_endian = "little"))]
        for r in records {
            r.write_le(out);
        }
    }

    /// Reads a record from its byte image (`bytes.len() == RECORD_SIZE`).
    pub fn read_le(bytes: &[u8]) -> Self {
        assert_eq!(bytes.len(), RECORD_SIZE);
        #[cfg(target_endian = "little")]
        {
            // Unaligned, because message buffers need not be.
            bytemuck::pod_read_unaligned(bytes)
        }
        #[cfg(not(target_endian = "little"))]
        Self::read_le_fields(bytes)
    }

    #[cfg_attr(target_endian = "little", allow(dead_code))]
    fn read_le_fields(bytes: &[u8]) -> Self {
        let u64_at = |o: usize| le::u64_at(bytes, o);
        let u32_at = |o: usize| le::u32_at(bytes, o);
        let f32_at = |o: usize| le::f32_at(bytes, o);
        let mut r = Self::zeroed();
        r.episode_id = u64_at(0);
        r.policy_version = u64_at(8);
        r.actor_id = u32_at(16);
        r.env_id = u32_at(20);
        r.step = u32_at(24);
        for (i, x) in r.obs.iter_mut().enumerate() {
            *x = f32_at(28 + 4 * i);
        }
        r.action = [f32_at(212), f32_at(216)];
        r.reward = f32_at(220);
        for (i, x) in r.next_obs.iter_mut().enumerate() {
            *x = f32_at(224 + 4 * i);
        }
        r.terminated = bytes[408];
        r.truncated = bytes[409];
        r.privileged
            .copy_from_slice(&bytes[RECORD_SIZE - PRIVILEGED_BYTES..]);
        r
    }
}

/// Bytes of a batch of `count` records.
pub fn batch_len(count: usize) -> usize {
    HEADER_SIZE + count * RECORD_SIZE
}

/// Encodes a batch with sequence number `seq`: header then records.
pub fn encode_batch(records: &[TransitionRecord], seq: u32) -> Vec<u8> {
    let mut out = vec![0u8; batch_len(records.len())];
    encode_batch_into(records, seq, &mut out);
    out
}

/// Encodes a batch in place, for example straight into a shared-memory loan;
/// `out.len()` must be `batch_len(records.len())`.
pub fn encode_batch_into(records: &[TransitionRecord], seq: u32, out: &mut [u8]) {
    assert_eq!(out.len(), batch_len(records.len()), "batch buffer size");
    out[..HEADER_SIZE].copy_from_slice(&BatchHeader::current(records.len(), seq).to_bytes());
    for (r, chunk) in records
        .iter()
        .zip(out[HEADER_SIZE..].chunks_exact_mut(RECORD_SIZE))
    {
        r.write_to(chunk);
    }
}

/// Checks a batch's header and length; returns the header and the records' bytes.
pub fn parse_batch(bytes: &[u8]) -> Result<(BatchHeader, &[u8]), WireError> {
    match read_header::<TransitionBatch>(bytes, HEADER_SIZE) {
        Ok(()) => {}
        // An older sender's records are this layout with the condition bytes zero.
        Err(HeaderError::Version { found, .. })
            if (OLDEST_SCHEMA_VERSION..SCHEMA_VERSION).contains(&found) => {}
        Err(e) => return Err(e.into()),
    }
    let header = BatchHeader {
        schema_version: le::u16_at(bytes, 8),
        obs_dim: le::u16_at(bytes, 10),
        action_dim: le::u16_at(bytes, 12),
        record_size: le::u16_at(bytes, 14),
        count: le::u32_at(bytes, 16),
        seq: le::u32_at(bytes, 20),
    };
    if header.obs_dim as usize != OBS_DIM
        || header.action_dim as usize != ACTION_DIM
        || header.record_size as usize != RECORD_SIZE
    {
        return Err(WireError::Layout {
            obs: header.obs_dim,
            action: header.action_dim,
            record: header.record_size,
        });
    }
    let body = &bytes[HEADER_SIZE..];
    let expected = header.count as usize * RECORD_SIZE;
    if body.len() != expected {
        return Err(WireError::Length {
            count: header.count,
            expected,
            actual: body.len(),
        });
    }
    Ok((header, body))
}

/// Decodes every record of a valid batch.
pub fn decode_batch(bytes: &[u8]) -> Result<Vec<TransitionRecord>, WireError> {
    TransitionBatch::decode(bytes).map(|b| b.records)
}

/// A whole batch, owned: what [`WireMessage`] encodes and decodes. The actor's hot path
/// encodes straight into a transport loan with [`encode_batch_into`] and the shard reads
/// records in place after [`parse_batch`].
#[derive(Debug, Clone, PartialEq)]
pub struct TransitionBatch {
    /// The sender's batch number.
    pub seq: u32,
    pub records: Vec<TransitionRecord>,
}

impl WireMessage for TransitionBatch {
    const WHAT: &'static str = "transition batch";
    const MAGIC: [u8; 8] = BATCH_MAGIC;
    const VERSION: u16 = SCHEMA_VERSION;
    type Error = WireError;
    fn encode(&self) -> Vec<u8> {
        encode_batch(&self.records, self.seq)
    }
    fn decode(bytes: &[u8]) -> Result<Self, WireError> {
        let (header, body) = parse_batch(bytes)?;
        Ok(Self {
            seq: header.seq,
            records: body
                .chunks_exact(RECORD_SIZE)
                .map(TransitionRecord::read_le)
                .collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(k: u32) -> TransitionRecord {
        let mut r = TransitionRecord::zeroed();
        r.episode_id = 7 + k as u64;
        r.policy_version = 3;
        r.actor_id = 2;
        r.env_id = k;
        r.step = 11;
        r.obs = std::array::from_fn(|i| i as f32 * 0.5);
        r.next_obs = std::array::from_fn(|i| -(i as f32));
        r.action = [0.25, -1.0];
        r.reward = -100.5;
        r.terminated = 1;
        r
    }

    #[test]
    fn byte_image_matches_memory_layout() {
        // On little-endian machines the encoded record is the struct's own bytes, which
        // is what lets shared memory carry it without a copy.
        let r = sample(1);
        let mut enc = Vec::new();
        r.write_le(&mut enc);
        assert_eq!(enc.len(), RECORD_SIZE);
        if cfg!(target_endian = "little") {
            assert_eq!(bytemuck::bytes_of(&r), &enc[..]);
        }
        assert_eq!(TransitionRecord::read_le(&enc), r);
        assert_eq!(TransitionRecord::read_le_fields(&enc), r);
        let mut direct = [0u8; RECORD_SIZE];
        r.write_to(&mut direct);
        assert_eq!(&direct[..], &enc[..]);
    }

    #[test]
    fn records_extend_as_each_writes_itself_with_their_condition_bytes() {
        let mut records: Vec<TransitionRecord> = (0..5).map(sample).collect();
        records[2].privileged = [1, 2, 1, 30, 50, 30];
        let mut each = vec![1u8, 2];
        for r in &records {
            r.write_le(&mut each);
        }
        let mut all = vec![1u8, 2];
        TransitionRecord::extend_le(&records, &mut all);
        assert_eq!(all, each);
        assert_eq!(
            &all[2 + 3 * RECORD_SIZE - 6..2 + 3 * RECORD_SIZE],
            &[1, 2, 1, 30, 50, 30]
        );
        assert_eq!(
            TransitionRecord::read_le(&all[2 + 2 * RECORD_SIZE..2 + 3 * RECORD_SIZE]),
            records[2]
        );
        assert_eq!(
            TransitionRecord::read_le_fields(&all[2 + 2 * RECORD_SIZE..2 + 3 * RECORD_SIZE]),
            records[2]
        );
    }

    #[test]
    fn a_schema_3_batch_is_still_read_with_its_conditions_unknown() {
        let batch: Vec<_> = (0..3).map(sample).collect();
        let mut bytes = encode_batch(&batch, 5);
        bytes[8..10].copy_from_slice(&3u16.to_le_bytes());
        let (header, body) = parse_batch(&bytes).unwrap();
        assert_eq!(header.schema_version, 3);
        let r = TransitionRecord::read_checked(&body[..RECORD_SIZE]).unwrap();
        assert_eq!(privileged::inputs(r.privileged), [0.0; 6]);
        bytes[8..10].copy_from_slice(&2u16.to_le_bytes());
        assert!(matches!(
            parse_batch(&bytes),
            Err(WireError::SchemaVersion { found: 2 })
        ));
    }

    #[test]
    fn malformed_condition_bytes_are_refused() {
        let mut r = sample(0);
        let mut enc = Vec::new();
        r.write_le(&mut enc);
        assert!(TransitionRecord::read_checked(&enc).is_ok());
        r.privileged = [0, 3, 0, 0, 0, 0];
        enc.clear();
        r.write_le(&mut enc);
        assert_eq!(
            TransitionRecord::read_checked(&enc),
            Err(RejectReason::BadPadding)
        );
        r.privileged = [1, 3, 0, 0, 0, 0];
        enc.clear();
        r.write_le(&mut enc);
        assert_eq!(TransitionRecord::read_checked(&enc), Ok(r));
    }

    #[test]
    fn round_trip_and_refusals() {
        let batch: Vec<_> = (0..5).map(sample).collect();
        let bytes = encode_batch(&batch, 0xdead_0001);
        assert_eq!(decode_batch(&bytes).unwrap(), batch);
        let owned = TransitionBatch::decode(&bytes).unwrap();
        assert_eq!((owned.seq, &owned.records), (0xdead_0001, &batch));
        assert_eq!(owned.encode(), bytes);
        assert_eq!(parse_batch(&bytes).unwrap().0.seq, 0xdead_0001);
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert!(matches!(decode_batch(&bad), Err(WireError::BadMagic(_))));
        let mut bad = bytes.clone();
        bad[10] = 44; // obs_dim 44
        assert!(matches!(
            decode_batch(&bad),
            Err(WireError::Layout { obs: 44, .. })
        ));
        let mut bad = bytes.clone();
        bad[8] = 1;
        assert!(matches!(
            decode_batch(&bad),
            Err(WireError::SchemaVersion { found: 1 })
        ));
        assert!(matches!(
            decode_batch(&bytes[..bytes.len() - 1]),
            Err(WireError::Length { .. })
        ));
        assert!(matches!(
            decode_batch(&bytes[..10]),
            Err(WireError::Truncated(10))
        ));
    }

    #[test]
    fn validation_reasons() {
        let mut r = sample(0);
        assert_eq!(r.validate(), Ok(()));
        r.obs[3] = f32::NAN;
        assert_eq!(r.validate(), Err(RejectReason::NonFinite));
        let mut r = sample(0);
        r.action[1] = 1.5;
        assert_eq!(r.validate(), Err(RejectReason::ActionOutOfBounds));
        let mut r = sample(0);
        r.truncated = 1;
        assert_eq!(r.validate(), Err(RejectReason::BadFlags));
        r.reward = f32::INFINITY;
        assert_eq!(r.validate(), Err(RejectReason::NonFinite));
    }
}
