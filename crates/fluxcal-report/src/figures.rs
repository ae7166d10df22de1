//! The figures: each drawn once per backend, so the SVG and the PNG show the same thing.

use crate::decimate::{
    MAX_DRAWN_POINTS, finite_min_max, min_max_indices, padded_range, rms_and_max_abs,
    scatter_indices,
};
use crate::error::{ReportError, Result};
use crate::input::{GradientSeries, PairSeries, ProbeSeries, ReportInput, TemperatureResiduals};
use crate::text::CleanText;
use image::ImageEncoder;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;
use std::path::Path;

/// Pixel size of every figure (the SVG uses the same user units).
const FIGURE_SIZE: (u32, u32) = (1000, 600);
const FONT: &str = "sans-serif";

// Okabe–Ito colours: distinguishable with the common colour-vision deficiencies.
const BEFORE_COLOUR: RGBColor = RGBColor(213, 94, 0);
const AFTER_COLOUR: RGBColor = RGBColor(0, 114, 178);
const PAIR_COLOURS: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

/// One figure as written: file names relative to the report folder, and its caption.
#[derive(Debug, Clone)]
pub(crate) struct FigureFiles {
    pub heading: String,
    pub caption: String,
    pub svg: String,
    pub png: String,
}

/// A figure that can be drawn on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Draws and writes every figure of the report, in the order the index shows them.
pub(crate) fn write_all(dir: &Path, input: &ReportInput) -> Result<Vec<FigureFiles>> {
    let mut figures = Vec::new();
    for (i, probe) in input.probes.iter().enumerate() {
        let stem = format!("probe{}-{}", i + 1, slug(&probe.name));
        let name = display_name(&probe.name, "probe", i);
        let against = if times(&probe.time_s, probe.before_error_nt.len()).is_some() {
            "time (s from the session's first vector sample; a plateau's mean time in plateau mode)"
        } else {
            "fitted row number"
        };
        figures.push(write_figure(
            dir,
            &format!("{stem}-error-vs-time"),
            &ErrorVsTime { probe, name: &name },
            format!("{name}: total-field error before and after calibration"),
            format!(
                "Total-field error of {name} against {against}: |Bm| − B0 before calibration \
                 (top) and |Bt| − B0 after calibration (bottom), each panel on its own scale, nT."
            ),
        )?);
        figures.push(write_figure(
            dir,
            &format!("{stem}-residual-vs-attitude"),
            &ResidualVsAttitude { probe, name: &name },
            format!("{name}: residual against attitude"),
            format!(
                "Residual |Bt| − B0 of {name} after calibration against the direction of the \
                 corrected field in the probe frame: azimuth (left) and elevation (right). A pattern \
                 here is error the model did not capture."
            ),
        )?);
    }
    for (i, probe) in input.temperature_residuals.iter().enumerate() {
        let name = display_name(&probe.name, "probe", i);
        figures.push(write_figure(
            dir,
            &format!("probe{}-{}-residual-vs-temperature", i + 1, slug(&probe.name)),
            &ResidualVsTemperature { probe, name: &name },
            format!("{name}: residual against temperature"),
            format!(
                "Residual |Bt| − B0 of {name} at each fitted row against the probe's temperature \
                 there (°C), nT: after the nine-parameter fit and after the thermal fit of the same \
                 rows on a common scale (top), and after the thermal fit on its own scale (bottom). \
                 A nine-parameter residual that follows the temperature is what the temperature \
                 terms remove; the thermal residual should be a flat cloud."
            ),
        )?);
    }
    if !input.inter_probe.is_empty() {
        figures.push(write_figure(
            dir,
            "inter-probe-differences",
            &InterProbe {
                pairs: &input.inter_probe,
            },
            "Inter-probe differences".to_string(),
            "Difference |B_i − B_ref| between each calibrated probe and the reference probe at each \
             static plateau, against time (s from the session's first vector sample), before \
             alignment (top) and after alignment (bottom), each panel on its own scale, nT."
                .to_string(),
        )?);
    }
    if !input.gradients.is_empty() {
        figures.push(write_figure(
            dir,
            "gradient-along-the-bar",
            &AlongBar {
                gradients: &input.gradients,
            },
            "Gradient along the bar".to_string(),
            "Magnitude of the gradient between consecutive probes, |B_(i+1) − B_i| / L, at each \
             static plateau against time (s from the session's first vector sample): from the raw \
             readings (top) and from the calibrated and aligned readings (bottom), each panel on \
             its own scale, nT/m. In a uniform calibration field the true gradient is near zero, \
             so the bottom panel shows what calibration leaves of the probes' differences."
                .to_string(),
        )?);
    }
    Ok(figures)
}

