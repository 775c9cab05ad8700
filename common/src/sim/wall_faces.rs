//! The wall boxes' faces as flat columns, the form both the LiDAR's visibility and
//! bearing passes ([`super::lidar`]) and the obstacle field ([`super::obstacles`]) keep
//! them in.

use crate::geometry::{OrientedBox, Vec2};

/// Every face of every wall box as flat columns, world frame: face 4b + k runs from
/// corner k of box b to corner k + 1 (corners counter-clockwise from rear-right), so
/// its outward normal is the edge turned clockwise.
#[derive(Debug, Clone, Default)]
pub(crate) struct WallFaces {
    /// Start corner and edge vector, f64, for the exact intersections.
    pub(crate) px: Vec<f64>,
    pub(crate) py: Vec<f64>,
    pub(crate) ex: Vec<f64>,
    pub(crate) ey: Vec<f64>,
    /// The mean corner: the f32 columns below are relative to it.
    pub(crate) centre: Vec2,
    /// Start corner − centre.
    pub(crate) rx: Vec<f32>,
    pub(crate) ry: Vec<f32>,
    /// Outward unit normal and n · (p − centre): the face's line is n · (x − centre) = nd.
    pub(crate) nx: Vec<f32>,
    pub(crate) ny: Vec<f32>,
    pub(crate) nd: Vec<f32>,
}

impl WallFaces {
    pub(crate) fn new(boxes: impl IntoIterator<Item = OrientedBox>) -> Self {
        let corners: Vec<[Vec2; 4]> = boxes.into_iter().map(|b| b.corners()).collect();
        let mut faces = Self::default();
        let count = (corners.len() * 4).max(1) as f64;
        let sum = corners
            .iter()
            .flatten()
            .fold(Vec2::new(0.0, 0.0), |a, &c| a + c);
        faces.centre = sum.scale(1.0 / count);
        for c in &corners {
            for k in 0..4 {
                let (p, q) = (c[k], c[(k + 1) % 4]);
                let e = q - p;
                let len = e.norm();
                // Counter-clockwise corners: the outside lies to the right of each edge.
                let normal = if len > 0.0 {
                    Vec2::new(e.y / len, -e.x / len)
                } else {
                    Vec2::new(0.0, 0.0)
                };
                let r = p - faces.centre;
                faces.px.push(p.x);
                faces.py.push(p.y);
                faces.ex.push(e.x);
                faces.ey.push(e.y);
                faces.rx.push(r.x as f32);
                faces.ry.push(r.y as f32);
                faces.nx.push(normal.x as f32);
                faces.ny.push(normal.y as f32);
                // A degenerate face is never seen (n · o = 0 is not > 1).
                faces
                    .nd
                    .push(if len > 0.0 { normal.dot(r) as f32 } else { 1.0 });
            }
        }
        faces
    }

    #[inline]
    pub(crate) fn len(&self) -> usize {
        self.px.len()
    }

    /// The face that starts where face `f` ends (same box).
    #[inline(always)]
    pub(crate) fn next(f: usize) -> usize {
        (f & !3) | ((f + 1) & 3)
    }
}
