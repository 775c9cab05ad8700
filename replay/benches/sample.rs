//! Sampling a batch of 256 from a full 1,000,000-transition shard (uniform and
//! prioritized), and inserting a 64-transition wire batch.
//! Run: `cargo bench -p deadend-replay --bench sample`.

use criterion::{Criterion, criterion_group, criterion_main};
use deadend_common::wire::{TransitionRecord, encode_batch};
use deadend_replay::rate_limiter::RateLimiterConfig;
use deadend_replay::sampler::SamplerConfig;
use deadend_replay::{ReplayShard, ShardConfig};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::hint::black_box;

fn full_shard(sampler: SamplerConfig) -> ReplayShard {
    let cfg = ShardConfig {
        capacity: 1_000_000,
        batch_size: 256,
        sampler,
        rate_limiter: RateLimiterConfig {
            min_size_to_sample: 1,
            samples_per_insert: 1.0,
            error_buffer: 1e15,
        },
    };
    let mut shard = ReplayShard::new(&cfg).unwrap();
    let mut r = TransitionRecord::zeroed();
    for s in 0..1_000_000u32 {
        r.step = s;
        shard.insert(r);
    }
    shard
}

fn sampling(c: &mut Criterion) {
    let mut g = c.benchmark_group("sample_256_of_1m");
    for (name, sampler) in [
        ("uniform", SamplerConfig::Uniform),
        (
            "prioritized",
            SamplerConfig::Prioritized {
                alpha: 0.6,
                beta: 0.4,
                epsilon: 1e-6,
            },
        ),
    ] {
        let mut shard = full_shard(sampler);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut out = Vec::with_capacity(256);
        g.bench_function(name, |b| {
            b.iter(|| {
                assert!(shard.try_sample(256, &mut rng, &mut out));
                // Touch the sampled transitions, as a learner gathering the batch would.
                let mut acc = 0.0f32;
                for it in &out {
                    acc += shard.ring().get(it.slot).reward;
                }
                black_box(acc)
            })
        });
    }
    g.finish();
}

fn inserting(c: &mut Criterion) {
    let mut shard = full_shard(SamplerConfig::Uniform);
    let batch = encode_batch(&vec![TransitionRecord::zeroed(); 64], 0);
    c.bench_function("insert_wire_batch_64", |b| {
        b.iter(|| black_box(shard.insert_batch(&batch).unwrap().accepted))
    });
}

criterion_group!(benches, sampling, inserting);
criterion_main!(benches);
