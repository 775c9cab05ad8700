//! The actor against wire-level peers: a fake shard counts and decodes its transition
//! batches, a fake learner broadcasts weights, a fake coordinator announces a tier; the
//! MCAP recordings are read back by the Python `mcap` package (an independent reader,
//! installed by deploy/setup.sh into .deps/python).

use deadend_actor::config::{ActorConfig, PoolConfig, RecordConfig};
use deadend_actor::service;
use deadend_common::net::transport::{Topic, Transport, TransportConfig};
use deadend_common::policy::PolicyWeights;
use deadend_common::wire::episode_report::EpisodeReport;
use deadend_common::wire::tier_announcement::TierAnnouncement;
use deadend_common::wire::{TransitionRecord, decode_batch, parse_batch};
use deadend_common::world::scenario::Tier;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A small actor network (obs 45 → 16 → 2 + 2) with version `v` of learner
/// incarnation `inc`.
fn weights(inc: u64, v: u64) -> PolicyWeights {
    deadend_common::testkit::small_policy(inc, v, &[16], 7919, 0.3)
}

#[test]
fn actor_feeds_its_shard_follows_weights_and_tier_and_records_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let namespace = format!("actor-test-{}", std::process::id());
    let transport_cfg = TransportConfig {
        namespace: namespace.clone(),
        ..Default::default()
    };
    let t = Transport::open(&transport_cfg).unwrap();
    // Actor 3 of 2 shards sends to shard 1.
    let mut shard = t.subscriber(Topic::Transitions(1)).unwrap();
    let mut other_shard = t.subscriber(Topic::Transitions(0)).unwrap();
    let mut episodes = t.subscriber(Topic::Episodes).unwrap();
    let mut weights_out = t.publisher(Topic::Weights).unwrap();
    let mut tier_out = t.publisher(Topic::Curriculum).unwrap();

    let envs = 4;
    let max_steps = 6_000u64;
    let cfg = ActorConfig {
        actor_id: 3,
        shards: 2,
        envs,
        seed: 9,
        warmup_steps: 400,
        batch_size: 64,
        max_steps: Some(max_steps),
        pool: PoolConfig {
            size: 4,
            refresh_every_steps: 1_000,
            ..Default::default()
        },
        record: RecordConfig {
            dir: Some(dir.path().to_path_buf()),
            every: 2,
        },
        transport: transport_cfg.clone(),
        // The test policy takes the paper's 45 inputs (testkit::small_policy).
        env: deadend_common::sim::env::EnvConfig::default(),
        ..Default::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    let actor = std::thread::spawn({
        let stop = stop.clone();
        move || service::run(cfg, stop, None)
    });

    let mut records: Vec<TransitionRecord> = Vec::new();
    let mut reports = Vec::new();
    let mut seqs = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(90);
    let mut published = 0u64;
    let mut last_publish = Instant::now();
    const RESTART_AT: usize = 4_000;
    let mut restarted_at: Option<usize> = None;
    while !actor.is_finished() && Instant::now() < deadline {
        while let Some(b) = shard
            .try_recv_with(|b| {
                let seq = parse_batch(b).map(|(h, _)| h.seq);
                seq.and_then(|s| decode_batch(b).map(|r| (s, r)))
            })
            .unwrap()
        {
            let (seq, rs) = b.expect("actor batches decode");
            seqs.push(seq);
            records.extend(rs);
        }
        assert!(
            other_shard.try_recv_with(|_| ()).unwrap().is_none(),
            "wrong shard"
        );
        while let Some(r) = episodes.try_recv_with(EpisodeReport::from_bytes).unwrap() {
            reports.push(r.expect("episode reports decode"));
        }
        // Weights: a garbage message first (the actor must survive it), then versions
        // 1, 2, ... every 50 ms once the actor has sent something. After 4,000 records
        // the learner "restarts" from an older checkpoint: a new incarnation whose
        // versions count from 1 again, which the actor must take.
        let restart_due = records.len() >= RESTART_AT && restarted_at.is_none();
        if restart_due
            || (!records.is_empty() && last_publish.elapsed() > Duration::from_millis(50))
        {
            if published == 0 {
                weights_out.send(b"not weights").unwrap();
            }
            if restart_due {
                restarted_at = Some(records.len());
                published = 0;
            }
            published += 1;
            let inc = restarted_at.is_some() as u64;
            weights_out
                .send(&weights(inc, published).to_bytes())
                .unwrap();
            last_publish = Instant::now();
        }
        // The coordinator moves the fleet to medium after 3,000 steps' worth of records.
        if records.len() >= 3_000 {
            tier_out
                .send(
                    &TierAnnouncement {
                        tier: Tier::Medium,
                        changes: 1,
                        seq: records.len() as u64,
                        incarnation: 0,
                    }
                    .to_bytes(),
                )
                .unwrap();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    stop.store(true, Ordering::Relaxed);
    let summary = actor.join().unwrap().expect("actor run");
    while let Some(b) = shard.try_recv_with(decode_batch).unwrap() {
        records.extend(b.unwrap());
    }
    while let Some(r) = episodes.try_recv_with(EpisodeReport::from_bytes).unwrap() {
        reports.push(r.unwrap());
    }

    assert_eq!(summary.env_steps, max_steps);
    assert_eq!(records.len() as u64, max_steps, "every transition arrived");
    assert!(
        seqs.windows(2).all(|w| w[1] == w[0] + 1),
        "consecutive batch numbers"
    );
    assert!(
        records
            .iter()
            .all(|r| r.actor_id == 3 && (r.env_id as usize) < envs)
    );
    // Warm-up actions are random and unversioned; later ones come from the newest policy.
    assert!(records[..400].iter().all(|r| r.policy_version == 0));
    let versions: Vec<u64> = records.iter().map(|r| r.policy_version).collect();
    let restart = restarted_at.expect("the learner restarted during the test");
    let (before, after) = versions.split_at(restart);
    assert!(
        before.windows(2).all(|w| w[1] >= w[0]),
        "versions never go back within one learner incarnation"
    );
    assert!(
        *before.last().unwrap() >= 2,
        "the actor picked up new weights"
    );
    // Records are grouped by env within a step, so compare the step-wise maxima.
    let peak = *before.iter().max().unwrap();
    // From the last record before the restart: under load the actor may take the new
    // weights before the first batch after it, so the drop can straddle the boundary.
    let drops = versions[restart.saturating_sub(1)..]
        .windows(2)
        .filter(|w| w[1] < w[0] && w[1] != 0)
        .count();
    assert!(
        drops >= 1 && after.iter().any(|&v| v >= 1 && v < peak),
        "the actor took the restarted learner's lower versions (peak {peak}, after {:?})",
        &after[after.len().saturating_sub(8)..]
    );
    assert!(
        records
            .iter()
            .all(|r| r.action.iter().all(|a| a.abs() <= 1.0))
    );
    // Within an episode, steps count up from 0 and s' of one is s of the next.
    for e in 0..envs as u32 {
        let mine: Vec<&TransitionRecord> = records.iter().filter(|r| r.env_id == e).collect();
        for w in mine.windows(2) {
            if w[0].terminated == 0 && w[0].truncated == 0 {
                assert_eq!(w[1].episode_id, w[0].episode_id);
                assert_eq!(w[1].step, w[0].step + 1);
                assert_eq!(w[1].obs, w[0].next_obs);
            } else {
                assert_ne!(w[1].episode_id, w[0].episode_id);
                assert_eq!(w[1].step, 0);
            }
        }
    }
    let ended = records
        .iter()
        .filter(|r| r.terminated == 1 || r.truncated == 1)
        .count();
    assert_eq!(reports.len(), ended, "one report per finished episode");
    assert_eq!(summary.episodes as usize, ended);
    assert_eq!(
        summary.tier,
        Tier::Medium,
        "the actor followed the announced tier"
    );
    assert!(reports.iter().any(|r| r.tier == Tier::Easy));
    assert!(
        reports.last().map(|r| r.tier) == Some(Tier::Medium) || ended < 8,
        "late episodes report the new tier"
    );

    // Python's mcap reader: channels, schemas and message counts per recorded episode.
    assert!(!summary.recorded.is_empty(), "episodes were recorded");
    let python = repo().join(".deps/python/bin/python");
    assert!(
        python.exists(),
        "{} missing: run deploy/setup.sh",
        python.display()
    );
    let script = r#"
import json, sys
from mcap.reader import make_reader
counts, schemas, steps = {}, {}, []
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        schemas[channel.topic] = (schema.name, schema.encoding, channel.message_encoding)
        if channel.topic == "/step":
            steps.append(json.loads(message.data)["step"])
        if channel.topic == "/lidar":
            scan = json.loads(message.data)
            assert len(scan["ranges"]) == 360, len(scan["ranges"])
print(json.dumps({"counts": counts, "schemas": schemas, "steps": steps}))
"#;
    for path in &summary.recorded {
        let out = std::process::Command::new(&python)
            .args(["-c", script])
            .arg(path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "python mcap reader failed on {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let count = |t: &str| v["counts"][t].as_u64().unwrap_or(0);
        let steps = count("/step");
        assert!(steps >= 1, "{}: {v}", path.display());
        assert_eq!(count("/scenario"), 1);
        assert_eq!(count("/scenario/meta"), 1);
        assert_eq!(count("/robot/pose"), steps + 1);
        // A finished episode has no scan after its last step.
        let finished = path != summary.recorded.last().unwrap();
        if finished {
            assert_eq!(count("/lidar"), steps);
        }
        assert_eq!(v["schemas"]["/lidar"][0], "foxglove.LaserScan");
        assert_eq!(v["schemas"]["/scenario"][0], "foxglove.SceneUpdate");
        assert_eq!(v["schemas"]["/robot/pose"][0], "foxglove.PoseInFrame");
        assert_eq!(v["schemas"]["/step"][1], "jsonschema");
        assert_eq!(v["schemas"]["/step"][2], "json");
        let s: Vec<u64> = v["steps"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap())
            .collect();
        assert_eq!(s, (1..=steps).collect::<Vec<_>>());
    }
}

#[test]
fn bad_settings_are_refused_with_the_field_named() {
    let cfg = ActorConfig {
        batch_size: 100_000,
        ..Default::default()
    };
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("batch_size"), "{e}");
    let cfg = ActorConfig {
        shards: 0,
        ..Default::default()
    };
    assert!(cfg.validate().unwrap_err().to_string().contains("shards"));
    for rate in [0.0, -5.0, f64::NAN, f64::INFINITY] {
        let cfg = ActorConfig {
            max_steps_per_s: Some(rate),
            ..Default::default()
        };
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("max_steps_per_s"), "{rate}: {e}");
    }
}
