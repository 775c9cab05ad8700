//! Bounded fuzzing of what `common` reads from others (issue 15, "Bad input"): every wire
//! decoder (arbitrary bytes, valid messages with bytes flipped, cut short or extended,
//! length fields claiming far more than the message holds), the scenario loader and the
//! role config parsers. A reader must return an error or a value, never panic; a decoded
//! message must re-encode to one its decoder accepts again; and every config key given
//! a value of the wrong type is refused with the key named. proptest runs 256 cases per
//! property; the mutation loops are seeded, so a failure reproduces.

use deadend_common::testkit::{record, small_policy};
use deadend_common::wire::WireMessage;
use deadend_common::wire::checkpoint_bundle::CheckpointBundle;
use deadend_common::wire::credit::Credit;
use deadend_common::wire::episode_report::EpisodeReport;
use deadend_common::wire::insert_ack::InsertAck;
use deadend_common::wire::priority_update::PriorityUpdate;
use deadend_common::wire::sample_batch::{SampleBatch, SampleBatchHeader};
use deadend_common::wire::tier_announcement::TierAnnouncement;
use deadend_common::wire::{TransitionBatch, decode_batch};
use deadend_common::world::scenario::Tier;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};

fn transitions() -> Vec<u8> {
    TransitionBatch {
        seq: 7,
        records: (0..3).map(record).collect(),
    }
    .encode()
}

fn sample_batch() -> Vec<u8> {
    SampleBatch {
        header: SampleBatchHeader {
            shard: 1,
            epoch: 2,
            seq: 3,
            shard_size: 1000,
            count: 2,
            beta: 0.4,
            prioritized: true,
        },
        keys: vec![10, 11],
        probabilities: vec![0.001, 0.002],
        records: vec![record(1), record(2)],
    }
    .encode()
}

fn credit() -> Vec<u8> {
    Credit {
        shard: 1,
        epoch: 2,
        granted_until: 30,
        window: 4,
        batch_size: 256,
    }
    .encode()
}

fn priorities() -> Vec<u8> {
    PriorityUpdate {
        shard: 1,
        updates: vec![(5, 0.5), (6, 1.5)],
    }
    .encode()
}

fn acks() -> Vec<u8> {
    InsertAck {
        shard: 1,
        epoch: 2,
        stored_through: vec![(0, 9), (1, 4)],
        caught_up: true,
    }
    .encode()
}

fn weights() -> Vec<u8> {
    small_policy(1, 9, &[8, 4], 7919, 0.3).encode()
}

fn episode() -> Vec<u8> {
    EpisodeReport {
        actor_id: 1,
        episode_id: 2,
        tier: Tier::Medium,
        reached_goal: true,
        crashed: false,
        truncated: false,
        steps: 40,
        collisions: 1,
        episode_return: 3.5,
        policy_version: 12,
    }
    .encode()
}

fn tier() -> Vec<u8> {
    TierAnnouncement {
        tier: Tier::Hard,
        changes: 2,
        seq: 5,
        incarnation: 1,
    }
    .encode()
}

fn bundle() -> Vec<u8> {
    CheckpointBundle {
        meta: br#"{"updates": 1}"#.to_vec(),
        model: vec![1, 2, 3, 4],
    }
    .encode()
}

/// Decodes `bytes` as `M`; when it decodes, the re-encoded message decodes too.
fn holds<M: WireMessage>(bytes: &[u8]) {
    if let Ok(m) = M::decode(bytes) {
        let again = m.encode();
        assert!(
            M::decode(&again).is_ok(),
            "{}: re-encoding is refused",
            M::WHAT
        );
    }
}

fn every_decoder(bytes: &[u8]) {
    holds::<TransitionBatch>(bytes);
    let _ = decode_batch(bytes);
    holds::<SampleBatch>(bytes);
    holds::<Credit>(bytes);
    holds::<PriorityUpdate>(bytes);
    holds::<InsertAck>(bytes);
    holds::<deadend_common::policy::PolicyWeights>(bytes);
    holds::<EpisodeReport>(bytes);
    holds::<TierAnnouncement>(bytes);
    holds::<CheckpointBundle>(bytes);
}

/// Every valid message, each of which its own decoder must accept.
fn valid() -> Vec<(&'static str, Vec<u8>)> {
    vec![
        ("transitions", transitions()),
        ("sample batch", sample_batch()),
        ("credit", credit()),
        ("priorities", priorities()),
        ("acks", acks()),
        ("weights", weights()),
        ("episode", episode()),
        ("tier", tier()),
        ("bundle", bundle()),
    ]
}

#[test]
fn the_valid_messages_decode() {
    assert!(TransitionBatch::decode(&transitions()).is_ok());
    assert!(SampleBatch::decode(&sample_batch()).is_ok());
    assert!(Credit::decode(&credit()).is_ok());
    assert!(PriorityUpdate::decode(&priorities()).is_ok());
    assert!(InsertAck::decode(&acks()).is_ok());
    assert!(deadend_common::policy::PolicyWeights::decode(&weights()).is_ok());
    assert!(EpisodeReport::decode(&episode()).is_ok());
    assert!(TierAnnouncement::decode(&tier()).is_ok());
    assert!(CheckpointBundle::decode(&bundle()).is_ok());
}

/// The u32 and u64 fields right after each header, where the counts and lengths live.
fn length_positions(len: usize) -> impl Iterator<Item = usize> {
    (10..len.min(64)).step_by(2)
}

