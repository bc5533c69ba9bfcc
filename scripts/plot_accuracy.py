#!/usr/bin/env python3
"""Plots of the accuracy study: what each configuration's error costs in time.

    scripts/plot_accuracy.py [results/accuracy.csv] [--outdir results] [--metric PROBLEM=METRIC ...]

Reads the tidy CSV of scripts/accuracy.py (one row per configuration and metric) and writes

- accuracy.png: error against the wall time to reach the problem's end time, log-log, one
  point per configuration, one panel per problem (bar: velocity_error, spin:
  angular_momentum_error, free_fall: position_error unless --metric says otherwise), colour
  = scheme, marker = kernel (circle quadratic, square cubic, diamond compact), filled = f32, hollow =
  f64; the Pareto front (the lowest error reached in at most that time) is a step line and
  its points carry a short configuration name ("mls q f32 dt/4": scheme, q(uadratic) or
  c(ubic), precision, then what differs from the baseline's dt, dx and particles per cell);
- convergence.png: bar_dx's velocity error against dx and bar_dt's against dt, log-log, one
  line per (scheme, order, precision), with reference slopes 1 and 2 and the least-squares
  slope of each line in the legend.

A log axis cannot show an error <= 0 or a non-finite one: negative and non-finite errors
are dropped with a note on stderr; errors exactly 0 (free fall can be exact to rounding)
are drawn at a floor that the panel names. Exits 2 with the file and line on a malformed CSV.
"""
import argparse
import math
import os
import sys
import tempfile

import accuracy_csv
from accuracy_csv import BASELINE, METRICS, BadInput

PANELS = {"bar": "velocity_error", "spin": "angular_momentum_error", "free_fall": "position_error"}
CONVERGENCE = {"bar_dx": ("dx", "cell size dx, m"), "bar_dt": ("dt", "time step dt, s")}
TITLES = {"bar": "free-free elastic bar", "spin": "spinning stress-free body", "free_fall": "free fall",
          "bar_dx": "bar, dx halved (spatial convergence)", "bar_dt": "bar, dt halved (temporal convergence)"}
LABELS = {"velocity_error": "relative velocity error", "period_error": "relative period error",
          "energy_loss_per_period": "relative energy lost per period",
          "angular_momentum_error": "relative angular momentum error",
          "kinetic_energy_error": "relative kinetic energy error", "position_error": "position error"}
COLOURS = {"pic": "#2ca02c", "apic": "#1f77b4", "mls": "#d62728", "polypic": "#9467bd"}
MARKERS = {2: "o", 3: "s", 1: "D"}  # quadratic, cubic, the compact kernel
PROG = "plot_accuracy.py"


def note(msg):
    print(f"{PROG}: note: {msg}", file=sys.stderr)


def style(r):
    """Matplotlib keyword arguments for a configuration's marker."""
    c = COLOURS[r["scheme"]]
    return dict(marker=MARKERS[r["order"]], color=c, markeredgecolor=c,
                markerfacecolor=c if r["precision"] == "f32" else "white", markeredgewidth=1.3)


def config_key(r):
    return (r["variant"], r["scheme"], r["order"], r["precision"], r["dt"], r["dx"], r["ppc"], r["threads"])


def unique(rows, what):
    """One row per configuration: the first; later duplicates are noted."""
    seen, out = set(), []
    for r in rows:
        k = config_key(r)
        if k in seen:
            note(f"{what}: line {r['line']} repeats the configuration of an earlier line; the first is plotted")
            continue
        seen.add(k)
        out.append(r)
    return out


def pareto(points):
    """The points no other point beats on both time and error: sorted by time, each one
    has a lower error than every faster (or equally fast) point."""
    front, best = [], math.inf
    for p in sorted(points, key=lambda p: (p["x"], p["y"])):
        if p["y"] < best:
            front.append(p)
            best = p["y"]
    return front


def save(fig, path):
    """Writes the figure to a temporary file beside path, then renames it."""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110, format="png")
        os.chmod(tmp, 0o644)  # mkstemp makes it 0600
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def log_axes(ax):
    """Log-log axes."""
    ax.set_xscale("log")
    ax.set_yscale("log")


