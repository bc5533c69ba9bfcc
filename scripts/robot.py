#!/usr/bin/env python3
"""The robot on sand (issue 23, docs/design.md section 13): runs scenes/robot_sand.toml
(leg curvature +1/R) and scenes/robot_sand_negative.toml (-1/R) through simulate with
--bodies, and writes the body's forward displacement against time and its mean speed per
gait cycle (a cycle is one leg turn, 2 pi / |motor_speed|) to a CSV and a plot; the CSV's up_y
is the world y of the body's own up axis (1 upright, below 0 rolled over).

    scripts/robot.py [--steps 10000] [--variant avx2-mls] [--threads 1]
                     [--csv results/robot.csv] [--png results/robot.png]
                     [--bodies-dir DIR]   # reuse DIR/<scene>-bodies.csv from an earlier run
    scripts/robot.py --cost [--cost-threads 1,2] [--cost-csv results/robot-cost.csv]
                     # what a step costs: bench --scene on both robots and on the same sand
                     # bed without them, per phase, at each thread count

The two scenes run at once, one process each (--threads each). Both files are written to a
temporary name and renamed, so a failed run leaves the old ones.
"""
import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENES = {"+1/R": "robot_sand", "-1/R": "robot_sand_negative"}


def motor_speed(scene):
    """The legs' motor_speed (rad/s) from the scene file: the first one found."""
    for line in open(scene):
        if line.strip().startswith("motor_speed"):
            return float(line.split("=")[1].split("#")[0])
    sys.exit(f"robot.py: {scene}: no motor_speed (not a robot scene)")


def up_y(r):
    """The world y component of the body's own up axis (its local y), from its quaternion: 1
    upright, 0 on its side, below 0 upside down."""
    w, x, z = float(r["qw"]), float(r["qx"]), float(r["qz"])
    return 1 - 2 * (x * x + z * z)


def read_bodies(path):
    rows = [r for r in csv.DictReader(open(path)) if r["body"] == "1"]
    if not rows:
        sys.exit(f"robot.py: {path}: no rows for body 1")
    return [(float(r["t"]), float(r["x"]), float(r["y"]), up_y(r)) for r in rows]


def bare_bed(scene_text):
    """The robot scene without its colliders: the same sand bed, boundary and gravity."""
    lines, skip = [], False
    for line in scene_text.splitlines():
        if line.startswith("[[collider]]"):
            skip = True
            continue
        if line.startswith("[") and not line.startswith("[[collider]]"):
            skip = False
        if not skip:
            lines.append(line)
    return "\n".join(lines) + "\n"


