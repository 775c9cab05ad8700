//! The sweep's files: `sweep-trials.json`, `sweep.csv` (one row per point), `sweep.md`
//! (the tables, [`super::sweep::markdown`]), and per condition one PNG with three panels
//! (success with its Wilson 95 % bars, collisions, steps) against the condition's value,
//! one line per method, and the key in a column of its own. The tables can be written
//! again from a committed `sweep.csv` alone ([`markdown_from_csv`]), so the docs that
//! show them cannot drift from the data.

use super::stats::wilson95;
use super::sweep::{Condition, SweepPoint, SweepTrial, markdown, methods_of, points};
use anyhow::Context;
use plotters::prelude::*;
use std::path::Path;

/// Writes `sweep-trials.json`, `sweep.csv` (one row per point), `sweep.md` and one
/// PNG per condition into `out`; returns the Markdown.
pub fn write(trials: &[SweepTrial], out: &Path) -> anyhow::Result<String> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let pts = points(trials);
    std::fs::write(
        out.join("sweep-trials.json"),
        serde_json::to_vec_pretty(trials)?,
    )?;
    let mut csv = String::from(
        "condition,value,method,trials,successes,success_rate,wilson_low,wilson_high,mean_collisions,mean_steps\n",
    );
    for p in &pts {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            p.condition.name(),
            p.value,
            p.method,
            p.trials,
            p.successes,
            p.success_rate,
            p.wilson.0,
            p.wilson.1,
            p.mean_collisions,
            p.mean_steps
        ));
    }
    std::fs::write(out.join("sweep.csv"), csv)?;
    let md = markdown(&pts);
    std::fs::write(out.join("sweep.md"), &md)?;
    for c in Condition::ALL {
        if pts.iter().any(|p| p.condition == c) {
            draw(&pts, c, &out.join(format!("sweep-{}.png", c.name())))?;
        }
    }
    Ok(md)
}

/// The points of a `sweep.csv` that [`write`] wrote, read back: every column but the
/// interval, which is computed again from the counts (so a hand-edited rate is caught).
pub fn points_from_csv(text: &str) -> anyhow::Result<Vec<SweepPoint>> {
    let mut lines = text.lines();
    let header = lines.next().context("an empty sweep.csv")?;
    anyhow::ensure!(
        header.starts_with("condition,value,method,trials,successes,"),
        "not a sweep.csv: its header is {header:?}"
    );
    let mut out = Vec::new();
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.is_empty()) {
        let row = i + 2;
        let f: Vec<&str> = line.split(',').collect();
        anyhow::ensure!(
            f.len() == 10,
            "sweep.csv line {row}: {} columns, not 10",
            f.len()
        );
        let num = |k: usize| -> anyhow::Result<f64> {
            f[k].parse::<f64>()
                .with_context(|| format!("sweep.csv line {row}: column {} is {:?}", k + 1, f[k]))
        };
        let condition = Condition::ALL
            .into_iter()
            .find(|c| c.name() == f[0])
            .with_context(|| format!("sweep.csv line {row}: no condition {:?}", f[0]))?;
        let (trials, successes) = (num(3)? as usize, num(4)? as usize);
        out.push(SweepPoint {
            condition,
            value: num(1)?,
            method: f[2].to_string(),
            trials,
            successes,
            success_rate: num(5)?,
            wilson: wilson95(successes as u64, trials as u64),
            mean_collisions: num(8)?,
            mean_steps: num(9)?,
        });
    }
    Ok(out)
}

/// The tables of `sweep.md` from a `sweep.csv` alone: what `deadend-eval merge` and
/// `sweep` write above their closing lines (wall time, the sweeps merged).
pub fn markdown_from_csv(text: &str) -> anyhow::Result<String> {
    Ok(markdown(&points_from_csv(text)?))
}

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
    let scale = |v: f64| c.plotted(v);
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

#[cfg(test)]
mod committed {
    /// The sweep tables in docs/ are the tables their committed `sweep.csv` gives: the
    /// docs cannot drift from the data.
    #[test]
    fn the_committed_sweep_tables_are_their_csv() {
        let docs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/figures");
        for sweep in ["sweep", "sweep-clearance"] {
            let dir = docs.join(sweep);
            let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
            let md = std::fs::read_to_string(dir.join("sweep.md")).unwrap();
            let tables = super::markdown_from_csv(&csv).unwrap();
            assert!(
                md.starts_with(&tables),
                "{}/sweep.md is not the tables of its sweep.csv: print them with \
                 `deadend-eval tables sweep.csv`",
                dir.display()
            );
        }
    }
}
