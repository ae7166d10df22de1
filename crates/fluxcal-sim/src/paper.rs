//! The paper's §4 simulation: one sensor, a constant field, attitudes from Eq. (18).

use std::path::Path;

use fluxcal_model::linalg::norm;
use fluxcal_model::{ErrorModel, Vec3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, each_finite, non_negative, positive, usable_data};
use crate::noise::Gaussian;

/// The text of `configs/paper-table1.ron`, embedded: the paper's Table 1 experiment.
pub const PAPER_TABLE1_RON: &str = include_str!("../../../configs/paper-table1.ron");

/// The paper's §4 experiment: a sensor with preset errors turned through a grid of attitudes in a
/// constant field of known magnitude.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperConfig {
    /// Magnitude of the constant field, nT (the paper: 5000).
    pub field_nt: f64,
    /// The attitudes, as the two angles of Eq. (18).
    pub attitudes: AttitudeGrid,
    /// The sensor's preset errors (the paper's Table 1).
    pub model: ErrorModel,
    /// Standard deviation of the Gaussian noise added to each axis of the reading, nT.
    #[serde(default)]
    pub vector_noise_nt: f64,
    /// Standard deviation of the Gaussian noise added to the reference magnitude, nT.
    #[serde(default)]
    pub reference_noise_nt: f64,
    /// Seed of the noise generator.
    #[serde(default)]
    pub seed: u64,
}

/// Every combination of the two angles of Eq. (18):
/// `Bt = B (cos α1 cos α2, cos α1 sin α2, sin α1)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttitudeGrid {
    /// α1, the angle between the field and the sensor's x–y plane, degrees (outer loop).
    pub alpha1_deg: Vec<f64>,
    /// α2, the angle of the field's projection on the x–y plane from the x axis, degrees
    /// (inner loop).
    pub alpha2_deg: Vec<f64>,
}

impl AttitudeGrid {
    /// The number of attitudes (`alpha1_deg.len() × alpha2_deg.len()`).
    pub fn len(&self) -> usize {
        self.alpha1_deg.len() * self.alpha2_deg.len()
    }

    /// Whether the grid has no attitude.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The attitudes `[α1, α2]` in degrees, α1 in the outer loop.
    pub fn angles_deg(&self) -> Vec<[f64; 2]> {
        let mut out = Vec::with_capacity(self.len());
        for &a1 in &self.alpha1_deg {
            for &a2 in &self.alpha2_deg {
                out.push([a1, a2]);
            }
        }
        out
    }
}

/// The true field, the readings and the reference of a paired simulation, one entry per attitude.
#[derive(Clone, Debug, PartialEq)]
pub struct PairedSimulation {
    /// The attitudes `[α1, α2]`, degrees.
    pub attitudes_deg: Vec<[f64; 2]>,
    /// The true field in the sensor's orthogonal frame, nT.
    pub true_field_nt: Vec<[f64; 3]>,
    /// The sensor's readings `A K (Bt + b)` plus noise, nT.
    pub vector_nt: Vec<[f64; 3]>,
    /// The reference magnitude `|Bt|` plus noise, nT.
    pub reference_nt: Vec<f64>,
    /// The error model the readings were made with.
    pub truth: ErrorModel,
}

impl PairedSimulation {
    /// `|Bm| − F` per attitude, nT: the total-field error before calibration.
    pub fn total_field_errors_nt(&self) -> Vec<f64> {
        self.vector_nt
            .iter()
            .zip(&self.reference_nt)
            .map(|(bm, f)| norm(bm) - f)
            .collect()
    }

    /// The largest `| |Bm| − F |` over the attitudes, nT (the paper's "maximum error" before
    /// correction).
    pub fn max_total_field_error_nt(&self) -> f64 {
        self.total_field_errors_nt()
            .iter()
            .fold(0.0, |m, e| m.max(e.abs()))
    }
}

impl PaperConfig {
    /// The paper's Table 1 experiment without noise: 5000 nT, α1 ∈ {−60, −20, 20, 60}°, α2 every
    /// 45° (32 attitudes), equal to [`PAPER_TABLE1_RON`].
    pub fn table1() -> Self {
        PaperConfig {
            field_nt: 5000.0,
            attitudes: AttitudeGrid {
                alpha1_deg: vec![-60.0, -20.0, 20.0, 60.0],
                alpha2_deg: vec![0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0],
            },
            model: ErrorModel {
                scale: [1.00566, 0.999516, 1.002954],
                theta: [0.026, -0.0014, 0.0035],
                offset: [130.242, 45.845, 20.39],
            },
            vector_noise_nt: 0.0,
            reference_noise_nt: 0.0,
            seed: 0,
        }
    }

    /// Parses a configuration from RON text; errors carry line and column.
    pub fn from_ron_str(text: &str) -> Result<Self> {
        ron::from_str(text).map_err(|e| SimError::parse("<string>", e))
    }

    /// Reads a configuration from a RON file; errors name the file, line and column.
    pub fn from_ron_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(SimError::io(path))?;
        ron::from_str(&text).map_err(|e| SimError::parse(path.display().to_string(), e))
    }

    /// Checks every value; [`simulate_paper`] calls it first.
    pub fn validate(&self) -> Result<()> {
        positive("field_nt", self.field_nt)?;
        if self.attitudes.is_empty() {
            return Err(SimError::NoAttitudes {
                parameter: "attitudes".into(),
            });
        }
        each_finite("attitudes.alpha1_deg", &self.attitudes.alpha1_deg)?;
        each_finite("attitudes.alpha2_deg", &self.attitudes.alpha2_deg)?;
        self.model
            .validate()
            .map_err(|source| SimError::InvalidModel {
                sensor: "model".into(),
                source,
            })?;
        non_negative("vector_noise_nt", self.vector_noise_nt)?;
        non_negative("reference_noise_nt", self.reference_noise_nt)?;
        Ok(())
    }
}

