//! Gradients along the bar from aligned probes (fixed seeds).

use crate::common::{FIELD_NT, session};
use fluxcal_align::{AlignOptions, Baselines, align, gradient_stats};
use fluxcal_model::Vec3;
use fluxcal_model::linalg::{mat_t_vec, mat_vec};

const POSITIONS: [Vec3; 4] = [
    [0.0, 0.0, 0.0],
    [0.33, 0.0, 0.0],
    [0.67, 0.0, 0.0],
    [1.0, 0.0, 0.0],
];

#[test]
fn a_linear_field_gradient_is_recovered_after_alignment() {
    // Align on a uniform-field session, then measure a field with a known constant gradient G.
    let s = session(31, 4, 50, 0.0);
    let a = align(&s.views(), 0, &AlignOptions::default()).unwrap();
    let g = [[25.0, -4.0, 1.0], [-4.0, -10.0, 3.0], [1.0, 3.0, -15.0]]; // nT/m, traceless, symmetric
    let b0 = [21000.0, 1500.0, 44000.0];
    // Probe i reads Q_iᵀ B(p_i) in its own frame; rotate with the alignment into the common frame
    // (= the reference probe's frame: there the gradient is Q_refᵀ G along Q_refᵀ d).
    let probe_fields: Vec<Vec3> = (0..4)
        .map(|i| {
            let gp = mat_vec(&g, &POSITIONS[i]);
            mat_t_vec(&s.mounts[i], &[b0[0] + gp[0], b0[1] + gp[1], b0[2] + gp[2]])
        })
        .collect();
    let common: Vec<Vec3> = (0..4)
        .map(|i| mat_vec(&a.rotations[i], &probe_fields[i]))
        .collect();
    let grads = fluxcal_align::gradients(&POSITIONS, &common).unwrap();
    for gr in &grads {
        let d = gr.baseline_m;
        let l = gr.baseline_length_m;
        let expect = mat_t_vec(&s.mounts[0], &mat_vec(&g, &[d[0] / l, d[1] / l, d[2] / l]));
        for c in 0..3 {
            assert!(
                (gr.gradient_nt_per_m[c] - expect[c]).abs() < 1e-9,
                "pair {:?}: {:?} vs {expect:?}",
                gr.pair,
                gr.gradient_nt_per_m
            );
        }
    }
}

#[test]
fn uniform_field_gradient_drops_to_the_noise_after_alignment() {
    let sigma = 0.3;
    let s = session(41, 4, 50, sigma);
    let views = s.views();
    let a = align(&views, 0, &AlignOptions::default()).unwrap();
    let report = gradient_stats(&POSITIONS, &views, &a).unwrap();
    assert_eq!(report.len(), 3);
    for c in &report {
        let l = c.before.baseline_length_m;
        println!(
            "pair {:?} (L = {l:.2} m): before {:.1} nT/m rms / {:.1} max, after {:.3} nT/m rms / {:.3} max",
            c.before.pair,
            c.before.rms_nt_per_m,
            c.before.max_nt_per_m,
            c.after.rms_nt_per_m,
            c.after.max_nt_per_m
        );
        assert!(c.before.rms_nt_per_m > 100.0);
        // Two probes' noise, three components: √6 σ / L, plus the small residual rotation error.
        let expect = 6.0f64.sqrt() * sigma / l;
        assert!(
            c.after.rms_nt_per_m < 1.3 * expect,
            "{} vs {expect}",
            c.after.rms_nt_per_m
        );
    }
    let _ = FIELD_NT;
}

#[test]
fn batch_gradients_write_into_caller_buffers() {
    let s = session(51, 4, 1000, 0.1);
    let b = Baselines::new(&POSITIONS).unwrap();
    let views = s.views();
    let mut bufs = vec![vec![[0.0; 3]; 1000]; 3];
    let mut outs: Vec<&mut [Vec3]> = bufs.iter_mut().map(|v| v.as_mut_slice()).collect();
    b.gradients_into(&views, &mut outs).unwrap();
    for k in [0, 517, 999] {
        let single = b
            .gradients(&[views[0][k], views[1][k], views[2][k], views[3][k]])
            .unwrap();
        for p in 0..3 {
            assert_eq!(single[p].gradient_nt_per_m, bufs[p][k]);
        }
    }
}
