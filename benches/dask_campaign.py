#!/usr/bin/env python3
"""Throughput of examples/python/dask_apply.py on a synthetic campaign (docs/scale-out.md).

    fluxcal demo --out-dir target/perf/demo                    # the 4-probe calibration
    python3 benches/dask_campaign.py target/perf/demo/calibration.json target/perf/campaign \
        --files 4 --rows 1000000 --workers 2

Writes --files Parquet surveys of --rows epochs each (columns t and NAME_x, NAME_y, NAME_z per
probe of the calibration: a 50 000 nT field turning slowly, 0.1 nT noise; row groups of 65 536
rows, the partitions), then runs the example on a LocalCluster of --workers processes and prints
its line: rows, wall time and rows per second of worker time.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq


def write_survey(path: Path, names: list[str], rows: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.arange(rows) * 0.04
    angle = 2 * np.pi * t / 600.0
    field = np.column_stack(
        [25_000 * np.cos(angle), 25_000 * np.sin(angle), np.full(rows, 43_301.27)]
    )
    columns = {"t": t}
    for name in names:
        readings = field + rng.normal(0, 0.1, field.shape)
        for k, axis in enumerate("xyz"):
            columns[f"{name}_{axis}"] = readings[:, k]
    pq.write_table(pa.table(columns), path, row_group_size=65_536)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("calibration", type=Path)
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--files", type=int, default=4)
    parser.add_argument("--rows", type=int, default=1_000_000)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    names = [s["name"] for s in json.loads(args.calibration.read_text())["sensors"]]
    surveys_dir = args.out_dir / "surveys"
    surveys_dir.mkdir(parents=True, exist_ok=True)
    surveys = []
    for i in range(args.files):
        path = surveys_dir / f"survey{i}.parquet"
        if not path.exists():
            write_survey(path, names, args.rows, seed=i)
        surveys.append(path)
    example = Path(__file__).resolve().parents[1] / "examples" / "python" / "dask_apply.py"
    spec = importlib.util.spec_from_file_location("dask_apply", example)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(
        [str(args.calibration), str(args.out_dir / "applied"), *map(str, surveys),
         "--workers", str(args.workers)]
    )


if __name__ == "__main__":
    main()
