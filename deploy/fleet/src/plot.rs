//! Training curves as PNG from a run folder's `progress.jsonl`: goal and crash rate,
//! mean episode return and the evaluator's validation score, against wall time
//! (`curves-time.png`) and against env steps (`curves-steps.png`), with every tier
//! change marked by a vertical line; and, once `deploy/score-checkpoints.sh` has scored
//! every checkpoint on the benchmark (`benchmark-curve.jsonl`, for the report only),
//! the benchmark success of each checkpoint against both (`curves-benchmark.png`),
//! with the 95 / 98 / 99.5 % targets drawn; and several runs' validation scores side by
//! side (`deadend-plot --compare`), one line per run. Drawn with plotters; the text uses the DejaVu Sans
//! font embedded by the `dejavu` crate, so nothing depends on the machine's fonts.

use anyhow::Context;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// One line of `progress.jsonl`, the fields the curves need.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct Sample {
    pub t: f64,
    pub env_steps: u64,
    #[serde(default)]
    pub updates: u64,
    #[serde(default)]
    pub recent_goal_rate: f64,
    #[serde(default)]
    pub recent_crash_rate: f64,
    #[serde(default)]
    pub recent_return: f64,
    #[serde(default)]
    pub eval_score: f64,
    #[serde(default)]
    pub evaluated: u64,
    #[serde(default)]
    pub tier: String,
}

/// Reads `progress.jsonl`; a line that is not a progress sample is an error naming it.
pub fn read_progress(path: &Path) -> anyhow::Result<Vec<Sample>> {
    read_jsonl(path, "a progress sample")
}

/// One `T` per non-empty line of a JSON-lines file; a bad line is an error naming the
/// file, the line and `what` it should have been.
fn read_jsonl<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> anyhow::Result<Vec<T>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .with_context(|| format!("{} line {}: not {what}", path.display(), i + 1))
        })
        .collect()
}

/// Which axis the curves run along.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    Minutes,
    EnvSteps,
}

impl Axis {
    fn x(self, s: &Sample) -> f64 {
        match self {
            Axis::Minutes => s.t / 60.0,
            Axis::EnvSteps => s.env_steps as f64 / 1e6,
        }
    }
    fn label(self) -> &'static str {
        match self {
            Axis::Minutes => "wall time, minutes",
            Axis::EnvSteps => "env steps, millions",
        }
    }
}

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

/// A named line of points.
type Series = (&'static str, RGBColor, Vec<(f64, f64)>);
/// One panel: title, y range and its lines.
type Panel = (&'static str, f64, f64, Vec<Series>);

/// Draws the curves of `samples` along `axis` into `out` (PNG).
pub fn draw(samples: &[Sample], axis: Axis, out: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(!samples.is_empty(), "no progress samples to draw");
    register_font();
    let root = BitMapBackend::new(out, (1200, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((3, 1));
    let x_max = samples
        .iter()
        .map(|s| axis.x(s))
        .fold(0.0, f64::max)
        .max(1e-6);
    let tier_changes: Vec<(f64, String)> = samples
        .windows(2)
        .filter(|w| w[0].tier != w[1].tier)
        .map(|w| (axis.x(&w[1]), w[1].tier.clone()))
        .collect();
    let pct = |f: fn(&Sample) -> f64| -> Vec<(f64, f64)> {
        samples.iter().map(|s| (axis.x(s), 100.0 * f(s))).collect()
    };
    let ret: Vec<(f64, f64)> = samples
        .iter()
        .map(|s| (axis.x(s), s.recent_return))
        .collect();
    let (r_min, r_max) = ret
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    let pad = ((r_max - r_min) * 0.05).max(0.5);
    let scored: Vec<(f64, f64)> = samples
        .iter()
        .filter(|s| s.evaluated > 0)
        .map(|s| (axis.x(s), 100.0 * s.eval_score))
        .collect();
    let specs: [Panel; 3] = [
        (
            "training episodes, last 200: outcome rate, %",
            0.0,
            100.0,
            vec![
                ("goal", RGBColor(0, 114, 178), pct(|s| s.recent_goal_rate)),
                ("crash", RGBColor(213, 94, 0), pct(|s| s.recent_crash_rate)),
            ],
        ),
        (
            "training episodes, last 200: mean return",
            r_min - pad,
            r_max + pad,
            vec![("return", RGBColor(0, 158, 115), ret)],
        ),
        (
            "validation slice (training stream): success of each checkpoint, %",
            0.0,
            100.0,
            vec![("validation", RGBColor(204, 121, 167), scored)],
        ),
    ];
    for (area, (title, y0, y1, series)) in panels.iter().zip(specs) {
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_max, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(axis.label())
            .label_style(("sans-serif", 15))
            .draw()?;
        // Labels step down so that changes close together stay readable.
        for (k, (x, tier)) in tier_changes.iter().enumerate() {
            chart.draw_series(LineSeries::new(
                [(*x, y0), (*x, y1)],
                BLACK.mix(0.4).stroke_width(1),
            ))?;
            chart.draw_series(std::iter::once(Text::new(
                format!("→ {tier}"),
                (*x, y1 - (y1 - y0) * (0.08 + 0.1 * (k % 3) as f64)),
                ("sans-serif", 14),
            )))?;
        }
        for (name, color, points) in series {
            chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        draw_key(&mut chart, SeriesLabelPosition::MiddleRight)?;
    }
    root.present()
        .with_context(|| format!("cannot write {}", out.display()))?;
    Ok(())
}

/// One line of `benchmark-curve.jsonl`: a checkpoint's benchmark score.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct CheckpointScore {
    pub updates: u64,
    pub success_rate: f64,
}

/// Where in the run a checkpoint after `updates` updates was taken: the first progress
/// sample that had reached that many updates (the last one if none had).
pub fn locate(samples: &[Sample], updates: u64) -> Option<&Sample> {
    samples
        .iter()
        .find(|s| s.updates >= updates)
        .or(samples.last())
}

/// A panel of success % (from `y_min` to 100) along `axis` up to `x_max`, its mesh drawn.
fn percent_chart<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    axis: Axis,
    x_max: f64,
    y_min: f64,
) -> anyhow::Result<ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>>
{
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max * 1.02, y_min..100.0)?;
    chart
        .configure_mesh()
        .x_desc(axis.label())
        .label_style(("sans-serif", 15))
        .draw()?;
    Ok(chart)
}

/// A panel's key: every labelled line, boxed, at `position`.
fn draw_key<'a, 'b: 'a>(
    chart: &mut ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    position: SeriesLabelPosition,
) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()?;
    Ok(())
}

