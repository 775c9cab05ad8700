//! A shard checkpoint taken while the shard keeps running (issue 15, "Checkpoint stall").
//!
//! Keys, priorities and counters (16 bytes a transition) are copied when the snapshot
//! begins; the records (416 bytes each) a chunk per service turn, in the order in which
//! the ring will overwrite them. Inserts overwrite slots from the write head onwards, and
//! the copy starts at the write head too, so as long as it stays ahead (a chunk a turn
//! is far more than the inserts of a turn) every record it copies is still the one the
//! shard held when the snapshot began. Should inserts ever overtake it, [`Snapshot::step`]
//! says so and the caller begins again. The finished bytes are exactly what
//! [`crate::checkpoint::encode`] gives for the shard as it was at the start, so the
//! reader and the file format do not change; a thread then checksums and writes them.
//!
//! ```text
//!  slot:   0 ─────────────── write head ───────────── len
//!          ···copied last···│▶ copied first ▶ ▶ ▶ ▶ ▶│
//!                           └ inserts overwrite from here, behind the copy
//! ```

use crate::checkpoint::{CheckpointError, HEADER_LEN, header, set_wal_from};
use crate::shard::ReplayShard;
use deadend_common::wire::RECORD_SIZE;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Inserts overtook the copy: the records still to copy are no longer the snapshot's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("inserts overwrote records the checkpoint had not copied yet")]
pub struct Overtaken;

/// A checkpoint being copied out of a running shard.
pub struct Snapshot {
    /// The file without its checksum; records are filled in as they are copied.
    bytes: Vec<u8>,
    len: usize,
    capacity: usize,
    /// Slot copied first: the ring's write head when the snapshot began.
    first: usize,
    copied: usize,
    inserted_at_start: u64,
}

impl Snapshot {
    /// Copies everything but the records (a few milliseconds for a million
    /// transitions).
    pub fn begin(shard: &ReplayShard) -> Self {
        let (records, keys, next_slot, inserted) = shard.ring().parts();
        let len = records.len();
        let capacity = shard.ring().capacity();
        let pri = shard.sampler().priorities(len);
        let records_at = HEADER_LEN;
        let keys_at = records_at + len * RECORD_SIZE;
        let total = keys_at + len * 8 + if pri.is_some() { len * 8 } else { 0 };
        // Zeroed memory comes from the kernel untouched, so this costs nothing up
        // front; the pages are faulted in as the chunks are copied.
        let mut bytes = vec![0u8; total + 4]; // the checksum goes last
        bytes[..HEADER_LEN].copy_from_slice(&header(shard, pri.as_ref()));
        for (dst, k) in bytes[keys_at..keys_at + len * 8]
            .chunks_exact_mut(8)
            .zip(keys)
        {
            dst.copy_from_slice(&k.to_le_bytes());
        }
        if let Some((p, _)) = &pri {
            let at = keys_at + len * 8;
            for (dst, x) in bytes[at..at + len * 8].chunks_exact_mut(8).zip(p) {
                dst.copy_from_slice(&x.to_le_bytes());
            }
        }
        Self {
            bytes,
            len,
            capacity,
            // Not full: the ring appends, then wraps to slot 0 (= len mod len).
            first: if len == 0 { 0 } else { next_slot % len },
            copied: 0,
            inserted_at_start: inserted,
        }
    }

    /// Records of the snapshot that inserts since [`Snapshot::begin`] have overwritten:
    /// they first fill the free slots, then overwrite in copy order.
    fn overwritten(&self, shard: &ReplayShard) -> usize {
        let since = shard.ring().inserted() - self.inserted_at_start;
        let free = (self.capacity - self.len) as u64;
        since.saturating_sub(free).min(self.len as u64) as usize
    }

    /// Copies up to `chunk` more records from `shard` (the one passed to `begin`);
    /// returns whether all are in.
    pub fn step(&mut self, shard: &ReplayShard, chunk: usize) -> Result<bool, Overtaken> {
        if self.overwritten(shard) > self.copied {
            return Err(Overtaken);
        }
        let (records, ..) = shard.ring().parts();
        let n = chunk.min(self.len - self.copied);
        for i in self.copied..self.copied + n {
            let slot = (self.first + i) % self.len;
            let at = HEADER_LEN + slot * RECORD_SIZE;
            records[slot].write_to(&mut self.bytes[at..at + RECORD_SIZE]);
        }
        self.copied += n;
        Ok(self.is_complete())
    }

    pub fn is_complete(&self) -> bool {
        self.copied == self.len
    }

    /// Transitions in the snapshot.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Records that the checkpoint holds every write-ahead log segment before `segment`.
    pub fn set_wal_from(&mut self, segment: u64) {
        set_wal_from(&mut self.bytes, segment);
    }

    /// The file's bytes, checksum appended. Panics if records are still to copy.
    pub fn into_file_bytes(mut self) -> Vec<u8> {
        assert!(self.is_complete(), "snapshot taken before it was complete");
        let body = self.bytes.len() - 4;
        let crc = crc32fast::hash(&self.bytes[..body]);
        self.bytes[body..].copy_from_slice(&crc.to_le_bytes());
        self.bytes
    }
}

