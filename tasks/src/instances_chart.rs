//! Per-instance rates and pose errors against each instance's size, from benchmark results:
//! which shapes fail (`clearbench bench instances`, and the report's novel split).

use std::collections::BTreeMap;
use std::path::Path;

use clearbench_sim::objects::{Material, ObjectModel, find_object};
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::chart::{font_bytes, read_results_json};
use crate::stats::median;
use crate::{EpisodeResult, Rate, TaskError};

/// One instance's figures in one run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct InstancePoint {
    /// Instance name.
    pub instance: String,
    /// Its category's name.
    pub category: String,
    /// `glass` or `plastic`.
    pub material: String,
    /// Outer height, cm.
    pub height_cm: f64,
    /// Outer width, cm.
    pub width_cm: f64,
    /// Mass, g.
    pub mass_g: f64,
    /// Second-stage (place or pour) successes out of the instance's episodes.
    pub stage: Rate,
    /// Median translation error of its estimates, mm (`None` without an estimate).
    pub median_translation_mm: Option<f64>,
    /// Median axis error of its estimates, degrees (`None` without an estimate).
    pub median_rotation_deg: Option<f64>,
    /// What lies beyond the training range, for the novel split's labelled instances.
    pub beyond_range: Option<String>,
}

/// Each instance's rates and errors over `episodes`, in name order. Success is the place or
/// the pour, out of every episode of the instance.
pub fn instance_points(episodes: &[EpisodeResult]) -> Result<Vec<InstancePoint>, TaskError> {
    let mut by: BTreeMap<&str, Vec<&EpisodeResult>> = BTreeMap::new();
    for e in episodes {
        by.entry(e.instance.as_str()).or_default().push(e);
    }
    by.into_iter()
        .map(|(name, list)| {
            let spec = find_object(name).ok_or_else(|| {
                TaskError::Input(format!("results: {name} is not an instance of the library"))
            })?;
            let model = ObjectModel::new(&spec);
            let [w, _, h] = model.size();
            let successes = list
                .iter()
                .filter(|e| {
                    let o = &e.outcome;
                    o.place_success.or(o.pour_success).unwrap_or(false)
                })
                .count();
            let errors = |f: fn(&crate::PoseError) -> f64| {
                median(
                    list.iter()
                        .filter_map(|e| e.outcome.pose_error.as_ref().map(f))
                        .collect(),
                )
            };
            Ok(InstancePoint {
                instance: name.into(),
                category: spec.category.name().into(),
                material: match spec.material {
                    Material::Glass => "glass",
                    Material::Plastic => "plastic",
                }
                .into(),
                height_cm: 100.0 * h,
                width_cm: 100.0 * w,
                mass_g: 1000.0 * model.mass_kg(),
                stage: Rate::new(successes, list.len()),
                median_translation_mm: errors(|p| 1000.0 * p.translation_m),
                median_rotation_deg: errors(|p| p.rotation_deg),
                beyond_range: spec.beyond_range.map(String::from),
            })
        })
        .collect()
}

/// The points as a Markdown table; where some lie beyond the training range, a last column
/// says what, and a line gives the rates within and beyond it.
pub fn instance_table(points: &[InstancePoint], stage: &str) -> String {
    let labelled = points.iter().any(|p| p.beyond_range.is_some());
    let (extra, rule) = if labelled {
        (" beyond the training range |", " --- |")
    } else {
        ("", "")
    };
    let mut s = format!(
        "| instance | material | height cm | width cm | mass g | {stage} | median error mm, ° |{extra}\n\
         | --- | --- | --- | --- | --- | --- | --- |{rule}\n"
    );
    for p in points {
        let error = match (p.median_translation_mm, p.median_rotation_deg) {
            (Some(t), Some(r)) => format!("{t:.1}, {r:.1}"),
            _ => "—".into(),
        };
        let beyond = match (&p.beyond_range, labelled) {
            (Some(note), _) => format!(" {note} |"),
            (None, true) => " |".into(),
            (None, false) => String::new(),
        };
        s += &format!(
            "| {} | {} | {:.1} | {:.1} | {:.0} | {}/{} |  {error} |{beyond}\n",
            p.instance,
            p.material,
            p.height_cm,
            p.width_cm,
            p.mass_g,
            p.stage.successes,
            p.stage.attempts
        );
    }
    if labelled {
        let sum = |beyond: bool| {
            points
                .iter()
                .filter(|p| p.beyond_range.is_some() == beyond)
                .fold((0, 0), |(k, n), p| {
                    (k + p.stage.successes, n + p.stage.attempts)
                })
        };
        let ((k, n), (kb, nb)) = (sum(false), sum(true));
        let within = Rate::new(k, n);
        let outside = Rate::new(kb, nb);
        s += &format!(
            "\n{stage}: {k}/{n} within the training range ({:.1} %, 95 % CI {:.1}–{:.1}), \
             {kb}/{nb} beyond it ({:.1} %, {:.1}–{:.1}).\n",
            100.0 * within.rate,
            100.0 * within.ci95[0],
            100.0 * within.ci95[1],
            100.0 * outside.rate,
            100.0 * outside.ci95[0],
            100.0 * outside.ci95[1],
        );
    }
    s
}