def label_minor_ticks(ax):
    """Labels a subset of the minor ticks of an axis whose view spans under 1.2 decades (at
    most one major tick), and none on the others, where they would crowd. After the limits
    are set."""
    from matplotlib.ticker import LogFormatterSciNotation, NullFormatter
    for axis, lim in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        if math.log10(max(lim) / min(lim)) < 1.2:
            axis.set_minor_formatter(LogFormatterSciNotation(labelOnlyBase=False, minor_thresholds=(2, 0.5)))
        else:
            axis.set_minor_formatter(NullFormatter())


def legend_handles(rows, extra=()):
    from matplotlib.lines import Line2D
    hs = [Line2D([], [], ls="", marker="o", color=COLOURS[s], label=accuracy_csv.SCHEME_NAME[s], ms=7)
          for s in accuracy_csv.SCHEMES if any(r["scheme"] == s for r in rows)]
    for o in accuracy_csv.ORDERS:
        for p in accuracy_csv.PRECISIONS:
            if any(r["order"] == o and r["precision"] == p for r in rows):
                hs.append(Line2D([], [], ls="", marker=MARKERS[o], color="0.3", ms=7, markeredgewidth=1.3,
                                 markerfacecolor="0.3" if p == "f32" else "white",
                                 label=f"{accuracy_csv.ORDER_NAME[o]} {p}"))
    return hs + list(extra)


def accuracy_panel(ax, rows, problem, metric):
    what = f"{problem} {metric}"
    pts = [r for r in rows if r["problem"] == problem and r["metric"] == metric]
    pts = unique(pts, what)
    dx0 = accuracy_csv.base_dx(rows, problem)
    ppc0 = accuracy_csv.base_ppc(rows, problem)
    kept, zeros, dropped = [], [], []
    for r in pts:
        if not r["wall_s"] > 0:
            dropped.append((r, f"wall_s {r['wall_s']:g}"))
        elif not math.isfinite(r["value"]) or r["value"] < 0:
            dropped.append((r, f"error {r['value']:g}"))
        elif r["value"] == 0:
            zeros.append(r)
        else:
            kept.append(r)
    for r, why in dropped:
        note(f"{what}: line {r['line']} ({r['variant']}, {accuracy_csv.short_name(r, dx0, ppc0)}) not plotted on a log "
             f"scale: {why}")
    positive = [r["value"] for r in kept]
    floor = min(positive) / 10 if positive else 1e-16
    if zeros:
        note(f"{what}: {len(zeros)} configuration(s) with error exactly 0 drawn at the floor {floor:.1e}")
    points = [dict(r=r, x=r["wall_s"], y=r["value"]) for r in kept] + \
             [dict(r=r, x=r["wall_s"], y=floor) for r in zeros]
    unit = METRICS[metric]
    log_axes(ax)
    ax.set_xlabel("wall time to the end time, s")
    ax.set_ylabel(f"{LABELS[metric]}" + (" (relative, 1)" if unit == "1" else f", {unit}"))
    ends = sorted({r["end_time"] for r in pts})
    ax.set_title(TITLES[problem] + (f", to t = {ends[0]:.3g} s" if len(ends) == 1 else ""), fontsize=10)
    if not points:
        ax.text(0.5, 0.5, "no point with a positive error and wall time", transform=ax.transAxes, ha="center")
        return
    for p in points:
        ax.plot(p["x"], p["y"], ls="", ms=6, zorder=3, **style(p["r"]))
    front = pareto(points)
    for p in front:
        p["name"] = accuracy_csv.short_name(p["r"], dx0, ppc0)
    names = [p["name"] for p in front]
    for p in front:  # two implementations of one configuration: say which
        if names.count(p["name"]) > 1:
            p["name"] += f" ({p['r']['variant']})"
    xs = [p["x"] for p in points]
    ys = [p["y"] for p in points]
    xlo, xhi = min(xs) / 3, max(xs) * 2
    # Log-space margins: above the data (more with a note), and under it the lower 35 % of
    # the panel for the front's labels, which hang down from their points.
    top = 0.5
    decades = max(math.log10(max(ys) / min(ys)), 1.0)
    fx = [p["x"] for p in front] + [xhi]
    fy = [p["y"] for p in front] + [front[-1]["y"]]
    ax.step(fx, fy, where="post", color="0.35", lw=1.1, zorder=2)
    notes = []
    if zeros:
        ax.axhline(floor, color="0.5", ls=":", lw=0.9, zorder=1)
        notes.append(f"{len(zeros)} with error exactly 0, drawn at {floor:.2g} (dotted)")

    if dropped:
        notes.append(f"{len(dropped)} not shown (error < 0 or not finite)")
    box = None
    if notes:
        box = ax.text(0.98, 0.98, "\n".join(notes), transform=ax.transAxes, ha="right", va="top", fontsize=7,
                      color="0.25", bbox=dict(boxstyle="round", fc="white", ec="0.8"))
        top += 0.25 * len(notes) * (decades + top)
    ax.set_xlim(xlo, xhi)
    ax.set_ylim(min(ys) / 10 ** (0.35 / 0.65 * (decades + top)), max(ys) * 10 ** top)
    label_minor_ticks(ax)
    ax.grid(True, which="major", color="0.9", lw=0.6)
    return dict(ax=ax, front=front, points=points, box=box)


