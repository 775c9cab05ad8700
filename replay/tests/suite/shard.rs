//! Shard behaviour in-process: validation, sampling distributions, priorities, rate
//! limiting, checkpoints (round trip, damage detection, kill -9 mid-write).

use deadend_common::wire::{RECORD_SIZE, RejectReason, TransitionRecord, encode_batch};
use deadend_replay::checkpoint;
use deadend_replay::rate_limiter::RateLimiterConfig;
use deadend_replay::sampler::SamplerConfig;
use deadend_replay::{ReplayShard, ShardConfig, shard_for_actor};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::path::Path;

fn rec(step: u32) -> TransitionRecord {
    let mut r = TransitionRecord::zeroed();
    r.step = step;
    // Values a simulator could produce (a shard refuses others); `step` identifies it.
    r.reward = (step % 100) as f32;
    r.obs[0] = (step % 1000) as f32 * 0.001;
    r
}

fn open_config(capacity: usize, sampler: SamplerConfig) -> ShardConfig {
    ShardConfig {
        capacity,
        batch_size: 64,
        sampler,
        rate_limiter: RateLimiterConfig {
            min_size_to_sample: 1,
            samples_per_insert: 1.0,
            error_buffer: 1e12,
        },
    }
}

#[test]
fn bad_records_are_counted_and_never_stored() {
    let mut shard = ReplayShard::new(&open_config(100, SamplerConfig::Uniform)).unwrap();
    let mut batch: Vec<_> = (0..9).map(rec).collect();
    batch[1].obs[4] = f32::NAN;
    batch[2].action[0] = -3.0;
    batch[3].terminated = 1;
    batch[3].truncated = 1;
    batch[4].next_obs[0] = f32::NEG_INFINITY;
    // Finite, but nothing the simulator could produce.
    batch[5].obs[3] = 5e3;
    batch[6].reward = -2e4;
    let mut wire = encode_batch(&batch, 0);
    // Record 7 with a non-zero padding byte: a sender of another layout.
    let header = wire.len() - batch.len() * RECORD_SIZE;
    wire[header + 8 * RECORD_SIZE - 1] = 1;
    let out = shard.insert_batch(&wire).unwrap();
    assert_eq!(out.accepted, 2);
    assert_eq!(out.rejected[&RejectReason::NonFinite], 2);
    assert_eq!(out.rejected[&RejectReason::ActionOutOfBounds], 1);
    assert_eq!(out.rejected[&RejectReason::BadFlags], 1);
    assert_eq!(out.rejected[&RejectReason::OutOfRange], 2);
    assert_eq!(out.rejected[&RejectReason::BadPadding], 1);
    assert_eq!(shard.len(), 2);
    // A batch of another layout is refused whole; the shard keeps running.
    let mut bytes = encode_batch(&batch, 0);
    bytes[10] = 40;
    assert!(shard.insert_batch(&bytes).is_err());
    assert!(shard.insert_batch(b"garbage").is_err());
    assert_eq!(shard.refused_batches(), 2);
    assert_eq!(shard.len(), 2);
    shard.insert_batch(&encode_batch(&[rec(9)], 1)).unwrap();
    assert_eq!(shard.len(), 3);
}

