//! Obstacles as scenarios store them (walls as thin boxes, cylinders) and the
//! compiled form the simulator queries for collisions and ray casts.

use crate::geometry::{OrientedBox, Vec2};
use crate::sim::wall_faces::WallFaces;
use parry2d_f64::math::{Isometry, Vector};
use parry2d_f64::query;
use parry2d_f64::shape::Cuboid;
use serde::{Deserialize, Serialize};

/// A straight wall: a box `length` × `thickness` × `height` centred at (x, y), long axis
/// along `yaw`. Poses are world-frame, metres and radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub length: f64,
    pub thickness: f64,
    pub height: f64,
}

impl Wall {
    pub fn as_box(&self) -> OrientedBox {
        OrientedBox {
            center: Vec2::new(self.x, self.y),
            yaw: self.yaw,
            half_length: self.length / 2.0,
            half_width: self.thickness / 2.0,
        }
    }
}

/// An upright cylinder (post) centred at (x, y).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cylinder {
    pub x: f64,
    pub y: f64,
    pub radius: f64,
    pub height: f64,
}

impl Cylinder {
    pub fn center(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }
}

/// Every obstacle of one scenario.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacles {
    pub walls: Vec<Wall>,
    pub cylinders: Vec<Cylinder>,
}

impl Obstacles {
    pub fn len(&self) -> usize {
        self.walls.len() + self.cylinders.len()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One wall box prepared for queries: the box, a bounding circle for the broad phase,
/// and the box as parry2d-f64 takes it for the narrow phase (its pose with the rotation
/// precomputed, its half extents).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PreparedBox {
    pub shape: OrientedBox,
    pub radius: f64,
    iso: Isometry<f64>,
    cuboid: Cuboid,
}

/// A box in parry's terms. parry's box-box overlap and distance queries are 1.7× and
/// 10× faster than the separating-axis and segment code they replaced (bench `contact`);
/// the box-disc ones stay ours, which are faster than parry's there.
fn parry_box(b: &OrientedBox) -> (Isometry<f64>, Cuboid) {
    (
        Isometry::new(Vector::new(b.center.x, b.center.y), b.yaw),
        Cuboid::new(Vector::new(b.half_length, b.half_width)),
    )
}

/// Obstacles compiled for fast collision and distance queries and ray casting.
#[derive(Debug, Clone)]
pub struct ObstacleField {
    pub(crate) boxes: Vec<PreparedBox>,
    pub(crate) circles: Vec<(Vec2, f64)>,
    /// The boxes' faces laid out for the LiDAR.
    pub(crate) faces: WallFaces,
}

impl ObstacleField {
    pub fn new(obstacles: &Obstacles) -> Self {
        let boxes = obstacles
            .walls
            .iter()
            .map(|w| {
                let shape = w.as_box();
                let (iso, cuboid) = parry_box(&shape);
                PreparedBox {
                    radius: shape.bounding_radius(),
                    shape,
                    iso,
                    cuboid,
                }
            })
            .collect();
        let circles = obstacles
            .cylinders
            .iter()
            .map(|c| (c.center(), c.radius))
            .collect();
        let faces = WallFaces::new(obstacles.walls.iter().map(Wall::as_box));
        Self {
            boxes,
            circles,
            faces,
        }
    }

    /// Whether a footprint box overlaps any obstacle (touching counts).
    pub fn collides(&self, footprint: &OrientedBox) -> bool {
        let fr = footprint.bounding_radius();
        let fc = footprint.center;
        // The footprint in parry's terms (a sin and a cos) only once a wall passes the
        // broad phase.
        let mut fp = None;
        self.boxes.iter().any(|b| {
            let reach = fr + b.radius;
            if (b.shape.center - fc).norm_sq() > reach * reach {
                return false;
            }
            let (fi, fb) = fp.get_or_insert_with(|| parry_box(footprint));
            // Cuboid-cuboid is always supported; an error would mean no answer, and no
            // answer must not read as free space.
            query::intersection_test(fi, fb, &b.iso, &b.cuboid).unwrap_or(true)
        }) || self.circles.iter().any(|&(c, r)| {
            let reach = fr + r;
            (c - fc).norm_sq() <= reach * reach && footprint.intersects_circle(c, r)
        })
    }

    /// Smallest distance from a footprint box to any obstacle (0 when overlapping,
    /// infinity without obstacles).
    pub fn clearance(&self, footprint: &OrientedBox) -> f64 {
        self.clearance_below(footprint, f64::INFINITY)
    }

    /// `min(bound, clearance(footprint))`, skipping obstacles whose bounding circles
    /// already put them at least `bound` away (the usual case along a path).
    pub fn clearance_below(&self, footprint: &OrientedBox, bound: f64) -> f64 {
        let fr = footprint.bounding_radius();
        let fc = footprint.center;
        let mut fp = None;
        let mut best = bound;
        for b in &self.boxes {
            let reach = best + fr + b.radius;
            if (b.shape.center - fc).norm_sq() < reach * reach {
                let (fi, fb) = fp.get_or_insert_with(|| parry_box(footprint));
                let d = query::distance(fi, fb, &b.iso, &b.cuboid).unwrap_or(0.0);
                best = best.min(d);
            }
        }
        for &(c, r) in &self.circles {
            let reach = best + fr + r;
            if (c - fc).norm_sq() < reach * reach {
                best = best.min((footprint.distance_to_point(c) - r).max(0.0));
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn field(wall: Wall) -> ObstacleField {
        ObstacleField::new(&Obstacles {
            walls: vec![wall],
            cylinders: vec![Cylinder {
                x: 5.0,
                y: 0.0,
                radius: 0.5,
                height: 0.6,
            }],
        })
    }

    fn unit_box(center: Vec2) -> OrientedBox {
        OrientedBox {
            center,
            yaw: 0.0,
            half_length: 1.0,
            half_width: 0.5,
        }
    }

    /// The wall's pose and extents reach the box queries as they are: a 2 × 1 wall 1.4 m
    /// above a 2 × 1 footprint is 0.4 m away lying down and overlaps it standing up.
    #[test]
    fn rotated_walls_and_posts() {
        let mut wall = Wall {
            x: 0.0,
            y: 1.4,
            yaw: 0.0,
            length: 2.0,
            thickness: 1.0,
            height: 0.6,
        };
        let fp = unit_box(Vec2::new(0.0, 0.0));
        let f = field(wall);
        assert!(!f.collides(&fp));
        assert!(
            (f.clearance(&fp) - 0.4).abs() < 1e-12,
            "{}",
            f.clearance(&fp)
        );
        wall.yaw = PI / 2.0; // its long axis now points at the footprint
        let f = field(wall);
        assert!(f.collides(&fp));
        assert_eq!(f.clearance(&fp), 0.0);
        // The post: 5 − 1 − 0.5 = 3.5 m from the footprint's end, and touching counts.
        let far = field(Wall { y: 50.0, ..wall });
        assert!((far.clearance(&fp) - 3.5).abs() < 1e-12);
        assert!(far.collides(&unit_box(Vec2::new(3.5, 0.0))));
        assert!(!far.collides(&unit_box(Vec2::new(3.49, 0.0))));
    }
}
