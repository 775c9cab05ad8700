//! Hybrid A* as a method: LiDAR returns accumulate, by odometry, into an occupancy
//! grid in the start frame (0.05 m cells); the planner ([`deadend_planners::hybrid_astar`])
//! plans from the current pose to the goal, and pure pursuit
//! ([`deadend_planners::pure_pursuit`]) tracks the plan through its cusps. It replans
//! when new returns block the rest of the plan, when the robot strays from it, and
//! when the plan runs out short of the goal; a failed search is retried after a few
//! steps standing still, and a step that collided is followed by a short back-up
//! (Nav2's recovery) and a new plan.
//!
//! `oracle-map` (method `hybrid-astar-oracle`) is given the true obstacles up front
//! instead of building the grid from scans: an upper bound on what mapping costs.

use super::{CollisionRecovery, Method, Sensing, relative_point, relative_pose};
use deadend_common::geometry::{OrientedBox, Pose, Vec2};
use deadend_common::sim::kinematics::RobotSpec;
use deadend_common::sim::lidar::LidarSpec;
use deadend_common::world::scenario::Scenario;
use deadend_planners::hybrid_astar::{HybridAStar, HybridAStarConfig, PathPoint};
use deadend_planners::occupancy::OccupancyGrid;
use deadend_planners::pure_pursuit::{PurePursuit, PurePursuitConfig};
use serde::{Deserialize, Serialize};

/// The method's settings; every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HybridAStarMethodConfig {
    pub search: HybridAStarConfig,
    pub tracker: PurePursuitConfig,
    /// Use the true obstacles instead of the scans (false).
    pub oracle_map: bool,
    /// Steps to stand still after a failed search before trying again (5).
    pub retry_after: u32,
    /// Replan when farther than this from the plan, m (0.2).
    pub max_deviation: f64,
    /// The grid spans the start and the goal plus this margin, m (3.0).
    pub grid_margin: f64,
    /// After a step that collided (the pose did not move), back away from the contact
    /// for this many steps, then replan (3).
    pub recovery_steps: u32,
}

impl Default for HybridAStarMethodConfig {
    fn default() -> Self {
        Self {
            search: HybridAStarConfig::default(),
            tracker: PurePursuitConfig::default(),
            oracle_map: false,
            retry_after: 5,
            max_deviation: 0.2,
            grid_margin: 3.0,
            recovery_steps: 3,
        }
    }
}

/// Hybrid A* with its grid, plan and tracker.
pub struct HybridAStarMethod {
    cfg: HybridAStarMethodConfig,
    planner: HybridAStar,
    robot: RobotSpec,
    lidar: LidarSpec,
    grid: OccupancyGrid,
    cost2d: Vec<f32>,
    /// Grid marks already seen by the cost-to-go and by the plan check.
    marks_costed: usize,
    marks_checked: usize,
    goal: Vec2,
    tracker: PurePursuit,
    wait: u32,
    recovery: CollisionRecovery,
    /// Searches run and failed in this episode.
    pub plans: u32,
    pub failures: u32,
}

impl HybridAStarMethod {
    pub fn new(cfg: HybridAStarMethodConfig, robot: RobotSpec, lidar: LidarSpec) -> Self {
        Self {
            planner: HybridAStar::new(cfg.search, robot),
            tracker: PurePursuit::new(cfg.tracker),
            grid: OccupancyGrid::new(Vec2::new(0.0, 0.0), Vec2::new(0.05, 0.05), 0.05),
            cost2d: Vec::new(),
            marks_costed: usize::MAX,
            marks_checked: 0,
            goal: Vec2::new(0.0, 0.0),
            wait: 0,
            recovery: CollisionRecovery::new(cfg.recovery_steps),
            plans: 0,
            failures: 0,
            cfg,
            robot,
            lidar,
        }
    }

    /// The current plan (for drawings and tests).
    pub fn plan(&self) -> &[PathPoint] {
        self.tracker.path()
    }