#[test]
fn uniform_sampling_is_uniform() {
    let mut shard = ReplayShard::new(&open_config(50, SamplerConfig::Uniform)).unwrap();
    for s in 0..80 {
        shard.insert(rec(s)); // the first 30 are evicted
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut counts = vec![0usize; 80];
    let mut out = Vec::new();
    for _ in 0..2000 {
        assert!(shard.try_sample(64, &mut rng, &mut out));
        for it in &out {
            counts[shard.ring().get(it.slot).step as usize] += 1;
            assert_eq!(it.weight, 1.0);
        }
    }
    assert!(
        counts[..30].iter().all(|&c| c == 0),
        "evicted items sampled"
    );
    let expect = 2000.0 * 64.0 / 50.0;
    for &c in &counts[30..] {
        assert!((c as f64 - expect).abs() < 0.1 * expect, "{c} vs {expect}");
    }
}

#[test]
fn prioritized_sampling_follows_priorities_with_is_weights() {
    let cfg = open_config(
        8,
        SamplerConfig::Prioritized {
            alpha: 1.0,
            beta: 1.0,
            epsilon: 0.0,
        },
    );
    let mut shard = ReplayShard::new(&cfg).unwrap();
    for s in 0..8 {
        shard.insert(rec(s));
    }
    // Keys 0..8: give key 3 priority 9, the rest 1 → P(3) = 9/16.
    let updates: Vec<(u64, f64)> = (0..8)
        .map(|k| (k, if k == 3 { 9.0 } else { 1.0 }))
        .collect();
    assert_eq!(shard.update_priorities(&updates), 8);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let mut out = Vec::new();
    let (mut hits, mut total) = (0usize, 0usize);
    for _ in 0..500 {
        assert!(shard.try_sample(64, &mut rng, &mut out));
        for it in &out {
            total += 1;
            if it.key == 3 {
                hits += 1;
                assert!((it.probability - 9.0 / 16.0).abs() < 1e-12);
                // w = (N·P)^−β / max w = (8·9/16)^−1 / (8·1/16)^−1 = 1/9
                assert!((it.weight - 1.0 / 9.0).abs() < 1e-6, "{}", it.weight);
            } else {
                assert!((it.weight - 1.0).abs() < 1e-6);
            }
        }
    }
    let share = hits as f64 / total as f64;
    assert!((share - 9.0 / 16.0).abs() < 0.02, "{share}");
    // Updates for evicted keys are ignored.
    for s in 8..16 {
        shard.insert(rec(s));
    }
    assert_eq!(shard.update_priorities(&[(3, 100.0), (15, 2.0)]), 1);
}

#[test]
fn limiter_holds_sampling_until_min_size_and_keeps_the_ratio() {
    let cfg = ShardConfig {
        capacity: 1000,
        batch_size: 10,
        sampler: SamplerConfig::Uniform,
        rate_limiter: RateLimiterConfig {
            min_size_to_sample: 100,
            samples_per_insert: 2.0,
            error_buffer: 20.0,
        },
    };
    let mut shard = ReplayShard::new(&cfg).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let mut out = Vec::new();
    for s in 0..99 {
        shard.insert(rec(s));
    }
    assert!(!shard.try_sample(10, &mut rng, &mut out));
    shard.insert(rec(99));
    // Greedy loop: sample whenever allowed, insert otherwise.
    for s in 100..5000 {
        while shard.try_sample(10, &mut rng, &mut out) {}
        assert!(shard.can_insert(1));
        shard.insert(rec(s));
        let drift =
            shard.limiter().inserts() as f64 * 2.0 - shard.limiter().samples() as f64 - 200.0;
        assert!(drift.abs() <= 20.0 + 2.0, "drift {drift}");
    }
}

#[test]
fn deadlocking_config_is_rejected_at_start() {
    let cfg = ShardConfig {
        batch_size: 256,
        rate_limiter: RateLimiterConfig {
            min_size_to_sample: 10,
            samples_per_insert: 1.0,
            error_buffer: 50.0,
        },
        ..ShardConfig::default()
    };
    let err = ReplayShard::new(&cfg).err().expect("must be refused");
    assert!(err.to_string().contains("error_buffer"), "{err}");
}

#[test]
fn actors_map_to_shards_round_robin() {
    assert_eq!(
        (0..6).map(|a| shard_for_actor(a, 4)).collect::<Vec<_>>(),
        vec![0, 1, 2, 3, 0, 1]
    );
}

fn filled(cfg: &ShardConfig, n: u32) -> ReplayShard {
    let mut shard = ReplayShard::new(cfg).unwrap();
    for s in 0..n {
        shard.insert(rec(s));
    }
    shard
}

#[test]
fn checkpoint_round_trip_and_damage() {
    let cfg = open_config(
        64,
        SamplerConfig::Prioritized {
            alpha: 0.6,
            beta: 0.4,
            epsilon: 1e-6,
        },
    );
    let mut shard = filled(&cfg, 100);
    shard.update_priorities(&[(90, 5.0), (99, 0.1)]);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
    let mut out = Vec::new();
    shard.try_sample(16, &mut rng, &mut out);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shard-0.ckpt");
    checkpoint::save(&shard, &path).unwrap();
    let mut back = ReplayShard::new(&cfg).unwrap();
    checkpoint::restore(&mut back, &path).unwrap();
    assert_eq!(checkpoint::encode(&back), checkpoint::encode(&shard));
    assert_eq!(back.len(), 64);
    assert_eq!(back.limiter().samples(), 16);

    // One flipped byte is detected; the target shard is left as it was.
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[200] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let mut fresh = ReplayShard::new(&cfg).unwrap();
    let err = checkpoint::restore(&mut fresh, &path).unwrap_err();
    assert!(err.to_string().contains("checksum"), "{err}");
    assert_eq!(fresh.len(), 0);
}

const CHILD_ENV: &str = "DEADEND_CKPT_CHILD";

/// Helper run as a child process by the kill -9 test: checkpoints a large shard over
/// and over at the path it is given.
#[test]
#[ignore = "run as a child process by checkpoint_survives_kill_9"]
fn checkpoint_child_writer() {
    // Not a test on its own: run with `--ignored` outside its parent it fails, rather
    // than passing without doing anything.
    let path = std::env::var_os(CHILD_ENV)
        .expect("not a test: the child process that checkpoint_survives_kill_9 starts");
    let cfg = open_config(60_000, SamplerConfig::Uniform);
    let mut shard = filled(&cfg, 60_000);
    for round in 0..10_000u32 {
        shard.insert(rec(1_000_000 + round));
        checkpoint::save(&shard, Path::new(&path)).unwrap();
    }
}

#[test]
fn checkpoint_survives_kill_9() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shard.ckpt");
    let cfg = open_config(60_000, SamplerConfig::Uniform);
    // A known-good checkpoint is there before the writer starts.
    checkpoint::save(&filled(&cfg, 60_000), &path).unwrap();
    let partial = deadend_common::atomic_file::partial_path(&path);
    let mut torn = 0;
    // Kill at varied moments until two kills have landed mid-write (bounded: 40 tries).
    let mut kills = 0;
    for attempt in 0..40u64 {
        if torn >= 2 {
            break;
        }
        kills += 1;
        let delay_ms = 30 + (attempt * 37) % 300;
        let mut child = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--ignored",
                "--exact",
                &format!(
                    "{}::checkpoint_child_writer",
                    module_path!().split_once("::").unwrap().1
                ),
                "--nocapture",
            ])
            .env(CHILD_ENV, &path)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        torn += partial.exists() as usize;
        let mut shard = ReplayShard::new(&cfg).unwrap();
        checkpoint::restore(&mut shard, &path).expect("the last complete checkpoint is intact");
        assert_eq!(shard.len(), 60_000);
    }
    eprintln!("{torn} of {kills} kills left a half-written checkpoint behind");
    assert!(
        torn > 0,
        "no kill landed during a write: the test proved nothing"
    );
}

