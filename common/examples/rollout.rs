//! Plays a scripted vectorised rollout and writes every step's arrays to stdout as raw
//! little-endian bytes: the Rust side of the Python package's parity test
//! (common/python/tests/test_parity.py), which plays the same rollout through
//! `deadend.DeadEndVectorEnv` and compares the bytes.
//!
//! `cargo run -p deadend-common --example rollout -- ENVS STEPS SEED TIER OBSERVATION CONDITIONS INSTANCES INSTANCE_SEED`
//! (TIER `any` for the paper's tiers drawn per instance, CONDITIONS a profile name).
//! The actions are `testkit::scripted_actions`. Per step: N × dim observations (f32), N rewards (f32), N terminated,
//! N truncated and N ended flags (u8), then the terminal observation of each ended env.

use deadend_common::sim::conditions::RobotConditions;
use deadend_common::sim::env::{EnvConfig, Task};
use deadend_common::sim::observation::{OBS_DIM, Variant};
use deadend_common::sim::vec_env::VecEnv;
use deadend_common::world::generator::{GeneratorConfig, generate_all, instance_specs};
use deadend_common::world::scenario::Tier;
use deadend_common::world::seeds::Stream;
use std::io::Write;
use std::sync::Arc;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [
        envs,
        steps,
        seed,
        tier,
        observation,
        conditions,
        instances,
        instance_seed,
    ] = args.as_slice()
    else {
        anyhow::bail!(
            "usage: rollout ENVS STEPS SEED TIER OBSERVATION CONDITIONS INSTANCES INSTANCE_SEED"
        );
    };
    let text = |s: &str| serde_json::Value::String(s.to_owned());
    let tier: Option<Tier> = match tier.as_str() {
        "any" => None,
        t => Some(serde_json::from_value(text(t))?),
    };
    let observation: Variant = serde_json::from_value(text(observation))?;
    let conditions = RobotConditions::profile(conditions)
        .ok_or_else(|| anyhow::anyhow!("conditions {conditions:?}: a profile name"))?;
    let (n, steps, seed): (usize, u32, u64) = (envs.parse()?, steps.parse()?, seed.parse()?);
    let cfg = GeneratorConfig::default();
    let specs = instance_specs(
        Stream::Training,
        instance_seed.parse()?,
        0,
        instances.parse()?,
        tier,
        None,
        &cfg,
    );
    let tasks = generate_all(&specs, &cfg)?
        .iter()
        .map(|s| Arc::new(Task::from_scenario(s)))
        .collect();
    // What the Python package's environments default to: the actors' training settings.
    let env_cfg = EnvConfig {
        observation,
        conditions,
        ..deadend_common::config::actor::training_env()
    };
    let width = observation.dim();
    let mut venv = VecEnv::new(tasks, n, env_cfg, seed);
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let rows = |all: &[f32], out: &mut dyn Write| -> std::io::Result<()> {
        for row in all.chunks(OBS_DIM) {
            for x in &row[..width] {
                out.write_all(&x.to_le_bytes())?;
            }
        }
        Ok(())
    };
    rows(venv.reset(), &mut out)?;
    for t in 0..steps {
        let actions = deadend_common::testkit::scripted_actions(t, n);
        let s = venv.step(&actions);
        rows(&s.obs, &mut out)?;
        for r in &s.rewards {
            out.write_all(&r.to_le_bytes())?;
        }
        for flags in [&s.terminated, &s.truncated] {
            out.write_all(&flags.iter().map(|&b| u8::from(b)).collect::<Vec<u8>>())?;
        }
        let ended: Vec<u8> = s.final_obs.iter().map(|f| u8::from(f.is_some())).collect();
        out.write_all(&ended)?;
        for f in s.final_obs.iter().flatten() {
            rows(f, &mut out)?;
        }
    }
    out.flush()?;
    Ok(())
}
