//! Pure pursuit (Coulter 1992) over a path with cusps: the path is cut into runs of
//! one direction; each run is tracked to its end, forwards or backwards, with the
//! circle through the rear axle, tangent to the heading, that passes through a point
//! `lookahead` metres ahead on the run (κ = 2·y / d² in the robot frame); at a cusp the
//! robot stops on the run's end and the next run begins.

use super::hybrid_astar::PathPoint;
use deadend_common::geometry::Pose;
use deadend_common::sim::kinematics::RobotSpec;
use serde::{Deserialize, Serialize};

/// Tracker parameters; every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PurePursuitConfig {
    /// Look-ahead distance, m (0.1: about one and a half search primitives, so the
    /// tracker does not cut the planner's tight arcs).
    pub lookahead: f64,
    /// Speed commands forwards (0.3) and backwards (0.3), as fractions of v_max.
    pub speed: f64,
    pub reverse_speed: f64,
    /// Slows down over this distance before a cusp or the path's end, m (0.25), to no
    /// less than `min_speed` (0.1).
    pub slow_zone: f64,
    pub min_speed: f64,
    /// A run is done within this distance of its end, or once its end lies behind, m
    /// (0.04).
    pub cusp_tolerance: f64,
}

impl Default for PurePursuitConfig {
    fn default() -> Self {
        Self {
            lookahead: 0.1,
            speed: 0.3,
            reverse_speed: 0.3,
            slow_zone: 0.25,
            min_speed: 0.1,
            cusp_tolerance: 0.04,
        }
    }
}

/// Tracks one path; [`PurePursuit::set_path`] starts a new one.
#[derive(Debug, Clone, Default)]
pub struct PurePursuit {
    cfg: PurePursuitConfig,
    path: Vec<PathPoint>,
    /// Runs of one direction: index ranges into `path`.
    runs: Vec<std::ops::Range<usize>>,
    run: usize,
    /// Index of the path point nearest the robot on the current run.
    progress: usize,
}

impl PurePursuit {
    pub fn new(cfg: PurePursuitConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
        }
    }

    pub fn set_path(&mut self, path: Vec<PathPoint>) {
        self.runs.clear();
        let mut start = 0;
        for i in 1..path.len() {
            if path[i].dir != path[i - 1].dir && i > start {
                // The cusp pose ends one run and starts the next.
                self.runs.push(start..i);
                start = i - 1;
            }
        }
        if !path.is_empty() {
            self.runs.push(start..path.len());
        }
        self.path = path;
        self.run = 0;
        self.progress = self.runs.first().map_or(0, |r| r.start);
    }

    pub fn path(&self) -> &[PathPoint] {
        &self.path
    }

    /// Whether every run has been driven.
    pub fn finished(&self) -> bool {
        self.run >= self.runs.len()
    }

    /// The path from the robot's progress on: what must stay collision-free.
    pub fn remaining(&self) -> &[PathPoint] {
        if self.finished() {
            &[]
        } else {
            &self.path[self.progress..]
        }
    }

    /// Distance from the robot to the nearest point of the current run, m.
    pub fn deviation(&self, pose: &Pose) -> f64 {
        match self.runs.get(self.run) {
            Some(r) => self.path[r.clone()]
                .iter()
                .map(|p| (p.pose.position() - pose.position()).norm())
                .fold(f64::INFINITY, f64::min),
            None => 0.0,
        }
    }

    /// The command (v̂, δ̂) at `pose`, or `None` once the path is done.
    pub fn command(&mut self, pose: &Pose, robot: &RobotSpec) -> Option<[f32; 2]> {
        loop {
            let run = self.runs.get(self.run)?.clone();
            let dir = self.path[run.end - 1].dir;
            let here = pose.position();
            // Progress: the nearest point from the current one on (never backwards).
            let mut best = (self.progress.max(run.start), f64::INFINITY);
            for i in self.progress.max(run.start)..run.end {
                let d = (self.path[i].pose.position() - here).norm();
                if d < best.1 {
                    best = (i, d);
                }
            }
            self.progress = best.0;
            let end = self.path[run.end - 1].pose;
            let to_end = end.position() - here;
            let heading = pose.heading().scale(dir);
            // Done with the run: at its end, or past it in the direction of travel.
            let behind = to_end.dot(heading) < 0.0 && to_end.norm() < 0.15;
            if to_end.norm() <= self.cfg.cusp_tolerance || behind {
                self.run += 1;
                if let Some(next) = self.runs.get(self.run) {
                    self.progress = next.start;
                }
                continue;
            }
            // The look-ahead point: the first beyond `lookahead`, else past the run's
            // end along its final heading (so the robot drives onto the end).
            let mut target = None;
            for i in self.progress..run.end {
                if (self.path[i].pose.position() - here).norm() >= self.cfg.lookahead {
                    target = Some(self.path[i].pose.position());
                    break;
                }
            }
            let target = target.unwrap_or_else(|| {
                let beyond = self.cfg.lookahead - to_end.norm();
                end.position() + end.heading().scale(dir * beyond.max(0.0))
            });
            // κ = 2·y / d² in the robot frame.
            let local = (target - here).rotate(-pose.theta);
            let d2 = local.norm_sq().max(1e-9);
            let kappa = 2.0 * local.y / d2;
            let steer = (kappa * robot.wheelbase / robot.yaw_gain).atan() / robot.max_steer;
            let remaining = self.path[self.progress..run.end]
                .windows(2)
                .map(|w| (w[1].pose.position() - w[0].pose.position()).norm())
                .sum::<f64>()
                + (self.path[self.progress].pose.position() - here).norm();
            let base = if dir > 0.0 {
                self.cfg.speed
            } else {
                self.cfg.reverse_speed
            };
            let speed = (base * (remaining / self.cfg.slow_zone).min(1.0)).max(self.cfg.min_speed);
            return Some([(dir * speed) as f32, steer.clamp(-1.0, 1.0) as f32]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path_point(x: f64, y: f64, theta: f64, dir: f64) -> PathPoint {
        PathPoint {
            pose: Pose::new(x, y, theta),
            dir,
        }
    }

    /// Driving the commands through the robot model follows a forward-then-reverse
    /// path with a cusp and ends near its end.
    #[test]
    fn tracks_a_path_with_a_cusp() {
        let robot = RobotSpec::default();
        let mut path = Vec::new();
        for i in 0..=20 {
            path.push(path_point(i as f64 * 0.05, 0.0, 0.0, 1.0));
        }
        // Back up along an arc to the left-behind.
        let r = 0.6;
        for i in 1..=20 {
            let a = i as f64 * 0.04;
            path.push(path_point(1.0 - r * a.sin(), r * (1.0 - a.cos()), -a, -1.0));
        }
        let end = path.last().unwrap().pose;
        let mut pp = PurePursuit::new(PurePursuitConfig::default());
        pp.set_path(path);
        let mut pose = Pose::new(0.0, 0.0, 0.0);
        let mut reversed = false;
        for _ in 0..400 {
            let Some(a) = pp.command(&pose, &robot) else {
                break;
            };
            reversed |= a[0] < 0.0;
            let twist = robot.twist(deadend_common::sim::kinematics::Command::new(
                a[0] as f64,
                a[1] as f64,
            ));
            pose = robot.integrate(&pose, twist, robot.dt);
        }
        assert!(pp.finished(), "did not finish the path");
        assert!(reversed);
        assert!(
            (pose.position() - end.position()).norm() < 0.1,
            "{pose:?} vs {end:?}"
        );
    }
}
