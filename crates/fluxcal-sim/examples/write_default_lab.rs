//! Writes the default laboratory session (`configs/lab-gradiometer.ron`) and the paper's Table 1
//! set into a directory: `cargo run -p fluxcal-sim --example write_default_lab -- OUT_DIR`.

use std::path::PathBuf;

fn main() -> Result<(), fluxcal_sim::SimError> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "sim-out".into()));
    let lab = fluxcal_sim::simulate_lab(&fluxcal_sim::LabConfig::default_gradiometer())?;
    let session =
        fluxcal_sim::write_lab_session(&out.join("lab"), &lab, fluxcal_sim::VectorFormat::Csv)?;
    let paper = fluxcal_sim::simulate_paper(&fluxcal_sim::PaperConfig::table1())?;
    fluxcal_sim::write_paired_csv(&out.join("paper").join("table1.csv"), &paper)?;
    println!("{}", session.display());
    println!(
        "Table 1 at 5000 nT: max | |Bm| − B0 | = {:.3} nT over {} attitudes",
        paper.max_total_field_error_nt(),
        paper.vector_nt.len()
    );
    Ok(())
}
