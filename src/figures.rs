//! The figures of `graspbag experiment` (docs/design.md §7), drawn: `learning_curves.png`
//! (the paper's figure 4), `histograms.png` (figure 5), `phase_portraits.png` and
//! `transition_graphs.png` (figure 1, left and right), and `categories.png` (the haptic
//! categories of the paper's §6).
//! What each shows — every point, bin, line and axis range — is shaped by [`learn::figures`];
//! this module only draws it (layout, colours, fonts, pixels).
//!
//! Colours: an object family's colour marks its panel, points and model lines (grey for all
//! objects); model lines are wider the more segments support them.
//!
//! The figures write ε̇ as Δε (it is the change of ε per probe, docs/design.md §3): the glyph renderer
//! places no combining marks, so a dot above would land beside the ε.
//!
//! Text is drawn by plotters' `ab_glyph` backend with DejaVu Sans embedded in the binary (the
//! `dejavu` crate), so drawing needs no system fonts and no fontconfig. Each PNG is drawn in memory
//! and written by [`learn::write_atomic`], the outputs' one atomic writer.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::Context;
use grasp::trial::ObjectFamily;
use image::codecs::png::PngEncoder;
use image::{ColorType, ImageEncoder};
use learn::figures::{
    LearningCurves, PhasePortrait, SMOOTHING_WINDOW, ScoreHistogram, ScoreHistograms, TREND_WINDOW,
    TransitionGraph,
};
use learn::model::Regressor;
use learn::study::{Categories, StudyResult};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Width and height of every figure, pixels.
pub const SIZE: (u32, u32) = (1200, 800);

/// The family registered with plotters for the embedded font.
const FONT: &str = "sans-serif";

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Draws one figure of the study onto the whole image.
type Drawer = fn(&StudyResult, &Area) -> anyhow::Result<()>;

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
    let figures: [(&str, Drawer); 5] = [
        ("learning_curves.png", draw_learning_curves),
        ("histograms.png", draw_histograms),
        ("phase_portraits.png", draw_phase_portraits),
        ("transition_graphs.png", draw_transition_graphs),
        ("categories.png", draw_categories),
    ];
    let mut paths = Vec::new();
    for (name, draw) in figures {
        let path = dir.join(name);
        write_png(&path, |area| draw(result, area))?;
        paths.push(path);
    }
    Ok(paths)
}

