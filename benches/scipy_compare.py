#!/usr/bin/env python3
"""scipy's least_squares (method "lm") on the nine-parameter model, for docs/performance.md.

    pip install numpy scipy pyarrow     # optional; never part of the test command
    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE \
        python3 benches/scipy_compare.py target/perf/paired-1e6.csv --jac analytic

The whole-process peer (issue #12): the strongest numpy program a user would write reads the
CSV with pyarrow's multithreaded reader and fits once from the ideal sensor; time the whole
process from outside:

    /usr/bin/time -v python3 benches/scipy_compare.py target/perf/paired-1e6.csv \
        --reader pyarrow --jac analytic --repeat 1

Fits Bm = A(theta) K (Bt + b) (docs/model.md) to the paired samples of a CSV with columns
x, y, z, F (nT) by minimising sum (|L Bm - b| - F)^2, L = (A K)^-1: the residual fluxcal's
Gauss-Newton minimises. The read (--reader numpy: np.loadtxt; pyarrow: pyarrow.csv.read_csv)
and the least_squares call are timed apart (the fit: best of --repeat; wall clock, and CPU
time of the process over all threads).
The start is the ideal sensor (K = I, theta = 0, b = 0).
--jac 2-point (scipy's default: finite differences) or analytic (the exact Jacobian, scipy's
best case). Prints the time, the parameters and, if `<csv stem>.truth.json` exists (written by
benches/gen_paired.py), the largest errors against the truth.
"""

import argparse
import json
import os
import time

import numpy as np
from scipy.optimize import least_squares

NAMES = ["kx", "ky", "kz", "thx", "thy", "thz", "bx", "by", "bz"]


def matrices(p):
    kx, ky, kz, tx, ty, tz = p[:6]
    sx, cx = np.sin(tx), np.cos(tx)
    sy, cy = np.sin(ty), np.cos(ty)
    sz, cz = np.sin(tz), np.cos(tz)
    a = np.array([[cz * cx, cz * sx, sz], [0.0, cy, sy], [0.0, 0.0, 1.0]])
    k = np.array([kx, ky, kz])
    da = [
        np.array([[-cz * sx, cz * cx, 0.0], [0, 0, 0], [0, 0, 0]]),
        np.array([[0, 0, 0], [0.0, -sy, cy], [0, 0, 0]]),
        np.array([[-sz * cx, -sz * sx, cz], [0, 0, 0], [0, 0, 0]]),
    ]
    u = a * k[None, :]
    return np.linalg.inv(u), k, da


def residuals(p, bm, f):
    l, _, _ = matrices(p)
    bt = bm @ l.T - p[6:9]
    return np.sqrt(np.einsum("ij,ij->i", bt, bt)) - f


def jacobian(p, bm, f):
    l, k, da = matrices(p)
    w = bm @ l.T  # Bt + b
    bt = w - p[6:9]
    mag = np.sqrt(np.einsum("ij,ij->i", bt, bt))
    unit = bt / mag[:, None]
    jac = np.empty((bm.shape[0], 9))
    jac[:, 0:3] = -unit * w / k[None, :]  # dBt/dk_j = -e_j w_j / k_j
    kw = w * k[None, :]
    for t in range(3):
        m = -l @ da[t]  # dBt/dtheta_t = -L dA/dtheta_t K w
        jac[:, 3 + t] = np.einsum("ij,ij->i", unit, kw @ m.T)
    jac[:, 6:9] = -unit
    return jac


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", help="paired samples: header x,y,z,F")
    parser.add_argument("--jac", choices=["2-point", "analytic"], default="2-point")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs; the best is reported")
    parser.add_argument("--reader", choices=["numpy", "pyarrow"], default="numpy")
    args = parser.parse_args()

    t0, c0 = time.perf_counter(), time.process_time()
    if args.reader == "pyarrow":
        import pyarrow.csv

        table = pyarrow.csv.read_csv(args.csv)
        bm = np.column_stack([table.column(c).to_numpy() for c in ("x", "y", "z")])
        f = np.ascontiguousarray(table.column("F").to_numpy())
    else:
        data = np.loadtxt(args.csv, delimiter=",", skiprows=1)
        bm = np.ascontiguousarray(data[:, 0:3])
        f = np.ascontiguousarray(data[:, 3])
    read_s, read_cpu = time.perf_counter() - t0, time.process_time() - c0
    start = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    jac = jacobian if args.jac == "analytic" else "2-point"

    best = float("inf")
    best_cpu = float("inf")
    result = None
    for _ in range(args.repeat):
        t, c = time.perf_counter(), time.process_time()
        result = least_squares(residuals, start, jac=jac, method="lm", args=(bm, f))
        best = min(best, time.perf_counter() - t)
        best_cpu = min(best_cpu, time.process_time() - c)

    n = bm.shape[0]
    print(f"numpy {np.__version__}, {os.environ.get('OPENBLAS_CORETYPE', 'OPENBLAS_CORETYPE unset')}")
    print(f"read {n} rows with {args.reader} in {read_s:.3f} s wall, {read_cpu:.3f} s CPU (not in the fit's time)")
    print(
        f"least_squares(method='lm', jac='{args.jac}'): best of {args.repeat}: {best:.3f} s wall, "
        f"{best_cpu:.3f} s CPU; "
        f"nfev {result.nfev}, njev {result.njev}, status {result.status}, "
        f"rms residual {np.sqrt(np.mean(result.fun ** 2)):.4f} nT"
    )
    for name, value in zip(NAMES, result.x):
        print(f"  {name:>4} = {value:.9g}")
    truth_path = args.csv.rsplit(".", 1)[0] + ".truth.json"
    if os.path.exists(truth_path):
        with open(truth_path) as t:
            truth = json.load(t)
        x = result.x
        dk = np.max(np.abs(x[0:3] - truth["scale"])) * 1e6
        dt = np.max(np.abs(x[3:6] - truth["theta_rad"])) * 1e6
        db = np.max(np.abs(x[6:9] - truth["offset_nt"]))
        print(f"error vs truth: |dk| {dk:.3f} ppm, |dtheta| {dt:.3f} urad, |db| {db:.4f} nT")


if __name__ == "__main__":
    main()
