"""Type stubs of the native module `fluxcal._fluxcal` (Rust, over the `fluxcal` facade).

Units: readings and offsets in nT (counts for readings in counts), scale factors dimensionless,
angles in rad, positions in m, gradients in nT/m, times in s.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Literal, TypedDict

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
Float64Array = npt.NDArray[np.float64]

class Parameters:
    """Three (3,) arrays with the names of the error model's parameters."""

    @property
    def scale(self) -> Float64Array:
        """Of the scale factors (kx, ky, kz), dimensionless."""
    @property
    def theta(self) -> Float64Array:
        """Of the non-orthogonality angles (θx, θy, θz), rad."""
    @property
    def offset(self) -> Float64Array:
        """Of the offsets (bx, by, bz), nT (counts for readings in counts)."""

class Fit:
    """One fitted probe (``fluxcal.fit``)."""

    @property
    def scale(self) -> Float64Array:
        """Scale factors (kx, ky, kz), dimensionless, shape (3,)."""
    @property
    def theta(self) -> Float64Array:
        """Non-orthogonality angles (θx, θy, θz), rad, shape (3,)."""
    @property
    def offset(self) -> Float64Array:
        """Offsets (bx, by, bz), nT, shape (3,)."""
    @property
    def std_error(self) -> Parameters:
        """One-σ standard errors, with the same names and units."""
    @property
    def correlation(self) -> Float64Array:
        """Correlation of the parameters, (n, n), order kx, ky, kz, θx, θy, θz, bx, by, bz."""
    @property
    def residual_rms_nt(self) -> float:
        """RMS of the total-field error after correction, nT."""
    @property
    def residual_max_nt(self) -> float:
        """Largest total-field error after correction, nT."""
    @property
    def sigma_nt(self) -> float:
        """Residual standard deviation σ̂, nT."""
    @property
    def iterations(self) -> int:
        """Gauss-Newton iterations taken."""
    @property
    def stop(self) -> str:
        """How the iteration stopped, as the calibration file says it (``StepTolerance``, …)."""
    @property
    def n_samples(self) -> int:
        """Samples fitted."""
    @property
    def model(self) -> Literal["full", "offsets"]:
        """Which parameters were estimated."""
    def to_calibration(self, name: str) -> Calibration:
        """The calibration file ``fluxcal fit --name NAME`` writes for this fit."""

class SensorEntry(TypedDict):
    scale: Float64Array
    theta: Float64Array
    offset: Float64Array
    std_error: Parameters
    correlation: Float64Array
    sigma_nt: float | None
    alignment: Float64Array | None
    alignment_sigma_rad: float | None
    position: Float64Array | None
    model: Literal["full", "offsets"]
    n_samples: int
    residual_rms_nt: float
    sensor: str | None
    units: str | None

class Applied(TypedDict):
    corrected: dict[str, Float64Array]
    total: dict[str, Float64Array]
    gradient: dict[str, Float64Array]

class Calibration:
    """A calibration file in memory."""

    @staticmethod
    def load(path: str | os.PathLike[str]) -> Calibration:
        """Reads a calibration file (.json or .ron), checking every entry as ``fluxcal apply``."""
    @staticmethod
    def from_text(text: str, format: Literal["json", "ron"] = "json") -> Calibration:
        """Parses the text of a calibration file."""
    def save(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
        """Writes the file atomically, JSON or RON by the extension: the CLI's bytes."""
    def to_text(self, format: Literal["json", "ron"] = "json") -> str:
        """The file's text: what ``save`` writes."""
    @property
    def names(self) -> list[str]:
        """The probes, in the file's order (along the bar)."""
    @property
    def reference_sensor(self) -> str | None:
        """The probe whose frame is the common frame (gradiometers)."""
    @property
    def sensors(self) -> dict[str, SensorEntry]:
        """Name → the probe's parameters, σ, alignment and position."""
    def apply(
        self,
        vectors: Mapping[str, ArrayLike] | Sequence[ArrayLike] | ArrayLike,
        *,
        temperatures: ArrayLike | None = None,
        positions: Sequence[Sequence[float]] | None = None,
    ) -> Applied:
        """Corrected vectors (N, 3) and totals (N,) per probe, nT in the common frame, and
        gradients (N, 3) per consecutive pair, nT/m: bit for bit what ``fluxcal apply`` writes.

        ``vectors``: probe name → (N, 3) readings in nT (the mapping's order is the order along
        the bar), a sequence of arrays in the file's order, or one array for one probe.
        ``positions`` (m), when given, must agree with the file's. ``temperatures``: refused
        (the calibration file holds no temperature model)."""

def fit(
    vectors: ArrayLike,
    reference: ArrayLike | float,
    *,
    model: Literal["full", "offsets"] = "full",
    sensor: Literal["fluxgate", "mems"] | None = "fluxgate",
    robust: Literal["huber"] | None = None,
    units: Literal["nT", "uT", "G", "counts"] | None = None,
    huber_k: float | None = None,
) -> Fit:
    """Fits one probe from paired samples: ``fluxcal fit``.

    ``vectors``: (N, 3) readings (x, y, z), any strides (a C-contiguous float64 array is not
    copied). ``reference``: the scalar reference's total field per row, (N,), or one known field;
    a column whose values are all the same is fitted as one known field. Both in ``units``
    (default nT: a field outside 1 000–100 000 nT is then refused naming the unit it looks
    like). ``sensor``: the plausibility limits checked (None: no check). ``robust="huber"``
    re-weights outliers (threshold ``huber_k``, default 1.345). The GIL is released while the
    fit runs."""

def calibrate(
    session_path: str,
    *,
    mode: Literal["auto", "plateaus", "static", "all"] | None = None,
    no_align: bool = False,
    report_dir: str | None = None,
    progress: bool = False,
    sensor: Literal["fluxgate", "mems"] | None = None,
    skip_invalid: bool = False,
) -> tuple[Calibration, list[str]]:
    """``fluxcal calibrate`` (``fluxcal.calibrate`` turns the doubts into warnings)."""

def apply_session(
    cal: Calibration,
    survey_path: str,
    out_path: str,
    *,
    chunk_rows: int = 65536,
    allow_unaligned: bool = False,
    allow_disagreement: bool = False,
    overwrite: bool = False,
) -> int:
    """``fluxcal apply``; returns the rows written."""

def simulate_lab(
    config_path: str | os.PathLike[str], out_dir: str | os.PathLike[str], *, seed: int | None = None
) -> Path:
    """``fluxcal simulate lab --config CONFIG --out-dir DIR``: a laboratory gradiometer session
    (session.ron, fluxgates.csv, scalar.csv, truth.ron); returns the session description's path."""

def plan(config_path: str, attitudes: int, *, step_deg: float = 10.0) -> tuple[str, str]:
    """``fluxcal plan``: (the planned configuration, RON; the prediction, JSON)."""
