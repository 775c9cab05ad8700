//! One SVG drawing per instance, after the paper's figure: obstacles in black, the
//! envelope in light grey, the seed path (forward solid, reverse dashed), the start
//! footprint as a green box with a heading arrow, and the terminal footprint in red.

use crate::geometry::OrientedBox;
use crate::world::scenario::Scenario;
use std::fmt::Write;

fn poly(points: &[(f64, f64)]) -> String {
    points
        .iter()
        .map(|(x, y)| format!("{x:.4},{y:.4}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn box_points(b: &OrientedBox) -> Vec<(f64, f64)> {
    b.corners().iter().map(|c| (c.x, c.y)).collect()
}

pub fn render(s: &Scenario) -> String {
    let pad = 0.3;
    let [x0, y0, x1, y1] = s.bounds;
    let (w, h) = (x1 - x0 + 2.0 * pad, y1 - y0 + 2.0 * pad);
    let px = 400.0 / w.max(h);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" viewBox="{:.4} {:.4} {:.4} {:.4}">"#,
        w * px,
        h * px,
        x0 - pad,
        -(y1 + pad),
        w,
        h
    );
    let _ = writeln!(out, "<title>{}</title>", s.id);
    let _ = writeln!(
        out,
        r#"<rect x="{:.4}" y="{:.4}" width="{w:.4}" height="{h:.4}" fill="white"/>"#,
        x0 - pad,
        -(y1 + pad)
    );
    // World y points up; SVG y points down.
    let _ = writeln!(
        out,
        r#"<g transform="scale(1,-1)" stroke-linejoin="round">"#
    );
    draw_scene(&mut out, s);
    draw_seed_path(&mut out, s);
    draw_poses(&mut out, s);
    let _ = writeln!(out, "</g>\n</svg>");
    out
}

/// The envelope, the exit, the walls and the posts.
fn draw_scene(out: &mut String, s: &Scenario) {
    for ring in &s.envelope {
        let pts: Vec<(f64, f64)> = ring.iter().map(|p| (p.x, p.y)).collect();
        let _ = writeln!(
            out,
            r##"<polygon points="{}" fill="#eeeeee" stroke="none"/>"##,
            poly(&pts)
        );
    }
    let e = s.exit.as_box();
    let _ = writeln!(
        out,
        r##"<polygon points="{}" fill="none" stroke="#ff9900" stroke-width="0.01" stroke-dasharray="0.03 0.02"/>"##,
        poly(&box_points(&e))
    );
    for wall in &s.obstacles.walls {
        let _ = writeln!(
            out,
            r#"<polygon points="{}" fill="black"/>"#,
            poly(&box_points(&wall.as_box()))
        );
    }
    for c in &s.obstacles.cylinders {
        let _ = writeln!(
            out,
            r##"<circle cx="{:.4}" cy="{:.4}" r="{:.4}" fill="#333333"/>"##,
            c.x, c.y, c.radius
        );
    }
}

/// The seed path, one polyline per run of constant direction (reverse dashed).
fn draw_seed_path(out: &mut String, s: &Scenario) {
    let traj = &s.seed_trajectory;
    let mut k = 0;
    while k < s.controls.len() {
        let forward = s.controls[k].v >= 0.0;
        let mut j = k;
        while j < s.controls.len() && (s.controls[j].v >= 0.0) == forward {
            j += 1;
        }
        let pts: Vec<(f64, f64)> = traj[k..=j].iter().map(|p| (p.x, p.y)).collect();
        let dash = if forward {
            ""
        } else {
            r#" stroke-dasharray="0.04 0.03""#
        };
        let _ = writeln!(
            out,
            r##"<polyline points="{}" fill="none" stroke="#1f77b4" stroke-width="0.015"{dash}/>"##,
            poly(&pts)
        );
        k = j;
    }
}

/// The start footprint with its heading, the seed path's end and the goal.
fn draw_poses(out: &mut String, s: &Scenario) {
    let traj = &s.seed_trajectory;
    let start = s.robot.footprint(&s.start);
    let _ = writeln!(
        out,
        r##"<polygon points="{}" fill="#2ca02c" fill-opacity="0.35" stroke="#2ca02c" stroke-width="0.012"/>"##,
        poly(&box_points(&start))
    );
    let tip = s.start.transform(crate::Vec2::new(s.robot.length, 0.0));
    let _ = writeln!(
        out,
        r##"<line x1="{:.4}" y1="{:.4}" x2="{:.4}" y2="{:.4}" stroke="#2ca02c" stroke-width="0.02"/>"##,
        s.start.x, s.start.y, tip.x, tip.y
    );
    let end = traj.last().map(|p| p.pose()).unwrap_or_default();
    let _ = writeln!(
        out,
        r##"<polygon points="{}" fill="#d62728" fill-opacity="0.3" stroke="#d62728" stroke-width="0.012"/>"##,
        poly(&box_points(&s.robot.footprint(&end)))
    );
    let _ = writeln!(
        out,
        r##"<circle cx="{:.4}" cy="{:.4}" r="0.2" fill="none" stroke="#d62728" stroke-width="0.008" stroke-dasharray="0.02 0.02"/>"##,
        s.goal.x, s.goal.y
    );
}
