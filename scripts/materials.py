#!/usr/bin/env python3
"""What each material model costs in the step users run (results/MATERIALS.md, "The model
table"): a cube of each model dropped on the floor, timed by `bench --scene` after impact,
when the material is deformed (snow and sand past yield, the jelly squashed), not at rest.

    scripts/materials.py [--models linear,corotated,...] [--variants avx2-mls,...]
                         [--threads 1] [--repetitions 7] [--rounds 2] [--cells 40]
                         [--out results/materials.csv] [--doc results/materials.md]
                         [--bench PATH] [--simulate PATH] [--keep DIR [--reuse]]
                         [--baseline-bench PATH] [--peer]

Per model: a cube of --cells^3 cells at 8 particles per cell (dx = 0.008 m; 40 cells:
512,000 particles, a 0.32 m cube) moving down at 2 m/s, 2 cells above the floor of a slip
box, its model's parameters below. `simulate --variant=avx2-mls` runs it 240 steps of
1e-4 s (it lands after about 80 and squashes); that state (x, v, C, F and jp) is the
scene `bench --scene` times: each sample is a reset cycle of 10 steps from it, with
sort, P2G, grid and G2P timed within the same steps. Rounds: every round runs one bench
process per model (all --variants interleaved inside it), the models in an order rotated
from round to round. A row's value is the median of its rounds' medians, its interval the
union of their 95 % intervals (ci_low, ci_high). Ratios to linear are of values from the
same rounds.

With --peer, the Taichi peer (scripts/peer_taichi.sh --scene, variant taichi-mls) runs
each model's scene in every round too, right after bench's run of that model, at the same
thread count: checked against ref-mls on a small problem of the model first, then timed on
the same state. Its rows join the table, and a last table gives each model's peer step
over the best variant's.

Models (E Pa, nu, density kg/m^3, keys):
  linear, corotated, neohookean   E 1e5, nu 0.3, 1000
  fluid                           E 1e5, nu 0.3, 1000 (bulk modulus E / (3 (1 - 2 nu)))
  snow                            E 1.4e5, nu 0.2, 400, theta_c 2.5e-2, theta_s 7.5e-3, xi 10
  sand                            E 3.5e5, nu 0.3, 1600, friction angle 30 degrees
"""
import argparse
import csv
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DX = 0.008
MODELS = {
    "linear": dict(E=1e5, nu=0.3, density=1000),
    "corotated": dict(E=1e5, nu=0.3, density=1000),
    "neohookean": dict(E=1e5, nu=0.3, density=1000),
    "fluid": dict(E=1e5, nu=0.3, density=1000),
    "snow": dict(E=1.4e5, nu=0.2, density=400, theta_c=2.5e-2, theta_s=7.5e-3, hardening=10.0),
    "sand": dict(E=3.5e5, nu=0.3, density=1600, friction_angle=30.0),
}
PHASES = ("sort", "p2g", "grid", "g2p", "step")


def scene_text(model, particles, steps):
    keys = MODELS[model]
    mat = "\n".join(f"{k} = {v!r}" for k, v in keys.items())
    return f"""[grid]
dx = {DX}
size = [{SIZE}, {SIZE}, {SIZE}]
[time]
dt = 1e-4
steps = {steps}
[material]
model = "{model}"
{mat}
[effects]
gravity = [0.0, -9.8, 0.0]
boundary = "slip"
[particles]
file = "{particles}"
"""


def write_cube(path, cells, density):
    import numpy as np

    n = 2 * cells  # 2 particles per cell per axis
    lo = np.array([(SIZE - cells * DX) / 2, 5 * DX, (SIZE - cells * DX) / 2])
    g = (np.arange(n) + 0.5) * (DX / 2)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1) + lo
    m = len(x)
    vol = (DX / 2) ** 3
    cols = np.zeros((m, 26))
    cols[:, 0:3] = x
    cols[:, 4] = -2.0
    cols[:, 15] = cols[:, 19] = cols[:, 23] = 1.0
    cols[:, 24] = density * vol
    cols[:, 25] = vol
    header = "x,y,z,vx,vy,vz," + ",".join(f"c{r}{c}" for r in range(3) for c in range(3)) + "," + \
        ",".join(f"f{r}{c}" for r in range(3) for c in range(3)) + ",mass,volume"
    np.savetxt(path, cols, delimiter=",", header=header, comments="", fmt="%.9g")
    return m


