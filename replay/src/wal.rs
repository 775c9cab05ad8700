//! The shard's write-ahead log (issue 15, "Durable replay"): every batch the shard
//! stores is appended to the log before the shard acknowledges it, so what actors were
//! told is stored survives kill -9 (the page cache outlives the process; an fsync every
//! `fsync_interval_s` bounds what a power loss takes).
//!
//! ```text
//!  DIR/wal/wal-000000000007.log   frame: magic "WAL1" u32 · length u32 · CRC-32 u32 · batch
//!  DIR/wal/wal-000000000008.log   ← appends go here
//! ```
//!
//! A checkpoint begins by starting a new segment, records that segment's index in its
//! file, and once the file is in place the segments before it are deleted: on start a
//! shard restores its checkpoint and replays the segments from that index on, oldest
//! first (any older one left by a crash before the deletion is skipped, then removed). A frame cut short by a crash, or one whose
//! checksum fails, ends its segment's replay and is counted.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const FRAME_MAGIC: u32 = u32::from_le_bytes(*b"WAL1");
const FRAME_HEADER: usize = 12;
/// A frame claiming more than this is damage, not a batch (a batch is at most a few
/// megabytes).
const MAX_FRAME: usize = 64 << 20;

#[derive(Debug, thiserror::Error)]
#[error("{path}: {source}")]
pub struct WalError {
    pub path: PathBuf,
    pub source: io::Error,
}

fn err(path: &Path) -> impl FnOnce(io::Error) -> WalError + '_ {
    move |source| WalError {
        path: path.to_path_buf(),
        source,
    }
}

/// What a replay found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReplayStats {
    pub segments: usize,
    pub batches: u64,
    /// Segments before the replay's first, skipped: the checkpoint holds them.
    pub covered: usize,
    /// Frames cut short or failing their checksum (each ends its segment).
    pub damaged: usize,
}

/// The log of one shard.
pub struct WriteAheadLog {
    dir: PathBuf,
    file: File,
    segment: u64,
    fsync_every: Duration,
    last_sync: Instant,
    unsynced: bool,
    frame: Vec<u8>,
}

fn segment_path(dir: &Path, index: u64) -> PathBuf {
    dir.join(format!("wal-{index:012}.log"))
}

/// Segment indices in `dir`, oldest first.
fn segments(dir: &Path) -> Result<Vec<u64>, WalError> {
    let mut out: Vec<u64> = match fs::read_dir(dir) {
        Ok(d) => d
            .flatten()
            .filter_map(|e| {
                let name = e.file_name();
                let n = name.to_str()?.strip_prefix("wal-")?.strip_suffix(".log")?;
                n.parse().ok()
            })
            .collect(),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(err(dir)(e)),
    };
    out.sort_unstable();
    Ok(out)
}

/// Hands every intact batch in `dir`'s segments from index `from` on to `insert`,
/// oldest first.
pub fn replay(
    dir: &Path,
    from: u64,
    mut insert: impl FnMut(&[u8]),
) -> Result<ReplayStats, WalError> {
    let mut stats = ReplayStats::default();
    for index in segments(dir)? {
        if index < from {
            stats.covered += 1;
            continue;
        }
        let path = segment_path(dir, index);
        let bytes = fs::read(&path).map_err(err(&path))?;
        stats.segments += 1;
        let mut at = 0;
        while at < bytes.len() {
            let Some(header) = bytes.get(at..at + FRAME_HEADER) else {
                stats.damaged += 1;
                break;
            };
            let word = |i: usize| u32::from_le_bytes(header[i..i + 4].try_into().expect("4"));
            let (magic, len, crc) = (word(0), word(4) as usize, word(8));
            let body = bytes.get(at + FRAME_HEADER..(at + FRAME_HEADER).saturating_add(len));
            match body {
                Some(body)
                    if magic == FRAME_MAGIC && len <= MAX_FRAME && crc32fast::hash(body) == crc =>
                {
                    insert(body);
                    stats.batches += 1;
                    at += FRAME_HEADER + len;
                }
                _ => {
                    tracing::warn!(path = %path.display(), offset = at, "damaged write-ahead log frame; the rest of this segment is skipped");
                    stats.damaged += 1;
                    break;
                }
            }
        }
    }
    Ok(stats)
}