/// Draws each run's instances into the PNG `out` (1400×560): the second stage's success rate
/// (with 95 % Wilson intervals) and the median translation error against the instance's
/// height; a colour per run, filled marks for glass and open ones for plastic (acrylic),
/// circles within the training range and triangles beyond it.
pub fn draw_instance_chart(
    runs: &[(String, Vec<InstancePoint>)],
    stage: &str,
    font: Option<&Path>,
    out: &Path,
) -> Result<(), TaskError> {
    let bytes = font_bytes(font)?;
    plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
        .map_err(|_| TaskError::Usage("the chart's font is not a TrueType font".into()))?;
    let failed = |e: &dyn std::fmt::Display| {
        TaskError::Output(format!("cannot draw {}: {e}", out.display()))
    };
    let tmp = out.with_extension("part.png");
    {
        let root = BitMapBackend::new(&tmp, (1400, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| failed(&e))?;
        let (left, right) = root.split_horizontally(700);
        panel(&left, runs, stage, true).map_err(|e| failed(&e))?;
        panel(&right, runs, stage, false).map_err(|e| failed(&e))?;
        root.present().map_err(|e| failed(&e))?;
    }
    std::fs::rename(&tmp, out).map_err(|e| failed(&e))
}

const COLOURS: [RGBColor; 4] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

fn panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    runs: &[(String, Vec<InstancePoint>)],
    stage: &str,
    rates: bool,
) -> DrawResult<()> {
    let all = runs.iter().flat_map(|(_, p)| p);
    let (lo, hi) = all.clone().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
        (lo.min(p.height_cm), hi.max(p.height_cm))
    });
    let (lo, hi) = if lo.is_finite() {
        (lo - 0.5, hi + 0.5)
    } else {
        (0.0, 1.0)
    };
    let top = if rates {
        105.0
    } else {
        all.filter_map(|p| p.median_translation_mm)
            .fold(10.0f64, f64::max)
            * 1.15
    };
    let (caption, y_desc) = if rates {
        (
            format!("{stage} success per instance"),
            format!("{stage} success, %"),
        )
    } else {
        (
            "median translation error per instance".to_string(),
            "translation error, mm".to_string(),
        )
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(lo..hi, 0.0f64..top)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .x_desc("instance height, cm")
        .y_desc(y_desc)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    for (k, (label, points)) in runs.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let value = |p: &InstancePoint| {
            if rates {
                Some(100.0 * p.stage.rate)
            } else {
                p.median_translation_mm
            }
        };
        if rates {
            chart.draw_series(points.iter().map(|p| {
                ErrorBar::new_vertical(
                    p.height_cm,
                    100.0 * p.stage.ci95[0],
                    100.0 * p.stage.rate,
                    100.0 * p.stage.ci95[1],
                    colour.mix(0.5).stroke_width(1),
                    6,
                )
            }))?;
        }
        let style = |p: &InstancePoint| {
            if p.material == "glass" {
                colour.filled()
            } else {
                colour.stroke_width(2)
            }
        };
        chart
            .draw_series(points.iter().filter_map(|p| {
                let y = value(p)?;
                p.beyond_range
                    .is_none()
                    .then(|| Circle::new((p.height_cm, y), 6, style(p)))
            }))?
            .label(label.as_str())
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, colour.filled()));
        // Triangles, drawn as a filled polygon (clear for acrylic) and its outline: plotters'
        // triangle marker is always filled.
        let triangle: Vec<(i32, i32)> = vec![(0, -9), (8, 5), (-8, 5), (0, -9)];
        chart.draw_series(points.iter().filter_map(|p| {
            let y = value(p)?;
            let fill = if p.material == "glass" {
                colour.filled()
            } else {
                WHITE.filled()
            };
            p.beyond_range.is_some().then(|| {
                EmptyElement::at((p.height_cm, y))
                    + Polygon::new(triangle.clone(), fill)
                    + PathElement::new(triangle.clone(), colour.stroke_width(2))
            })
        }))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::LowerLeft)
        .draw()?;
    Ok(())
}

/// `clearbench bench instances`: reads each results file (or run folder) in `inputs`, draws
/// their instances into the PNG `out` and returns the per-instance tables, a run each.
pub fn instances_report(
    inputs: &[std::path::PathBuf],
    font: Option<&Path>,
    out: &Path,
) -> Result<String, TaskError> {
    if inputs.is_empty() {
        return Err(TaskError::Usage(
            "bench instances: name the results.json files (or run folders)".into(),
        ));
    }
    let mut runs = Vec::new();
    let mut task = None;
    for input in inputs {
        let (path, doc) = read_results_json(input)?;
        let doc: crate::ResultsDocument = serde_json::from_value(doc).map_err(|e| {
            TaskError::Input(format!("{}: not a results file: {e}", path.display()))
        })?;
        if task.is_some_and(|t| t != doc.task) {
            return Err(TaskError::Usage(format!(
                "{}: a {} run among others; chart one task at a time",
                path.display(),
                doc.task.name()
            )));
        }
        task = Some(doc.task);
        runs.push((doc.pose_source.name(), instance_points(&doc.episodes)?));
    }
    let stage = match task {
        Some(crate::BenchTask::Pour) => "pour",
        _ => "place",
    };
    draw_instance_chart(&runs, stage, font, out)?;
    Ok(runs
        .iter()
        .map(|(name, points)| format!("{name}:\n\n{}", instance_table(points, stage)))
        .collect::<Vec<_>>()
        .join("\n"))
}
