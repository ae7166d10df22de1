//! The accuracy table of every calibration method on every case of the solver corpus
//! (benches/corpus/): `cargo run --example solver_table` (docs/solvers.md has a run).
//!
//! Per case and method: the worst parameter error in units of the method's own σ (`σ`), or
//! absolute where the method has none (`|ΔK|` relative, `|Δθ|` rad, `|Δb|` in the data's units);
//! the rms of `|L Bm − b| − B0` and its ratio to the best method's on that case (to the
//! independent fit's on a real recording); the iterations; or the refusal and its reason.
//! `--markdown` prints the table for docs/solvers.md.

#[path = "../benches/common/mod.rs"]
mod common;
#[path = "../benches/corpus/mod.rs"]
mod corpus;
#[path = "my_solver.rs"]
mod my_solver;

use corpus::{Case, Truth};
use fluxcal::ErrorModel;
use fluxcal::solve::solver::{Estimate, Refusal};

/// One method's outcome on one case.
struct Row {
    method: String,
    outcome: Result<(Estimate, f64), Refusal>,
}

/// The worst error in the method's σ (`—` without one), and the worst absolute errors.
fn worst_error(estimate: &Estimate, truth: &ErrorModel) -> [String; 2] {
    let (got, want) = (estimate.model.to_params(), truth.to_params());
    let in_sigma = match &estimate.std_error {
        Some(sigma) => {
            let sigma = sigma.to_array();
            let worst = (0..9)
                .map(|i| (got[i] - want[i]).abs() / sigma[i])
                .fold(0.0f64, f64::max);
            format!("{worst:.2} σ")
        }
        None => "—".into(),
    };
    let max = |range: std::ops::Range<usize>, relative: bool| {
        range
            .map(|i| (got[i] - want[i]).abs() / if relative { want[i].abs() } else { 1.0 })
            .fold(0.0f64, f64::max)
    };
    let absolute = format!(
        "{:.1e} / {:.1e} / {:.1e}",
        max(0..3, true),
        max(3..6, false),
        max(6..9, false)
    );
    [in_sigma, absolute]
}

/// A ratio: four decimals near 1, an exponent when it is huge (against a rounding-level best).
fn ratio(x: f64) -> String {
    if x < 1e4 {
        format!("{x:.4}")
    } else {
        format!("{x:.1e}")
    }
}

fn short(reason: &str) -> String {
    let line = reason.lines().next().unwrap_or("");
    let mut s: String = line.chars().take(90).collect();
    if line.chars().count() > 90 {
        s.push('…');
    }
    s
}

fn main() {
    let markdown = std::env::args().any(|a| a == "--markdown");
    let registry = my_solver::registry();
    let cases: Vec<Case> = corpus::all_cases();
    println!(
        "{} methods × {} cases; worst |estimate − truth| in the method's σ, or absolute where it has none",
        registry.names().len(),
        cases.len()
    );
    for case in &cases {
        let problem = case.problem();
        let rows: Vec<Row> = registry
            .iter()
            .map(|solver| Row {
                method: solver.name().to_string(),
                outcome: solver.solve(&problem).map(|e| {
                    let rms = fluxcal::solve::field_error(&e.model, &problem.samples).rms_nt;
                    (e, rms)
                }),
            })
            .collect();
        let best = match case.truth {
            Truth::IndependentRms(bar) => bar,
            Truth::Model(_) => rows
                .iter()
                .filter_map(|r| r.outcome.as_ref().ok().map(|o| o.1))
                .filter(|x| x.is_finite())
                .fold(f64::INFINITY, f64::min),
        };
        let against = match case.truth {
            Truth::IndependentRms(_) => "independent fit",
            Truth::Model(_) => "best",
        };
        println!();
        let header = [
            "worst in σ",
            "worst |ΔK/K| / |Δθ| rad / |Δb|",
            "rms",
            &format!("rms ÷ {against}"),
            "iterations",
        ];
        if markdown {
            println!(
                "**{}** ({}, {} rows)\n\n| method | {} |\n|---|---|---|---|---|---|",
                case.name,
                case.about,
                case.vector_nt.len(),
                header
                    .join(" | ")
                    .replace('|', "\\|")
                    .replace(" \\| ", " | ")
            );
        } else {
            println!(
                "{} — {} ({} rows)",
                case.name,
                case.about,
                case.vector_nt.len()
            );
            print_row("method", &header.map(String::from));
        }
        for row in &rows {
            let cells = match &row.outcome {
                Ok((e, rms)) => {
                    let [in_sigma, absolute] = match &case.truth {
                        Truth::Model(m) => worst_error(e, m),
                        Truth::IndependentRms(_) => ["—".into(), "(no truth)".into()],
                    };
                    let converged = if e.converged() {
                        ""
                    } else {
                        " (not converged)"
                    };
                    [
                        in_sigma,
                        absolute,
                        format!("{rms:.4}"),
                        ratio(rms / best),
                        format!("{}{converged}", e.iterations),
                    ]
                }
                Err(r) => [
                    format!("refused: {}", short(&r.reason)),
                    String::new(),
                    "—".into(),
                    "—".into(),
                    "—".into(),
                ],
            };
            if markdown {
                let cells = cells.map(|c| c.replace('|', "\\|"));
                println!("| {} | {} |", row.method, cells.join(" | "));
            } else {
                print_row(&row.method, &cells);
            }
        }
    }
}

fn print_row(method: &str, cells: &[String; 5]) {
    println!(
        "  {:20} {:>10} {:>30} {:>12} {:>16} {:>10}",
        method, cells[0], cells[1], cells[2], cells[3], cells[4]
    );
}
