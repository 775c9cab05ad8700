//! Timed elastic band for a car-like robot (Rösmann et al. 2012, 2017; ROS 2's
//! `teb_local_planner`): a band of poses s₁…sₙ and time intervals ΔT₁…ΔTₙ₋₁ from the
//! robot's pose to a local goal on the global path, optimised so that the band keeps
//! clear of obstacles, moves like a car (non-holonomic, minimum turning radius),
//! respects velocity and acceleration limits, and takes little time. Backward motion
//! is allowed (a small penalty on it). The band is warm-started from the last step,
//! resized towards ΔT_ref, and the first interval gives the command.
//!
//! The objective is TEB's weighted sum of squared hinge penalties (g2o's least
//! squares, [`cost`]); it is minimised with argmin's L-BFGS and a More–Thuente line
//! search. Its gradient is written out for the edge terms and taken by central finite
//! differences for the obstacle terms, whose kinks a one-sided analytic slope gets
//! wrong ([`TebGradient`]).

mod cost;

use super::occupancy::OccupancyGrid;
use argmin::core::{Executor, State, TerminationReason};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use cost::BandCost;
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
    /// How the optimiser's gradient is computed (analytic edges, obstacle terms by
    /// central differences).
    pub gradient: TebGradient,
}

/// A band's gradients both ways, whole and of the obstacle terms alone
/// ([`Teb::gradients`]).
#[derive(Debug, Clone, Default)]
pub struct BandGradients {
    pub central: Vec<f64>,
    pub analytic: Vec<f64>,
    pub obstacle_central: Vec<f64>,
    pub obstacle_analytic: Vec<f64>,
    /// Inner poses whose obstacle gradients differ by more than 1e-6: at a tie of the
    /// two footprint circles, at a kink of the distance field's interpolation, neither.
    pub obstacle_gap_sources: [usize; 3],
}

/// The gradient L-BFGS is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum TebGradient {
    // The default until 2026-12-21; the study: docs/experiments/2026-12-16-teb-speed.md.
    /// Central differences over each parameter's own terms (5.0× slower than analytic-edges).
    CentralDifferences,
    // 9.6× faster on the benchmark than central differences, 82.2 % against 87.3 %.
    /// Every term written out: the fastest, but stuck more often.
    Analytic,
    // The objective's derivative where it is smooth, as `Analytic` writes it, so the
    // difference from `CentralDifferences` is what the finite step sees of the sign's
    // jumps (docs/experiments/2026-12-16-teb-speed.md "Where the two gradients part").
    /// Central differences with each interval's direction of motion held: for the gradient audit.
    CentralDifferencesFixedDirection,
    // The obstacle term is where the objective has its kinks; 5.0× faster than central
    // differences with the same success within its interval (87.44 against 87.33 %).
    /// The edges' gradient written out, the obstacle terms' by central differences.
    #[default]
    AnalyticEdges,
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
            gradient: TebGradient::AnalyticEdges,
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

/// How one optimisation of the band ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// It ran its `iterations`.
    Iterations,
    /// L-BFGS's gradient or cost tolerance was met.
    Converged,
    /// A line search failed (no step along the direction decreased the objective as
    /// More–Thuente requires): L-BFGS stops there with the best band so far.
    LineSearchFailed,
    /// The solver returned an error; the band stayed as it started.
    Error,
}

