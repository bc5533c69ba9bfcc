#!/usr/bin/env python3
"""simulate's output for every variant, compared with mpm_reference.py (an independent
implementation of DESIGN 2 and 8) of the variant's scheme (mls, apic, pic, polypic) and
kernel order (2 quadratic, 3 cubic), as `bench --list --csv` names them (where bench has no
--csv, the `bench --list` table, its variants quadratic unless it has an order column); a
scheme or order the Python model lacks is skipped with a line that says so. 1 and 5 steps,
dt 1e-4, E 1e4, nu 0.3, gravity on, a slip boundary. Two particle sets:
  random   random interior particles, some touching the slip boundary (dx 0.05);
  special  lone particles at and within 1-3 ulps (of the double, or of its float
           rounding) of nodes, cell centres and the points half-way between, dx 0.008, with
           random v, C and F != I; the first is the particle of issue 8, at (40.5, 43.5,
           58.5) dx, which every float variant with FMA turned into inf.
The double references must agree to 1e-9 relative, float variants to 1e-4 (the measure of
kernels/mpm/harness/compare.hpp), except float APIC + gradN on the special set: its F update jumps
where the far weight of a cell-centre particle goes from e^2 / 2 to exactly 0, and float
and double round e to zero at different positions (tests/test_stability.cpp, case 1), so
it gets 5e-2 there; so does float PIC, which has the same gradN F update.
"""
import argparse
import csv
import math
import os
import random
import struct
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


def special_particles(dx, seed):
    """Lone particles (5 cells apart, so that no two share a node) at special points."""
    rng = random.Random(seed)
    V = dx ** 3 / 8

    def near(x):
        k = rng.choice([0, 0, 1, 2, 3, -1, -2, -3])
        if rng.random() < 0.5:
            for _ in range(abs(k)):
                x = math.nextafter(x, math.copysign(math.inf, k))
            return x
        f = struct.unpack("f", struct.pack("f", x))[0]  # its float rounding, then float ulps
        for _ in range(abs(k)):
            bits = struct.unpack("I", struct.pack("f", f))[0] + (1 if k > 0 else -1)
            f = struct.unpack("f", struct.pack("I", bits))[0]
        return f

    rows = []
    for k in range(64):
        cell = [40 + 5 * (k % 4), 40 + 5 * (k // 4 % 4), 40 + 5 * (k // 16)]
        frac = rng.choice([0.0, 0.5, 0.25, 0.75])  # the same kind of point on every axis
        x = [near((c + frac) * dx) for c in cell]
        row = {"x": x[0], "y": x[1], "z": x[2], "vx": rng.uniform(-0.5, 0.5), "vy": rng.uniform(-0.5, 0.5),
               "vz": rng.uniform(-0.5, 0.5), "mass": 400 * V, "volume": V}
        for r in range(3):
            for c in range(3):
                row[f"c{r}{c}"] = rng.uniform(-2, 2)
                row[f"f{r}{c}"] = (1.0 if r == c else 0.0) + rng.uniform(-0.05, 0.05)
        rows.append(row)
    issue8 = {"x": 0.324, "y": 0.34800000000000003, "z": 0.468}  # (40.5, 43.5, 58.5) dx
    rows[0].update(issue8)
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


CSV_HEADER = "name,scheme,order,impl,layout,precision,isa,threading,available,summary"


def variants(bench):
    """(name, scheme, kernel order, precision, available) for each variant: from
    `bench --list --csv` where bench has it, else from the `bench --list` table (whose
    variants are all quadratic)."""
    r = subprocess.run([bench, "--list", "--csv"], capture_output=True, text=True)
    lines = r.stdout.splitlines()
    if r.returncode == 0 and lines and lines[0].strip() == CSV_HEADER:
        return [(row["name"].strip(), row["scheme"].strip(), int(row["order"]), row["precision"].strip(),
                 row["available"].strip() == "yes") for row in csv.DictReader(lines) if row["name"].strip()]
    table = subprocess.run([bench, "--list"], capture_output=True, text=True, check=True).stdout.splitlines()
    col = {name: k for k, name in enumerate(table[0].split())}  # the summary, last, has spaces
    out = []
    for line in table[1:]:
        f = line.split()
        if f:
            order = int(f[col["order"]]) if "order" in col else 2
            out.append((f[col["name"]], f[col["scheme"]], order, f[col["prec"]], f[col["available"]] == "yes"))
    return out


def scene(path, dx, dt, E, nu):
    with open(path, "w") as f:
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--simulate", required=True)
    ap.add_argument("--bench", default=None)
    args = ap.parse_args()
    bench = args.bench or os.path.join(os.path.dirname(args.simulate), "bench")
    dt, E, nu, g = 1e-4, 1e4, 0.3, [0.0, -9.8, 0.0]
    sets = [("random", 0.05, random_particles(120, 0.05, seed=2024)),
            ("special", 0.008, special_particles(0.008, seed=8))]
    failures = 0
    for set_name, dx, rows in sets:
        with tempfile.TemporaryDirectory() as tmp:
            write_csv(os.path.join(tmp, "particles.csv"), rows)
            scene(os.path.join(tmp, "scene.toml"), dx, dt, E, nu)
            expected = {}

            def reference(scheme, order, steps):
                """mpm_reference.py's particles after 1 and 5 steps, computed once per scheme and order."""
                if (scheme, order, steps) not in expected:
                    ps = [ref.from_row(r) for r in rows]
                    for s in range(1, 6):
                        ref.step(ps, scheme, dx, dt, E, nu, g, "slip", [0, 0, 0], [1, 1, 1], order=order)
                        if s in (1, 5):
                            expected[(scheme, order, s)] = [ref.to_row(p) for p in ps]
                return expected[(scheme, order, steps)]

            for name, scheme, order, precision, available in variants(bench):
                if not available:
                    print(f"skip {name}: not available on this processor")
                    continue
                if scheme not in ref.SCHEMES or order not in ref.ORDERS:
                    print(f"skip {name}: mpm_reference.py has no scheme {scheme!r} of kernel order {order}")
                    continue
                # Float APIC + gradN and PIC share the gradN jump at cell centres (see above);
                # quadratic only: cubic weights are C^2 and the far node's term vanishes.
                special_jump = scheme in ("apic", "pic") and order == 2 and set_name == "special"
                tol = 1e-9 if precision == "f64" else 5e-2 if special_jump else 1e-4
                for steps in (1, 5):
                    out = os.path.join(tmp, f"{name}-{steps}.csv")
                    r = subprocess.run([args.simulate, os.path.join(tmp, "scene.toml"), f"--variant={name}",
                                        f"--steps={steps}", f"--out={out}", "--quiet"], capture_output=True, text=True)
                    if r.returncode != 0:
                        print(f"FAIL {set_name} {name} {steps} steps: exit {r.returncode}: {r.stderr.strip()}")
                        failures += 1
                        continue
                    dev = deviation(read_csv(out), reference(scheme, order, steps))
                    ok = dev <= tol
                    failures += not ok
                    print(f"{'ok  ' if ok else 'FAIL'} {set_name:<7} {name:<22} {steps} step(s): "
                          f"max rel. deviation {dev:.2e} (tolerance {tol:.0e})")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