/// Runs the paper's §4 simulation: for each attitude the true field of Eq. (18), the reading
/// `model.measure(Bt)` plus per-axis noise, and the reference `B` plus noise.
pub fn simulate_paper(config: &PaperConfig) -> Result<PairedSimulation> {
    config.validate()?;
    let mut rng = StdRng::seed_from_u64(config.seed);
    let vector_noise = Gaussian::new(config.vector_noise_nt);
    let reference_noise = Gaussian::new(config.reference_noise_nt);
    let attitudes_deg = config.attitudes.angles_deg();
    let n = attitudes_deg.len();
    let mut sim = PairedSimulation {
        attitudes_deg,
        true_field_nt: Vec::with_capacity(n),
        vector_nt: Vec::with_capacity(n),
        reference_nt: Vec::with_capacity(n),
        truth: config.model,
    };
    for &[a1, a2] in &sim.attitudes_deg {
        let bt = eq18(config.field_nt, a1.to_radians(), a2.to_radians());
        let mut bm = config.model.measure(&bt);
        for c in &mut bm {
            *c += vector_noise.sample(&mut rng);
        }
        sim.true_field_nt.push(bt);
        sim.vector_nt.push(bm);
        // The reference sees the magnitude that was set, not |Bt| recomputed with rounding.
        sim.reference_nt
            .push(config.field_nt + reference_noise.sample(&mut rng));
    }
    usable_data(
        "vector readings",
        3,
        sim.vector_nt.iter().flatten().copied(),
    )?;
    usable_data("reference", 1, sim.reference_nt.iter().copied())?;
    Ok(sim)
}

/// Eq. (18): the field of magnitude `b` at angles α1 (from the x–y plane) and α2 (about z).
fn eq18(b: f64, alpha1_rad: f64, alpha2_rad: f64) -> Vec3 {
    let (s1, c1) = alpha1_rad.sin_cos();
    let (s2, c2) = alpha2_rad.sin_cos();
    [b * c1 * c2, b * c1 * s2, b * s1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_config_is_table1() {
        assert_eq!(
            PaperConfig::from_ron_str(PAPER_TABLE1_RON).unwrap(),
            PaperConfig::table1()
        );
        assert_eq!(PaperConfig::table1().attitudes.len(), 32);
    }

    #[test]
    fn noise_free_readings_correct_to_the_field_magnitude() {
        let sim = simulate_paper(&PaperConfig::table1()).unwrap();
        for (bm, bt) in sim.vector_nt.iter().zip(&sim.true_field_nt) {
            let corrected = sim.truth.correct(bm);
            assert!((norm(&corrected) - 5000.0).abs() < 1e-9, "{corrected:?}");
            for i in 0..3 {
                assert!((corrected[i] - bt[i]).abs() < 1e-9);
            }
        }
        assert!(sim.reference_nt.iter().all(|&f| f == 5000.0));
    }

    #[test]
    fn table1_worst_case_before_correction() {
        let sim = simulate_paper(&PaperConfig::table1()).unwrap();
        let worst = sim.max_total_field_error_nt();
        // Over a dense sphere of directions, for comparison with NOTES.md (~215 nT).
        let mut dense = PaperConfig::table1();
        dense.attitudes.alpha1_deg = (-90..=90).map(f64::from).collect();
        dense.attitudes.alpha2_deg = (0..360).map(f64::from).collect();
        let worst_dense = simulate_paper(&dense).unwrap().max_total_field_error_nt();
        println!(
            "Table 1 preset at 5000 nT: max | |Bm| − B0 | = {worst:.3} nT over the 32 attitudes, \
             {worst_dense:.3} nT over a 1° sphere (the paper quotes 405.1 nT)"
        );
        assert!(worst <= worst_dense + 1e-9);
        assert!((150.0..300.0).contains(&worst_dense), "{worst_dense}");
    }

    #[test]
    fn same_seed_same_noise() {
        let mut config = PaperConfig::table1();
        config.vector_noise_nt = 0.5;
        config.reference_noise_nt = 1.0;
        config.seed = 7;
        let a = simulate_paper(&config).unwrap();
        assert_eq!(a, simulate_paper(&config).unwrap());
        config.seed = 8;
        assert_ne!(a.vector_nt, simulate_paper(&config).unwrap().vector_nt);
    }

    #[test]
    fn bad_configs_are_refused_by_name() {
        let mut config = PaperConfig::table1();
        config.field_nt = f64::NAN;
        assert!(matches!(
            simulate_paper(&config),
            Err(SimError::InvalidParameter { .. })
        ));
        let mut config = PaperConfig::table1();
        config.attitudes.alpha2_deg.clear();
        assert!(matches!(
            simulate_paper(&config),
            Err(SimError::NoAttitudes { .. })
        ));
        let mut config = PaperConfig::table1();
        config.model.scale[2] = 0.0;
        assert!(matches!(
            simulate_paper(&config),
            Err(SimError::InvalidModel { .. })
        ));
        let mut config = PaperConfig::table1();
        config.vector_noise_nt = -1.0;
        let err = simulate_paper(&config).unwrap_err().to_string();
        assert!(err.contains("vector_noise_nt"), "{err}");
        let err = PaperConfig::from_ron_str("(field_nt: 5000.0,\n  attitudes: oops)").unwrap_err();
        assert!(matches!(err, SimError::Parse { line: 2, .. }), "{err}");
    }
}
