//! The free-space envelope of a seed path: the geometric union of inflated virtual-car
//! footprints along it, closed (dilate then erode) to fill the saw-tooth notches between
//! consecutive footprints, and simplified with a topology-preserving
//! Visvalingam–Whyatt pass. Also the exit strip and the cut that opens the boundary.

use crate::geometry::{OrientedBox, Pose, Vec2};
use geo::{
    Area, Buffer, Coord, Intersects, LineString, MultiPolygon, Polygon, SimplifyVwPreserve,
    unary_union,
};

/// Free space as rings: `outer` counter-clockwise, `holes` clockwise, each closed
/// implicitly (last point ≠ first point).
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    pub outer: Vec<Vec2>,
    pub holes: Vec<Vec<Vec2>>,
    polygon: Polygon<f64>,
}

/// Why an envelope could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvelopeError {
    #[error("the footprint union fell apart into {0} pieces")]
    Disconnected(usize),
    #[error("the footprint union is empty")]
    Empty,
}

pub(crate) fn box_polygon(b: &OrientedBox) -> Polygon<f64> {
    let c = b.corners();
    let ring: Vec<Coord<f64>> = c.iter().map(|p| Coord { x: p.x, y: p.y }).collect();
    Polygon::new(LineString::from(ring), vec![])
}

fn ring_points(ls: &LineString<f64>) -> Vec<Vec2> {
    let mut pts: Vec<Vec2> = ls.0.iter().map(|c| Vec2::new(c.x, c.y)).collect();
    if pts.len() > 1 && pts.first() == pts.last() {
        pts.pop();
    }
    pts
}

/// Twice the signed area of a ring (positive when counter-clockwise).
pub(crate) fn signed_area2(ring: &[Vec2]) -> f64 {
    (0..ring.len())
        .map(|i| ring[i].cross(ring[(i + 1) % ring.len()]))
        .sum()
}

impl Envelope {
    /// Builds the envelope from footprint boxes: union, closing by `closing` metres,
    /// simplification with minimum triangle area `simplify_area` (m²).
    pub fn from_footprints(
        boxes: &[OrientedBox],
        closing: f64,
        simplify_area: f64,
    ) -> Result<Self, EnvelopeError> {
        let polys: Vec<Polygon<f64>> = boxes.iter().map(box_polygon).collect();
        let union: MultiPolygon<f64> = unary_union(&polys);
        let closed = if closing > 0.0 {
            union.buffer(closing).buffer(-closing)
        } else {
            union
        };
        let simplified = closed.simplify_vw_preserve(simplify_area);
        let mut pieces: Vec<Polygon<f64>> = simplified
            .0
            .into_iter()
            .filter(|p| p.unsigned_area() > 1e-9)
            .collect();
        match pieces.len() {
            0 => Err(EnvelopeError::Empty),
            1 => Ok(Self::from_polygon(pieces.remove(0))),
            n => Err(EnvelopeError::Disconnected(n)),
        }
    }

    fn from_polygon(polygon: Polygon<f64>) -> Self {
        let mut outer = ring_points(polygon.exterior());
        if signed_area2(&outer) < 0.0 {
            outer.reverse();
        }
        let holes = polygon
            .interiors()
            .iter()
            .map(|r| {
                let mut h = ring_points(r);
                if signed_area2(&h) > 0.0 {
                    h.reverse();
                }
                h
            })
            .collect();
        Self {
            outer,
            holes,
            polygon,
        }
    }

    /// All rings, outer first.
    pub fn rings(&self) -> impl Iterator<Item = &Vec<Vec2>> {
        std::iter::once(&self.outer).chain(self.holes.iter())
    }

    /// Whether a box overlaps the envelope's area.
    pub fn intersects_box(&self, b: &OrientedBox) -> bool {
        self.polygon.intersects(&box_polygon(b))
    }

    /// The envelope grown by `distance` (rounded joins), as rings oriented like `self`'s.
    pub fn grown(&self, distance: f64) -> Vec<Vec<Vec2>> {
        let grown = self.polygon.buffer(distance);
        let mut rings = Vec::new();
        for p in grown.0 {
            let e = Envelope::from_polygon(p);
            rings.push(e.outer);
            rings.extend(e.holes);
        }
        rings
    }

    /// Area of free space, m².
    pub fn area(&self) -> f64 {
        self.polygon.unsigned_area()
    }
}

