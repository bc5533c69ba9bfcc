"""Reading results/accuracy.csv strictly, for plot_accuracy.py and accuracy_table.py.

The format is a contract with scripts/accuracy.py, which writes the file: a tidy CSV, one
row per configuration and metric, with the columns COLUMNS (every one required; extra
columns are ignored). Every error names the file and line.
"""
import csv
import math

from bench_csv import BadInput

COLUMNS = ["problem", "metric", "value", "unit", "scheme", "order", "precision", "variant", "impl", "dt",
           "dt_cfl_fraction", "dx", "ppc", "particles", "steps", "end_time", "ns_per_particle_step", "wall_s",
           "threads", "cpu", "compiler", "flags", "git_revision", "date"]
NUMERIC = ["value", "order", "dt", "dt_cfl_fraction", "dx", "ppc", "particles", "steps", "end_time",
           "ns_per_particle_step", "wall_s", "threads"]
POSITIVE = ["dt", "dt_cfl_fraction", "dx", "ppc"]          # > 0
NON_NEGATIVE = ["particles", "steps", "end_time", "ns_per_particle_step", "wall_s", "threads"]  # >= 0
INTEGER = ["order", "ppc", "particles", "steps", "threads"]
PROBLEMS = ["bar", "spin", "free_fall", "bar_dx", "bar_dt"]
# metric -> its unit: every error is relative ("1") except the free fall's position error.
METRICS = {"velocity_error": "1", "period_error": "1", "energy_loss_per_period": "1",
           "angular_momentum_error": "1", "kinetic_energy_error": "1", "position_error": "m"}
SCHEMES = ["pic", "apic", "mls", "polypic"]
COMPACT = 1  # the compact kernel of CK-MPM (ref-mls-ck)
ORDERS = [2, 3, COMPACT]
PRECISIONS = ["f32", "f64"]
# The sweep's baseline; its dx is the problem's own (base_dx).
BASELINE = {"scheme": "mls", "order": 2, "precision": "f32", "dt_cfl_fraction": 0.25, "ppc": 8}
ORDER_NAME = {2: "quadratic", 3: "cubic", COMPACT: "compact"}
SCHEME_NAME = {"pic": "PIC", "apic": "APIC", "mls": "MLS", "polypic": "PolyPIC"}


def _check(path, line, row):
    def bad(msg):
        raise BadInput(f"{path}:{line}: {msg}")

    for c in NUMERIC:
        try:
            row[c] = float(row[c])
        except ValueError:
            bad(f"column {c}: '{row[c]}' is not a number")
    for c in POSITIVE:
        if not row[c] > 0 or math.isinf(row[c]):
            bad(f"column {c}: {row[c]:g} must be a positive finite number")
    for c in NON_NEGATIVE:
        if not row[c] >= 0 or math.isinf(row[c]):
            bad(f"column {c}: {row[c]:g} must be a finite number >= 0")
    for c in INTEGER:
        if not math.isfinite(row[c]) or row[c] != int(row[c]):
            bad(f"column {c}: {row[c]:g} is not an integer")
        row[c] = int(row[c])
    if row["problem"] not in PROBLEMS:
        bad(f"unknown problem '{row['problem']}' (valid: {', '.join(PROBLEMS)})")
    if row["metric"] not in METRICS:
        bad(f"unknown metric '{row['metric']}' (valid: {', '.join(METRICS)})")
    if row["unit"] != METRICS[row["metric"]]:
        bad(f"metric {row['metric']} has unit '{row['unit']}', expected '{METRICS[row['metric']]}'")
    if row["scheme"] not in SCHEMES:
        bad(f"unknown scheme '{row['scheme']}' (valid: {', '.join(SCHEMES)})")
    if row["order"] not in ORDERS:
        bad(f"column order: {row['order']} (valid: 2 quadratic, 3 cubic, 1 compact)")
    if row["precision"] not in PRECISIONS:
        bad(f"unknown precision '{row['precision']}' (valid: {', '.join(PRECISIONS)})")
    for c in ("variant", "impl"):
        if not row[c].strip():
            bad(f"column {c} is empty")
    row["line"] = line


def read(path):
    """The rows of an accuracy CSV as dicts, numbers converted (integers to int), each with
    its line number in "line"."""
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise BadInput(f"{path}:1: missing column(s): {', '.join(missing)}")
            rows = []
            for row in reader:
                line = reader.line_num
                if None in row or None in row.values():
                    n = len([v for v in row.values() if v is not None]) + len(row.get(None) or [])
                    raise BadInput(f"{path}:{line}: row has {n} values, expected {len(reader.fieldnames)}")
                _check(path, line, row)
                rows.append(row)
    except OSError as e:
        raise BadInput(f"{path}: {e.strerror}")
    except csv.Error as e:
        raise BadInput(f"{path}: {e}")
    if not rows:
        raise BadInput(f"{path}: no result rows")
    return rows


def close(a, b, rel=1e-6):
    return abs(a - b) <= rel * max(abs(a), abs(b))


def base_dx(rows, problem):
    """The problem's base dx: the dx most of its rows have (the larger on a tie)."""
    count = {}
    for r in rows:
        if r["problem"] == problem:
            key = next((d for d in count if close(d, r["dx"])), r["dx"])
            count[key] = count.get(key, 0) + 1
    if not count:
        return None
    return max(count, key=lambda d: (count[d], d))


def base_ppc(rows, problem):
    """The particles per cell most of the problem's rows have (the baseline's on a tie)."""
    count = {}
    for r in rows:
        if r["problem"] == problem:
            count[r["ppc"]] = count.get(r["ppc"], 0) + 1
    return max(count, key=lambda p: (count[p], p == BASELINE["ppc"])) if count else BASELINE["ppc"]


def ratio_name(x, base, sym):
    """'dt/4', '2dt', 'dt x 0.3' for x relative to base."""
    if close(x, base):
        return ""
    q = base / x
    if q > 1 and close(q, round(q)):
        return f"{sym}/{round(q)}"
    if q < 1 and close(1 / q, round(1 / q)):
        return f"{round(1 / q)}{sym}"
    return f"{sym}x{x / base:.3g}"


def short_name(r, dx0, ppc0=BASELINE["ppc"]):
    """A configuration's short name: 'mls q f32', then what differs from the baseline's
    dt fraction and from the problem's base dx (dx0) and particles per cell (ppc0):
    'mls q f32 dt/4'."""
    parts = [r["scheme"], "q" if r["order"] == 2 else "c", r["precision"]]
    dt = ratio_name(r["dt_cfl_fraction"], BASELINE["dt_cfl_fraction"], "dt")
    dx = ratio_name(r["dx"], dx0, "dx") if dx0 else ""
    parts += [p for p in (dt, dx) if p]
    if r["ppc"] != ppc0:
        parts.append(f"ppc{r['ppc']}")
    return " ".join(parts)