def run(cmd, **kw):
    print("+", " ".join(str(c) for c in cmd), file=sys.stderr, flush=True)
    return subprocess.run([str(c) for c in cmd], check=True, **kw)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--variants", default="avx2-mls")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repetitions", type=int, default=7,
                    help="samples per variant per round (6 or more give each round's median a 95 %% interval)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--cells", type=int, default=40)
    ap.add_argument("--out", default=str(ROOT / "results/materials.csv"))
    ap.add_argument("--doc", default=str(ROOT / "results/materials.md"))
    ap.add_argument("--bench", default=str(ROOT / "build/release/bench/bench"))
    ap.add_argument("--simulate", default=str(ROOT / "build/release/bench/simulate"))
    ap.add_argument("--keep", help="keep the scenes and states in this folder")
    ap.add_argument("--reuse", action="store_true", help="with --keep: use the states already there (same --cells)")
    ap.add_argument("--peer", action="store_true",
                    help="run the Taichi peer on every model too (scripts/peer_taichi.sh: Taichi from PyPI into .venv-peer/)")
    ap.add_argument("--bench-args", default="", help="more arguments for bench (space-separated)")
    ap.add_argument("--baseline-bench", help="also time every scene with this (older) bench binary, interleaved "
                    "with --bench in every round, and give the ratios (a before/after of the same states)")
    a = ap.parse_args()
    models = a.models.split(",")
    for m in models:
        if m not in MODELS:
            sys.exit(f"materials.py: unknown model '{m}' in --models (valid: {', '.join(MODELS)})")
    global SIZE
    SIZE = round((a.cells + 30) * DX, 6)
    if a.keep:
        work = Path(a.keep)
        work.mkdir(parents=True, exist_ok=True)
        measure(a, models, work)
    else:
        # the scenes and states are about 1.8 GB at the default size: removed on every exit
        with tempfile.TemporaryDirectory(prefix="mpm-materials-") as tmp:
            measure(a, models, Path(tmp))


def measure(a, models, work):
    scenes = {}
    for m in models:
        start = work / f"{m}_start.csv"
        state = work / f"{m}_impact.csv"
        n = 8 * a.cells ** 3
        if not (a.reuse and state.exists()):
            write_cube(start, a.cells, MODELS[m]["density"])
            drop = work / f"{m}_drop.toml"
            drop.write_text(scene_text(m, start.name, 240))
            run([a.simulate, drop, "--variant=avx2-mls", "--out", state, "-q", f"--threads={a.threads}"])
        timed = work / f"{m}.toml"
        timed.write_text(scene_text(m, state.name, 10))
        scenes[m] = (timed, n)
    rows, base_rows = {}, {}
    benches = [(a.bench, rows)] + ([(a.baseline_bench, base_rows)] if a.baseline_bench else [])
    for r in range(a.rounds):
        order = models[r % len(models):] + models[:r % len(models)]
        for m in order:
            for i, (exe, into) in enumerate(benches if (r + models.index(m)) % 2 == 0 else benches[::-1]):
                out = work / f"{m}_r{r}_{'base' if into is base_rows else 'new'}.csv"
                run([exe, f"--scene={scenes[m][0]}", f"--variant={a.variants}", f"--threads={a.threads}",
                     f"--benchmark_repetitions={a.repetitions}", f"--csv={out}",
                     *a.bench_args.split()], stdout=subprocess.DEVNULL)
                for row in csv.DictReader(open(out)):
                    into.setdefault((m, row["variant"], row["phase"]), []).append(row)
            if a.peer:
                out = work / f"{m}_r{r}_peer.csv"
                run([ROOT / "scripts/peer_taichi.sh", f"--scene={scenes[m][0]}", f"--threads={a.threads}",
                     f"--repetitions={a.repetitions}", f"--csv={out}"], stdout=subprocess.DEVNULL)
                for row in csv.DictReader(open(out)):
                    rows.setdefault((m, row["variant"], row["phase"]), []).append(row)
    write_outputs(a, models, rows, scenes, base_rows)