def cost(a):
    """bench --scene on each robot scene and on the bare bed, at each thread count, one bench run
    each, the scenes alternating; writes the bench rows to --cost-csv and prints a table."""
    if not os.access(a.bench, os.X_OK):
        sys.exit(f"robot.py: {a.bench}: not found (build first)")
    try:
        threads = [int(t) for t in a.cost_threads.split(",")]
    except ValueError:
        sys.exit(f"robot.py: --cost-threads: expected comma-separated integers, got '{a.cost_threads}'")
    rows, header = [], None
    with tempfile.TemporaryDirectory() as tmp:
        bed = Path(tmp) / "robot_bed.toml"
        bed.write_text(bare_bed((ROOT / "scenes/robot_sand.toml").read_text()))
        scenes = {"+1/R": ROOT / "scenes/robot_sand.toml", "-1/R": ROOT / "scenes/robot_sand_negative.toml", "bed": bed}
        for n in threads:
            for label, scene in scenes.items():
                out = Path(tmp) / f"{label.replace('/', '')}-{n}.csv"
                cmd = [a.bench, f"--scene={scene}", f"--variant={a.variant}", f"--threads={n}", f"--csv={out}"]
                print("+", " ".join(cmd), file=sys.stderr)
                r = subprocess.run(cmd, capture_output=True, text=True)
                if r.returncode != 0:
                    sys.exit(f"robot.py: bench failed on {scene}:\n{r.stderr}")
                with open(out) as f:
                    rd = csv.DictReader(f)
                    header = ["robot"] + rd.fieldnames
                    for row in rd:
                        rows.append({"robot": label, **row})
    tmpfile = a.cost_csv + ".tmp"
    with open(tmpfile, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=header)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmpfile, a.cost_csv)
    print(f"wrote {a.cost_csv}")
    ns = {(r["robot"], int(r["threads"]), r["phase"]): float(r["ns_per_particle_median"]) for r in rows}
    ci = {(r["robot"], int(r["threads"]), r["phase"]): (r["ci_low"], r["ci_high"]) for r in rows}
    parts = {r["robot"]: int(r["particles"]) for r in rows}
    dt = next(float(l.split("=")[1]) for l in open(ROOT / "scenes/robot_sand.toml") if l.strip().startswith("dt"))
    steps = int(round(2 * math.pi / abs(motor_speed(ROOT / "scenes/robot_sand.toml")) / dt))
    print("| scene | threads | sort | P2G | grid | G2P | step [95 % CI] | step / bed | a gait cycle |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in threads:
        for label in scenes:
            st = ns.get((label, n, "step"))
            if st is None:
                continue
            lo, hi = ci[(label, n, "step")]
            ph = [ns.get((label, n, p)) for p in ("sort", "p2g", "grid", "g2p")]
            cyc = st * 1e-9 * parts[label] * steps
            print(f"| {label} | {n} | " + " | ".join("-" if v is None else f"{v:.1f}" for v in ph) +
                  f" | {st:.1f} [{float(lo):.1f}, {float(hi):.1f}] | {st / ns[('bed', n, 'step')]:.2f} | {cyc / 60:.1f} min |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--variant", default="avx2-mls")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--csv", default=str(ROOT / "results/robot.csv"))
    ap.add_argument("--png", default=str(ROOT / "results/robot.png"))
    ap.add_argument("--simulate", default=str(ROOT / "build/release/bench/simulate"))
    ap.add_argument("--bodies-dir", help="read DIR/<scene>-bodies.csv instead of running simulate")
    ap.add_argument("--cost", action="store_true", help="time the step instead (bench --scene), robots against the bare bed")
    ap.add_argument("--cost-threads", default="1,2")
    ap.add_argument("--cost-csv", default=str(ROOT / "results/robot-cost.csv"))
    ap.add_argument("--bench", default=str(ROOT / "build/release/bench/bench"))
    a = ap.parse_args()
    if a.cost:
        return cost(a)
    if a.steps <= 0:
        sys.exit("robot.py: --steps must be positive")
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(a.bodies_dir) if a.bodies_dir else Path(tmp)
        if not a.bodies_dir:
            procs = []
            for name in SCENES.values():
                cmd = [a.simulate, str(ROOT / "scenes" / f"{name}.toml"), f"--variant={a.variant}", f"--threads={a.threads}",
                       f"--steps={a.steps}", f"--bodies={src / (name + '-bodies.csv')}", f"--out={src / (name + '.csv')}", "-q"]
                print("+", " ".join(cmd), file=sys.stderr)
                procs.append(subprocess.Popen(cmd))
            for p in procs:
                if p.wait() != 0:
                    sys.exit(f"robot.py: simulate failed (exit {p.returncode})")
        series = {}
        for curv, name in SCENES.items():
            f = src / f"{name}-bodies.csv"
            if not f.exists():
                sys.exit(f"robot.py: {f} does not exist")
            series[curv] = read_bodies(f)
    period = 2 * math.pi / abs(motor_speed(ROOT / "scenes/robot_sand.toml"))
    lines = ["curvature,t,displacement_x,y,up_y,cycle,cycle_mean_speed"]
    speeds = {}
    for curv, rows in series.items():
        x0 = rows[0][1]
        cycles = {}
        for t, x, y, _ in rows:
            k = int(t / period + 1e-9)
            cycles.setdefault(k, []).append((t, x))
        full = {k: v for k, v in cycles.items() if v[-1][0] - v[0][0] > 0.9 * period}
        speeds[curv] = {k: (v[-1][1] - v[0][1]) / (v[-1][0] - v[0][0]) for k, v in full.items()}
        for t, x, y, up in rows:
            k = int(t / period + 1e-9)
            s = speeds[curv].get(k)
            lines.append(f"{curv},{t:.6g},{x - x0:.6g},{y:.6g},{up:.4g},{k},{'' if s is None else f'{s:.6g}'}")
    for path, text in ((a.csv, "\n".join(lines) + "\n"),):
        tmp = path + ".tmp"
        Path(tmp).write_text(text)
        os.replace(tmp, path)
    print(f"wrote {a.csv}")
    for curv, s in speeds.items():
        low = min(series[curv], key=lambda r: r[3])
        state = (f"rolled over (up_y {low[3]:.2f} at t = {low[0]:.2f} s)" if low[3] < 0.5
                 else f"upright (up_y >= {low[3]:.2f})")
        print(f"  1/r = {curv}: mean speed per gait cycle (m/s): " + ", ".join(f"{v:.4f}" for v in s.values()) + f"; {state}")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("robot.py: matplotlib is missing (Debian: python3-matplotlib, for /usr/bin/python3)")
    fig, ax = plt.subplots(figsize=(6.4, 4))
    for curv, rows in series.items():
        ax.plot([r[0] for r in rows], [100 * (r[1] - rows[0][1]) for r in rows], label=f"1/r = {curv}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("forward displacement (cm)")
    ax.set_title(f"robot on sand, gait cycle {period:.2f} s")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    tmp = a.png + ".tmp.png"
    fig.savefig(tmp, dpi=120)
    os.replace(tmp, a.png)
    print(f"wrote {a.png}")


if __name__ == "__main__":
    main()
