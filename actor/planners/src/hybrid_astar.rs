//! Hybrid A* over (x, y, θ) for a car that drives both ways (Dolgov et al. 2008; the
//! variant of Nav2's Smac planner): states keep their continuous pose but are merged
//! per lattice cell (0.05 m, 32 headings); successors roll the Ackermann model
//! forwards and backwards at full left, straight and full right steering; every
//! successor's whole footprint is checked against the grid; the heuristic is
//! max(Reeds–Shepp distance, 2-D obstacle-aware cost-to-go); a Reeds–Shepp shot to
//! the goal is tried every few expansions (analytic expansion).

use super::occupancy::OccupancyGrid;
use super::reeds_shepp;
use deadend_common::geometry::{Pose, Vec2, wrap_angle};
use deadend_common::sim::kinematics::{RobotSpec, integrate_arc};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap, HashSet};
use std::f64::consts::{PI, TAU};
use std::sync::{Arc, Mutex, OnceLock};

/// Search parameters; every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HybridAStarConfig {
    /// Lattice cell, m (0.05: the paper's).
    pub resolution: f64,
    /// Heading bins (32: the paper's).
    pub headings: usize,
    /// Cost factor on reversing (2.0: Nav2 Smac `reverse_penalty`).
    pub reverse_penalty: f64,
    /// Cost factor on turning primitives (1.2: Smac `non_straight_penalty`).
    pub non_straight_penalty: f64,
    /// Added at each switch between forward and reverse, m (0.0: Smac `change_penalty`).
    pub change_penalty: f64,
    /// The footprint is grown by this much for collision checks, m (0.02).
    pub footprint_margin: f64,
    /// Gives up after this many expansions (40,000).
    pub max_expansions: usize,
    /// A Reeds–Shepp shot at the goal every this many expansions (10), when the
    /// goal is within `analytic_range` m (3.0).
    pub analytic_every: usize,
    pub analytic_range: f64,
    /// Goal headings tried by the shot (8: the goal is a position).
    pub goal_headings: usize,
    /// Done within this distance of the goal, m (0.15; success is 0.2).
    pub goal_tolerance: f64,
    /// The 2-D cost-to-go only crosses cells at least this far from an obstacle, m
    /// (0.105: the robot's half width less half a cell diagonal).
    pub heuristic_clearance: f64,
}

impl Default for HybridAStarConfig {
    fn default() -> Self {
        Self {
            resolution: 0.05,
            headings: 32,
            reverse_penalty: 2.0,
            non_straight_penalty: 1.2,
            change_penalty: 0.0,
            footprint_margin: 0.02,
            max_expansions: 40_000,
            analytic_every: 10,
            analytic_range: 3.0,
            goal_headings: 8,
            goal_tolerance: 0.15,
            heuristic_clearance: 0.105,
        }
    }
}

/// One pose of a plan and the direction of travel into it (+1 forward, −1 reverse).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    pub pose: Pose,
    pub dir: f64,
}

/// Why a search found no path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    #[error("the start pose lies outside the grid")]
    StartOutside,
    #[error("no path within {0} expansions")]
    Exhausted(usize),
}

/// The planner: configuration, robot and the Reeds–Shepp heuristic table.
#[derive(Debug, Clone)]
pub struct HybridAStar {
    cfg: HybridAStarConfig,
    robot: RobotSpec,
    radius: f64,
    lut: Arc<RsTable>,
}

/// What one search did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SearchStats {
    pub expansions: usize,
    pub analytic: bool,
}

#[derive(Clone, Copy)]
struct Node {
    pose: Pose,
    g: f64,
    parent: u32,
    dir: i8,
}

#[derive(PartialEq)]
struct Open {
    f: f64,
    node: u32,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on f; ties by newer node first (deeper search).
        o.f.total_cmp(&self.f).then(self.node.cmp(&o.node))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

impl HybridAStar {
    pub fn new(cfg: HybridAStarConfig, robot: RobotSpec) -> Self {
        // Minimum turning radius at full steering: H / tan δ_max (over the yaw gain).
        let radius = 1.0 / robot.curvature(1.0);
        Self {
            cfg,
            robot,
            radius,
            lut: RsTable::shared(radius),
        }
    }

    pub fn config(&self) -> &HybridAStarConfig {
        &self.cfg
    }

    /// Minimum turning radius, m.
    pub fn turning_radius(&self) -> f64 {
        self.radius
    }

    /// Whether the robot at `pose` is clear of the grid's obstacles, its footprint
    /// grown by the configured margin.
    pub fn pose_free(&self, grid: &OccupancyGrid, pose: &Pose) -> bool {
        self.pose_free_with(grid, pose, self.cfg.footprint_margin)
    }

