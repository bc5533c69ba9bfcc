#!/usr/bin/env python3
"""What each material and effect costs (issue 10, item 5): the benchmark scene (docs/design.md §3),
then one change at a time, each timed by `bench --scene=FILE`; one tidy CSV, a plot, a
Markdown table (also for the README).

    scripts/effects.py [--cells 100] [--variants avx2-mls,avx2-mls-dense] [--rounds 3]
                       [--model-rounds 2] [--repetitions 1] [--min-time 0.2] [--threads 1] [--configs a,b,...]
                       [--out results/effects.csv] [--readme README.md] [--keep DIR]
                       [--bench PATH]
    scripts/effects.py --from-csv results/effects.csv [--readme README.md]   tables and plot only

Configurations (each a scene file written by this script; the body is docs/design.md §3's cube of
--cells^3 cells at 8 particles per cell, dx = 1/125, cells 13 .. 13 + cells - 1 on each
axis, domain [0, (cells + 25) dx]^3, linear elasticity, E 100, nu 0.3, density 400,
dt 1e-2, gravity (0, -9.8, 0)):

  benchmark        `bench --setup=falling`: the benchmark scene itself, to show that the
                   scene file `bare` times the same
  bare             the benchmark as a scene file: the reference every row is compared with
  corotated, neohookean, fluid, snow, sand
                   the material model (docs/design.md §9, default keys), all else bare
  no-gravity       gravity off
  boundary         the domain boundary, slip (3 cells at each face; the body never reaches it)
  plane            a slip plane collider touching the body's bottom face: point (0, 13 dx, 0),
                   normal +y (the nodes at and below the face are inside it)
  sphere           a slip sphere collider inside the body: its centre, radius a quarter of
                   the body's edge
  damping          velocity damping 0.5 / s
  lazy-bare, lazy-boundary, lazy-plane, lazy-sphere, lazy-damping
                   bare, boundary, plane, sphere and damping with --lazy-effects: one grid
                   update that tests each effect's flag at every node

Measurement: --rounds rounds; each round runs every configuration once (one `bench`
process timing all --variants, --repetitions repetitions of every phase, at --threads
threads), in a rotated order, so that slow drifts of a shared machine spread over all
configurations (interleaved: A B C ... B C ... A). The model configurations run in the
first --model-rounds rounds only: a snow or sand step takes 5 to 20 times the bare one
(most of the sweep's time), and their differences are large. The repetitions of every
round are pooled: the median, and the cv (sample standard deviation / mean) of the pooled
samples (per-repetition values from bench's --benchmark_out JSON). The machine's 1-minute
load average is read before every bench run: the sweep cannot make a shared machine quiet,
but it records how busy it was.

Output columns, one row per variant, configuration and phase (a contract: the plot and the
tables are made from it):
  variant,config,description,scene,model,effects,dispatch,phase,ns_per_particle_median,
  ns_per_particle_cv,samples,delta_ns,delta_pct,useful_flops_per_particle,
  grid_plain_tile_fraction,grid_edge_tile_fraction,verify_max_rel_error,cells,particles,
  threads,rounds,repetitions,load_avg_max,cpu,compiler,git_revision,date
delta_ns and delta_pct: the difference of the median from the bare configuration's (same
variant and phase), in ns per particle and in % of it; ns_per_particle_cv is empty for a
single sample, the tile fractions where bench reports none; rounds is the number of rounds
the configuration ran in; load_avg_max the highest 1-minute load average seen before its
runs. The CSV is written through a
temporary file and renamed (also the .md, the .png and the README); a failed bench run
names its configuration and exits 1 leaving them untouched; bad arguments exit 2.
Beside the CSV: the same name with .md (the table) and .png (scripts/plot_effects.py).
With --readme FILE the table replaces the text between <!-- effects:begin --> and
<!-- effects:end --> in FILE.
"""
import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_csv  # noqa: E402  (the strict CSV reader the other result scripts use)

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PROG = "effects.py"

DX = 0.008  # 1/125 as a double: the same number
FIRST_CELL = 13
PHASES = tuple(bench_csv.PHASES)
MODELS = ("corotated", "neohookean", "fluid", "snow", "sand")
BEGIN, END = "<!-- effects:begin -->", "<!-- effects:end -->"
OUT_COLUMNS = ("variant,config,description,scene,model,effects,dispatch,phase,ns_per_particle_median,"
               "ns_per_particle_cv,samples,delta_ns,delta_pct,useful_flops_per_particle,"
               "grid_plain_tile_fraction,grid_edge_tile_fraction,verify_max_rel_error,cells,particles,"
               "threads,rounds,repetitions,load_avg_max,cpu,compiler,git_revision,date").split(",")
