//! A user's calibration method beside the built-in ones: the ellipsoid fit as the start of
//! fluxcal's Gauss-Newton refinement (a start that needs no gate and survives large offsets).
//! `cargo run --example my_solver` fits Table 1 with it; `examples/solver_table.rs` and
//! `benches/solvers.rs` register it next to the built-ins.
use fluxcal::solve::solver::{Ellipsoid, Estimate, Problem, Refusal, Registry, Solver};

/// Ellipsoid start, then Gauss-Newton (σ from the refinement's covariance).
pub struct EllipsoidThenGn;

impl Solver for EllipsoidThenGn {
    fn name(&self) -> &str {
        "my-ellipsoid-gn"
    }

    fn summary(&self) -> &str {
        "example: the ellipsoid fit refined by Gauss-Newton (examples/my_solver.rs)"
    }

    fn solve(&self, problem: &Problem) -> Result<Estimate, Refusal> {
        problem.refuse_weights(self.name())?;
        let start = Ellipsoid.solve(problem)?.model;
        let fit = fluxcal::solve::refine(&problem.samples, &start, &problem.options)?;
        Ok(Estimate::from_fit(fit))
    }
}

/// The built-in methods and this one.
pub fn registry() -> Registry {
    let mut registry = Registry::builtin();
    registry
        .register(Box::new(EllipsoidThenGn))
        .expect("a name of its own");
    registry
}

#[allow(dead_code)] // not called where solver_table and the bench include this file
fn main() {
    let sim = fluxcal::sim::simulate_paper(&fluxcal::sim::PaperConfig::table1()).expect("valid");
    let samples = fluxcal::Samples {
        vector_nt: &sim.vector_nt,
        reference: fluxcal::Reference::PerSample(&sim.reference_nt),
        cluster: None,
        temperature_c: None,
    };
    let registry = registry();
    let mine = registry.get("my-ellipsoid-gn").expect("registered");
    match mine.solve(&Problem::new(samples)) {
        Ok(e) => println!(
            "{}: {:?} in {} iterations",
            mine.name(),
            e.model,
            e.iterations
        ),
        Err(r) => println!("{}: refused: {r}", mine.name()),
    }
}