/// The benchmark score of every checkpoint against wall time (left) and env steps
/// (right), into `out` (PNG).
pub fn draw_benchmark(
    samples: &[Sample],
    scores: &[CheckpointScore],
    out: &Path,
) -> anyhow::Result<()> {
    anyhow::ensure!(!scores.is_empty(), "no checkpoint scores to draw");
    register_font();
    let root = BitMapBackend::new(out, (1200, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let halves = root.split_evenly((1, 2));
    let y_min = scores
        .iter()
        .map(|s| 100.0 * s.success_rate)
        .fold(100.0, f64::min)
        .clamp(0.0, 90.0);
    for (area, axis) in halves.iter().zip([Axis::Minutes, Axis::EnvSteps]) {
        let points: Vec<(f64, f64)> = scores
            .iter()
            .filter_map(|c| locate(samples, c.updates).map(|s| (axis.x(s), 100.0 * c.success_rate)))
            .collect();
        let x_max = points.iter().map(|p| p.0).fold(0.0, f64::max).max(1e-6);
        let mut chart = percent_chart(
            area,
            "benchmark success of each checkpoint, %",
            axis,
            x_max,
            y_min,
        )?;
        for target in [95.0, 98.0, 99.5] {
            if target >= y_min {
                chart.draw_series(LineSeries::new(
                    [(0.0, target), (x_max * 1.02, target)],
                    BLACK.mix(0.35).stroke_width(1),
                ))?;
            }
        }
        let color = RGBColor(0, 114, 178);
        chart.draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))?;
        chart.draw_series(
            points
                .into_iter()
                .map(|p| Circle::new(p, 3, color.filled())),
        )?;
    }
    root.present()
        .with_context(|| format!("cannot write {}", out.display()))?;
    Ok(())
}

/// Line colours of [`draw_comparison`], one per run in order (Okabe–Ito).
const RUN_COLOURS: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(240, 228, 66),
];

/// The validation score of several runs against wall time (left) and env steps (right),
/// one line per `(label, samples)`, into `out` (PNG): runs side by side, where each
/// run's own curves show it alone. A run with no scored checkpoint is an error naming it.
pub fn draw_comparison(runs: &[(String, Vec<Sample>)], out: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(!runs.is_empty(), "no runs to compare");
    let scored: Vec<(&str, Vec<&Sample>)> = runs
        .iter()
        .map(|(label, samples)| {
            let s: Vec<&Sample> = samples.iter().filter(|s| s.evaluated > 0).collect();
            anyhow::ensure!(
                !s.is_empty(),
                "{label}: no validation score in its progress"
            );
            Ok((label.as_str(), s))
        })
        .collect::<anyhow::Result<_>>()?;
    register_font();
    let root = BitMapBackend::new(out, (1200, 550)).into_drawing_area();
    root.fill(&WHITE)?;
    let halves = root.split_evenly((1, 2));
    let y_min = scored
        .iter()
        .flat_map(|(_, s)| s.iter().map(|s| 100.0 * s.eval_score))
        .fold(100.0, f64::min)
        .clamp(0.0, 90.0);
    for (area, axis) in halves.iter().zip([Axis::Minutes, Axis::EnvSteps]) {
        let x_max = scored
            .iter()
            .flat_map(|(_, s)| s.iter().map(|s| axis.x(s)))
            .fold(0.0, f64::max)
            .max(1e-6);
        let mut chart = percent_chart(
            area,
            "validation slice: success of each checkpoint, %",
            axis,
            x_max,
            y_min,
        )?;
        for (k, (label, samples)) in scored.iter().enumerate() {
            let color = RUN_COLOURS[k % RUN_COLOURS.len()];
            let points: Vec<(f64, f64)> = samples
                .iter()
                .map(|s| (axis.x(s), 100.0 * s.eval_score))
                .collect();
            chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))?
                .label(*label)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        draw_key(&mut chart, SeriesLabelPosition::LowerRight)?;
    }
    root.present()
        .with_context(|| format!("cannot write {}", out.display()))?;
    Ok(())
}

