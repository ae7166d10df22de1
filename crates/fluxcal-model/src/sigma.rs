//! One-σ standard errors of the nine parameters, in the calibration file's shape.

use serde::{Deserialize, Serialize};

use crate::mat3::Vec3;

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
    /// The nine standard errors in the order of [`crate::PARAMETER_NAMES`]
    /// (`kx, ky, kz, θx, θy, θz, bx, by, bz`; units 1, rad, nT).
    pub fn to_array(&self) -> [f64; 9] {
        let (k, t, b) = (self.scale, self.theta, self.offset);
        [k[0], k[1], k[2], t[0], t[1], t[2], b[0], b[1], b[2]]
    }

    /// The inverse of [`ParameterSigma::to_array`].
    pub fn from_array(s: &[f64; 9]) -> Self {
        ParameterSigma {
            scale: [s[0], s[1], s[2]],
            theta: [s[3], s[4], s[5]],
            offset: [s[6], s[7], s[8]],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    // Exact values copied, not computed: equality is the point.
    #[allow(clippy::float_cmp)]
    fn array_order_is_the_parameter_order() {
        let a: [f64; 9] = std::array::from_fn(|i| i as f64 + 0.5);
        let s = ParameterSigma::from_array(&a);
        assert_eq!(s.theta, [3.5, 4.5, 5.5]);
        assert_eq!(s.offset, [6.5, 7.5, 8.5]);
        assert_eq!(s.to_array(), a);
    }
}
