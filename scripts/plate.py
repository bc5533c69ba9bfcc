#!/usr/bin/env python3
"""The thin-plate leak test of CPIC (docs/design.md section 13): runs scenes/plate_through_sand.toml
through simulate with the plate's cpic = true and with cpic = false, and counts the particles
that end behind the plate (every one of them went through it: the plate spans the channel and
rises above the heap).

    scripts/plate.py [--variants avx2-mls,ref-mls] [--steps 3000] [--threads 1]
                     [--csv results/plate.csv] [--simulate build/release/bench/simulate]

Writes the CSV (variant, cpic, steps, particles, behind, fraction_behind, plate_x, seconds) to a
temporary name and renames it, and prints a Markdown table.
"""
import argparse
import csv
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "scenes" / "plate_through_sand.toml"


def plate(text):
    """The plate's centre x, half thickness, speed and dt from the scene text."""
    def vec(key):
        m = re.search(rf"^{key} = \[([^\]]*)\]", text, re.M)
        if not m:
            sys.exit(f"plate.py: {SCENE}: no '{key}'")
        return [float(v) for v in m.group(1).split(",")]
    dt = float(re.search(r"^dt = (\S+)", text, re.M).group(1))
    return vec("center")[0], vec("half")[0], vec("velocity")[0], dt


def read_x(path):
    with open(path) as f:
        return [float(r["x"]) for r in csv.DictReader(f)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variants", default="avx2-mls,ref-mls")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--csv", default=str(ROOT / "results" / "plate.csv"))
    ap.add_argument("--simulate", default=str(ROOT / "build/release/bench/simulate"))
    a = ap.parse_args()
    if a.steps < 1:
        sys.exit("plate.py: --steps must be at least 1")
    if not os.access(a.simulate, os.X_OK):
        sys.exit(f"plate.py: {a.simulate}: not found (build first: cmake --preset release && cmake --build --preset release)")
    text = SCENE.read_text()
    if "\ncpic = true" not in text:
        sys.exit(f"plate.py: {SCENE}: expected its collider to have 'cpic = true'")
    x0, half, speed, dt = plate(text)
    x_end = x0 + speed * dt * a.steps
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for cpic in (True, False):
            scene = Path(tmp) / f"plate-{cpic}.toml"
            scene.write_text(text if cpic else text.replace("\ncpic = true", "\ncpic = false"))
            for v in a.variants.split(","):
                out = Path(tmp) / f"{v}-{cpic}.csv"
                t0 = time.time()
                r = subprocess.run([a.simulate, str(scene), f"--variant={v}", f"--threads={a.threads}", f"--steps={a.steps}",
                                    f"--out={out}", "-q"], capture_output=True, text=True)
                if r.returncode != 0:
                    sys.exit(f"plate.py: simulate failed ({v}, cpic = {cpic}):\n{r.stderr}")
                xs = read_x(out)
                behind = sum(1 for x in xs if x < x_end - half)
                rows.append({"variant": v, "cpic": str(cpic).lower(), "steps": a.steps, "particles": len(xs), "behind": behind,
                             "fraction_behind": f"{behind / len(xs):.4g}", "plate_x": f"{x_end:.5g}",
                             "seconds": f"{time.time() - t0:.1f}"})
                print(f"plate.py: {v}, cpic = {str(cpic).lower()}: {behind} of {len(xs)} particles behind the plate",
                      file=sys.stderr)
    dest = Path(a.csv)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmpfile = dest.with_name(dest.name + ".tmp")
    with open(tmpfile, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    os.replace(tmpfile, dest)
    print("| variant | cpic | particles behind the plate | of | share |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| `{r['variant']}` | {r['cpic']} | {r['behind']} | {r['particles']} | {float(r['fraction_behind']):.2%} |")


if __name__ == "__main__":
    main()