    /// Whether the rest of the plan is still clear; only checked pose by pose when
    /// new cells were marked near it.
    fn plan_still_clear(&mut self) -> bool {
        let (new, now) = self.grid.marks_since(self.marks_checked);
        self.marks_checked = now;
        if new.is_empty() {
            return true;
        }
        let near: Vec<Vec2> = new.iter().map(|&(x, y)| self.grid.centre(x, y)).collect();
        let reach = self.robot.length.hypot(self.robot.width) + 0.1;
        let touched = self
            .tracker
            .remaining()
            .iter()
            .any(|p| near.iter().any(|c| (*c - p.pose.position()).norm() < reach));
        if !touched {
            return true;
        }
        self.grid.refresh_distances();
        let (planner, grid) = (&self.planner, &self.grid);
        let remaining = self.tracker.remaining();
        // The margin the plan was made with, as seen from where the robot is now.
        let margin = remaining
            .first()
            .map_or(0.0, |p| planner.margin_for(grid, &p.pose));
        remaining
            .iter()
            .all(|p| planner.pose_free_with(grid, &p.pose, margin))
    }

    fn replan(&mut self, from: Pose) {
        self.grid.refresh_distances();
        let (_, marks) = self.grid.marks_since(0);
        if marks != self.marks_costed {
            self.cost2d = self
                .grid
                .cost_to_go(self.goal, self.cfg.search.heuristic_clearance);
            self.marks_costed = marks;
        }
        self.plans += 1;
        self.marks_checked = marks;
        match self.planner.plan(&self.grid, &self.cost2d, from, self.goal) {
            Ok((path, _)) => self.tracker.set_path(path),
            Err(e) => {
                tracing::debug!(error = %e, "hybrid A*: no plan");
                self.failures += 1;
                self.tracker.set_path(Vec::new());
                self.wait = self.cfg.retry_after;
            }
        }
    }

    fn choose(&mut self, s: &Sensing) -> [f32; 2] {
        if let Some(back) = self.recovery.command() {
            return back;
        }
        if self.wait > 0 {
            self.wait -= 1;
            return [0.0, 0.0];
        }
        let stale = self.tracker.finished()
            || self.tracker.deviation(&s.odom) > self.cfg.max_deviation
            || !self.plan_still_clear();
        if stale {
            self.replan(s.odom);
        }
        // None: the plan is driven to its end short of the goal; replan next step.
        self.tracker
            .command(&s.odom, &self.robot)
            .unwrap_or([0.0, 0.0])
    }
}

impl Method for HybridAStarMethod {
    fn reset(&mut self, scenario: &Scenario) {
        let start = scenario.start;
        self.goal = relative_point(&start, scenario.goal);
        let m = self.cfg.grid_margin;
        let lo = Vec2::new(self.goal.x.min(0.0) - m, self.goal.y.min(0.0) - m);
        let hi = Vec2::new(self.goal.x.max(0.0) + m, self.goal.y.max(0.0) + m);
        self.grid = OccupancyGrid::new(lo, hi, self.cfg.search.resolution);
        if self.cfg.oracle_map {
            for w in &scenario.obstacles.walls {
                let b = w.as_box();
                let c = relative_pose(&start, &Pose::new(b.center.x, b.center.y, b.yaw));
                self.grid.mark_box(&OrientedBox {
                    center: c.position(),
                    yaw: c.theta,
                    ..b
                });
            }
            for c in &scenario.obstacles.cylinders {
                let p = relative_point(&start, c.center());
                self.grid.mark_disc(p, c.radius);
            }
        }
        self.cost2d.clear();
        self.marks_costed = usize::MAX;
        self.marks_checked = 0;
        self.tracker.set_path(Vec::new());
        self.wait = 0;
        self.recovery.reset();
        self.plans = 0;
        self.failures = 0;
    }

    fn act(&mut self, s: &Sensing) -> [f32; 2] {
        if !self.cfg.oracle_map {
            self.grid
                .mark_scan(&s.odom, self.lidar.mount_x, s.ranges, self.lidar.range_max);
        }
        if self.recovery.observe(&s.odom) {
            self.tracker.set_path(Vec::new());
        }
        let action = self.choose(s);
        self.recovery.sent(s.odom, action);
        action
    }
}
