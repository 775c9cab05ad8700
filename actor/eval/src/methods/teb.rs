//! TEB as a method, as ROS 2 runs it: a global planner gives a 2-D path on the grid
//! (steepest descent of the obstacle-aware cost-to-go, NavFn's approach) and the
//! timed elastic band ([`deadend_planners::teb`]) optimises the local trajectory to a
//! goal on that path `max_global_plan_lookahead_dist` ahead; the command comes from the
//! band's first interval. The grid is built from the scans by odometry, as for Hybrid
//! A*; after a step that collided the robot backs off for a few steps (Nav2's
//! recovery) and the band starts afresh.

use super::{CollisionRecovery, Method, Sensing, relative_point};
use deadend_common::geometry::{Pose, Vec2};
use deadend_common::sim::kinematics::RobotSpec;
use deadend_common::sim::lidar::LidarSpec;
use deadend_common::world::scenario::Scenario;
use deadend_planners::cost_to_go::CostToGo;
use deadend_planners::occupancy::OccupancyGrid;
use deadend_planners::teb::{Band, Optimized, Teb, TebConfig, TebGradient};
use serde::{Deserialize, Serialize};

/// The method's settings; every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TebMethodConfig {
    pub teb: TebConfig,
    /// The global planner's clearance from obstacles, m (0.105: as Hybrid A*'s
    /// 2-D heuristic).
    pub global_clearance: f64,
    /// Optimise–resize rounds per control step (2; teb's outer iterations).
    pub outer_iterations: usize,
    /// Start the band afresh when the local goal jumps farther than this, m (0.3).
    pub reinit_distance: f64,
    /// Back-up steps after a collision (3).
    pub recovery_steps: u32,
    /// The grid spans the start and the goal plus this margin, m (3.0).
    pub grid_margin: f64,
}

impl Default for TebMethodConfig {
    fn default() -> Self {
        Self {
            teb: TebConfig::default(),
            global_clearance: 0.105,
            outer_iterations: 2,
            reinit_distance: 0.3,
            recovery_steps: 3,
            grid_margin: 3.0,
        }
    }
}

/// TEB with its grid, global path and band.
#[derive(Clone)]
pub struct TebMethod {
    cfg: TebMethodConfig,
    teb: Teb,
    lidar: LidarSpec,
    grid: OccupancyGrid,
    /// The global planner's cost-to-go search, settled as far as the robot needs.
    search: CostToGo,
    /// The grid's `blocked_changes` when `search` started.
    costed_at: u64,
    goal: Vec2,
    band: Band,
    /// Signed speed of the last command, m/s.
    speed: f64,
    recovery: CollisionRecovery,
    robot: RobotSpec,
    /// What each optimisation of the last planning step did.
    optimized: Vec<Optimized>,
}

impl TebMethod {
    pub fn new(cfg: TebMethodConfig, robot: RobotSpec, lidar: LidarSpec) -> Self {
        Self {
            teb: Teb::new(cfg.teb, robot),
            grid: OccupancyGrid::new(Vec2::new(0.0, 0.0), Vec2::new(0.05, 0.05), 0.05),
            search: CostToGo::default(),
            costed_at: u64::MAX,
            goal: Vec2::new(0.0, 0.0),
            band: Band::default(),
            speed: 0.0,
            recovery: CollisionRecovery::new(cfg.recovery_steps),
            cfg,
            lidar,
            robot,
            optimized: Vec::new(),
        }
    }

    /// [`Teb::gradients`] at the last step's band, on the grid and at the speed it
    /// leaves for the next one (the gradient audit).
    pub fn gradients(&self) -> deadend_planners::teb::BandGradients {
        self.teb.gradients(&self.band, &self.grid, self.speed)
    }

    /// What each optimisation of the last step did (empty after a recovery step).
    pub fn optimized(&self) -> &[Optimized] {
        &self.optimized
    }

    /// Switches the optimiser's gradient, keeping the grid, the global search and the
    /// band: a copy can then plan the same step both ways (`examples/teb_gradient_audit.rs`).
    pub fn set_gradient(&mut self, gradient: TebGradient) {
        self.cfg.teb.gradient = gradient;
        self.teb = Teb::new(self.cfg.teb, self.robot);
    }

    /// The band of the last step (for drawings and tests).
    pub fn band(&self) -> &Band {
        &self.band
    }

