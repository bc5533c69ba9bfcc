#!/usr/bin/env python3
"""Implicit MLS-MPM's cost from bench --hvp CSVs: per variant and thread count the Hessian
action (hvp: ns per particle, GFLOP/s, utilization), the explicit step of the same run, the
backward-Euler step (implicit_step: ns per particle per step, Newton and CG iterations per
step) and their ratios.

    scripts/implicit_bench_table.py A.csv [B.csv ...] [--doc results/IMPLICIT.md [--doc README.md]]

Prints the table; with --doc (repeatable), also replaces the text between
<!-- implicit-bench:begin --> and <!-- implicit-bench:end --> in each such file. A CSV without hvp rows is an error naming it."""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_csv  # noqa: E402

BEGIN, END = "<!-- implicit-bench:begin -->", "<!-- implicit-bench:end -->"
REQUIRED = ["variant", "phase", "threads", "particles", "repetitions", "ns_per_particle_median", "gflops_median",
            "fpu_utilization", "newton_per_step", "cg_per_step", "cpu", "git_revision", "date"]


def table(paths):
    lines = ["| variant | threads | particles | hvp ns/particle | GFLOP/s | util | explicit step ns/particle | "
             "hvp / explicit step | implicit_step ns/particle | Newton / step | CG / step | implicit / explicit step |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    facts = set()
    for path in paths:
        rows = bench_csv.read(path, REQUIRED, numeric=["ns_per_particle_median"])
        by = {(r["variant"], r["phase"]): r for r in rows}
        variants = [v for (v, p) in by if p == "hvp"]
        if not variants:
            raise bench_csv.BadInput(f"{path}: no hvp rows (run bench with --hvp)")
        for v in variants:
            h, s, i = by[(v, "hvp")], by.get((v, "step")), by.get((v, "implicit_step"))
            util = f"{100 * float(h['fpu_utilization']):.1f} %" if h["fpu_utilization"] else "-"
            step = s["ns_per_particle_median"] if s else None
            ins = i["ns_per_particle_median"] if i else None
            cells = [f"`{v}`", h["threads"], h["particles"], f"{h['ns_per_particle_median']:.1f}",
                     f"{float(h['gflops_median']):.2f}", util, f"{step:.1f}" if step else "-",
                     f"{h['ns_per_particle_median'] / step:.2f}" if step else "-", f"{ins:.1f}" if ins else "-",
                     i["newton_per_step"] if i else "-", i["cg_per_step"] if i else "-",
                     f"{ins / step:.1f}" if ins and step else "-"]
            lines.append("| " + " | ".join(cells) + " |")
            facts.add(f"{h['cpu']}, revision {h['git_revision']}, {h['date']}; {h['repetitions']} hvp repetitions, "
                      f"{i['repetitions'] if i else 0} implicit steps (medians)")
    return "\n".join(lines) + "\n\n" + "\n".join(f"Source: {f}." for f in sorted(facts)) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", nargs="+", help="bench CSVs written with --hvp")
    ap.add_argument("--doc", action="append", default=[], help="a Markdown file with the implicit-bench markers to update")
    args = ap.parse_args()
    try:
        text = table(args.csv)
        print(text, end="")
        for doc in args.doc:
            bench_csv.replace_between(doc, BEGIN, END, text)
    except bench_csv.BadInput as e:
        print(f"implicit_bench_table.py: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
