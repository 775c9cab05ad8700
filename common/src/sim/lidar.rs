//! A 2-D 360° LiDAR: beams cast against the wall boxes and cylinders of an
//! [`ObstacleField`].
//!
//! Beam `i` points at `heading + i · 360°/beams`, counter-clockwise, so beam 0 looks
//! straight ahead, beam 90 to the left, beam 180 behind and beam 270 to the right. The
//! sensor sits `mount_x` metres ahead of the rear axle on the robot's centre line.
//!
//! Ray casting works obstacle by obstacle rather than beam by beam: each wall face that
//! faces the sensor, and each cylinder, covers a small arc of beams; only those beams
//! are intersected exactly. The field keeps every wall face as flat columns
//! ([`WallFaces`](super::wall_faces::WallFaces)), so "which faces does the sensor see" and "at which bearing is each
//! corner" are two branch-free f32 passes that vectorise; a polynomial atan2 only
//! picks each arc (padded by a slack), so the reported ranges are exact f64
//! intersections. Noise comes from [`QuantileNormal`], four draws per 64 random bits.

use crate::geometry::{Pose, Vec2};
use crate::sim::gaussian::QuantileNormal;
use crate::sim::obstacles::ObstacleField;
use crate::sim::wall_faces::WallFaces;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// LiDAR parameters (paper and its code: 360 beams, 0.04–12 m, σ = 0.01 m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LidarSpec {
    /// Number of beams spread evenly over 360° (default 360).
    pub beams: usize,
    /// Minimum range, m (default 0.04): nearer returns read as this value.
    pub range_min: f64,
    /// Maximum range, m (default 12): beams without a return nearer read +∞.
    pub range_max: f64,
    /// Standard deviation of additive Gaussian range noise, m (default 0.01; 0 = off).
    pub noise_std: f64,
    /// Sensor position ahead of the rear axle, m (default 0.105: the footprint centre).
    pub mount_x: f64,
}

impl Default for LidarSpec {
    fn default() -> Self {
        Self {
            beams: 360,
            range_min: 0.04,
            range_max: 12.0,
            noise_std: 0.01,
            mount_x: 0.105,
        }
    }
}

/// Ranges of one scan, metres, one per beam (+∞ means no return within range).
#[derive(Debug, Clone, PartialEq)]
pub struct LidarScan {
    pub ranges: Vec<f32>,
}

/// A LiDAR with its beam table; cheap to clone, reused across steps.
#[derive(Debug, Clone)]
pub struct Lidar {
    spec: LidarSpec,
    /// Beam directions in the sensor frame, as separate x and y tables so the per-face
    /// loop over a run of beams vectorises.
    dir_x: Vec<f64>,
    dir_y: Vec<f64>,
    /// Beams per radian.
    beams_per_rad: f64,
    /// Scratch buffer of exact ranges (f64) reused by `scan_into`.
    scratch: Vec<f64>,
    /// Per-scan scratch over the field's wall faces: seen or not, corner bearing.
    visible: Vec<u8>,
    bearing: Vec<f32>,
    /// One noise draw per beam, drawn in bulk.
    noise: Vec<f32>,
    normal: QuantileNormal,
}

impl Lidar {
    pub fn new(spec: LidarSpec) -> Self {
        let dirs: Vec<Vec2> = (0..spec.beams)
            .map(|i| Vec2::from_angle(i as f64 * TAU / spec.beams as f64))
            .collect();
        Self {
            spec,
            dir_x: dirs.iter().map(|d| d.x).collect(),
            dir_y: dirs.iter().map(|d| d.y).collect(),
            beams_per_rad: spec.beams as f64 / TAU,
            scratch: vec![f64::INFINITY; spec.beams],
            visible: Vec::new(),
            bearing: Vec::new(),
            noise: Vec::new(),
            normal: QuantileNormal::default(),
        }
    }

    pub fn spec(&self) -> &LidarSpec {
        &self.spec
    }

    /// Changes the range noise σ, m, for the scans to come.
    pub fn set_noise_std(&mut self, sigma: f64) {
        self.spec.noise_std = sigma;
    }

