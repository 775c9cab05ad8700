//! Env 0's every K-th training episode recorded as MCAP
//! (`deadend_common::world::export::recording` writes the file).

use crate::config::ActorConfig;
use crate::pool::TrainingPool;
use deadend_common::sim::vec_env::VecEnv;
use deadend_common::world::export::recording::EpisodeRecorder;
use std::path::PathBuf;

/// MCAP recording of env 0's every K-th episode.
pub(crate) struct EnvZeroRecording {
    pub(crate) dir: Option<PathBuf>,
    pub(crate) every: u64,
    pub(crate) current: Option<EpisodeRecorder>,
    /// The files finished so far.
    pub(crate) done: Vec<PathBuf>,
}

impl EnvZeroRecording {
    pub(crate) fn due(&self, episode: u64) -> bool {
        // Every K-th episode of this incarnation (the id's low 32 bits).
        self.dir.is_some() && (episode & 0xFFFF_FFFF).is_multiple_of(self.every)
    }

    /// Starts recording env 0's episode `episode` (a warning, not an error, if the file
    /// cannot be written).
    pub(crate) fn start(
        &mut self,
        cfg: &ActorConfig,
        pool: &TrainingPool,
        venv: &VecEnv,
        episode: u64,
    ) {
        let Some(dir) = self.dir.as_ref() else {
            return;
        };
        let id = cfg.actor_id;
        // The incarnation in the name, so that a restarted actor keeps what the last wrote.
        let (incarnation, n) = (episode >> 32, episode & 0xFFFF_FFFF);
        let path = dir.join(format!("actor-{id}-{incarnation:08x}-episode-{n:08}.mcap"));
        let env0 = &venv.envs()[0];
        let scenario = pool.scenario(venv.task_index(0) % pool.len());
        let r = std::fs::create_dir_all(dir)
            .map_err(anyhow::Error::from)
            .and_then(|_| {
                let mut r = EpisodeRecorder::start(
                    &path,
                    scenario,
                    id,
                    episode,
                    cfg.env.robot.dt,
                    cfg.env.lidar,
                )?;
                r.pose(0, &env0.pose())?;
                r.scan(0, &env0.pose(), env0.ranges())?;
                Ok(r)
            });
        self.current = match r {
            Ok(r) => Some(r),
            Err(e) => {
                tracing::warn!(path = %path.display(), error = %e, "cannot record episode");
                None
            }
        };
    }
}