#[test]
fn corrupt_checkpoints_are_refused_and_the_shard_keeps_what_it_held() {
    use rand::Rng;
    let cfg = open_config(100, SamplerConfig::Uniform);
    let mut src = ReplayShard::new(&cfg).unwrap();
    for i in 0..20 {
        src.insert(rec(i));
    }
    let valid = checkpoint::encode(&src);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shard-0.ckpt");
    let mut held = ReplayShard::new(&cfg).unwrap();
    for i in 0..5 {
        held.insert(rec(100 + i));
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let (mut refused, mut past_crc) = (0, 0);
    for k in 0..400 {
        let mut m = valid.clone();
        let body = m.len() - 4;
        for _ in 0..rng.random_range(1..4) {
            let at = rng.random_range(0..body);
            m[at] ^= rng.random_range(1..=255u8);
        }
        if k % 3 == 0 {
            m.truncate(rng.random_range(0..m.len()));
        } else if k % 2 == 0 {
            // A consistent checksum, so the parser behind it is exercised too.
            let crc = crc32fast::hash(&m[..body]);
            m[body..].copy_from_slice(&crc.to_le_bytes());
            past_crc += 1;
        }
        std::fs::write(&path, &m).unwrap();
        match checkpoint::restore(&mut held, &path) {
            Err(e) => {
                refused += 1;
                assert!(e.to_string().contains("shard-0.ckpt"), "{e}");
                assert_eq!(held.len(), 5, "a refused checkpoint changed the shard");
            }
            // A flip the format cannot see (a record's value, still valid): the shard
            // took a consistent checkpoint; start again from the five records.
            Ok(_) => {
                held = ReplayShard::new(&cfg).unwrap();
                for i in 0..5 {
                    held.insert(rec(100 + i));
                }
            }
        }
    }
    assert!(
        refused > 250 && past_crc > 100,
        "{refused} refused, {past_crc} past the CRC"
    );
    std::fs::write(&path, &valid).unwrap();
    checkpoint::restore(&mut held, &path).unwrap();
    assert_eq!(held.len(), 20);
}

/// Format 3 records the first write-ahead log segment a checkpoint does not hold; a
/// checkpoint of format 2 (no such field) is still read, and replays every segment.
#[test]
fn a_checkpoint_of_format_2_is_still_read_and_replays_every_log_segment() {
    let cfg = open_config(100, SamplerConfig::Uniform);
    let mut src = ReplayShard::new(&cfg).unwrap();
    for i in 0..20 {
        src.insert(rec(i));
    }
    let v3 = checkpoint::encode_covering(&src, 7);
    assert_eq!(&v3[..8], b"DEADRPL3");
    // Format 2: its magic, the same header without the segment, the same body.
    let header_v2 = 8 + 6 * 8 + 1 + 8;
    let mut v2 = b"DEADRPL2".to_vec();
    v2.extend_from_slice(&v3[8..header_v2]);
    v2.extend_from_slice(&v3[header_v2 + 8..v3.len() - 4]);
    let crc = crc32fast::hash(&v2);
    v2.extend_from_slice(&crc.to_le_bytes());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shard-0.ckpt");
    for (bytes, wal_from) in [(&v3, 7), (&v2, 0)] {
        std::fs::write(&path, bytes).unwrap();
        let mut back = ReplayShard::new(&cfg).unwrap();
        assert_eq!(checkpoint::restore(&mut back, &path).unwrap(), wal_from);
        assert_eq!(checkpoint::encode(&back), checkpoint::encode(&src));
    }
}
