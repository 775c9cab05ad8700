//! Parts of the classical planners: an occupancy grid built from scans, Reeds–Shepp
//! curves, the Hybrid A* search, a pure-pursuit tracker that handles cusps, the timed
//! elastic band (TEB), and the grid's cost-to-go search with its monotone queue. Each reads only `deadend_common`'s geometry and robot: other
//! projects can use Hybrid A* and TEB in Rust without the rest of deadend.

#![forbid(unsafe_code)]

pub mod cost_to_go;
pub mod hybrid_astar;
pub mod occupancy;
pub mod pure_pursuit;
pub mod radix_heap;
pub mod reeds_shepp;
pub mod teb;