# bench CSV columns this script reads (bench --help lists them).
BENCH_COLUMNS = ("variant", "phase", "particles", "cells", "threads", "verify_max_rel_error",
                 "useful_flops_per_particle", "cpu", "compiler", "git_revision", "date", "scene", "model",
                 "effects", "dispatch", "grid_plain_tile_fraction", "grid_edge_tile_fraction")


class Failure(Exception):
    """A bench run failed: exit 1."""


class BadInput(Exception):
    """Bad arguments or a malformed CSV: exit 2."""


# --- configurations ----------------------------------------------------------------------

def configurations(cells):
    """(name, description, scene changes or None for `bench` without --scene, lazy), in the
    order of the tables. Scene changes: model, gravity, boundary, damping, colliders."""
    lo, hi = FIRST_CELL * DX, (FIRST_CELL + cells) * DX
    mid, edge = 0.5 * (lo + hi), (hi - lo)
    plane = dict(shape="plane", point=[0.0, lo, 0.0], normal=[0.0, 1.0, 0.0], surface="slip")
    sphere = dict(shape="sphere", center=[mid, mid, mid], radius=edge / 4, surface="slip")
    out = [("benchmark", "bench --setup=falling (the benchmark scene)", None, False),
           ("bare", "the benchmark scene as a scene file: linear, gravity", {}, False)]
    for m in MODELS:
        out.append((m, f"model {m}", dict(model=m), False))
    out += [("no-gravity", "gravity off", dict(gravity=False), False),
            ("boundary", "domain boundary, slip", dict(boundary="slip"), False),
            ("plane", "slip plane collider touching the bottom face", dict(colliders=[plane]), False),
            ("sphere", "slip sphere collider inside the body, r = edge/4", dict(colliders=[sphere]), False),
            ("damping", "damping 0.5 / s", dict(damping=0.5), False)]
    for name in ("bare", "boundary", "plane", "sphere", "damping"):
        base = next(c for c in out if c[0] == name)
        out.append(("lazy-" + name, base[1] + ", --lazy-effects", base[2], True))
    return out


def toml_value(v):
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(float(v))


def scene_text(cells, change):
    """The scene file of a configuration: the benchmark scene with `change` applied."""
    size = (cells + 25) * DX
    lo, hi = FIRST_CELL * DX, (FIRST_CELL + cells) * DX
    g = [0.0, -9.8, 0.0] if change.get("gravity", True) else [0.0, 0.0, 0.0]
    lines = [
        "# Written by scripts/effects.py: docs/design.md §3's benchmark scene"
        + (f" at {cells}^3 cells" if cells != 100 else "") + ", with one change.",
        "[grid]", f"dx = {toml_value(DX)}", "origin = [0.0, 0.0, 0.0]", f"size = {toml_value([size] * 3)}",
        "[time]", "dt = 0.01", "steps = 10",
        "[material]", f"model = \"{change.get('model', 'linear')}\"", "E = 100.0", "nu = 0.3", "density = 400.0",
        "[effects]", f"gravity = {toml_value(g)}", f"boundary = \"{change.get('boundary', 'none')}\"",
        f"damping = {toml_value(change.get('damping', 0.0))}",
        "[particles]",
        f"lattice = {{ lower = {toml_value([lo] * 3)}, upper = {toml_value([hi] * 3)}, per_cell = 8 }}",
    ]
    for c in change.get("colliders", []):
        lines.append("[[collider]]")
        lines += [f"{k} = {toml_value(v)}" for k, v in c.items()]
    return "\n".join(lines) + "\n"


# --- running bench -----------------------------------------------------------------------

def list_variants(bench):
    r = subprocess.run([bench, "--list", "--csv"], capture_output=True, text=True)
    if r.returncode != 0:
        raise Failure(f"{bench} --list --csv failed (exit {r.returncode}): {r.stderr.strip()}")
    return {row["name"]: row for row in csv.DictReader(r.stdout.splitlines())}