fn write_figure(
    dir: &Path,
    stem: &str,
    figure: &impl Figure,
    heading: String,
    caption: String,
) -> Result<FigureFiles> {
    let svg = format!("{stem}.svg");
    let png = format!("{stem}.png");
    write_svg(&dir.join(&svg), figure)?;
    write_png(&dir.join(&png), figure)?;
    Ok(FigureFiles {
        heading,
        caption,
        svg,
        png,
    })
}

fn write_svg(path: &Path, figure: &impl Figure) -> Result<()> {
    let draw_error = |e: &dyn std::fmt::Display| ReportError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, FIGURE_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_error(&e))?;
        figure.draw(&root).map_err(|e| draw_error(&e))?;
        root.present().map_err(|e| draw_error(&e))?;
    }
    write_file(path, text.as_bytes())
}

fn write_png(path: &Path, figure: &impl Figure) -> Result<()> {
    let draw_error = |e: &dyn std::fmt::Display| ReportError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let (w, h) = FIGURE_SIZE;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        // plotters' own text drawing ignores each glyph's left bearing ("nT" comes out "n T").
        let root =
            CleanText::new(BitMapBackend::with_buffer(&mut rgb, FIGURE_SIZE)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_error(&e))?;
        figure.draw(&root).map_err(|e| draw_error(&e))?;
        root.present().map_err(|e| draw_error(&e))?;
    }
    // Encoding in memory keeps file-system errors as io::Error, named by `write_file`.
    let mut encoded = Vec::new();
    image::codecs::png::PngEncoder::new(&mut encoded)
        .write_image(&rgb, w, h, image::ColorType::Rgb8)
        .map_err(|e| draw_error(&e))?;
    write_file(path, &encoded)
}

pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Total-field error before (top) and after (bottom) calibration against time (or row number).
struct ErrorVsTime<'a> {
    probe: &'a ProbeSeries,
    name: &'a str,
}

impl Figure for ErrorVsTime<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let body = root.titled(
            &format!(
                "{}: total-field error before and after calibration",
                self.name
            ),
            (FONT, 24),
        )?;
        let panels = body.split_evenly((2, 1));
        let before = &self.probe.before_error_nt;
        let after = &self.probe.after_error_nt;
        let before = [Line {
            legend: stats_legend("before", before, "nT"),
            values: before,
            x: times(&self.probe.time_s, before.len()),
            colour: BEFORE_COLOUR,
        }];
        let after = [Line {
            legend: stats_legend("after", after, "nT"),
            values: after,
            x: times(&self.probe.time_s, after.len()),
            colour: AFTER_COLOUR,
        }];
        // Both panels share the x range so the same sample sits at the same place.
        let (x_range, x_desc) = x_axis(before.iter().chain(&after), "fitted row number");
        line_panel(
            &panels[0],
            "before calibration",
            x_desc,
            "|Bm| − B0 (nT)",
            x_range.clone(),
            &before,
        )?;
        line_panel(
            &panels[1],
            "after calibration",
            x_desc,
            "|Bt| − B0 (nT)",
            x_range,
            &after,
        )
    }
}

/// Residual after calibration against azimuth (left) and elevation (right) of the field.
struct ResidualVsAttitude<'a> {
    probe: &'a ProbeSeries,
    name: &'a str,
}

