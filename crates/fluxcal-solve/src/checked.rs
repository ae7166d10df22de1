//! Fit options checked once, at the edge (linfa's `ParamGuard` habit): [`FitOptions::check`]
//! turns the plain options into [`CheckedFitOptions`], which the numerical code takes and never
//! re-checks.

use serde::{Deserialize, Serialize};

use crate::error::SolveError;
use crate::types::{FitOptions, Robust};

/// Which option of [`FitOptions`] (or which input) is out of range, for a caller to name its own
/// flag or field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum FitOption {
    /// [`FitOptions::max_iterations`].
    MaxIterations,
    /// [`FitOptions::tolerance`].
    Tolerance,
    /// The `k` of [`Robust::Huber`].
    HuberK,
    /// [`crate::Plausibility::scale_range`].
    ScaleRange,
    /// [`crate::Plausibility::max_abs_theta_rad`].
    MaxAbsTheta,
    /// [`crate::Plausibility::max_offset_over_field`].
    MaxOffsetOverField,
    /// [`crate::Plausibility::max_residual_over_field`].
    MaxResidualOverField,
    /// The grouping of the samples, [`crate::Samples::cluster`].
    Cluster,
    /// The measured noise of the rows, [`crate::RowNoise`].
    RowNoise,
    /// The probe's temperature per sample, [`crate::Samples::temperature_c`].
    Temperature,
    /// Robust re-weighting, [`FitOptions::robust`].
    Robust,
    /// Which model, [`FitOptions::model`].
    Model,
}

impl FitOption {
    /// The option's name in the library's messages.
    pub fn name(self) -> &'static str {
        match self {
            FitOption::MaxIterations => "max_iterations",
            FitOption::Tolerance => "tolerance",
            FitOption::HuberK => "huber k",
            FitOption::ScaleRange => "plausibility scale_range",
            FitOption::MaxAbsTheta => "plausibility max_abs_theta_rad",
            FitOption::MaxOffsetOverField => "plausibility max_offset_over_field",
            FitOption::MaxResidualOverField => "plausibility max_residual_over_field",
            FitOption::Cluster => "cluster",
            FitOption::RowNoise => "row noise",
            FitOption::Temperature => "temperature",
            FitOption::Robust => "robust",
            FitOption::Model => "model",
        }
    }
}

impl std::fmt::Display for FitOption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Options that passed [`FitOptions::check`]: every value in range. Only `check` makes one (and
/// `default`: the default options are in range, as a unit test checks).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CheckedFitOptions(FitOptions);

impl CheckedFitOptions {
    /// The options.
    pub fn get(&self) -> &FitOptions {
        &self.0
    }
}

impl FitOptions {
    /// Checks every option once: `tolerance` in (0, 1), at least one iteration when refining, a
    /// positive finite Huber `k`, and plausibility limits with `0 < min ≤ 1 ≤ max` and
    /// non-negative maxima. The error names the option ([`FitOption`]) and the accepted range.
    ///
    /// ```
    /// use fluxcal_solve::{FitOption, FitOptions, Robust, SolveError};
    /// let bad = FitOptions { robust: Some(Robust::Huber { k: -1.0 }), ..FitOptions::default() };
    /// let err = bad.check().unwrap_err();
    /// assert!(matches!(err, SolveError::InvalidOption { option: FitOption::HuberK, .. }));
    /// assert!(FitOptions::default().check().is_ok());
    /// ```
    pub fn check(&self) -> Result<CheckedFitOptions, SolveError> {
        let invalid =
            |option: FitOption, reason: String| SolveError::InvalidOption { option, reason };
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(invalid(
                FitOption::Tolerance,
                format!("{} must be in (0, 1); 1e-10 is the default", self.tolerance),
            ));
        }
        if self.refine && self.max_iterations == 0 {
            return Err(invalid(
                FitOption::MaxIterations,
                "0 must be at least 1 when refining; 50 is the default".into(),
            ));
        }
        if let Some(Robust::Huber { k }) = self.robust
            && !(k.is_finite() && k > 0.0)
        {
            return Err(invalid(
                FitOption::HuberK,
                format!("{k} must be a positive number; 1.345 is typical"),
            ));
        }
        if let Some(p) = &self.plausibility {
            let [lo, hi] = p.scale_range;
            let limits = [
                (
                    FitOption::ScaleRange,
                    lo > 0.0 && lo <= 1.0 && hi >= 1.0,
                    "must satisfy 0 < min ≤ 1 ≤ max; [0.5, 2] is the default",
                ),
                (
                    FitOption::MaxAbsTheta,
                    p.max_abs_theta_rad >= 0.0,
                    "must be ≥ 0 (0.3 is the default)",
                ),
                (
                    FitOption::MaxOffsetOverField,
                    p.max_offset_over_field >= 0.0,
                    "must be ≥ 0 (1 is the default)",
                ),
                (
                    FitOption::MaxResidualOverField,
                    p.max_residual_over_field >= 0.0,
                    "must be ≥ 0 (0.01 is the default)",
                ),
            ];
            if let Some((option, _, reason)) = limits.iter().find(|l| !l.1) {
                return Err(invalid(*option, format!("{p:?}: {reason}")));
            }
        }
        Ok(CheckedFitOptions(*self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Plausibility;

    #[test]
    fn each_out_of_range_option_is_named() {
        let base = FitOptions::default();
        let cases = [
            (
                FitOptions {
                    tolerance: 0.0,
                    ..base
                },
                FitOption::Tolerance,
            ),
            (
                FitOptions {
                    tolerance: f64::NAN,
                    ..base
                },
                FitOption::Tolerance,
            ),
            (
                FitOptions {
                    max_iterations: 0,
                    ..base
                },
                FitOption::MaxIterations,
            ),
            (
                FitOptions {
                    robust: Some(Robust::Huber { k: f64::INFINITY }),
                    ..base
                },
                FitOption::HuberK,
            ),
            (
                FitOptions {
                    plausibility: Some(Plausibility {
                        scale_range: [1.1, 2.0],
                        ..Plausibility::default()
                    }),
                    ..base
                },
                FitOption::ScaleRange,
            ),
            (
                FitOptions {
                    plausibility: Some(Plausibility {
                        max_abs_theta_rad: -1.0,
                        ..Plausibility::default()
                    }),
                    ..base
                },
                FitOption::MaxAbsTheta,
            ),
        ];
        for (options, want) in cases {
            match options.check() {
                Err(SolveError::InvalidOption { option, .. }) => assert_eq!(option, want),
                other => panic!("{options:?}: {other:?}"),
            }
        }
        assert_eq!(base.check(), Ok(CheckedFitOptions::default()));
        // Without refinement the iteration count is not used, so 0 is accepted.
        let linear = FitOptions {
            max_iterations: 0,
            refine: false,
            ..base
        };
        assert_eq!(linear.check().map(|c| *c.get()), Ok(linear));
    }
}
