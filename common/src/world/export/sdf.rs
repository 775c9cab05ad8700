//! A Gazebo (SDF 1.9) world holding many instances, tiled into disjoint cells: one
//! static model per instance with a box per wall and a cylinder per post.

use crate::world::export::tiling::Tiling;
use crate::world::scenario::Scenario;
use std::fmt::Write;

pub fn world(scenarios: &[Scenario], tiling: &Tiling) -> String {
    let side = tiling.cell_size * tiling.columns as f64;
    let rows = scenarios.len().div_ceil(tiling.columns.max(1));
    let mut out = String::new();
    let _ = writeln!(out, r#"<?xml version="1.0"?>"#);
    let _ = writeln!(out, r#"<sdf version="1.9">"#);
    let _ = writeln!(out, r#"  <world name="deadend">"#);
    let _ = writeln!(
        out,
        r#"    <light type="directional" name="sun"><cast_shadows>false</cast_shadows><pose>0 0 10 0 0 0</pose><direction>-0.5 0.1 -0.9</direction></light>"#
    );
    let (gx, gy) = (side, rows as f64 * tiling.cell_size);
    let _ = writeln!(
        out,
        r#"    <model name="ground_plane"><static>true</static><pose>{:.4} {:.4} 0 0 0 0</pose><link name="link"><collision name="collision"><geometry><plane><normal>0 0 1</normal><size>{gx:.3} {gy:.3}</size></plane></geometry></collision><visual name="visual"><geometry><plane><normal>0 0 1</normal><size>{gx:.3} {gy:.3}</size></plane></geometry></visual></link></model>"#,
        gx / 2.0,
        gy / 2.0
    );
    for (s, place) in scenarios.iter().zip(&tiling.placements) {
        let (ox, oy) = (place.offset.x, place.offset.y);
        let _ = writeln!(
            out,
            r#"    <model name="{}"><static>true</static><pose>{ox:.6} {oy:.6} 0 0 0 0</pose><link name="obstacles">"#,
            s.id
        );
        for (i, w) in s.obstacles.walls.iter().enumerate() {
            let geom = format!(
                "<geometry><box><size>{:.6} {:.6} {:.6}</size></box></geometry>",
                w.length, w.thickness, w.height
            );
            let pose = format!(
                "<pose>{:.6} {:.6} {:.6} 0 0 {:.6}</pose>",
                w.x,
                w.y,
                w.height / 2.0,
                w.yaw
            );
            let _ = writeln!(
                out,
                r#"      <collision name="wall_{i}">{pose}{geom}</collision><visual name="wall_{i}_visual">{pose}{geom}</visual>"#
            );
        }
        for (i, c) in s.obstacles.cylinders.iter().enumerate() {
            let geom = format!(
                "<geometry><cylinder><radius>{:.6}</radius><length>{:.6}</length></cylinder></geometry>",
                c.radius, c.height
            );
            let pose = format!(
                "<pose>{:.6} {:.6} {:.6} 0 0 0</pose>",
                c.x,
                c.y,
                c.height / 2.0
            );
            let _ = writeln!(
                out,
                r#"      <collision name="post_{i}">{pose}{geom}</collision><visual name="post_{i}_visual">{pose}{geom}</visual>"#
            );
        }
        let _ = writeln!(out, "    </link></model>");
    }
    let _ = writeln!(out, "  </world>\n</sdf>");
    out
}