impl Figure for ResidualVsAttitude<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let body = root.titled(
            &format!("{}: residual after calibration against attitude", self.name),
            (FONT, 24),
        )?;
        let panels = body.split_evenly((1, 2));
        let residual = &self.probe.after_error_nt;
        // Decimate on the residual so the largest residuals stay in the scatter.
        let kept = scatter_indices(residual, MAX_DRAWN_POINTS);
        let y_range = padded_range(kept.iter().map(|&i| residual[i]));
        scatter_panel(
            &panels[0],
            "against azimuth",
            "field azimuth in probe frame (°)",
            angle_range(
                &self.probe.direction_azimuth_deg,
                &[(-180.0, 180.0), (0.0, 360.0)],
            ),
            y_range.clone(),
            points_against(&self.probe.direction_azimuth_deg, residual, &kept),
        )?;
        scatter_panel(
            &panels[1],
            "against elevation",
            "field elevation in probe frame (°)",
            angle_range(&self.probe.direction_elevation_deg, &[(-90.0, 90.0)]),
            y_range,
            points_against(&self.probe.direction_elevation_deg, residual, &kept),
        )
    }
}

/// Residual against temperature: the nine-parameter and the thermal fit on a common scale (top),
/// the thermal fit on its own (bottom), both panels on the same temperature axis.
struct ResidualVsTemperature<'a> {
    probe: &'a TemperatureResiduals,
    name: &'a str,
}

impl Figure for ResidualVsTemperature<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let body = root.titled(
            &format!("{}: residual against probe temperature", self.name),
            (FONT, 24),
        )?;
        let panels = body.split_evenly((2, 1));
        let t = &self.probe.temperature_c;
        let nine = Dots::new(
            "nine-parameter fit",
            t,
            &self.probe.nine_parameter_nt,
            BEFORE_COLOUR,
        );
        let thermal = Dots::new("thermal fit", t, &self.probe.thermal_nt, AFTER_COLOUR);
        let x_range = padded_range(nine.points.iter().chain(&thermal.points).map(|&(x, _)| x));
        dots_panel(
            &panels[0],
            "both fits, common scale",
            x_range.clone(),
            &[nine, thermal.clone()],
        )?;
        dots_panel(
            &panels[1],
            "thermal fit, own scale",
            x_range,
            std::slice::from_ref(&thermal),
        )
    }
}

/// One series of a scatter panel against temperature: the decimated points and a legend.
#[derive(Clone)]
struct Dots {
    legend: String,
    points: Vec<(f64, f64)>,
    colour: RGBColor,
}

impl Dots {
    /// `values` against `x` (row by row), decimated on the values so the largest residuals stay;
    /// rows without a finite x are dropped, the legend's statistics cover every finite value.
    fn new(label: &str, x: &[f64], values: &[f64], colour: RGBColor) -> Self {
        let points = scatter_indices(values, MAX_DRAWN_POINTS)
            .into_iter()
            .filter_map(|i| Some((*x.get(i)?, values[i])))
            .filter(|(x, _)| x.is_finite())
            .collect();
        Dots {
            legend: stats_legend(label, values, "nT"),
            points,
            colour,
        }
    }
}

fn dots_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x_range: Range<f64>,
    series: &[Dots],
) -> DrawResult<DB> {
    let y_range = legend_headroom(
        padded_range(series.iter().flat_map(|s| s.points.iter().map(|&(_, y)| y))),
        series.len(),
    );
    let mut chart = panel_chart(
        area,
        caption,
        ("probe temperature (°C)", "|Bt| − B0 (nT)"),
        (x_range, y_range),
        Layout::LINES,
    )?;
    if series.iter().all(|s| s.points.is_empty()) {
        draw_no_data(&chart.plotting_area().strip_coord_spec())?;
    }
    for s in series {
        let style = s.colour.mix(0.6).filled();
        let colour = s.colour;
        chart
            .draw_series(s.points.iter().map(|&p| Circle::new(p, 2, style)))?
            .label(s.legend.as_str())
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
    }
    draw_legend(&mut chart)
}

/// Inter-probe differences before (top) and after (bottom) alignment, a line per pair.
struct InterProbe<'a> {
    pairs: &'a [PairSeries],
}