/// Records copied per service turn: 6.7 MB, a few milliseconds.
pub const CHUNK_RECORDS: usize = 16_384;

/// What one [`BackgroundCheckpoint::advance`] left it doing.
#[derive(Debug)]
pub enum Progress {
    Copying,
    /// Inserts overtook the copy, which began again from the shard as it is now.
    Restarted,
    Writing,
    /// The file is in place.
    Written(CheckpointReport),
    /// Writing failed; the previous checkpoint file is untouched.
    Failed(CheckpointError),
}

/// A finished checkpoint's figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckpointReport {
    pub transitions: usize,
    /// From begin to the file in place.
    pub seconds: f64,
    /// The longest the shard waited on it in one turn (begin or a chunk).
    pub longest_pause: Duration,
    /// Times inserts overtook the copy and it began again.
    pub restarts: u32,
}

enum Stage {
    Copying(Snapshot),
    Writing(JoinHandle<std::io::Result<()>>, usize),
    Done,
}

/// A checkpoint of a running shard: copied a chunk a turn, then written atomically by
/// a thread of its own while the shard goes on.
pub struct BackgroundCheckpoint {
    path: PathBuf,
    /// The first write-ahead log segment the checkpoint does not hold (0: none held).
    wal_from: u64,
    stage: Stage,
    started: Instant,
    longest_pause: Duration,
    restarts: u32,
}

impl BackgroundCheckpoint {
    pub fn begin(shard: &ReplayShard, path: &Path) -> Self {
        let t = Instant::now();
        let snapshot = Snapshot::begin(shard);
        Self {
            path: path.to_path_buf(),
            wal_from: 0,
            stage: Stage::Copying(snapshot),
            started: t,
            longest_pause: t.elapsed(),
            restarts: 0,
        }
    }

    /// Records in the file that it holds every write-ahead log segment before
    /// `segment` (set it again after [`Progress::Restarted`]: the snapshot is then of a
    /// later moment).
    pub fn cover_wal_before(&mut self, segment: u64) {
        self.wal_from = segment;
    }

    /// One turn's share of the work: a chunk of records, or a look at the writer.
    pub fn advance(&mut self, shard: &ReplayShard, chunk: usize) -> Progress {
        match std::mem::replace(&mut self.stage, Stage::Done) {
            Stage::Copying(mut snap) => {
                let t = Instant::now();
                let step = snap.step(shard, chunk);
                self.longest_pause = self.longest_pause.max(t.elapsed());
                match step {
                    Ok(false) => self.stage = Stage::Copying(snap),
                    Ok(true) => {
                        snap.set_wal_from(self.wal_from);
                        let path = self.path.clone();
                        let n = snap.len();
                        let spawned = std::thread::Builder::new()
                            .name("replay-checkpoint".into())
                            .spawn(move || {
                                deadend_common::atomic_file::write_atomic(
                                    &path,
                                    &snap.into_file_bytes(),
                                )
                            });
                        match spawned {
                            Ok(handle) => self.stage = Stage::Writing(handle, n),
                            Err(source) => return self.failed(source),
                        }
                    }
                    Err(Overtaken) => {
                        self.restarts += 1;
                        let t = Instant::now();
                        self.stage = Stage::Copying(Snapshot::begin(shard));
                        self.longest_pause = self.longest_pause.max(t.elapsed());
                        return Progress::Restarted;
                    }
                }
                Progress::Copying
            }
            Stage::Writing(handle, n) if handle.is_finished() => match handle.join() {
                Ok(Ok(())) => Progress::Written(CheckpointReport {
                    transitions: n,
                    seconds: self.started.elapsed().as_secs_f64(),
                    longest_pause: self.longest_pause,
                    restarts: self.restarts,
                }),
                Ok(Err(source)) => self.failed(source),
                Err(_) => self.failed(std::io::Error::other("the checkpoint writer panicked")),
            },
            writing @ Stage::Writing(..) => {
                self.stage = writing;
                Progress::Writing
            }
            Stage::Done => Progress::Failed(CheckpointError::Io {
                path: self.path.clone(),
                source: std::io::Error::other("checkpoint advanced after it ended"),
            }),
        }
    }

    fn failed(&self, source: std::io::Error) -> Progress {
        Progress::Failed(CheckpointError::Io {
            path: self.path.clone(),
            source,
        })
    }

    /// Ends it unfinished: a copy is dropped; a write already begun is waited for, since
    /// it would otherwise land later, over whatever checkpoint comes next.
    pub fn abandon(self) {
        if let Stage::Writing(handle, _) = self.stage {
            let _ = handle.join();
        }
    }

