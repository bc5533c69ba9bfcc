"""Reading bench's CSV files strictly, for the result scripts (make_table.py,
plot_results.py): every required column present, every row complete, the named columns
numbers; errors name the file and line."""
import csv
import math
import os
import tempfile

PHASES = ["sort", "p2g", "grid", "g2p", "step", "hvp", "implicit_step"]


class BadInput(Exception):
    pass


def setup_of(row):
    """The setup a row ran: its scene column ("benchmark", the falling setup's name before
    bench had two, counts as "falling")."""
    scene = row.get("scene", "benchmark")
    return "falling" if scene == "benchmark" else scene


def read(path, required, numeric=()):
    """Rows of a bench CSV as dicts, with the `numeric` columns converted to float."""
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in required if c not in (reader.fieldnames or [])]
            if missing:
                raise BadInput(f"{path}:1: missing column(s): {', '.join(missing)}")
            rows = []
            for line, row in enumerate(reader, start=2):
                if None in row or None in row.values():
                    n = len([v for v in row.values() if v is not None]) + len(row.get(None) or [])
                    raise BadInput(f"{path}:{line}: row has {n} values, expected {len(reader.fieldnames)}")
                for c in numeric:
                    try:
                        row[c] = float(row[c])
                    except ValueError:
                        raise BadInput(f"{path}:{line}: column {c}: '{row[c]}' is not a number")
                if "phase" in row and row["phase"] not in PHASES:
                    raise BadInput(f"{path}:{line}: unknown phase '{row['phase']}' (valid: {', '.join(PHASES)})")
                rows.append(row)
    except OSError as e:
        raise BadInput(f"{path}: {e.strerror}")
    if not rows:
        raise BadInput(f"{path}: no result rows")
    return rows


def write_atomic(path, text):
    """Writes text to path through a temporary file in the same folder and a rename."""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)))
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def replace_between(path, begin, end, text):
    """Replaces what lies between the markers begin and end in the file at path."""
    with open(path) as f:
        s = f.read()
    if begin not in s or end not in s:
        raise BadInput(f"{path}: markers {begin} and {end} not found")
    a, b = s.index(begin) + len(begin), s.index(end)
    write_atomic(path, s[:a] + "\n" + text + s[b:])


def order_statistic_interval(x, confidence=0.95):
    """The 95 % interval of the median of x from order statistics, as bench computes it
    (kernels/mpm/harness/stats.hpp): [x_(k), x_(n+1-k)] with the largest k whose coverage 1 - 2 P(Bin(n, 1/2) < k) >= confidence."""
    x, n = sorted(x), len(x)
    best, cdf = None, 0.0
    for k in range(1, (n + 1) // 2 + 1):
        cdf += math.comb(n, k - 1) / 2 ** n
        if 1 - 2 * cdf < confidence:
            break
        best = k
    return (x[best - 1], x[n - best]) if best else None