impl Figure for InterProbe<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let body = root.titled(
            "Inter-probe differences before and after alignment",
            (FONT, 24),
        )?;
        let panels = body.split_evenly((2, 1));
        let lines = |pick: fn(&PairSeries) -> &Vec<f64>| -> Vec<Line<'_>> {
            self.pairs
                .iter()
                .enumerate()
                .map(|(i, pair)| Line {
                    legend: stats_legend(&display_name(&pair.name, "pair", i), pick(pair), "nT"),
                    values: pick(pair),
                    x: times(&pair.time_s, pick(pair).len()),
                    colour: PAIR_COLOURS[i % PAIR_COLOURS.len()],
                })
                .collect()
        };
        let (before, after) = (lines(|p| &p.before_nt), lines(|p| &p.after_nt));
        let (x_range, x_desc) = x_axis(before.iter().chain(&after), "plateau number");
        line_panel(
            &panels[0],
            "before alignment",
            x_desc,
            "|B_i − B_ref| (nT)",
            x_range.clone(),
            &before,
        )?;
        line_panel(
            &panels[1],
            "after alignment",
            x_desc,
            "|B_i − B_ref| (nT)",
            x_range,
            &after,
        )
    }
}

/// The gradient between consecutive probes before (top) and after (bottom) calibration.
struct AlongBar<'a> {
    gradients: &'a [GradientSeries],
}

impl Figure for AlongBar<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let body = root.titled(
            "Gradient along the bar before and after calibration",
            (FONT, 24),
        )?;
        let panels = body.split_evenly((2, 1));
        let lines = |pick: fn(&GradientSeries) -> &Vec<f64>| -> Vec<Line<'_>> {
            self.gradients
                .iter()
                .enumerate()
                .map(|(i, g)| {
                    let name = display_name(&g.name, "pair", i);
                    let label = if g.baseline_m.is_finite() {
                        format!("{name} ({} m)", significant_short(g.baseline_m))
                    } else {
                        name
                    };
                    Line {
                        legend: stats_legend(&label, pick(g), "nT/m"),
                        values: pick(g),
                        x: times(&g.time_s, pick(g).len()),
                        colour: PAIR_COLOURS[i % PAIR_COLOURS.len()],
                    }
                })
                .collect()
        };
        let before = lines(|g| &g.before_nt_per_m);
        let after = lines(|g| &g.after_nt_per_m);
        let (x_range, x_desc) = x_axis(before.iter().chain(&after), "plateau number");
        line_panel(
            &panels[0],
            "before calibration (raw readings)",
            x_desc,
            "|ΔB| / L (nT/m)",
            x_range.clone(),
            &before,
        )?;
        let after_caption = if self.gradients.iter().all(|g| g.aligned) {
            "after calibration and alignment"
        } else {
            "after calibration (probes not aligned)"
        };
        line_panel(
            &panels[1],
            after_caption,
            x_desc,
            "|ΔB| / L (nT/m)",
            x_range,
            &after,
        )
    }
}

/// One series of a line panel.
struct Line<'a> {
    legend: String,
    values: &'a [f64],
    /// The x value of each sample (times, s); `None`: the sample's number.
    x: Option<&'a [f64]>,
    colour: RGBColor,
}

impl Line<'_> {
    fn x_at(&self, i: usize) -> f64 {
        self.x.map_or(i as f64, |x| x[i])
    }
}

/// `time_s` when it has one time per sample, else `None` (the samples are then numbered).
fn times(time_s: &[f64], len: usize) -> Option<&[f64]> {
    (len > 0 && time_s.len() == len).then_some(time_s)
}

/// The x range and label of a panel: time in s when every line has times, else the sample
/// number under `numbered` (e.g. "plateau number").
fn x_axis<'a, 'b: 'a>(
    lines: impl Iterator<Item = &'a Line<'b>> + Clone,
    numbered: &'static str,
) -> (Range<f64>, &'static str) {
    let timed = lines.clone().all(|l| l.x.is_some() || l.values.is_empty());
    let time_range = finite_min_max(
        lines
            .clone()
            .flat_map(|l| l.x.unwrap_or(&[]).iter().copied()),
    );
    match time_range {
        Some((lo, hi)) if timed => {
            let range = if hi > lo {
                lo..hi
            } else {
                padded_range([lo, hi])
            };
            (range, "time (s)")
        }
        _ => {
            let longest = lines.map(|l| l.values.len()).max().unwrap_or(0);
            (index_range(longest), numbered)
        }
    }
}

/// What differs between the panels' charts: the right margin and the number of x ticks.
struct Layout {
    margin_right: u32,
    x_labels: usize,
}

