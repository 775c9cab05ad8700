//! Parts of the classical planners: an occupancy grid built from scans, Reeds–Shepp
//! curves, the Hybrid A* search, a pure-pursuit tracker that handles cusps, and the
//! timed elastic band (TEB).

pub mod hybrid_astar;
pub mod occupancy;
pub mod pure_pursuit;
pub mod reeds_shepp;
pub mod teb;
