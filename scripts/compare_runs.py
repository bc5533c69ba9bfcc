#!/usr/bin/env python3
"""Compares two sets of bench CSVs (say, before and after a change, or our kernel and
yours) phase by phase, as a Markdown table: for each variant and phase, the median over
the runs of each set of bench's per-run median ns per particle, the range over the runs,
the ratio B / A with its 95 % interval, and a verdict: "B faster", "B slower", or "not
distinguishable" where the interval holds 1. Interleave the runs of the two sets
(A B A B ...) on a noisy machine.

    scripts/compare_runs.py --a before-1.csv before-2.csv --b after-1.csv after-2.csv \\
        [--names before after] [--out table.md]
    scripts/compare_runs.py --a run-1.csv run-2.csv ... --variants avx2-mls avx512-mls

The second form compares two variants of the same runs: the ratio of the second's median
to the first's within each run (so a slow minute, which both saw, cancels), for each phase
and thread count both have.

The interval: with 6 or more ratios (paired form) the order-statistic interval of their
median (exact: 1 - 2 P(Binomial(n, 1/2) < k) >= 95 %, whatever the distribution); else a
percentile bootstrap (10,000 resamples, fixed seed) of the ratio of the medians, resampling
each set's runs (or the paired ratios) with replacement. With fewer than 3 runs on either
side there is no interval ("too few runs"): a bootstrap of two values is far too narrow. Every (variant, phase) of A must be in B; errors name the file
and line.
"""
import argparse
import math
import os
import random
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


def bootstrap_interval(a, b=None, confidence=0.95, resamples=10000):
    """Percentile interval of median(b*) / median(a*), or of median(a*) alone when b is None."""
    rng = random.Random(1)
    est = []
    for _ in range(resamples):
        ra = statistics.median(rng.choices(a, k=len(a)))
        est.append(ra if b is None else statistics.median(rng.choices(b, k=len(b))) / ra)
    est.sort()
    lo = est[int((1 - confidence) / 2 * resamples)]
    hi = est[min(resamples - 1, int((1 + confidence) / 2 * resamples))]
    return lo, hi


def verdict(interval, names):
    if interval is None:
        return "too few runs"
    lo, hi = interval
    if lo <= 1 <= hi:
        return "not distinguishable"
    return f"{names[1]} faster" if hi < 1 else f"{names[1]} slower"


def fmt_interval(interval):
    return "-" if interval is None else f"{interval[0]:.3f}-{interval[1]:.3f}"


MIN_RUNS = 3  # the fewest runs (or paired ratios) a side needs for a bootstrap interval
HEAD = ("| variant | phase | threads | {0} ns/particle | {0} range | {1} ns/particle | {1} range | {1} / {0} | "
        "95 % interval | verdict |")


def table(a, b, names):
    order = {p: i for i, p in enumerate(bench_csv.PHASES)}
    lines = [HEAD.format(*names), "|---|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(a, key=lambda k: (k[0], k[2], order[k[1]])):
        if key not in b:
            raise bench_csv.BadInput(f"{key[0]} {key[1]} ({key[2]} threads) is in the {names[0]} runs but not in the "
                                     f"{names[1]} runs")
        ma, mb = statistics.median(a[key]), statistics.median(b[key])
        ci = bootstrap_interval(a[key], b[key]) if min(len(a[key]), len(b[key])) >= MIN_RUNS else None
        lines.append(f"| `{key[0]}` | {key[1]} | {key[2]} | {ma:.2f} | {min(a[key]):.2f}-{max(a[key]):.2f} | "
                     f"{mb:.2f} | {min(b[key]):.2f}-{max(b[key]):.2f} | {mb / ma:.3f} | {fmt_interval(ci)} | "
                     f"{verdict(ci, names)} |")
    return "\n".join(lines) + "\n"


def paired_table(paths, first, second):
    """Two variants of the same runs: the per-run ratio second / first."""
    order = {p: i for i, p in enumerate(bench_csv.PHASES)}
    ratios, times = {}, {}
    for path in paths:
        rows = {(r["variant"], r["phase"], r["threads"]): r["ns_per_particle_median"]
                for r in bench_csv.read(path, NEEDED, numeric=["ns_per_particle_median"])}
        for (v, phase, threads), t in rows.items():
            if v == first and (second, phase, threads) in rows:
                key = (phase, threads)
                ratios.setdefault(key, []).append(rows[(second, phase, threads)] / t)
                times.setdefault(key, ([], []))
                times[key][0].append(t)
                times[key][1].append(rows[(second, phase, threads)])
    if not ratios:
        raise bench_csv.BadInput(f"no phase has both {first} and {second} in the same run (check the names)")
    names = (first, second)
    lines = [f"| phase | threads | {first} ns/particle | {second} ns/particle | runs | {second} / {first} "
             "(median of the runs' ratios) | 95 % interval | verdict |", "|---|---|---|---|---|---|---|---|"]
    for key in sorted(ratios, key=lambda k: (k[1], order[k[0]])):
        r = ratios[key]
        if len(r) >= 6:
            ci, how = bench_csv.order_statistic_interval(r), "order statistics"
        elif len(r) >= MIN_RUNS:
            ci, how = bootstrap_interval(r), "bootstrap"
        else:
            ci, how = None, ""
        lines.append(f"| {key[0]} | {key[1]} | {statistics.median(times[key][0]):.2f} | "
                     f"{statistics.median(times[key][1]):.2f} | {len(r)} | {statistics.median(r):.3f} | "
                     f"{fmt_interval(ci)}{f' ({how})' if how else ''} | {verdict(ci, names)} |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", nargs="+", required=True, help="bench CSVs of the first set")
    ap.add_argument("--b", nargs="+", help="bench CSVs of the second set (not with --variants)")
    ap.add_argument("--variants", nargs=2, metavar=("FIRST", "SECOND"),
                    help="compare two variants within the runs of --a instead of two sets of runs")
    ap.add_argument("--names", nargs=2, default=["A", "B"], metavar=("A", "B"))
    ap.add_argument("--out", help="write the table here (atomically) instead of to stdout")
    args = ap.parse_args()
    if bool(args.b) == bool(args.variants):
        ap.error("give either --b (two sets of runs) or --variants FIRST SECOND (two variants of the --a runs)")
    try:
        if args.variants:
            text = paired_table(args.a, *args.variants)
            _, rev = load(args.a)
            text += f"\n{len(args.a)} run(s), git {', '.join(sorted(rev))}.\n"
        else:
            (a, rev_a), (b, rev_b) = load(args.a), load(args.b)
            text = table(a, b, args.names)
            text += (f"\n{args.names[0]}: git {', '.join(sorted(rev_a))}, {len(args.a)} run(s); "
                     f"{args.names[1]}: git {', '.join(sorted(rev_b))}, {len(args.b)} run(s).\n")
    except bench_csv.BadInput as e:
        print(f"compare_runs.py: error: {e}", file=sys.stderr)
        return 2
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
