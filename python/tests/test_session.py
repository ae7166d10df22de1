"""`calibrate`, `Calibration.apply`, `apply_session`, `simulate_lab` and `plan` against the CLI."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import fluxcal
from conftest import REPO

CONFIG = REPO / "configs" / "lab-gradiometer.ron"


@pytest.fixture(scope="session")
def calibrated(lab_dir, cli, tmp_path_factory):
    """The lab session calibrated by the CLI and by the package."""
    root = tmp_path_factory.mktemp("calibrated")
    cli("calibrate", lab_dir / "session.ron", "--out", root / "cli.json")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cal = fluxcal.calibrate(lab_dir / "session.ron")
    return root, cal


def test_calibrate_writes_the_cli_bytes(calibrated):
    root, cal = calibrated
    cal.save(root / "py.json")
    assert (root / "py.json").read_bytes() == (root / "cli.json").read_bytes()
    # The CLI's file and the package's read back alike (JSON's reader rounds some last digits,
    # so a file read back is compared with a file read back).
    assert fluxcal.Calibration.load(root / "cli.json") == fluxcal.Calibration.load(root / "py.json")
    assert cal.names == ["p1", "p2", "p3", "p4"]
    p2 = cal.sensors["p2"]
    assert p2["alignment"].shape == (3, 3) and p2["position"].tolist() == [0.33, 0.0, 0.0]
    assert p2["sensor"] == "fluxgate" and p2["std_error"].offset.shape == (3,)
    with pytest.raises(fluxcal.InputError, match="exists"):
        cal.save(root / "py.json")
    cal.save(root / "py.json", overwrite=True)
    cal.save(root / "py.ron")
    assert fluxcal.Calibration.from_text((root / "py.ron").read_text(), "ron") == cal


def test_calibrate_options_are_the_cli_flags(lab_dir, cli, tmp_path):
    cli("calibrate", lab_dir / "session.ron", "--no-align", "--mode", "static",
        "--out", tmp_path / "cli.json")
    cal = fluxcal.calibrate(lab_dir / "session.ron", no_align=True, mode="static",
                            report_dir=tmp_path / "report")
    assert cal.to_text() == (tmp_path / "cli.json").read_text()
    assert (tmp_path / "report" / "index.html").exists()
    assert cal.sensors["p2"]["alignment"] is None


def test_apply_to_arrays_is_bit_for_bit_fluxcal_apply(calibrated, lab_dir, cli):
    root, _ = calibrated
    cal = fluxcal.Calibration.load(root / "cli.json")
    out = root / "applied.csv"
    cli("apply", root / "cli.json", "--session", lab_dir / "session.ron", "--out", out)
    table = np.genfromtxt(out, delimiter=",", names=True)
    raw = np.loadtxt(lab_dir / "fluxgates.csv", delimiter=",", skiprows=1)
    readings = {name: raw[:, 1 + 3 * i: 4 + 3 * i] for i, name in enumerate(cal.names)}
    applied = cal.apply(readings)
    assert set(applied) == {"corrected", "total", "gradient"}
    assert list(applied["gradient"]) == ["p1_p2", "p2_p3", "p3_p4"]
    flat = fluxcal.columns(applied)
    assert list(flat) == list(table.dtype.names[1:])
    for column, values in flat.items():
        assert np.array_equal(values, table[column]), column
    assert applied["corrected"]["p1"].shape == (len(raw), 3)
    # A sequence in the file's order is the same; positions that disagree are refused.
    again = cal.apply([readings[n] for n in cal.names])
    assert np.array_equal(again["gradient"]["p3_p4"], applied["gradient"]["p3_p4"])
    moved = [[0.0, 0, 0], [0.4, 0, 0], [0.67, 0, 0], [1.0, 0, 0]]
    with pytest.raises(fluxcal.InputError, match="probe p2 is given at"):
        cal.apply(readings, positions=moved)


def test_apply_refuses_wrong_arrays_naming_them(calibrated):
    _, cal = calibrated
    good = np.full((10, 3), 20_000.0)
    with pytest.raises(ValueError, match=r'^vectors\["p2"\]: shape \(10, 2\)'):
        cal.apply({"p1": good, "p2": good[:, :2]})
    with pytest.raises(ValueError, match=r'^vectors\["p2"\]: 9 rows'):
        cal.apply({"p1": good, "p2": good[:9]})
    with pytest.raises(fluxcal.InputError, match="p9"):
        cal.apply({"p9": good})
    with pytest.raises(ValueError, match="one array for a calibration of 4 probes"):
        cal.apply(good)
    with pytest.raises(ValueError, match="temperatures"):
        cal.apply({"p1": good}, temperatures=np.zeros(10))


def test_apply_session_writes_the_cli_file(calibrated, lab_dir, cli):
    root, cal = calibrated
    cli("apply", root / "cli.json", "--session", lab_dir / "session.ron",
        "--out", root / "cli.parquet")
    cal = fluxcal.Calibration.load(root / "cli.json")
    rows = fluxcal.apply_session(cal, lab_dir / "session.ron", root / "py.parquet")
    assert rows == 19_900
    assert (root / "py.parquet").read_bytes() == (root / "cli.parquet").read_bytes()
    unaligned = fluxcal.calibrate(lab_dir / "session.ron", no_align=True)
    with pytest.raises(fluxcal.FaultError, match="not aligned") as refused:
        fluxcal.apply_session(unaligned, lab_dir / "session.ron", root / "u.parquet")
    assert refused.value.hint == "allow_unaligned=True writes the gradients anyway"
    assert not (root / "u.parquet").exists()


def test_missing_files_and_bad_options_are_input_errors(tmp_path):
    with pytest.raises(fluxcal.InputError, match="nothing.ron"):
        fluxcal.calibrate(tmp_path / "nothing.ron")
    with pytest.raises(fluxcal.InputError, match="nothing.json"):
        fluxcal.Calibration.load(tmp_path / "nothing.json")
    with pytest.raises(ValueError, match="^mode: "):
        fluxcal.calibrate(tmp_path / "nothing.ron", mode="sometimes")


def test_simulate_lab_and_plan_are_the_cli_s(cli, tmp_path):
    cli("simulate", "lab", "--config", CONFIG, "--seed", "3", "--out-dir", tmp_path / "cli")
    fluxcal.simulate_lab(CONFIG, tmp_path / "py", seed=3)
    for name in ("session.ron", "fluxgates.csv", "scalar.csv", "truth.ron"):
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
    cli("plan", CONFIG, "--attitudes", "24", "--out", tmp_path / "plan.ron",
        "--prediction", tmp_path / "pred.json")
    planned = fluxcal.plan(CONFIG, 24)
    assert planned["prediction"] == json.loads((tmp_path / "pred.json").read_text())
    assert planned["config_ron"].encode() == (tmp_path / "plan.ron").read_bytes()
