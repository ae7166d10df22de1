//! Which parameters each kind of error model has: their names, units and order, in one table.
//!
//! Everything sized by the parameters (covariance, correlation, the gate's counts, the planner,
//! the alignment's σ, the calibration file) asks the [`ModelKind`] for them instead of writing
//! their number down: a new kind of model adds a table here, not a count in every crate.

use serde::{Deserialize, Serialize};

/// One parameter of an error model, as the files and reports name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Parameter {
    /// The short name (`kx`, `θy`, `bz`).
    pub name: &'static str,
    /// The unit (empty for dimensionless scale factors).
    pub unit: &'static str,
}

const fn parameter(name: &'static str, unit: &'static str) -> Parameter {
    Parameter { name, unit }
}

/// Every parameter of every kind, in the one order all kinds share: scale factors `k` (1),
/// angles `θ` (rad), offsets `b` (nT), then the temperature terms `α` (1/°C, relative change of
/// `k`), `β` (nT/°C) and `γ` (rad/°C). Each kind's parameters are a prefix of it.
const ALL_PARAMETERS: [Parameter; 18] = [
    parameter("kx", ""),
    parameter("ky", ""),
    parameter("kz", ""),
    parameter("θx", "rad"),
    parameter("θy", "rad"),
    parameter("θz", "rad"),
    parameter("bx", "nT"),
    parameter("by", "nT"),
    parameter("bz", "nT"),
    parameter("αx", "1/°C"),
    parameter("αy", "1/°C"),
    parameter("αz", "1/°C"),
    parameter("βx", "nT/°C"),
    parameter("βy", "nT/°C"),
    parameter("βz", "nT/°C"),
    parameter("γx", "rad/°C"),
    parameter("γy", "rad/°C"),
    parameter("γz", "rad/°C"),
];

/// The first `N` entries of `table`.
const fn prefix<const N: usize, const M: usize>(table: &[Parameter; M]) -> [Parameter; N] {
    let mut out = [parameter("", ""); N];
    let mut i = 0;
    while i < N {
        out[i] = table[i];
        i += 1;
    }
    out
}

/// The nine parameters of the constant-temperature model `Bm = A(θ) K (Bt + b)`, in the order of
/// [`crate::ErrorModel::to_params`]: scale factors `k` (1), angles `θ` (rad), offsets `b` (nT).
pub const STATIC_PARAMETERS: [Parameter; 9] = prefix(&ALL_PARAMETERS);

/// The fifteen parameters of the `thermal` kind: the static nine (their values at T0), `α`
/// (1/°C) and `β` (nT/°C).
pub const THERMAL_PARAMETERS: [Parameter; 15] = prefix(&ALL_PARAMETERS);

/// The eighteen parameters of the `thermal-full` kind: `thermal`'s and `γ` (rad/°C).
pub const THERMAL_FULL_PARAMETERS: [Parameter; 18] = ALL_PARAMETERS;

/// The names of [`STATIC_PARAMETERS`], in order (`kx … bz`).
pub const PARAMETER_NAMES: [&str; STATIC_PARAMETERS.len()] = fields(&STATIC_PARAMETERS, false);
/// The units of [`STATIC_PARAMETERS`], in order.
pub const PARAMETER_UNITS: [&str; STATIC_PARAMETERS.len()] = fields(&STATIC_PARAMETERS, true);

/// The names (or units) of a table, as an array.
const fn fields<const N: usize>(table: &[Parameter; N], units: bool) -> [&'static str; N] {
    let mut out = [""; N];
    let mut i = 0;
    while i < N {
        out[i] = if units { table[i].unit } else { table[i].name };
        i += 1;
    }
    out
}

/// Which error model a fit estimates.
///
/// The static kinds (`Full`, `OffsetsOnly`) are fitted by the nine-parameter solver; the thermal
/// kinds (`Thermal`, `ThermalFull`, docs/model.md "Temperature") need each sample's probe
/// temperature and are fitted from the nine-parameter fit by the thermal solver. The thermal
/// variants serialise as the calibration file's `"model"` spells them (`thermal`,
/// `thermal_full`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ModelKind {
    /// The nine-parameter model: scale factors, non-orthogonality angles, offsets.
    #[default]
    Full,
    /// Offsets only (`K = 1`, `θ = 0`, three parameters): the reduced model for nearly
    /// single-axis data, such as straight survey lines. Its results carry the nine parameters of
    /// the full model, with `K` and `θ` held fixed.
    OffsetsOnly,
    /// `K(T)` and `b(T)`: fifteen parameters, [`THERMAL_PARAMETERS`], all estimated.
    #[serde(rename = "thermal")]
    Thermal,
    /// `K(T)`, `b(T)` and `θ(T)`: eighteen parameters, [`THERMAL_FULL_PARAMETERS`], all
    /// estimated.
    #[serde(rename = "thermal_full")]
    ThermalFull,
}

