//! Replaying an instance's seed controls on the robot in the simulator (LiDAR and
//! collisions on): the proof that the instance is escapable; and whether that proof
//! still holds for a true robot whose body differs from the assumed one.

use crate::sim::env::{DeadEndEnv, EnvConfig};
use crate::sim::obstacles::ObstacleField;
use crate::world::scenario::Scenario;
use rayon::prelude::*;

/// How one replay went.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    pub id: String,
    pub reached_goal: bool,
    pub collisions: u32,
    /// Steps until the goal was reached (or all controls were used).
    pub steps: usize,
    /// Largest distance between the simulated pose and the stored seed pose, m.
    pub max_deviation: f64,
}

impl Replay {
    pub fn feasible(&self) -> bool {
        self.reached_goal && self.collisions == 0
    }
}

/// Replays the controls of one scenario with the given simulator settings (the
/// scenario's own robot is used, so the controls mean what they meant when generated).
pub fn replay(s: &Scenario, cfg: &EnvConfig) -> Replay {
    let mut cfg = *cfg;
    cfg.robot = s.robot;
    let mut env = DeadEndEnv::from_scenario(s, cfg);
    env.reset(0);
    let mut out = Replay {
        id: s.id.clone(),
        reached_goal: false,
        collisions: 0,
        steps: 0,
        max_deviation: 0.0,
    };
    for (k, c) in s.controls.iter().enumerate() {
        let r = env.step([c.v as f32, c.steer as f32]);
        out.steps = k + 1;
        out.collisions = r.info.collisions;
        if let Some(seed) = s.seed_trajectory.get(k + 1) {
            let p = env.pose();
            out.max_deviation = out.max_deviation.max((p.x - seed.x).hypot(p.y - seed.y));
        }
        if r.terminated || r.truncated {
            out.reached_goal = r.info.reached_goal;
            break;
        }
    }
    out
}

/// Replays every scenario in parallel.
pub fn replay_all(scenarios: &[Scenario], cfg: &EnvConfig) -> Vec<Replay> {
    scenarios.par_iter().map(|s| replay(s, cfg)).collect()
}

/// Whether the seed path still proves `s` escapable for the true robot that `cfg`'s
/// conditions make of `cfg.robot` (a body mismatch): the true footprint clears every
/// obstacle along the seed path (its controls replayed on the scenario's robot, checked
/// every `collision_substep` of corner travel), and no control bends the path more than
/// the true robot can. Always true when the true robot is the assumed one.
pub fn seed_path_fits(s: &Scenario, cfg: &EnvConfig) -> bool {
    let body = cfg.conditions.true_robot(&cfg.robot);
    if body == cfg.robot {
        return true;
    }
    // κ_max = k_p·tan(max_steer)/H of the true robot.
    let kappa_max = body.curvature(1.0);
    let field = ObstacleField::new(&s.obstacles);
    let reach = (body.length - body.rear_overhang).hypot(body.width / 2.0);
    let mut pose = s.start;
    for c in &s.controls {
        let cmd = c.command().sanitized();
        if s.robot.curvature(cmd.steer).abs() > kappa_max + 1e-12 {
            return false;
        }
        let twist = s.robot.twist(cmd);
        let dt = s.robot.dt;
        let travel = (twist.v.abs() + twist.omega.abs() * reach) * dt;
        let n = ((travel / cfg.collision_substep).ceil() as usize).max(1);
        if (1..=n).any(|j| {
            let p = s.robot.integrate(&pose, twist, dt * j as f64 / n as f64);
            field.collides(&body.footprint(&p))
        }) {
            return false;
        }
        pose = s.robot.integrate(&pose, twist, dt);
    }
    true
}
