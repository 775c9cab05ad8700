//! Shard checkpoints: the ring, keys, priorities and limiter counters in one file,
//! CRC-32 checked, written atomically (temporary file, fsync, rename, directory fsync),
//! so a crash at any moment leaves either the old or the new checkpoint, never a torn one.
//! The file is this crate's own (a shard reads only its own), with the records in their
//! wire layout ([`deadend_common::wire::transition`]).

use crate::shard::ReplayShard;
use deadend_common::wire::le::{f64_at, u64_at};
use deadend_common::wire::{RECORD_SIZE, TransitionRecord};
use std::fs;
use std::path::{Path, PathBuf};

// 3: the first write-ahead log segment the checkpoint does not hold, after the header
// of 2 (records of 416 bytes, observations 46 wide), which is still read.
const MAGIC: [u8; 8] = *b"DEADRPL3";
const MAGIC_V2: [u8; 8] = *b"DEADRPL2";
/// Bytes before the records.
pub(crate) const HEADER_LEN: usize = HEADER_LEN_V2 + 8;
const HEADER_LEN_V2: usize = 8 + 6 * 8 + 1 + 8;
/// Where the header holds the first log segment not in the checkpoint.
const WAL_FROM_AT: usize = HEADER_LEN_V2;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a replay checkpoint (bad magic)")]
    BadMagic { path: PathBuf },
    #[error(
        "{path}: checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is damaged"
    )]
    Checksum {
        path: PathBuf,
        stored: u32,
        computed: u32,
    },
    #[error("{path}: truncated or inconsistent ({0})", .detail)]
    Corrupt { path: PathBuf, detail: String },
    #[error("{path}: checkpoint holds capacity {found}, this shard is configured for {expected}")]
    Capacity {
        path: PathBuf,
        found: u64,
        expected: usize,
    },
}

/// The header both writers put first: magic, capacity, len, next slot, inserted,
/// limiter inserts and samples, the priorities flag, the largest priority, and the
/// first write-ahead log segment the checkpoint does not hold (0: it holds none of
/// them; see [`set_wal_from`]).
pub(crate) fn header(shard: &ReplayShard, priorities: Option<&(Vec<f64>, f64)>) -> Vec<u8> {
    let (records, _, next_slot, inserted) = shard.ring().parts();
    let mut out = Vec::with_capacity(HEADER_LEN);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&(shard.ring().capacity() as u64).to_le_bytes());
    out.extend_from_slice(&(records.len() as u64).to_le_bytes());
    out.extend_from_slice(&(next_slot as u64).to_le_bytes());
    out.extend_from_slice(&inserted.to_le_bytes());
    out.extend_from_slice(&shard.limiter().inserts().to_le_bytes());
    out.extend_from_slice(&shard.limiter().samples().to_le_bytes());
    out.push(priorities.is_some() as u8);
    out.extend_from_slice(&priorities.map_or(0.0, |p| p.1).to_le_bytes());
    out.extend_from_slice(&0u64.to_le_bytes());
    debug_assert_eq!(out.len(), HEADER_LEN);
    out
}

/// Records in a checkpoint's bytes (header first, checksum not yet appended) that it
/// holds every batch of the log's segments before `segment`: a restore replays only the
/// segments from `segment` on, so a crash between the checkpoint and those segments'
/// removal replays nothing twice.
pub(crate) fn set_wal_from(file: &mut [u8], segment: u64) {
    file[WAL_FROM_AT..WAL_FROM_AT + 8].copy_from_slice(&segment.to_le_bytes());
}

/// Serialises a shard's contents in one go (the shard waits meanwhile; a running
/// service uses [`crate::snapshot`] instead), holding none of a log's segments.
pub fn encode(shard: &ReplayShard) -> Vec<u8> {
    encode_covering(shard, 0)
}