/// What one optimisation did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Optimized {
    /// The objective at the start and at the band kept.
    pub start: f64,
    pub end: f64,
    /// L-BFGS iterations done.
    pub iterations: u64,
    pub stop: Stop,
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
    pub fn optimize(&self, band: &mut Band, grid: &OccupancyGrid, v0: f64) -> Optimized {
        let n = band.poses.len();
        if n < 2 {
            return Optimized {
                start: 0.0,
                end: 0.0,
                iterations: 0,
                stop: Stop::Converged,
            };
        }
        let problem = BandCost::new(self, grid, band, v0);
        let x0 = problem.pack(band);
        let start = problem.total(&x0);
        let solver = LBFGS::new(MoreThuenteLineSearch::new(), self.cfg.lbfgs_memory);
        let result = Executor::new(problem, solver)
            .configure(|s| s.param(x0.clone()).max_iters(self.cfg.iterations))
            .run();
        // A failed line search ends L-BFGS with the best point found so far (restarting
        // it there with an empty memory was tried: in 276 failed searches over 12
        // benchmark episodes, not one restart lowered the objective); an error keeps the
        // start.
        let (best, iterations, stop) = match result {
            Ok(r) => {
                let st = r.state();
                let stop = match st.get_termination_reason() {
                    Some(TerminationReason::MaxItersReached) => Stop::Iterations,
                    Some(TerminationReason::SolverExit(_)) => Stop::LineSearchFailed,
                    _ => Stop::Converged,
                };
                let best = st.get_best_param().cloned().unwrap_or_else(|| x0.clone());
                (best, st.get_iter(), stop)
            }
            Err(_) => (x0, 0, Stop::Error),
        };
        problem.unpack(&best, band);
        Optimized {
            start,
            end: problem.total(&best),
            iterations,
            stop,
        }
    }

    /// The objective's gradients at `band` both ways, over the parameters
    /// [`optimize`](Self::optimize) moves: for the gradient audit
    /// (`examples/teb_gradient_audit.rs`). Empty for a band of fewer than two poses.
    pub fn gradients(&self, band: &Band, grid: &OccupancyGrid, v0: f64) -> BandGradients {
        let n = band.poses.len();
        if n < 2 {
            return BandGradients::default();
        }
        let problem = BandCost::new(self, grid, band, v0);
        let x = problem.pack(band);
        BandGradients {
            central: problem.central_differences(&x, false),
            analytic: problem.analytic(&x),
            obstacle_central: problem.obstacle_central_differences(&x),
            obstacle_analytic: problem.obstacle_analytic(&x),
            obstacle_gap_sources: problem.obstacle_gap_sources(&x, 1.0),
        }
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

    /// The obstacle terms' differences share each heading's sine and cosine between a
    /// position's probes, and give the same numbers as differencing the obstacle term
    /// pose by pose; and the wall is pressed on somewhere.
    fn obstacle_differences_are_pose_by_pose(problem: &BandCost<'_>, x: &[f64], n: usize) {
        let obstacle_cd = problem.obstacle_central_differences(x);
        for (k, g) in obstacle_cd.iter().enumerate().take(3 * (n - 2)) {
            let (mut up, mut down) = (x.to_vec(), x.to_vec());
            up[k] += 1e-5;
            down[k] -= 1e-5;
            let j = k / 3 + 1;
            let plain = (problem.obstacle(&up, j) - problem.obstacle(&down, j)) / 2e-5;
            assert_eq!(plain.to_bits(), g.to_bits(), "parameter {k}");
        }
        assert!(
            obstacle_cd.iter().any(|g| g.abs() > 1e-3),
            "the wall is pressed on"
        );
    }

    /// Every gradient (the sparse central differences, also with the directions held,
    /// the analytic one, and the analytic edges with differenced obstacle terms) equals
    /// central differences of the whole objective, on
    /// bands that press on a wall, turn tighter than the car can, reverse and
    /// speed up, so that every kind of term is active somewhere.
    #[test]
    fn gradients_match_central_differences_of_the_whole_objective() {
        let (teb, grid) = teb_and_wall((-1.5, -1.0), (2.0, 1.0), (0.5, 0.2), 0.2, 0.4);
        let wavy: Vec<Vec2> = (0..=24)
            .map(|k| Vec2::new(k as f64 * 0.05, 0.1 * (k as f64 * 0.3).sin()))
            .collect();
        let backwards: Vec<Vec2> = (0..=20)
            .map(|k| Vec2::new(-k as f64 * 0.05, 0.02 * k as f64))
            .collect();
        let cases = [
            (
                Pose::new(0.0, 0.0, 0.1),
                Pose::new(1.2, 0.05, -0.2),
                &wavy,
                0.12,
                0.4,
                0.1,
            ),
            (
                Pose::new(0.0, 0.0, 0.1),
                Pose::new(1.2, 0.3, 1.2),
                &wavy,
                0.12,
                0.9,
                0.0,
            ),
            (
                Pose::new(0.0, 0.0, 0.0),
                Pose::new(-1.0, 0.4, 0.5),
                &backwards,
                0.1,
                0.3,
                0.35,
            ),
        ];
        let (mut active, mut skipped, mut probed) = (0, 0, 0);
        for (start, goal, path, spacing, speed, v0) in cases {
            let band = Band::along(start, goal, path, spacing, speed);
            let n = band.poses.len();
            let problem = BandCost::new(&teb, &grid, &band, v0);
            let x = problem.pack(&band);
            let analytic = problem.analytic(&x);
            let sparse = problem.central_differences(&x, false);
            // No chord here is within a finite step of turning round, so holding the
            // directions changes no probe.
            assert_eq!(problem.central_differences(&x, true), sparse);
            let analytic_edges = problem.analytic_edges(&x);
            obstacle_differences_are_pose_by_pose(&problem, &x, n);
            // Those that skip their probes as out of the wall's reach are some, not all.
            skipped += (0..n - 2)
                .filter(|&j| {
                    let trig = x[3 * j + 2].sin_cos();
                    problem.obstacle_out_of_reach(x[3 * j], x[3 * j + 1], trig, 1e-5)
                })
                .count();
            probed += n - 2;
            let h = 1e-6;
            for k in 0..x.len() {
                let (mut up, mut down) = (x.clone(), x.clone());
                up[k] += h;
                down[k] -= h;
                let full = (problem.total(&up) - problem.total(&down)) / (2.0 * h);
                assert!(
                    (full - sparse[k]).abs() <= 1e-4 * (1.0 + full.abs()),
                    "band to {goal:?}, parameter {k}: {full} vs sparse {}",
                    sparse[k]
                );
                assert!(
                    (full - analytic_edges[k]).abs() <= 1e-4 * (1.0 + full.abs()),
                    "band to {goal:?}, parameter {k}: {full} vs analytic edges {}",
                    analytic_edges[k]
                );
                assert!(
                    (full - analytic[k]).abs() <= 1e-4 * (1.0 + full.abs()),
                    "band to {goal:?}, parameter {k} of {}: {full} vs {}",
                    x.len(),
                    analytic[k]
                );
                active += usize::from(full.abs() > 1e-3);
            }
        }
        // Not a comparison of zeros.
        assert!(active > 20, "only {active} partials are non-zero");
        assert!(
            skipped > 0 && skipped < probed,
            "{skipped} of {probed} poses out of reach"
        );
    }

    /// The report says how far each optimisation got: never above where it started,
    /// within its iterations, and lower in most warm-started rounds.
    #[test]
    fn optimize_reports_where_it_ended() {
        let (_, grid) = teb_and_wall((-1.5, -1.0), (2.0, 1.0), (0.5, 0.2), 0.2, 0.4);
        let mut lowered = 0;
        for gradient in [
            TebGradient::CentralDifferences,
            TebGradient::Analytic,
            TebGradient::AnalyticEdges,
        ] {
            let teb = Teb::new(
                TebConfig {
                    gradient,
                    ..TebConfig::default()
                },
                RobotSpec::default(),
            );
            for gx in [-1.2, -0.7, 0.6, 1.1, 1.6] {
                for gy in [-0.5, -0.1, 0.2, 0.5] {
                    for theta in [-1.2, -0.3, 0.4, 1.3] {
                        let start = Pose::new(0.0, 0.0, 0.1);
                        let goal = Pose::new(gx, gy, theta);
                        let line: Vec<Vec2> = (0..=20)
                            .map(|k| Vec2::new(gx * k as f64 / 20.0, gy * k as f64 / 20.0))
                            .collect();
                        let mut band = Band::along(start, goal, &line, 0.12, 0.4);
                        // Warm-started rounds, as TEB runs step after step.
                        for _ in 0..6 {
                            band.resize(0.3, 0.1, 3, 30);
                            let r = teb.optimize(&mut band, &grid, 0.1);
                            assert!(r.end <= r.start, "{r:?}");
                            assert!(r.iterations <= 15, "{r:?}");
                            if r.stop == Stop::Iterations {
                                assert_eq!(r.iterations, 15, "{r:?}");
                            }
                            lowered += usize::from(r.end < r.start);
                        }
                    }
                }
            }
        }
        // Not a run of no-ops.
        assert!(
            lowered > 720,
            "only {lowered} of 1440 optimisations lowered it"
        );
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