impl Layout {
    /// Line panels and the panels against temperature.
    const LINES: Layout = Layout {
        margin_right: 24,
        x_labels: 8,
    };
    /// The side-by-side attitude panels.
    const SCATTER: Layout = Layout {
        margin_right: 20,
        x_labels: 7,
    };
}

type PanelChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A panel's chart with its caption and mesh drawn: axis descriptions `(x, y)`, tick labels with
/// the decimals their spacing needs, a light grid.
fn panel_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    (x_desc, y_desc): (&str, &str),
    (x_range, y_range): (Range<f64>, Range<f64>),
    layout: Layout,
) -> std::result::Result<PanelChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(8)
        .margin_right(layout.margin_right)
        .x_label_area_size(44)
        .y_label_area_size(90)
        .build_cartesian_2d(x_range.clone(), y_range.clone())?;
    let y_format = tick_format(&y_range);
    let x_format = tick_format(&x_range);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style((FONT, 16))
        .label_style((FONT, 13))
        .x_labels(layout.x_labels)
        .y_labels(6)
        .x_label_formatter(&x_format)
        .y_label_formatter(&y_format)
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    Ok(chart)
}

/// The series' legend, upper right on a translucent white box.
fn draw_legend<'a, DB: DrawingBackend + 'a>(chart: &mut PanelChart<'a, DB>) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .draw()
}

fn line_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    x_range: Range<f64>,
    lines: &[Line<'_>],
) -> DrawResult<DB> {
    let decimated: Vec<Vec<(f64, f64)>> = lines
        .iter()
        .map(|line| {
            min_max_indices(line.values, MAX_DRAWN_POINTS)
                .into_iter()
                .map(|i| (line.x_at(i), line.values[i]))
                .filter(|(x, _)| x.is_finite())
                .collect()
        })
        .collect();
    let y_range = legend_headroom(
        padded_range(decimated.iter().flatten().map(|&(_, y)| y)),
        lines.len(),
    );
    let mut chart = panel_chart(
        area,
        caption,
        (x_desc, y_desc),
        (x_range, y_range),
        Layout::LINES,
    )?;
    let mut any_point = false;
    for (line, points) in lines.iter().zip(&decimated) {
        any_point |= !points.is_empty();
        let colour = line.colour;
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                colour.stroke_width(1),
            ))?
            .label(line.legend.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    if !any_point {
        draw_no_data(&chart.plotting_area().strip_coord_spec())?;
    }
    if !lines.is_empty() {
        draw_legend(&mut chart)?;
    }
    Ok(())
}

fn scatter_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x_desc: &str,
    x_range: Range<f64>,
    y_range: Range<f64>,
    points: Vec<(f64, f64)>,
) -> DrawResult<DB> {
    let mut chart = panel_chart(
        area,
        caption,
        (x_desc, "|Bt| − B0 (nT)"),
        (x_range, y_range),
        Layout::SCATTER,
    )?;
    if points.is_empty() {
        return draw_no_data(&chart.plotting_area().strip_coord_spec());
    }
    let style = AFTER_COLOUR.mix(0.45).filled();
    chart.draw_series(points.into_iter().map(|p| Circle::new(p, 2, style)))?;
    Ok(())
}

fn draw_no_data<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
    let (w, h) = area.dim_in_pixel();
    let style = TextStyle::from((FONT, 18).into_font())
        .color(&RGBColor(120, 120, 120))
        .pos(Pos::new(HPos::Center, VPos::Center));
    area.draw(&Text::new(
        "no finite samples",
        (w as i32 / 2, h as i32 / 2),
        style,
    ))
}

/// Raises the top of `range` so the legend (upper right, one line per series) sits above the
/// data instead of hiding its peaks.
fn legend_headroom(range: Range<f64>, legend_lines: usize) -> Range<f64> {
    if legend_lines == 0 {
        return range;
    }
    let span = range.end - range.start;
    range.start..range.end + span * (0.06 + 0.16 * legend_lines as f64)
}

/// (angle, residual) for the kept samples whose angle is finite.
fn points_against(angle_deg: &[f64], residual: &[f64], kept: &[usize]) -> Vec<(f64, f64)> {
    kept.iter()
        .filter_map(|&i| Some((*angle_deg.get(i)?, residual[i])))
        .filter(|(a, _)| a.is_finite())
        .collect()
}