# Where a front point's label may go: (dx, dy) in points from the point, alignment,
# rotation, and whether a leader line is drawn. First straight down, reading upwards: below
# a front point nothing is faster and more accurate, and neighbouring front points are
# apart in time; then beside it; then farther out with a leader line.
NEAR = [(-5, -5, "right", "top"), (0, -8, "center", "top"), (-7, 0, "right", "center"), (6, -5, "left", "top"),
        (-5, 5, "right", "bottom"), (7, 0, "left", "center"), (0, 8, "center", "bottom"), (5, 5, "left", "bottom")]
PLACES = [(dx, -6, "center", "top", 90, False) for dx in (0, -7, 7)] + \
         [(dx, dy, ha, va, 0, False) for dx, dy, ha, va in NEAR] + \
         [(k * dx, k * dy, ha, va, 0, True) for k in (3, 6) for dx, dy, ha, va in NEAR]


def place_labels(fig, panel):
    """Labels the front's points, each where it overlaps no earlier label, no point and
    no note, and stays inside the axes (else where it overlaps least)."""
    from matplotlib.text import Text
    ax = panel["ax"]
    renderer = fig.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    obstacles = []
    for p in panel["points"]:
        x, y = ax.transData.transform((p["x"], p["y"]))
        obstacles.append((x - 5, y - 5, x + 5, y + 5))
    front = panel["front"]
    for p, q in zip(front, front[1:]):  # the step line's vertical segments
        x, y0 = ax.transData.transform((q["x"], q["y"]))
        _, y1 = ax.transData.transform((q["x"], p["y"]))
        obstacles.append((x - 1, y0, x + 1, y1))
    if panel["box"] is not None:
        b = panel["box"].get_window_extent(renderer)
        obstacles.append((b.x0, b.y0, b.x1, b.y1))

    def cost(b):
        x0, y0, x1, y1 = b
        out = max(0, frame.x0 - x0) + max(0, x1 - frame.x1) + max(0, frame.y0 - y0) + max(0, y1 - frame.y1)
        over = sum(max(0, min(x1, o[2]) - max(x0, o[0])) * max(0, min(y1, o[3]) - max(y0, o[1])) for o in obstacles)
        return over + 1000 * out

    for p in panel["front"]:
        best = None
        for dx, dy, ha, va, rotation, far in PLACES:
            t = ax.annotate(p["name"], (p["x"], p["y"]), xytext=(dx, dy), textcoords="offset points", ha=ha, va=va,
                            rotation=rotation, fontsize=7, color="0.15", zorder=4,
                            arrowprops=dict(arrowstyle="-", color="0.6", lw=0.6, shrinkA=0, shrinkB=3) if far else None)
            t.update_positions(renderer)
            b = Text.get_window_extent(t, renderer)  # the text alone, not its leader line
            b = (b.x0 - 1, b.y0 - 1, b.x1 + 1, b.y1 + 1)
            c = cost(b)
            if best is None or c < best[0]:
                if best is not None:
                    best[1].remove()
                best = (c, t, b)
            else:
                t.remove()
            if c == 0:
                break
        obstacles.append(best[2])


