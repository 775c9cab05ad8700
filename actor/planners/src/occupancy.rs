//! A 2-D occupancy grid in the odometry (start) frame, accumulated from LiDAR scans
//! (or filled from the true obstacles for the oracle-map planner), with the queries a
//! planner needs: full-footprint collision checks, the distance to the nearest
//! obstacle, and a 2-D obstacle-aware cost-to-go.
//!
//! Unknown space counts as free (Nav2's `track_unknown_space: false`): the planner
//! plans through what it has not seen and replans when new returns block its path.

use deadend_common::geometry::{OrientedBox, Pose, Vec2};

/// The 8-connected neighbourhood of a cell.
pub(crate) const NEIGHBOURS: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

/// The four cell-centre distances around a point, and where it lies between them
/// (t ∈ [0, 1) from the lower-left centre).
struct Patch {
    d00: f64,
    d10: f64,
    d01: f64,
    d11: f64,
    tx: f64,
    ty: f64,
}

impl Patch {
    /// The patch's lower and upper rows interpolated at t_x.
    fn rows(&self) -> (f64, f64) {
        let tx = self.tx;
        (
            self.d00 * (1.0 - tx) + self.d10 * tx,
            self.d01 * (1.0 - tx) + self.d11 * tx,
        )
    }

    /// The bilinear value at (t_x, t_y).
    #[inline]
    fn value(&self) -> f64 {
        let (lo, hi) = self.rows();
        self.between_rows(lo, hi)
    }

    /// The value between the rows at t_y: `lo (1 − t_y) + hi t_y` (for a caller that
    /// already holds the rows, as the gradient does).
    #[inline]
    fn between_rows(&self, lo: f64, hi: f64) -> f64 {
        lo * (1.0 - self.ty) + hi * self.ty
    }
}

/// An occupancy grid of square cells.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    resolution: f64,
    /// World (odometry-frame) position of cell (0, 0)'s lower-left corner.
    origin: Vec2,
    width: usize,
    height: usize,
    occupied: Vec<bool>,
    /// Cells marked occupied, in order (for incremental checks).
    marked: Vec<(usize, usize)>,
    /// Distance from each cell centre to the nearest occupied cell centre, m; rebuilt
    /// lazily after marks, or kept up to date by every mark up to `distance_limit`.
    distance: Vec<f32>,
    distance_stale: bool,
    /// Distances are exact up to this, m; a cell farther from every obstacle reads +∞.
    /// Infinite: exact everywhere, the whole field rebuilt after marks.
    distance_limit: f64,
    /// Cells whose distance fell below `watched_clearance` (counted by the marks of a
    /// grid with a finite limit): a cost-to-go at that clearance changes only then.
    watched_clearance: f64,
    blocked_changes: u64,
}

impl OccupancyGrid {
    /// A grid of `resolution`-metre cells covering [lo, hi] (odometry frame).
    pub fn new(lo: Vec2, hi: Vec2, resolution: f64) -> Self {
        let width = (((hi.x - lo.x) / resolution).ceil() as usize).max(1);
        let height = (((hi.y - lo.y) / resolution).ceil() as usize).max(1);
        Self {
            resolution,
            origin: lo,
            width,
            height,
            occupied: vec![false; width * height],
            marked: Vec::new(),
            distance: vec![f32::INFINITY; width * height],
            distance_stale: false,
            distance_limit: f64::INFINITY,
            watched_clearance: 0.0,
            blocked_changes: 0,
        }
    }

    /// A grid whose distance field is exact up to `limit` m (farther reads +∞) and
    /// updated by each mark over the cells within `limit` of it, instead of rebuilt
    /// whole: a planner that only asks how near obstacles are within a reach (TEB's
    /// obstacle term) pays per new return, not per cell of the grid. It also counts
    /// the cells that fall below `clearance` ≤ `limit`
    /// ([`blocked_changes`](Self::blocked_changes)).
    pub fn with_distance_limit(
        lo: Vec2,
        hi: Vec2,
        resolution: f64,
        limit: f64,
        clearance: f64,
    ) -> Self {
        assert!(
            limit.is_finite() && clearance <= limit,
            "distance limit {limit} must be finite and at least the clearance {clearance}"
        );
        Self {
            distance_limit: limit,
            watched_clearance: clearance,
            ..Self::new(lo, hi, resolution)
        }
    }

