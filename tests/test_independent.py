#!/usr/bin/env python3
"""simulate's output for every variant, compared with mpm_reference.py (an independent
implementation of DESIGN 2) on random interior particles: 1 and 5 steps, dt 1e-4, E 1e4,
nu 0.3, gravity on, a slip boundary that some particles touch. The double references must
agree to 1e-9 relative, float variants to 1e-4 (the measure of kernels/mpm/compare.hpp).
"""
import argparse
import csv
import os
import random
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mpm_reference as ref  # noqa: E402

GROUPS = {"x": ["x", "y", "z"], "v": ["vx", "vy", "vz"],
          "C": [f"c{r}{c}" for r in range(3) for c in range(3)],
          "F": [f"f{r}{c}" for r in range(3) for c in range(3)]}


def random_particles(n, dx, seed):
    rng = random.Random(seed)
    rows = []
    V = dx ** 3 / 8
    for k in range(n):
        # Most in the interior; every 10th near the lower y face, where slip nodes are.
        y = rng.uniform(0.06, 0.12) if k % 10 == 0 else rng.uniform(0.3, 0.7)
        row = {"x": rng.uniform(0.3, 0.7), "y": y, "z": rng.uniform(0.3, 0.7),
               "vx": rng.uniform(-1, 1), "vy": rng.uniform(-1, 1), "vz": rng.uniform(-1, 1),
               "mass": 400 * V, "volume": V}
        for r in range(3):
            for c in range(3):
                row[f"c{r}{c}"] = rng.uniform(-2, 2)
                row[f"f{r}{c}"] = (1.0 if r == c else 0.0) + rng.uniform(-0.1, 0.1)
        rows.append(row)
    return rows


def write_csv(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=ref.COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: repr(float(r[k])) for k in ref.COLUMNS})


def read_csv(path):
    with open(path) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def deviation(a, b):
    worst = 0.0
    for cols in GROUPS.values():
        diff = max(abs(ra[c] - rb[c]) for ra, rb in zip(a, b) for c in cols)
        scale = max(max(abs(rb[c]) for rb in b for c in cols), 1e-12)
        worst = max(worst, diff / scale)
    return worst


def variants(bench):
    out = subprocess.run([bench, "--list"], capture_output=True, text=True, check=True).stdout.splitlines()[1:]
    return [(l.split()[0], l.split()[1], l.split()[4], "yes" in l.split()[7]) for l in out if l.strip()]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--simulate", required=True)
    ap.add_argument("--bench", default=None)
    args = ap.parse_args()
    bench = args.bench or os.path.join(os.path.dirname(args.simulate), "bench")
    dx, dt, E, nu, g = 0.05, 1e-4, 1e4, 0.3, [0.0, -9.8, 0.0]
    rows = random_particles(120, dx, seed=2024)
    failures = 0
    with tempfile.TemporaryDirectory() as tmp:
        write_csv(os.path.join(tmp, "particles.csv"), rows)
        with open(os.path.join(tmp, "scene.toml"), "w") as f:
            f.write(f"""[grid]
dx = {dx}
[time]
dt = {dt}
steps = 1
[material]
model = "linear"
E = {E}
nu = {nu}
[effects]
gravity = [0.0, -9.8, 0.0]
boundary = "slip"
[particles]
file = "particles.csv"
""")
        expected = {}
        for scheme in ("mls", "apic"):
            ps = [ref.from_row(r) for r in rows]
            for s in range(1, 6):
                ref.step(ps, scheme, dx, dt, E, nu, g, "slip", [0, 0, 0], [1, 1, 1])
                if s in (1, 5):
                    expected[(scheme, s)] = [ref.to_row(p) for p in ps]
        for name, scheme, precision, available in variants(bench):
            if not available:
                print(f"skip {name}: not available on this processor")
                continue
            tol = 1e-9 if precision == "f64" else 1e-4
            for steps in (1, 5):
                out = os.path.join(tmp, f"{name}-{steps}.csv")
                r = subprocess.run([args.simulate, os.path.join(tmp, "scene.toml"), f"--variant={name}",
                                    f"--steps={steps}", f"--out={out}", "--quiet"], capture_output=True, text=True)
                if r.returncode != 0:
                    print(f"FAIL {name} {steps} steps: exit {r.returncode}: {r.stderr.strip()}")
                    failures += 1
                    continue
                dev = deviation(read_csv(out), expected[(scheme, steps)])
                ok = dev <= tol
                failures += not ok
                print(f"{'ok  ' if ok else 'FAIL'} {name:<16} {steps} step(s): max rel. deviation {dev:.2e} (tolerance {tol:.0e})")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
