//! A 2-D 360° LiDAR: beams cast against the wall boxes and cylinders of an
//! [`ObstacleField`].
//!
//! Beam `i` points at `heading + i · 360°/beams`, counter-clockwise, so beam 0 looks
//! straight ahead, beam 90 to the left, beam 180 behind and beam 270 to the right. The
//! sensor sits `mount_x` metres ahead of the rear axle on the robot's centre line.
//!
//! Ray casting works obstacle by obstacle rather than beam by beam: each wall face that
//! faces the sensor, and each cylinder, covers a small arc of beams; only those beams
//! are intersected exactly. A polynomial atan2 only picks the arc (padded by a beam), so
//! the reported ranges are exact intersections.

use crate::gaussian::StandardNormal32;
use crate::geometry::{Pose, Vec2};
use crate::obstacles::ObstacleField;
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
    normal: StandardNormal32,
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
            normal: StandardNormal32::default(),
        }
    }

    pub fn spec(&self) -> &LidarSpec {
        &self.spec
    }

    /// Casts every beam from the sensor on a robot at `pose` and writes ranges into
    /// `out` (resized to the beam count). `rng` draws the noise when σ > 0.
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

        for b in &field.boxes {
            // Box frame in sensor coordinates: centre c, axes ax (length), ay (width).
            let c = to_sensor(b.shape.center);
            let far = reach + b.radius;
            if c.norm_sq() > far * far {
                continue;
            }
            let ax = Vec2::new(
                cos * b.axis.x + sin * b.axis.y,
                -sin * b.axis.x + cos * b.axis.y,
            );
            let ay = ax.perp();
            let (hl, hw) = (b.shape.half_length, b.shape.half_width);
            // The sensor (the origin) in box coordinates decides which faces it sees: a
            // face is visible exactly when the sensor lies beyond its line. Faces k run
            // from corner k to k+1, corners counter-clockwise from rear-right.
            let (lx, ly) = (-c.dot(ax), -c.dot(ay));
            let visible = [ly < -hw, lx > hl, ly > hw, lx < -hl];
            let (hx, hy) = (ax.scale(hl), ay.scale(hw));
            let p = [c - hx - hy, c + hx - hy, c + hx + hy, c - hx + hy];
            // At most two faces show; each corner's angle is computed once.
            let mut angle = [f64::NAN; 4];
            for k in 0..4 {
                if !visible[k] {
                    continue;
                }
                let kb = (k + 1) % 4;
                for j in [k, kb] {
                    if angle[j].is_nan() {
                        angle[j] = fast_angle(p[j]);
                    }
                }
                let (pa, pb) = (p[k], p[kb]);
                let e = pb - pa;
                // Visible from outside ⇒ seen counter-clockwise from pb to pa.
                let lo = angle[kb];
                let mut span = angle[k] - lo;
                if span < 0.0 {
                    span += TAU;
                }
                // Only beams whose direction lies within the face's arc can hit it.
                let Some((first, last)) =
                    beam_span(lo * self.beams_per_rad, (lo + span) * self.beams_per_rad, n)
                else {
                    continue;
                };
                let pxe = pa.cross(e);
                for_each_beam_run(first, last, n, |run| {
                    let (dx, dy) = (&self.dir_x[run.clone()], &self.dir_y[run.clone()]);
                    face_run(dx, dy, &mut ranges[run], pa, e, pxe);
                });
            }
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
        out.reserve(n);
        let (lo, hi, sigma) = (
            self.spec.range_min,
            self.spec.range_max,
            self.spec.noise_std,
        );
        for &r in ranges.iter() {
            let v = if r > hi {
                f32::INFINITY
            } else {
                let noisy = if sigma > 0.0 {
                    r + sigma * self.normal.sample(rng) as f64
                } else {
                    r
                };
                noisy.clamp(lo, hi) as f32
            };
            out.push(v);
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
    for i in 0..out.len() {
        // Ray t·d meets pa + u·e at t = (pa×e)/(d×e), u = (pa×d)/(d×e).
        let denom = dx[i] * e.y - dy[i] * e.x;
        let t = pxe / denom;
        let u = (pa.x * dy[i] - pa.y * dx[i]) / denom;
        // denom = 0 gives ±∞ or NaN, which every comparison rejects; `&` rather
        // than `&&` (and no `contains`) keeps the loop branch-free so it vectorises.
        #[allow(clippy::manual_range_contains)]
        let hit = (t > 0.0) & (u >= 0.0) & (u <= 1.0) & (t < out[i]);
        out[i] = if hit { t } else { out[i] };
    }
}

/// Intersects beams with a circle whose centre is `cs` (sensor frame), where
/// `c2` = |cs|² − r², keeping the nearer hit.
#[inline(always)]
fn circle_run(dx: &[f64], dy: &[f64], out: &mut [f64], cs: Vec2, c2: f64) {
    for i in 0..out.len() {
        let along = dx[i] * cs.x + dy[i] * cs.y;
        let disc = along * along - c2;
        let t = along - disc.max(0.0).sqrt();
        let hit = (along > 0.0) & (disc >= 0.0) & (t < out[i]);
        out[i] = if hit { t } else { out[i] };
    }
}

/// Beams whose index lies in [lo, hi] (fractional beam units, lo > −n), widened by the
/// polynomial atan2's error (2e-5 rad ≈ 1.2e-3 beams) so no beam that can hit is
/// missed, as indices offset by `n`; `None` when no beam falls inside.
#[inline(always)]
fn beam_span(lo: f64, hi: f64, n: usize) -> Option<(usize, usize)> {
    const SLACK: f64 = 2e-3;
    let lo = lo - SLACK + n as f64;
    let hi = hi + SLACK + n as f64;
    // Both are positive, so truncation is floor (and avoids a libm call).
    let fl = lo as usize;
    let first = if (fl as f64) < lo { fl + 1 } else { fl };
    let last = hi as usize;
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
