"""examples/python/dask_apply.py on a two-worker LocalCluster: per file, the values `fluxcal apply`
writes for the same survey."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from conftest import REPO

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
pytest.importorskip("dask.distributed")


def load_example():
    spec = importlib.util.spec_from_file_location(
        "dask_apply", REPO / "examples" / "python" / "dask_apply.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def survey_description(parquet_name: str, sensors: list[dict]) -> str:
    rows = "\n".join(
        f'        (name: "{s["name"]}", x: "{s["name"]}_x", y: "{s["name"]}_y", '
        f'z: "{s["name"]}_z", position: ({", ".join(map(repr, s["position"]))})),'
        for s in sensors
    )
    return f'(\n    vector: (path: "{parquet_name}", time: "t"),\n    sensors: [\n{rows}\n    ],\n)\n'


def test_a_campaign_on_two_workers_equals_fluxcal_apply_per_file(lab_dir, cli, tmp_path, capsys):
    cal_path = tmp_path / "cal.json"
    cli("calibrate", lab_dir / "session.ron", "--out", cal_path)
    sensors = json.loads(cal_path.read_text())["sensors"]
    raw = np.loadtxt(lab_dir / "fluxgates.csv", delimiter=",", skiprows=1)
    header = (lab_dir / "fluxgates.csv").read_text().splitlines()[0].split(",")
    surveys = []
    for i, rows in enumerate(np.array_split(raw, 3)):
        path = tmp_path / f"survey{i}.parquet"
        table = pa.table({name: rows[:, k] for k, name in enumerate(header)})
        pq.write_table(table, path, row_group_size=2500)
        (tmp_path / f"survey{i}.ron").write_text(survey_description(path.name, sensors))
        surveys.append(path)
    example = load_example()
    assert example.main([str(cal_path), str(tmp_path / "out"), *map(str, surveys)]) == 0
    assert "rows per second of worker time" in capsys.readouterr().out
    for i, survey in enumerate(surveys):
        expected_path = tmp_path / f"cli{i}.parquet"
        cli("apply", cal_path, "--session", tmp_path / f"survey{i}.ron", "--out", expected_path)
        expected = pq.read_table(expected_path)
        got = pq.read_table(tmp_path / "out" / survey.stem)
        assert pq.ParquetFile(survey).num_row_groups > 1
        assert got.column_names == expected.column_names
        for name in expected.column_names:
            assert np.array_equal(got.column(name).to_numpy(), expected.column(name).to_numpy()), name
