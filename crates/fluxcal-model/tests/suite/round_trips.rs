//! Property tests: every conversion of the model comes back to where it started.

use fluxcal_model::linalg::{mat_mul, norm};
use fluxcal_model::{ErrorModel, Quadric};
use proptest::prelude::*;

fn model() -> impl Strategy<Value = ErrorModel> {
    (
        prop::array::uniform3(0.8f64..1.25),
        prop::array::uniform3(-0.2f64..0.2),
        prop::array::uniform3(-2000.0f64..2000.0),
    )
        .prop_map(|(scale, theta, offset)| ErrorModel {
            scale,
            theta,
            offset,
        })
}

fn field() -> impl Strategy<Value = [f64; 3]> {
    prop::array::uniform3(-60_000.0f64..60_000.0)
}

fn close(a: &[f64], b: &[f64], rel: f64) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= rel * x.abs().max(y.abs()).max(1.0))
}

proptest! {
    #[test]
    fn measure_then_correct_is_identity(m in model(), bt in field()) {
        let back = m.correct(&m.measure(&bt));
        prop_assert!(close(&back, &bt, 1e-11), "{back:?} vs {bt:?}");
    }

    #[test]
    fn correction_matrix_inverts_sensitivity(m in model()) {
        let p = mat_mul(&m.correction_matrix(), &m.sensitivity_matrix());
        for (i, row) in p.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                let want = if i == j { 1.0 } else { 0.0 };
                prop_assert!((v - want).abs() < 1e-13);
            }
        }
    }

    #[test]
    fn sensitivity_round_trip(m in model()) {
        let back = ErrorModel::from_sensitivity(&m.sensitivity_matrix(), m.offset).unwrap();
        prop_assert!(close(&back.to_params(), &m.to_params(), 1e-12), "{back:?} vs {m:?}");
    }

    #[test]
    fn correction_round_trip(m in model()) {
        let back = ErrorModel::from_correction(&m.correction_matrix(), m.offset).unwrap();
        prop_assert!(close(&back.to_params(), &m.to_params(), 1e-12));
    }

    #[test]
    fn quadric_round_trip(m in model()) {
        let q = m.quadric();
        let back = ErrorModel::from_quadric(&q).unwrap();
        prop_assert!(close(&back.to_params(), &m.to_params(), 1e-9), "{back:?} vs {m:?}");
        let resid = q.constraint_residual().unwrap();
        prop_assert!(resid.abs() <= 1e-9 * q.c[9].max(1.0));
    }

    #[test]
    fn quadric_is_squared_true_field(m in model(), bt in field()) {
        let bm = m.measure(&bt);
        let q = m.quadric().eval(&bm);
        let want = norm(&bt).powi(2);
        prop_assert!((q - want).abs() <= 1e-9 * want.max(1.0), "{q} vs {want}");
    }

    #[test]
    fn params_round_trip(m in model()) {
        prop_assert_eq!(ErrorModel::from_params(&m.to_params()), m);
    }

    #[test]
    fn quadric_parts_round_trip(c in prop::array::uniform10(-10.0f64..10.0)) {
        let q = Quadric { c };
        let back = Quadric::from_parts(&q.quadratic_part(), &q.linear_part(), q.c[9]);
        prop_assert!(close(&back.c, &q.c, 1e-15));
    }
}

#[test]
fn a_non_ellipsoid_is_refused() {
    let q = Quadric {
        c: [1.0, -1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    };
    assert!(ErrorModel::from_quadric(&q).is_err());
}

/// Files written before the calibration file's names were adopted (`theta_rad`, `offset_nt`)
/// still load, to the same model as the current names (`theta`, `offset`).
#[test]
fn old_field_names_still_load() {
    let new: ErrorModel = ron::from_str(
        "(scale: (1.1, 0.9, 1.0), theta: (0.01, -0.02, 0.03), offset: (5.0, -6.0, 7.0))",
    )
    .unwrap();
    let old: ErrorModel = ron::from_str(
        "(scale: (1.1, 0.9, 1.0), theta_rad: (0.01, -0.02, 0.03), offset_nt: (5.0, -6.0, 7.0))",
    )
    .unwrap();
    assert_eq!(old, new);
    assert_eq!(new.theta, [0.01, -0.02, 0.03]);
    assert_eq!(new.offset, [5.0, -6.0, 7.0]);
    let written = ron::to_string(&new).unwrap();
    assert!(
        written.contains("theta:") && written.contains("offset:"),
        "{written}"
    );
}
