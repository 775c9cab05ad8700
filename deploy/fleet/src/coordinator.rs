//! The fleet's curriculum coordinator: takes every actor's episode reports, decides the
//! tier with one [`Curriculum`] for the whole fleet, and announces it a few times a
//! second so that actors that start late or restart follow it too.

use deadend_common::curriculum::{Curriculum, CurriculumConfig};
use deadend_common::net::transport::{Topic, Transport, TransportConfig};
use deadend_common::wire::episode_report::EpisodeReport;
use deadend_common::wire::tier_announcement::TierAnnouncement;
use deadend_common::world::scenario::Tier;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What the fleet's episodes look like so far.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetEpisodes {
    pub tier: Tier,
    /// Tier changes so far, with the episode count at which each happened.
    pub changes: Vec<(Tier, u64)>,
    pub episodes: u64,
    pub goals: u64,
    pub crashes: u64,
    /// Goal rate over the fleet's last 200 episodes (any tier).
    pub recent_goal_rate: f64,
    /// Crash and time-out (step limit) rates over the same 200 episodes.
    pub recent_crash_rate: f64,
    pub recent_timeout_rate: f64,
    /// Mean collisions per episode over the same 200 episodes.
    pub recent_collisions: f64,
    /// Goal rate in the curriculum's window at the current tier.
    pub window_goal_rate: f64,
    pub mean_return_recent: f64,
    pub bad_messages: u64,
}

impl FleetEpisodes {
    /// No episodes yet, at `tier`.
    pub fn at(tier: Tier) -> Self {
        Self {
            tier,
            changes: Vec::new(),
            episodes: 0,
            goals: 0,
            crashes: 0,
            recent_goal_rate: 0.0,
            recent_crash_rate: 0.0,
            recent_timeout_rate: 0.0,
            recent_collisions: 0.0,
            window_goal_rate: 0.0,
            mean_return_recent: 0.0,
            bad_messages: 0,
        }
    }
}

/// Runs the coordinator on its own thread until `stop`.
pub struct Coordinator {
    stats: Arc<Mutex<FleetEpisodes>>,
    thread: Option<std::thread::JoinHandle<anyhow::Result<()>>>,
}

impl Coordinator {
    pub fn start(
        transport: &TransportConfig,
        cfg: CurriculumConfig,
        stop: Arc<AtomicBool>,
    ) -> anyhow::Result<Self> {
        let stats = Arc::new(Mutex::new(FleetEpisodes::at(cfg.start)));
        let t = Transport::open(transport)?;
        let mut reports = t.subscriber(Topic::Episodes)?;
        let mut announce = t.publisher(Topic::Curriculum)?;
        let shared = stats.clone();
        // The start time: a restarted coordinator's announcements supersede the last one's.
        let incarnation = deadend_common::net::lifecycle::incarnation_now();
        let thread = std::thread::spawn(move || -> anyhow::Result<()> {
            let _t = t;
            let mut curriculum = Curriculum::new(cfg);
            let mut recent: VecDeque<EpisodeReport> = VecDeque::with_capacity(200);
            let mut seq = 0u64;
            let mut last = Instant::now() - Duration::from_secs(1);
            while !stop.load(Ordering::Relaxed) {
                let mut got = 0;
                while let Some(m) = reports.try_recv_with(EpisodeReport::from_bytes)? {
                    got += 1;
                    let mut s = shared.lock().unwrap();
                    let r = match m {
                        Ok(r) => r,
                        Err(e) => {
                            s.bad_messages += 1;
                            tracing::warn!(error = %e, "bad episode report");
                            continue;
                        }
                    };
                    s.episodes += 1;
                    s.goals += r.reached_goal as u64;
                    s.crashes += r.crashed as u64;
                    if recent.len() == 200 {
                        recent.pop_front();
                    }
                    recent.push_back(r);
                    if let Some(next) = curriculum.record(r.tier, r.reached_goal) {
                        tracing::info!(
                            tier = next.name(),
                            episodes = s.episodes,
                            "curriculum: next tier"
                        );
                        let at = s.episodes;
                        s.changes.push((next, at));
                        last = Instant::now() - Duration::from_secs(1); // announce now
                    }
                    s.tier = curriculum.tier();
                    let n = recent.len() as f64;
                    let rate = |f: fn(&EpisodeReport) -> bool| {
                        recent.iter().filter(|r| f(r)).count() as f64 / n
                    };
                    s.recent_goal_rate = rate(|r| r.reached_goal);
                    s.recent_crash_rate = rate(|r| r.crashed);
                    s.recent_timeout_rate = rate(|r| r.truncated && !r.reached_goal);
                    s.recent_collisions =
                        recent.iter().map(|r| r.collisions as f64).sum::<f64>() / n;
                    s.mean_return_recent = recent.iter().map(|r| r.episode_return).sum::<f64>() / n;
                    s.window_goal_rate = curriculum.goal_rate();
                }
                if last.elapsed() >= Duration::from_millis(200) {
                    seq += 1;
                    let changes = shared.lock().unwrap().changes.len() as u32;
                    announce.send(
                        &TierAnnouncement {
                            tier: curriculum.tier(),
                            changes,
                            seq,
                            incarnation,
                        }
                        .to_bytes(),
                    )?;
                    last = Instant::now();
                }
                if got == 0 {
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            Ok(())
        });
        Ok(Self {
            stats,
            thread: Some(thread),
        })
    }

    pub fn stats(&self) -> FleetEpisodes {
        self.stats.lock().unwrap().clone()
    }

    /// Waits for the thread (after `stop` was set) and reports its error, if any.
    pub fn join(mut self) -> anyhow::Result<FleetEpisodes> {
        if let Some(t) = self.thread.take() {
            t.join()
                .map_err(|_| anyhow::anyhow!("coordinator thread panicked"))??;
        }
        Ok(self.stats())
    }
}
