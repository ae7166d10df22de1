//! `index.md` and `index.html`: the title, the summary table, the calibration table, the
//! temperature table of a thermal calibration, the notes and the figures.
//!
//! Angles are shown in mrad everywhere (θ, alignment angle and their σ), as on the terminal; the
//! temperature terms in ppm/°C (α), nT/°C (β) and µrad/°C (γ).

use crate::error::Result;
use crate::figures::{FigureFiles, display_name, significant, write_file};
use crate::input::{ParameterRow, ReferenceNoiseLimit, ReportInput, SummaryRow, ThermalRow};
use std::path::{Path, PathBuf};

/// Writes both index files and returns the path of `index.html`.
pub(crate) fn write_index(
    dir: &Path,
    input: &ReportInput,
    figures: &[FigureFiles],
) -> Result<PathBuf> {
    let tables = Tables {
        summary: SummaryTable::new(&input.summary),
        parameters: parameter_table(&input.parameters),
        thermal: thermal_table(&input.thermal),
    };
    write_file(
        &dir.join("index.md"),
        markdown(input, &tables, figures).as_bytes(),
    )?;
    let html_path = dir.join("index.html");
    write_file(&html_path, html(input, &tables, figures).as_bytes())?;
    Ok(html_path)
}

/// A table as text cells, shared by both formats so they cannot disagree.
struct SummaryTable {
    headers: Vec<String>,
    rows: Vec<Vec<String>>,
}

/// The index's two tables.
struct Tables {
    summary: SummaryTable,
    /// `None` when no parameters were given.
    parameters: Option<SummaryTable>,
    /// `None` when no temperature terms were given.
    thermal: Option<SummaryTable>,
}

