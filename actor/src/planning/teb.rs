//! Timed elastic band for a car-like robot (Rösmann et al. 2012, 2017; ROS 2's
//! `teb_local_planner`): a band of poses s₁…sₙ and time intervals ΔT₁…ΔTₙ₋₁ from the
//! robot's pose to a local goal on the global path, optimised so that the band keeps
//! clear of obstacles, moves like a car (non-holonomic, minimum turning radius),
//! respects velocity and acceleration limits, and takes little time. Backward motion
//! is allowed (a small penalty on it). The band is warm-started from the last step,
//! resized towards ΔT_ref, and the first interval gives the command.
//!
//! The objective is TEB's weighted sum of squared hinge penalties (g2o's least
//! squares); it is minimised with argmin's L-BFGS and a More–Thuente line search,
//! on central finite-difference gradients.

use super::occupancy::OccupancyGrid;
use argmin::core::{CostFunction, Error as ArgminError, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use deadend_common::geometry::{Pose, Vec2, wrap_angle};
use deadend_common::sim::kinematics::RobotSpec;
use serde::{Deserialize, Serialize};

/// TEB parameters (teb_local_planner names); every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TebConfig {
    /// Reference time between poses, s (0.3: TEB's `dt_ref`, docs/paper.md), and the hysteresis of
    /// the band's resizing (0.1).
    pub dt_ref: f64,
    pub dt_hysteresis: f64,
    /// Velocity limits, m/s and rad/s (0.4 forward, 0.3 backward, 1.5).
    pub max_vel_x: f64,
    pub max_vel_x_backwards: f64,
    pub max_vel_theta: f64,
    /// Acceleration limits, m/s² and rad/s² (0.5, 1.5).
    pub acc_lim_x: f64,
    pub acc_lim_theta: f64,
    /// Clearance kept between the footprint model (two circles covering the
    /// rectangle) and obstacles, m (0.03: TEB's 0.5 is for a larger platform and is
    /// wider than these dead ends).
    pub min_obstacle_dist: f64,
    /// Margin added inside every hinge penalty (0.02).
    pub penalty_epsilon: f64,
    /// Weights (teb_local_planner defaults, carlike tuning).
    pub weight_obstacle: f64,
    pub weight_kinematics_nh: f64,
    pub weight_kinematics_forward_drive: f64,
    pub weight_kinematics_turning_radius: f64,
    pub weight_max_vel_x: f64,
    pub weight_max_vel_theta: f64,
    pub weight_acc_lim_x: f64,
    pub weight_acc_lim_theta: f64,
    pub weight_optimaltime: f64,
    /// How far along the global path the local goal lies, m (1.5).
    pub max_global_plan_lookahead_dist: f64,
    /// L-BFGS iterations per optimisation (15) and its memory (7).
    pub iterations: u64,
    pub lbfgs_memory: usize,
    /// Band size limits (3, 30).
    pub min_samples: usize,
    pub max_samples: usize,
}

impl Default for TebConfig {
    fn default() -> Self {
        Self {
            dt_ref: 0.3,
            dt_hysteresis: 0.1,
            max_vel_x: 0.4,
            max_vel_x_backwards: 0.3,
            max_vel_theta: 1.5,
            acc_lim_x: 0.5,
            acc_lim_theta: 1.5,
            min_obstacle_dist: 0.03,
            penalty_epsilon: 0.02,
            weight_obstacle: 50.0,
            weight_kinematics_nh: 1000.0,
            weight_kinematics_forward_drive: 1.0,
            weight_kinematics_turning_radius: 1.0,
            weight_max_vel_x: 2.0,
            weight_max_vel_theta: 1.0,
            weight_acc_lim_x: 1.0,
            weight_acc_lim_theta: 1.0,
            weight_optimaltime: 1.0,
            max_global_plan_lookahead_dist: 1.5,
            iterations: 15,
            lbfgs_memory: 7,
            min_samples: 3,
            max_samples: 30,
        }
    }
}

/// The band: poses and the time between consecutive ones.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Band {
    pub poses: Vec<Pose>,
    pub dts: Vec<f64>,
}

