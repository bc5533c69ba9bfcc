#!/usr/bin/env python3
"""Compares two sets of bench CSVs (say, before and after a change, or our kernel and
yours) phase by phase, as a Markdown table: for each variant and phase, the median over
the runs of each set of bench's per-run median ns per particle, the range over the runs,
and the ratio B / A. Interleave the runs of the two sets (A B A B ...) on a noisy machine.

    scripts/compare_runs.py --a before-1.csv before-2.csv --b after-1.csv after-2.csv \\
        [--names before after] [--out table.md]

Every (variant, phase) of A must be in B; errors name the file and line.
"""
import argparse
import os
import statistics
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_csv  # noqa: E402

NEEDED = ["variant", "phase", "threads", "ns_per_particle_median", "git_revision"]


def load(paths):
    runs = {}
    revisions = set()
    for path in paths:
        for row in bench_csv.read(path, NEEDED, numeric=["ns_per_particle_median"]):
            runs.setdefault((row["variant"], row["phase"], row["threads"]), []).append(row["ns_per_particle_median"])
            revisions.add(row["git_revision"])
    return runs, revisions


def table(a, b, names):
    order = {p: i for i, p in enumerate(bench_csv.PHASES)}
    lines = [f"| variant | phase | threads | {names[0]} ns/particle | {names[0]} range | {names[1]} ns/particle | "
             f"{names[1]} range | {names[1]} / {names[0]} |", "|---|---|---|---|---|---|---|---|"]
    for key in sorted(a, key=lambda k: (k[0], k[2], order[k[1]])):
        if key not in b:
            raise bench_csv.BadInput(f"{key[0]} {key[1]} ({key[2]} threads) is in the {names[0]} runs but not in the "
                                     f"{names[1]} runs")
        ma, mb = statistics.median(a[key]), statistics.median(b[key])
        lines.append(f"| `{key[0]}` | {key[1]} | {key[2]} | {ma:.2f} | {min(a[key]):.2f}-{max(a[key]):.2f} | "
                     f"{mb:.2f} | {min(b[key]):.2f}-{max(b[key]):.2f} | {mb / ma:.3f} |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", nargs="+", required=True, help="bench CSVs of the first set")
    ap.add_argument("--b", nargs="+", required=True, help="bench CSVs of the second set")
    ap.add_argument("--names", nargs=2, default=["A", "B"], metavar=("A", "B"))
    ap.add_argument("--out", help="write the table here (atomically) instead of to stdout")
    args = ap.parse_args()
    try:
        (a, rev_a), (b, rev_b) = load(args.a), load(args.b)
        text = table(a, b, args.names)
    except bench_csv.BadInput as e:
        print(f"compare_runs.py: error: {e}", file=sys.stderr)
        return 2
    text += (f"\n{args.names[0]}: git {', '.join(sorted(rev_a))}, {len(args.a)} run(s); "
             f"{args.names[1]}: git {', '.join(sorted(rev_b))}, {len(args.b)} run(s).\n")
    if not args.out:
        sys.stdout.write(text)
        return 0
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(args.out)), prefix=".tmp-")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.chmod(tmp, 0o644)  # mkstemp makes it 0600
    os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
