//! Scenario exports: SVG drawings (like the paper's figure) and a tiled Gazebo SDF world.

pub mod sdf;
pub mod svg;
pub mod tiling;