/// `deadend-plot --compare`: reads each `RUN_DIR[=LABEL]` (the label defaults to the
/// folder's path) and draws their validation scores into `out`.
pub fn compare_runs(runs: &[String], out: &Path) -> anyhow::Result<()> {
    let runs = runs
        .iter()
        .map(|arg| {
            let (dir, label) = arg.rsplit_once('=').unwrap_or((arg.as_str(), arg.as_str()));
            let samples = read_progress(&Path::new(dir).join("progress.jsonl"))?;
            Ok((label.to_string(), samples))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    draw_comparison(&runs, out)
}

/// Every PNG a run folder has data for, written beside its `progress.jsonl`; returns
/// their paths.
pub fn plot_run(run_dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let samples = read_progress(&run_dir.join("progress.jsonl"))?;
    let mut out = Vec::new();
    for (axis, name) in [
        (Axis::Minutes, "curves-time.png"),
        (Axis::EnvSteps, "curves-steps.png"),
    ] {
        let p = run_dir.join(name);
        draw(&samples, axis, &p)?;
        out.push(p);
    }
    let curve = run_dir.join("benchmark-curve.jsonl");
    if curve.exists() {
        let scores: Vec<CheckpointScore> = read_jsonl(&curve, "a checkpoint score")?;
        let p = run_dir.join("curves-benchmark.png");
        draw_benchmark(&samples, &scores, &p)?;
        out.push(p);
    }
    Ok(out)
}

/// `deadend-plot`: with `compare`, every `RUN_DIR[=LABEL]` of `run_dirs` side by side into
/// that PNG ([`compare_runs`]); without, each run's own curves ([`plot_run`]). Returns
/// the PNGs written.
pub fn plot_command(run_dirs: &[String], compare: Option<&Path>) -> anyhow::Result<Vec<PathBuf>> {
    if let Some(out) = compare {
        compare_runs(run_dirs, out)?;
        return Ok(vec![out.to_path_buf()]);
    }
    let mut paths = Vec::new();
    for dir in run_dirs {
        paths.extend(plot_run(Path::new(dir))?);
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_both_pngs_and_names_a_bad_line() {
        let dir = tempfile::tempdir().unwrap();
        let mut lines = String::new();
        for k in 0..50u64 {
            let tier = if k < 20 { "easy" } else { "hard" };
            lines.push_str(&format!(
                "{{\"t\":{},\"env_steps\":{},\"updates\":{},\"recent_goal_rate\":{},\"recent_crash_rate\":0.1,\
                 \"recent_return\":{},\"eval_score\":0.5,\"evaluated\":{},\"tier\":\"{tier}\"}}\n",
                k as f64 * 6.0,
                k * 1000,
                k * 200,
                k as f64 / 50.0,
                k as f64 - 10.0,
                k / 10
            ));
        }
        std::fs::write(dir.path().join("progress.jsonl"), &lines).unwrap();
        let out = plot_run(dir.path()).unwrap();
        assert_eq!(out.len(), 2);
        std::fs::write(
            dir.path().join("benchmark-curve.jsonl"),
            "{\"updates\":0,\"success_rate\":0.5}\n{\"updates\":9000,\"success_rate\":0.99}\n",
        )
        .unwrap();
        let out = plot_run(dir.path()).unwrap();
        assert_eq!(out.len(), 3);
        for p in &out {
            let bytes = std::fs::read(p).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{} is not a PNG", p.display());
            assert!(bytes.len() > 10_000, "{} is nearly empty", p.display());
        }
        // Two runs side by side; a run that was never scored is named.
        let other = dir.path().join("other");
        std::fs::create_dir(&other).unwrap();
        std::fs::write(other.join("progress.jsonl"), lines.replace("0.5,", "0.9,")).unwrap();
        let png = dir.path().join("compare.png");
        let runs = [
            format!("{}=first", dir.path().display()),
            other.display().to_string(),
        ];
        compare_runs(&runs, &png).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert!(&bytes[1..4] == b"PNG" && bytes.len() > 10_000);
        let unscored = dir.path().join("unscored");
        std::fs::create_dir(&unscored).unwrap();
        std::fs::write(
            unscored.join("progress.jsonl"),
            lines.replace("\"evaluated\":", "\"x\":"),
        )
        .unwrap();
        let e = compare_runs(
            &[runs[0].clone(), format!("{}=never", unscored.display())],
            &png,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("never") && e.contains("no validation score"),
            "{e}"
        );
        std::fs::write(dir.path().join("progress.jsonl"), "{\"t\":1}\nnot json\n").unwrap();
        let e = plot_run(dir.path()).unwrap_err().to_string();
        assert!(e.contains("line 1") || e.contains("line 2"), "{e}");
    }
}