impl Band {
    /// Poses along `path` (2-D points from the robot towards the goal) from `start`
    /// to `goal`, every `spacing` metres, headings along the path; intervals for
    /// driving it at `speed`.
    pub fn along(start: Pose, goal: Pose, path: &[Vec2], spacing: f64, speed: f64) -> Self {
        let mut pts = vec![start.position()];
        let mut acc = 0.0;
        for w in path.windows(2) {
            acc += (w[1] - w[0]).norm();
            if acc >= spacing {
                pts.push(w[1]);
                acc = 0.0;
            }
        }
        if (goal.position() - *pts.last().unwrap_or(&start.position())).norm() < spacing * 0.5
            && pts.len() > 1
        {
            pts.pop();
        }
        pts.push(goal.position());
        // A goal behind the robot is driven to backwards (teb's initialisation): the
        // inner poses then face away from the direction of travel.
        let backwards = (goal.position() - start.position()).dot(start.heading()) < 0.0;
        let flip = if backwards { std::f64::consts::PI } else { 0.0 };
        let mut poses = Vec::with_capacity(pts.len());
        for (i, p) in pts.iter().enumerate() {
            let theta = if i == 0 {
                start.theta
            } else if i + 1 == pts.len() {
                goal.theta
            } else {
                let d = pts[i + 1] - pts[i - 1];
                wrap_angle(d.y.atan2(d.x) + flip)
            };
            poses.push(Pose::new(p.x, p.y, theta));
        }
        let dts = poses
            .windows(2)
            .map(|w| ((w[1].position() - w[0].position()).norm() / speed).max(0.05))
            .collect();
        Self { poses, dts }
    }

    /// Inserts poses where an interval exceeds ΔT_ref + hysteresis and removes them
    /// where it is below ΔT_ref − hysteresis (teb's autoResize).
    pub fn resize(&mut self, dt_ref: f64, hysteresis: f64, min: usize, max: usize) {
        let mut i = 0;
        while i < self.dts.len() {
            let dt = self.dts[i];
            if dt > dt_ref + hysteresis && self.poses.len() < max {
                let (a, b) = (self.poses[i], self.poses[i + 1]);
                let mid = Pose::new(
                    0.5 * (a.x + b.x),
                    0.5 * (a.y + b.y),
                    a.theta + 0.5 * wrap_angle(b.theta - a.theta),
                );
                self.poses.insert(i + 1, mid);
                self.dts[i] = 0.5 * dt;
                self.dts.insert(i + 1, 0.5 * dt);
                i += 2;
            } else if dt < dt_ref - hysteresis && self.poses.len() > min && i + 1 < self.dts.len() {
                // Merge interval i into i + 1 by dropping pose i + 1.
                self.poses.remove(i + 1);
                let merged = self.dts[i] + self.dts[i + 1];
                self.dts.remove(i + 1);
                self.dts[i] = merged;
                i += 1;
            } else {
                i += 1;
            }
        }
    }

    /// Signed speed (+: forward) and yaw rate of interval i.
    pub fn velocity(&self, i: usize) -> (f64, f64) {
        let (a, b) = (self.poses[i], self.poses[i + 1]);
        let d = b.position() - a.position();
        let dt = self.dts[i].max(1e-3);
        let dir = if d.dot(a.heading()) >= 0.0 { 1.0 } else { -1.0 };
        (dir * d.norm() / dt, wrap_angle(b.theta - a.theta) / dt)
    }
}

/// The TEB optimiser for one robot.
#[derive(Debug, Clone)]
pub struct Teb {
    cfg: TebConfig,
    robot: RobotSpec,
    min_turning_radius: f64,
    /// Footprint model: circle centres ahead of the rear axle, and their radius.
    circles: [f64; 2],
    circle_radius: f64,
}

impl Teb {
    pub fn new(cfg: TebConfig, robot: RobotSpec) -> Self {
        // Two circles on the centre line covering the rectangle: centres a quarter
        // length either side of the footprint centre.
        let centre = robot.length / 2.0 - robot.rear_overhang;
        let q = robot.length / 4.0;
        Self {
            cfg,
            min_turning_radius: 1.0 / robot.curvature(1.0),
            circles: [centre - q, centre + q],
            circle_radius: q.hypot(robot.width / 2.0),
            robot,
        }
    }