    pub fn pose_free_with(&self, grid: &OccupancyGrid, pose: &Pose, margin: f64) -> bool {
        grid.footprint_free_fast(&self.robot.footprint(pose), margin)
    }

    /// The margin a search from `start` uses: the configured one, or, when the robot
    /// already sits that close to returns (quantised to cell centres), 0 and then
    /// minus half a cell, so a robot that brushed a wall can still plan its way out.
    pub fn margin_for(&self, grid: &OccupancyGrid, start: &Pose) -> f64 {
        let half_cell = -0.5 * self.cfg.resolution;
        [self.cfg.footprint_margin, 0.0, half_cell]
            .into_iter()
            .find(|&m| self.pose_free_with(grid, start, m))
            .unwrap_or(half_cell)
    }

    /// The heuristic at `pose`: max(Reeds–Shepp distance to the goal position,
    /// 2-D cost-to-go).
    fn heuristic(&self, grid: &OccupancyGrid, cost2d: &[f32], pose: &Pose, goal: Vec2) -> f64 {
        let d = goal - pose.position();
        let r = d.norm();
        let alpha = wrap_angle(d.y.atan2(d.x) - pose.theta).abs();
        let rs = self.lut.lookup(r, alpha);
        let h2 = grid
            .index(pose.position())
            .map_or(f64::INFINITY, |k| cost2d[k] as f64);
        // An unreachable 2-D cell (a clearance the robot's rear end may still have)
        // leaves the Reeds–Shepp term alone.
        if h2.is_finite() { rs.max(h2) } else { rs }
    }

    /// Plans from `start` to within the goal tolerance of `goal` on `grid` (distance
    /// field refreshed), with `cost2d` from [`OccupancyGrid::cost_to_go`].
    pub fn plan(
        &self,
        grid: &OccupancyGrid,
        cost2d: &[f32],
        start: Pose,
        goal: Vec2,
    ) -> Result<(Vec<PathPoint>, SearchStats), PlanError> {
        let cfg = &self.cfg;
        if grid.cell(start.position()).is_none() {
            return Err(PlanError::StartOutside);
        }
        let margin = self.margin_for(grid, &start);
        let kappa = 1.0 / self.radius;
        // Primitive length: one cell diagonal, so every primitive leaves its cell.
        let ds = cfg.resolution * std::f64::consts::SQRT_2;
        let key = |p: &Pose| -> Option<u64> {
            let (ix, iy) = grid.cell(p.position())?;
            let t = (wrap_angle(p.theta).rem_euclid(TAU) / TAU * cfg.headings as f64) as u64
                % cfg.headings as u64;
            Some(((ix as u64) << 40) | ((iy as u64) << 20) | t)
        };
        let mut nodes = vec![Node {
            pose: start,
            g: 0.0,
            parent: u32::MAX,
            dir: 0,
        }];
        let mut best_g: HashMap<u64, f64> = HashMap::new();
        let mut closed: HashSet<u64> = HashSet::new();
        let mut open = BinaryHeap::new();
        open.push(Open {
            f: self.heuristic(grid, cost2d, &start, goal),
            node: 0,
        });
        let mut stats = SearchStats::default();
        while let Some(Open { node, .. }) = open.pop() {
            let n = nodes[node as usize];
            let Some(k) = key(&n.pose) else { continue };
            if !closed.insert(k) {
                continue;
            }
            stats.expansions += 1;
            if (n.pose.position() - goal).norm() <= cfg.goal_tolerance {
                return Ok((self.trace(&nodes, node, Vec::new()), stats));
            }
            let to_goal = (goal - n.pose.position()).norm();
            let shoot =
                stats.expansions % cfg.analytic_every.max(1) == 0 && to_goal <= cfg.analytic_range;
            if let Some(tail) = shoot
                .then(|| self.analytic_shot(grid, &n.pose, goal, margin))
                .flatten()
            {
                stats.analytic = true;
                return Ok((self.trace(&nodes, node, tail), stats));
            }
            if stats.expansions >= cfg.max_expansions {
                break;
            }
            for dir in [1i8, -1] {
                for steer in [-1.0, 0.0, 1.0] {
                    let v = dir as f64;
                    let omega = v * steer * kappa;
                    let mid = integrate_arc(&n.pose, v, omega, ds * 0.5);
                    let end = integrate_arc(&n.pose, v, omega, ds);
                    let Some(ek) = key(&end) else { continue };
                    if closed.contains(&ek) {
                        continue;
                    }
                    if !self.pose_free_with(grid, &end, margin)
                        || !self.pose_free_with(grid, &mid, margin)
                    {
                        continue;
                    }
                    let g = n.g + self.step_cost(ds, steer, dir, n.dir);
                    if best_g.get(&ek).is_some_and(|&b| b <= g) {
                        continue;
                    }
                    best_g.insert(ek, g);
                    let h = self.heuristic(grid, cost2d, &end, goal);
                    nodes.push(Node {
                        pose: end,
                        g,
                        parent: node,
                        dir,
                    });
                    open.push(Open {
                        f: g + h,
                        node: (nodes.len() - 1) as u32,
                    });
                }
            }
        }
        Err(PlanError::Exhausted(stats.expansions))
    }