def accuracy_figure(rows, metrics, out, plt):
    problems = [p for p in PANELS if any(r["problem"] == p for r in rows)]
    if not problems:
        note("no bar, spin or free_fall rows: accuracy.png not written")
        return False
    fig, axes = plt.subplots(1, len(problems), figsize=(5.2 * len(problems) + 0.6, 5.4), squeeze=False)
    panels = [accuracy_panel(ax, rows, problem, metrics[problem]) for ax, problem in zip(axes[0], problems)]
    from matplotlib.lines import Line2D
    front = Line2D([], [], color="0.35", lw=1.1, label="Pareto front: lowest error in at most that time")
    used = [r for r in rows if r["problem"] in problems]
    hs = legend_handles(used, [front])
    fig.legend(handles=hs, loc="lower center", ncol=min(len(hs), 5), fontsize=8, frameon=False)
    fig.suptitle("What accuracy costs: error against wall time to solution, one point per configuration "
                 f"(baseline: {base_text()})", fontsize=10)
    fig.tight_layout(rect=(0, 0.1, 1, 0.96))
    for panel in panels:
        if panel:
            place_labels(fig, panel)
    save(fig, out)
    plt.close(fig)
    return True


def base_text():
    b = BASELINE
    return (f"{b['scheme']} {accuracy_csv.ORDER_NAME[b['order']]} {b['precision']}, dt = {b['dt_cfl_fraction']:g} "
            f"CFL, {b['ppc']} particles per cell")


def fit_slope(xs, ys):
    lx = [math.log(x) for x in xs]
    ly = [math.log(y) for y in ys]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    sxx = sum((a - mx) ** 2 for a in lx)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sxx if sxx > 0 else float("nan")


def convergence_panel(ax, rows, problem, metric):
    knob, xlabel = CONVERGENCE[problem]
    what = f"{problem} {metric}"
    pts = unique([r for r in rows if r["problem"] == problem and r["metric"] == metric], what)
    groups = {}
    for r in pts:
        groups.setdefault((accuracy_csv.SCHEMES.index(r["scheme"]), r["order"], r["precision"]), []).append(r)
    # dt or its CFL fraction goes with dx in bar_dx, so neither splits a line there
    others = ["variant", "ppc"] + (["dx"] if knob == "dt" else [])
    allx, ally, lines = [], [], 0
    # f64 first and larger, so that an f32 line on top of it leaves its ring visible
    for (s, order, prec), rs in sorted(groups.items(), key=lambda kv: (kv[0][2] != "f64", kv[0])):
        # A knob other than the swept one that varies within the group splits it into lines.
        varying = [o for o in others if len({r[o] for r in rs}) > 1]
        sub = {}
        for r in rs:
            sub.setdefault(tuple(r[o] for o in varying), []).append(r)
        for vals, line_rows in sorted(sub.items()):
            good = []
            for r in sorted(line_rows, key=lambda r: r[knob]):
                if math.isfinite(r["value"]) and r["value"] > 0:
                    good.append(r)
                else:
                    note(f"{what}: line {r['line']} ({r['variant']}, {knob} {r[knob]:g}) not plotted on a log "
                         f"scale: error {r['value']:g}")
            if not good:
                continue
            xs, ys = [r[knob] for r in good], [r["value"] for r in good]
            name = f"{accuracy_csv.SCHEMES[s]} {({2: 'q', 3: 'c'}).get(order, 'ck')} {prec}"
            name += "".join(f" {o}={v}" for o, v in zip(varying, vals))
            slope = fit_slope(xs, ys) if len(xs) > 1 else float("nan")
            label = f"{name}: slope {slope:.2f}" if math.isfinite(slope) else f"{name} (one point)"
            ax.plot(xs, ys, lw=1.2, ms=8.5 if prec == "f64" else 5.5, label=label, **style(good[0]))
            allx += xs
            ally += ys
            lines += 1
    log_axes(ax)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(LABELS[metric] + (" (relative, 1)" if METRICS[metric] == "1" else f", {METRICS[metric]}"))
    ax.set_title(TITLES[problem], fontsize=10)
    ax.grid(True, which="major", color="0.9", lw=0.6)
    if not lines:
        ax.text(0.5, 0.5, f"no {metric} row with a positive error", transform=ax.transAxes, ha="center")
        return
    # Reference slopes, each a factor 2 under every point so that it sits under the data.
    x1, x0 = max(allx), min(allx)
    for order, ls in ((1, "--"), (2, ":")):
        y1 = min(y / (x / x1) ** order for x, y in zip(allx, ally)) / 2
        ax.plot([x0, x1], [y1 * (x0 / x1) ** order, y1], color="0.45", ls=ls, lw=1.0,
                label=f"reference slope {order}")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    label_minor_ticks(ax)