    pub fn config(&self) -> &TebConfig {
        &self.cfg
    }

    /// The distance from a footprint circle's centre beyond which the obstacle term
    /// is zero, m: r + min_obstacle_dist + ε.
    pub fn obstacle_reach(&self) -> f64 {
        self.circle_radius + self.cfg.min_obstacle_dist + self.cfg.penalty_epsilon
    }

    /// Clearance of the footprint model at `pose`, m (negative: overlapping).
    pub fn clearance(&self, grid: &OccupancyGrid, pose: &Pose) -> f64 {
        self.circles
            .iter()
            .map(|&off| {
                grid.distance_smooth(pose.transform(Vec2::new(off, 0.0))) - self.circle_radius
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Optimises the band's inner poses and every interval; the first and last pose
    /// stay. `v0` is the robot's current signed speed.
    pub fn optimize(&self, band: &mut Band, grid: &OccupancyGrid, v0: f64) -> f64 {
        let n = band.poses.len();
        if n < 2 {
            return 0.0;
        }
        let problem = BandCost {
            teb: self,
            grid,
            first: band.poses[0],
            last: band.poses[n - 1],
            n,
            v0,
        };
        let x0 = problem.pack(band);
        let solver = LBFGS::new(MoreThuenteLineSearch::new(), self.cfg.lbfgs_memory);
        let result = Executor::new(problem, solver)
            .configure(|s| s.param(x0.clone()).max_iters(self.cfg.iterations))
            .run();
        // A failed line search keeps the best point found so far (or the start).
        let best = match result {
            Ok(r) => r.state().get_best_param().cloned().unwrap_or(x0),
            Err(_) => x0,
        };
        problem.unpack(&best, band);
        problem.total(&best)
    }

    /// The command (v̂, δ̂) of the band's first interval.
    pub fn command(&self, band: &Band) -> [f32; 2] {
        if band.dts.is_empty() {
            return [0.0, 0.0];
        }
        let (v, omega) = band.velocity(0);
        let v = v.clamp(-self.cfg.max_vel_x_backwards, self.cfg.max_vel_x);
        if v.abs() < 1e-3 {
            return [0.0, 0.0];
        }
        // A car turns by curvature: κ = ω / v.
        let kappa = omega / v;
        let steer =
            (kappa * self.robot.wheelbase / self.robot.yaw_gain).atan() / self.robot.max_steer;
        [
            (v / self.robot.max_speed) as f32,
            steer.clamp(-1.0, 1.0) as f32,
        ]
    }
}

/// Hinge: how far `x` exceeds `bound − ε` (0 below).
fn above(x: f64, bound: f64, eps: f64) -> f64 {
    (x - (bound - eps)).max(0.0)
}

/// Hinge: how far `x` falls short of `bound + ε` (0 above).
fn below(x: f64, bound: f64, eps: f64) -> f64 {
    ((bound + eps) - x).max(0.0)
}

/// The band as an argmin problem over [x, y, θ of poses 1..n−1, then ΔT of every
/// interval].
#[derive(Clone, Copy)]
struct BandCost<'a> {
    teb: &'a Teb,
    grid: &'a OccupancyGrid,
    first: Pose,
    last: Pose,
    n: usize,
    v0: f64,
}

impl BandCost<'_> {
    fn pack(&self, band: &Band) -> Vec<f64> {
        let mut x = Vec::with_capacity(3 * (self.n - 2) + self.n - 1);
        for p in &band.poses[1..self.n - 1] {
            x.extend([p.x, p.y, p.theta]);
        }
        x.extend(&band.dts);
        x
    }

    fn unpack(&self, x: &[f64], band: &mut Band) {
        for i in 1..self.n - 1 {
            let k = 3 * (i - 1);
            band.poses[i] = Pose::new(x[k], x[k + 1], wrap_angle(x[k + 2]));
        }
        let t0 = 3 * (self.n - 2);
        for (i, dt) in band.dts.iter_mut().enumerate() {
            *dt = x[t0 + i].max(0.01);
        }
    }

    fn pose(&self, x: &[f64], i: usize) -> Pose {
        if i == 0 {
            self.first
        } else if i == self.n - 1 {
            self.last
        } else {
            let k = 3 * (i - 1);
            Pose::new(x[k], x[k + 1], x[k + 2])
        }
    }

    /// (sin θ, cos θ) of every pose of `x`: the trigonometry the terms share, computed
    /// once per evaluation rather than in every term that needs it.
    fn trig(&self, x: &[f64]) -> Vec<(f64, f64)> {
        (0..self.n)
            .map(|i| self.pose(x, i).theta.sin_cos())
            .collect()
    }

    /// TEB's objective: Σ w·e² over its edges.
    fn total(&self, x: &[f64]) -> f64 {
        // The line search calls this often: a band of at most 64 poses keeps its
        // trigonometry on the stack.
        let mut stack = [(0.0, 0.0); 64];
        let heap;
        let trig: &[(f64, f64)] = if self.n <= stack.len() {
            for (i, t) in stack[..self.n].iter_mut().enumerate() {
                *t = self.pose(x, i).theta.sin_cos();
            }
            &stack[..self.n]
        } else {
            heap = self.trig(x);
            &heap
        };
        (0..self.n - 1).map(|i| self.edge(x, i, trig)).sum::<f64>()
            + (1..self.n - 1).map(|i| self.obstacle(x, i)).sum::<f64>()
    }

    /// Signed speed and yaw rate of interval i, and the interval (≥ 0.01 s).
    fn motion(&self, x: &[f64], i: usize, trig: &[(f64, f64)]) -> (f64, f64, f64) {
        let (a, b) = (self.pose(x, i), self.pose(x, i + 1));
        let dti = x[3 * (self.n - 2) + i].max(0.01);
        let d = b.position() - a.position();
        let (sa, ca) = trig[i];
        let along = d.x * ca + d.y * sa;
        let dir = if along >= 0.0 { 1.0 } else { -1.0 };
        (
            dir * d.norm() / dti,
            wrap_angle(b.theta - a.theta) / dti,
            dti,
        )
    }

    /// The terms of interval i: kinematics, limits, time, and acceleration from
    /// interval i − 1 (the robot's speed for the first). Depends on poses i − 1 … i + 1
    /// and intervals i − 1, i only, so a finite difference needs three of these.
    fn edge(&self, x: &[f64], i: usize, trig: &[(f64, f64)]) -> f64 {
        let c = &self.teb.cfg;
        let eps = c.penalty_epsilon;
        let raw_dt = x[3 * (self.n - 2) + i];
        let (a, b) = (self.pose(x, i), self.pose(x, i + 1));
        let mut cost = 1e4 * below(raw_dt, 0.01, 0.0).powi(2);
        let d = b.position() - a.position();
        let dist = d.norm();
        let dtheta = wrap_angle(b.theta - a.theta);
        // Non-holonomic: both headings agree with the chord, |(h_a + h_b) × d|.
        let (sa, ca) = trig[i];
        let (sb, cb) = trig[i + 1];
        let nh = (ca + cb) * d.y - (sa + sb) * d.x;
        cost += c.weight_kinematics_nh * nh * nh;
        // Forward drive preferred (backwards allowed: small weight).
        let along = d.x * ca + d.y * sa;
        cost += c.weight_kinematics_forward_drive * below(along, 0.0, 0.0).powi(2);
        // Minimum turning radius: r = dist / |Δθ|.
        if dtheta.abs() > 1e-6 {
            let r = dist / dtheta.abs();
            cost += c.weight_kinematics_turning_radius
                * below(r, self.teb.min_turning_radius, eps).powi(2);
        }
        let (v, omega, dti) = self.motion(x, i, trig);
        cost += c.weight_max_vel_x
            * (above(v, c.max_vel_x, eps).powi(2) + below(v, -c.max_vel_x_backwards, eps).powi(2));
        cost += c.weight_max_vel_theta * above(omega.abs(), c.max_vel_theta, eps).powi(2);
        let (prev_v, prev_omega, span) = if i == 0 {
            (self.v0, 0.0, dti)
        } else {
            let (pv, po, pdt) = self.motion(x, i - 1, trig);
            (pv, po, 0.5 * (pdt + dti))
        };
        let acc = (v - prev_v) / span;
        let alpha = (omega - prev_omega) / span;
        cost += c.weight_acc_lim_x * above(acc.abs(), c.acc_lim_x, eps).powi(2);
        cost += c.weight_acc_lim_theta * above(alpha.abs(), c.acc_lim_theta, eps).powi(2);
        cost + c.weight_optimaltime * dti * dti
    }

    /// The obstacle term of inner pose i.
    fn obstacle(&self, x: &[f64], i: usize) -> f64 {
        let c = &self.teb.cfg;
        let clear = self.teb.clearance(self.grid, &self.pose(x, i));
        c.weight_obstacle * below(clear, c.min_obstacle_dist, c.penalty_epsilon).powi(2)
    }

    /// The part of the objective parameter k enters (`trig` of `x`).
    fn local(&self, x: &[f64], k: usize, trig: &[(f64, f64)]) -> f64 {
        let t0 = 3 * (self.n - 2);
        let edges = self.n - 1;
        let (lo, hi, pose) = if k < t0 {
            // Pose j = k / 3 + 1 enters edges j − 1, j, j + 1 and its obstacle term.
            let j = k / 3 + 1;
            (j - 1, (j + 1).min(edges - 1), Some(j))
        } else {
            // Interval i enters edges i and i + 1.
            let i = k - t0;
            (i, (i + 1).min(edges - 1), None)
        };
        (lo..=hi).map(|i| self.edge(x, i, trig)).sum::<f64>()
            + pose.map_or(0.0, |j| self.obstacle(x, j))
    }
}

impl CostFunction for BandCost<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Self::Param) -> Result<f64, ArgminError> {
        Ok(self.total(x))
    }
}