    /// The cost of one primitive of length `ds`: steering and reversing cost their
    /// penalty factors, and a change of direction from the parent's its penalty.
    #[inline]
    fn step_cost(&self, ds: f64, steer: f64, dir: i8, parent_dir: i8) -> f64 {
        let cfg = &self.cfg;
        let mut step = ds;
        if steer != 0.0 {
            step *= cfg.non_straight_penalty;
        }
        if dir < 0 {
            step *= cfg.reverse_penalty;
        }
        if parent_dir != 0 && parent_dir != dir {
            step += cfg.change_penalty;
        }
        step
    }

    /// A collision-free Reeds–Shepp path from `from` to the goal at one of the goal
    /// headings, shortest first, sampled every half cell.
    fn analytic_shot(
        &self,
        grid: &OccupancyGrid,
        from: &Pose,
        goal: Vec2,
        margin: f64,
    ) -> Option<Vec<PathPoint>> {
        let mut shots: Vec<_> = (0..self.cfg.goal_headings)
            .map(|k| {
                let to = Pose::new(
                    goal.x,
                    goal.y,
                    k as f64 * TAU / self.cfg.goal_headings as f64 - PI,
                );
                let p = reeds_shepp::shortest(from, &to, self.radius);
                (p.length(), p)
            })
            .collect();
        shots.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, path) in shots.into_iter().take(3) {
            let samples = path.sample(from, self.cfg.resolution * 0.5);
            if samples
                .iter()
                .all(|(p, _)| self.pose_free_with(grid, p, margin))
            {
                return Some(
                    samples
                        .into_iter()
                        .skip(1)
                        .map(|(pose, dir)| PathPoint { pose, dir })
                        .collect(),
                );
            }
        }
        None
    }

    /// The path from the start to `node`, then `tail`.
    fn trace(&self, nodes: &[Node], mut node: u32, tail: Vec<PathPoint>) -> Vec<PathPoint> {
        let mut rev = Vec::new();
        while node != u32::MAX {
            let n = nodes[node as usize];
            rev.push(PathPoint {
                pose: n.pose,
                dir: n.dir as f64,
            });
            node = n.parent;
        }
        rev.reverse();
        // The start carries the direction of the first move.
        if rev.len() > 1 {
            rev[0].dir = rev[1].dir;
        } else if let Some(t) = tail.first() {
            rev[0].dir = t.dir;
        }
        rev.extend(tail);
        rev
    }
}

/// Reeds–Shepp distance from the origin, heading 0, to a position at range r and
/// bearing α (goal heading free: the least over 16 headings), tabulated every 0.05 m
/// up to 8 m and every 5° over [0, π] (mirror-symmetric), bilinearly interpolated;
/// beyond 8 m it grows with the range.
#[derive(Debug)]
struct RsTable {
    values: Vec<f64>,
}

const RS_DR: f64 = 0.05;
const RS_NR: usize = 161;
const RS_NA: usize = 37;