def run_bench(args, variants, config, scene_file, workdir, round_no):
    """One bench process: returns (CSV rows, {(variant, phase): [ns per particle, ...]})."""
    name, _, change, lazy = config
    out_csv = os.path.join(workdir, f"{name}.{round_no}.csv")
    out_json = os.path.join(workdir, f"{name}.{round_no}.json")
    cmd = [args.bench, "--variant=" + ",".join(variants), f"--threads={args.threads}",
           f"--benchmark_repetitions={args.repetitions}", f"--benchmark_min_time={args.min_time}",
           f"--csv={out_csv}", f"--benchmark_out={out_json}", "--benchmark_out_format=json", "--no-peak"]
    cmd += [f"--cells={args.cells}", "--setup=falling"] if change is None else [f"--scene={scene_file}"]
    if lazy:
        cmd.append("--lazy-effects")
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        tail = "\n".join(r.stderr.strip().splitlines()[-6:])
        raise Failure(f"configuration {name} (round {round_no}): {' '.join(cmd)} exited {r.returncode}:\n{tail}")
    with open(out_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    missing = [c for c in BENCH_COLUMNS if rows and c not in rows[0]]
    if not rows or missing:
        raise Failure(f"configuration {name}: {out_csv}: no rows or missing column(s) {', '.join(missing)}")
    with open(out_json) as f:
        report = json.load(f)
    samples = {}
    have = {(row["variant"], row["phase"]) for row in rows}
    for b in report.get("benchmarks", []):
        if b.get("run_type") != "iteration":
            continue
        variant = b["run_name"].split("/")[0]  # VARIANT/sample/iterations:N/repeats:1/manual_time
        for phase in ("sort", "p2g", "grid", "g2p", "step"):  # one run per sample, a counter per phase
            if f"{phase}_ns" in b and (variant, phase) in have:  # (sort_ns is 0 for a variant that does not sort)
                samples.setdefault((variant, phase), []).append(float(b[f"{phase}_ns"]))
    return rows, samples


def median(xs):
    s = sorted(xs)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def cv(xs):
    if len(xs) < 2:
        return None
    mean = sum(xs) / len(xs)
    var = sum((x - mean) ** 2 for x in xs) / (len(xs) - 1)
    return math.sqrt(var) / mean if mean else None


def fmt(x, spec):
    return "" if x is None else format(x, spec)


def sweep(args):
    listed = list_variants(args.bench)
    variants = []
    for v in args.variants.split(","):
        if v not in listed:
            raise BadInput(f"--variants: unknown variant '{v}' (bench --list names them)")
        if listed[v]["available"] != "yes":
            print(f"{PROG}: skipping {v}: this processor lacks {listed[v]['isa']}", file=sys.stderr)
            continue
        variants.append(v)
    if not variants:
        raise BadInput("--variants: none of them runs on this processor")
    configs = configurations(args.cells)
    if args.configs:
        wanted = args.configs.split(",")
        unknown = [w for w in wanted if w not in [c[0] for c in configs]]
        if unknown:
            raise BadInput(f"--configs: unknown configuration(s) {', '.join(unknown)} "
                           f"(valid: {', '.join(c[0] for c in configs)})")
        configs = [c for c in configs if c[0] in wanted or c[0] == "bare"]

    workdir = args.keep or tempfile.mkdtemp(prefix="effects.")
    os.makedirs(workdir, exist_ok=True)
    try:
        scene_files = {}
        for name, _, change, _ in configs:
            if change is not None:
                scene_files[name] = os.path.join(workdir, f"{name}.toml")
                with open(scene_files[name], "w") as f:
                    f.write(scene_text(args.cells, change))
        pooled = {c[0]: {} for c in configs}
        facts, ran, load = {}, {c[0]: 0 for c in configs}, {c[0]: 0.0 for c in configs}
        t0 = time.time()
        for rnd in range(args.rounds):
            k = rnd % len(configs)
            order = configs[k:] + configs[:k]  # rotated: no configuration always first or last
            order = [c for c in order if not (c[2] and "model" in c[2] and rnd >= args.model_rounds)]
            for i, config in enumerate(order):
                load[config[0]] = max(load[config[0]], os.getloadavg()[0])
                ran[config[0]] += 1
                print(f"{PROG}: round {rnd + 1}/{args.rounds}, {i + 1}/{len(order)}: {config[0]} "
                      f"({time.time() - t0:.0f} s)", file=sys.stderr, flush=True)
                rows, samples = run_bench(args, variants, config, scene_files.get(config[0]), workdir, rnd + 1)
                for key, xs in samples.items():
                    pooled[config[0]].setdefault(key, []).extend(xs)
                if config[0] not in facts:
                    facts[config[0]] = {(r["variant"], r["phase"]): r for r in rows}
        print(f"{PROG}: {len(configs)} configurations x {args.rounds} round(s) in {time.time() - t0:.0f} s",
              file=sys.stderr)
    finally:
        if not args.keep:
            shutil.rmtree(workdir, ignore_errors=True)

    out = []
    for name, description, _, _ in configs:
        for v in variants:
            for phase in PHASES:
                xs = pooled[name].get((v, phase))
                if not xs:
                    continue
                f = facts[name][(v, phase)]
                med = median(xs)
                bare = pooled["bare"].get((v, phase))
                delta = med - median(bare) if bare else None
                out.append(dict(
                    variant=v, config=name, description=description, scene=f["scene"], model=f["model"],
                    effects=f["effects"], dispatch=f["dispatch"], phase=phase,
                    ns_per_particle_median=fmt(med, ".6g"), ns_per_particle_cv=fmt(cv(xs), ".4g"), samples=len(xs),
                    delta_ns=fmt(delta, ".6g"),
                    delta_pct=fmt(100 * delta / median(bare) if bare and median(bare) else None, ".4g"),
                    useful_flops_per_particle=f["useful_flops_per_particle"],
                    grid_plain_tile_fraction=f["grid_plain_tile_fraction"],
                    grid_edge_tile_fraction=f["grid_edge_tile_fraction"],
                    verify_max_rel_error=f["verify_max_rel_error"], cells=args.cells, particles=f["particles"],
                    threads=f["threads"], rounds=ran[name], repetitions=args.repetitions,
                    load_avg_max=f"{load[name]:.2f}", cpu=f["cpu"],
                    compiler=f["compiler"], git_revision=f["git_revision"], date=f["date"]))
    return out


# --- output ------------------------------------------------------------------------------

def write_atomically(path, text, mode="w"):
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".effects.")
    try:
        with os.fdopen(fd, mode) as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def write_csv(path, rows):
    import io
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=OUT_COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    write_atomically(path, buf.getvalue())