    /// The local goal: `lookahead` metres along the global path (or its end), heading
    /// along the path there.
    fn local_goal(&self, path: &[Vec2]) -> (Pose, usize) {
        let look = self.cfg.teb.max_global_plan_lookahead_dist;
        let mut acc = 0.0;
        let mut k = path.len() - 1;
        for i in 1..path.len() {
            acc += (path[i] - path[i - 1]).norm();
            if acc >= look {
                k = i;
                break;
            }
        }
        let from = path[k.saturating_sub(2)];
        let d = path[k] - from;
        let theta = if d.norm() > 0.0 { d.y.atan2(d.x) } else { 0.0 };
        (Pose::new(path[k].x, path[k].y, theta), k)
    }

    fn plan(&mut self, odom: Pose) -> [f32; 2] {
        // The cost-to-go depends only on which cells are passable: new returns that
        // block no further cell leave it as it was.
        let changes = self.grid.blocked_changes();
        if changes != self.costed_at {
            self.search
                .restart(&self.grid, self.goal, self.cfg.global_clearance);
            self.costed_at = changes;
        }
        // The descent reads only cells cheaper than the robot's: settled that far.
        match self.grid.index(odom.position()) {
            Some(k) => self.search.settle_through(&self.grid, k),
            None => self.search.finish(&self.grid),
        }
        let mut path = self.grid.descend(self.search.cost(), odom.position());
        if path.is_empty() {
            // No global path (goal walled off in the map): head for the goal itself.
            path = vec![odom.position(), self.goal];
        }
        // The path starts at the robot and ends at the goal itself.
        path[0] = odom.position();
        if (*path.last().unwrap() - self.goal).norm() > 1e-9 {
            path.push(self.goal);
        }
        let (local, k) = self.local_goal(&path);
        let spacing = self.cfg.teb.dt_ref * self.cfg.teb.max_vel_x;
        let fresh = self.band.poses.len() < 2
            || (self.band.poses.last().unwrap().position() - local.position()).norm()
                > self.cfg.reinit_distance;
        if fresh {
            self.band = Band::along(odom, local, &path[..=k], spacing, self.cfg.teb.max_vel_x);
        } else {
            // Warm start: drop the poses already passed, pin the ends.
            let here = odom.position();
            while self.band.poses.len() > 2
                && (self.band.poses[1].position() - here).norm()
                    < (self.band.poses[0].position() - self.band.poses[1].position()).norm() * 0.5
            {
                self.band.poses.remove(1);
                self.band.dts.remove(0);
            }
            self.band.poses[0] = odom;
            *self.band.poses.last_mut().unwrap() = local;
        }
        let c = self.cfg.teb;
        self.optimized.clear();
        for _ in 0..self.cfg.outer_iterations.max(1) {
            self.band
                .resize(c.dt_ref, c.dt_hysteresis, c.min_samples, c.max_samples);
            let o = self.teb.optimize(&mut self.band, &self.grid, self.speed);
            self.optimized.push(o);
        }
        let cmd = self.teb.command(&self.band);
        self.speed = cmd[0] as f64 * self.robot.max_speed;
        cmd
    }
}

impl Method for TebMethod {
    fn reset(&mut self, scenario: &Scenario) {
        self.goal = relative_point(&scenario.start, scenario.goal);
        let m = self.cfg.grid_margin;
        let lo = Vec2::new(self.goal.x.min(0.0) - m, self.goal.y.min(0.0) - m);
        let hi = Vec2::new(self.goal.x.max(0.0) + m, self.goal.y.max(0.0) + m);
        // Distances matter only up to the obstacle term's reach, widened by the cell
        // diagonal the interpolation of `distance_smooth` spans, and up to the global
        // planner's clearance: kept exact that far, updated per return.
        let resolution = 0.05;
        let reach = self.teb.obstacle_reach() + resolution * std::f64::consts::SQRT_2;
        let limit = reach.max(self.cfg.global_clearance) + resolution;
        self.grid = OccupancyGrid::with_distance_limit(
            lo,
            hi,
            resolution,
            limit,
            self.cfg.global_clearance,
        );
        self.costed_at = u64::MAX;
        self.band = Band::default();
        self.speed = 0.0;
        self.recovery.reset();
    }

    fn act(&mut self, s: &Sensing) -> [f32; 2] {
        self.grid
            .mark_scan(&s.odom, self.lidar.mount_x, s.ranges, self.lidar.range_max);
        if self.recovery.observe(&s.odom) {
            self.band = Band::default();
        }
        let action = match self.recovery.command() {
            Some(back) => {
                self.optimized.clear();
                self.speed = back[0] as f64 * self.robot.max_speed;
                back
            }
            None => self.plan(s.odom),
        };
        self.recovery.sent(s.odom, action);
        action
    }
}