/// [`encode`], holding every log segment before `wal_from`.
pub fn encode_covering(shard: &ReplayShard, wal_from: u64) -> Vec<u8> {
    let (records, keys, _, _) = shard.ring().parts();
    let pri = shard.sampler().priorities(records.len());
    let mut out = header(shard, pri.as_ref());
    set_wal_from(&mut out, wal_from);
    out.reserve(records.len() * (RECORD_SIZE + 16) + 4);
    TransitionRecord::extend_le(records, &mut out);
    for k in keys {
        out.extend_from_slice(&k.to_le_bytes());
    }
    if let Some((p, _)) = &pri {
        for x in p {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Writes a checkpoint atomically.
pub fn save(shard: &ReplayShard, path: &Path) -> Result<(), CheckpointError> {
    save_covering(shard, path, 0)
}

/// Writes a checkpoint atomically that holds every log segment before `wal_from`.
pub fn save_covering(
    shard: &ReplayShard,
    path: &Path,
    wal_from: u64,
) -> Result<(), CheckpointError> {
    let bytes = encode_covering(shard, wal_from);
    deadend_common::atomic_file::write_atomic(path, &bytes).map_err(|source| CheckpointError::Io {
        path: path.into(),
        source,
    })
}

/// Reads a checkpoint into `shard` (whose configuration must match its capacity);
/// returns the first write-ahead log segment it does not hold (0 for a checkpoint of
/// format 2, which did not record it: replay every segment, as then).
pub fn restore(shard: &mut ReplayShard, path: &Path) -> Result<u64, CheckpointError> {
    let bytes = fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.into(),
        source,
    })?;
    let corrupt = |detail: &str| CheckpointError::Corrupt {
        path: path.into(),
        detail: detail.into(),
    };
    let header_len = match bytes.get(..8) {
        Some(m) if m == MAGIC => HEADER_LEN,
        Some(m) if m == MAGIC_V2 => HEADER_LEN_V2,
        Some(_) => return Err(CheckpointError::BadMagic { path: path.into() }),
        None => return Err(corrupt("shorter than a header")),
    };
    if bytes.len() < header_len + 4 {
        return Err(corrupt("shorter than a header"));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes(tail.try_into().unwrap());
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(CheckpointError::Checksum {
            path: path.into(),
            stored,
            computed,
        });
    }
    let u64_at = |o: usize| u64_at(body, o);
    let capacity = u64_at(8);
    if capacity as usize != shard.ring().capacity() {
        return Err(CheckpointError::Capacity {
            path: path.into(),
            found: capacity,
            expected: shard.ring().capacity(),
        });
    }
    // Checked against the capacity before it sizes anything.
    let len = u64_at(16);
    if len > capacity {
        return Err(corrupt("more records than the capacity"));
    }
    let len = len as usize;
    let next_slot = u64_at(24) as usize;
    let inserted = u64_at(32);
    let (lim_inserts, lim_samples) = (u64_at(40), u64_at(48));
    let has_pri = body[56] == 1;
    let max_pri = f64_at(body, 57);
    let wal_from = if header_len == HEADER_LEN {
        u64_at(WAL_FROM_AT)
    } else {
        0
    };
    let mut o = header_len;
    let need = len * (RECORD_SIZE + 8) + if has_pri { len * 8 } else { 0 };
    if body.len() != o + need || len > capacity as usize || next_slot >= capacity as usize {
        return Err(corrupt("sizes do not add up"));
    }
    // A checkpoint is input like any other: records pass the checks an insert makes.
    let records: Vec<TransitionRecord> = body[o..o + len * RECORD_SIZE]
        .chunks_exact(RECORD_SIZE)
        .map(TransitionRecord::read_checked)
        .collect::<Result<_, _>>()
        .map_err(|why| {
            corrupt(&format!(
                "a stored record fails validation ({})",
                why.name()
            ))
        })?;
    o += len * RECORD_SIZE;
    let keys: Vec<u64> = (0..len).map(|i| u64_at(o + 8 * i)).collect();
    o += len * 8;
    let pri: Vec<f64> = if has_pri {
        (0..len).map(|i| f64_at(body, o + 8 * i)).collect()
    } else {
        Vec::new()
    };
    let usable = |p: f64| p.is_finite() && p >= 0.0;
    if !pri.iter().all(|&p| usable(p)) || (has_pri && !usable(max_pri)) {
        return Err(corrupt("a priority is negative or not finite"));
    }
    shard.restore_parts(
        records,
        keys,
        next_slot,
        inserted,
        &pri,
        max_pri,
        lim_inserts,
        lim_samples,
    );
    Ok(wal_from)
}
