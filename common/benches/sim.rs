//! Criterion benchmarks: one environment step (360-beam LiDAR, collisions, observation,
//! reward) on a hard-tier wall instance and on a hard-tier cylinder instance, and
//! N environments stepped together into caller buffers (`vec_env_step_into`, the
//! Python package's path), generator throughput, and our contact queries against
//! parry2d-f64's (`contact`).
//! Run: `cargo bench -p deadend-common --bench sim`.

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

/// N environments stepped by `VecEnv::step_into` into caller buffers, as the Python
/// package's vector env steps them (common/python/bench/throughput.py runs the same
/// instances and actions from Python): 64 training instances of seed 0, the paper's
/// tiers drawn per instance, the scripted actions of the parity test.
fn vec_env_steps(c: &mut Criterion) {
    use deadend_common::sim::env::Task;
    use deadend_common::sim::vec_env::{StepBuffers, VecEnv};
    use deadend_common::world::generator::{generate_all, instance_specs};
    let cfg = GeneratorConfig::default();
    let specs = instance_specs(Stream::Training, 0, 0, 64, None, None, &cfg);
    let tasks: Vec<_> = generate_all(&specs, &cfg)
        .expect("instances")
        .iter()
        .map(|s| std::sync::Arc::new(Task::from_scenario(s)))
        .collect();
    let mut g = c.benchmark_group("vec_env_step_into");
    for n in [1usize, 16, 64] {
        let mut venv = VecEnv::new(tasks.clone(), n, EnvConfig::default(), 0);
        let width = 45;
        let mut obs = vec![0.0f32; n * width];
        venv.reset_into(0, &mut obs);
        let (mut rewards, mut fin) = (vec![0.0f32; n], vec![0.0f32; n * width]);
        let (mut term, mut trunc, mut ended) = (vec![false; n], vec![false; n], vec![false; n]);
        let script: Vec<Vec<f32>> = (0..99u32)
            .map(|t| deadend_common::testkit::scripted_actions(t, n).concat())
            .collect();
        let mut t = 0usize;
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(format!("{n}_envs"), |b| {
            b.iter(|| {
                let done = venv.step_into(
                    &script[t % script.len()],
                    StepBuffers {
                        obs: &mut obs,
                        rewards: &mut rewards,
                        terminated: &mut term,
                        truncated: &mut trunc,
                        final_obs: &mut fin,
                        ended: &mut ended,
                    },
                );
                t += 1;
                black_box(done.len())
            })
        });
    }
    g.finish();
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

/// The contact queries on real pairs: every wall and post of a hard-tier instance against
/// the footprint at every pose of its seed trajectory (what the simulator and the
/// generator's clearance check test). Box-box runs on parry2d-f64 (ours was 1.7× and 10×
/// slower: this bench at commit f3e57e8 still has it); box-disc stays ours because it is
/// faster than parry's, which the `_parry` rows show (docs/results.md "Measured").
fn contact(c: &mut Criterion) {
    use deadend_common::geometry::OrientedBox;
    use parry2d_f64::math::{Isometry, Vector};
    use parry2d_f64::shape::{Ball, Cuboid};
    let robot = deadend_common::RobotSpec::default();
    let pairs = |s: &Scenario| -> Vec<OrientedBox> {
        s.seed_trajectory
            .iter()
            .map(|p| robot.footprint(&deadend_common::Pose::new(p.x, p.y, p.theta)))
            .collect()
    };
    let wall = instance(Realization::Wall, 3);
    let cyl = instance(Realization::Cylinder, 4);
    let (fw, fc) = (pairs(&wall), pairs(&cyl));
    let boxes: Vec<OrientedBox> = wall.obstacles.walls.iter().map(|w| w.as_box()).collect();
    let discs: Vec<(deadend_common::Vec2, f64)> = cyl
        .obstacles
        .cylinders
        .iter()
        .map(|c| (c.center(), c.radius))
        .collect();
    let iso = |b: &OrientedBox| Isometry::new(Vector::new(b.center.x, b.center.y), b.yaw);
    let cub = |b: &OrientedBox| Cuboid::new(Vector::new(b.half_length, b.half_width));
    let p_fw: Vec<_> = fw.iter().map(|b| (iso(b), cub(b))).collect();
    let p_fc: Vec<_> = fc.iter().map(|b| (iso(b), cub(b))).collect();
    let p_boxes: Vec<_> = boxes.iter().map(|b| (iso(b), cub(b))).collect();
    let p_discs: Vec<_> = discs
        .iter()
        .map(|&(c, r)| (Isometry::translation(c.x, c.y), Ball::new(r)))
        .collect();
    let n_box = (fw.len() * boxes.len()) as u64;
    let n_disc = (fc.len() * discs.len()) as u64;
    eprintln!("contact pairs: {n_box} footprint-box, {n_disc} footprint-disc");

    let mut g = c.benchmark_group("contact");
    g.throughput(Throughput::Elements(n_box));
    g.bench_function("box_overlap_parry", |b| {
        b.iter(|| {
            let mut hits = 0u32;
            for (fi, fs) in &p_fw {
                for (oi, os) in &p_boxes {
                    hits += parry2d_f64::query::intersection_test(fi, fs, oi, os).unwrap() as u32;
                }
            }
            black_box(hits)
        })
    });
    g.bench_function("box_distance_parry", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for (fi, fs) in &p_fw {
                for (oi, os) in &p_boxes {
                    s += parry2d_f64::query::distance(fi, fs, oi, os).unwrap();
                }
            }
            black_box(s)
        })
    });
    g.throughput(Throughput::Elements(n_disc));
    g.bench_function("disc_overlap_ours", |b| {
        b.iter(|| {
            let mut hits = 0u32;
            for f in &fc {
                for &(c, r) in &discs {
                    hits += f.intersects_circle(c, r) as u32;
                }
            }
            black_box(hits)
        })
    });
    g.bench_function("disc_overlap_parry", |b| {
        b.iter(|| {
            let mut hits = 0u32;
            for (fi, fs) in &p_fc {
                for (oi, os) in &p_discs {
                    hits += parry2d_f64::query::intersection_test(fi, fs, oi, os).unwrap() as u32;
                }
            }
            black_box(hits)
        })
    });
    g.bench_function("disc_distance_ours", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for f in &fc {
                for &(c, r) in &discs {
                    s += (f.distance_to_point(c) - r).max(0.0);
                }
            }
            black_box(s)
        })
    });
    g.bench_function("disc_distance_parry", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for (fi, fs) in &p_fc {
                for (oi, os) in &p_discs {
                    s += parry2d_f64::query::distance(fi, fs, oi, os).unwrap();
                }
            }
            black_box(s)
        })
    });
    g.finish();
}

criterion_group!(benches, env_steps, vec_env_steps, generator, contact);
criterion_main!(benches);
