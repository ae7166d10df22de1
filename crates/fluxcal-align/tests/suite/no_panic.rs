//! The aligner's public functions on any shapes and numbers (NaN, ∞, 1e300, mismatched lengths,
//! out-of-range reference): a result or a typed error, never a panic.

use fluxcal_align::{
    AlignOptions, Baselines, align, angle_between, direction_spread_rad, matrix_to_axis_angle,
    rotation_angle, rotation_vector,
};
use proptest::prelude::*;

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -6e4..6e4f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(1e300),
        1 => Just(0.0),
    ]
}

fn vec3() -> impl Strategy<Value = [f64; 3]> {
    prop::array::uniform3(any_f64())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn align_never_panics(
        probes in prop::collection::vec(prop::collection::vec(vec3(), 0..8), 0..4),
        reference in 0usize..5,
        weights in prop::option::of(prop::collection::vec(any_f64(), 0..9)),
        spread in any_f64(),
        max_residual in prop::option::of(any_f64()),
    ) {
        let slices: Vec<&[[f64; 3]]> = probes.iter().map(Vec::as_slice).collect();
        let options = AlignOptions {
            weights,
            min_direction_spread_rad: spread,
            max_residual_nt: max_residual,
        };
        if let Ok(a) = align(&slices, reference, &options) {
            prop_assert_eq!(a.rotations.len(), probes.len());
        }
        for p in &probes {
            let _ = direction_spread_rad(p, options.weights.as_deref());
        }
    }

    #[test]
    fn gradients_never_panic(
        positions in prop::collection::vec(vec3(), 0..4),
        fields in prop::collection::vec(prop::collection::vec(vec3(), 0..5), 0..5),
        out_lengths in prop::collection::vec(0usize..5, 0..4),
    ) {
        let Ok(b) = Baselines::new(&positions) else { return Ok(()) };
        let slices: Vec<&[[f64; 3]]> = fields.iter().map(Vec::as_slice).collect();
        let _ = b.gradient_stats(&slices);
        let one_epoch: Vec<[f64; 3]> = fields.iter().filter_map(|f| f.first().copied()).collect();
        let _ = b.gradients(&one_epoch);
        let mut outs: Vec<Vec<[f64; 3]>> = out_lengths.iter().map(|&n| vec![[0.0; 3]; n]).collect();
        let mut out_slices: Vec<&mut [[f64; 3]]> = outs.iter_mut().map(Vec::as_mut_slice).collect();
        let _ = b.gradients_into(&slices, &mut out_slices);
    }

    #[test]
    fn rotation_helpers_never_panic(m in prop::array::uniform3(vec3()), n in prop::array::uniform3(vec3())) {
        let _ = (rotation_vector(&m), matrix_to_axis_angle(&m), rotation_angle(&m), angle_between(&m, &n));
    }
}
