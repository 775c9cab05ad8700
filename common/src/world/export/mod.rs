//! Scenario exports: SVG drawings (like the paper's figure), drawings of recorded
//! episodes (SVG and PNG) and a tiled Gazebo SDF world.

pub mod episode;

pub mod sdf;
pub mod svg;
pub mod tiling;
