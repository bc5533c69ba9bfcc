#!/usr/bin/env python3
"""Turns bench CSVs into the README's results table.

    scripts/make_table.py results/bench.csv [more.csv ...] [--readme README.md]

Prints a Markdown table (one row per variant and thread count, one column per phase, ns
per particle, median over repetitions) and, with --readme, replaces the text between
<!-- results:begin --> and <!-- results:end --> in that file. Fails with a message naming
the file, line and column on a malformed CSV.
"""
import argparse
import os
import sys
import tempfile

import bench_csv
from bench_csv import PHASES, BadInput

REQUIRED = ["variant", "scheme", "impl", "layout", "precision", "isa", "phase", "particles", "threads",
            "repetitions", "ns_per_particle_median", "cpu", "compiler", "git_revision", "date", "arrangement"]
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


def read(path):
    rows = bench_csv.read(path, REQUIRED, numeric=["ns_per_particle_median"])
    for r in rows:
        r["ns"] = r["ns_per_particle_median"]
    return rows


def table(rows):
    by_key = {}
    for r in rows:  # the first file that has a (variant, threads, phase) wins
        by_key.setdefault((r["variant"], int(r["threads"])), {}).setdefault(r["phase"], r)
    phases = [p for p in PHASES if any(p in v for v in by_key.values())]
    base = {t: v for (n, t), v in by_key.items() if n == "baseline-apic"}

    def speedup(phases_of, t, phase):
        b = base.get(t, {}).get(phase)
        me = phases_of.get(phase)
        return f"{b['ns'] / me['ns']:.2f}x" if b and me else ""

    out = ["| variant | scheme | impl | layout | precision | threads | "
           + " | ".join(f"{p} ns/particle" for p in phases) + " | P2G vs baseline | G2P vs baseline |",
           "|" + "---|" * (8 + len(phases))]
    for (name, t), ph in sorted(by_key.items(), key=lambda kv: (kv[0][1], -kv[1]["step"]["ns"] if "step" in kv[1] else 0)):
        any_row = next(iter(ph.values()))
        cells = [f"{ph[p]['ns']:.1f}" if p in ph else "" for p in phases]
        out.append(f"| `{name}` | {any_row['scheme']} | {any_row['impl']} | {any_row['layout']} | {any_row['precision']} | "
                   f"{t} | " + " | ".join(cells) + f" | {speedup(ph, t, 'p2g')} | {speedup(ph, t, 'g2p')} |")
    first = rows[0]
    revs = sorted({r["git_revision"] for r in rows})
    dates = sorted({r["date"] for r in rows})
    out.append("")
    out.append(f"{first['particles']} particles ({first['arrangement']}), median of {first['repetitions']} repetitions; "
               f"{first['cpu']}, {first['compiler']}; git {', '.join(revs)}; {dates[0]}"
               + (f" to {dates[-1]}" if len(dates) > 1 else "") + ".")
    return "\n".join(out) + "\n"


def replace_in(readme, text):
    with open(readme) as f:
        content = f.read()
    if BEGIN not in content or END not in content:
        raise BadInput(f"{readme}: markers {BEGIN} and {END} not found")
    head, rest = content.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    new = head + BEGIN + "\n" + text + END + tail
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(readme)))
    with os.fdopen(fd, "w") as f:
        f.write(new)
    os.replace(tmp, readme)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", nargs="+")
    ap.add_argument("--readme")
    args = ap.parse_args()
    try:
        rows = [r for path in args.csv for r in read(path)]
        text = table(rows)
        if args.readme:
            replace_in(args.readme, text)
        sys.stdout.write(text)
    except BadInput as e:
        print(f"make_table.py: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
