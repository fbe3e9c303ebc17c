//! `clearbench bench chart`: success rates against pose-estimate error, from the
//! `results.json` of `noisy-oracle` runs, as a PNG.

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::{EpisodeResult, Rate, TaskError};

/// Fonts tried, in order, when `--font` is not given.
pub const FONT_CANDIDATES: [&str; 5] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Translation-error bins, cm (upper edges; the last is open).
const TRANSLATION_BINS_CM: [f64; 6] = [1.0, 2.0, 3.0, 4.0, 6.0, f64::INFINITY];

/// Rotation-error bins, degrees (upper edges; the last is open).
const ROTATION_BINS_DEG: [f64; 6] = [2.5, 5.0, 10.0, 15.0, 25.0, f64::INFINITY];

/// One bin of a chart panel: its range, and pick and second-stage successes out of all its
/// episodes.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ChartBin {
    /// `[low, high)` of the error, cm or degrees.
    pub range: [f64; 2],
    /// Pick successes out of the bin's episodes.
    pub pick: Rate,
    /// Place (or pour) successes out of the bin's episodes.
    pub stage: Rate,
}

/// What the chart shows, as numbers.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ChartData {
    /// `place` or `pour`.
    pub stage: String,
    /// Episodes pooled from all inputs.
    pub episodes: usize,
    /// Bins by translation error, cm.
    pub by_translation_cm: Vec<ChartBin>,
    /// Bins by rotation error of the symmetry axis, degrees.
    pub by_rotation_deg: Vec<ChartBin>,
}

fn bins(
    episodes: &[EpisodeResult],
    edges: &[f64],
    error: impl Fn(&EpisodeResult) -> f64,
) -> Vec<ChartBin> {
    let mut low = 0.0;
    edges
        .iter()
        .map(|&high| {
            let of: Vec<&EpisodeResult> = episodes
                .iter()
                .filter(|e| (low..high).contains(&error(e)))
                .collect();
            let bin = ChartBin {
                range: [low, high],
                pick: Rate::new(of.iter().filter(|e| e.pick_success).count(), of.len()),
                stage: Rate::new(of.iter().filter(|e| e.stage_success()).count(), of.len()),
            };
            low = high;
            bin
        })
        .collect()
}

/// Reads the `results.json` in each of `inputs` (files or run folders) and bins their episodes
/// by pose error.
pub fn chart_data(inputs: &[PathBuf]) -> Result<ChartData, TaskError> {
    if inputs.is_empty() {
        return Err(TaskError::Usage(
            "bench chart: name the results.json files (or run folders) to chart".into(),
        ));
    }
    let mut episodes = Vec::new();
    let mut stage: Option<String> = None;
    for input in inputs {
        let path = if input.is_dir() {
            input.join("results.json")
        } else {
            input.clone()
        };
        let text = std::fs::read_to_string(&path)
            .map_err(|e| TaskError::Usage(format!("cannot read {}: {e}", path.display())))?;
        let doc: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
            TaskError::Usage(format!("{}: not a results file: {e}", path.display()))
        })?;
        let this = if doc["task"] == "pour" {
            "pour"
        } else {
            "place"
        };
        if stage.as_deref().is_some_and(|s| s != this) {
            return Err(TaskError::Usage(format!(
                "{}: a {} run among {} runs; chart one task at a time",
                path.display(),
                doc["task"],
                stage.unwrap_or_default()
            )));
        }
        stage = Some(this.to_owned());
        let list: Vec<EpisodeResult> =
            serde_json::from_value(doc["episodes"].clone()).map_err(|e| {
                TaskError::Usage(format!("{}: episodes unreadable: {e}", path.display()))
            })?;
        episodes.extend(list);
    }
    Ok(ChartData {
        stage: stage.unwrap_or_default(),
        episodes: episodes.len(),
        by_translation_cm: bins(&episodes, &TRANSLATION_BINS_CM, |e| {
            e.pose_error.translation_m * 100.0
        }),
        by_rotation_deg: bins(&episodes, &ROTATION_BINS_DEG, |e| e.pose_error.rotation_deg),
    })
}

