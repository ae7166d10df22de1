use fluxcal::pipeline::{CalibrateOptions, calibrate_session};
use fluxcal::sim::{LabConfig, simulate_lab};
#[test]
fn scratch() {
    for (att, n) in [(40usize, 4000usize), (40, 8000), (40, 12000), (50, 19900)] {
        let cfg = if n == 19900 { LabConfig::default_gradiometer() } else { LabConfig::default_gradiometer().with_attitude_count(att).with_samples_per_probe(n) };
        println!("dwell {} move {}", cfg.turntable.dwell_s, cfg.turntable.move_s);
        let t = std::time::Instant::now();
        let sim = simulate_lab(&cfg).unwrap();
        let t1 = t.elapsed();
        let o0 = CalibrateOptions { bootstrap_replicates: 0, ..Default::default() };
        let r = calibrate_session(&sim.session, &o0);
        let t2 = t.elapsed();
        let r2 = calibrate_session(&sim.session, &CalibrateOptions::default());
        let t3 = t.elapsed();
        match (r, r2) { (Ok(r), Ok(_)) => println!("{att} {n}: sim {t1:?} cal {:?} boot {:?}; rows {} plateaus {}", t2-t1, t3-t2, r.prepare.samples_fitted, r.prepare.plateaus_found),
        (e, _) => println!("{att} {n}: {:?}", e.err()) }
    }
}
