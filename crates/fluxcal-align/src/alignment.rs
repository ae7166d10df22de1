//! `align`: each probe's rotation into the reference probe's frame, with its uncertainty and the
//! inter-probe differences before and after.

use fluxcal_model::linalg::mat_vec;
use fluxcal_model::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::{AlignError, Result};
use crate::procrustes::{cross_covariance, direction_spread_rad, wahba};
use crate::rotation::IDENTITY;
use crate::uncertainty::{information_matrix, rotation_covariance};

/// Fewer epochs leave no residual degrees of freedom worth the name (3 n − 3 ≥ 6).
pub const MIN_EPOCHS: usize = 3;

/// Options of [`align`]. `AlignOptions::default()` is right for a calibration session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AlignOptions {
    /// One weight per epoch (≥ 0, e.g. inverse variances up to a common factor), or `None` for equal
    /// weights. Epochs with weight 0 are ignored by the fit but still counted in the statistics.
    pub weights: Option<Vec<f64>>,
    /// The field directions seen by every probe must spread by at least this much (rad, see
    /// [`direction_spread_rad`]); below it the rotation about the mean direction is not determined.
    /// Default 0.01 rad (0.57°).
    pub min_direction_spread_rad: f64,
    /// Refuse a probe whose per-component residual σ after rotation exceeds this (nT). `None`
    /// (default) accepts any residual and reports it.
    pub max_residual_nt: Option<f64>,
}

impl Default for AlignOptions {
    fn default() -> Self {
        AlignOptions {
            weights: None,
            min_direction_spread_rad: 0.01,
            max_residual_nt: None,
        }
    }
}

impl AlignOptions {
    /// Checks the options that do not depend on the data.
    pub fn validate(&self) -> Result<()> {
        let s = self.min_direction_spread_rad;
        if !(s.is_finite() && (0.0..std::f64::consts::FRAC_PI_2).contains(&s)) {
            return Err(AlignError::InvalidOption {
                name: "min_direction_spread_rad",
                text: format!("{s} is outside [0, π/2) rad"),
            });
        }
        if let Some(m) = self.max_residual_nt
            && !(m.is_finite() && m > 0.0)
        {
            return Err(AlignError::InvalidOption {
                name: "max_residual_nt",
                text: format!("{m} must be a positive number of nT"),
            });
        }
        if let Some(w) = &self.weights {
            for (epoch, &value) in w.iter().enumerate() {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(AlignError::InvalidWeight { epoch, value });
                }
            }
        }
        Ok(())
    }
}

/// Statistics of `|B_i − B_ref|` over the epochs, nT.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DifferenceStats {
    /// `√(mean |B_i − B_ref|²)`, nT.
    pub rms_nt: f64,
    /// `max |B_i − B_ref|`, nT.
    pub max_nt: f64,
}

impl DifferenceStats {
    /// Statistics of `|a_k − b_k|` over paired vectors (zeros for empty input).
    pub fn of_differences(a: &[Vec3], b: &[Vec3]) -> Self {
        Self::of_norms(a.iter().zip(b).map(|(x, y)| {
            let d = [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        }))
    }

    /// RMS and maximum of a sequence of non-negative values (zeros for an empty one).
    pub(crate) fn of_norms(norms: impl Iterator<Item = f64>) -> Self {
        let (mut sum2, mut max, mut n) = (0.0, 0.0f64, 0usize);
        for x in norms {
            sum2 += x * x;
            max = max.max(x);
            n += 1;
        }
        DifferenceStats {
            rms_nt: if n > 0 { (sum2 / n as f64).sqrt() } else { 0.0 },
            max_nt: max,
        }
    }
}

/// The result of [`align`]; every vector has one entry per probe, in input order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Alignment {
    /// `R_i`, row-major, proper: `B_common = R_i · B_probe_i_calibrated`; `R_ref = I`.
    pub rotations: Vec<Mat3>,
    /// `σ_i = √tr cov_i`, rad: the RMS of the total angle error of `R_i` (0 for the reference).
    pub sigma_rad: Vec<f64>,
    /// Covariance of the small rotation vector δ (`R̂_i = exp([δ]×) R_i`, δ in the common frame), rad².
    pub rotation_covariance: Vec<Mat3>,
    /// Index of the reference probe.
    pub reference: usize,
    /// Per-component residual σ_r of `R_i b_i − b_ref`, nT (weighted, 3n − 3 degrees of freedom):
    /// the noise of probe i and the reference combined, plus anything a rotation cannot explain.
    pub residual_rms_nt: Vec<f64>,
    /// `|b_i − b_ref|` over all epochs before rotation.
    pub before: Vec<DifferenceStats>,
    /// `|R_i b_i − b_ref|` over all epochs after rotation (≈ √3 σ_r in RMS).
    pub after: Vec<DifferenceStats>,
}

impl Alignment {
    /// Number of probes.
    pub fn len(&self) -> usize {
        self.rotations.len()
    }

    /// Whether there are no probes (never true for a value returned by [`align`]).
    pub fn is_empty(&self) -> bool {
        self.rotations.is_empty()
    }
}