/// The font file to draw text with: `font` if given, else the first of [`FONT_CANDIDATES`]
/// that exists.
fn font_bytes(font: Option<&Path>) -> Result<&'static [u8], TaskError> {
    let path = match font {
        Some(p) => p.to_path_buf(),
        None => FONT_CANDIDATES
            .iter()
            .map(PathBuf::from)
            .find(|p| p.is_file())
            .ok_or_else(|| {
                TaskError::Usage(format!(
                    "bench chart: no font found (tried {}); pass --font FILE.ttf",
                    FONT_CANDIDATES.join(", ")
                ))
            })?,
    };
    let bytes = std::fs::read(&path)
        .map_err(|e| TaskError::Usage(format!("--font {}: {e}", path.display())))?;
    // plotters keeps registered fonts for the life of the process.
    Ok(Box::leak(bytes.into_boxed_slice()))
}

/// Draws `data` into the PNG `out` (1400×560): success against translation error and against
/// rotation error, pick and the second stage, with 95 % Wilson intervals and the episodes per
/// bin.
pub fn draw_chart(data: &ChartData, font: Option<&Path>, out: &Path) -> Result<(), TaskError> {
    let bytes = font_bytes(font)?;
    plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| {
        TaskError::Usage(format!(
            "--font {}: not a TrueType font",
            font.map_or("(default)".into(), |p| p.display().to_string())
        ))
    })?;
    let failed =
        |e: &dyn std::fmt::Display| TaskError::Usage(format!("cannot draw {}: {e}", out.display()));
    // The encoder picks the format from the extension: keep `.png` last.
    let tmp = out.with_extension("part.png");
    {
        let root = BitMapBackend::new(&tmp, (1400, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| failed(&e))?;
        let (left, right) = root.split_horizontally(700);
        let stage = &data.stage;
        for (area, bins, unit, title) in [
            (&left, &data.by_translation_cm, "cm", "translation error"),
            (
                &right,
                &data.by_rotation_deg,
                "°",
                "rotation error of the symmetry axis",
            ),
        ] {
            panel(area, bins, unit, title, stage, data.episodes).map_err(|e| failed(&e))?;
        }
        root.present().map_err(|e| failed(&e))?;
    }
    std::fs::rename(&tmp, out).map_err(|e| failed(&e))
}

type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

fn panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    bins: &[ChartBin],
    unit: &str,
    title: &str,
    stage: &str,
    episodes: usize,
) -> DrawResult<()> {
    let n = bins.len();
    let label = |k: usize| {
        let [low, high] = bins[k].range;
        if high.is_finite() {
            format!("{low}–{high}")
        } else {
            format!("≥ {low}")
        }
    };
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("Success vs {title} ({episodes} episodes)"),
            ("sans-serif", 20),
        )
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), 0.0f64..105.0)?;
    chart
        .configure_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let k = x.round();
            if (x - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < n {
                label(k as usize)
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|y| format!("{y:.0}"))
        .light_line_style(WHITE)
        .x_desc(format!("{title}, {unit}"))
        .y_desc("success rate, %")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    let series = [
        ("pick", RGBColor(31, 119, 180), -0.08, false),
        (stage, RGBColor(214, 39, 40), 0.08, true),
    ];
    for (name, colour, offset, second) in series {
        let rate = |b: &ChartBin| if second { b.stage } else { b.pick };
        let points: Vec<(f64, &ChartBin)> = bins
            .iter()
            .enumerate()
            .filter(|(_, b)| b.pick.attempts > 0)
            .map(|(k, b)| (k as f64 + offset, b))
            .collect();
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|(x, b)| (*x, rate(b).rate * 100.0)),
                colour.stroke_width(2),
            ))?
            .label(format!("{name} success"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart.draw_series(points.iter().map(|(x, b)| {
            let r = rate(b);
            ErrorBar::new_vertical(
                *x,
                r.ci95[0] * 100.0,
                r.rate * 100.0,
                r.ci95[1] * 100.0,
                colour.filled(),
                8,
            )
        }))?;
        chart.draw_series(
            points
                .iter()
                .map(|(x, b)| Circle::new((*x, rate(b).rate * 100.0), 4, colour.filled())),
        )?;
    }
    // Episodes per bin along the bottom.
    chart.draw_series(bins.iter().enumerate().map(|(k, b)| {
        Text::new(
            format!("n={}", b.pick.attempts),
            (k as f64 - 0.15, 3.0),
            ("sans-serif", 13).into_font().color(&RGBColor(90, 90, 90)),
        )
    }))?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::MiddleLeft)
        .margin(30)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()?;
    Ok(())
}
