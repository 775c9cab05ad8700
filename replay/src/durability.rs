//! What a running shard keeps on disk (issue 15): its checkpoint, restored on start and
//! written every `interval_s` without stopping the shard ([`crate::snapshot`]), and the
//! optional write-ahead log ([`crate::wal`]) of the batches stored since.
//!
//! ```text
//!  start:   restore shard-I.ckpt ─▶ replay wal-I/ segments ─▶ open a new segment
//!  insert:  store ─▶ append to the log ─▶ acknowledge
//!  every interval: new segment ─▶ snapshot, a chunk a turn ─▶ file in place ─▶ drop older segments
//!  stop:    fsync the log (without a log: the checkpoint in one go)
//! ```
//!
//! Each checkpoint records the first segment it does not hold, and a restore replays
//! only the segments from there: a crash after a checkpoint is in place but before the
//! older segments are removed replays nothing twice (the failpoint
//! `replay.before-wal-drop` crashes a shard in that window for the tests).
//!
//! A periodic checkpoint or a log write that fails is logged and counted and the shard
//! goes on (the previous checkpoint file stays; an unlogged batch is not acknowledged).
//! The stop's fsync of the log, or without a log its checkpoint, must succeed, or the
//! shard exits with the error.

use crate::checkpoint;
use crate::ledger::{self, Ledger};
use crate::metrics::ShardMetrics;
use crate::shard::ReplayShard;
use crate::snapshot::{BackgroundCheckpoint, CHUNK_RECORDS, Progress};
use crate::wal::{self, WriteAheadLog};
use anyhow::Context;
use deadend_common::config::replay::ServiceConfig;
use std::path::PathBuf;
use std::time::{Duration, Instant};

pub(crate) struct Durability {
    /// `shard-I.ckpt` (none: nothing is kept).
    path: Option<PathBuf>,
    interval: Duration,
    last_begun: Instant,
    /// The periodic checkpoint being copied or written, and the first log segment it
    /// does not hold.
    in_progress: Option<(BackgroundCheckpoint, Option<u64>)>,
    wal: Option<WriteAheadLog>,
    /// The acknowledged-transition ledger of this incarnation.
    ledger: Option<Ledger>,
    /// Checkpoints written.
    pub(crate) checkpoints: u64,
}

impl Durability {
    /// Restores the checkpoint, then the log's batches, into `store`, checks earlier
    /// incarnations' ledgers against that and starts incarnation `epoch`'s; returns the
    /// transitions it then holds.
    pub(crate) fn open(
        cfg: &ServiceConfig,
        store: &mut ReplayShard,
        epoch: u64,
    ) -> anyhow::Result<(Self, usize)> {
        let path = cfg.checkpoint_path();
        let mut wal_from = 0;
        if let Some(path) = &path {
            if path.exists() {
                wal_from = checkpoint::restore(store, path)
                    .with_context(|| format!("cannot restore shard {}", cfg.shard))?;
                tracing::info!(path = %path.display(), transitions = store.len(), "restored checkpoint");
            }
            std::fs::create_dir_all(path.parent().expect("file in a dir"))
                .with_context(|| format!("cannot create checkpoint dir for {}", path.display()))?;
        }
        // What came in after that checkpoint; the records pass the checks an insert makes.
        let wal = match cfg.wal_dir() {
            Some(dir) => {
                let before = store.len();
                let stats = wal::replay(&dir, wal_from, |batch| {
                    let _ = store.insert_batch(batch);
                })?;
                if stats.segments > 0 {
                    tracing::info!(
                        batches = stats.batches,
                        damaged_frames = stats.damaged,
                        added = store.len() - before,
                        "replayed the write-ahead log"
                    );
                }
                let fsync = Duration::from_secs_f64(cfg.checkpoint.fsync_interval_s);
                let mut log = WriteAheadLog::open(&dir, fsync, wal_from)?;
                if stats.covered > 0 {
                    // The last run stopped between its checkpoint and their removal.
                    let removed = log.truncate_before(wal_from)?;
                    tracing::info!(
                        segments = removed,
                        "removed write-ahead log segments the checkpoint already holds"
                    );
                }
                Some(log)
            }
            None => None,
        };
        let ledger = match cfg.ledger_dir() {
            Some(dir) => Some(open_ledger(&dir, epoch, store)?),
            None => None,
        };
        let durability = Self {
            path,
            interval: Duration::from_secs_f64(cfg.checkpoint.interval_s),
            last_begun: Instant::now(),
            in_progress: None,
            wal,
            ledger,
            checkpoints: 0,
        };
        Ok((durability, store.len()))
    }

