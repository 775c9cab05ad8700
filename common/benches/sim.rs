//! Criterion benchmarks: one environment step (360-beam LiDAR, collisions, observation,
//! reward) on a hard-tier wall instance and on a hard-tier cylinder instance, and
//! generator throughput. Run: `cargo bench -p deadend-common --bench sim`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use deadend_common::sim::env::{DeadEndEnv, EnvConfig};
use deadend_common::world::generator::{GeneratorConfig, InstanceSpec, generate_instance};
use deadend_common::world::scenario::{ExitDirection, Realization, Scenario, Style, Tier};
use deadend_common::world::seeds::Stream;
use std::hint::black_box;

fn instance(realization: Realization, index: u64) -> Scenario {
    let spec = InstanceSpec {
        stream: Stream::Training,
        master_seed: 7,
        index,
        tier: Tier::Hard,
        realization,
        style: Style::Turning,
        exit: ExitDirection::Reverse,
    };
    generate_instance(&spec, &GeneratorConfig::default()).expect("instance")
}

/// Steps the env with a fixed, bounded action pattern, resetting when an episode ends.
fn bench_step(c: &mut Criterion, name: &str, s: &Scenario) {
    let mut env = DeadEndEnv::from_scenario(s, EnvConfig::default());
    env.reset(1);
    let actions: Vec<[f32; 2]> = (0..64)
        .map(|k| {
            let a = k as f32 * 0.7;
            [a.sin() * 0.6, a.cos()]
        })
        .collect();
    let mut k = 0usize;
    let mut g = c.benchmark_group("env_step");
    g.throughput(Throughput::Elements(1));
    g.bench_function(name, |b| {
        b.iter(|| {
            let r = env.step(actions[k % actions.len()]);
            k += 1;
            if r.terminated || r.truncated {
                env.reset(k as u64);
            }
            black_box(r.obs[0])
        })
    });
    g.finish();
}

fn env_steps(c: &mut Criterion) {
    let wall = instance(Realization::Wall, 3);
    let cyl = instance(Realization::Cylinder, 4);
    eprintln!(
        "hard wall instance: {} walls; hard cylinder instance: {} posts",
        wall.obstacles.walls.len(),
        cyl.obstacles.cylinders.len()
    );
    bench_step(c, "hard_wall_360_beams", &wall);
    bench_step(c, "hard_cylinder_360_beams", &cyl);
}

fn generator(c: &mut Criterion) {
    let cfg = GeneratorConfig::default();
    let mut g = c.benchmark_group("generator");
    g.throughput(Throughput::Elements(1));
    g.sample_size(20);
    let mut index = 0u64;
    g.bench_function("instance_hard_mixed", |b| {
        b.iter(|| {
            index += 1;
            let spec = InstanceSpec {
                stream: Stream::Training,
                master_seed: 11,
                index,
                tier: Tier::Hard,
                realization: if index.is_multiple_of(2) {
                    Realization::Wall
                } else {
                    Realization::Cylinder
                },
                style: if index % 4 < 2 {
                    Style::Corridor
                } else {
                    Style::Turning
                },
                exit: if index.is_multiple_of(3) {
                    ExitDirection::Forward
                } else {
                    ExitDirection::Reverse
                },
            };
            black_box(
                generate_instance(&spec, &cfg)
                    .expect("instance")
                    .obstacles
                    .len(),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, env_steps, generator);
criterion_main!(benches);