impl WriteAheadLog {
    /// Opens `dir` for appends in a new segment after those already there and at
    /// least at `at_least` (the checkpoint's first segment not held: replay first), so
    /// a segment index is never used twice.
    pub fn open(dir: &Path, fsync_interval: Duration, at_least: u64) -> Result<Self, WalError> {
        fs::create_dir_all(dir).map_err(err(dir))?;
        let next = segments(dir)?.last().map_or(0, |i| i + 1).max(at_least);
        let path = segment_path(dir, next);
        let file = Self::create(&path)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            file,
            segment: next,
            fsync_every: fsync_interval,
            last_sync: Instant::now(),
            unsynced: false,
            frame: Vec::new(),
        })
    }

    fn create(path: &Path) -> Result<File, WalError> {
        OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(err(path))
    }

    /// Appends one batch in a single write(2); with a zero interval, fsyncs it too.
    pub fn append(&mut self, batch: &[u8]) -> Result<(), WalError> {
        self.frame.clear();
        self.frame.extend_from_slice(&FRAME_MAGIC.to_le_bytes());
        self.frame
            .extend_from_slice(&(batch.len() as u32).to_le_bytes());
        self.frame
            .extend_from_slice(&crc32fast::hash(batch).to_le_bytes());
        self.frame.extend_from_slice(batch);
        let path = segment_path(&self.dir, self.segment);
        self.file.write_all(&self.frame).map_err(err(&path))?;
        self.unsynced = true;
        if self.fsync_every.is_zero() {
            self.sync()?;
        }
        Ok(())
    }

    /// fsync when the interval has passed since the last one and something is unsynced.
    pub fn sync_if_due(&mut self) -> Result<(), WalError> {
        if self.unsynced && self.last_sync.elapsed() >= self.fsync_every {
            self.sync()?;
        }
        Ok(())
    }

    pub fn sync(&mut self) -> Result<(), WalError> {
        let path = segment_path(&self.dir, self.segment);
        self.file.sync_data().map_err(err(&path))?;
        self.unsynced = false;
        self.last_sync = Instant::now();
        Ok(())
    }

    /// Starts a new segment (a checkpoint is beginning); returns its index: once that
    /// checkpoint is in place, the segments before it can go.
    pub fn rotate(&mut self) -> Result<u64, WalError> {
        self.sync()?;
        let next = self.segment + 1;
        self.file = Self::create(&segment_path(&self.dir, next))?;
        self.segment = next;
        Ok(next)
    }

    /// Deletes the segments before `keep_from` (a checkpoint holds their batches).
    pub fn truncate_before(&mut self, keep_from: u64) -> Result<usize, WalError> {
        let mut removed = 0;
        for index in segments(&self.dir)? {
            if index < keep_from {
                let path = segment_path(&self.dir, index);
                fs::remove_file(&path).map_err(err(&path))?;
                removed += 1;
            }
        }
        Ok(removed)
    }

    /// Bytes in the segments on disk.
    pub fn bytes(&self) -> u64 {
        segments(&self.dir)
            .unwrap_or_default()
            .iter()
            .filter_map(|&i| fs::metadata(segment_path(&self.dir, i)).ok())
            .map(|m| m.len())
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(dir: &Path) -> (Vec<Vec<u8>>, ReplayStats) {
        let mut got = Vec::new();
        let stats = replay(dir, 0, |b| got.push(b.to_vec())).unwrap();
        (got, stats)
    }

    #[test]
    fn batches_come_back_in_order_across_segments_and_reopens() {
        let dir = tempfile::tempdir().unwrap();
        let mut wal = WriteAheadLog::open(dir.path(), Duration::from_secs(1), 0).unwrap();
        wal.append(b"one").unwrap();
        wal.rotate().unwrap();
        wal.append(b"two").unwrap();
        drop(wal);
        let mut wal = WriteAheadLog::open(dir.path(), Duration::ZERO, 0).unwrap();
        wal.append(b"three").unwrap();
        let (got, stats) = all(dir.path());
        assert_eq!(got, [b"one".to_vec(), b"two".to_vec(), b"three".to_vec()]);
        assert_eq!((stats.segments, stats.batches, stats.damaged), (3, 3, 0));
    }

    #[test]
    fn a_frame_cut_short_or_damaged_ends_its_segment_only() {
        let dir = tempfile::tempdir().unwrap();
        let mut wal = WriteAheadLog::open(dir.path(), Duration::ZERO, 0).unwrap();
        wal.append(b"kept").unwrap();
        wal.append(b"torn by the crash").unwrap();
        wal.rotate().unwrap();
        wal.append(b"next segment").unwrap();
        let first = segment_path(dir.path(), 0);
        let len = fs::metadata(&first).unwrap().len();
        OpenOptions::new()
            .write(true)
            .open(&first)
            .unwrap()
            .set_len(len - 3)
            .unwrap();
        let (got, stats) = all(dir.path());
        assert_eq!(got, [b"kept".to_vec(), b"next segment".to_vec()]);
        assert_eq!(stats.damaged, 1);
        // A flipped byte fails the checksum.
        let second = segment_path(dir.path(), 1);
        let mut bytes = fs::read(&second).unwrap();
        *bytes.last_mut().unwrap() ^= 1;
        fs::write(&second, bytes).unwrap();
        let (got, stats) = all(dir.path());
        assert_eq!(got, [b"kept".to_vec()]);
        assert_eq!(stats.damaged, 2);
        // A length field claiming gigabytes is damage, not an allocation.
        let mut huge = fs::read(&first).unwrap();
        huge[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        fs::write(&first, huge).unwrap();
        assert_eq!(all(dir.path()).1.batches, 0);
    }

    #[test]
    fn truncation_removes_only_segments_a_checkpoint_holds() {
        let dir = tempfile::tempdir().unwrap();
        let mut wal = WriteAheadLog::open(dir.path(), Duration::ZERO, 0).unwrap();
        wal.append(b"before").unwrap();
        let keep = wal.rotate().unwrap();
        wal.append(b"after").unwrap();
        assert_eq!(wal.truncate_before(keep).unwrap(), 1);
        assert_eq!(all(dir.path()).0, [b"after".to_vec()]);
        assert!(wal.bytes() > 0);
    }

    #[test]
    fn a_replay_from_a_checkpoints_segment_skips_those_it_holds() {
        let dir = tempfile::tempdir().unwrap();
        let mut wal = WriteAheadLog::open(dir.path(), Duration::ZERO, 0).unwrap();
        wal.append(b"held by the checkpoint").unwrap();
        let from = wal.rotate().unwrap();
        wal.append(b"after it").unwrap();
        drop(wal);
        let mut got = Vec::new();
        let stats = replay(dir.path(), from, |b| got.push(b.to_vec())).unwrap();
        assert_eq!(got, [b"after it".to_vec()]);
        assert_eq!((stats.segments, stats.covered), (1, 1));
        // Every segment gone (a folder emptied by hand): the next index is still past
        // the checkpoint's, so what comes next is not skipped on the next start.
        fs::remove_dir_all(dir.path()).unwrap();
        let mut wal = WriteAheadLog::open(dir.path(), Duration::ZERO, from + 5).unwrap();
        wal.append(b"new").unwrap();
        let mut got = Vec::new();
        replay(dir.path(), from + 5, |b| got.push(b.to_vec())).unwrap();
        assert_eq!(got, [b"new".to_vec()]);
    }
}
