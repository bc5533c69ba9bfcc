#!/usr/bin/env python3
"""Plots from bench CSVs: the optimization ladder, a roofline and thread scaling.

    scripts/plot_results.py results/bench-1thread.csv [results/bench-2threads.csv ...] [--peer results/peer-taichi.csv]
                            [--outdir results]

Writes ladder.png (ns per particle of P2G and G2P for every variant, best first, with FPU
utilization), roofline.png (useful FLOPs per byte that the phase must move against
GFLOP/s, under the measured peak and bandwidth: each row's bytes_per_particle, from the
variant's own declaration, and the bandwidth with read-for-ownership, bytes_per_particle /
memory_floor_ns; docs/design.md §4) and, given runs at several thread counts,
scaling.png. Exits 2 with the file, line and column on a malformed CSV.

--peer adds a peer's rows (bench's CSV format, impl "peer": the same step in another
framework, scripts/peer_taichi.py) to the ladder, as a grey hatched bar labelled "(peer)";
the roofline (no peak is measured for a peer) and the scaling plot (a peer is usually
measured in another session than the bench CSVs) leave them out.
"""
import argparse
import os
import sys

import bench_csv
from bench_csv import BadInput

NEEDED = ["variant", "phase", "threads", "ns_per_particle_median", "useful_flops_per_particle", "gflops_median",
          "peak_gflops", "fpu_utilization", "bandwidth_gbs"]
# For CSVs written before bench counted each variant's bytes (no bytes_per_particle column):
# the float SoA particle traffic, P2G reading the 26 fields (104 bytes), G2P reading them and
# writing x, v, C, F (24 fields, 96 bytes), and the copy bandwidth as counted.
BYTES = {"p2g": 104.0, "g2p": 200.0}


def number(r, column):
    try:
        return float(r.get(column, ""))
    except (TypeError, ValueError):
        return None


def traffic(r):
    """(bytes per particle, bandwidth in GB/s) of a row's memory floor: the CSV's own where it
    has them, else the legacy float-SoA bytes and the copy bandwidth as counted."""
    b, floor = number(r, "bytes_per_particle"), number(r, "memory_floor_ns")
    if b and floor:
        return b, b / floor
    return BYTES[r["phase"]], r["bandwidth_gbs"]


def read(path):
    return bench_csv.read(path, NEEDED, numeric=NEEDED[2:])


def read_peer(path):
    """A peer's rows: the times must be numbers; FLOPs, peak and utilization may be empty
    (None)."""
    rows = bench_csv.read(path, NEEDED + ["impl"], numeric=NEEDED[2:4])
    for line, r in enumerate(rows, start=2):
        if r["impl"] != "peer":
            raise BadInput(f"{path}:{line}: --peer: impl is '{r['impl']}', a peer's rows have impl 'peer'")
        for c in NEEDED[4:]:
            try:
                r[c] = float(r[c]) if r[c] != "" else None
            except ValueError:
                raise BadInput(f"{path}:{line}: column {c}: '{r[c]}' is not a number")
        r["peer"] = True
    return rows


def label(r):
    return f"{r['variant']} (peer)" if r.get("peer") else r["variant"]


