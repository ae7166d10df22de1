"""Apply one calibration to a campaign of Parquet surveys on a dask.distributed cluster.

    python examples/python/dask_apply.py CAL.json OUT_DIR SURVEY.parquet... [--scheduler ADDRESS]

Each survey file holds a time column ``t`` (s) and, per probe ``NAME`` of the calibration, the
columns ``NAME_x, NAME_y, NAME_z`` (nT), as ``fluxcal simulate lab`` writes them. Every row group
of every file is one task: a worker reads it, applies the calibration (``Calibration.apply``: the
Rust code of ``fluxcal apply``, GIL released) and writes it as one part of ``OUT_DIR/STEM/``, a
Parquet dataset with the columns of ``fluxcal apply``: ``t``, ``NAME_x, NAME_y, NAME_z, NAME_f``
per probe, ``grad_A_B_x, _y, _z`` per consecutive pair (nT, nT/m). Reading ``OUT_DIR/STEM`` back
gives the values ``fluxcal apply CAL.json --session SURVEY.ron --out OUT.parquet`` writes for the
same file, bit for bit.

Without ``--scheduler`` a ``LocalCluster`` of ``--workers`` worker processes runs on this machine;
with it, the same tasks go to that cluster, whose workers must see the same paths (shared
storage) and have ``fluxcal`` installed. Prints the rows applied per second of worker time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from dask.distributed import Client, LocalCluster

import fluxcal

# One parsed calibration per worker process and calibration text.
_CALIBRATIONS: dict[str, fluxcal.Calibration] = {}


def calibration_of(text: str) -> fluxcal.Calibration:
    """The calibration of `text` (JSON), parsed once per worker."""
    if text not in _CALIBRATIONS:
        _CALIBRATIONS[text] = fluxcal.Calibration.from_text(text, "json")
    return _CALIBRATIONS[text]


def apply_partition(cal_text: str, survey: str, row_group: int, out_dir: str) -> tuple[int, float]:
    """Applies the calibration to row group `row_group` of `survey` and writes it as part
    `row_group` of `out_dir`; returns (rows, seconds taken)."""
    started = time.perf_counter()
    cal = calibration_of(cal_text)
    names = cal.names
    columns = ["t"] + [f"{n}_{a}" for n in names for a in "xyz"]
    table = pq.ParquetFile(survey).read_row_group(row_group, columns=columns)
    readings = {n: _stack(table, n) for n in names}
    applied = cal.apply(readings)
    out = {"t": table.column("t").to_numpy()}
    out.update(fluxcal.columns(applied))
    part = Path(out_dir) / f"part-{row_group:05d}.parquet"
    pq.write_table(pa.table(out), part)
    return table.num_rows, time.perf_counter() - started


def _stack(table: pa.Table, name: str) -> np.ndarray:
    """Probe `name`'s (N, 3) readings from its three columns."""
    return np.column_stack([table.column(f"{name}_{a}").to_numpy() for a in "xyz"])


def apply_campaign(client: Client, cal_path: Path, surveys: list[Path], out_dir: Path) -> dict:
    """Submits one task per row group of every survey; returns the rows and worker seconds."""
    cal_text = fluxcal.Calibration.load(cal_path).to_text("json")
    tasks = []
    for survey in surveys:
        target = out_dir / survey.stem
        target.mkdir(parents=True, exist_ok=True)
        for row_group in range(pq.ParquetFile(survey).num_row_groups):
            tasks.append(
                client.submit(
                    apply_partition, cal_text, str(survey), row_group, str(target), pure=False
                )
            )
    results = client.gather(tasks)
    return {
        "partitions": len(results),
        "rows": sum(r for r, _ in results),
        "worker_seconds": sum(s for _, s in results),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("calibration", type=Path, help="the calibration file (.json or .ron)")
    parser.add_argument("out_dir", type=Path, help="one Parquet dataset per survey is written here")
    parser.add_argument("surveys", type=Path, nargs="+", help="the survey Parquet files")
    parser.add_argument("--scheduler", help="address of a running dask scheduler")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    args = parser.parse_args(argv)
    if args.scheduler:
        client = Client(args.scheduler)
        cluster = None
    else:
        cluster = LocalCluster(
            n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    try:
        started = time.perf_counter()
        done = apply_campaign(client, args.calibration, args.surveys, args.out_dir)
        wall = time.perf_counter() - started
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    per_worker = done["rows"] / done["worker_seconds"] if done["worker_seconds"] > 0 else 0.0
    print(
        f"applied {done['rows']} rows of {len(args.surveys)} surveys in {done['partitions']} "
        f"partitions: {wall:.2f} s wall, {per_worker:,.0f} rows per second of worker time"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
