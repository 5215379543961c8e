//! The three figures of `graspbag experiment` (DESIGN.md §7), drawn from the study's data.
//!
//! - `learning_curves.png`, the paper's figure 4: the grasp score 1 − μ0 of each online learning
//!   trial against the trial number, for all objects and for each family, smoothed over a sliding
//!   window of 10 trials (a trailing window: the point at trial i is the mean of the window's
//!   last trial i and the 9 before it; per family, the window runs over that family's trials in
//!   order, and the point sits at the global number of its last trial). A 100-trial mean and the
//!   native and learned mean scores on the evaluation objects are drawn for reference.
//! - `histograms.png`, figure 5: the score distributions of native and learned on the shared
//!   evaluation objects, 20 bins over [0, 1], the fraction of trials on the y axis, the fraction
//!   above 0.8 (the same `frac_above_0.8` as summary.json) in each panel's title.
//! - `phase_portraits.png`, figure 1: per controller π_c, each of its models as the line
//!   ε̇ = −K(ε − ε0) over the ε range of its data, with a ±σ band, coloured by the object family
//!   seen most often with it; and the (ε, ε̇) trajectories of two model-building trials per family
//!   run by that controller.
//!
//! The figures write ε̇ as Δε (it is the change of ε per probe, DESIGN.md §3): the glyph renderer
//! places no combining marks, so a dot above would land beside the ε.
//!
//! Text is drawn by plotters' `ab_glyph` backend with DejaVu Sans embedded in the binary (the
//! `dejavu` crate), so drawing needs no system fonts and no fontconfig. Each PNG is drawn into a
//! temporary file in the output directory and renamed into place.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::Context;
use grasp::contact::ContactSet;
use grasp::stats::ScoreSummary;
use grasp::trial::{ObjectFamily, TrialRecord};
use learn::model::Model;
use learn::study::StudyResult;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Width and height of every figure, pixels.
pub const SIZE: (u32, u32) = (1200, 800);

/// The window of the smoothed learning curves (the paper's 10 data points).
pub const SMOOTHING_WINDOW: usize = 10;

/// The window of the longer reference mean on the learning curves.
const TREND_WINDOW: usize = 100;

/// Bins of the score histograms over [0, 1].
pub const HISTOGRAM_BINS: usize = 20;

/// Model-building trials drawn per family in each phase-portrait panel.
const TRAJECTORIES_PER_FAMILY: usize = 2;

/// The family registered with plotters for the embedded font.
const FONT: &str = "sans-serif";

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Draws one figure of the study onto the whole image.
type Drawer = fn(&StudyResult, &Area) -> anyhow::Result<()>;

/// A trial's (ε, ε̇) points: its family, the points, whether it converged.
type Trajectory = (Option<ObjectFamily>, Vec<(f64, f64)>, bool);

const INK: RGBColor = RGBColor(30, 30, 30);
const GRID: RGBColor = RGBColor(225, 225, 225);
const NATIVE: RGBColor = RGBColor(120, 120, 120);
const LEARNED: RGBColor = RGBColor(140, 60, 160);
const THRESHOLD: RGBColor = RGBColor(200, 40, 40);

/// The colour of an object family (and of "all objects" for `None`).
fn family_colour(family: Option<ObjectFamily>) -> RGBColor {
    match family {
        None => RGBColor(95, 95, 95),
        Some(ObjectFamily::Cylinder) => RGBColor(31, 119, 180),
        Some(ObjectFamily::Cube) => RGBColor(230, 120, 10),
        Some(ObjectFamily::Prism) => RGBColor(44, 150, 44),
    }
}

/// Registers DejaVu Sans with plotters, once per process.
fn register_fonts() -> anyhow::Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    anyhow::ensure!(ok, "the embedded DejaVu Sans font does not parse");
    Ok(())
}

fn font(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&INK)
}

fn bold(size: u32) -> TextStyle<'static> {
    (FONT, size, FontStyle::Bold).into_font().color(&INK)
}

/// Writes the three figures into `dir` and returns their paths.
pub fn write_all(result: &StudyResult, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let figures: [(&str, Drawer); 3] = [
        ("learning_curves.png", draw_learning_curves),
        ("histograms.png", draw_histograms),
        ("phase_portraits.png", draw_phase_portraits),
    ];
    let mut paths = Vec::new();
    for (name, draw) in figures {
        let path = dir.join(name);
        write_png(&path, |area| draw(result, area))?;
        paths.push(path);
    }
    Ok(paths)
}

