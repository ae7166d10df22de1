//! A session calibration against the truth of the simulation that made the session: how far each
//! estimate is from its true value in units of its own σ, and how far each alignment rotation is
//! from the true one. This is what `fluxcal demo` prints.

use fluxcal_sim::LabTruth;

use crate::pipeline::SessionCalibration;

/// One probe's estimates against the truth.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeVsTruth {
    /// The probe's name.
    pub name: String,
    /// `(estimate − truth) / σ` per parameter, in the order of the fit's parameters
    /// ([`fluxcal_model::ModelKind::parameters`]) (|z| ≤ 4
    /// expected).
    pub z: Vec<f64>,
    /// The largest |z|.
    pub max_abs_z: f64,
    /// The parameter of the largest |z|, one of the fit's parameters.
    pub worst_parameter: &'static str,
}

/// One probe's alignment rotation against the true one, `R = Q_refᵀ Q_i`.
#[derive(Clone, Debug, PartialEq)]
pub struct AlignmentVsTruth {
    /// The probe's name.
    pub name: String,
    /// The angle of the true rotation, rad.
    pub true_angle_rad: f64,
    /// The angle between the estimated and the true rotation, rad.
    pub error_rad: f64,
    /// The estimate's σ, rad.
    pub sigma_rad: f64,
}

/// A session calibration against the simulation's truth.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthComparison {
    /// Per probe, in session order.
    pub probes: Vec<ProbeVsTruth>,
    /// Per probe, when the probes were aligned.
    pub alignment: Option<Vec<AlignmentVsTruth>>,
}

/// How far each estimate of `result` is from `truth`, in units of its own σ, and the alignment
/// error.
pub fn compare_with_truth(result: &SessionCalibration, truth: &LabTruth) -> TruthComparison {
    let mut probes = Vec::new();
    for (fit, probe) in result.fits.iter().zip(&truth.probes) {
        let (est, want) = (fit.model.to_params(), probe.model.to_params());
        let sigma = fit.std_error.to_array();
        let z: Vec<f64> = (0..est.len())
            .map(|j| (est[j] - want[j]) / sigma[j])
            .collect();
        let (worst, zmax) = z
            .iter()
            .enumerate()
            .map(|(j, v)| (j, v.abs()))
            .fold((0, 0.0), |acc, (j, v)| if v > acc.1 { (j, v) } else { acc });
        probes.push(ProbeVsTruth {
            name: probe.name.clone(),
            z,
            max_abs_z: zmax,
            worst_parameter: fit.model_kind.parameters()[worst].name,
        });
    }
    let alignment = result.alignment.as_ref().map(|a| {
        let wanted = truth.true_rotations(a.reference);
        truth
            .probes
            .iter()
            .zip(&wanted)
            .enumerate()
            .map(|(i, (probe, want))| AlignmentVsTruth {
                name: probe.name.clone(),
                true_angle_rad: fluxcal_align::rotation_angle(want),
                error_rad: fluxcal_align::angle_between(&a.rotations[i], want),
                sigma_rad: a.sigma_rad[i],
            })
            .collect()
    });
    TruthComparison { probes, alignment }
}
