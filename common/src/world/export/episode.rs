//! Drawings of an episode driven in a dead end (`deadend-world render`), as SVG and PNG:
//! the instance as [`super::svg`] draws it, the robot's footprint along the path (every
//! few steps, and every collision), the path in blue where it drove forward and orange
//! where it reversed, a red dot for every blocked step, the goal and the exit.
//!
//! Episodes come from the MCAP files the actors record in training and the evaluator
//! records with `--record`: their `/scenario/json` channel holds the whole instance,
//! `/robot/pose` the poses and `/step` each step's action and collision flag.

use crate::geometry::{OrientedBox, Pose};
use crate::world::scenario::Scenario;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Why an episode could not be read or drawn.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not an MCAP recording: {detail}")]
    Mcap { path: PathBuf, detail: String },
    #[error("{path} has no /scenario/json channel (recorded before instances were stored)")]
    NoScenario { path: PathBuf },
    #[error("{path}: {what} is malformed: {detail}")]
    Message {
        path: PathBuf,
        what: &'static str,
        detail: String,
    },
    #[error("cannot draw the PNG: {0}")]
    Png(String),
}

/// What a drawing needs of one episode.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Episode {
    /// The pose at reset and after every step.
    pub poses: Vec<Pose>,
    /// Per step: whether it drove backwards (v̂ < 0), and whether its move was blocked.
    pub reverse: Vec<bool>,
    pub collided: Vec<bool>,
}

/// Reads the instance and the episode from a recording.
pub fn read_mcap(path: &Path) -> Result<(Scenario, Episode), RenderError> {
    let bytes = std::fs::read(path).map_err(|source| RenderError::Read {
        path: path.into(),
        source,
    })?;
    let mcap_err = |e: mcap::McapError| RenderError::Mcap {
        path: path.into(),
        detail: e.to_string(),
    };
    let bad = |what: &'static str, detail: String| RenderError::Message {
        path: path.into(),
        what,
        detail,
    };
    let mut scenario = None;
    let mut poses: Vec<(u64, Pose)> = Vec::new();
    let mut steps: Vec<(u64, bool, bool)> = Vec::new();
    for m in mcap::MessageStream::new(&bytes).map_err(mcap_err)? {
        let m = m.map_err(mcap_err)?;
        let v = || -> Result<serde_json::Value, RenderError> {
            serde_json::from_slice(&m.data).map_err(|e| bad("a message", e.to_string()))
        };
        match m.channel.topic.as_str() {
            "/scenario/json" => {
                scenario = Some(
                    serde_json::from_slice::<Scenario>(&m.data)
                        .map_err(|e| bad("/scenario/json", e.to_string()))?,
                );
            }
            "/robot/pose" => {
                let v = v()?;
                let p = &v["pose"];
                let (x, y) = (p["position"]["x"].as_f64(), p["position"]["y"].as_f64());
                let (qz, qw) = (
                    p["orientation"]["z"].as_f64(),
                    p["orientation"]["w"].as_f64(),
                );
                let (Some(x), Some(y), Some(qz), Some(qw)) = (x, y, qz, qw) else {
                    return Err(bad("/robot/pose", v.to_string()));
                };
                // A yaw-only quaternion: (0, 0, sin θ/2, cos θ/2).
                poses.push((m.log_time, Pose::new(x, y, 2.0 * qz.atan2(qw))));
            }
            "/step" => {
                let v = v()?;
                let (Some(a), Some(hit)) = (v["action"][0].as_f64(), v["collided"].as_bool())
                else {
                    return Err(bad("/step", v.to_string()));
                };
                steps.push((m.log_time, a < 0.0, hit));
            }
            _ => {}
        }
    }
    let scenario = scenario.ok_or_else(|| RenderError::NoScenario { path: path.into() })?;
    poses.sort_by_key(|p| p.0);
    steps.sort_by_key(|s| s.0);
    Ok((
        scenario,
        Episode {
            poses: poses.into_iter().map(|p| p.1).collect(),
            reverse: steps.iter().map(|s| s.1).collect(),
            collided: steps.iter().map(|s| s.2).collect(),
        },
    ))
}

