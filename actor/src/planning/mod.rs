//! Parts of the classical planners: an occupancy grid built from scans, Reeds–Shepp
//! curves, the Hybrid A* search and a pure-pursuit tracker that handles cusps.

pub mod hybrid_astar;
pub mod occupancy;
pub mod pure_pursuit;
pub mod reeds_shepp;