    /// Logs a batch the shard stored; whether it may be acknowledged (always, without
    /// a log).
    pub(crate) fn log(&mut self, batch: &[u8], metrics: &ShardMetrics) -> bool {
        let Some(w) = self.wal.as_mut() else {
            return true;
        };
        w.append(batch)
            .inspect_err(|e| {
                metrics.wal_failures.inc();
                tracing::error!(error = %e, "write-ahead log append failed");
            })
            .is_ok()
    }

    /// Notes in the ledger, when it is on, that `count` records of batch `seq` of
    /// `actor` were stored from key `first_key` on; whether the batch may be
    /// acknowledged (a line the ledger could not write leaves it unacknowledged).
    pub(crate) fn note_stored(
        &mut self,
        store: &ReplayShard,
        (actor, seq): (u32, u32),
        first_key: u64,
        count: u32,
        metrics: &ShardMetrics,
    ) -> bool {
        let Some(l) = self.ledger.as_mut() else {
            return true;
        };
        l.append(store.ring(), actor, seq, first_key, count)
            .inspect_err(|e| {
                metrics.ledger_failures.inc();
                tracing::error!(error = %e, path = %l.path().display(), "ledger append failed");
            })
            .is_ok()
    }

    /// A turn's share: the log's fsync when due, a periodic checkpoint begun when due,
    /// and a chunk of the one in progress.
    pub(crate) fn turn(&mut self, store: &ReplayShard, metrics: &ShardMetrics) {
        if let Some(w) = self.wal.as_mut()
            && let Err(e) = w.sync_if_due()
        {
            metrics.wal_failures.inc();
            tracing::error!(error = %e, "write-ahead log fsync failed");
        }
        if self.in_progress.is_none()
            && !self.interval.is_zero()
            && self.last_begun.elapsed() >= self.interval
        {
            self.last_begun = Instant::now();
            self.begin(store, metrics);
        }
        self.advance(store, metrics);
    }

    fn begin(&mut self, store: &ReplayShard, metrics: &ShardMetrics) {
        let Some(path) = &self.path else {
            return;
        };
        // The log starts a new segment at the snapshot's moment: the ones before it
        // hold nothing the checkpoint will not.
        let keep_from = match self.wal.as_mut().map(|w| w.rotate()).transpose() {
            Ok(k) => k,
            Err(e) => {
                metrics.checkpoint_failures.inc();
                tracing::error!(error = %e, "cannot start a write-ahead log segment; no checkpoint this interval");
                return;
            }
        };
        let mut bg = BackgroundCheckpoint::begin(store, path);
        if let Some(k) = keep_from {
            bg.cover_wal_before(k);
        }
        self.in_progress = Some((bg, keep_from));
    }