    /// How many cells have fallen below the watched clearance so far (grids made by
    /// [`with_distance_limit`](Self::with_distance_limit)): while it stays the same,
    /// so does [`cost_to_go`](Self::cost_to_go) at that clearance.
    pub fn blocked_changes(&self) -> u64 {
        self.blocked_changes
    }

    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The cell holding `p`, if inside the grid.
    pub fn cell(&self, p: Vec2) -> Option<(usize, usize)> {
        let fx = (p.x - self.origin.x) / self.resolution;
        let fy = (p.y - self.origin.y) / self.resolution;
        if fx < 0.0 || fy < 0.0 {
            return None;
        }
        let (ix, iy) = (fx as usize, fy as usize);
        (ix < self.width && iy < self.height).then_some((ix, iy))
    }

    /// Centre of cell (ix, iy).
    pub fn centre(&self, ix: usize, iy: usize) -> Vec2 {
        Vec2::new(
            self.origin.x + (ix as f64 + 0.5) * self.resolution,
            self.origin.y + (iy as f64 + 0.5) * self.resolution,
        )
    }

    pub fn is_occupied(&self, ix: usize, iy: usize) -> bool {
        self.occupied[iy * self.width + ix]
    }

    /// Marks the cell holding `p`; true when it was not marked before.
    pub fn mark(&mut self, p: Vec2) -> bool {
        let Some((ix, iy)) = self.cell(p) else {
            return false;
        };
        let k = iy * self.width + ix;
        if self.occupied[k] {
            return false;
        }
        self.occupied[k] = true;
        self.marked.push((ix, iy));
        if self.distance_limit.is_finite() {
            self.lower_distances_around(ix, iy);
        } else {
            self.distance_stale = true;
        }
        true
    }

    /// d(c) = min(d(c), |c − m|) for every cell c within the distance limit of the new
    /// occupied cell m, in the full rebuild's arithmetic (so both give the same bits).
    fn lower_distances_around(&mut self, mx: usize, my: usize) {
        let reach = (self.distance_limit / self.resolution).floor() as i64;
        let reach2 = (self.distance_limit / self.resolution).powi(2);
        let (w, h) = (self.width as i64, self.height as i64);
        let (mx, my) = (mx as i64, my as i64);
        for y in (my - reach).max(0)..=(my + reach).min(h - 1) {
            let dy = y - my;
            for x in (mx - reach).max(0)..=(mx + reach).min(w - 1) {
                let dx = x - mx;
                let d2 = (dx * dx + dy * dy) as f64;
                if d2 > reach2 {
                    continue;
                }
                let d = (d2.sqrt() * self.resolution) as f32;
                let k = y as usize * self.width + x as usize;
                let old = self.distance[k];
                if d < old {
                    if old as f64 >= self.watched_clearance && (d as f64) < self.watched_clearance {
                        self.blocked_changes += 1;
                    }
                    self.distance[k] = d;
                }
            }
        }
    }

    /// Marks the return of every beam nearer than `max_range` from a sensor `mount_x`
    /// ahead of the rear axle at `pose`; beam i points i·360°/n counter-clockwise from
    /// the heading. Returns the number of newly occupied cells.
    pub fn mark_scan(
        &mut self,
        pose: &Pose,
        mount_x: f64,
        ranges: &[f32],
        max_range: f64,
    ) -> usize {
        let origin = pose.transform(Vec2::new(mount_x, 0.0));
        let n = ranges.len();
        let mut new = 0;
        for (i, &r) in ranges.iter().enumerate() {
            let r = r as f64;
            if !r.is_finite() || r > max_range {
                continue;
            }
            let a = pose.theta + i as f64 * std::f64::consts::TAU / n as f64;
            new += usize::from(self.mark(origin + Vec2::from_angle(a).scale(r)));
        }
        new
    }

    /// Marks every cell the box's outline passes through (what a LiDAR would see of it
    /// from all sides) and its inside.
    pub fn mark_box(&mut self, b: &OrientedBox) {
        let step = self.resolution * 0.25;
        let ax = Vec2::from_angle(b.yaw);
        let ay = ax.perp();
        let nl = ((2.0 * b.half_length) / step).ceil() as usize + 1;
        let nw = ((2.0 * b.half_width) / step).ceil() as usize + 1;
        for i in 0..nl {
            let u = -b.half_length + 2.0 * b.half_length * i as f64 / (nl - 1).max(1) as f64;
            for j in 0..nw {
                let v = -b.half_width + 2.0 * b.half_width * j as f64 / (nw - 1).max(1) as f64;
                self.mark(b.center + ax.scale(u) + ay.scale(v));
            }
        }
    }