def ladder(rows, out, plt):
    one = [r for r in rows if r["threads"] == min(x["threads"] for x in rows)]
    by = {}
    for r in one:
        by.setdefault(label(r), {})[r["phase"]] = r
    names = sorted((v for v in by if "p2g" in by[v] and "g2p" in by[v]),
                   key=lambda v: -(by[v]["p2g"]["ns_per_particle_median"] + by[v]["g2p"]["ns_per_particle_median"]))
    fig, ax = plt.subplots(1, 2, figsize=(13, 0.38 * len(names) + 1.8), sharey=True)
    for k, phase in enumerate(("p2g", "g2p")):
        vals = [by[v][phase]["ns_per_particle_median"] for v in names]
        peer = [by[v][phase].get("peer", False) for v in names]
        bars = ax[k].barh(names, vals, color=["0.6" if p else "#c44" if "mls" in v else "#46a" for v, p in zip(names, peer)])
        for b, v, p in zip(bars, names, peer):
            u = by[v][phase]["fpu_utilization"]
            if p:
                b.set_hatch("//")
                b.set_edgecolor("0.25")
                what = f" {b.get_width():.0f} ns, peer: {by[v][phase].get('compiler', 'another framework')}"
            else:
                what = f" {b.get_width():.0f} ns, {100 * u:.1f}% of peak"
            ax[k].text(b.get_width(), b.get_y() + b.get_height() / 2, what, va="center", fontsize=8)
        ax[k].set_xscale("log")
        ax[k].set_xlabel(f"{phase.upper()} ns per particle (log scale; red: MLS-MPM, blue: APIC + gradN"
                         + (", grey: peer" if any(peer) else "") + ")")
        ax[k].set_xlim(right=max(vals) * 6)
    fig.suptitle("The optimization ladder: time per particle and FPU utilization (fraction of the measured "
                 "single-precision peak of each variant's instruction set), one thread"
                 + ("\ngrey hatched: a peer, the same step in another framework (no peak measured for it)"
                    if any(r.get("peer") for r in one) else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def roofline(rows, out, plt):
    rows = [r for r in rows if not r.get("peer")]
    one = [r for r in rows if r["threads"] == min(x["threads"] for x in rows) and r["phase"] in BYTES]
    # A phase that moves no bytes and does no FLOPs of its own has no point: the fused
    # variant's P2G row (its P2G runs inside its G2P pass, whose row carries both).
    one = [r for r in one if r["useful_flops_per_particle"] > 0 and traffic(r)[0] > 0]
    fig, ax = plt.subplots(figsize=(8, 5.5))
    peaks = sorted({r["peak_gflops"] for r in one})
    declared = all(number(r, "bytes_per_particle") for r in one)
    bw = max(traffic(r)[1] for r in one)
    xs = [0.5 * 1.05 ** k for k in range(100)]  # 0.5 .. 60 FLOPs per byte
    for pk in peaks:
        ax.plot(xs, [min(pk, bw * x) for x in xs], color="0.55", lw=0.9)
        ax.text(xs[-1], pk, f"peak {pk:.0f} GFLOP/s", ha="right", va="bottom", fontsize=7)
    ax.text(0.6, 0.62 * bw, f"copy bandwidth {bw:.0f} GB/s" + (" (with read-for-ownership)" if declared else ""),
            fontsize=7, rotation=33)

    def intensity(r):
        return r["useful_flops_per_particle"] / traffic(r)[0]

    # Each point against its own roof: min(its variant's peak, bandwidth x intensity).
    best = max(one, key=lambda r: r["gflops_median"] / min(r["peak_gflops"], traffic(r)[1] * intensity(r)))
    for r in one:
        ai = intensity(r)
        ax.plot(ai, r["gflops_median"], "o" if r["phase"] == "p2g" else "s", ms=5,
                color="#c44" if "mls" in r["variant"] else "#46a")
        if r["variant"] in ("avx2-mls", "avx2-apic", "baseline-apic", "scalar-mls", "avx512-mls") or r is best:
            ax.annotate(f"{r['variant']} {r['phase']}", (ai, r["gflops_median"]), fontsize=7, xytext=(4, 2),
                        textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("useful FLOPs per byte the phase must move (circles P2G, squares G2P)"
                  + ("" if declared else "; legacy CSV: float SoA particle bytes"))
    ax.set_ylabel("useful GFLOP/s, one thread")
    roof = min(best["peak_gflops"], traffic(best)[1] * intensity(best))
    ax.set_title(f"Roofline: the closest to its roof is {best['variant']} {best['phase']}, at "
                 f"{100 * best['gflops_median'] / roof:.0f} % of it", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def scaling(rows, out, plt):
    by = {}
    for r in rows:
        if r["phase"] == "step" and not r.get("peer"):
            by.setdefault(r["variant"], {})[int(r["threads"])] = r["ns_per_particle_median"]
    multi = {v: t for v, t in by.items() if len(t) > 1}
    if not multi:
        return False
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for v, t in sorted(multi.items()):
        ts = sorted(t)
        ax.plot(ts, [t[ts[0]] / t[x] for x in ts], marker="o", label=v)
    top = max(max(t) for t in multi.values())
    ax.plot([1, top], [1, top], color="0.7", ls="--", label="linear")
    ax.set_xlabel("threads")
    ax.set_ylabel("speedup of a whole step (sort + P2G + grid + G2P)")
    ax.set_title("Thread scaling of the threaded variants", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", nargs="+")
    ap.add_argument("--peer", action="append", default=[], help="a peer's CSV (impl 'peer'), e.g. results/peer-taichi.csv")
    ap.add_argument("--outdir", default="results")
    args = ap.parse_args()
    try:
        rows = [r for p in args.csv for r in read(p)] + [r for p in args.peer for r in read_peer(p)]
    except BadInput as e:
        print(f"plot_results.py: error: {e}", file=sys.stderr)
        return 2
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(args.outdir, exist_ok=True)
    ladder(rows, os.path.join(args.outdir, "ladder.png"), plt)
    roofline(rows, os.path.join(args.outdir, "roofline.png"), plt)
    made = ["ladder.png", "roofline.png"]
    if scaling(rows, os.path.join(args.outdir, "scaling.png"), plt):
        made.append("scaling.png")
    print("plot_results.py: wrote " + ", ".join(os.path.join(args.outdir, m) for m in made), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
