//! Full SAC updates per second (critic, actor, α, targets) on random batches of the
//! deadend shapes (45-D observation, 2-D action), on the CPU.
//!
//! `cargo bench -p deadend-learner --bench sac_update [-- --threads N] [--preset default|paper]`

use deadend_learner::sac::{DeviceChoice, Sac, SacBatch, SacConfig};
use std::time::{Duration, Instant};
use tch::{Device, Kind, Tensor};

fn batch(n: i64) -> SacBatch {
    let f = (Kind::Float, Device::Cpu);
    SacBatch {
        obs: Tensor::randn([n, 45], f),
        actions: Tensor::rand([n, 2], f) * 2.0 - 1.0,
        rewards: Tensor::randn([n, 1], f),
        next_obs: Tensor::randn([n, 45], f),
        terminated: Tensor::zeros([n, 1], f),
        weights: None,
    }
}

fn measure(preset: &str, threads: i32) {
    let mut cfg = SacConfig::preset(preset).expect("preset");
    cfg.threads = threads;
    cfg.device = DeviceChoice::Cpu;
    let n = cfg.batch_size as i64;
    let hidden = cfg.hidden.clone();
    let mut sac = Sac::new(cfg, 45, 2);
    let batches: Vec<SacBatch> = (0..8).map(|_| batch(n)).collect();
    for b in batches.iter().cycle().take(30) {
        sac.update(b);
    }
    let start = Instant::now();
    let mut k = 0;
    while start.elapsed() < Duration::from_secs(4) {
        sac.update(&batches[k % batches.len()]);
        k += 1;
    }
    let rate = k as f64 / start.elapsed().as_secs_f64();
    println!(
        "{preset:>7} ({}, batch {n}), {threads} thread(s): {rate:>6.1} updates/s ({:.2} ms/update)",
        hidden
            .iter()
            .map(|h| h.to_string())
            .collect::<Vec<_>>()
            .join("×"),
        1000.0 / rate
    );
}

fn main() {
    let mut threads = vec![1, 2];
    let mut presets = vec!["default".to_string(), "paper".to_string()];
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--threads" => threads = vec![it.next().unwrap().parse().unwrap()],
            "--preset" => presets = vec![it.next().unwrap()],
            _ => {}
        }
    }
    for p in &presets {
        for &t in &threads {
            measure(p, t);
        }
    }
}