    /// Marks the disc of radius `r` at `c`.
    pub fn mark_disc(&mut self, c: Vec2, r: f64) {
        let step = self.resolution * 0.25;
        let n = (2.0 * r / step).ceil() as i64 + 1;
        for i in 0..=n {
            for j in 0..=n {
                let p = Vec2::new(
                    c.x - r + 2.0 * r * i as f64 / n as f64,
                    c.y - r + 2.0 * r * j as f64 / n as f64,
                );
                if (p - c).norm() <= r {
                    self.mark(p);
                }
            }
        }
        // The rim, so a thin post still marks the cells it touches.
        let m = ((std::f64::consts::TAU * r / step).ceil() as usize).max(8);
        for k in 0..m {
            self.mark(c + Vec2::from_angle(k as f64 * std::f64::consts::TAU / m as f64).scale(r));
        }
    }

    /// Cells marked since index `since` of the mark log (and the log's length now).
    pub fn marks_since(&self, since: usize) -> (&[(usize, usize)], usize) {
        (
            &self.marked[since.min(self.marked.len())..],
            self.marked.len(),
        )
    }

    /// Whether no occupied cell centre lies inside `fp` grown by `margin`. Cells
    /// outside the grid count as free.
    pub fn footprint_free(&self, fp: &OrientedBox, margin: f64) -> bool {
        let (hl, hw) = (fp.half_length + margin, fp.half_width + margin);
        let ax = Vec2::from_angle(fp.yaw);
        let ay = ax.perp();
        // The bounding box of the grown footprint, in cells.
        let ex = hl * ax.x.abs() + hw * ay.x.abs();
        let ey = hl * ax.y.abs() + hw * ay.y.abs();
        let r = self.resolution;
        let lo_x = ((fp.center.x - ex - self.origin.x) / r).floor().max(0.0) as usize;
        let lo_y = ((fp.center.y - ey - self.origin.y) / r).floor().max(0.0) as usize;
        let hi_x = ((fp.center.x + ex - self.origin.x) / r).floor();
        let hi_y = ((fp.center.y + ey - self.origin.y) / r).floor();
        if hi_x < 0.0 || hi_y < 0.0 {
            return true;
        }
        let hi_x = (hi_x as usize).min(self.width - 1);
        let hi_y = (hi_y as usize).min(self.height - 1);
        for iy in lo_y..=hi_y {
            let row = iy * self.width;
            for ix in lo_x..=hi_x {
                if self.occupied[row + ix] {
                    let d = self.centre(ix, iy) - fp.center;
                    if d.dot(ax).abs() <= hl && d.dot(ay).abs() <= hw {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Rebuilds the distance field if cells were marked since the last build.
    pub fn refresh_distances(&mut self) {
        if !self.distance_stale {
            return;
        }
        self.distance = euclidean_distance(&self.occupied, self.width, self.height)
            .into_iter()
            .map(|d2| (d2.sqrt() * self.resolution) as f32)
            .collect();
        self.distance_stale = false;
    }

    /// Distance from the centre of the cell holding `p` to the nearest occupied cell
    /// centre, m (+∞ outside the grid, with nothing marked, or beyond a grid's
    /// distance limit). Call
    /// [`refresh_distances`](Self::refresh_distances) after marking.
    pub fn distance_at(&self, p: Vec2) -> f64 {
        match self.cell(p) {
            Some((ix, iy)) => self.distance[iy * self.width + ix] as f64,
            None => f64::INFINITY,
        }
    }

    /// The distance field bilinearly interpolated between cell centres, m: continuous,
    /// so an optimiser sees its slope (TEB's obstacle term).
    #[inline]
    pub fn distance_smooth(&self, p: Vec2) -> f64 {
        // The value alone, with the arithmetic of `distance_smooth_gradient`: TEB's
        // line search and finite differences call this, and need no slope.
        match self.patch(p) {
            None => self.distance_at(p),
            Some(patch) => patch.value(),
        }
    }

    /// The bilinear patch holding `p`, or `None` outside the cell centres' hull.
    #[inline]
    fn patch(&self, p: Vec2) -> Option<Patch> {
        let fx = (p.x - self.origin.x) / self.resolution - 0.5;
        let fy = (p.y - self.origin.y) / self.resolution - 0.5;
        let (w, h) = (self.width as f64, self.height as f64);
        if fx.is_nan() || fy.is_nan() || fx < 0.0 || fy < 0.0 || fx >= w - 1.0 || fy >= h - 1.0 {
            return None;
        }
        let (ix, iy) = (fx as usize, fy as usize);
        let (tx, ty) = (fx - ix as f64, fy - iy as f64);
        let d = |x: usize, y: usize| (self.distance[y * self.width + x] as f64).min(1e3);
        Some(Patch {
            d00: d(ix, iy),
            d10: d(ix + 1, iy),
            d01: d(ix, iy + 1),
            d11: d(ix + 1, iy + 1),
            tx,
            ty,
        })
    }

    /// [`distance_smooth`](Self::distance_smooth) and its gradient (∂/∂x, ∂/∂y), the
    /// slope of the bilinear patch holding `p` (0 outside the cell centres' hull, where
    /// the value is the cell's own).
    pub fn distance_smooth_gradient(&self, p: Vec2) -> (f64, Vec2) {
        let Some(patch) = self.patch(p) else {
            return (self.distance_at(p), Vec2::new(0.0, 0.0));
        };
        let (lo, hi) = patch.rows();
        let value = patch.between_rows(lo, hi);
        let Patch {
            d00,
            d10,
            d01,
            d11,
            ty,
            ..
        } = patch;
        // ∂/∂x = ((d₁₀ − d₀₀)(1 − t_y) + (d₁₁ − d₀₁) t_y) / res, ∂/∂y = (hi − lo) / res.
        let gx = ((d10 - d00) * (1.0 - ty) + (d11 - d01) * ty) / self.resolution;
        let gy = (hi - lo) / self.resolution;
        (value, Vec2::new(gx, gy))
    }

    /// A lower bound of [`distance_smooth`](Self::distance_smooth) over every point
    /// within `reach` of `p`, where all of them lie in `p`'s bilinear patch (`None`
    /// otherwise): TEB skips the probes of an obstacle term that cannot reach a wall.
    #[inline]
    pub fn distance_smooth_lower_bound(&self, p: Vec2, reach: f64) -> Option<f64> {
        let patch = self.patch(p)?;
        // Twice the reach in cells, so rounding in the probes' own arithmetic cannot
        // carry one across the patch's edge.
        let t = 2.0 * reach / self.resolution;
        let inside = |u: f64| u >= t && u <= 1.0 - t;
        if !(inside(patch.tx) && inside(patch.ty)) {
            return None;
        }
        let value = patch.value();
        let Patch {
            d00, d10, d01, d11, ..
        } = patch;
        // Per cell of travel the patch changes by at most its corners' largest step
        // along each axis; and it never falls below its lowest corner (a convex mix).
        let sx = (d10 - d00).abs().max((d11 - d01).abs());
        let sy = (d01 - d00).abs().max((d11 - d10).abs());
        let corners = d00.min(d10).min(d01).min(d11);
        Some((value - (sx + sy) * t).max(corners))
    }

    /// Where `p` lies in its bilinear patch of [`distance_smooth`](Self::distance_smooth),
    /// (t_x, t_y) ∈ [0, 1)²: the slope jumps across t = 0 (the gradient audit).
    pub fn patch_offsets(&self, p: Vec2) -> (f64, f64) {
        let fx = (p.x - self.origin.x) / self.resolution - 0.5;
        let fy = (p.y - self.origin.y) / self.resolution - 0.5;
        (fx - fx.floor(), fy - fy.floor())
    }

    /// Footprint check with the distance field's shortcuts: clearly free when the
    /// nearest obstacle is beyond the footprint's circumscribed circle, clearly blocked
    /// inside its inscribed one, else cell by cell.
    pub fn footprint_free_fast(&self, fp: &OrientedBox, margin: f64) -> bool {
        let d = self.distance_at(fp.center);
        let slack = self.resolution * std::f64::consts::FRAC_1_SQRT_2;
        let outer = fp.half_length.hypot(fp.half_width) + margin;
        let inner = fp.half_width.min(fp.half_length) + margin;
        // Beyond the distance limit all that is known is that the obstacle is farther.
        if d.min(self.distance_limit) - slack > outer {
            true
        } else if d + slack < inner {
            false
        } else {
            self.footprint_free(fp, margin)
        }
    }

    /// The distance field at cell index `k` (see [`distance_at`](Self::distance_at)).
    pub fn distance_of(&self, k: usize) -> f32 {
        self.distance[k]
    }

    /// The 2-D path down `cost` (from [`cost_to_go`](Self::cost_to_go)) from `from` to
    /// the goal, as cell centres: steepest descent over 8 neighbours. Starts from the
    /// nearest finite cell within 0.3 m when `from`'s own cell is unreachable; empty
    /// when there is none.
    pub fn descend(&self, cost: &[f32], from: Vec2) -> Vec<Vec2> {
        let (w, h) = (self.width as i64, self.height as i64);
        let Some((sx, sy)) = self.cell(from) else {
            return Vec::new();
        };
        let reach = (0.3 / self.resolution).ceil() as i64;
        let mut start = None;
        let mut best = f32::INFINITY;
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let (x, y) = (sx as i64 + dx, sy as i64 + dy);
                if x < 0 || y < 0 || x >= w || y >= h {
                    continue;
                }
                let c = cost[(y * w + x) as usize];
                // Prefer the own cell, then the nearest finite one.
                let key = if dx == 0 && dy == 0 {
                    -1.0
                } else {
                    (dx * dx + dy * dy) as f32
                };
                if c.is_finite() && key < best {
                    best = key;
                    start = Some((x, y));
                }
            }
        }
        let Some((mut x, mut y)) = start else {
            return Vec::new();
        };
        let mut path = vec![self.centre(x as usize, y as usize)];
        for _ in 0..(self.width * self.height) {
            let here = cost[(y * w + x) as usize];
            if here <= 0.0 {
                break;
            }
            let mut next = None;
            let mut low = here;
            for (dx, dy) in NEIGHBOURS {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= w || ny >= h {
                    continue;
                }
                let c = cost[(ny * w + nx) as usize];
                if c < low {
                    low = c;
                    next = Some((nx, ny));
                }
            }
            let Some((nx, ny)) = next else { break };
            (x, y) = (nx, ny);
            path.push(self.centre(x as usize, y as usize));
        }
        path
    }

    /// Index of the cell holding `p` into a per-cell vector such as [`cost_to_go`]'s.
    pub fn index(&self, p: Vec2) -> Option<usize> {
        self.cell(p).map(|(ix, iy)| iy * self.width + ix)
    }
}

/// Squared Euclidean distance, in cells², from every cell to the nearest occupied one
/// (Felzenszwalb & Huttenlocher's two-pass lower-envelope transform).
fn euclidean_distance(occupied: &[bool], w: usize, h: usize) -> Vec<f64> {
    const BIG: f64 = 1e20;
    let mut grid: Vec<f64> = occupied
        .iter()
        .map(|&o| if o { 0.0 } else { BIG })
        .collect();
    let n = w.max(h);
    let (mut f, mut d) = (vec![0.0; n], vec![0.0; n]);
    let (mut v, mut z) = (vec![0usize; n], vec![0.0; n + 1]);
    // Columns, then rows.
    for x in 0..w {
        for y in 0..h {
            f[y] = grid[y * w + x];
        }
        dt_1d(&f[..h], &mut d[..h], &mut v, &mut z);
        for y in 0..h {
            grid[y * w + x] = d[y];
        }
    }
    for y in 0..h {
        f[..w].copy_from_slice(&grid[y * w..(y + 1) * w]);
        dt_1d(&f[..w], &mut d[..w], &mut v, &mut z);
        grid[y * w..(y + 1) * w].copy_from_slice(&d[..w]);
    }
    grid
}

/// d(q) = min_p (q − p)² + f(p), by the lower envelope of parabolas.
fn dt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    let meet = |q: usize, p: usize| {
        ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64))
    };
    for q in 1..n {
        // z[0] = −∞ stops the walk back at the first parabola.
        let mut s = meet(q, v[k]);
        while s <= z[k] {
            k -= 1;
            s = meet(q, v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dq = q as f64 - p as f64;
        *out = dq * dq + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_field_is_exact() {
        let mut g = OccupancyGrid::new(Vec2::new(0.0, 0.0), Vec2::new(2.0, 1.5), 0.05);
        for p in [
            Vec2::new(0.52, 0.33),
            Vec2::new(1.61, 1.2),
            Vec2::new(1.0, 0.02),
        ] {
            g.mark(p);
        }
        g.refresh_distances();
        let (w, h) = g.size();
        for iy in 0..h {
            for ix in 0..w {
                let c = g.centre(ix, iy);
                let want = g
                    .marks_since(0)
                    .0
                    .iter()
                    .map(|&(mx, my)| (g.centre(mx, my) - c).norm())
                    .fold(f64::INFINITY, f64::min);
                let got = g.distance_at(c);
                assert!((got - want).abs() < 1e-5, "cell {ix},{iy}: {got} vs {want}");
            }
        }
    }

    /// The lower bound holds at every point within its reach, on a grid whose
    /// distances run from 0 to beyond its limit; and it is `None` only near a patch's
    /// edge or outside the cell centres' hull.
    #[test]
    fn distance_lower_bound_holds_within_its_reach() {
        let mut g = OccupancyGrid::new(Vec2::new(0.0, 0.0), Vec2::new(2.0, 1.5), 0.05);
        g.mark(Vec2::new(0.52, 0.33));
        g.mark(Vec2::new(1.61, 1.2));
        g.refresh_distances();
        let (mut bounded, mut tight) = (0, 0);
        for k in 0..3000 {
            // A low-discrepancy walk over the grid and a little beyond it.
            let p = Vec2::new(
                -0.1 + 2.2 * ((k as f64 * 0.618_034) % 1.0),
                -0.1 + 1.7 * ((k as f64 * 0.414_214) % 1.0),
            );
            let reach = [1e-5, 1e-3, 0.01][k % 3];
            let Some(bound) = g.distance_smooth_lower_bound(p, reach) else {
                continue;
            };
            bounded += 1;
            let here = g.distance_smooth(p);
            assert!(bound <= here, "{p:?}: bound {bound} above the value {here}");
            tight += usize::from(here - bound < 0.02);
            for a in 0..16 {
                let (s, c) = (a as f64 * std::f64::consts::PI / 8.0).sin_cos();
                let q = p + Vec2::new(c * reach, s * reach);
                let there = g.distance_smooth(q);
                assert!(
                    bound <= there,
                    "{p:?} to {q:?}: bound {bound} above {there}"
                );
            }
        }
        // About 80 % of the points lie inside the cell centres' hull; of those, a reach
        // of 1e-5 keeps nearly all inside their patch, 1e-3 about 85 % and 0.01 only the
        // inner fifth of each axis (about 4 %): some 1,500 bounded in all. The bound is
        // close to the value.
        assert!(bounded > 1200, "{bounded}");
        assert!(tight > bounded * 9 / 10, "{tight} of {bounded}");
        assert_eq!(
            g.distance_smooth_lower_bound(Vec2::new(-0.5, 0.5), 1e-5),
            None
        );
    }

    #[test]
    fn footprint_checks_agree() {
        let mut g = OccupancyGrid::new(Vec2::new(-1.0, -1.0), Vec2::new(1.0, 1.0), 0.05);
        g.mark_box(&OrientedBox {
            center: Vec2::new(0.0, 0.4),
            yaw: 0.3,
            half_length: 0.6,
            half_width: 0.005,
        });
        g.refresh_distances();
        let mut blocked = 0;
        for k in 0..400 {
            let fp = OrientedBox {
                center: Vec2::new(-0.5 + (k % 20) as f64 * 0.05, -0.3 + (k / 20) as f64 * 0.05),
                yaw: k as f64 * 0.37,
                half_length: 0.16,
                half_width: 0.14,
            };
            let slow = g.footprint_free(&fp, 0.02);
            assert_eq!(slow, g.footprint_free_fast(&fp, 0.02), "footprint {fp:?}");
            blocked += usize::from(!slow);
        }
        assert!(blocked > 50 && blocked < 350, "{blocked}");
    }

    #[test]
    fn cost_to_go_goes_around_walls() {
        let mut g = OccupancyGrid::new(Vec2::new(0.0, 0.0), Vec2::new(3.0, 3.0), 0.05);
        // A wall from y = 0 to 2.5 at x = 1.5: from (0.5, 0.5) to (2.5, 0.5) one must
        // go over its top.
        g.mark_box(&OrientedBox {
            center: Vec2::new(1.5, 1.25),
            yaw: std::f64::consts::FRAC_PI_2,
            half_length: 1.25,
            half_width: 0.01,
        });
        g.refresh_distances();
        let cost = g.cost_to_go(Vec2::new(2.5, 0.5), 0.1);
        let c = cost[g.index(Vec2::new(0.5, 0.5)).unwrap()] as f64;
        // Over the top: at least 2 × the straight distance from (0.5,0.5) up to (1.5,2.6).
        let around = 2.0 * (1.0f64.hypot(2.1));
        assert!(
            c >= around - 0.1 && c < around + 0.6,
            "cost {c}, around {around}"
        );
        assert!(cost[g.index(Vec2::new(1.5, 1.0)).unwrap()].is_infinite());
    }
}
