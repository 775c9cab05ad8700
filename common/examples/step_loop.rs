//! Steps one hard-tier instance for a fixed number of steps and prints steps/s: a
//! loop for profilers (perf, callgrind) where criterion's harness would get in the way.
//! `cargo run --release -p deadend-common --example step_loop -- [wall|cylinder] [STEPS] [noiseless]`

use deadend_common::sim::env::{DeadEndEnv, EnvConfig};
use deadend_common::world::generator::{GeneratorConfig, InstanceSpec, generate_instance};
use deadend_common::world::scenario::{ExitDirection, Realization, Style, Tier};
use deadend_common::world::seeds::Stream;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let realization = match args.next().as_deref() {
        Some("cylinder") => Realization::Cylinder,
        _ => Realization::Wall,
    };
    let steps: usize = args
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let spec = InstanceSpec {
        stream: Stream::Training,
        master_seed: 7,
        index: if realization == Realization::Wall {
            3
        } else {
            4
        },
        tier: Tier::Hard,
        realization,
        style: Style::Turning,
        exit: ExitDirection::Reverse,
    };
    let s = generate_instance(&spec, &GeneratorConfig::default()).expect("instance");
    let mut cfg = EnvConfig::default();
    if args.next().as_deref() == Some("noiseless") {
        cfg.lidar.noise_std = 0.0;
    }
    let mut env = DeadEndEnv::from_scenario(&s, cfg);
    env.reset(1);
    let t0 = Instant::now();
    let mut acc = 0.0f32;
    for k in 0..steps {
        let a = k as f32 * 0.7;
        let r = env.step([a.sin() * 0.6, a.cos()]);
        acc += r.obs[0];
        if r.terminated || r.truncated {
            env.reset(k as u64);
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    println!(
        "{} obstacles, {steps} steps in {secs:.3} s: {:.0} steps/s (checksum {acc})",
        s.obstacles.len(),
        steps as f64 / secs
    );
}
