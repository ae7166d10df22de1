//! Every calibration method of the solver registry (and the user's method of
//! examples/my_solver.rs) timed on every case of the solver corpus (benches/corpus/).
//!
//! ```sh
//! cargo bench --bench solvers                         # everything
//! cargo bench --bench solvers -- 'solvers/spikes/'    # one case
//! cargo bench --bench solvers --profile dev -- --quick
//! ```
//!
//! The accuracy of the same runs is `cargo run --example solver_table` (docs/solvers.md).

mod common;
#[path = "corpus/mod.rs"]
mod corpus;
#[path = "../examples/my_solver.rs"]
mod my_solver;

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

fn solvers(c: &mut Criterion) {
    let registry = my_solver::registry();
    for case in corpus::all_cases() {
        let problem = case.problem();
        let mut group = c.benchmark_group(format!("solvers/{}", case.name));
        group
            .throughput(Throughput::Elements(case.vector_nt.len() as u64))
            .sample_size(10)
            .warm_up_time(Duration::from_millis(200))
            .measurement_time(Duration::from_millis(600));
        for solver in registry.iter() {
            // A refusal is timed too: how long a method takes to say no.
            group.bench_function(BenchmarkId::from_parameter(solver.name()), |b| {
                b.iter(|| black_box(solver.solve(black_box(&problem)).is_ok()))
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = solvers
}
criterion_main!(benches);