/// Marches a footprint from `pose` along direction `sign` (+1 forward, −1 reverse) in
/// `step`-metre increments until `footprint(pose)` no longer overlaps the envelope.
/// Returns the distance travelled, or `None` if it has not cleared within `max_dist`.
pub fn march_until_clear(
    envelope: &Envelope,
    pose: &Pose,
    sign: f64,
    step: f64,
    max_dist: f64,
    footprint: impl Fn(&Pose) -> OrientedBox,
) -> Option<f64> {
    let dir = pose.heading().scale(sign);
    let mut s = 0.0;
    while s <= max_dist {
        let p = Pose::new(pose.x + dir.x * s, pose.y + dir.y * s, pose.theta);
        if !envelope.intersects_box(&footprint(&p)) {
            return Some(s);
        }
        s += step;
    }
    None
}

/// The pieces of a closed ring that lie outside a strip, as open polylines, and the
/// number of separate stretches of the ring that the strip removed. A ring the strip
/// misses comes back whole (first point repeated at the end) with 0 stretches.
pub fn cut_ring(ring: &[Vec2], strip: &OrientedBox) -> (Vec<Vec<Vec2>>, usize) {
    let n = ring.len();
    // Start the walk at a vertex outside the strip so no piece straddles the seam.
    let Some(start) = (0..n).find(|&i| !strip.contains_point(ring[i])) else {
        return (Vec::new(), 1);
    };
    let mut pieces: Vec<Vec<Vec2>> = Vec::new();
    // Non-empty exactly while the walk is outside the strip.
    let mut current: Vec<Vec2> = vec![ring[start]];
    let mut cuts = 0;
    for k in 0..n {
        let a = ring[(start + k) % n];
        let b = ring[(start + k + 1) % n];
        match clip_interval(a, b, strip) {
            None => current.push(b),
            Some((t0, t1)) => {
                let lerp = |t: f64| a + (b - a).scale(t);
                if !current.is_empty() {
                    // Entering the strip: a new stretch is removed from here.
                    current.push(lerp(t0));
                    pieces.push(std::mem::take(&mut current));
                    cuts += 1;
                }
                if t1 < 1.0 {
                    current = vec![lerp(t1), b];
                }
            }
        }
    }
    // The walk ended back at `start`: what is left joins the first piece.
    if cuts > 0 && !current.is_empty() {
        current.pop();
        current.append(&mut pieces[0]);
        pieces[0] = current;
    } else if cuts == 0 {
        pieces.push(current);
    }
    pieces.retain(|p| p.len() >= 2);
    (pieces, cuts)
}

/// Parameter interval of segment a→b inside the strip, if it has positive length.
fn clip_interval(a: Vec2, b: Vec2, strip: &OrientedBox) -> Option<(f64, f64)> {
    strip.clip_segment(a, b).filter(|(t0, t1)| t0 < t1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use geo::BooleanOps;

    fn square(c: f64) -> Vec<Vec2> {
        vec![
            Vec2::new(-c, -c),
            Vec2::new(c, -c),
            Vec2::new(c, c),
            Vec2::new(-c, c),
        ]
    }

    #[test]
    fn cut_through_one_side() {
        let strip = OrientedBox {
            center: Vec2::new(1.0, 0.0),
            yaw: 0.0,
            half_length: 0.5,
            half_width: 0.2,
        };
        let (pieces, cuts) = cut_ring(&square(1.0), &strip);
        assert_eq!(cuts, 1);
        assert_eq!(pieces.len(), 1);
        let p = &pieces[0];
        // The open polyline runs from (1, 0.2) around to (1, −0.2).
        assert!((p[0] - Vec2::new(1.0, 0.2)).norm() < 1e-12, "{p:?}");
        assert!(
            (p[p.len() - 1] - Vec2::new(1.0, -0.2)).norm() < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn cut_through_two_sides_counts_two() {
        let strip = OrientedBox {
            center: Vec2::new(0.0, 0.0),
            yaw: 0.0,
            half_length: 3.0,
            half_width: 0.2,
        };
        let (pieces, cuts) = cut_ring(&square(1.0), &strip);
        assert_eq!(cuts, 2);
        assert_eq!(pieces.len(), 2);
    }

    #[test]
    fn union_of_overlapping_boxes_is_one_ring() {
        let boxes: Vec<OrientedBox> = (0..20)
            .map(|i| OrientedBox {
                center: Vec2::new(i as f64 * 0.05, 0.0),
                yaw: i as f64 * 0.05,
                half_length: 0.2,
                half_width: 0.15,
            })
            .collect();
        let env = Envelope::from_footprints(&boxes, 0.02, 0.0).unwrap();
        assert!(env.holes.is_empty());
        assert!(signed_area2(&env.outer) > 0.0);
        // Closing never removes free space beyond the polygonal approximation of the
        // round joins (a sliver under 1e-6 m² at a corner): footprints stay inside.
        for b in &boxes {
            let inner = b.inflated(-1e-6);
            let area = box_polygon(&inner).difference(&env.polygon).unsigned_area();
            assert!(area < 1e-6, "footprint sticks out by {area} m²");
        }
    }
}