fn poly(b: &OrientedBox) -> String {
    b.corners()
        .iter()
        .map(|c| format!("{:.4},{:.4}", c.x, c.y))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The instance with `episode` drawn over it, as SVG; `caption` becomes its title.
pub fn svg(s: &Scenario, episode: &Episode, caption: &str) -> String {
    let mut out = super::svg::render(s);
    let mut g = String::from("<g transform=\"scale(1,-1)\">\n");
    // The footprint every 5 steps and at every collision, faint, under the path.
    for (k, p) in episode.poses.iter().enumerate() {
        let hit = k > 0 && episode.collided.get(k - 1).copied().unwrap_or(false);
        if k % 5 == 0 || hit {
            let colour = if hit { "#d55e00" } else { "#555555" };
            let _ = writeln!(
                g,
                r#"<polygon points="{}" fill="none" stroke="{colour}" stroke-opacity="0.35" stroke-width="0.006"/>"#,
                poly(&s.robot.footprint(p))
            );
        }
    }
    for (k, w) in episode.poses.windows(2).enumerate() {
        let reverse = episode.reverse.get(k).copied().unwrap_or(false);
        let colour = if reverse { "#e69f00" } else { "#0072b2" };
        let _ = writeln!(
            g,
            r#"<line x1="{:.4}" y1="{:.4}" x2="{:.4}" y2="{:.4}" stroke="{colour}" stroke-width="0.014" stroke-linecap="round"/>"#,
            w[0].x, w[0].y, w[1].x, w[1].y
        );
    }
    for (k, _) in episode.collided.iter().enumerate().filter(|(_, hit)| **hit) {
        if let Some(p) = episode.poses.get(k + 1) {
            let _ = writeln!(
                g,
                r##"<circle cx="{:.4}" cy="{:.4}" r="0.02" fill="#d55e00"/>"##,
                p.x, p.y
            );
        }
    }
    g.push_str("</g>\n");
    let _ = writeln!(g, "<title>{caption}</title>");
    let at = out.rfind("</svg>").unwrap_or(out.len());
    out.insert_str(at, &g);
    out
}

/// Rasterises an SVG of ours to PNG bytes at its own size times `scale`.
pub fn png(svg: &str, scale: f32) -> Result<Vec<u8>, RenderError> {
    rasterise(svg, scale)?
        .encode_png()
        .map_err(|x| RenderError::Png(x.to_string()))
}

/// Rasterises an SVG of ours at its own size times `scale` to (width, height, RGB
/// bytes row by row) on white: the frame a Gymnasium `render()` returns.
pub fn rgb(svg: &str, scale: f32) -> Result<(u32, u32, Vec<u8>), RenderError> {
    let pixmap = rasterise(svg, scale)?;
    // tiny-skia stores premultiplied RGBA: composite over white, 255·(1 − α) + c.
    let bytes = pixmap
        .data()
        .chunks_exact(4)
        .flat_map(|p| {
            let under = 255 - p[3];
            [
                p[0].saturating_add(under),
                p[1].saturating_add(under),
                p[2].saturating_add(under),
            ]
        })
        .collect();
    Ok((pixmap.width(), pixmap.height(), bytes))
}

fn rasterise(svg: &str, scale: f32) -> Result<resvg::tiny_skia::Pixmap, RenderError> {
    let e = |x: &dyn std::fmt::Display| RenderError::Png(x.to_string());
    let tree =
        resvg::usvg::Tree::from_str(svg, &resvg::usvg::Options::default()).map_err(|x| e(&x))?;
    let size = tree
        .size()
        .to_int_size()
        .scale_by(scale)
        .ok_or_else(|| e(&"zero size"))?;
    let mut pixmap =
        resvg::tiny_skia::Pixmap::new(size.width(), size.height()).ok_or_else(|| e(&"size"))?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    Ok(pixmap)
}
