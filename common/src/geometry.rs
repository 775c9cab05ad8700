//! Planar primitives shared by the simulator and the generator: points, poses,
//! oriented boxes, segments, and the exact intersection/distance tests between them.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A point or vector in the plane, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    pub fn from_angle(a: f64) -> Self {
        let (s, c) = a.sin_cos();
        Self::new(c, s)
    }
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z-component of the 3-D cross product.
    pub fn cross(self, o: Self) -> f64 {
        self.x * o.y - self.y * o.x
    }
    pub fn norm(self) -> f64 {
        // Not `hypot`: it is several times slower and the ranges here cannot overflow.
        (self.x * self.x + self.y * self.y).sqrt()
    }
    pub fn norm_sq(self) -> f64 {
        self.dot(self)
    }
    /// Rotated by +90°.
    pub fn perp(self) -> Self {
        Self::new(-self.y, self.x)
    }
    pub fn scale(self, k: f64) -> Self {
        Self::new(self.x * k, self.y * k)
    }
    pub fn rotate(self, a: f64) -> Self {
        let (s, c) = a.sin_cos();
        Self::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }
}

impl std::ops::Add for Vec2 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}
impl std::ops::Sub for Vec2 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}
impl std::ops::Neg for Vec2 {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y)
    }
}

/// Wraps an angle into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut w = a.rem_euclid(2.0 * PI);
    if w > PI {
        w -= 2.0 * PI;
    }
    w
}

/// A planar pose: position and heading θ (rad, counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl Pose {
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }
    pub fn position(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }
    pub fn heading(&self) -> Vec2 {
        Vec2::from_angle(self.theta)
    }
    /// A point given in this pose's body frame, in the world frame.
    pub fn transform(&self, local: Vec2) -> Vec2 {
        self.position() + local.rotate(self.theta)
    }
}

/// An oriented rectangle: centre, heading of its long (x) axis, half extents.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrientedBox {
    pub center: Vec2,
    pub yaw: f64,
    pub half_length: f64,
    pub half_width: f64,
}

impl OrientedBox {
    /// The four corners, counter-clockwise starting at the rear-right one.
    pub fn corners(&self) -> [Vec2; 4] {
        let ax = Vec2::from_angle(self.yaw);
        let ay = ax.perp();
        let (hl, hw) = (self.half_length, self.half_width);
        let c = self.center;
        [
            c - ax.scale(hl) - ay.scale(hw),
            c + ax.scale(hl) - ay.scale(hw),
            c + ax.scale(hl) + ay.scale(hw),
            c - ax.scale(hl) + ay.scale(hw),
        ]
    }

    /// Radius of the smallest circle about the centre that holds the box.
    pub fn bounding_radius(&self) -> f64 {
        self.half_length.hypot(self.half_width)
    }

    /// The box grown by `margin` on every side.
    pub fn inflated(&self, margin: f64) -> Self {
        Self {
            half_length: self.half_length + margin,
            half_width: self.half_width + margin,
            ..*self
        }
    }

    fn axes(&self) -> (Vec2, Vec2) {
        let ax = Vec2::from_angle(self.yaw);
        (ax, ax.perp())
    }

    /// Point expressed in the box frame (origin at the centre).
    fn local_point(&self, p: Vec2) -> Vec2 {
        let (ax, ay) = self.axes();
        let d = p - self.center;
        Vec2::new(d.dot(ax), d.dot(ay))
    }

    /// Euclidean distance from a point to the box (0 inside).
    pub fn distance_to_point(&self, p: Vec2) -> f64 {
        let l = self.local_point(p);
        let dx = (l.x.abs() - self.half_length).max(0.0);
        let dy = (l.y.abs() - self.half_width).max(0.0);
        dx.hypot(dy)
    }

    pub fn contains_point(&self, p: Vec2) -> bool {
        let l = self.local_point(p);
        l.x.abs() <= self.half_length && l.y.abs() <= self.half_width
    }

    /// Whether the box and the closed disc overlap.
    pub fn intersects_circle(&self, c: Vec2, r: f64) -> bool {
        self.distance_to_point(c) <= r
    }

    /// The parameter interval [t0, t1] ⊂ [0, 1] of the segment a → b that lies in the
    /// (closed) box, if any: Liang–Barsky clipping in the box's own frame.
    pub fn clip_segment(&self, a: Vec2, b: Vec2) -> Option<(f64, f64)> {
        let la = self.local_point(a);
        let lb = self.local_point(b);
        let d = lb - la;
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (p, q) in [
            (-d.x, la.x + self.half_length),
            (d.x, self.half_length - la.x),
            (-d.y, la.y + self.half_width),
            (d.y, self.half_width - la.y),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some((t0, t1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> OrientedBox {
        OrientedBox {
            center: Vec2::new(0.0, 0.0),
            yaw: 0.0,
            half_length: 1.0,
            half_width: 0.5,
        }
    }

    #[test]
    fn wrap_angle_range() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_angle(-0.5 - 4.0 * PI) + 0.5).abs() < 1e-12);
    }

    #[test]
    fn box_point_distance() {
        let b = unit_box();
        assert_eq!(b.distance_to_point(Vec2::new(0.2, 0.1)), 0.0);
        assert!((b.distance_to_point(Vec2::new(2.0, 0.0)) - 1.0).abs() < 1e-12);
        assert!((b.distance_to_point(Vec2::new(4.0, 4.5)) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn box_segment_clipping() {
        let b = unit_box();
        // crosses the box without an endpoint inside
        assert!(
            b.clip_segment(Vec2::new(-2.0, 0.0), Vec2::new(2.0, 0.1))
                .is_some()
        );
        // parallel, just outside
        assert!(
            b.clip_segment(Vec2::new(-2.0, 0.6), Vec2::new(2.0, 0.6))
                .is_none()
        );
        // entering at x = -1 and leaving at x = 1 of a segment from -2 to 2
        let (t0, t1) = b
            .clip_segment(Vec2::new(-2.0, 0.0), Vec2::new(2.0, 0.0))
            .unwrap();
        assert!((t0 - 0.25).abs() < 1e-12 && (t1 - 0.75).abs() < 1e-12);
    }
}
