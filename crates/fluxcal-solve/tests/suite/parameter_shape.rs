//! The parameters belong to the model kind: a fit's covariance, correlation and standard errors
//! are sized and ordered by its kind's table, and held-fixed parameters have zero rows.

use crate::common::*;
use fluxcal_model::ModelKind;
use fluxcal_solve::{FitOptions, Reference, Samples, fit};

#[test]
fn covariance_and_correlation_follow_the_kind() {
    let s = simulate(
        &table1(),
        &random_directions(60, 7),
        &|_| 50_000.0,
        0.5,
        0.0,
        &mut rng(3),
    );
    let samples = Samples {
        vector_nt: &s.vector_nt,
        reference: Reference::Constant(50_000.0),
        cluster: None,
        temperature_c: None,
    };
    for kind in [ModelKind::Full, ModelKind::OffsetsOnly] {
        let options = FitOptions {
            model: kind,
            plausibility: None,
            ..FitOptions::default()
        };
        let f = fit(&samples, &options).expect("fit");
        assert_eq!(f.model_kind, kind);
        assert_eq!(f.covariance.dim(), kind.count(), "{kind:?}");
        assert_eq!(f.correlation.dim(), kind.count(), "{kind:?}");
        assert_eq!(f.std_error.to_array().len(), kind.count());
        for j in 0..kind.count() {
            let estimated = kind.estimated().contains(&j);
            let sigma = f.std_error.to_array()[j];
            assert_eq!(
                sigma > 0.0,
                estimated,
                "{kind:?} {}: σ {sigma}",
                kind.names().nth(j).unwrap()
            );
            assert!(
                (f.covariance[j][j].sqrt() - sigma).abs() <= 1e-12 * sigma,
                "{kind:?} parameter {j}"
            );
            let one = if estimated { 1.0 } else { 0.0 };
            assert!((f.correlation[j][j] - one).abs() < 1e-12, "{kind:?} {j}");
            for i in 0..kind.count() {
                assert!((f.correlation[i][j] - f.correlation[j][i]).abs() < 1e-14);
                if !estimated {
                    assert_eq!(f.covariance[i][j], 0.0, "held fixed: {kind:?} ({i}, {j})");
                }
            }
        }
    }
}