def median(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def pooled(rows):
    return {k: median([float(r["ns_per_particle_median"]) for r in rs]) for k, rs in rows.items()}


def write_outputs(a, models, rows, scenes, base_rows):
    ours = a.variants.split(",")
    variants = ours + (["taichi-mls"] if a.peer else [])
    table, intervals = {}, {}
    out_rows = []
    meta = None
    for (m, v, ph), rs in rows.items():
        # each bench row's ns_per_particle is a median of its samples; pool the rounds by the
        # median of the round medians, and keep the widest interval
        ns = median([float(r["ns_per_particle_median"]) for r in rs])
        # the union of the rounds' 95 % intervals of the median (bench's order statistics:
        # with 6 or more samples a round has one)
        cis = [(float(r["ci_low"]), float(r["ci_high"])) for r in rs if r.get("ci_low") and r.get("ci_high")]
        lo = min((c[0] for c in cis), default=float("nan"))
        hi = max((c[1] for c in cis), default=float("nan"))
        table[(m, v, ph)] = ns
        intervals[(m, v, ph)] = (lo, hi)
        meta = rs[0]
        out_rows.append(dict(model=m, variant=v, phase=ph, threads=a.threads, particles=scenes[m][1],
                             ns_per_particle=f"{ns:.3f}", ci_low=f"{lo:.3f}", ci_high=f"{hi:.3f}",
                             rounds=len(rs), samples=sum(int(r.get("samples") or r["repetitions"]) for r in rs),
                             git_revision=rs[0]["git_revision"], cpu=rs[0].get("cpu", ""),
                             date=rs[0].get("date", "")))
    out_rows.sort(key=lambda r: (models.index(r["model"]), variants.index(r["variant"]) if r["variant"] in variants else 99,
                                 PHASES.index(r["phase"]) if r["phase"] in PHASES else 99))
    tmp = a.out + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(out_rows[0]))
        w.writeheader()
        w.writerows(out_rows)
    os.replace(tmp, a.out)
    lines = [f"Per-model cost, ns per particle (median of {a.rounds} rounds x {a.repetitions} samples), "
             f"{a.threads} thread(s), {scenes[models[0]][1]:,} particles after impact; "
             f"revision {meta['git_revision']}, {meta.get('cpu', '')}", ""]
    for v in variants:
        lines += [f"`{v}`:", "", "| model | sort | P2G | grid | G2P | step | step's 95 % interval | step / linear "
                  "| P2G / linear |", "|---|---|---|---|---|---|---|---|---|"]
        base = table.get(("linear", v, "step"))
        base_p2g = table.get(("linear", v, "p2g"))
        for m in models:
            t = [table.get((m, v, ph)) for ph in PHASES]
            if t[4] is None:
                continue
            ratio = f"{t[4] / base:.2f}" if base else "-"
            pr = f"{t[1] / base_p2g:.2f}" if base_p2g and t[1] else "-"
            lo, hi = intervals[(m, v, "step")]
            ci = f"[{lo:.1f}, {hi:.1f}]" if lo == lo and hi == hi else "-"
            lines.append(f"| {m} | " + " | ".join("-" if x is None else f"{x:.1f}" for x in t) + f" | {ci} | {ratio} | {pr} |")
        lines.append("")
    if a.peer:
        lines += ["The peer against our best variant per model, whole step (same rounds, same states, "
                  f"{a.threads} thread(s)):", "", "| model | taichi-mls step | best variant | its step | peer / best |",
                  "|---|---|---|---|---|"]
        for m in models:
            peer = table.get((m, "taichi-mls", "step"))
            cands = [(table[(m, v, "step")], v) for v in ours if (m, v, "step") in table]
            if peer is None or not cands:
                continue
            best, who = min(cands)
            lines.append(f"| {m} | {peer:.1f} | `{who}` | {best:.1f} | {peer / best:.1f}x |")
        lines.append("")
    if base_rows:
        base = pooled(base_rows)
        brev = next(iter(base_rows.values()))[0]["git_revision"]
        lines += [f"Before ({brev}) and after ({meta['git_revision']}), the same states, interleaved in every round; "
                  "after / before:", ""]
        for v in variants:
            lines += [f"`{v}`:", "", "| model | P2G before | P2G after | G2P before | G2P after | step before | step after "
                      "| step after / before |", "|---|---|---|---|---|---|---|---|"]
            for m in models:
                g = lambda t, ph: t.get((m, v, ph))
                if g(base, "step") is None or g(table, "step") is None:
                    continue
                lines.append(f"| {m} | {g(base, 'p2g'):.1f} | {g(table, 'p2g'):.1f} | {g(base, 'g2p'):.1f} | "
                             f"{g(table, 'g2p'):.1f} | {g(base, 'step'):.1f} | {g(table, 'step'):.1f} | "
                             f"{g(table, 'step') / g(base, 'step'):.2f} |")
            lines.append("")
    tmp = a.doc + ".tmp"
    Path(tmp).write_text("\n".join(lines) + "\n")
    os.replace(tmp, a.doc)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
