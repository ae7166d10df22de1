//! `index.md` and `index.html`: the title, the summary table, the notes and the figures.

use crate::error::Result;
use crate::figures::{FigureFiles, display_name, significant, write_file};
use crate::input::{ReportInput, SummaryRow};
use std::path::{Path, PathBuf};

/// Writes both index files and returns the path of `index.html`.
pub(crate) fn write_index(
    dir: &Path,
    input: &ReportInput,
    figures: &[FigureFiles],
) -> Result<PathBuf> {
    let table = SummaryTable::new(&input.summary);
    write_file(
        &dir.join("index.md"),
        markdown(input, &table, figures).as_bytes(),
    )?;
    let html_path = dir.join("index.html");
    write_file(&html_path, html(input, &table, figures).as_bytes())?;
    Ok(html_path)
}

/// The summary as text cells, shared by both formats so they cannot disagree.
struct SummaryTable {
    headers: Vec<String>,
    rows: Vec<Vec<String>>,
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
            headers.push("alignment angle (mrad)".into());
            headers.push("alignment σ (mrad)".into());
        }
        let mut extra_headers: Vec<&str> = Vec::new();
        for (key, _) in summary.iter().flat_map(|r| &r.extra) {
            if !extra_headers.contains(&key.as_str()) {
                extra_headers.push(key);
            }
        }
        headers.extend(extra_headers.iter().map(|h| h.to_string()));

        let milliradians = |v: Option<f64>| v.map_or("—".to_string(), |r| significant(r * 1e3));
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
                    cells.push(milliradians(r.alignment_angle_rad));
                    cells.push(milliradians(r.alignment_sigma_rad));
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

fn markdown(input: &ReportInput, table: &SummaryTable, figures: &[FigureFiles]) -> String {
    let mut md = format!("# {}\n\n## Summary\n\n", md_line(&input.title));
    if table.rows.is_empty() {
        md.push_str("No probes.\n\n");
    } else {
        let row = |cells: &[String]| {
            let cells: Vec<String> = cells.iter().map(|c| md_cell(c)).collect();
            format!("| {} |\n", cells.join(" | "))
        };
        md.push_str(&row(&table.headers));
        // Right-align the numeric columns (all but the probe name).
        let align: Vec<String> = (0..table.headers.len())
            .map(|i| if i == 0 { "---".into() } else { "---:".into() })
            .collect();
        md.push_str(&format!("| {} |\n", align.join(" | ")));
        for cells in &table.rows {
            md.push_str(&row(cells));
        }
        md.push('\n');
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

fn html(input: &ReportInput, table: &SummaryTable, figures: &[FigureFiles]) -> String {
    let title = escape_html(&input.title);
    let mut html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{title}</title>\n<style>\n\
         body {{ font-family: sans-serif; max-width: 1040px; margin: 2em auto; padding: 0 1em; }}\n\
         table {{ border-collapse: collapse; }}\n\
         th, td {{ border: 1px solid #bbb; padding: 0.25em 0.6em; }}\n\
         td {{ text-align: right; }} td:first-child {{ text-align: left; }}\n\
         figure {{ margin: 2em 0; }} img {{ max-width: 100%; height: auto; }}\n\
         </style>\n</head>\n<body>\n<h1>{title}</h1>\n<h2>Summary</h2>\n"
    );
    if table.rows.is_empty() {
        html.push_str("<p>No probes.</p>\n");
    } else {
        html.push_str("<table>\n<tr>");
        for h in &table.headers {
            html.push_str(&format!("<th>{}</th>", escape_html(h)));
        }
        html.push_str("</tr>\n");
        for cells in &table.rows {
            html.push_str("<tr>");
            for c in cells {
                html.push_str(&format!("<td>{}</td>", escape_html(c)));
            }
            html.push_str("</tr>\n");
        }
        html.push_str("</table>\n");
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
                .any(|h| h == "alignment angle (mrad)")
        );
        assert_eq!(aligned.rows[0][7], "2.000");
        assert_eq!(aligned.rows[0][8], "—");
        assert_eq!(aligned.rows[0][9], "7");
        assert_eq!(aligned.headers[9], "fit iterations");
    }
}