    /// Casts every beam from the sensor on a robot at `pose` and writes ranges into
    /// `out` (resized to the beam count). `rng` draws the noise when σ > 0.
    // One function of about 125 lines on purpose, the one exception to the project's
    // 100-line rule: it is the simulator's hot loop (a hard wall instance's env step,
    // 3.36 µs and about 33,000 instructions a scan: `cargo bench -p deadend-common
    // --bench sim -- env_step`, docs/results.md "Measured"), whose passes share their
    // column buffers and branch-free f32 loops. A split has not been measured yet.
    pub fn scan_into<R: Rng>(
        &mut self,
        field: &ObstacleField,
        pose: &Pose,
        rng: &mut R,
        out: &mut Vec<f32>,
    ) {
        let n = self.spec.beams;
        let origin = pose.transform(Vec2::new(self.spec.mount_x, 0.0));
        let (sin, cos) = pose.theta.sin_cos();
        // World → sensor frame: rotate by −θ about the sensor.
        let to_sensor = |p: Vec2| {
            let d = p - origin;
            Vec2::new(cos * d.x + sin * d.y, -sin * d.x + cos * d.y)
        };
        let ranges = &mut self.scratch;
        ranges.iter_mut().for_each(|r| *r = f64::INFINITY);
        let reach = self.spec.range_max;

        // Wall faces, in three passes over the field's face table so the first two
        // vectorise: (1) which faces the sensor sees and (2) every corner's bearing in
        // beam units, then (3) the exact beam loop over each visible face's arc.
        let faces = &field.faces;
        let count = faces.len();
        self.visible.resize(count, 0);
        self.bearing.resize(count, 0.0);
        let bpr = self.beams_per_rad as f32;
        let heading_beams = (wrap_positive(pose.theta) * self.beams_per_rad) as f32;
        let nf = n as f32;
        // Both passes in f32 about the field's centre (coordinates of a few metres): the
        // sensor sits at least half a robot width from any wall, so f32 adds < 1e-5 rad
        // to a bearing, well inside `beam_span`'s slack, and a face seen edge-on
        // either way gets no beam it could hit first.
        let (cx, cy) = (
            (origin.x - faces.centre.x) as f32,
            (origin.y - faces.centre.y) as f32,
        );
        // Seen exactly when the sensor lies beyond the face's line: n·o > n·p.
        for (((v, &nx), &ny), &nd) in self
            .visible
            .iter_mut()
            .zip(&faces.nx)
            .zip(&faces.ny)
            .zip(&faces.nd)
        {
            *v = u8::from(nx * cx + ny * cy > nd);
        }
        for ((b, &px), &py) in self.bearing.iter_mut().zip(&faces.rx).zip(&faces.ry) {
            let a = fast_angle_f32(px - cx, py - cy) * bpr - heading_beams;
            let a = if a < 0.0 { a + nf } else { a };
            *b = if a >= nf { a - nf } else { a };
        }
        for f in 0..count {
            if self.visible[f] == 0 {
                continue;
            }
            // Face f runs from its corner to the next face's corner, and is seen
            // counter-clockwise from the end corner to the start corner.
            let g = WallFaces::next(f);
            let lo = self.bearing[g] as f64;
            let mut hi = self.bearing[f] as f64;
            if hi < lo {
                hi += n as f64;
            }
            let Some((first, last)) = beam_span(lo, hi, n) else {
                continue;
            };
            let pa = to_sensor(Vec2::new(faces.px[f], faces.py[f]));
            let (ex, ey) = (faces.ex[f], faces.ey[f]);
            let e = Vec2::new(cos * ex + sin * ey, -sin * ex + cos * ey);
            let pxe = pa.cross(e);
            for_each_beam_run(first, last, n, |run| {
                let (dx, dy) = (&self.dir_x[run.clone()], &self.dir_y[run.clone()]);
                face_run(dx, dy, &mut ranges[run], pa, e, pxe);
            });
        }

        for &(centre, radius) in &field.circles {
            let cs = to_sensor(centre);
            let dist2 = cs.norm_sq();
            let r2 = radius * radius;
            if dist2 <= r2 {
                continue; // sensor inside the post: nothing sensible to report
            }
            let dist = dist2.sqrt();
            if dist - radius > reach {
                continue;
            }
            let mid = fast_angle(cs);
            let half = (radius / dist).asin();
            let Some((first, last)) = beam_span(
                (mid - half) * self.beams_per_rad,
                (mid + half) * self.beams_per_rad,
                n,
            ) else {
                continue;
            };
            let c2 = dist2 - r2;
            for_each_beam_run(first, last, n, |run| {
                let (dx, dy) = (&self.dir_x[run.clone()], &self.dir_y[run.clone()]);
                circle_run(dx, dy, &mut ranges[run], cs, c2);
            });
        }

        out.clear();
        out.resize(n, 0.0);
        let (lo, hi, sigma) = (
            self.spec.range_min,
            self.spec.range_max,
            self.spec.noise_std,
        );
        if sigma > 0.0 {
            self.noise.resize(n, 0.0);
            self.normal.fill(rng, &mut self.noise);
        } else {
            self.noise.clear();
            self.noise.resize(n, 0.0);
        }
        for ((o, &r), &z) in out.iter_mut().zip(ranges.iter()).zip(&self.noise) {
            // clamp(lo, hi) spelt as two selects so the loop vectorises.
            let x = r + sigma * z as f64;
            let x = if x < lo { lo } else { x };
            let x = if x > hi { hi } else { x };
            let x = if r > hi { f64::INFINITY } else { x };
            *o = x as f32;
        }
    }