def convergence_figure(rows, out, plt):
    problems = [p for p in CONVERGENCE if any(r["problem"] == p for r in rows)]
    if not problems:
        note("no bar_dx or bar_dt rows: convergence.png not written")
        return False
    nlines = max(len({(r["scheme"], r["order"], r["precision"], r["variant"]) for r in rows if r["problem"] == p})
                 for p in problems)
    fig, axes = plt.subplots(1, len(problems), figsize=(6.2 * len(problems), 5.0 + 0.2 * ((nlines + 3) // 2)),
                             squeeze=False)
    for ax, problem in zip(axes[0], problems):
        convergence_panel(ax, rows, problem, "velocity_error")
    fig.suptitle("Convergence of the bar's velocity error: one line per scheme, order and precision "
                 "(filled f32, hollow f64; circle quadratic, square cubic, diamond compact)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    save(fig, out)
    plt.close(fig)
    return True


def parse_metrics(items):
    metrics = dict(PANELS)
    for item in items:
        problem, _, metric = item.partition("=")
        if problem not in PANELS or metric not in METRICS:
            raise BadInput(f"--metric {item}: expected PROBLEM=METRIC with PROBLEM one of {', '.join(PANELS)} and "
                           f"METRIC one of {', '.join(METRICS)}")
        metrics[problem] = metric
    return metrics


def choose_metrics(rows, metrics, explicit):
    """A problem without its panel's metric falls back to the first metric it has."""
    for problem, metric in list(metrics.items()):
        have = [m for m in METRICS if any(r["problem"] == problem and r["metric"] == m for r in rows)]
        if have and metric not in have:
            if problem in explicit:
                raise BadInput(f"--metric {problem}={metric}: no {problem} row has that metric "
                               f"(it has {', '.join(have)})")
            note(f"{problem}: no {metric} rows; plotting {have[0]}")
            metrics[problem] = have[0]
    return metrics


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", nargs="?", default="results/accuracy.csv")
    ap.add_argument("--outdir", default="results")
    ap.add_argument("--metric", action="append", default=[], metavar="PROBLEM=METRIC",
                    help="the metric of a panel of accuracy.png (default: " +
                         ", ".join(f"{p}={m}" for p, m in PANELS.items()) + ")")
    args = ap.parse_args()
    try:
        metrics = parse_metrics(args.metric)
        rows = accuracy_csv.read(args.csv)
        metrics = choose_metrics(rows, metrics, {i.partition("=")[0] for i in args.metric})
    except BadInput as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(args.outdir, exist_ok=True)
    made = []
    if accuracy_figure(rows, metrics, os.path.join(args.outdir, "accuracy.png"), plt):
        made.append("accuracy.png")
    if convergence_figure(rows, os.path.join(args.outdir, "convergence.png"), plt):
        made.append("convergence.png")
    if not made:
        print(f"{PROG}: error: {args.csv}: no rows of a problem to plot", file=sys.stderr)
        return 2
    print(f"{PROG}: wrote " + ", ".join(os.path.join(args.outdir, m) for m in made), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
