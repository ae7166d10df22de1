#!/usr/bin/env python3
"""Writes a paired-sample CSV (x, y, z, F in nT) for `fluxcal fit`, standard library only.

    python3 benches/gen_paired.py target/perf/paired-1e6.csv --rows 1000000

The model is that of benches/common/mod.rs: uniformly distributed directions in a 50 000 nT field
drifting by +-3 nT over the record, read by a fluxgate with the errors below
(Bm = A(theta) K (Bt + b), docs/model.md), 0.1 nT Gaussian noise on each vector axis, and a
noise-free reference F. The truth is written next to the CSV as `<name>.truth.json`. Fixed seed:
the same file every time (numbers in Python's shortest round-trip form).
"""

import argparse
import json
import math
import random

TRUTH = {
    "scale": [1.00566, 0.999516, 1.002954],
    "theta_rad": [0.026, -0.0014, 0.0035],
    "offset_nt": [130.242, 45.845, 20.39],
}


def sensitivity(truth):
    """U = A(theta) K, row-major (docs/model.md, Eq. 2)."""
    kx, ky, kz = truth["scale"]
    tx, ty, tz = truth["theta_rad"]
    a = [
        [math.cos(tz) * math.cos(tx), math.cos(tz) * math.sin(tx), math.sin(tz)],
        [0.0, math.cos(ty), math.sin(ty)],
        [0.0, 0.0, 1.0],
    ]
    k = [kx, ky, kz]
    return [[a[i][j] * k[j] for j in range(3)] for i in range(3)]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="the CSV to write")
    parser.add_argument("--rows", type=int, default=1_000_000)
    parser.add_argument("--noise-nt", type=float, default=0.1)
    parser.add_argument("--seed", type=int, default=20240611)
    args = parser.parse_args()

    rng = random.Random(args.seed)
    u = sensitivity(TRUTH)
    bx, by, bz = TRUTH["offset_nt"]
    n = args.rows
    gauss = rng.gauss
    with open(args.out, "w", newline="") as out:
        out.write("x,y,z,F\n")
        lines = []
        for i in range(n):
            z = 2.0 * rng.random() - 1.0
            phi = 2.0 * math.pi * rng.random()
            r = math.sqrt(1.0 - z * z)
            f = 50_000.0 + 3.0 * math.sin(2.0 * math.pi * i / n)
            s = (f * r * math.cos(phi) + bx, f * r * math.sin(phi) + by, f * z + bz)
            m = [
                u[row][0] * s[0] + u[row][1] * s[1] + u[row][2] * s[2] + gauss(0.0, args.noise_nt)
                for row in range(3)
            ]
            lines.append(f"{m[0]!r},{m[1]!r},{m[2]!r},{f!r}\n")
            if len(lines) == 65536:
                out.writelines(lines)
                lines.clear()
        out.writelines(lines)
    truth_path = args.out.rsplit(".", 1)[0] + ".truth.json"
    with open(truth_path, "w") as t:
        json.dump({**TRUTH, "rows": n, "noise_nt": args.noise_nt, "seed": args.seed}, t, indent=2)
    print(f"wrote {n} rows to {args.out} and the truth to {truth_path}")


if __name__ == "__main__":
    main()
