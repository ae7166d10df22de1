//! Throughput of the per-sample hot loops (rotate, gradient). Ignored by default; run with
//! `cargo test -p fluxcal-align --release --test suite throughput:: -- --ignored --nocapture`.

use std::hint::black_box;
use std::time::Instant;

use fluxcal_align::{Baselines, axis_angle_to_matrix, rotate_into};
use fluxcal_model::Vec3;

const N: usize = 1 << 16; // 64 Ki vectors (1.5 MiB in + out): stays in L2/L3, as a chunked apply would.

#[test]
#[ignore = "timing; run in release"]
fn rotate_and_gradient_throughput() {
    let r = axis_angle_to_matrix(&[0.3, -0.2, 0.9], 0.01);
    let input: Vec<Vec3> = (0..N)
        .map(|k| [k as f64, 1.0 - k as f64, 0.5 * k as f64])
        .collect();
    let mut out = vec![[0.0; 3]; N];
    let reps = 500;
    let t = Instant::now();
    for _ in 0..reps {
        assert!(rotate_into(black_box(&r), black_box(&input), &mut out));
        black_box(&mut out);
    }
    let rate = (N * reps) as f64 / t.elapsed().as_secs_f64();
    println!("rotate_into: {:.1} M vectors/s", rate / 1e6);

    let b = Baselines::new(&[
        [0.0; 3],
        [0.33, 0.0, 0.0],
        [0.67, 0.0, 0.0],
        [1.0, 0.0, 0.0],
    ])
    .unwrap();
    let probes: Vec<Vec<Vec3>> = (0..4).map(|_| input.clone()).collect();
    let views: Vec<&[Vec3]> = probes.iter().map(|p| p.as_slice()).collect();
    let mut bufs = vec![vec![[0.0; 3]; N]; 3];
    let t = Instant::now();
    for _ in 0..reps / 4 {
        let mut outs: Vec<&mut [Vec3]> = bufs.iter_mut().map(|v| v.as_mut_slice()).collect();
        b.gradients_into(black_box(&views), &mut outs).unwrap();
        black_box(&mut bufs);
    }
    let rate = (N * 3 * (reps / 4)) as f64 / t.elapsed().as_secs_f64();
    println!("gradients_into: {:.1} M gradient vectors/s", rate / 1e6);
}