    /// Advances until written or failed (a shard stopping waits for its last one).
    pub fn finish(mut self, shard: &ReplayShard) -> Result<CheckpointReport, CheckpointError> {
        loop {
            match self.advance(shard, usize::MAX) {
                Progress::Written(r) => return Ok(r),
                Progress::Failed(e) => return Err(e),
                Progress::Writing => std::thread::sleep(Duration::from_millis(1)),
                Progress::Copying | Progress::Restarted => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkpoint;
    use deadend_common::config::replay::ShardConfig;
    use deadend_common::testkit::record;
    use rand::SeedableRng;

    fn shard(capacity: usize, prioritized: bool) -> ReplayShard {
        use deadend_common::config::replay::SamplerConfig;
        ReplayShard::new(&ShardConfig {
            capacity,
            batch_size: 8,
            sampler: if prioritized {
                SamplerConfig::prioritized()
            } else {
                SamplerConfig::Uniform
            },
            rate_limiter: deadend_common::config::replay::RateLimiterConfig {
                min_size_to_sample: 10,
                ..Default::default()
            },
        })
        .unwrap()
    }

    /// Inserts `n` records numbered from `from`, then samples and updates priorities, so
    /// that every part of the file moves.
    fn churn(s: &mut ReplayShard, from: u32, n: u32) {
        for i in from..from + n {
            s.insert(record(i));
        }
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(from as u64);
        let mut out = Vec::new();
        if s.try_sample(8, &mut rng, &mut out) {
            let ups: Vec<(u64, f64)> = out.iter().map(|it| (it.key, 0.5)).collect();
            s.update_priorities(&ups);
        }
    }

    #[test]
    fn a_snapshot_taken_in_chunks_while_inserts_go_on_is_the_shard_at_its_start() {
        for (capacity, filled, prioritized) in [
            (1000, 1000 + 377, true), // full and wrapped
            (1000, 600, true),        // not full: inserts fill the free slots first
            (1000, 1000 + 377, false),
            (1000, 0, true),
        ] {
            let mut s = shard(capacity, prioritized);
            churn(&mut s, 0, filled);
            let expected = checkpoint::encode(&s);
            let mut snap = Snapshot::begin(&s);
            let mut turns = 0;
            while !snap.step(&s, 50).unwrap() {
                // A turn's worth of inserts between chunks, fewer than a chunk.
                churn(&mut s, 10_000 + turns * 40, 40);
                turns += 1;
            }
            assert_eq!(snap.len(), filled.min(capacity as u32) as usize);
            assert_eq!(
                snap.into_file_bytes(),
                expected,
                "capacity {capacity}, {filled} inserted, prioritized {prioritized}"
            );
        }
    }

    #[test]
    fn inserts_that_overtake_the_copy_are_caught_not_written() {
        let mut s = shard(100, true);
        churn(&mut s, 0, 150);
        let mut snap = Snapshot::begin(&s);
        assert_eq!(snap.step(&s, 10), Ok(false));
        // 11 inserts overwrite the 10 copied records and one not yet copied.
        churn(&mut s, 1000, 11);
        assert_eq!(snap.step(&s, 10), Err(Overtaken));
    }

    #[test]
    fn inserts_into_free_slots_do_not_overtake() {
        let mut s = shard(100, true);
        churn(&mut s, 0, 50);
        let expected = checkpoint::encode(&s);
        let mut snap = Snapshot::begin(&s);
        churn(&mut s, 1000, 50); // fills the free slots, overwrites nothing
        assert_eq!(snap.step(&s, 100), Ok(true));
        assert_eq!(snap.into_file_bytes(), expected);
    }

    #[test]
    fn a_background_checkpoint_writes_a_file_the_reader_restores() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("shard-0.ckpt");
        let mut s = shard(500, true);
        churn(&mut s, 0, 700);
        let expected = checkpoint::encode(&s);
        let mut bg = BackgroundCheckpoint::begin(&s, &path);
        let mut turns = 0;
        let report = loop {
            match bg.advance(&s, 64) {
                Progress::Written(r) => break r,
                Progress::Failed(e) => panic!("{e}"),
                Progress::Copying | Progress::Writing | Progress::Restarted => {}
            }
            churn(&mut s, 5000 + turns * 10, 10);
            turns += 1;
            assert!(turns < 100_000, "the writer never finished");
        };
        assert_eq!(report.transitions, 500);
        assert!(turns >= 500 / 64, "copied in chunks, not at once");
        assert_eq!(std::fs::read(&path).unwrap(), expected);
        let mut back = shard(500, true);
        checkpoint::restore(&mut back, &path).unwrap();
        assert_eq!(checkpoint::encode(&back), expected);
    }

    #[test]
    fn a_checkpoint_that_cannot_be_written_fails_and_leaves_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("shard-0.ckpt");
        let mut s = shard(100, false);
        churn(&mut s, 0, 100);
        BackgroundCheckpoint::begin(&s, &path).finish(&s).unwrap();
        let old = std::fs::read(&path).unwrap();
        churn(&mut s, 100, 30);
        // A folder where the temporary file would go: the write fails.
        std::fs::create_dir(deadend_common::atomic_file::partial_path(&path)).unwrap();
        let err = BackgroundCheckpoint::begin(&s, &path)
            .finish(&s)
            .unwrap_err();
        assert!(err.to_string().contains("shard-0.ckpt"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), old);
    }
}
