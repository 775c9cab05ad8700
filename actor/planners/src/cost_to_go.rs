//! The 2-D obstacle-aware cost-to-go of an occupancy grid: Dijkstra outwards from the
//! goal over 8-connected cells at least `clearance` from every obstacle, in cost order.
//! A planner that descends it from the robot reads only cells cheaper than the robot's
//! own, so the search can stop once those are settled and resume when the robot's cell
//! is not yet; run to the end it is the whole field, the same numbers either way.

use super::occupancy::{NEIGHBOURS, OccupancyGrid};
use super::radix_heap::RadixHeap;
use deadend_common::geometry::Vec2;

/// Costs as fixed-point micrometres, so that the queue orders integers.
const SCALE: f32 = 1e6;

fn key(c: f32) -> u32 {
    (c * SCALE) as u32
}

/// A cost-to-go search in progress (or done).
#[derive(Debug, Clone, Default)]
pub struct CostToGo {
    cost: Vec<f32>,
    queue: RadixHeap<usize>,
    width: usize,
    height: usize,
    clearance: f64,
}

impl CostToGo {
    /// A search from `goal`'s cell over `grid`'s passable cells; only the goal is
    /// reached so far.
    pub fn new(grid: &OccupancyGrid, goal: Vec2, clearance: f64) -> Self {
        let mut s = Self::default();
        s.restart(grid, goal, clearance);
        s
    }

    /// Starts afresh (after the grid changed), keeping the memory.
    pub fn restart(&mut self, grid: &OccupancyGrid, goal: Vec2, clearance: f64) {
        (self.width, self.height) = grid.size();
        self.clearance = clearance;
        self.cost.clear();
        self.cost.resize(self.width * self.height, f32::INFINITY);
        self.queue.clear();
        // The goal cell itself is always a source.
        if let Some(k) = grid.index(goal) {
            self.cost[k] = 0.0;
            self.queue.push(0, k);
        }
    }

    /// Cost-to-go per cell, m: exact for every settled cell; more than any settled
    /// cell's (+∞ when never reached) elsewhere.
    pub fn cost(&self) -> &[f32] {
        &self.cost
    }

    pub fn into_cost(self) -> Vec<f32> {
        self.cost
    }

    /// Settles cells until every cell as cheap as cell `k` is settled (so a descent
    /// from `k` reads exact costs only, and every cell it does not settle reads more
    /// than `k`'s), or every reachable cell is.
    pub fn settle_through(&mut self, grid: &OccupancyGrid, k: usize) {
        while let Some(next) = self.queue.peek_key() {
            if self.cost[k].is_finite() && next > key(self.cost[k]) {
                return;
            }
            self.settle_next(grid);
        }
    }

    /// Settles every reachable cell.
    pub fn finish(&mut self, grid: &OccupancyGrid) {
        while !self.queue.is_empty() {
            self.settle_next(grid);
        }
    }

    fn settle_next(&mut self, grid: &OccupancyGrid) {
        let Some((c, k)) = self.queue.pop() else {
            return;
        };
        let (w, h) = (self.width, self.height);
        let r = grid.resolution() as f32;
        let diag = r * std::f32::consts::SQRT_2;
        let c = c as f32 / SCALE;
        if c > self.cost[k] + 1e-6 {
            return;
        }
        let (x, y) = ((k % w) as i64, (k / w) as i64);
        for (dx, dy) in NEIGHBOURS {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                continue;
            }
            let nk = ny as usize * w + nx as usize;
            if (grid.distance_of(nk) as f64) < self.clearance {
                continue;
            }
            let step = if dx != 0 && dy != 0 { diag } else { r };
            let nc = c + step;
            if nc < self.cost[nk] {
                self.cost[nk] = nc;
                self.queue.push(key(nc), nk);
            }
        }
    }
}

impl OccupancyGrid {
    /// Cost-to-go, m, from every cell to `goal` over 8-connected cells whose distance
    /// to the nearest obstacle is at least `clearance` (+∞: unreachable). The goal
    /// cell itself is always a source. ([`CostToGo`] searches only as far as needed.)
    pub fn cost_to_go(&self, goal: Vec2, clearance: f64) -> Vec<f32> {
        let mut search = CostToGo::new(self, goal, clearance);
        search.finish(self);
        search.into_cost()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use deadend_common::geometry::OrientedBox;

    /// Stopped early and resumed from other cells, the search reads exactly the whole
    /// field's costs wherever it has settled, and a descent from each cell finds the
    /// same path in both.
    #[test]
    fn a_partial_search_agrees_with_the_whole_field() {
        let mut g = OccupancyGrid::new(Vec2::new(0.0, 0.0), Vec2::new(4.0, 3.0), 0.05);
        g.mark_box(&OrientedBox {
            center: Vec2::new(2.0, 1.2),
            yaw: std::f64::consts::FRAC_PI_2,
            half_length: 1.2,
            half_width: 0.01,
        });
        g.mark_disc(Vec2::new(3.0, 2.0), 0.2);
        g.refresh_distances();
        let goal = Vec2::new(3.5, 0.4);
        let whole = g.cost_to_go(goal, 0.1);
        let mut lazy = CostToGo::new(&g, goal, 0.1);
        let mut checked = 0;
        for from in [
            Vec2::new(3.2, 0.6),
            Vec2::new(0.5, 0.5),
            Vec2::new(1.0, 2.8),
            Vec2::new(2.0, 1.0),
        ] {
            let k = g.index(from).unwrap();
            lazy.settle_through(&g, k);
            let here = lazy.cost()[k];
            assert_eq!(here.to_bits(), whole[k].to_bits(), "{from:?}");
            for (j, (&a, &b)) in lazy.cost().iter().zip(&whole).enumerate() {
                if b <= here {
                    assert_eq!(a.to_bits(), b.to_bits(), "cell {j}");
                    checked += 1;
                } else {
                    assert!(a > here, "cell {j}: {a} not above {here}");
                }
            }
            assert_eq!(g.descend(lazy.cost(), from), g.descend(&whole, from));
        }
        assert!(checked > 1000, "{checked}");
        // The wall's cells were never reached; finishing gives the whole field.
        lazy.finish(&g);
        assert!(
            lazy.cost()
                .iter()
                .zip(&whole)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        assert!(whole[g.index(Vec2::new(2.0, 1.0)).unwrap()].is_infinite());
    }
}
