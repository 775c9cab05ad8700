//! Scenario exports: SVG drawings (like the paper's figure), drawings of recorded
//! episodes (SVG and PNG), the episodes' MCAP files and a tiled Gazebo SDF world.

pub mod episode;
pub mod recording;

pub mod sdf;
pub mod svg;
pub mod tiling;
