"""`fluxcal.fit` from numpy arrays against the seed's Table 1 and against `fluxcal fit`."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

import fluxcal

TABLE1 = {
    "scale": [1.00566, 0.999516, 1.002954],
    "theta": [0.026, -0.0014, 0.0035],
    "offset": [130.242, 45.845, 20.39],
}


def paired(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return data[:, :3], data[:, 3]


def test_table1_is_recovered_to_1e_9_from_arrays(paper_dir):
    vectors, reference = paired(paper_dir / "clean" / "paper.csv")
    result = fluxcal.fit(vectors, reference)
    for name, want in TABLE1.items():
        got = getattr(result, name)
        assert got.shape == (3,)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, err_msg=name)
    assert result.residual_rms_nt < 1e-9
    assert result.correlation.shape == (9, 9)
    np.testing.assert_allclose(np.diag(result.correlation), 1.0, atol=1e-12)
    assert result.stop in ("StepTolerance", "CostTolerance")
    assert result.n_samples == 32


@pytest.mark.parametrize("data_set", ["clean", "noisy"])
def test_fit_equals_the_cli_and_writes_its_bytes(paper_dir, cli, tmp_path, data_set):
    csv = paper_dir / data_set / "paper.csv"
    cli_out = tmp_path / "cli.json"
    cli("fit", csv, "--out", cli_out)
    expected = json.loads(cli_out.read_text())["sensors"][0]
    vectors, reference = paired(csv)
    result = fluxcal.fit(vectors, reference)
    for name in ("scale", "theta", "offset"):
        np.testing.assert_allclose(getattr(result, name), expected[name], rtol=1e-12, atol=0)
        np.testing.assert_allclose(
            getattr(result.std_error, name), expected["std_error"][name], rtol=1e-12, atol=0
        )
    np.testing.assert_allclose(result.correlation, expected["correlation"], rtol=1e-12, atol=1e-15)
    assert result.sigma_nt == pytest.approx(expected["sigma_nt"], rel=1e-12, abs=1e-300)
    ours = tmp_path / "python.json"
    result.to_calibration("paper").save(ours)
    assert ours.read_bytes() == cli_out.read_bytes()
    ron = tmp_path / "python.ron"
    cli("fit", csv, "--out", tmp_path / "cli.ron")
    result.to_calibration("paper").save(ron)
    assert ron.read_bytes() == (tmp_path / "cli.ron").read_bytes()


def test_units_and_profiles_are_those_of_the_cli(paper_dir, cli, tmp_path):
    vectors, reference = paired(paper_dir / "noisy" / "paper.csv")
    micro = tmp_path / "ut.csv"
    np.savetxt(micro, np.column_stack([vectors, reference]) / 1000, delimiter=",",
               header="x,y,z,F", comments="", fmt="%.17g")
    cli("fit", micro, "--units", "uT", "--out", tmp_path / "cli.json")
    v, r = paired(micro)
    ours = fluxcal.fit(v, r, units="uT").to_calibration("ut")
    ours.save(tmp_path / "py.json")
    assert (tmp_path / "py.json").read_bytes() == (tmp_path / "cli.json").read_bytes()
    with pytest.raises(ValueError, match=r'looks like µT: give units="uT"'):
        fluxcal.fit(v, r)
    cli("fit", paper_dir / "noisy" / "paper.csv", "--sensor", "mems", "--out", tmp_path / "m.json")
    mems = fluxcal.fit(vectors, reference, sensor="mems").to_calibration("paper")
    assert mems.to_text() == (tmp_path / "m.json").read_text()
    assert mems.sensors["paper"]["sensor"] == "mems"
    unchecked = fluxcal.fit(vectors, reference, sensor=None).to_calibration("paper")
    assert unchecked.sensors["paper"]["sensor"] is None


def test_any_strides_give_the_same_fit(paper_dir):
    vectors, reference = paired(paper_dir / "noisy" / "paper.csv")
    base = fluxcal.fit(vectors, reference)
    wide = np.zeros((len(vectors), 7))
    wide[:, 1:4] = vectors
    for layout in (np.asfortranarray(vectors), wide[:, 1:4], vectors.tolist()):
        other = fluxcal.fit(layout, reference)
        assert np.array_equal(other.offset, base.offset)
        assert np.array_equal(other.scale, base.scale)
    spaced = np.zeros(2 * len(reference))
    spaced[::2] = reference
    assert np.array_equal(fluxcal.fit(vectors, spaced[::2]).theta, base.theta)
    known = fluxcal.fit(vectors, 5000.0)
    assert known.offset == pytest.approx(base.offset, abs=1.0)


def test_wrong_shapes_dtypes_and_values_name_the_argument(paper_dir):
    vectors, reference = paired(paper_dir / "clean" / "paper.csv")
    with pytest.raises(ValueError, match=r"^vectors: shape \(32, 2\)"):
        fluxcal.fit(vectors[:, :2], reference)
    with pytest.raises(ValueError, match=r"^vectors: shape \(96,\)"):
        fluxcal.fit(vectors.ravel(), reference)
    with pytest.raises(ValueError, match=r"^vectors: the array is empty"):
        fluxcal.fit(np.zeros((0, 3)), 5000.0)
    with pytest.raises(ValueError, match=r"^reference: shape \(31,\)"):
        fluxcal.fit(vectors, reference[:31])
    with pytest.raises(TypeError, match=r"^vectors: dtype <U1 is not a number"):
        fluxcal.fit(np.full((32, 3), "a"), reference)
    bad = vectors.copy()
    bad[5, 2] = np.nan
    with pytest.raises(ValueError, match=r"^vectors: sample 5 \(0-based\): vector z"):
        fluxcal.fit(bad, reference)
    with pytest.raises(ValueError, match=r"^reference: "):
        fluxcal.fit(vectors, -5000.0)
    with pytest.raises(ValueError, match=r"^model: "):
        fluxcal.fit(vectors, reference, model="ten")
    with pytest.raises(ValueError, match=r"^units: "):
        fluxcal.fit(vectors, reference, units="mT")


def test_data_that_cannot_determine_the_parameters_are_refused(paper_dir):
    vectors, reference = paired(paper_dir / "clean" / "paper.csv")
    with pytest.raises(fluxcal.UnderdeterminedError, match="needs at least 10"):
        fluxcal.fit(vectors[:5], reference[:5])
    # Every reading near one direction: the full model is not determined, the offsets are.
    rng = np.random.default_rng(1)
    along = np.array([0.0, 0.0, 5000.0]) + rng.normal(0, 30, (200, 3))
    along *= 5000.0 / np.linalg.norm(along, axis=1, keepdims=True)
    with pytest.raises(fluxcal.UnderdeterminedError) as refused:
        fluxcal.fit(along + [100.0, -50.0, 20.0], 5000.0)
    assert isinstance(refused.value, fluxcal.FluxcalError)
    assert refused.value.hint == 'model="offsets" fits the offsets-only model'


def test_the_gil_is_released_during_a_fit():
    rng = np.random.default_rng(3)
    directions = rng.normal(size=(300_000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    vectors = 50_000.0 * directions * [1.001, 0.999, 1.0] + [30.0, -20.0, 10.0]
    vectors += rng.normal(0, 0.1, vectors.shape)

    def count_for(seconds: float) -> int:
        n, end = 0, time.perf_counter() + seconds
        while time.perf_counter() < end:
            n += 1
        return n

    started = time.perf_counter()
    fluxcal.fit(vectors, 50_000.0)
    fit_s = time.perf_counter() - started
    alone = count_for(fit_s)
    done = threading.Event()
    worker = threading.Thread(target=lambda: (fluxcal.fit(vectors, 50_000.0), done.set()))
    counted = 0
    worker.start()
    while not done.is_set():
        counted += 1
        # A loop of the same shape as count_for's.
        time.perf_counter()
    worker.join()
    assert counted > 0.1 * alone, (counted, alone, fit_s)