    /// Convenience wrapper that allocates the scan.
    pub fn scan<R: Rng>(&mut self, field: &ObstacleField, pose: &Pose, rng: &mut R) -> LidarScan {
        let mut ranges = Vec::with_capacity(self.spec.beams);
        self.scan_into(field, pose, rng, &mut ranges);
        LidarScan { ranges }
    }
}

/// Intersects beams (directions `dx`, `dy`) with the visible face pa → pa + e,
/// keeping the nearer of each hit and `out`.
#[inline(always)]
fn face_run(dx: &[f64], dy: &[f64], out: &mut [f64], pa: Vec2, e: Vec2, pxe: f64) {
    // Equal lengths up front so the loop has no bounds checks and vectorises.
    let dx = &dx[..out.len()];
    let dy = &dy[..out.len()];
    for ((o, &dx), &dy) in out.iter_mut().zip(dx).zip(dy) {
        // Ray t·d meets pa + u·e at t = (pa×e)/(d×e), u = (pa×d)/(d×e).
        let inv = 1.0 / (dx * e.y - dy * e.x);
        let t = pxe * inv;
        let u = (pa.x * dy - pa.y * dx) * inv;
        // A zero denominator gives ±∞ or NaN, which every comparison rejects; `&` rather
        // than `&&` (and no `contains`) keeps the loop branch-free so it vectorises.
        #[allow(clippy::manual_range_contains)]
        let hit = (t > 0.0) & (u >= 0.0) & (u <= 1.0) & (t < *o);
        *o = if hit { t } else { *o };
    }
}

/// Intersects beams with a circle whose centre is `cs` (sensor frame), where
/// `c2` = |cs|² − r², keeping the nearer hit.
#[inline(always)]
fn circle_run(dx: &[f64], dy: &[f64], out: &mut [f64], cs: Vec2, c2: f64) {
    let dx = &dx[..out.len()];
    let dy = &dy[..out.len()];
    for ((o, &dx), &dy) in out.iter_mut().zip(dx).zip(dy) {
        let along = dx * cs.x + dy * cs.y;
        let disc = along * along - c2;
        let t = along - disc.max(0.0).sqrt();
        let hit = (along > 0.0) & (disc >= 0.0) & (t < *o);
        *o = if hit { t } else { *o };
    }
}

