#!/usr/bin/env python3
"""`fluxcal.fit` from numpy arrays against the Rust fit and scipy, in one process (docs/performance.md).

    python3 benches/gen_paired.py target/perf/paired-1e6.csv --rows 1000000
    pip install ./python scipy                      # a release build of the package
    python3 benches/python_fit.py target/perf/paired-1e6.csv

Reads the CSV once (x, y, z, F in nT) into numpy arrays, then times on the same arrays, each the
fastest of --repeat calls (wall clock):
- `fluxcal.fit(vectors, reference)`: the package, argument checks and result included;
- the Rust side of the same call, on a copy of the arrays made before its clock starts, timed
  inside the extension (`fluxcal._fluxcal._rust_fit_seconds(..., paired=True)`): what `fluxcal fit`
  does with the rows (the constant-reference and units checks, the readings check, the fit, the
  residuals' correlation and the common-scale check) without the binding;
- the bare Rust solver (`fluxcal::fit`, `paired=False`) on the same copy;
- scipy `least_squares(method="lm")` with the analytic Jacobian from the ideal sensor
  (benches/scipy_compare.py's residuals and Jacobian), the peer a numpy user would write.
Prints the three times, the ratios and the largest parameter differences between fluxcal and
scipy.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

import fluxcal
from fluxcal import _fluxcal


def scipy_compare():
    """benches/scipy_compare.py as a module (its residuals and Jacobian)."""
    path = Path(__file__).with_name("scipy_compare.py")
    spec = importlib.util.spec_from_file_location("scipy_compare", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fastest(repeat: int, call) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(repeat):
        started = time.perf_counter()
        result = call()
        best = min(best, time.perf_counter() - started)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", type=Path)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--scipy-repeat", type=int, default=2)
    args = parser.parse_args()
    data = np.loadtxt(args.csv, delimiter=",", skiprows=1)
    vectors, reference = data[:, :3].copy(), data[:, 3].copy()
    n = len(vectors)

    package_s, result = fastest(args.repeat, lambda: fluxcal.fit(vectors, reference))
    rust_s = _fluxcal._rust_fit_seconds(vectors, reference, args.repeat, paired=True)
    bare_s = _fluxcal._rust_fit_seconds(vectors, reference, args.repeat, paired=False)
    peer = scipy_compare()
    start = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    scipy_s, lm = fastest(
        args.scipy_repeat,
        lambda: least_squares(
            peer.residuals, start, jac=peer.jacobian, method="lm", args=(vectors, reference)
        ),
    )
    ours = np.concatenate([result.scale, result.theta, result.offset])
    print(f"N = {n}, fastest of {args.repeat} (scipy: of {args.scipy_repeat})")
    print(f"fluxcal.fit (Python package)   {1e3 * package_s:9.1f} ms")
    print(f"Rust, what `fluxcal fit` does  {1e3 * rust_s:9.1f} ms   package / Rust = {package_s / rust_s:.3f}")
    print(f"Rust solver alone (fluxcal::fit) {1e3 * bare_s:7.1f} ms   package / solver = {package_s / bare_s:.3f}")
    print(f"scipy least_squares lm, jac    {1e3 * scipy_s:9.1f} ms   scipy / package = {scipy_s / package_s:.1f}")
    print(f"  scipy nfev {lm.nfev}, njev {lm.njev}, status {lm.status}")
    print(f"  |fluxcal - scipy|: k {np.abs(ours[:3] - lm.x[:3]).max():.2e}, "
          f"theta {np.abs(ours[3:6] - lm.x[3:6]).max():.2e} rad, "
          f"b {np.abs(ours[6:] - lm.x[6:]).max():.2e} nT")


if __name__ == "__main__":
    main()
