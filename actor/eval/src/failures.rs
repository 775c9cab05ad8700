//! Drawings and recordings of trials, for the report: the instance as `deadend-world`
//! draws it with the episode over it (`deadend_common::world::export::episode`: the
//! footprint along the path, forward blue, reverse orange, blocked steps red), or the
//! episode as MCAP in the actors' layout. Both play the trial again, which gives the
//! same episode: the method is reset and the LiDAR noise is seeded from the instance.

use super::{Trial, run_trial_traced};
use crate::methods::Method;
use deadend_common::sim::env::EnvConfig;
use deadend_common::world::export::episode;
use deadend_common::world::scenario::Scenario;
use std::path::{Path, PathBuf};

/// Plays the first `limit` failed trials of `trials` again with `method` and writes
/// one drawing each into `dir` (`METHOD-INSTANCE.svg`); returns the files.
pub fn draw(
    trials: &[Trial],
    scenarios: &[Scenario],
    method: &mut dyn Method,
    cfg: &EnvConfig,
    limit: usize,
    dir: &Path,
) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for t in trials.iter().filter(|t| !t.success).take(limit) {
        let Some(s) = scenarios.iter().find(|s| s.id == t.scenario) else {
            continue;
        };
        let mut ep = episode::Episode {
            poses: vec![s.start],
            ..Default::default()
        };
        let again = run_trial_traced(&t.method, method, s, cfg, &mut |st| {
            ep.poses.push(st.pose);
            ep.reverse.push(st.action[0] < 0.0);
            ep.collided.push(st.collided);
        });
        let outcome = if again.crashed { "crash" } else { "time-out" };
        let caption = format!(
            "{} on {}: {outcome} after {} steps, {} collisions ({} {} {} exit {})",
            t.method, s.id, again.steps, again.collisions, t.tier, t.realization, t.style, t.exit
        );
        std::fs::create_dir_all(dir)?;
        let file = dir.join(format!("{}-{}.svg", t.method, s.id));
        std::fs::write(&file, episode::svg(s, &ep, &caption))?;
        out.push(file);
    }
    Ok(out)
}

/// Which trials [`record`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RecordWhich {
    /// Every trial.
    All,
    /// Failed trials only.
    Failures,
}

/// Plays the chosen trials of `trials` again with `method` and records each as MCAP in
/// `dir` (`METHOD-INSTANCE.mcap`), in the layout the actors record training episodes
/// in (crate::recorder), so Foxglove opens a failed trial as it opens a training
/// episode. Returns the files.
pub fn record(
    trials: &[Trial],
    scenarios: &[Scenario],
    method: &mut dyn Method,
    cfg: &EnvConfig,
    which: RecordWhich,
    dir: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    use deadend_common::world::export::recording::EpisodeRecorder;
    std::fs::create_dir_all(dir)?;
    let mut out = Vec::new();
    for (k, t) in trials.iter().enumerate() {
        if which == RecordWhich::Failures && t.success {
            continue;
        }
        let Some(s) = scenarios.iter().find(|s| s.id == t.scenario) else {
            continue;
        };
        let file = dir.join(format!("{}-{}.mcap", t.method, s.id));
        let mut rec =
            EpisodeRecorder::start(&file, s, u32::MAX, k as u64, cfg.robot.dt, cfg.lidar)?;
        rec.pose(0, &s.start)?;
        let mut failed = None;
        run_trial_traced(&t.method, method, s, cfg, &mut |st| {
            let r = rec
                .scan(st.step - 1, &st.pose_before, st.ranges_before)
                .and_then(|_| rec.step(st.step, st.action, st.reward as f32, st.collided, 0))
                .and_then(|_| rec.pose(st.step, &st.pose));
            if let Err(e) = r {
                failed.get_or_insert(e);
            }
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        out.push(rec.finish()?);
    }
    Ok(out)
}
