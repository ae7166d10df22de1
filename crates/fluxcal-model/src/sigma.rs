//! One-σ standard errors of the static model's parameters, in the calibration file's shape.

use serde::{Deserialize, Serialize};

use crate::mat3::Vec3;
use crate::model::ErrorModel;

/// One-σ standard errors of the error model's parameters, grouped and named as in the
/// calibration file (`std_error: { scale, theta, offset }`, docs/formats.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterSigma {
    /// Of the scale factors `(kx, ky, kz)`, dimensionless.
    pub scale: Vec3,
    /// Of the non-orthogonality angles `(θx, θy, θz)`, rad.
    pub theta: Vec3,
    /// Of the offsets `(bx, by, bz)`, nT.
    pub offset: Vec3,
}

impl ParameterSigma {
    /// The standard errors in the order of [`crate::STATIC_PARAMETERS`]
    /// (`kx, ky, kz, θx, θy, θz, bx, by, bz`; units 1, rad, nT).
    pub fn to_array(&self) -> [f64; ErrorModel::N_PARAMETERS] {
        ErrorModel {
            scale: self.scale,
            theta: self.theta,
            offset: self.offset,
        }
        .to_params()
    }

    /// The inverse of [`ParameterSigma::to_array`].
    pub fn from_array(s: &[f64; ErrorModel::N_PARAMETERS]) -> Self {
        let m = ErrorModel::from_params(s);
        ParameterSigma {
            scale: m.scale,
            theta: m.theta,
            offset: m.offset,
        }
    }

    /// The standard errors of a result's parameters, in the order of its kind
    /// ([`crate::ModelKind::parameters`]): the first [`ErrorModel::N_PARAMETERS`] are the
    /// static model's (those of further parameters are not kept here). `None` when there are
    /// fewer.
    pub fn from_slice(s: &[f64]) -> Option<Self> {
        Some(Self::from_array(
            s.get(..ErrorModel::N_PARAMETERS)?.try_into().ok()?,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    // Exact values copied, not computed: equality is the point.
    #[allow(clippy::float_cmp)]
    fn array_order_is_the_parameter_order() {
        let a: [f64; ErrorModel::N_PARAMETERS] = std::array::from_fn(|i| i as f64 + 0.5);
        let s = ParameterSigma::from_array(&a);
        assert_eq!(s.theta, [3.5, 4.5, 5.5]);
        assert_eq!(s.offset, [6.5, 7.5, 8.5]);
        assert_eq!(s.to_array(), a);
    }
}
