//! How long a shard's checkpoint holds up its inserts and samples (issue 15,
//! "Checkpoint stall"): a full shard (1,000,000 transitions, prioritized so that every
//! part of the file is there) is checkpointed once in one go, as the shard's last
//! checkpoint on shutdown is, and once the way a running service does it
//! ([`BackgroundCheckpoint`]: a chunk of records a turn, the write on a thread), with a
//! 256-transition batch inserted between turns. It prints the longest pause of each.
//!
//! `cargo bench -p deadend-replay --bench checkpoint_pause [-- --capacity N]`

use deadend_common::config::replay::{SamplerConfig, ShardConfig};
use deadend_common::testkit::record;
use deadend_common::wire::{RECORD_SIZE, TransitionRecord};
use deadend_replay::ReplayShard;
use deadend_replay::checkpoint;
use deadend_replay::snapshot::{BackgroundCheckpoint, CHUNK_RECORDS, Progress};
use std::time::{Duration, Instant};

fn main() {
    let mut capacity = 1_000_000usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--capacity" {
            capacity = args
                .next()
                .and_then(|v| v.parse().ok())
                .expect("--capacity N");
        }
    }
    let mut shard = ReplayShard::new(&ShardConfig {
        capacity,
        sampler: SamplerConfig::prioritized(),
        ..Default::default()
    })
    .expect("shard config");
    for i in 0..capacity as u32 + 1234 {
        shard.insert(record(i));
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("shard-0.ckpt");

    let t = Instant::now();
    checkpoint::save(&shard, &path).expect("checkpoint");
    let whole = t.elapsed();
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "in one go:    {capacity} transitions, {:.1} MB, the shard paused {:.0} ms",
        size as f64 / 1e6,
        whole.as_secs_f64() * 1e3
    );
    // The records' part of those bytes, written as before (field by field) and as now.
    let records: Vec<_> = (0..capacity as u32).map(record).collect();
    let mut each = Vec::with_capacity(capacity * RECORD_SIZE);
    let t = Instant::now();
    for r in &records {
        r.write_le(&mut each);
    }
    let by_field = t.elapsed();
    let mut all = Vec::with_capacity(capacity * RECORD_SIZE);
    let t = Instant::now();
    TransitionRecord::extend_le(&records, &mut all);
    let one_copy = t.elapsed();
    assert_eq!(each, all, "the same bytes either way");
    println!(
        "              the records' bytes: field by field {:.0} ms, in one copy {:.0} ms",
        by_field.as_secs_f64() * 1e3,
        one_copy.as_secs_f64() * 1e3
    );
    drop((records, each, all));
    // Where a shard's stop goes: the bytes (checksum included), then the write and fsync.
    let t = Instant::now();
    let bytes = checkpoint::encode(&shard);
    let encoded = t.elapsed();
    deadend_common::atomic_file::write_atomic(&path, &bytes).expect("checkpoint");
    println!(
        "              of which encoding {:.0} ms, writing and fsync {:.0} ms",
        encoded.as_secs_f64() * 1e3,
        (t.elapsed() - encoded).as_secs_f64() * 1e3
    );

    let mut next = capacity as u32 + 10_000;
    let mut turns = 0u64;
    let mut bg = BackgroundCheckpoint::begin(&shard, &path);
    let mut between = Duration::ZERO;
    let report = loop {
        match bg.advance(&shard, CHUNK_RECORDS) {
            Progress::Written(r) => break r,
            Progress::Failed(e) => panic!("{e}"),
            Progress::Copying | Progress::Writing | Progress::Restarted => {}
        }
        // A turn of a busy shard: a batch goes in between two steps of the checkpoint.
        let t = Instant::now();
        for _ in 0..256 {
            shard.insert(record(next));
            next += 1;
        }
        between += t.elapsed();
        turns += 1;
        std::thread::sleep(Duration::from_micros(200));
    };
    println!(
        "in the background: {} transitions in {:.2} s over {turns} turns, longest pause {:.1} ms \
         ({} restarts; {:.0} µs of inserts a turn meanwhile)",
        report.transitions,
        report.seconds,
        report.longest_pause.as_secs_f64() * 1e3,
        report.restarts,
        between.as_secs_f64() * 1e6 / turns.max(1) as f64,
    );
}
