//! Probe: faer QR timing on a tall matrix (development aid).
use std::time::Instant;
fn main() {
    for &(n, k) in &[(100_000usize, 11usize), (256, 11), (1024, 11)] {
        let a = faer::Mat::<f64>::from_fn(n, k, |i, j| ((i * 31 + j * 17) % 97) as f64 / 97.0);
        let reps = 100_000 / n;
        let t = Instant::now();
        for _ in 0..reps.max(1) {
            let q = a.qr();
            std::hint::black_box(q.R());
        }
        println!("{n}x{k}: {:.3} ms per 1e5 rows", 1e3 * t.elapsed().as_secs_f64() / reps.max(1) as f64 * (100_000.0 / n as f64) * reps.max(1) as f64 / reps.max(1) as f64);
    }
    let t = Instant::now();
    let a = faer::Mat::<f64>::from_fn(100_000, 11, |i, j| ((i * 31 + j * 17) % 97) as f64 / 97.0);
    println!("fill {:.3} ms", 1e3 * t.elapsed().as_secs_f64());
    std::hint::black_box(a);
}