/// Beams whose index lies in [lo, hi] (fractional beam units, lo > −n), widened by the
/// polynomial atan2's error (2e-5 rad ≈ 1.2e-3 beams, plus f32 rounding of bearings)
/// so no beam that can hit is missed, as indices offset by `n`; `None` when no beam falls inside.
#[inline(always)]
fn beam_span(lo: f64, hi: f64, n: usize) -> Option<(usize, usize)> {
    const SLACK: f64 = 4e-3;
    let lo = lo - SLACK + n as f64;
    let hi = hi + SLACK + n as f64;
    // Both are positive, so truncation is floor (and avoids a libm call).
    // Via i64: f64 → usize has no single SSE2 instruction.
    let fl = lo as i64;
    let first = if (fl as f64) < lo { fl + 1 } else { fl } as usize;
    let last = hi as i64 as usize;
    (first <= last).then_some((first, last))
}

/// Calls `f` with the contiguous index runs (at most two, split at beam 0) covering
/// beams `first..=last` modulo `n`; both bounds come offset by `n` so they are never
/// negative.
#[inline(always)]
fn for_each_beam_run(
    first: usize,
    last: usize,
    n: usize,
    mut f: impl FnMut(std::ops::Range<usize>),
) {
    if last + 1 >= first + n {
        f(0..n);
        return;
    }
    // Both lie in [0, 3n): a subtraction or two instead of an integer division.
    let wrap = |i: usize| {
        if i >= 2 * n {
            i - 2 * n
        } else if i >= n {
            i - n
        } else {
            i
        }
    };
    let (a, b) = (wrap(first), wrap(last));
    if a <= b {
        f(a..b + 1);
    } else {
        f(a..n);
        f(0..b + 1);
    }
}

/// Angle of (x, y) in [0, 2π] to within 2e-5 rad, branch-free so a loop over many
/// corners vectorises: the same minimax atan polynomial in f32.
#[inline(always)]
fn fast_angle_f32(x: f32, y: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI, TAU};
    let (ax, ay) = (x.abs(), y.abs());
    let (mn, mx) = (ax.min(ay), ax.max(ay));
    // mx = 0 only at the origin, where mn = 0 too: the angle reads 0.
    let z = mn / mx.max(f32::MIN_POSITIVE);
    let z2 = z * z;
    // atan(z) on [0, 1], max error ≈ 1e-5 rad.
    let mut a = z
        * (0.999_866
            + z2 * (-0.330_299_5 + z2 * (0.180_141 + z2 * (-0.085_133 + z2 * 0.020_835_1))));
    a = if ay > ax { FRAC_PI_2 - a } else { a };
    a = if x < 0.0 { PI - a } else { a };
    if y < 0.0 { TAU - a } else { a }
}

/// `a` wrapped into [0, 2π).
fn wrap_positive(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w >= TAU { 0.0 } else { w }
}

/// Angle of `p` in [0, 2π) to within 2e-5 rad: a minimax atan polynomial on the octant.
#[inline(always)]
fn fast_angle(p: Vec2) -> f64 {
    let (ax, ay) = (p.x.abs(), p.y.abs());
    let (num, den) = if ax >= ay { (ay, ax) } else { (ax, ay) };
    if den == 0.0 {
        return 0.0;
    }
    let z = num / den;
    let z2 = z * z;
    // atan(z) on [0, 1], max error ≈ 1e-5 rad (Abramowitz–Stegun 4.4.49 family).
    let mut a = z
        * (0.999_866_0
            + z2 * (-0.330_299_5 + z2 * (0.180_141_0 + z2 * (-0.085_133_0 + z2 * 0.020_835_1))));
    if ay > ax {
        a = std::f64::consts::FRAC_PI_2 - a;
    }
    if p.x < 0.0 {
        a = std::f64::consts::PI - a;
    }
    if p.y < 0.0 {
        a = TAU - a;
    }
    if a >= TAU { a - TAU } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_angle_accuracy() {
        for i in 0..10_000 {
            let a = i as f64 * TAU / 10_000.0;
            let p = Vec2::from_angle(a).scale(1.7);
            let got = fast_angle(p);
            let mut err = (got - a).abs();
            if err > std::f64::consts::PI {
                err = TAU - err;
            }
            assert!(err < 2e-5, "angle {a}: got {got}");
        }
    }
}
