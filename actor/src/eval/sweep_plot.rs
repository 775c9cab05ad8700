//! The sweep's plots: per condition one PNG with three panels (success with its Wilson
//! 95 % bars, collisions, steps) against the condition's value, one line per method, and
//! the key in a column of its own.

use super::sweep::{Condition, SweepPoint, methods_of};
use anyhow::Context;
use plotters::prelude::*;
use std::path::Path;

/// Line colours, one per method in order.
/// tab10, then darker colours for an eleventh method and beyond.
const COLOURS: [RGBColor; 16] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 0),
    RGBColor(0, 0, 139),
    RGBColor(128, 0, 0),
    RGBColor(0, 100, 0),
    RGBColor(184, 134, 11),
    RGBColor(75, 0, 130),
];

fn register_font() {
    use std::sync::Once;
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // Fails only for a font plotters cannot parse; DejaVu Sans is not one.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Draws condition `c`'s points as a PNG: success % with Wilson 95 % bars, mean
/// collisions and mean steps against the condition's value, one line per method.
pub fn draw(points: &[SweepPoint], c: Condition, out: &Path) -> anyhow::Result<()> {
    register_font();
    let methods = methods_of(points);
    let of = |m: &str| -> Vec<&SweepPoint> {
        points
            .iter()
            .filter(|p| p.condition == c && p.method == m)
            .collect()
    };
    let values = c.values();
    let x0 = values.iter().copied().fold(f64::INFINITY, f64::min);
    let x1 = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let pad = (x1 - x0).max(1e-9) * 0.05;
    let scale = |v: f64| match c {
        Condition::BeamDropout | Condition::OdometryDrift => 100.0 * v,
        _ => v,
    };
    let (x0, x1) = (scale(x0 - pad), scale(x1 + pad));
    // The key gets its own column: inside a panel it hid the lines at tight clearance.
    let root = BitMapBackend::new(out, (1250, 1100)).into_drawing_area();
    root.fill(&WHITE)?;
    let (plots, key) = root.split_horizontally(1000);
    let panels = plots.split_evenly((3, 1));
    let max_of = |f: &dyn Fn(&SweepPoint) -> f64| -> f64 {
        points
            .iter()
            .filter(|p| p.condition == c)
            .map(f)
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
    };
    let y_max = [
        100.0,
        max_of(&|p| p.mean_collisions).max(0.1) * 1.1,
        max_of(&|p| p.mean_steps).max(1.0) * 1.1,
    ];
    let titles = [
        "success, % (Wilson 95 %)",
        "collisions per trial",
        "steps of successful trials",
    ];
    for (k, panel) in panels.iter().enumerate() {
        let mut chart = ChartBuilder::on(panel)
            .caption(titles[k], ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, 0.0..y_max[k])?;
        chart
            .configure_mesh()
            .x_desc(c.label())
            .label_style(("sans-serif", 15))
            .draw()?;
        for (i, m) in methods.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let pts = of(m);
            let y = |p: &SweepPoint| match k {
                0 => 100.0 * p.success_rate,
                1 => p.mean_collisions,
                _ => p.mean_steps,
            };
            let line: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| y(p).is_finite())
                .map(|p| (scale(p.value), y(p)))
                .collect();
            chart.draw_series(LineSeries::new(line.clone(), colour.stroke_width(2)))?;
            chart.draw_series(line.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
            if k == 0 {
                chart.draw_series(pts.iter().map(|p| {
                    ErrorBar::new_vertical(
                        scale(p.value),
                        100.0 * p.wilson.0,
                        100.0 * p.success_rate,
                        100.0 * p.wilson.1,
                        colour.stroke_width(1),
                        8,
                    )
                }))?;
            }
        }
    }
    for (i, m) in methods.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let y = 60 + 26 * i as i32;
        key.draw(&PathElement::new(
            vec![(10, y), (40, y)],
            colour.stroke_width(3),
        ))?;
        key.draw(&Circle::new((25, y), 4, colour.filled()))?;
        key.draw(&Text::new(
            m.as_str(),
            (50, y - 9),
            ("sans-serif", 17).into_font(),
        ))?;
    }
    root.present()
        .with_context(|| format!("cannot write {}", out.display()))?;
    Ok(())
}
