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

use crate::geometry::{Pose, Vec2};
use crate::obstacles::ObstacleField;
use rand::Rng;
use rand_distr::StandardNormal;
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
        let (s, c) = pose.theta.sin_cos();
        // World → sensor frame: rotate by −θ about the sensor.
        let to_sensor = |p: Vec2| {
            let d = p - origin;
            Vec2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
        };
        let ranges = &mut self.scratch;
        ranges.iter_mut().for_each(|r| *r = f64::INFINITY);
        let reach = self.spec.range_max;

        for b in &field.boxes {
            let centre = b.shape.center - origin;
            let far = reach + b.radius;
            if centre.norm_sq() > far * far {
                continue;
            }
            let p = b.corners.map(to_sensor);
            // Angles are computed lazily per corner: a box shows at most two faces.
            let mut angle = [f64::NAN; 4];
            for k in 0..4 {
                let pa = p[k];
                let kb = (k + 1) % 4;
                let pb = p[kb];
                let e = pb - pa;
                // Corners are counter-clockwise: the outward normal is (e.y, −e.x); a
                // face is visible only if the sensor lies on its outward side.
                if pa.x * e.y - pa.y * e.x >= 0.0 {
                    continue;
                }
                if angle[k].is_nan() {
                    angle[k] = fast_angle(pa);
                }
                if angle[kb].is_nan() {
                    angle[kb] = fast_angle(pb);
                }
                // Visible from outside ⇒ seen counter-clockwise from pb to pa.
                let lo = angle[kb];
                let mut span = angle[k] - lo;
                if span < 0.0 {
                    span += TAU;
                }
                // Angles are ≥ 0, so truncation is floor; one beam of padding each
                // side absorbs the polynomial's error.
                let first = (lo * self.beams_per_rad) as usize + n - 1;
                let last = ((lo + span) * self.beams_per_rad) as usize + n + 1;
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
            // mid − half > −π/2, so adding n beams keeps the index positive.
            let first = ((mid - half) * self.beams_per_rad + n as f64) as usize - 1;
            let last = ((mid + half) * self.beams_per_rad + n as f64) as usize + 1;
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
                    r + sigma * rng.sample::<f64, _>(StandardNormal)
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

/// Defines a kernel twice: portable, and compiled for AVX2 (chosen at run time). No
/// FMA is enabled, so both give bit-identical results and episodes stay reproducible
/// across machines.
macro_rules! dispatched_kernel {
    ($(#[$doc:meta])* fn $name:ident($($arg:ident: $ty:ty),*) $body:block) => {
        $(#[$doc])*
        #[inline(always)]
        fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn kernel($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                unsafe fn avx2($($arg: $ty),*) { kernel($($arg),*) }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2, checked just above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            kernel($($arg),*)
        }
    };
}

dispatched_kernel! {
    /// Intersects beams (directions `dx`, `dy`) with the visible face pa → pa + e,
    /// keeping the nearer of each hit and `out`.
    fn face_run(dx: &[f64], dy: &[f64], out: &mut [f64], pa: Vec2, e: Vec2, pxe: f64) {
        for i in 0..out.len() {
            // Ray t·d meets pa + u·e at t = (pa×e)/(d×e), u = (pa×d)/(d×e).
            let denom = dx[i] * e.y - dy[i] * e.x;
            let t = pxe / denom;
            let u = (pa.x * dy[i] - pa.y * dx[i]) / denom;
            // denom = 0 gives ±∞ or NaN, which every comparison rejects; `&` rather
            // than `&&` keeps the loop branch-free so it vectorises.
            let hit = (t > 0.0) & (u >= 0.0) & (u <= 1.0) & (t < out[i]);
            out[i] = if hit { t } else { out[i] };
        }
    }
}

dispatched_kernel! {
    /// Intersects beams with a circle whose centre is `cs` (sensor frame), where
    /// `c2` = |cs|² − r², keeping the nearer hit.
    fn circle_run(dx: &[f64], dy: &[f64], out: &mut [f64], cs: Vec2, c2: f64) {
        for i in 0..out.len() {
            let along = dx[i] * cs.x + dy[i] * cs.y;
            let disc = along * along - c2;
            let t = along - disc.max(0.0).sqrt();
            let hit = (along > 0.0) & (disc >= 0.0) & (t < out[i]);
            out[i] = if hit { t } else { out[i] };
        }
    }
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
    let (a, b) = (first % n, last % n);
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
