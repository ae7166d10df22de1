"""Shared fixtures: the `fluxcal` command line (to compare with) and the data sets it writes."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def cli_binary() -> Path:
    """The CLI the package is compared with: $FLUXCAL_BIN, else the debug build in the target
    directory ($CARGO_TARGET_DIR, else target/ of the repository)."""
    if "FLUXCAL_BIN" in os.environ:
        return Path(os.environ["FLUXCAL_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for profile in ("debug", "release"):
        path = target / profile / "fluxcal"
        if path.exists():
            return path
    found = shutil.which("fluxcal")
    if found is None:
        pytest.fail("no fluxcal binary: build it (cargo build --bin fluxcal) or set FLUXCAL_BIN")
    return Path(found)


@pytest.fixture(scope="session")
def cli():
    """Runs `fluxcal ARGS…`, failing the test with its stderr when it fails."""
    binary = cli_binary()

    def run(*args: str | os.PathLike[str]) -> str:
        done = subprocess.run(
            [str(binary), *map(str, args)], capture_output=True, text=True, check=False
        )
        if done.returncode != 0:
            pytest.fail(f"fluxcal {' '.join(map(str, args))}: {done.stderr}")
        return done.stdout

    return run


@pytest.fixture(scope="session")
def paper_dir(cli, tmp_path_factory) -> Path:
    """`fluxcal simulate paper`: the seed's §4 data set (Table 1 errors, noise-free), and a noisy one."""
    root = tmp_path_factory.mktemp("paper")
    cli("simulate", "paper", "--out-dir", root / "clean")
    cli(
        "simulate", "paper", "--vector-noise-nt", "0.1", "--reference-noise-nt", "0.1",
        "--seed", "7", "--out-dir", root / "noisy",
    )
    return root


@pytest.fixture(scope="session")
def lab_dir(cli, tmp_path_factory) -> Path:
    """`fluxcal simulate lab`: the demo's laboratory session (configs/lab-gradiometer.ron)."""
    root = tmp_path_factory.mktemp("lab")
    cli("simulate", "lab", "--out-dir", root / "session")
    return root / "session"