impl ModelKind {
    /// The parameters a result of this kind carries, in order (covariance, correlation and
    /// standard errors are indexed by it).
    pub const fn parameters(self) -> &'static [Parameter] {
        match self {
            ModelKind::Full | ModelKind::OffsetsOnly => &STATIC_PARAMETERS,
            ModelKind::Thermal => &THERMAL_PARAMETERS,
            ModelKind::ThermalFull => &THERMAL_FULL_PARAMETERS,
        }
    }

    /// How many parameters a result of this kind carries.
    pub const fn count(self) -> usize {
        self.parameters().len()
    }

    /// The indices (into [`ModelKind::parameters`]) of the parameters the fit estimates; the
    /// others are held fixed, with zero rows and columns in the covariance.
    pub const fn estimated(self) -> std::ops::Range<usize> {
        match self {
            // The offsets are the last three of the static model.
            ModelKind::OffsetsOnly => 6..STATIC_PARAMETERS.len(),
            ModelKind::Full | ModelKind::Thermal | ModelKind::ThermalFull => 0..self.count(),
        }
    }

    /// How many parameters the fit estimates.
    pub const fn estimated_count(self) -> usize {
        let r = self.estimated();
        r.end - r.start
    }

    /// The parameters' names, in order.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        self.parameters().iter().map(|p| p.name)
    }

    /// Whether the parameters move with the probe's temperature (`Thermal`, `ThermalFull`).
    pub const fn is_thermal(self) -> bool {
        matches!(self, ModelKind::Thermal | ModelKind::ThermalFull)
    }

    /// Whether the angles move with temperature (`γ`, `ThermalFull` only).
    pub const fn has_angle_terms(self) -> bool {
        matches!(self, ModelKind::ThermalFull)
    }

    /// The name as the command line's `--model` spells it (`full`, `offsets`, `thermal`,
    /// `thermal-full`).
    pub const fn flag_name(self) -> &'static str {
        match self {
            ModelKind::Full => "full",
            ModelKind::OffsetsOnly => "offsets",
            ModelKind::Thermal => "thermal",
            ModelKind::ThermalFull => "thermal-full",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_static_kinds_carry_k_theta_b() {
        for kind in [ModelKind::Full, ModelKind::OffsetsOnly] {
            assert_eq!(kind.count(), 9);
            let names: Vec<_> = kind.names().collect();
            assert_eq!(
                names,
                ["kx", "ky", "kz", "θx", "θy", "θz", "bx", "by", "bz"]
            );
            let units: Vec<_> = kind.parameters().iter().map(|p| p.unit).collect();
            assert_eq!(units, ["", "", "", "rad", "rad", "rad", "nT", "nT", "nT"]);
        }
        assert_eq!(
            PARAMETER_NAMES,
            ModelKind::Full.names().collect::<Vec<_>>()[..]
        );
        assert_eq!(PARAMETER_UNITS[8], "nT");
        assert_eq!(ModelKind::Full.estimated(), 0..9);
        assert_eq!(ModelKind::OffsetsOnly.estimated(), 6..9);
        assert_eq!(ModelKind::OffsetsOnly.estimated_count(), 3);
        let offsets = &ModelKind::OffsetsOnly.parameters()[ModelKind::OffsetsOnly.estimated()];
        assert!(offsets.iter().all(|p| p.unit == "nT"));
    }

    #[test]
    fn the_thermal_kinds_add_alpha_beta_gamma_after_the_static_nine() {
        assert_eq!(ModelKind::Thermal.count(), 15);
        assert_eq!(ModelKind::ThermalFull.count(), 18);
        for kind in [ModelKind::Thermal, ModelKind::ThermalFull] {
            assert_eq!(&kind.parameters()[..9], &STATIC_PARAMETERS[..]);
            assert_eq!(kind.estimated(), 0..kind.count());
            assert!(kind.is_thermal());
        }
        assert!(!ModelKind::Full.is_thermal() && !ModelKind::OffsetsOnly.is_thermal());
        let names: Vec<_> = ModelKind::ThermalFull.names().skip(9).collect();
        assert_eq!(
            names,
            ["αx", "αy", "αz", "βx", "βy", "βz", "γx", "γy", "γz"]
        );
        let units: Vec<_> = ModelKind::ThermalFull.parameters()[9..]
            .iter()
            .map(|p| p.unit)
            .collect();
        assert_eq!(
            units,
            [
                "1/°C", "1/°C", "1/°C", "nT/°C", "nT/°C", "nT/°C", "rad/°C", "rad/°C", "rad/°C"
            ]
        );
        assert!(!ModelKind::Thermal.has_angle_terms());
        assert_eq!(ModelKind::ThermalFull.flag_name(), "thermal-full");
        // The file's names; the static kinds keep their old serde names.
        assert_eq!(
            serde_json::to_string(&ModelKind::ThermalFull).unwrap(),
            "\"thermal_full\""
        );
        assert_eq!(serde_json::to_string(&ModelKind::Full).unwrap(), "\"Full\"");
    }
}