/// Draws a `SIZE` PNG in memory and writes it with [`learn::write_atomic`] (a temporary file
/// beside `path`, renamed into place; on failure `path` is left as it was).
fn write_png(path: &Path, draw: impl FnOnce(&Area) -> anyhow::Result<()>) -> anyhow::Result<()> {
    register_fonts()?;
    let (width, height) = SIZE;
    let mut rgb = vec![0u8; 3 * width as usize * height as usize];
    let png = (|| {
        {
            let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
            root.fill(&WHITE)?;
            draw(&root)?;
            root.present()?;
        }
        // What plotters' file target does on `present`: image's PNG encoder, default settings.
        let mut png = Vec::new();
        PngEncoder::new(&mut png).write_image(&rgb, width, height, ColorType::Rgb8)?;
        anyhow::Ok(png)
    })()
    .with_context(|| format!("drawing {}", path.display()))?;
    learn::write_atomic(path, &png)?;
    Ok(())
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
    let curves: LearningCurves = learn::figures::learning_curves(result);
    let title = format!(
        "Grasp score over {} online learning trials (seed {})",
        curves.trials, result.settings.seed
    );
    let (panels, legend) = frame(root, &title)?;
    let cells = panels.split_evenly((2, 2));
    let x_max = curves.x_max;
    for (cell, curve) in cells.iter().zip(&curves.panels) {
        let colour = family_colour(curve.family);
        let name = curve.family.map_or("all objects", |f| f.label());
        let mut chart = ChartBuilder::on(cell)
            .caption(
                format!(
                    "{name}: {} trials, mean score {}",
                    curve.points.len(),
                    fmt_score(curve.mean)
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
            curve
                .points
                .iter()
                .filter(|p| p.1.is_finite())
                .map(|&p| Circle::new(p, 2, colour.mix(0.22).filled())),
        )?;
        for (reference, c) in [(curve.native_eval, NATIVE), (curve.learned_eval, LEARNED)] {
            if let Some(m) = reference {
                chart.draw_series(DashedLineSeries::new(
                    [(0.0, m), (x_max, m)],
                    9,
                    6,
                    c.stroke_width(2),
                ))?;
            }
        }
        chart.draw_series(LineSeries::new(
            curve.smoothed.iter().copied(),
            colour.mix(0.75).stroke_width(1),
        ))?;
        if curve.trend.len() >= 2 {
            chart.draw_series(LineSeries::new(
                curve.trend.iter().copied(),
                INK.stroke_width(3),
            ))?;
        }
    }
    let mut entries = vec![
        (Mark::Dot(NATIVE.mix(0.45)), "one trial".to_owned()),
        (
            Mark::Line(NATIVE.to_rgba(), 1),
            format!("mean of {SMOOTHING_WINDOW} trials (colour: family)"),
        ),
    ];
    if curves.trials > TREND_WINDOW {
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

fn fmt_score(m: Option<f64>) -> String {
    m.map_or_else(|| "–".to_owned(), |m| format!("{m:.2}"))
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
    let histograms: ScoreHistograms = learn::figures::score_histograms(result);
    let y_max = histograms.y_max;
    let sets: [(&str, &ScoreHistogram, RGBColor); 2] = [
        ("native controllers", &histograms.native, NATIVE),
        ("learned policy", &histograms.learned, LEARNED),
    ];
    let cells = panels.split_evenly((1, 2));
    for (cell, (name, hist, colour)) in cells.iter().zip(sets) {
        let summary = &hist.summary;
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
        chart.draw_series(hist.bins().map(|(lo, hi, f)| {
            Rectangle::new([(lo + 0.002, 0.0), (hi - 0.002, f)], colour.filled())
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

fn draw_phase_portraits(result: &StudyResult, root: &Area) -> anyhow::Result<()> {
    let title = format!(
        "Models of each controller's dynamics in the (ε, Δε) plane: {} models from {} segments",
        result.models.models.len(),
        result.models.counts.segments
    );
    let (panels, legend) = frame(root, &title)?;
    let cells = panels.split_evenly((2, 2));
    let portraits: Vec<PhasePortrait> = learn::figures::phase_portraits(result);
    for (cell, p) in cells.iter().zip(&portraits) {
        let ((x_lo, x_hi), (y_lo, y_hi)) = (p.x_range, p.y_range);
        let mut chart = ChartBuilder::on(cell)
            .caption(
                format!(
                    "π_{}: {} models from {} segments",
                    p.controller, p.models, p.segments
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
        for l in &p.lines {
            let c = family_colour(l.family);
            chart.draw_series(std::iter::once(Polygon::new(l.band.to_vec(), c.mix(0.12))))?;
        }
        for l in &p.lines {
            let c = family_colour(l.family);
            let width = 1 + l.support.min(30) / 10;
            chart.draw_series(LineSeries::new(l.line, c.stroke_width(width)))?;
        }
        for t in &p.trajectories {
            let c = family_colour(Some(t.family));
            chart.draw_series(LineSeries::new(
                t.points.iter().copied(),
                c.mix(0.55).stroke_width(1),
            ))?;
            chart.draw_series(
                t.points
                    .iter()
                    .map(|&p| Circle::new(p, 3, ShapeStyle::from(c.mix(0.8)).stroke_width(1))),
            )?;
            if let Some(&last) = t.points.last().filter(|_| t.converged) {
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
    let regressor = match result.models.settings.fit.regressor {
        Regressor::Current => "ε",
        Regressor::Previous => "ε before the probe",
        Regressor::Midpoint => "mean ε of the probe and the one before",
    };
    entries.push((
        Mark::Line(INK.to_rgba(), 2),
        format!("model: Δε = −K(x − ε0) ± σ, x = {regressor} (width: support)"),
    ));
    entries.push((
        Mark::Dot(INK.mix(0.8)),
        "model trial, a point per probe (● converged)".to_owned(),
    ));
    legend_row(&legend, &entries)
}

// ---------------------------------------------------------------------------------------------
// Figure 1, right: transition graphs between membership patterns.

fn draw_transition_graphs(result: &StudyResult, root: &Area) -> anyhow::Result<()> {
    let graphs: Vec<TransitionGraph> = learn::figures::transition_graphs(result);
    let title = format!(
        "Changes of the membership pattern q under the learned policy ({} evaluation trials)",
        result.learned.records.len()
    );
    let (panels, legend) = frame(root, &title)?;
    let cells = panels.split_evenly((2, 2));
    for (cell, g) in cells.iter().zip(&graphs) {
        let caption = format!(
            "π_{}: {} of {} patterns, {} changes of q",
            g.controller,
            g.nodes.len(),
            g.patterns,
            g.transitions
        );
        // One scale on both axes, so that the circle of patterns is round.
        let (w, h) = cell.dim_in_pixel();
        let aspect = f64::from(w) / f64::from(h.saturating_sub(40).max(1));
        let mut chart = ChartBuilder::on(cell)
            .caption(caption, bold(18))
            .margin(10)
            .build_cartesian_2d(-1.2 * aspect..1.2 * aspect, -1.2..1.2)?;
        let most = g.edges.iter().map(|e| e.2).max().unwrap_or(1) as f64;
        for &(a, b, count) in &g.edges {
            let ((x0, y0), (x1, y1)) = (g.nodes[a].position, g.nodes[b].position);
            // Offset to the right of the direction of travel, so that a→b and b→a both show.
            let (dx, dy) = (x1 - x0, y1 - y0);
            let len = dx.hypot(dy).max(1e-9);
            let (ox, oy) = (0.035 * dy / len, -0.035 * dx / len);
            let width = 1 + (9.0 * count as f64 / most).round() as u32;
            let colour = LEARNED.mix(0.35 + 0.5 * count as f64 / most);
            chart.draw_series(LineSeries::new(
                [(x0 + ox, y0 + oy), (x1 + ox, y1 + oy)],
                colour.stroke_width(width),
            ))?;
            // The head: a dot three quarters of the way.
            let head = (x0 + ox + 0.75 * dx, y0 + oy + 0.75 * dy);
            chart.draw_series(std::iter::once(Circle::new(
                head,
                2 + width as i32 / 2,
                colour.filled(),
            )))?;
        }
        let busiest = g.nodes.iter().map(|n| n.visits).max().unwrap_or(1) as f64;
        for n in &g.nodes {
            let text = cell.estimate_text_size(&n.name, &bold(12))?.0 as i32;
            let radius = (text / 2 + 4).max(10) + (6.0 * (n.visits as f64 / busiest).sqrt()) as i32;
            chart.draw_series(std::iter::once(Circle::new(
                n.position,
                radius,
                WHITE.filled(),
            )))?;
            chart.draw_series(std::iter::once(Circle::new(
                n.position,
                radius,
                INK.stroke_width(2),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                n.name.clone(),
                n.position,
                bold(12).pos(Pos::new(HPos::Center, VPos::Center)),
            )))?;
        }
    }
    legend_row(
        &legend,
        &[
            (
                Mark::Dot(INK.to_rgba()),
                "q: the models of π_c with posterior ≥ 0.1 (A = most supported; size: entries)"
                    .to_owned(),
            ),
            (
                Mark::Line(LEARNED.to_rgba(), 4),
                "change of q, ● towards the new q (width: count)".to_owned(),
            ),
        ],
    )
}

// ---------------------------------------------------------------------------------------------
// Haptic categories.

fn draw_categories(result: &StudyResult, root: &Area) -> anyhow::Result<()> {
    let estimator = result.settings.learn.estimator;
    let reports: Vec<(&str, RGBColor, Categories)> = [
        ("learned", LEARNED, &result.learned),
        ("native", NATIVE, &result.native),
    ]
    .into_iter()
    .map(|(name, colour, e)| {
        (
            name,
            colour,
            Categories::of(&result.models, estimator, &e.records),
        )
    })
    .collect();
    let title = format!(
        "Haptic categories: the object family named from the models its grasps visit ({} evaluation objects)",
        result.learned.records.len()
    );
    let (panels, legend) = frame(root, &title)?;
    let (left, right) = panels.split_horizontally(SIZE.0 * 11 / 20);
    let mut chart = ChartBuilder::on(&left)
        .caption("accuracy from k pooled grasps of one family", bold(18))
        .margin(14)
        .margin_right(24)
        .x_label_area_size(46)
        .y_label_area_size(62)
        .build_cartesian_2d(0.5..5.5, 0.0..1.0)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .bold_line_style(GRID)
        .x_desc("grasps pooled (k)")
        .y_desc("fraction named correctly")
        .axis_desc_style(font(16))
        .label_style(font(14))
        .x_labels(6)
        .y_labels(11)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.1}"))
        .draw()?;
    let mut confusion = None;
    for (name, colour, c) in &reports {
        let Categories::Report(report) = c else {
            continue;
        };
        let points: Vec<(f64, f64, (f64, f64))> = report
            .pooled
            .iter()
            .filter(|p| p.groups > 0)
            .map(|p| (p.k as f64, p.accuracy, p.accuracy_ci))
            .collect();
        chart.draw_series(LineSeries::new(
            points.iter().map(|p| (p.0, p.1)),
            colour.stroke_width(3),
        ))?;
        for &(k, _, (lo, hi)) in &points {
            let style = colour.stroke_width(2);
            chart.draw_series(LineSeries::new([(k, lo), (k, hi)], style))?;
            for y in [lo, hi] {
                chart.draw_series(LineSeries::new([(k - 0.06, y), (k + 0.06, y)], style))?;
            }
        }
        chart.draw_series(
            points
                .iter()
                .map(|&(k, a, _)| Circle::new((k, a), 5, colour.filled())),
        )?;
        if *name == "learned" {
            chart.draw_series(DashedLineSeries::new(
                report
                    .pooled
                    .iter()
                    .filter(|p| p.groups > 0)
                    .map(|p| (p.k as f64, p.chance)),
                9,
                6,
                THRESHOLD.stroke_width(2),
            ))?;
            confusion = report
                .pooled
                .first()
                .map(|p| (report.labels.clone(), p.clone()));
        }
    }
    if let Some((labels, one)) = confusion {
        let n = labels.len();
        let mut chart = ChartBuilder::on(&right)
            .caption(
                "learned, one grasp: named (columns) for true (rows)",
                bold(18),
            )
            .margin(14)
            .margin_right(24)
            .x_label_area_size(40)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..n as f64, 0.0..n as f64)?;
        let label_at = |v: f64| {
            let i = v.floor() as usize;
            if (v - i as f64 - 0.5).abs() < 1e-6 && i < n {
                labels[i].clone()
            } else {
                String::new()
            }
        };
        let row_label_at = |v: f64| {
            let i = v.floor() as usize;
            if (v - i as f64 - 0.5).abs() < 1e-6 && i < n {
                labels[n - 1 - i].clone()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .label_style(font(15))
            .x_labels(2 * n + 1)
            .y_labels(2 * n + 1)
            .x_label_formatter(&|v| label_at(*v))
            .y_label_formatter(&|v| row_label_at(*v))
            .draw()?;
        for (r, truth) in labels.iter().enumerate() {
            let row = &one.confusion[truth];
            let total = row.values().sum::<u64>().max(1) as f64;
            for (c, named) in labels.iter().enumerate() {
                let count = row[named];
                let share = count as f64 / total;
                let (x, y) = (c as f64, (n - 1 - r) as f64);
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x + 0.02, y + 0.02), (x + 0.98, y + 0.98)],
                    LEARNED.mix(0.08 + 0.8 * share).filled(),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    format!("{count} ({:.0}%)", 100.0 * share),
                    (x + 0.5, y + 0.5),
                    bold(17).pos(Pos::new(HPos::Center, VPos::Center)),
                )))?;
            }
        }
    }
    legend_row(
        &legend,
        &[
            (
                Mark::Line(LEARNED.to_rgba(), 3),
                "learned policy's grasps (95% Wilson interval)".to_owned(),
            ),
            (
                Mark::Line(NATIVE.to_rgba(), 3),
                "native controllers' grasps".to_owned(),
            ),
            (
                Mark::Dashed(THRESHOLD.to_rgba()),
                "chance: always the most frequent family".to_owned(),
            ),
        ],
    )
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
    fn trim_drops_trailing_zeros() {
        assert_eq!(trim(0.5), "0.5");
        assert_eq!(trim(2.0), "2");
        assert_eq!(trim(-0.0001), "0");
        assert_eq!(trim(-0.125), "-0.125");
    }
}