/// Unit shown, parameter names, factor from the input's unit, and the (values, σ) of a row.
type ParameterGroup = (
    &'static str,
    [&'static str; 3],
    f64,
    fn(&ParameterRow) -> ([f64; 3], [f64; 3]),
);

/// The calibration table: a row per parameter, a column per probe, so that many parameters of a
/// few probes stay readable. θ is converted from rad to mrad.
fn parameter_table(rows: &[ParameterRow]) -> Option<SummaryTable> {
    if rows.is_empty() {
        return None;
    }
    let mut headers = vec!["parameter".to_string(), "unit".to_string()];
    headers.extend(
        rows.iter()
            .enumerate()
            .map(|(i, r)| display_name(&r.name, "probe", i)),
    );
    let mut table = Vec::new();
    let text_row = |label: &str, cell: &dyn Fn(&ParameterRow) -> String| {
        let mut cells = vec![label.to_string(), String::new()];
        cells.extend(rows.iter().map(cell));
        cells
    };
    table.push(text_row("model", &|r| r.model.clone()));
    if rows.iter().any(|r| r.profile.is_some()) {
        table.push(text_row("profile", &|r| {
            r.profile.clone().unwrap_or_else(|| "—".into())
        }));
    }
    let groups: [ParameterGroup; 3] = [
        ("", ["kx", "ky", "kz"], 1.0, |r| (r.scale, r.scale_sigma)),
        ("mrad", ["θx", "θy", "θz"], 1e3, |r| {
            (r.theta_rad, r.theta_sigma_rad)
        }),
        ("nT", ["bx", "by", "bz"], 1.0, |r| {
            (r.offset_nt, r.offset_sigma_nt)
        }),
    ];
    for (unit, names, factor, pick) in groups {
        for (axis, name) in names.iter().enumerate() {
            let mut cells = vec![name.to_string(), unit.to_string()];
            cells.extend(rows.iter().map(|r| {
                let (value, sigma) = pick(r);
                with_sigma(value[axis] * factor, sigma[axis] * factor)
            }));
            table.push(cells);
        }
    }
    Some(SummaryTable {
        headers,
        rows: table,
    })
}

/// Unit shown, parameter names, factor from the input's unit, and the (values, σ) of a row (`None`:
/// the probe's model has no such terms).
type ThermalGroup = (
    &'static str,
    [&'static str; 3],
    f64,
    fn(&ThermalRow) -> Option<([f64; 3], [f64; 3])>,
);

/// The temperature table, laid out as the calibration table: T0 and the span of the fitted rows'
/// temperatures, α (ppm/°C), β (nT/°C), γ (µrad/°C) when some probe has it, and the
/// nine-parameter fit's residual for comparison with the summary's.
fn thermal_table(rows: &[ThermalRow]) -> Option<SummaryTable> {
    if rows.is_empty() {
        return None;
    }
    let mut headers = vec!["term".to_string(), "unit".to_string()];
    headers.extend(
        rows.iter()
            .enumerate()
            .map(|(i, r)| display_name(&r.name, "probe", i)),
    );
    let text_row = |label: &str, unit: &str, cell: &dyn Fn(&ThermalRow) -> String| {
        let mut cells = vec![label.to_string(), unit.to_string()];
        cells.extend(rows.iter().map(cell));
        cells
    };
    let mut table = vec![
        text_row("T0", "°C", &|r| fixed(r.t0_c, 2)),
        text_row("temperature span", "°C", &|r| {
            format!("{} – {}", fixed(r.span_c[0], 2), fixed(r.span_c[1], 2))
        }),
    ];
    let groups: [ThermalGroup; 3] = [
        ("ppm/°C", ["αx", "αy", "αz"], 1e6, |r| {
            Some((r.scale_per_c, r.scale_per_c_sigma))
        }),
        ("nT/°C", ["βx", "βy", "βz"], 1.0, |r| {
            Some((r.offset_nt_per_c, r.offset_nt_per_c_sigma))
        }),
        ("µrad/°C", ["γx", "γy", "γz"], 1e6, |r| {
            r.theta_rad_per_c
        }),
    ];
    for (unit, names, factor, pick) in groups {
        if rows.iter().all(|r| pick(r).is_none()) {
            continue;
        }
        for (axis, name) in names.iter().enumerate() {
            table.push(text_row(name, unit, &|r| match pick(r) {
                Some((value, sigma)) => with_sigma(value[axis] * factor, sigma[axis] * factor),
                None => "—".into(),
            }));
        }
    }
    table.push(text_row("after RMS, nine-parameter fit", "nT", &|r| {
        significant(r.nine_parameter_rms_nt)
    }));
    Some(SummaryTable {
        headers,
        rows: table,
    })
}

/// What the temperature table's terms mean, under its heading.
fn thermal_sentence(rows: &[ThermalRow]) -> String {
    let angles = if rows.iter().any(|r| r.theta_rad_per_c.is_some()) {
        ", θ(T) = θ + γ ΔT"
    } else {
        ""
    };
    format!(
        "k, θ and b in the calibration table are the values at T0; at a probe temperature T, with \
         ΔT = T − T0: K(T) = diag(kᵢ (1 + αᵢ ΔT)), b(T) = b + β ΔT{angles}. The summary's residual \
         after calibration is the thermal fit's; the last row is the nine-parameter fit's of the \
         same rows."
    )
}

/// `value ± σ` with σ to two significant digits and the value to the same decimal place, the
/// usual way of writing a measured quantity; four significant digits when σ is not positive.
pub(crate) fn with_sigma(value: f64, sigma: f64) -> String {
    if !value.is_finite() {
        return "n/a".to_string();
    }
    if !(sigma.is_finite() && sigma > 0.0) {
        let sigma = if sigma == 0.0 {
            "0".to_string()
        } else {
            "n/a".to_string()
        };
        return format!("{} ± {sigma}", significant(value));
    }
    let decimals = (1 - sigma.log10().floor() as i32).clamp(0, 15) as usize;
    format!("{value:.decimals$} ± {sigma:.decimals$}")
}

/// The sentence said when the reference's noise sets the residual after calibration.
pub(crate) fn reference_noise_sentence(limit: &ReferenceNoiseLimit) -> String {
    format!(
        "The residual after calibration is set by the scalar reference's noise, not by the \
         probes: every probe's residual follows the same curve (smallest correlation between two \
         probes {}) and each probe's RMS is {} times the reference's noise at the fitted rows \
         ({} nT). A quieter reference, not another fit, would lower it.",
        fixed(limit.smallest_correlation, 2),
        if fixed(limit.smallest_ratio, 2) == fixed(limit.largest_ratio, 2) {
            fixed(limit.largest_ratio, 2)
        } else {
            format!(
                "{}–{}",
                fixed(limit.smallest_ratio, 2),
                fixed(limit.largest_ratio, 2)
            )
        },
        significant(limit.reference_noise_nt),
    )
}

fn fixed(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "n/a".to_string()
    }
}

impl SummaryTable {
    fn new(summary: &[SummaryRow]) -> Self {
        let mut headers: Vec<String> = [
            "probe",
            "samples",
            "before RMS (nT)",
            "before max (nT)",
            "after RMS (nT)",
            "after max (nT)",
            "σ (nT)",
        ]
        .map(String::from)
        .to_vec();
        // Alignment columns only when some probe was aligned: a lone probe has none.
        let aligned = summary
            .iter()
            .any(|r| r.alignment_angle_rad.is_some() || r.alignment_sigma_rad.is_some());
        if aligned {
            headers.push("alignment angle ± σ (mrad)".into());
        }
        let mut extra_headers: Vec<&str> = Vec::new();
        for (key, _) in summary.iter().flat_map(|r| &r.extra) {
            if !extra_headers.contains(&key.as_str()) {
                extra_headers.push(key);
            }
        }
        headers.extend(extra_headers.iter().map(|h| h.to_string()));

        let milliradians = |angle: Option<f64>, sigma: Option<f64>| match (angle, sigma) {
            (Some(a), Some(s)) => with_sigma(a * 1e3, s * 1e3),
            (Some(a), None) => significant(a * 1e3),
            _ => "—".to_string(),
        };
        let rows = summary
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let mut cells = vec![
                    display_name(&r.name, "probe", i),
                    r.n_samples.to_string(),
                    significant(r.before_rms_nt),
                    significant(r.before_max_nt),
                    significant(r.after_rms_nt),
                    significant(r.after_max_nt),
                    significant(r.sigma_nt),
                ];
                if aligned {
                    cells.push(milliradians(r.alignment_angle_rad, r.alignment_sigma_rad));
                }
                for header in &extra_headers {
                    let value = r.extra.iter().find(|(k, _)| k == header);
                    cells.push(value.map_or(String::new(), |(_, v)| v.clone()));
                }
                cells
            })
            .collect();
        Self { headers, rows }
    }
}