impl RsTable {
    fn shared(radius: f64) -> Arc<Self> {
        // One table per turning radius (by its bits), built on first use.
        type Tables = Mutex<Vec<(u64, Arc<RsTable>)>>;
        static TABLES: OnceLock<Tables> = OnceLock::new();
        let tables = TABLES.get_or_init(|| Mutex::new(Vec::new()));
        let mut tables = tables.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, t)) = tables.iter().find(|(r, _)| *r == radius.to_bits()) {
            return t.clone();
        }
        let t = Arc::new(Self::build(radius));
        tables.push((radius.to_bits(), t.clone()));
        t
    }

    fn build(radius: f64) -> Self {
        let o = Pose::new(0.0, 0.0, 0.0);
        let da = PI / (RS_NA - 1) as f64;
        let mut values = vec![0.0; RS_NR * RS_NA];
        for i in 0..RS_NR {
            let r = i as f64 * RS_DR;
            for j in 0..RS_NA {
                let a = j as f64 * da;
                values[i * RS_NA + j] = (0..16)
                    .map(|k| {
                        let to = Pose::new(r * a.cos(), r * a.sin(), k as f64 * TAU / 16.0);
                        reeds_shepp::distance(&o, &to, radius)
                    })
                    .fold(f64::INFINITY, f64::min);
            }
        }
        Self { values }
    }

    fn lookup(&self, r: f64, alpha: f64) -> f64 {
        let rmax = (RS_NR - 1) as f64 * RS_DR;
        let extra = (r - rmax).max(0.0);
        let fr = (r.min(rmax) / RS_DR).min((RS_NR - 1) as f64 - 1e-9);
        let fa = (alpha.clamp(0.0, PI) / (PI / (RS_NA - 1) as f64)).min((RS_NA - 1) as f64 - 1e-9);
        let (i, j) = (fr as usize, fa as usize);
        let (tr, ta) = (fr - i as f64, fa - j as f64);
        let v = |i: usize, j: usize| self.values[i * RS_NA + j];
        let lo = v(i, j) * (1.0 - ta) + v(i, j + 1) * ta;
        let hi = v(i + 1, j) * (1.0 - ta) + v(i + 1, j + 1) * ta;
        lo * (1.0 - tr) + hi * tr + extra
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use deadend_common::geometry::OrientedBox;

    fn open_grid() -> OccupancyGrid {
        let mut g = OccupancyGrid::new(Vec2::new(-2.0, -2.0), Vec2::new(3.0, 2.0), 0.05);
        g.refresh_distances();
        g
    }

    #[test]
    fn straight_shot_in_open_space() {
        let g = open_grid();
        let p = HybridAStar::new(HybridAStarConfig::default(), RobotSpec::default());
        let goal = Vec2::new(2.0, 0.0);
        let cost = g.cost_to_go(goal, p.config().heuristic_clearance);
        let (path, stats) = p.plan(&g, &cost, Pose::new(0.0, 0.0, 0.0), goal).unwrap();
        let end = path.last().unwrap().pose;
        assert!((end.position() - goal).norm() <= 0.15, "{end:?}");
        assert!(path.iter().all(|q| q.dir > 0.0), "reversed in open space");
        assert!(stats.expansions < 100, "{stats:?}");
    }

    /// A robot facing a wall 0.3 m ahead, goal behind it: it has to back out (the
    /// plan reverses) and every pose of the plan is collision-free.
    #[test]
    fn backs_out_of_a_dead_end() {
        let mut g = open_grid();
        // A U open towards −x: walls above, below and ahead of the robot.
        for b in [
            (Vec2::new(0.0, 0.3), 0.0, 0.8),
            (Vec2::new(0.0, -0.3), 0.0, 0.8),
            (Vec2::new(0.75, 0.0), std::f64::consts::FRAC_PI_2, 0.3),
        ] {
            g.mark_box(&OrientedBox {
                center: b.0,
                yaw: b.1,
                half_length: b.2,
                half_width: 0.005,
            });
        }
        g.refresh_distances();
        let p = HybridAStar::new(HybridAStarConfig::default(), RobotSpec::default());
        let goal = Vec2::new(-1.5, 0.0);
        let cost = g.cost_to_go(goal, p.config().heuristic_clearance);
        let start = Pose::new(0.2, 0.0, 0.0);
        let (path, _) = p.plan(&g, &cost, start, goal).expect("a path");
        assert!(path.iter().any(|q| q.dir < 0.0), "never reversed");
        assert!(path.iter().all(|q| p.pose_free(&g, &q.pose)));
        assert!((path.last().unwrap().pose.position() - goal).norm() <= 0.2);
        // Consecutive poses are near each other (no teleporting).
        for w in path.windows(2) {
            assert!((w[1].pose.position() - w[0].pose.position()).norm() < 0.12);
        }
    }

    #[test]
    fn table_matches_direct_reeds_shepp() {
        let t = RsTable::shared(0.2784);
        for (r, a) in [(1.0, 0.0), (0.5, 1.0), (2.3, 2.8), (0.0, 0.0)] {
            let direct = (0..16)
                .map(|k| {
                    let to = Pose::new(r * f64::cos(a), r * f64::sin(a), k as f64 * TAU / 16.0);
                    reeds_shepp::distance(&Pose::new(0.0, 0.0, 0.0), &to, 0.2784)
                })
                .fold(f64::INFINITY, f64::min);
            let got = t.lookup(r, a);
            assert!(
                (got - direct).abs() < 0.05,
                "r {r} α {a}: {got} vs {direct}"
            );
        }
    }
}