def read_csv(path):
    """effects.csv rows, strictly: every column, complete rows; errors name file and line
    (bench_csv.read's checks, the optional numeric columns as float or None)."""
    try:
        rows = bench_csv.read(path, OUT_COLUMNS, numeric=("ns_per_particle_median", "samples"))
    except bench_csv.BadInput as e:
        raise BadInput(str(e))
    for line, row in enumerate(rows, start=2):
        for c in ("ns_per_particle_cv", "delta_ns", "delta_pct", "grid_edge_tile_fraction"):
            try:
                row[c] = float(row[c]) if row[c] != "" else None
            except ValueError:
                raise BadInput(f"{path}:{line}: column {c}: '{row[c]}' is not a number")
    return rows


TABLE_PHASES = ("p2g", "grid", "g2p", "step")


def table(rows):
    """The Markdown table: one row per configuration; per variant and phase the median ns
    per particle and its difference from bare in %."""
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    configs = list(dict.fromkeys(r["config"] for r in rows))
    by = {(r["variant"], r["config"], r["phase"]): r for r in rows}
    head = ["configuration", "effects", "dispatch"]
    for v in variants:
        head += [f"`{v}` {p}" for p in TABLE_PHASES]
    head.append("edge tiles")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in configs:
        first = next(r for r in rows if r["config"] == c)
        cells = [c, first["effects"], first["dispatch"]]
        for v in variants:
            for p in TABLE_PHASES:
                r = by.get((v, c, p))
                if r is None:
                    cells.append("")
                elif c == "bare" or r["delta_pct"] is None:
                    cells.append(f"{r['ns_per_particle_median']:.2f}")
                else:
                    cells.append(f"{r['ns_per_particle_median']:.2f} ({r['delta_pct']:+.1f} %)")
        edge = by.get((variants[0], c, "grid"))
        cells.append("" if edge is None or edge["grid_edge_tile_fraction"] is None
                     else f"{100 * edge['grid_edge_tile_fraction']:.1f} %")
        lines.append("| " + " | ".join(cells) + " |")
    r0 = rows[0]
    cvs = {}
    for p in TABLE_PHASES:
        xs = [r["ns_per_particle_cv"] for r in rows if r["phase"] == p and r["ns_per_particle_cv"] is not None]
        if xs:
            cvs[p] = median(xs)
    samples = sorted({int(r["samples"]) for r in rows})
    loads = [float(r["load_avg_max"]) for r in rows if r["load_avg_max"] != ""]
    n_text = str(samples[0]) if len(samples) == 1 else f"{samples[0]} to {samples[-1]}"
    note = (f"ns per particle, median of {n_text} "
            f"samples (interleaved rounds x {r0['repetitions']} repetition(s); the models in fewer rounds), "
            f"{r0['threads']} thread(s), {r0['particles']} particles; in parentheses the difference from `bare`. ")
    if loads:
        note += f"1-minute load average before the runs: up to {max(loads):.1f} (on {r0['cpu']}). "
    if cvs:
        note += "Typical cv of the samples: " + ", ".join(f"{p} {100 * x:.1f} %" for p, x in cvs.items()) + ". "
    note += ("Edge tiles: the grid update's 4x4x8-node tiles with mass that took the boundary/collider path "
             f"(`{variants[0]}`). {r0['cpu']}, {r0['compiler']}; git {r0['git_revision']}; {r0['date']}.")
    return "\n".join(lines) + "\n\n" + note + "\n"


