//! Turning an opened envelope boundary into obstacles: thin walls along it, or sparse
//! cylinders placed at a spacing that leaves every gap narrower than the robot.

use crate::geometry::{OrientedBox, Vec2};
use crate::sim::obstacles::{Cylinder, Wall};
use rand::Rng;

/// Wall parameters (paper's code: boxes 0.01 m thick, 0.6 m high).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WallSpec {
    /// Thickness, m (default 0.01).
    pub thickness: f64,
    /// Height, m (default 0.6; Gazebo only).
    pub height: f64,
}

impl Default for WallSpec {
    fn default() -> Self {
        Self {
            thickness: 0.01,
            height: 0.6,
        }
    }
}

/// Cylinder parameters (paper's code: radius 0.05 m, centre spacing 0.15–0.20 m).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CylinderSpec {
    /// Radius, m (default 0.05).
    pub radius: f64,
    /// Least centre-to-centre spacing along the boundary, m (default 0.15).
    pub spacing_min: f64,
    /// Largest centre-to-centre spacing along the boundary, m (default 0.20).
    pub spacing_max: f64,
    /// Height, m (default 0.6; Gazebo only).
    pub height: f64,
}

impl Default for CylinderSpec {
    fn default() -> Self {
        Self {
            radius: 0.05,
            spacing_min: 0.15,
            spacing_max: 0.20,
            height: 0.6,
        }
    }
}

/// One wall per polyline edge, centred on the edge and lengthened by the thickness so
/// that consecutive walls overlap at the joints.
pub fn walls_along(polylines: &[Vec<Vec2>], closed: &[bool], spec: &WallSpec) -> Vec<Wall> {
    let mut walls = Vec::new();
    for (line, &is_closed) in polylines.iter().zip(closed) {
        let n = line.len();
        let edges = if is_closed { n } else { n.saturating_sub(1) };
        for i in 0..edges {
            let a = line[i];
            let b = line[(i + 1) % n];
            let d = b - a;
            let len = d.norm();
            if len < 1e-9 {
                continue;
            }
            let mid = a + d.scale(0.5);
            walls.push(Wall {
                x: mid.x,
                y: mid.y,
                yaw: d.y.atan2(d.x),
                length: len + spec.thickness,
                thickness: spec.thickness,
                height: spec.height,
            });
        }
    }
    walls
}

/// Cylinders along each ring (already offset outward by the radius, so each post's
/// face touches the envelope), spaced U(spacing_min, spacing_max) apart in arc length,
/// leaving out those that reach into the exit strip. Returned as runs in boundary order:
/// consecutive posts of a run are neighbours along the boundary.
pub fn cylinders_along<R: Rng>(
    rings: &[Vec<Vec2>],
    exit: &OrientedBox,
    spec: &CylinderSpec,
    rng: &mut R,
) -> Vec<Vec<Cylinder>> {
    let mut runs = Vec::new();
    for ring in rings {
        let n = ring.len();
        let perimeter: f64 = (0..n).map(|i| (ring[(i + 1) % n] - ring[i]).norm()).sum();
        if perimeter < spec.spacing_min {
            continue;
        }
        // Arc-length stations; a closing spacing (back to station 0) longer than
        // spacing_max gets one extra post in its middle.
        let mut stations = vec![0.0];
        loop {
            let next =
                stations.last().unwrap() + rng.random_range(spec.spacing_min..=spec.spacing_max);
            if next > perimeter - spec.spacing_min / 2.0 {
                break;
            }
            stations.push(next);
        }
        let last = *stations.last().unwrap();
        if perimeter - last > spec.spacing_max {
            stations.push((last + perimeter) / 2.0);
        }
        // Walk the ring once, emitting points at the stations.
        let mut points = Vec::with_capacity(stations.len());
        let (mut edge, mut edge_start) = (0usize, 0.0f64);
        for &s in &stations {
            loop {
                let a = ring[edge % n];
                let b = ring[(edge + 1) % n];
                let len = (b - a).norm();
                if s <= edge_start + len || edge + 1 >= n {
                    let t = if len > 0.0 {
                        ((s - edge_start) / len).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    points.push(a + (b - a).scale(t));
                    break;
                }
                edge_start += len;
                edge += 1;
            }
        }
        // Split the cyclic sequence where posts fall into the exit strip.
        let keep: Vec<bool> = points
            .iter()
            .map(|&p| exit.distance_to_point(p) > spec.radius)
            .collect();
        let Some(first_gap) = keep.iter().position(|k| !k) else {
            runs.push(to_cylinders(&points, spec));
            continue;
        };
        let m = points.len();
        let mut run = Vec::new();
        for k in 1..=m {
            let i = (first_gap + k) % m;
            if keep[i] {
                run.push(points[i]);
            } else if !run.is_empty() {
                runs.push(to_cylinders(&run, spec));
                run.clear();
            }
        }
        if !run.is_empty() {
            runs.push(to_cylinders(&run, spec));
        }
    }
    runs
}

fn to_cylinders(points: &[Vec2], spec: &CylinderSpec) -> Vec<Cylinder> {
    points
        .iter()
        .map(|p| Cylinder {
            x: p.x,
            y: p.y,
            radius: spec.radius,
            height: spec.height,
        })
        .collect()
}