/// Rotations of all probes into the reference probe's frame (orthogonal Procrustes / Wahba).
///
/// `probes[i][k]` is probe i's scalar-calibrated vector (nT, its own frame) at epoch k; all probes
/// must share the epochs and the field must be uniform over the bar. For each probe the rotation
/// minimises `Σ_k w_k |b_ref,k − R b_i,k|²` over proper rotations (SVD of `H = Σ w b_ref b_iᵀ` with
/// the determinant fix), and its uncertainty is `cov = σ_r² (Σ w (|b_ref|² I − b_ref b_refᵀ))⁻¹`.
///
/// Refuses (never panics) when: there are no probes; `reference` is out of range; lengths differ;
/// any component is NaN/∞; fewer than [`MIN_EPOCHS`] epochs have positive weight; the weights are
/// invalid; a probe's directions spread less than `options.min_direction_spread_rad` (e.g. all
/// parallel); or a residual exceeds `options.max_residual_nt`.
pub fn align(probes: &[&[Vec3]], reference: usize, options: &AlignOptions) -> Result<Alignment> {
    options.validate()?;
    let weights = check_inputs(probes, reference, options)?;
    let w = weights.as_deref();
    for (probe, vectors) in probes.iter().enumerate() {
        let spread_rad = direction_spread_rad(vectors, w);
        if !(spread_rad >= options.min_direction_spread_rad && spread_rad > 0.0) {
            return Err(AlignError::Degenerate {
                probe,
                spread_rad,
                minimum_rad: options.min_direction_spread_rad,
            });
        }
    }

    let b_ref = probes[reference];
    let used = w.map_or(b_ref.len(), |w| w.iter().filter(|&&x| x > 0.0).count());
    // No underflow: `check_inputs` refused fewer than MIN_EPOCHS (3) epochs that count.
    let dof = (3 * used - 3) as f64;
    let information = information_matrix(b_ref, w);

    let mut out = Alignment {
        rotations: Vec::with_capacity(probes.len()),
        sigma_rad: Vec::with_capacity(probes.len()),
        rotation_covariance: Vec::with_capacity(probes.len()),
        reference,
        residual_rms_nt: Vec::with_capacity(probes.len()),
        before: Vec::with_capacity(probes.len()),
        after: Vec::with_capacity(probes.len()),
    };
    for (probe, b) in probes.iter().enumerate() {
        out.before.push(DifferenceStats::of_differences(b, b_ref));
        if probe == reference {
            out.rotations.push(IDENTITY);
            out.sigma_rad.push(0.0);
            out.rotation_covariance.push([[0.0; 3]; 3]);
            out.residual_rms_nt.push(0.0);
            out.after.push(DifferenceStats::default());
            continue;
        }
        let r = wahba(&cross_covariance(b_ref, b, w)).ok_or(AlignError::SvdFailed { probe })?;

        let mut weighted_sum2 = 0.0;
        let after =
            DifferenceStats::of_norms(b.iter().zip(b_ref).enumerate().map(|(k, (bi, br))| {
                let c = mat_vec(&r, bi);
                let d2 = (c[0] - br[0]).powi(2) + (c[1] - br[1]).powi(2) + (c[2] - br[2]).powi(2);
                weighted_sum2 += w.map_or(1.0, |w| w[k]) * d2;
                d2.sqrt()
            }));
        let sigma_r = (weighted_sum2 / dof).sqrt();
        if let Some(limit_nt) = options.max_residual_nt
            && sigma_r > limit_nt
        {
            return Err(AlignError::ResidualTooLarge {
                probe,
                rms_nt: sigma_r,
                limit_nt,
            });
        }
        // The spread check above makes J invertible; keep a typed error rather than trusting it.
        let (cov, sigma) =
            rotation_covariance(sigma_r, &information).ok_or(AlignError::Degenerate {
                probe: reference,
                spread_rad: direction_spread_rad(b_ref, w),
                minimum_rad: options.min_direction_spread_rad,
            })?;
        out.rotations.push(r);
        out.sigma_rad.push(sigma);
        out.rotation_covariance.push(cov);
        out.residual_rms_nt.push(sigma_r);
        out.after.push(after);
    }
    Ok(out)
}

/// Shape and finiteness checks; returns the weights normalised to mean 1 over the epochs that count,
/// so that σ_r is in nT for a unit-weight epoch.
fn check_inputs(
    probes: &[&[Vec3]],
    reference: usize,
    options: &AlignOptions,
) -> Result<Option<Vec<f64>>> {
    if probes.is_empty() {
        return Err(AlignError::NoProbes);
    }
    if reference >= probes.len() {
        return Err(AlignError::ReferenceOutOfRange {
            reference,
            probes: probes.len(),
        });
    }
    let expected = probes[reference].len();
    for (probe, vectors) in probes.iter().enumerate() {
        if vectors.len() != expected {
            return Err(AlignError::LengthMismatch {
                probe,
                len: vectors.len(),
                expected,
            });
        }
        for (epoch, v) in vectors.iter().enumerate() {
            if let Some(component) = v.iter().position(|x| !x.is_finite()) {
                return Err(AlignError::NonFinite {
                    probe,
                    epoch,
                    component,
                    value: v[component],
                });
            }
        }
    }
    let Some(w) = &options.weights else {
        if expected < MIN_EPOCHS {
            return Err(AlignError::TooFewEpochs {
                epochs: expected,
                minimum: MIN_EPOCHS,
            });
        }
        return Ok(None);
    };
    if w.len() != expected {
        return Err(AlignError::WeightsLength {
            len: w.len(),
            expected,
        });
    }
    let positive: Vec<f64> = w.iter().copied().filter(|&x| x > 0.0).collect();
    if positive.len() < MIN_EPOCHS {
        return Err(AlignError::TooFewEpochs {
            epochs: positive.len(),
            minimum: MIN_EPOCHS,
        });
    }
    let mean = positive.iter().sum::<f64>() / positive.len() as f64;
    if !(mean.is_finite() && mean > 0.0) {
        return Err(AlignError::InvalidOption {
            name: "weights",
            text: format!("mean positive weight {mean} cannot be normalised"),
        });
    }
    Ok(Some(w.iter().map(|x| x / mean).collect()))
}