fn markdown(input: &ReportInput, tables: &Tables, figures: &[FigureFiles]) -> String {
    let mut md = format!("# {}\n\n## Summary\n\n", md_line(&input.title));
    if tables.summary.rows.is_empty() {
        md.push_str("No probes.\n\n");
    } else {
        md.push_str(&md_table(&tables.summary, 1));
    }
    if let Some(limit) = &input.reference_noise {
        md.push_str(&format!(
            "{}\n\n",
            md_line(&reference_noise_sentence(limit))
        ));
    }
    if let Some(parameters) = &tables.parameters {
        md.push_str("## Calibration\n\n");
        md.push_str(&md_table(parameters, 2));
    }
    if let Some(thermal) = &tables.thermal {
        md.push_str("## Temperature terms\n\n");
        md.push_str(&format!(
            "{}\n\n",
            md_line(&thermal_sentence(&input.thermal))
        ));
        md.push_str(&md_table(thermal, 2));
    }
    if !input.notes.is_empty() {
        md.push_str("## Notes\n\n");
        for note in &input.notes {
            md.push_str(&format!("- {}\n", md_line(note)));
        }
        md.push('\n');
    }
    md.push_str("## Figures\n\n");
    if figures.is_empty() {
        md.push_str("No figures.\n");
    }
    for (n, figure) in figures.iter().enumerate() {
        md.push_str(&format!(
            "### {}\n\n![{}]({})\n\n*Figure {}.* {} ([SVG]({}))\n\n",
            md_line(&figure.heading),
            md_line(&figure.heading),
            figure.png,
            n + 1,
            md_line(&figure.caption),
            figure.svg,
        ));
    }
    md
}

