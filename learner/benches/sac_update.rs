//! Full SAC updates per second (critic, actor, α, targets) on random batches of the
//! deadend shapes (46-D observation, 2-D action), on the CPU.
//!
//! With `--beside-actor`, a thread steps a hard dead-end instance (an actor's simulator
//! loop) the whole time, to show how libtorch's threads fare when the cores are shared.
//!
//! `cargo bench -p deadend-learner --bench sac_update [-- --threads N] [--preset default|paper] [--matmul f32|bf16] [--beside-actor] [--seconds S] [--updates N]`
//!
//! `--matmul` picks the hidden layers' product precision (both by default).
//!
//! `--updates N` times exactly N updates instead of as many as fit in S seconds (4), for
//! instruction counts under callgrind.

use deadend_common::config::learner::MatmulPrecision;
use deadend_learner::sac::{DeviceChoice, Sac, SacBatch, SacConfig};
use std::time::{Duration, Instant};
use tch::{Device, Kind, Tensor};

fn batch(n: i64) -> SacBatch {
    let f = (Kind::Float, Device::Cpu);
    SacBatch {
        obs: Tensor::randn([n, 46], f),
        actions: Tensor::rand([n, 2], f) * 2.0 - 1.0,
        rewards: Tensor::randn([n, 1], f),
        next_obs: Tensor::randn([n, 46], f),
        terminated: Tensor::zeros([n, 1], f),
        weights: None,
        critic_inputs: None,
    }
}

fn measure(
    preset: &str,
    matmul: MatmulPrecision,
    threads: i32,
    seconds: f64,
    updates: Option<usize>,
) {
    let mut cfg = SacConfig::preset(preset).expect("preset");
    cfg.matmul = matmul;
    cfg.threads = threads;
    cfg.device = DeviceChoice::Cpu;
    let n = cfg.batch_size as i64;
    let hidden = cfg.hidden.clone();
    let mut sac = Sac::new(cfg, 46, 2);
    let batches: Vec<SacBatch> = (0..8).map(|_| batch(n)).collect();
    for b in batches.iter().cycle().take(30) {
        sac.update(b);
    }
    let start = Instant::now();
    let mut k = 0;
    while match updates {
        Some(n) => k < n,
        None => start.elapsed() < Duration::from_secs_f64(seconds),
    } {
        sac.update(&batches[k % batches.len()]);
        k += 1;
    }
    let rate = k as f64 / start.elapsed().as_secs_f64();
    println!(
        "{preset:>7} ({}, batch {n}, {matmul:?}), {threads} thread(s): {rate:>6.1} updates/s ({:.2} ms/update)",
        hidden
            .iter()
            .map(|h| h.to_string())
            .collect::<Vec<_>>()
            .join("×"),
        1000.0 / rate
    );
}

/// An actor's simulator loop on a hard wall instance until `stop`; returns steps/s.
fn actor_loop(stop: std::sync::Arc<std::sync::atomic::AtomicBool>) -> f64 {
    use deadend_common::sim::env::{DeadEndEnv, EnvConfig};
    use deadend_common::world::generator::{GeneratorConfig, InstanceSpec, generate_instance};
    use deadend_common::world::scenario::{ExitDirection, Realization, Style, Tier};
    use deadend_common::world::seeds::Stream;
    let spec = InstanceSpec {
        stream: Stream::Training,
        master_seed: 7,
        index: 3,
        tier: Tier::Hard,
        realization: Realization::Wall,
        style: Style::Turning,
        exit: ExitDirection::Reverse,
    };
    let s = generate_instance(&spec, &GeneratorConfig::default()).expect("instance");
    let mut env = DeadEndEnv::from_scenario(&s, EnvConfig::default());
    env.reset(1);
    let t0 = Instant::now();
    let mut k = 0u64;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        let a = k as f32 * 0.7;
        let r = env.step([a.sin() * 0.6, a.cos()]);
        if r.terminated || r.truncated {
            env.reset(k);
        }
        k += 1;
    }
    k as f64 / t0.elapsed().as_secs_f64()
}

fn main() {
    let mut threads = vec![1, 2];
    let mut presets = vec!["default".to_string(), "paper".to_string()];
    let mut matmuls = vec![MatmulPrecision::F32, MatmulPrecision::Bf16];
    let mut beside = false;
    let mut seconds = 4.0;
    let mut updates = None;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--threads" => threads = vec![it.next().unwrap().parse().unwrap()],
            "--preset" => presets = vec![it.next().unwrap()],
            "--matmul" => {
                matmuls = vec![match it.next().unwrap().as_str() {
                    "bf16" => MatmulPrecision::Bf16,
                    _ => MatmulPrecision::F32,
                }]
            }
            "--beside-actor" => beside = true,
            "--seconds" => seconds = it.next().unwrap().parse().unwrap(),
            "--updates" => updates = Some(it.next().unwrap().parse().unwrap()),
            _ => {}
        }
    }
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let actor = beside.then(|| {
        let stop = std::sync::Arc::clone(&stop);
        std::thread::spawn(move || actor_loop(stop))
    });
    for p in &presets {
        for &m in &matmuls {
            for &t in &threads {
                measure(p, m, t, seconds, updates);
            }
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    if let Some(a) = actor {
        println!(
            "beside an actor's simulator loop stepping {:.0} env steps/s",
            a.join().unwrap()
        );
    }
}