/// The first conventional range (e.g. −180..180°) that holds every finite angle, else a padded
/// data range: fixed ranges make figures of different probes comparable.
fn angle_range(angles_deg: &[f64], conventional: &[(f64, f64)]) -> Range<f64> {
    match finite_min_max(angles_deg.iter().copied()) {
        None => conventional[0].0..conventional[0].1,
        Some((lo, hi)) => conventional
            .iter()
            .find(|&&(start, end)| lo >= start && hi <= end)
            .map(|&(start, end)| start..end)
            .unwrap_or_else(|| padded_range([lo, hi])),
    }
}

/// x range for `len` samples; never empty, so a single sample still gets an axis.
fn index_range(len: usize) -> Range<f64> {
    0.0..(len.saturating_sub(1).max(1) as f64)
}

/// Tick labels with as many decimals as the tick spacing needs, so "0.30000000000000004" and
/// "250.000000" never reach the axis.
fn tick_format(range: &Range<f64>) -> impl Fn(&f64) -> String {
    let step = (range.end - range.start) / 6.0;
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10().floor()).clamp(0.0, 9.0) as usize
    } else {
        0
    };
    let scientific = range.start.abs().max(range.end.abs()) >= 1e7;
    move |v: &f64| {
        if scientific {
            format!("{v:.2e}")
        } else {
            // Avoid "-0" for a tick that lands on zero.
            let v = if v.abs() < 0.5 * 10f64.powi(-(decimals as i32)) {
                0.0
            } else {
                *v
            };
            format!("{v:.decimals$}")
        }
    }
}

fn stats_legend(label: &str, values: &[f64], unit: &str) -> String {
    match rms_and_max_abs(values) {
        Some((rms, max)) => format!(
            "{label}: RMS {} {unit}, max |·| {} {unit}",
            significant(rms),
            significant(max)
        ),
        None => format!("{label}: no finite samples"),
    }
}

/// Four significant digits without exponent for the usual nT magnitudes.
pub(crate) fn significant(v: f64) -> String {
    if !v.is_finite() {
        return "n/a".to_string();
    }
    let magnitude = if v.abs() > 0.0 {
        v.abs().log10().floor() as i32
    } else {
        0
    };
    if !(-4..7).contains(&magnitude) {
        return format!("{v:.3e}");
    }
    let decimals = (3 - magnitude).max(0) as usize;
    format!("{v:.decimals$}")
}

/// Up to three significant digits, trailing zeros dropped: 0.33, 1.2, 150.
fn significant_short(v: f64) -> String {
    let text = format!(
        "{:.*}",
        2usize.saturating_sub(v.abs().log10().floor().max(0.0) as usize),
        v
    );
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// A name for titles and tables; unnamed items are numbered, e.g. "probe 2".
pub(crate) fn display_name(name: &str, kind: &str, index: usize) -> String {
    let trimmed = name.trim();
    if trimmed.is_empty() {
        format!("{kind} {}", index + 1)
    } else {
        trimmed.to_string()
    }
}

/// File-name-safe form of a probe name: lowercase ASCII letters, digits and single dashes.
fn slug(name: &str) -> String {
    let mut out = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') && !out.is_empty() {
            out.push('-');
        }
    }
    let out = out.trim_end_matches('-').to_string();
    if out.is_empty() {
        "unnamed".to_string()
    } else {
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs_are_file_safe() {
        assert_eq!(slug("P2 − P1"), "p2-p1");
        assert_eq!(slug("  "), "unnamed");
        assert_eq!(slug("../etc/passwd"), "etc-passwd");
    }

    #[test]
    fn tick_labels_fit_the_spacing() {
        let f = tick_format(&(-0.003..0.003));
        assert_eq!(f(&0.001), "0.001");
        let f = tick_format(&(0.0..1000.0));
        assert_eq!(f(&250.0), "250");
        assert_eq!(tick_format(&(-1.0..1.0))(&-0.00001), "0.0");
    }

    #[test]
    fn significant_digits() {
        assert_eq!(significant(1234.5678), "1235");
        assert_eq!(significant(0.012345), "0.01235");
        assert_eq!(significant(0.0), "0.000");
        assert_eq!(significant(f64::NAN), "n/a");
    }
}