def update_readme(readme, text):
    with open(readme) as f:
        old = f.read()
    i, j = old.find(BEGIN), old.find(END)
    if i < 0 or j < i:
        raise BadInput(f"{readme}: markers {BEGIN} and {END} not found (in that order)")
    write_atomically(readme, old[:i + len(BEGIN)] + "\n" + text + old[j:])


def plot_python():
    """This interpreter if it has matplotlib, else Debian's (install-deps.sh puts
    python3-matplotlib there)."""
    import importlib.util
    if importlib.util.find_spec("matplotlib") is None and os.access("/usr/bin/python3", os.X_OK):
        return "/usr/bin/python3"
    return sys.executable


def outputs(csv_path, readme, plot=True):
    rows = read_csv(csv_path)
    text = table(rows)
    base = os.path.splitext(csv_path)[0]
    write_atomically(base + ".md", "# What each effect costs\n\nMade by `scripts/effects.py` from `"
                     + os.path.basename(csv_path) + "`.\n\n" + text)
    if plot:
        r = subprocess.run([plot_python(), os.path.join(HERE, "plot_effects.py"), csv_path, "--out", base + ".png"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            print(f"{PROG}: plot_effects.py failed (exit {r.returncode}): {r.stderr.strip()}", file=sys.stderr)
    if readme:
        update_readme(readme, text)
    print(text)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--cells", type=int, default=100, help="the body's edge in cells (default 100: the paper's 8M particles)")
    ap.add_argument("--variants", default="avx2-mls,avx2-mls-dense")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds over all configurations")
    ap.add_argument("--model-rounds", type=int, default=2, help="rounds that include the model configurations")
    ap.add_argument("--repetitions", type=int, default=1, help="bench repetitions per round")
    ap.add_argument("--min-time", type=float, default=0.2, help="bench --benchmark_min_time (s)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--configs", default="", help="a comma list of configurations (bare is always run)")
    ap.add_argument("--out", default=os.path.join(ROOT, "results", "effects.csv"))
    ap.add_argument("--readme", default="", help="replace the table between the effects markers in this file")
    ap.add_argument("--keep", default="", help="keep the scene files and bench outputs in this folder")
    ap.add_argument("--bench", default=os.path.join(ROOT, "build", "release", "bench", "bench"))
    ap.add_argument("--from-csv", default="", help="only remake the .md, .png (and --readme) from this CSV")
    ap.add_argument("--no-plot", action="store_true", help="no .png (no matplotlib needed)")
    args = ap.parse_args()
    try:
        if args.from_csv:
            outputs(args.from_csv, args.readme, plot=not args.no_plot)
            return 0
        if not 1 <= args.cells <= 100:
            raise BadInput(f"--cells must be in 1..100, got {args.cells}")
        if args.rounds < 1 or args.model_rounds < 1 or args.repetitions < 1 or args.threads < 0 or not args.min_time > 0:
            raise BadInput("--rounds, --model-rounds and --repetitions must be >= 1, --threads >= 0, --min-time > 0")
        if not os.path.isdir(os.path.dirname(os.path.abspath(args.out))):
            raise BadInput(f"--out: folder '{os.path.dirname(os.path.abspath(args.out))}' does not exist")
        if not os.access(args.bench, os.X_OK):
            raise BadInput(f"--bench: '{args.bench}' is not an executable (build it, or pass --bench=PATH)")
        rows = sweep(args)
        write_csv(args.out, rows)
        print(f"{PROG}: wrote {args.out} ({len(rows)} rows)", file=sys.stderr)
        outputs(args.out, args.readme, plot=not args.no_plot)
    except BadInput as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    except Failure as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