#[test]
fn length_fields_claiming_huge_counts_are_refused_without_allocating_them() {
    for (name, msg) in valid() {
        for at in length_positions(msg.len()) {
            for huge in [u32::MAX, u32::MAX / 2, 1 << 28] {
                let mut m = msg.clone();
                let end = (at + 4).min(m.len());
                m[at..end].copy_from_slice(&huge.to_le_bytes()[..end - at]);
                // A decoder that trusted the count would try to reserve gigabytes here
                // and abort the test process; one that checks it against the length
                // returns an error.
                every_decoder(&m);
            }
        }
        assert!(!name.is_empty());
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: None,
        .. ProptestConfig::default()
    })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        every_decoder(&bytes);
    }

    #[test]
    fn arbitrary_bytes_behind_a_valid_header_never_panic(
        which in 0usize..9,
        tail in proptest::collection::vec(any::<u8>(), 0..2048),
    ) {
        let (_, msg) = &valid()[which];
        let mut m = msg[..10.min(msg.len())].to_vec();
        m.extend_from_slice(&tail);
        every_decoder(&m);
    }

    #[test]
    fn mutated_valid_messages_never_panic(
        which in 0usize..9,
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8),
        cut in any::<usize>(),
        extra in proptest::collection::vec(any::<u8>(), 0..64),
    ) {
        let (_, msg) = &valid()[which];
        let mut m = msg.clone();
        for (at, x) in flips {
            let n = m.len();
            m[at % n] ^= x;
        }
        every_decoder(&m);
        // Cut short anywhere, or extended by junk.
        let cut = cut % (m.len() + 1);
        every_decoder(&m[..cut]);
        m.extend_from_slice(&extra);
        every_decoder(&m);
    }
}

/// `n` seeded mutations of `valid`: a few bytes flipped, or cut short, or both.
fn mutations(valid: &[u8], n: usize, seed: u64) -> impl Iterator<Item = Vec<u8>> + '_ {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..n).map(move |_| {
        let mut m = valid.to_vec();
        for _ in 0..rng.random_range(1..5) {
            let at = rng.random_range(0..m.len());
            m[at] ^= rng.random_range(1..=255u8);
        }
        if rng.random_bool(0.3) {
            m.truncate(rng.random_range(0..m.len()));
        }
        m
    })
}

#[test]
fn mutated_scenario_files_are_loaded_or_refused_never_panic() {
    use deadend_common::world::generator::{GeneratorConfig, benchmark_specs, generate_all};
    use deadend_common::world::scenario_io;
    let specs = benchmark_specs(11, 0);
    let set = generate_all(&specs[..2], &GeneratorConfig::default()).unwrap();
    let json = scenario_io::to_json(set);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scenarios.json");
    std::fs::write(&path, &json).unwrap();
    assert!(scenario_io::load(&path).is_ok());
    let mut refused = 0;
    for m in mutations(&json, 300, 1) {
        std::fs::write(&path, &m).unwrap();
        if let Err(e) = scenario_io::load(&path) {
            assert!(e.to_string().contains("scenarios.json"), "{e}");
            refused += 1;
        }
    }
    assert!(
        refused > 200,
        "most mutations break the file: {refused} refused"
    );
}

/// Every leaf of `table`, as dotted keys.
fn leaves(table: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) if !t.is_empty() => leaves(t, &key, out),
            _ => out.push(key),
        }
    }
}

/// A value of the wrong type for `v`.
fn wrong(v: &toml::Value) -> toml::Value {
    match v {
        toml::Value::String(_) => toml::Value::Integer(7),
        _ => toml::Value::String("bogus".into()),
    }
}

fn set(table: &mut toml::Table, key: &str, value: toml::Value) {
    let mut parts: Vec<&str> = key.split('.').collect();
    let leaf = parts.pop().unwrap();
    let mut t = table;
    for p in parts {
        t = t.get_mut(p).and_then(|v| v.as_table_mut()).unwrap();
    }
    t.insert(leaf.into(), value);
}

/// Each key of `T`'s defaults, given a value of the wrong type, is refused with its
/// name; and mutated text of the defaults never panics the parser.
fn every_key_is_checked<T>(role: &str)
where
    T: serde::Serialize + serde::de::DeserializeOwned + Default,
{
    let defaults = toml::Table::try_from(T::default()).unwrap();
    let mut keys = Vec::new();
    leaves(&defaults, "", &mut keys);
    assert!(keys.len() >= 5, "{role}: {keys:?}");
    for key in &keys {
        let mut t = defaults.clone();
        let leaf = key.rsplit('.').next().unwrap();
        let old = key
            .split('.')
            .try_fold(&toml::Value::Table(defaults.clone()), |v, p| v.get(p))
            .cloned()
            .unwrap();
        set(&mut t, key, wrong(&old));
        let text = toml::to_string(&t).unwrap();
        let e = match toml::from_str::<T>(&text) {
            Ok(_) => panic!("{role}: {key} = {} was accepted", wrong(&old)),
            Err(e) => e.to_string(),
        };
        assert!(
            e.contains(leaf),
            "{role}: the error for {key} does not name it: {e}"
        );
    }
    let text = toml::to_string(&defaults).unwrap();
    for m in mutations(text.as_bytes(), 200, 2) {
        let _ = toml::from_str::<T>(&String::from_utf8_lossy(&m));
    }
}

#[test]
fn every_role_config_names_a_bad_key_and_survives_mutated_text() {
    use deadend_common::config::{actor, evaluator, learner, replay};
    every_key_is_checked::<actor::ActorConfig>("actor");
    every_key_is_checked::<replay::ServiceConfig>("replay");
    every_key_is_checked::<learner::LearnerConfig>("learner");
    every_key_is_checked::<evaluator::WatchSettings>("evaluator");
}