impl Gradient for BandCost<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, x: &Self::Param) -> Result<Vec<f64>, ArgminError> {
        // Central differences, (f(x + h) − f(x − h)) / 2h, over only the terms each
        // parameter enters: O(n) per gradient instead of O(n²).
        let h = 1e-5;
        let mut probe = x.clone();
        let mut trig = self.trig(x);
        let t0 = 3 * (self.n - 2);
        let mut g = vec![0.0; x.len()];
        for k in 0..x.len() {
            // Only a heading's probe changes the trigonometry, and only its own pose's.
            let heading_of = (k < t0 && k % 3 == 2).then_some(k / 3 + 1);
            let orig = probe[k];
            let mut at = |value: f64| {
                probe[k] = value;
                if let Some(j) = heading_of {
                    trig[j] = value.sin_cos();
                }
                self.local(&probe, k, &trig)
            };
            let up = at(orig + h);
            let down = at(orig - h);
            probe[k] = orig;
            if let Some(j) = heading_of {
                trig[j] = orig.sin_cos();
            }
            g[k] = (up - down) / (2.0 * h);
        }
        Ok(g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use deadend_common::geometry::OrientedBox;

    /// The default TEB and a grid over [lo, hi] holding one thin wall.
    fn teb_and_wall(
        lo: (f64, f64),
        hi: (f64, f64),
        centre: (f64, f64),
        yaw: f64,
        half_length: f64,
    ) -> (Teb, OccupancyGrid) {
        let mut grid = OccupancyGrid::new(Vec2::new(lo.0, lo.1), Vec2::new(hi.0, hi.1), 0.05);
        grid.mark_box(&OrientedBox {
            center: Vec2::new(centre.0, centre.1),
            yaw,
            half_length,
            half_width: 0.005,
        });
        grid.refresh_distances();
        (Teb::new(TebConfig::default(), RobotSpec::default()), grid)
    }

    /// In open space the band straightens towards the goal and drives forwards at
    /// about the speed limit; a wall beside the straight line pushes the band away.
    #[test]
    fn band_keeps_clear_and_moves_forwards() {
        let (teb, grid) = teb_and_wall((-1.0, -1.0), (3.0, 1.0), (0.8, 0.2), 0.0, 0.2);
        let start = Pose::new(0.0, 0.0, 0.0);
        let goal = Pose::new(1.5, 0.0, 0.0);
        let line: Vec<Vec2> = (0..=30).map(|k| Vec2::new(k as f64 * 0.05, 0.0)).collect();
        let mut band = Band::along(start, goal, &line, 0.12, 0.4);
        for _ in 0..5 {
            teb.optimize(&mut band, &grid, 0.0);
            band.resize(0.3, 0.1, 3, 30);
        }
        for p in &band.poses[1..band.poses.len() - 1] {
            let c = teb.clearance(&grid, p);
            assert!(c > 0.0, "pose {p:?} overlaps the wall (clearance {c})");
        }
        let cmd = teb.command(&band);
        assert!(cmd[0] > 0.05, "should drive forwards: {cmd:?}");
        // Nearly straight path: every pose heads roughly along +x.
        assert!(
            band.poses.iter().all(|p| p.theta.abs() < 0.8),
            "{:?}",
            band.poses
        );
    }

    /// With the goal straight behind and no room ahead, the band backs up.
    #[test]
    fn band_reverses_to_a_goal_behind() {
        let (teb, grid) = teb_and_wall(
            (-2.0, -1.0),
            (1.0, 1.0),
            (0.45, 0.0),
            std::f64::consts::FRAC_PI_2,
            0.5,
        );
        let start = Pose::new(0.0, 0.0, 0.0);
        let goal = Pose::new(-1.0, 0.0, 0.0);
        let line: Vec<Vec2> = (0..=20).map(|k| Vec2::new(-k as f64 * 0.05, 0.0)).collect();
        let mut band = Band::along(start, goal, &line, 0.12, 0.3);
        teb.optimize(&mut band, &grid, 0.0);
        let cmd = teb.command(&band);
        assert!(cmd[0] < -0.05, "should back up: {cmd:?}");
    }

    /// The sparse gradient (each parameter's own terms) equals central differences
    /// of the whole objective.
    #[test]
    fn sparse_gradient_matches_the_full_one() {
        let (teb, grid) = teb_and_wall((-1.0, -1.0), (2.0, 1.0), (0.5, 0.25), 0.2, 0.4);
        let line: Vec<Vec2> = (0..=24)
            .map(|k| Vec2::new(k as f64 * 0.05, 0.1 * (k as f64 * 0.3).sin()))
            .collect();
        let band = Band::along(
            Pose::new(0.0, 0.0, 0.1),
            Pose::new(1.2, 0.05, -0.2),
            &line,
            0.12,
            0.4,
        );
        let n = band.poses.len();
        let problem = BandCost {
            teb: &teb,
            grid: &grid,
            first: band.poses[0],
            last: band.poses[n - 1],
            n,
            v0: 0.1,
        };
        let x = problem.pack(&band);
        let sparse = problem.gradient(&x).unwrap();
        let h = 1e-5;
        for k in 0..x.len() {
            let (mut up, mut down) = (x.clone(), x.clone());
            up[k] += h;
            down[k] -= h;
            let full = (problem.total(&up) - problem.total(&down)) / (2.0 * h);
            assert!(
                (full - sparse[k]).abs() <= 1e-4 * (1.0 + full.abs()),
                "parameter {k}: {full} vs {}",
                sparse[k]
            );
        }
    }

    #[test]
    fn resize_keeps_intervals_near_the_reference() {
        let line: Vec<Vec2> = (0..=40).map(|k| Vec2::new(k as f64 * 0.05, 0.0)).collect();
        let mut band = Band::along(
            Pose::new(0.0, 0.0, 0.0),
            Pose::new(2.0, 0.0, 0.0),
            &line,
            0.6,
            0.5,
        );
        // Intervals of 1.2 s: split until ≤ 0.4 s.
        for _ in 0..4 {
            band.resize(0.3, 0.1, 3, 30);
        }
        assert!(
            band.dts.iter().all(|&dt| dt <= 0.4 + 1e-9),
            "{:?}",
            band.dts
        );
        assert_eq!(band.dts.len() + 1, band.poses.len());
    }
}
