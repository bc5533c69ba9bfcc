#!/usr/bin/env python3
"""The plot of the effect sweep (scripts/effects.py): per variant, three panels; left the
median ns per particle of each phase (bars grouped by configuration, one bar per phase,
whiskers +- one standard deviation of the samples, from the cv), middle the difference from
the bare configuration in ns per particle, right the grid update alone (where the effects
are applied; its bar is too small to see beside the others).

    scripts/plot_effects.py results/effects.csv [--out results/effects.png]

Exits 2 with the file and line on a malformed CSV.
"""
import argparse
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import effects  # noqa: E402  (the CSV reader)

PHASES = ("sort", "p2g", "grid", "g2p", "step")
COLOURS = {"sort": "#999999", "p2g": "#1f77b4", "grid": "#2ca02c", "g2p": "#ff7f0e", "step": "#444444"}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv")
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    try:
        rows = effects.read_csv(args.csv)
    except effects.BadInput as e:
        print(f"plot_effects.py: error: {e}", file=sys.stderr)
        return 2
    out = args.out or os.path.splitext(args.csv)[0] + ".png"

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variants = list(dict.fromkeys(r["variant"] for r in rows))
    configs = list(dict.fromkeys(r["config"] for r in rows))
    by = {(r["variant"], r["config"], r["phase"]): r for r in rows}
    fig, axes = plt.subplots(len(variants), 3, figsize=(24, 4.4 * len(variants)), squeeze=False,
                             gridspec_kw=dict(width_ratios=[3, 3, 2]))
    for row, v in enumerate(variants):
        phases = [p for p in PHASES if any(r["phase"] == p and r["variant"] == v for r in rows)]
        width = 0.8 / len(phases)
        for col, what in enumerate(("ns_per_particle_median", "delta_ns")):
            ax = axes[row][col]
            for k, p in enumerate(phases):
                xs, ys, err = [], [], []
                for i, c in enumerate(configs):
                    r = by.get((v, c, p))
                    if r is None or r[what] is None:
                        continue
                    xs.append(i + (k - (len(phases) - 1) / 2) * width)
                    ys.append(r[what])
                    cv = r["ns_per_particle_cv"]
                    err.append(cv * r["ns_per_particle_median"] if cv is not None else 0.0)
                ax.bar(xs, ys, width, yerr=err, color=COLOURS[p], label=p, capsize=1.5, error_kw=dict(lw=0.6))
            ax.set_xticks(range(len(configs)))
            ax.set_xticklabels(configs, rotation=40, ha="right", fontsize=8)
            ax.axhline(0, color="black", lw=0.5)
            ax.grid(axis="y", alpha=0.3)
            if what == "delta_ns":
                ax.set_title(f"{v}: difference from bare (ns per particle)", fontsize=10)
            else:
                ax.set_title(f"{v}: ns per particle, median (whiskers: one standard deviation)", fontsize=10)
                ax.legend(fontsize=8, ncol=len(phases))
        ax = axes[row][2]
        grid = [(i, by[(v, c, "grid")]) for i, c in enumerate(configs) if (v, c, "grid") in by]
        ax.bar([i for i, _ in grid], [r["ns_per_particle_median"] for _, r in grid], 0.6, color=COLOURS["grid"],
               yerr=[(r["ns_per_particle_cv"] or 0.0) * r["ns_per_particle_median"] for _, r in grid], capsize=2,
               error_kw=dict(lw=0.6))
        ax.set_xticks(range(len(configs)))
        ax.set_xticklabels(configs, rotation=40, ha="right", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
        ax.set_title(f"{v}: the grid update alone (ns per particle)", fontsize=10)
    r0 = rows[0]
    fig.suptitle(f"What each effect costs: {r0['particles']} particles, {r0['threads']} thread(s), "
                 f"{r0['cpu']}, git {r0['git_revision']}", fontsize=11)
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(out)), prefix=".plot_effects.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        os.unlink(tmp)
        raise
    print(f"plot_effects.py: wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
