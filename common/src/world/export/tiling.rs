//! Tiling many instances into disjoint cells of one world (for Gazebo): a square grid
//! whose cell fits the largest instance plus a gap; each instance is shifted so its
//! bounds' lower-left corner sits at its cell's lower-left corner.

use crate::geometry::Vec2;
use crate::world::scenario::Scenario;
use serde::{Deserialize, Serialize};

/// Where one instance was placed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    pub id: String,
    /// Added to every coordinate of the instance.
    pub offset: Vec2,
    /// The cell's bounds in the world: [min_x, min_y, max_x, max_y].
    pub cell: [f64; 4],
}

/// A grid layout of instances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tiling {
    pub columns: usize,
    pub cell_size: f64,
    pub gap: f64,
    pub placements: Vec<Placement>,
}

pub fn tile(scenarios: &[Scenario], gap: f64) -> Tiling {
    let biggest = scenarios
        .iter()
        .map(|s| (s.bounds[2] - s.bounds[0]).max(s.bounds[3] - s.bounds[1]))
        .fold(0.0f64, f64::max);
    let cell = biggest + gap;
    let columns = (scenarios.len() as f64).sqrt().ceil().max(1.0) as usize;
    let placements = scenarios
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let (col, row) = (i % columns, i / columns);
            let origin = Vec2::new(col as f64 * cell, row as f64 * cell);
            Placement {
                id: s.id.clone(),
                offset: Vec2::new(
                    origin.x + gap / 2.0 - s.bounds[0],
                    origin.y + gap / 2.0 - s.bounds[1],
                ),
                cell: [origin.x, origin.y, origin.x + cell, origin.y + cell],
            }
        })
        .collect();
    Tiling {
        columns,
        cell_size: cell,
        gap,
        placements,
    }
}