/// A Markdown table whose first `text_columns` columns are left-aligned, the rest (numbers) right.
fn md_table(table: &SummaryTable, text_columns: usize) -> String {
    let row = |cells: &[String]| {
        let cells: Vec<String> = cells.iter().map(|c| md_cell(c)).collect();
        format!("| {} |\n", cells.join(" | "))
    };
    let mut md = row(&table.headers);
    let align: Vec<&str> = (0..table.headers.len())
        .map(|i| if i < text_columns { "---" } else { "---:" })
        .collect();
    md.push_str(&format!("| {} |\n", align.join(" | ")));
    for cells in &table.rows {
        md.push_str(&row(cells));
    }
    md.push('\n');
    md
}

fn html(input: &ReportInput, tables: &Tables, figures: &[FigureFiles]) -> String {
    let title = escape_html(&input.title);
    let mut html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{title}</title>\n<style>\n\
         body {{ font-family: sans-serif; max-width: 1040px; margin: 2em auto; padding: 0 1em; }}\n\
         table {{ border-collapse: collapse; margin-bottom: 1em; }}\n\
         th, td {{ border: 1px solid #bbb; padding: 0.25em 0.6em; }}\n\
         td {{ text-align: right; white-space: nowrap; font-variant-numeric: tabular-nums; }}\n\
         td.text {{ text-align: left; }}\n\
         p.finding {{ border-left: 4px solid #0072b2; padding-left: 0.8em; }}\n\
         figure {{ margin: 2em 0; }} img {{ max-width: 100%; height: auto; }}\n\
         </style>\n</head>\n<body>\n<h1>{title}</h1>\n<h2>Summary</h2>\n"
    );
    if tables.summary.rows.is_empty() {
        html.push_str("<p>No probes.</p>\n");
    } else {
        html.push_str(&html_table(&tables.summary, 1, "summary"));
    }
    if let Some(limit) = &input.reference_noise {
        html.push_str(&format!(
            "<p class=\"finding\" id=\"reference-noise\">{}</p>\n",
            escape_html(&reference_noise_sentence(limit))
        ));
    }
    if let Some(parameters) = &tables.parameters {
        html.push_str("<h2>Calibration</h2>\n");
        html.push_str(&html_table(parameters, 2, "parameters"));
    }
    if let Some(thermal) = &tables.thermal {
        html.push_str("<h2>Temperature terms</h2>\n");
        html.push_str(&format!(
            "<p>{}</p>\n",
            escape_html(&thermal_sentence(&input.thermal))
        ));
        html.push_str(&html_table(thermal, 2, "thermal"));
    }
    if !input.notes.is_empty() {
        html.push_str("<h2>Notes</h2>\n<ul>\n");
        for note in &input.notes {
            html.push_str(&format!("<li>{}</li>\n", escape_html(note)));
        }
        html.push_str("</ul>\n");
    }
    html.push_str("<h2>Figures</h2>\n");
    if figures.is_empty() {
        html.push_str("<p>No figures.</p>\n");
    }
    for (n, figure) in figures.iter().enumerate() {
        html.push_str(&format!(
            "<figure>\n<h3>{heading}</h3>\n<img src=\"{svg}\" alt=\"{heading}\" width=\"1000\" \
             height=\"600\">\n<figcaption><b>Figure {n}.</b> {caption} \
             (<a href=\"{png}\">PNG</a>, <a href=\"{svg}\">SVG</a>)</figcaption>\n</figure>\n",
            heading = escape_html(&figure.heading),
            svg = escape_html(&figure.svg),
            png = escape_html(&figure.png),
            caption = escape_html(&figure.caption),
            n = n + 1,
        ));
    }
    html.push_str("</body>\n</html>\n");
    html
}

/// An HTML table with an id; the first `text_columns` columns are left-aligned text.
fn html_table(table: &SummaryTable, text_columns: usize, id: &str) -> String {
    let mut html = format!("<table id=\"{id}\">\n<tr>");
    for h in &table.headers {
        html.push_str(&format!("<th>{}</th>", escape_html(h)));
    }
    html.push_str("</tr>\n");
    for cells in &table.rows {
        html.push_str("<tr>");
        for (i, c) in cells.iter().enumerate() {
            let class = if i < text_columns {
                " class=\"text\""
            } else {
                ""
            };
            html.push_str(&format!("<td{class}>{}</td>", escape_html(c)));
        }
        html.push_str("</tr>\n");
    }
    html.push_str("</table>\n");
    html
}

fn escape_html(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// Free text on one Markdown line: a newline would end a list item or heading.
fn md_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// A table cell: a bare `|` would start a new column.
fn md_cell(text: &str) -> String {
    md_line(text).replace('|', "\\|")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn html_is_escaped() {
        assert_eq!(escape_html("<a & \"b\">"), "&lt;a &amp; &quot;b&quot;&gt;");
    }

    #[test]
    fn markdown_cells_keep_their_column() {
        assert_eq!(md_cell("|B| \n x"), "\\|B\\| x");
    }

    #[test]
    fn alignment_columns_only_when_aligned() {
        let lone = SummaryTable::new(&[SummaryRow::default()]);
        assert!(!lone.headers.iter().any(|h| h.contains("alignment")));
        let aligned = SummaryTable::new(&[SummaryRow {
            alignment_angle_rad: Some(0.002),
            extra: vec![("fit iterations".into(), "7".into())],
            ..SummaryRow::default()
        }]);
        assert!(
            aligned
                .headers
                .iter()
                .any(|h| h == "alignment angle ± σ (mrad)")
        );
        assert_eq!(aligned.rows[0][7], "2.000");
        assert_eq!(aligned.rows[0][8], "7");
        assert_eq!(aligned.headers[8], "fit iterations");
    }

    #[test]
    fn values_carry_the_digits_of_their_sigma() {
        assert_eq!(with_sigma(1.0041234, 0.0000346), "1.004123 ± 0.000035");
        assert_eq!(with_sigma(-15.3, 662.0), "-15 ± 662");
        assert_eq!(with_sigma(13.58248, 0.000138), "13.58248 ± 0.00014");
        assert_eq!(with_sigma(0.5, 0.0), "0.5000 ± 0");
        assert_eq!(with_sigma(0.5, f64::NAN), "0.5000 ± n/a");
        assert_eq!(with_sigma(f64::INFINITY, 1.0), "n/a");
    }

    #[test]
    fn parameter_table_is_in_mrad_and_shows_the_profile_only_when_given() {
        let row = ParameterRow {
            name: "p1".into(),
            model: "full".into(),
            scale: [1.002, 0.0, 0.0],
            scale_sigma: [0.00001, 0.0, 0.0],
            theta_rad: [0.0012, 0.0, 0.0],
            theta_sigma_rad: [0.0000031, 0.0, 0.0],
            ..ParameterRow::default()
        };
        let table = parameter_table(std::slice::from_ref(&row)).unwrap();
        assert_eq!(table.rows[0], ["model", "", "full"]);
        assert_eq!(table.rows[1], ["kx", "", "1.002000 ± 0.000010"]);
        assert_eq!(table.rows[4], ["θx", "mrad", "1.2000 ± 0.0031"]);
        assert_eq!(table.rows.len(), 10);
        let profiled = ParameterRow {
            profile: Some("mems".into()),
            ..row
        };
        let table = parameter_table(&[profiled, ParameterRow::default()]).unwrap();
        assert_eq!(table.rows[1], ["profile", "", "mems", "—"]);
        assert!(parameter_table(&[]).is_none());
    }
}