    fn advance(&mut self, store: &ReplayShard, metrics: &ShardMetrics) {
        let Some((bg, keep_from)) = self.in_progress.as_mut() else {
            return;
        };
        match bg.advance(store, CHUNK_RECORDS) {
            Progress::Copying | Progress::Writing => {}
            // The snapshot is now of a later moment: the log's batches since the old
            // one are in it, so they go into a segment of their own too.
            Progress::Restarted => {
                if let Some(w) = self.wal.as_mut() {
                    match w.rotate() {
                        Ok(k) => {
                            *keep_from = Some(k);
                            bg.cover_wal_before(k);
                        }
                        Err(e) => {
                            self.in_progress = None;
                            metrics.checkpoint_failures.inc();
                            tracing::error!(error = %e, "cannot start a write-ahead log segment; checkpoint abandoned");
                        }
                    }
                }
            }
            Progress::Written(r) => {
                let keep_from = *keep_from;
                self.in_progress = None;
                self.drop_segments_before(keep_from);
                self.checkpoints += 1;
                metrics.checkpoint_seconds.observe(r.seconds);
                metrics.last_checkpoint_seconds.set(r.seconds);
                metrics
                    .checkpoint_pause_seconds
                    .set(r.longest_pause.as_secs_f64());
                tracing::info!(
                    size = r.transitions,
                    secs = r.seconds,
                    longest_pause_ms = r.longest_pause.as_secs_f64() * 1e3,
                    restarts = r.restarts,
                    "checkpoint written"
                );
            }
            Progress::Failed(e) => {
                self.in_progress = None;
                metrics.checkpoint_failures.inc();
                tracing::error!(error = %e, "checkpoint failed; the previous one stays, retrying at the next interval");
            }
        }
    }

    fn drop_segments_before(&mut self, keep_from: Option<u64>) {
        let (Some(w), Some(k)) = (self.wal.as_mut(), keep_from) else {
            return;
        };
        deadend_common::failpoint::hit("replay.before-wal-drop");
        if let Err(e) = w.truncate_before(k) {
            tracing::warn!(error = %e, "cannot remove old write-ahead log segments (the checkpoint records that it holds them: a restart skips them)");
        }
    }

    /// The stop: with the log, its fsync (everything since the last checkpoint is in
    /// it, and a start replays it), so that the shard exits at once; without it, the
    /// checkpoint, written whole after any in progress.
    pub(crate) fn finish(
        &mut self,
        store: &ReplayShard,
        metrics: &ShardMetrics,
    ) -> anyhow::Result<()> {
        let Some(path) = self.path.clone() else {
            return Ok(());
        };
        if let Some(w) = self.wal.as_mut() {
            // A full ring's checkpoint takes seconds (2.8 s for 1 M records here), past
            // the 2 s a role has after SIGTERM. A periodic one half copied is dropped
            // (the old file and every segment stay, as after a kill).
            if let Some((bg, _)) = self.in_progress.take() {
                bg.abandon();
            }
            w.sync()
                .context("the write-ahead log's fsync on shutdown failed")?;
            tracing::info!(path = %path.display(), size = store.len(), "stopped on the write-ahead log; the next start replays it");
            return Ok(());
        }
        if let Some((bg, _)) = self.in_progress.take() {
            let _ = bg.finish(store);
        }
        let keep_from = self.wal.as_mut().map(|w| w.rotate()).transpose()?;
        let start = Instant::now();
        checkpoint::save_covering(store, &path, keep_from.unwrap_or(0))
            .context("the checkpoint on shutdown failed")?;
        let secs = start.elapsed().as_secs_f64();
        metrics.checkpoint_seconds.observe(secs);
        metrics.last_checkpoint_seconds.set(secs);
        self.checkpoints += 1;
        self.drop_segments_before(keep_from);
        tracing::info!(path = %path.display(), size = store.len(), secs, "checkpoint written");
        Ok(())
    }
}

/// Checks the earlier incarnations' ledgers in `dir` against the restored `store`, then
/// opens incarnation `epoch`'s.
fn open_ledger(dir: &std::path::Path, epoch: u64, store: &ReplayShard) -> anyhow::Result<Ledger> {
    let verdict = ledger::check_restored(dir, epoch, store.ring())
        .with_context(|| format!("cannot check the ledgers in {}", dir.display()))?;
    if let Some(v) = verdict {
        if v.clean() {
            tracing::info!(
                acked = v.acked_records,
                present = v.present,
                evicted = v.evicted,
                "ledger: every acknowledged transition restored"
            );
        } else {
            tracing::error!(
                acked = v.acked_records,
                lost = v.lost,
                altered = v.altered,
                duplicates = v.duplicates,
                "ledger: acknowledged transitions missing or changed after the restore"
            );
        }
    }
    Ledger::create(dir, epoch)
        .with_context(|| format!("cannot start a ledger in {}", dir.display()))
}
