"""fluxcal: scalar calibration of three-axis fluxgate magnetometers, alone or as the probes of an
inline gradiometer, with numpy arrays in and out.

A fluxgate's readings are ``Bm = A(θ) K (Bt + b)``: scale factors K (dimensionless),
non-orthogonality angles θ (rad) and offsets b (nT). Fitting them against a scalar reference
gives a calibration; applying it gives corrected vectors (nT, in the common frame), total fields
(nT) and gradients along the bar (nT/m). The numbers come from the Rust ``fluxcal`` library, the
same code as the ``fluxcal`` command line, so the files and arrays are the CLI's, bit for bit.

    result = fluxcal.fit(readings_nt, 50_000.0)      # (N, 3) readings, a known field
    cal = result.to_calibration("probe")
    out = cal.apply({"probe": survey_nt})            # {"corrected", "total", "gradient"}
"""

from __future__ import annotations

import json
import os
import warnings
from typing import Any

from . import _fluxcal
from ._errors import FaultError, FluxcalError, InputError, UnderdeterminedError
from ._fluxcal import Calibration, Fit, Parameters, fit, simulate_lab

__all__ = [
    "Calibration",
    "FaultError",
    "Fit",
    "FluxcalError",
    "FluxcalWarning",
    "InputError",
    "Parameters",
    "UnderdeterminedError",
    "apply_session",
    "calibrate",
    "columns",
    "fit",
    "plan",
    "simulate_lab",
]


class FluxcalWarning(UserWarning):
    """A doubt about a result that did not refuse it (what ``fluxcal calibrate`` prints as
    ``warning:``)."""


def calibrate(
    session_path: str | os.PathLike[str],
    *,
    mode: str | None = None,
    no_align: bool = False,
    report_dir: str | os.PathLike[str] | None = None,
    progress: bool = False,
    sensor: str | None = None,
    skip_invalid: bool = False,
) -> Calibration:
    """Calibrates every probe of a session (its RON description) in parallel against the common
    scalar reference and aligns them into one frame: ``fluxcal calibrate SESSION.ron``.

    ``mode``: which samples are fitted, ``"auto"`` (the session file's, itself auto by default),
    ``"plateaus"``, ``"static"`` or ``"all"`` (``--mode``). ``no_align``: do not align the probes
    (``--no-align``). ``report_dir``: also write the report there (``--report DIR``).
    ``progress``: print each step on stderr. ``sensor``: ``"fluxgate"`` or ``"mems"``, the
    plausibility limits (default: the session's ``sensor``). ``skip_invalid``: drop malformed
    rows (``--skip-invalid``). Doubts that did not refuse the result are ``FluxcalWarning``s.
    """
    cal, doubts = _fluxcal.calibrate(
        os.fspath(session_path),
        mode=mode,
        no_align=no_align,
        report_dir=None if report_dir is None else os.fspath(report_dir),
        progress=progress,
        sensor=sensor,
        skip_invalid=skip_invalid,
    )
    for doubt in doubts:
        warnings.warn(doubt, FluxcalWarning, stacklevel=2)
    return cal


def apply_session(
    cal: Calibration,
    survey_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    *,
    chunk_rows: int = 65_536,
    allow_unaligned: bool = False,
    allow_disagreement: bool = False,
    overwrite: bool = False,
) -> int:
    """Applies ``cal`` to every vector sample of a survey session (its RON description), chunk by
    chunk, and writes ``out_path`` (.csv or .parquet): ``fluxcal apply CAL --session SURVEY.ron
    --out OUT``, the same columns and values. Returns the rows written.

    Columns: ``t`` (s), per probe ``NAME_x, NAME_y, NAME_z`` (nT, common frame) and ``NAME_f``
    (total field, nT), per consecutive pair ``grad_A_B_x, _y, _z`` (nT/m).
    """
    return _fluxcal.apply_session(
        cal,
        os.fspath(survey_path),
        os.fspath(out_path),
        chunk_rows=chunk_rows,
        allow_unaligned=allow_unaligned,
        allow_disagreement=allow_disagreement,
        overwrite=overwrite,
    )


def plan(
    config_path: str | os.PathLike[str], attitudes: int, *, step_deg: float = 10.0
) -> dict[str, Any]:
    """The turntable attitudes that minimise the predicted σ of a lab calibration:
    ``fluxcal plan CONFIG.ron --attitudes N``. Returns ``{"config_ron": the planned configuration
    (what ``--out`` writes), "prediction": the predicted σ per probe and parameter (what
    ``--prediction`` writes)}``. ``step_deg``: the candidate grid's step, degrees."""
    config_ron, prediction = _fluxcal.plan(
        os.fspath(config_path), attitudes, step_deg=step_deg
    )
    return {"config_ron": config_ron, "prediction": json.loads(prediction)}


def columns(applied: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The arrays of ``Calibration.apply`` as the flat columns ``fluxcal apply`` writes (without
    ``t``): ``NAME_x, NAME_y, NAME_z, NAME_f`` per probe, then ``grad_A_B_x, _y, _z`` per pair."""
    flat: dict[str, Any] = {}
    for name, vectors in applied["corrected"].items():
        for k, axis in enumerate("xyz"):
            flat[f"{name}_{axis}"] = vectors[:, k]
        flat[f"{name}_f"] = applied["total"][name]
    for pair, gradient in applied["gradient"].items():
        for k, axis in enumerate("xyz"):
            flat[f"grad_{pair}_{axis}"] = gradient[:, k]
    return flat