/// Draws a `SIZE` PNG into a temporary file beside `path`, then renames it into place; on
/// failure the temporary file is removed and `path` is left as it was.
fn write_png(path: &Path, draw: impl FnOnce(&Area) -> anyhow::Result<()>) -> anyhow::Result<()> {
    register_fonts()?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("figure.png");
    // The bitmap encoder picks the format from the extension: keep ".png" last.
    let tmp = dir.join(format!(".{name}.{}.tmp.png", std::process::id()));
    let drawn = (|| {
        let root = BitMapBackend::new(&tmp, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
        anyhow::Ok(())
    })();
    let done = drawn.and_then(|()| {
        std::fs::rename(&tmp, path).with_context(|| format!("renaming {}", tmp.display()))
    });
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done.with_context(|| format!("drawing {}", path.display()))
}

/// Trailing means over `window` consecutive values: entry i is the mean of the finite values
/// among `values[i + 1 − window ..= i]`, `None` for i < window − 1 or when none is finite.
pub fn sliding_mean(values: &[f64], window: usize) -> Vec<Option<f64>> {
    let window = window.max(1);
    (0..values.len())
        .map(|i| {
            if i + 1 < window {
                return None;
            }
            let finite: Vec<f64> = values[i + 1 - window..=i]
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .collect();
            (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64)
        })
        .collect()
}

/// The fraction of the finite `scores` in each of `bins` equal bins over [0, 1]; a score of
/// exactly 1 falls in the last bin, scores outside [0, 1] are clamped into the end bins.
pub fn histogram(scores: &[f64], bins: usize) -> Vec<f64> {
    let bins = bins.max(1);
    let mut counts = vec![0u64; bins];
    let mut n = 0u64;
    for &s in scores.iter().filter(|s| s.is_finite()) {
        let b = ((s * bins as f64).floor().max(0.0) as usize).min(bins - 1);
        counts[b] += 1;
        n += 1;
    }
    counts
        .into_iter()
        .map(|c| if n == 0 { 0.0 } else { c as f64 / n as f64 })
        .collect()
}

/// One entry of a legend drawn below the panels.
enum Mark {
    Line(RGBAColor, u32),
    Dashed(RGBAColor),
    Dot(RGBAColor),
    Band(RGBAColor),
    Bar(RGBAColor),
}

/// A centred row of legend entries across `area`.
fn legend_row(area: &Area, entries: &[(Mark, String)]) -> anyhow::Result<()> {
    let (w, h) = area.dim_in_pixel();
    let (sample, gap, spacing) = (34i32, 8i32, 30i32);
    // The largest font, 17 px down to 12, at which the row fits.
    let mut size = 17;
    let (style, widths, total) = loop {
        let style = font(size);
        let mut widths = Vec::with_capacity(entries.len());
        for (_, text) in entries {
            widths.push(area.estimate_text_size(text, &style)?.0 as i32);
        }
        let total: i32 = widths.iter().map(|t| sample + gap + t).sum::<i32>()
            + spacing * (entries.len() as i32 - 1).max(0);
        if total + 8 <= w as i32 || size <= 12 {
            break (style, widths, total);
        }
        size -= 1;
    };
    let mut x = ((w as i32 - total) / 2).max(4);
    let y = h as i32 / 2;
    for ((mark, text), tw) in entries.iter().zip(widths) {
        let (x0, x1) = (x, x + sample);
        match mark {
            Mark::Line(c, width) => {
                area.draw(&PathElement::new(
                    vec![(x0, y), (x1, y)],
                    c.stroke_width(*width),
                ))?;
            }
            Mark::Dashed(c) => {
                for k in 0..3 {
                    let a = x0 + k * 13;
                    area.draw(&PathElement::new(
                        vec![(a, y), (a + 8, y)],
                        c.stroke_width(2),
                    ))?;
                }
            }
            Mark::Dot(c) => {
                for k in 0..3 {
                    area.draw(&Circle::new((x0 + 5 + k * 12, y), 3, c.filled()))?;
                }
            }
            Mark::Band(c) => {
                area.draw(&Rectangle::new([(x0, y - 7), (x1, y + 7)], c.filled()))?;
                area.draw(&PathElement::new(
                    vec![(x0, y), (x1, y)],
                    c.to_rgba().mix(1.0).stroke_width(2),
                ))?;
            }
            Mark::Bar(c) => {
                area.draw(&Rectangle::new(
                    [(x0 + 6, y - 9), (x1 - 6, y + 9)],
                    c.filled(),
                ))?;
            }
        }
        area.draw(&Text::new(
            text.clone(),
            (x1 + gap, y),
            style.pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
        x = x1 + gap + tw + spacing;
    }
    Ok(())
}

/// Splits a figure into a title strip, the panel area and a legend strip.
fn frame<'a>(root: &Area<'a>, title: &str) -> anyhow::Result<(Area<'a>, Area<'a>)> {
    let (top, rest) = root.split_vertically(48);
    top.draw(&Text::new(
        title.to_owned(),
        (SIZE.0 as i32 / 2, 26),
        bold(22).pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    let (panels, legend) = rest.split_vertically(SIZE.1 - 48 - 44);
    Ok((panels, legend))
}

// ---------------------------------------------------------------------------------------------
// Figure 4: learning curves.

fn draw_learning_curves(result: &StudyResult, root: &Area) -> anyhow::Result<()> {
    let trials = &result.learning;
    let title = format!(
        "Grasp score over {} online learning trials (seed {})",
        trials.len(),
        result.settings.seed
    );
    let (panels, legend) = frame(root, &title)?;
    let cells = panels.split_evenly((2, 2));
    let families = [
        None,
        Some(ObjectFamily::Cylinder),
        Some(ObjectFamily::Cube),
        Some(ObjectFamily::Prism),
    ];
    let x_max = (trials.len().max(1)) as f64;
    for (cell, family) in cells.iter().zip(families) {
        // (global 1-based trial number, score) of this panel's trials, in order.
        let points: Vec<(f64, f64)> = trials
            .iter()
            .enumerate()
            .filter(|(_, r)| family.is_none() || r.family == family)
            .map(|(i, r)| ((i + 1) as f64, r.outcome.score))
            .collect();
        let scores: Vec<f64> = points.iter().map(|p| p.1).collect();
        let colour = family_colour(family);
        let name = family.map_or("all objects", |f| f.label());
        let learned_eval = eval_mean(&result.learned.records, family);
        let native_eval = eval_mean(&result.native.records, family);
        let mut chart = ChartBuilder::on(cell)
            .caption(
                format!(
                    "{name}: {} trials, mean score {}",
                    points.len(),
                    fmt_score(mean(&scores))
                ),
                bold(18),
            )
            .margin(10)
            .margin_right(22)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..x_max, 0.0..1.0)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .bold_line_style(GRID)
            .x_desc("trial number")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_desc("grasp score 1 − μ0")
            .axis_desc_style(font(16))
            .label_style(font(14))
            .x_labels(9)
            .y_labels(6)
            .draw()?;
        chart.draw_series(
            points
                .iter()
                .filter(|p| p.1.is_finite())
                .map(|&p| Circle::new(p, 2, colour.mix(0.22).filled())),
        )?;
        for (reference, c) in [(native_eval, NATIVE), (learned_eval, LEARNED)] {
            if let Some(m) = reference {
                chart.draw_series(DashedLineSeries::new(
                    [(0.0, m), (x_max, m)],
                    9,
                    6,
                    c.stroke_width(2),
                ))?;
            }
        }
        let smoothed = |window: usize| -> Vec<(f64, f64)> {
            sliding_mean(&scores, window)
                .into_iter()
                .zip(&points)
                .filter_map(|(m, p)| m.map(|m| (p.0, m)))
                .collect()
        };
        chart.draw_series(LineSeries::new(
            smoothed(SMOOTHING_WINDOW),
            colour.mix(0.75).stroke_width(1),
        ))?;
        let trend = smoothed(TREND_WINDOW);
        if trend.len() >= 2 {
            chart.draw_series(LineSeries::new(trend, INK.stroke_width(3)))?;
        }
    }
    let mut entries = vec![
        (Mark::Dot(NATIVE.mix(0.45)), "one trial".to_owned()),
        (
            Mark::Line(NATIVE.to_rgba(), 1),
            format!("mean of {SMOOTHING_WINDOW} trials (colour: family)"),
        ),
    ];
    if trials.len() > TREND_WINDOW {
        entries.push((
            Mark::Line(INK.to_rgba(), 3),
            format!("mean of {TREND_WINDOW} trials"),
        ));
    }
    entries.push((
        Mark::Dashed(NATIVE.to_rgba()),
        "native, evaluation mean".to_owned(),
    ));
    entries.push((
        Mark::Dashed(LEARNED.to_rgba()),
        "learned, evaluation mean".to_owned(),
    ));
    legend_row(&legend, &entries)
}

fn mean(values: &[f64]) -> Option<f64> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64)
}

fn fmt_score(m: Option<f64>) -> String {
    m.map_or_else(|| "–".to_owned(), |m| format!("{m:.2}"))
}

/// The mean score of `records` (of `family`, or all).
fn eval_mean(records: &[TrialRecord], family: Option<ObjectFamily>) -> Option<f64> {
    let scores: Vec<f64> = records
        .iter()
        .filter(|r| family.is_none() || r.family == family)
        .map(|r| r.outcome.score)
        .collect();
    mean(&scores)
}

// ---------------------------------------------------------------------------------------------
// Figure 5: score histograms.

fn draw_histograms(result: &StudyResult, root: &Area) -> anyhow::Result<()> {
    let n = result.native.records.len();
    let title = format!(
        "Grasp score distributions on the same {n} evaluation objects (seed {})",
        result.settings.seed + 1
    );
    let (panels, legend) = frame(root, &title)?;
    let scores =
        |records: &[TrialRecord]| -> Vec<f64> { records.iter().map(|r| r.outcome.score).collect() };
    let sets = [
        ("native controllers", scores(&result.native.records), NATIVE),
        ("learned policy", scores(&result.learned.records), LEARNED),
    ];
    let hists: Vec<Vec<f64>> = sets
        .iter()
        .map(|(_, s, _)| histogram(s, HISTOGRAM_BINS))
        .collect();
    let peak = hists.iter().flatten().copied().fold(0.0, f64::max);
    let y_max = ((peak / 0.05).ceil() * 0.05 + 0.02).clamp(0.05, 1.0);
    let cells = panels.split_evenly((1, 2));
    for ((cell, (name, s, colour)), hist) in cells.iter().zip(&sets).zip(&hists) {
        let summary = ScoreSummary::of(s);
        let mut chart = ChartBuilder::on(cell)
            .caption(
                format!(
                    "{name}: {:.1}% above 0.8, mean {:.2}",
                    100.0 * summary.frac_above,
                    summary.mean_score
                ),
                bold(19),
            )
            .margin(14)
            .margin_right(24)
            .x_label_area_size(46)
            .y_label_area_size(62)
            .build_cartesian_2d(0.0..1.0, 0.0..y_max)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .bold_line_style(GRID)
            .disable_x_mesh()
            .x_desc("grasp score 1 − μ0")
            .y_desc("fraction of trials")
            .axis_desc_style(font(16))
            .label_style(font(14))
            .x_labels(11)
            .y_labels(8)
            .y_label_formatter(&|v| format!("{v:.2}"))
            .draw()?;
        let width = 1.0 / HISTOGRAM_BINS as f64;
        chart.draw_series(hist.iter().enumerate().map(|(b, &f)| {
            let x0 = b as f64 * width;
            Rectangle::new(
                [(x0 + 0.002, 0.0), (x0 + width - 0.002, f)],
                colour.filled(),
            )
        }))?;
        chart.draw_series(DashedLineSeries::new(
            [(0.8, 0.0), (0.8, y_max)],
            9,
            6,
            THRESHOLD.stroke_width(2),
        ))?;
        let (lo, hi) = summary.frac_above_ci;
        chart.draw_series(std::iter::once(Text::new(
            format!(
                "{} trials; above 0.8: 95% Wilson interval [{:.1}, {:.1}]%",
                summary.trials,
                100.0 * lo,
                100.0 * hi
            ),
            (0.03, y_max * 0.96),
            font(15),
        )))?;
    }
    legend_row(
        &legend,
        &[
            (
                Mark::Bar(NATIVE.to_rgba()),
                "native: one random controller to convergence".to_owned(),
            ),
            (
                Mark::Bar(LEARNED.to_rgba()),
                "learned: greedy switching policy".to_owned(),
            ),
            (Mark::Dashed(THRESHOLD.to_rgba()), "score 0.8".to_owned()),
        ],
    )
}

// ---------------------------------------------------------------------------------------------
// Figure 1: phase portraits.

/// The (ε, ε̇) observations of a model-building trial, up to and including its first converged
/// probe, finite pairs only, and whether it converged.
fn trajectory(record: &TrialRecord) -> (Vec<(f64, f64)>, bool) {
    let mut out = Vec::new();
    for step in &record.steps {
        let o = &step.observation;
        if o.epsilon.is_finite() && o.epsilon_dot.is_finite() {
            out.push((o.epsilon, o.epsilon_dot));
        }
        if o.converged {
            return (out, true);
        }
    }
    (out, false)
}

/// The controller a model-building trial ran (its first probe's contact set).
fn controller_of(record: &TrialRecord) -> Option<ContactSet> {
    record.steps.first().map(|s| s.observation.contact_set)
}

/// The family seen most often with a model (ties to the first in label order).
fn dominant_family(model: &Model) -> Option<ObjectFamily> {
    model
        .labels
        .iter()
        .filter_map(|(l, n)| ObjectFamily::from_label(l).map(|f| (f, *n)))
        .fold(None::<(ObjectFamily, u32)>, |best, x| match best {
            Some(b) if b.1 >= x.1 => Some(b),
            _ => Some(x),
        })
        .map(|(f, _)| f)
}

/// A model's line and its ±σ band over the ε range of its data.
struct ModelLine {
    family: Option<ObjectFamily>,
    support: u32,
    line: [(f64, f64); 2],
    band: Vec<(f64, f64)>,
}

impl ModelLine {
    fn of(model: &Model) -> Option<ModelLine> {
        let (lo, hi) = (model.stats.epsilon_min, model.stats.epsilon_max);
        let sigma = model.theta.sigma2.max(0.0).sqrt();
        let finite = [lo, hi, sigma, model.theta.k, model.theta.epsilon0]
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            return None;
        }
        let (a, b) = (model.theta.predict(lo), model.theta.predict(hi));
        Some(ModelLine {
            family: dominant_family(model),
            support: model.support,
            line: [(lo, a), (hi, b)],
            band: vec![
                (lo, a + sigma),
                (hi, b + sigma),
                (hi, b - sigma),
                (lo, a - sigma),
            ],
        })
    }
}

fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let span = (hi - lo).max(1e-3);
    (lo - frac * span, hi + frac * span)
}

fn draw_phase_portraits(result: &StudyResult, root: &Area) -> anyhow::Result<()> {
    let title = format!(
        "Models of each controller's dynamics in the (ε, Δε) plane: {} models from {} segments",
        result.models.models.len(),
        result.models.counts.segments
    );
    let (panels, legend) = frame(root, &title)?;
    let cells = panels.split_evenly((2, 2));
    for (cell, controller) in cells.iter().zip(ContactSet::ALL) {
        let models: Vec<&Model> = result
            .models
            .models
            .iter()
            .filter(|m| m.controller == controller)
            .collect();
        let lines: Vec<ModelLine> = models.iter().filter_map(|m| ModelLine::of(m)).collect();
        let segments: u32 = models.iter().map(|m| m.support).sum();
        // Per family, the first trials of this controller whose segment converged (the data
        // the models were fitted from), topped up with unconverged ones when too few did.
        let mut trajectories: Vec<Trajectory> = Vec::new();
        for family in ObjectFamily::ALL {
            let candidates: Vec<(Vec<(f64, f64)>, bool)> = result
                .model_records
                .iter()
                .filter(|r| r.family == Some(family) && controller_of(r) == Some(controller))
                .map(trajectory)
                .filter(|(t, _)| t.len() >= 2)
                .collect();
            let converged = candidates.iter().filter(|c| c.1);
            let unconverged = candidates.iter().filter(|c| !c.1);
            trajectories.extend(
                converged
                    .chain(unconverged)
                    .take(TRAJECTORIES_PER_FAMILY)
                    .map(|(t, c)| (Some(family), t.clone(), *c)),
            );
        }
        let xs = lines.iter().flat_map(|l| [l.line[0].0, l.line[1].0]).chain(
            trajectories
                .iter()
                .flat_map(|(_, t, _)| t.iter().map(|p| p.0)),
        );
        let (x_lo, x_hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        let ys = lines
            .iter()
            .flat_map(|l| l.band.iter().map(|p| p.1))
            .chain(
                trajectories
                    .iter()
                    .flat_map(|(_, t, _)| t.iter().map(|p| p.1)),
            )
            .chain([0.0]);
        let (y_lo, y_hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        // ε ≥ 0: the axis starts at ε = 0 (less a margin).
        let (x_lo, x_hi) = padded(x_lo.min(0.0), x_hi, 0.04);
        let (y_lo, y_hi) = padded(y_lo, y_hi, 0.06);
        let mut chart = ChartBuilder::on(cell)
            .caption(
                format!(
                    "π_{controller}: {} models from {segments} segments",
                    models.len()
                ),
                bold(18),
            )
            .margin(10)
            .margin_right(22)
            .x_label_area_size(44)
            .y_label_area_size(66)
            .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .bold_line_style(GRID)
            .x_desc("ε (squared wrench residual)")
            .y_desc("Δε (change of ε per probe)")
            .axis_desc_style(font(16))
            .label_style(font(14))
            .x_labels(8)
            .y_labels(7)
            .x_label_formatter(&|v| trim(*v))
            .y_label_formatter(&|v| trim(*v))
            .draw()?;
        chart.draw_series(LineSeries::new(
            [(x_lo, 0.0), (x_hi, 0.0)],
            NATIVE.stroke_width(1),
        ))?;
        for l in &lines {
            let c = family_colour(l.family);
            chart.draw_series(std::iter::once(Polygon::new(l.band.clone(), c.mix(0.12))))?;
        }
        for l in &lines {
            let c = family_colour(l.family);
            let width = 1 + l.support.min(30) / 10;
            chart.draw_series(LineSeries::new(l.line, c.stroke_width(width)))?;
        }
        for (family, t, converged) in &trajectories {
            let c = family_colour(*family);
            chart.draw_series(LineSeries::new(
                t.iter().copied(),
                c.mix(0.55).stroke_width(1),
            ))?;
            chart.draw_series(
                t.iter()
                    .map(|&p| Circle::new(p, 3, ShapeStyle::from(c.mix(0.8)).stroke_width(1))),
            )?;
            if let Some(&last) = t.last().filter(|_| *converged) {
                chart.draw_series(std::iter::once(Circle::new(last, 4, c.filled())))?;
            }
        }
    }
    let mut entries: Vec<(Mark, String)> = ObjectFamily::ALL
        .into_iter()
        .map(|f| {
            (
                Mark::Band(family_colour(Some(f)).mix(0.25)),
                f.label().to_owned(),
            )
        })
        .collect();
    entries.push((
        Mark::Line(INK.to_rgba(), 2),
        "model: Δε = −K(ε − ε0) ± σ over its ε range (width: support)".to_owned(),
    ));
    entries.push((
        Mark::Dot(INK.mix(0.8)),
        "model trial, a point per probe (● converged)".to_owned(),
    ));
    legend_row(&legend, &entries)
}

/// A tick label without trailing zeros.
fn trim(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sliding_mean_is_trailing_and_skips_nan() {
        let m = sliding_mean(&[1.0, 2.0, 3.0, f64::NAN, 5.0], 2);
        assert_eq!(m[0], None);
        assert!((m[1].unwrap() - 1.5).abs() < 1e-12);
        assert!((m[2].unwrap() - 2.5).abs() < 1e-12);
        assert!((m[3].unwrap() - 3.0).abs() < 1e-12);
        assert!((m[4].unwrap() - 5.0).abs() < 1e-12);
        assert_eq!(sliding_mean(&[1.0], 10), vec![None]);
    }

    #[test]
    fn histogram_puts_one_in_the_last_bin_and_sums_to_one() {
        let h = histogram(&[0.0, 0.04, 0.05, 0.81, 1.0, f64::NAN], 20);
        assert_eq!(h.len(), 20);
        assert!((h[0] - 0.4).abs() < 1e-12);
        assert!((h[1] - 0.2).abs() < 1e-12);
        assert!((h[16] - 0.2).abs() < 1e-12);
        assert!((h[19] - 0.2).abs() < 1e-12);
        assert!((h.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(histogram(&[], 20).iter().all(|f| f.abs() < 1e-12));
    }

    #[test]
    fn trim_drops_trailing_zeros() {
        assert_eq!(trim(0.5), "0.5");
        assert_eq!(trim(2.0), "2");
        assert_eq!(trim(-0.0001), "0");
        assert_eq!(trim(-0.125), "-0.125");
    }
}
