#!/usr/bin/env python3
"""What each step up in accuracy costs: a Markdown table from the accuracy study.

    scripts/accuracy_table.py [results/accuracy.csv] [--readme README.md]

Reads the tidy CSV of scripts/accuracy.py and prints one row per step up (f32 -> f64,
quadratic -> cubic, PIC -> APIC, APIC -> MLS, MLS -> PolyPIC, dt -> dt/2, dx -> dx/2,
1 -> 8 and 8 -> 27 particles per cell, APIC -> MLS at equal error): the configurations
compared, the bar's velocity error before -> after and its factor, and the time before ->
after (wall time to the end time, and ns per particle per step) and its factor. Each step
compares rows that differ from the baseline (mls, quadratic, f32, dt = 0.25 of the CFL
estimate, the problem's base dx, 8 particles per cell) in that one knob: on the bar, on
bar_dt for dt/2, on bar_dx for dx/2; the schemes at quadratic order, in f32 where both
schemes have f32 rows, else in f64. A step without rows is a row saying "not measured".
With --readme FILE, the table replaces the text between <!-- accuracy:begin --> and
<!-- accuracy:end --> in FILE (written to a temporary file and renamed). Exits 2 with the
file and line on a malformed CSV, or when the markers are missing.
"""
import argparse
import math
import os
import sys
import tempfile

import accuracy_csv
from accuracy_csv import BASELINE, BadInput, close

BEGIN, END = "<!-- accuracy:begin -->", "<!-- accuracy:end -->"
METRIC = "velocity_error"
PROG = "accuracy_table.py"
KNOBS = ["scheme", "order", "precision", "dt_cfl_fraction", "dx", "ppc"]


def same(a, b):
    return close(a, b) if isinstance(a, float) or isinstance(b, float) else a == b


def candidates(rows, problem, dx0, free=(), **override):
    """Rows of `problem`'s velocity error that have the baseline's knobs (dx: dx0), except
    `override` (set to the given values) and `free` (any value)."""
    want = dict(BASELINE, dx=dx0, **override)
    return [r for r in rows if r["problem"] == problem and r["metric"] == METRIC
            and all(k in free or same(r[k], want[k]) for k in KNOBS)]


def pair(before, after, ok=lambda b, a: True):
    """The before/after pair to compare (of those `ok` allows): the same thread count, impl
    and variant where possible, then the fastest."""
    pairs = [(b, a) for b in before for a in after if ok(b, a)]
    if not pairs:
        return None
    return min(pairs, key=lambda p: (p[0]["threads"] != p[1]["threads"], p[0]["impl"] != p[1]["impl"],
                                     p[0]["variant"] != p[1]["variant"], p[0]["wall_s"], p[1]["wall_s"]))


def factor(before, after):
    if not (math.isfinite(before) and math.isfinite(after)) or before == 0:
        return "—"
    return num(after / before) + "x"


def num(x):
    if not math.isfinite(x):
        return f"{x}"
    a = abs(x)
    if a == 0:
        return "0"
    if a >= 100:
        return f"{x:.0f}"
    if a >= 10:
        return f"{x:.1f}"
    if a >= 0.01:
        return f"{x:#.3g}"
    return f"{x:.2e}"


def sig(x):
    return f"{x:.3g}" if math.isfinite(x) else f"{x}"


def compared(b, a, knob):
    """`v1` -> `v2`, with the knob's values when the variant does not change."""
    text = f"`{b['variant']}` -> `{a['variant']}`" if b["variant"] != a["variant"] else f"`{b['variant']}`"
    if knob == "dt":
        text += f", dt {b['dt']:.4g} -> {a['dt']:.4g} s"
    elif knob == "dx":
        text += f", dx {b['dx']:.4g} -> {a['dx']:.4g} m, " + (
            f"at dt {b['dt']:.4g} s" if close(b["dt"], a["dt"], 1e-3) else f"dt {b['dt']:.4g} -> {a['dt']:.4g} s")
    elif knob == "ppc":
        text += f", {b['ppc']} -> {a['ppc']} per cell"
    return text


def notes_for(b, a):
    out = []
    if b["impl"] != a["impl"]:
        out.append(f"impl {b['impl']} -> {a['impl']}: the time includes the implementation's speed")
    if b["threads"] != a["threads"]:
        out.append(f"threads {b['threads']} -> {a['threads']}")
    return out


def measured(step, b, a, knob, notes=()):
    return [step, compared(b, a, knob), f"{sig(b['value'])} -> {sig(a['value'])}", factor(b["value"], a["value"]),
            f"{sig(b['wall_s'])} -> {sig(a['wall_s'])}", factor(b["wall_s"], a["wall_s"]),
            f"{num(b['ns_per_particle_step'])} -> {num(a['ns_per_particle_step'])}",
            factor(b["ns_per_particle_step"], a["ns_per_particle_step"]), "; ".join(list(notes) + notes_for(b, a))]


def not_measured(step, why):
    return [step, "not measured", "", "", "", "", "", "", why]


def knob_step(rows, step, problem, dx0, before, after, knob, precisions=None):
    """A step from the baseline-with-`before` to the baseline-with-`after`; with
    `precisions`, both sides at the first of them that has both."""
    tried = []
    for prec in precisions or [None]:
        extra = {} if prec is None else {"precision": prec}
        p = pair(candidates(rows, problem, dx0, **dict(extra, **before)),
                 candidates(rows, problem, dx0, **dict(extra, **after)))
        if p:
            notes = [f"{prec} (no f32 pair)"] if prec and prec != precisions[0] else []
            return measured(step, p[0], p[1], knob, notes)
        tried.append(prec)
    return not_measured(step, f"no {problem} rows for both sides" + (f" (tried {', '.join(tried)})"
                                                                     if precisions else ""))


def halving_step(rows, step, problem, knob, dx0):
    """Baseline at the baseline's dt fraction (bar_dt) or the bar's base dx (bar_dx) -> half
    of it; where that value is absent, the largest value that has a half. The dx pair shares
    its dt (bar_dx run at one fixed dt) or its CFL fraction (dt halving with dx). In f32,
    else in f64."""
    free = ("dt_cfl_fraction", "dx") if knob == "dx" else ("dt_cfl_fraction",)
    for prec in ("f32", "f64"):
        cands = candidates(rows, problem, accuracy_csv.base_dx(rows, problem), free=free, precision=prec)
        if cands:
            break
    if not cands:
        return not_measured(step, f"no {problem} rows at the baseline's other knobs (in f32 or f64)")
    if knob == "dt":
        start = [r for r in cands if close(r["dt_cfl_fraction"], BASELINE["dt_cfl_fraction"])]
    else:
        start = [r for r in cands if dx0 is not None and close(r["dx"], dx0)]

    def partners(b, a):
        return knob == "dt" or close(b["dt"], a["dt"], 1e-3) or close(b["dt_cfl_fraction"], a["dt_cfl_fraction"], 1e-3)

    p = None
    first = sorted({r[knob] for r in start}, reverse=True)
    for v in first + sorted({r[knob] for r in cands} - set(first), reverse=True):
        p = pair([r for r in cands if close(r[knob], v)], [r for r in cands if close(r[knob], v / 2, 1e-3)], partners)
        if p:
            break
    if not p:
        return not_measured(step, f"no {problem} rows at {knob} and {knob}/2")
    notes = [] if p[0] in start else [f"from {knob} = {p[0][knob]:.4g}: no {problem} pair from the baseline's {knob}"]
    if prec != "f32":
        notes.insert(0, f"{prec} (no f32 rows)")
    return measured(step, p[0], p[1], knob, notes)


def time_at(curve, e):
    """Wall time at error e on a curve [(error, wall)], log-log interpolated between
    neighbouring points; None outside the curve."""
    for (e1, w1), (e2, w2) in zip(curve, curve[1:]):
        if min(e1, e2) <= e <= max(e1, e2):
            if e1 == e2:
                return min(w1, w2)
            t = (math.log(e) - math.log(e1)) / (math.log(e2) - math.log(e1))
            return math.exp(math.log(w1) + t * (math.log(w2) - math.log(w1)))
    return next((w for err, w in curve if err == e), None)


def equal_error_step(rows, step, dx0, before=None, after=None, knob="scheme", label=("apic", "mls")):
    """Two configurations at the same error (by default APIC -> MLS; `before` and `after`
    override the baseline's knobs): on bar_dx, the wall time each needs to reach the error
    the other has at the base dx (interpolated in dx). Without that, the time ratio on the
    same bar configuration."""
    sides = (before or {"scheme": "apic"}, after or {"scheme": "mls"})
    for prec in ("f32", "f64"):
        curves, base = {}, {}
        for side, match in enumerate(sides):
            rs = [r for r in candidates(rows, "bar_dx", None, free=("dx", "dt_cfl_fraction"), **dict(match, precision=prec))
                  if math.isfinite(r["value"]) and r["value"] > 0 and r["wall_s"] > 0]
            by_variant = {}
            for r in rs:
                by_variant.setdefault(r["variant"], []).append(r)
            if by_variant:
                # the variant with the most points, then the fastest
                v = min(by_variant, key=lambda v: (-len(by_variant[v]), min(r["wall_s"] for r in by_variant[v])))
                rs = sorted(by_variant[v], key=lambda r: -r["dx"])
                curves[side] = rs
                base[side] = next((r for r in rs if dx0 is not None and close(r["dx"], dx0)), rs[0])
        if len(curves) < 2:
            continue
        cv = {s: [(r["value"], r["wall_s"]) for r in curves[s]] for s in curves}
        a, m = base[0], base[1]
        t_a = time_at(cv[0], m["value"])
        if t_a is not None:
            target, ta, tm = m["value"], t_a, m["wall_s"]
        else:
            t_m = time_at(cv[1], a["value"])
            if t_m is None:
                continue
            target, ta, tm = a["value"], a["wall_s"], t_m
        impl = ([f"impl {a['impl']} -> {m['impl']}: the time includes the implementation's speed"]
                if a["impl"] != m["impl"] else [])
        return [step, f"`{a['variant']}` -> `{m['variant']}` on bar_dx", f"{sig(target)} -> {sig(target)}", "1.00x",
                f"{sig(ta)} -> {sig(tm)}", factor(ta, tm), "—", "—",
                "; ".join([f"{prec}; wall time to reach the same error, log-log interpolated in dx between measured "
                           "points"] + impl)]
    # Fallback: the same problem, same dx and dt.
    p = None
    for extra in ({}, {"precision": "f64"}):
        p = p or pair(candidates(rows, "bar", dx0, **dict(sides[0], **extra)),
                      candidates(rows, "bar", dx0, **dict(sides[1], **extra)))
    if not p:
        return not_measured(step, f"no {label[0]} and {label[1]} rows on bar_dx with overlapping errors, nor on the bar")
    return measured(step, p[0], p[1], knob,
                    [f"same bar, dx and dt (bar_dx has no {label[0]} and {label[1]} errors that overlap): the time "
                     "ratio at the same problem"])


def table(rows):
    dx0 = accuracy_csv.base_dx(rows, "bar")
    precs = ("f32", "f64")
    out_rows = [
        knob_step(rows, "f32 -> f64", "bar", dx0, {}, {"precision": "f64"}, "precision"),
        knob_step(rows, "quadratic -> cubic", "bar", dx0, {}, {"order": 3}, "order", precs),
        knob_step(rows, "PIC -> APIC", "bar", dx0, {"scheme": "pic"}, {"scheme": "apic"}, "scheme", precs),
        knob_step(rows, "APIC -> MLS", "bar", dx0, {"scheme": "apic"}, {"scheme": "mls"}, "scheme", precs),
        knob_step(rows, "MLS -> PolyPIC", "bar", dx0, {"scheme": "mls"}, {"scheme": "polypic"}, "scheme", precs),
        halving_step(rows, "dt -> dt/2", "bar_dt", "dt", dx0),
        halving_step(rows, "dx -> dx/2", "bar_dx", "dx", dx0),
        knob_step(rows, "1 -> 8 particles per cell", "bar", dx0, {"ppc": 1}, {}, "ppc"),
        knob_step(rows, "8 -> 27 particles per cell", "bar", dx0, {}, {"ppc": 27}, "ppc"),
        equal_error_step(rows, "APIC -> MLS at equal error", dx0),
        knob_step(rows, "quadratic -> compact kernel (CK-MPM)", "bar", dx0, {}, {"order": accuracy_csv.COMPACT},
                  "order", ("f64",)),
        equal_error_step(rows, "quadratic -> compact kernel at equal error", dx0, {"order": 2},
                         {"order": accuracy_csv.COMPACT}, "order", ("quadratic", "compact-kernel")),
    ]
    head = ["step up in accuracy", "configurations compared", "bar velocity error before -> after",
            "error after/before", "wall s before -> after", "wall after/before", "ns/particle/step before -> after",
            "ns after/before", "note"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in out_rows]
    b = BASELINE
    revs = sorted({r["git_revision"] for r in rows})
    dates = sorted({r["date"] for r in rows})
    cpus = sorted({r["cpu"] for r in rows})
    compilers = sorted({r["compiler"] for r in rows})
    out.append("")
    out.append(f"Baseline: {b['scheme']}, {accuracy_csv.ORDER_NAME[b['order']]}, {b['precision']}, dt = "
               f"{b['dt_cfl_fraction']:g} of the CFL estimate, {b['ppc']} particles per cell"
               + (f", dx = {dx0:.4g} m" if dx0 else "")
               + ". Error: the bar's relative velocity error (bar_dt, bar_dx for the dt and dx rows); "
                 "after/before below 1 is more accurate. Wall: seconds to the problem's end time.")
    out.append(f"{', '.join(cpus)}, {', '.join(compilers)}; git {', '.join(revs)}; {dates[0]}"
               + (f" to {dates[-1]}" if len(dates) > 1 else "") + ".")
    return "\n".join(out) + "\n"


def replace_in(readme, text):
    try:
        with open(readme) as f:
            content = f.read()
    except OSError as e:
        raise BadInput(f"{readme}: {e.strerror}")
    i, j = content.find(BEGIN), content.find(END)
    if i < 0 or j < 0 or j < i:
        raise BadInput(f"{readme}: markers {BEGIN} and {END} not found (in that order)")
    new = content[:i] + BEGIN + "\n" + text + content[j:]
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(readme)))
    try:
        with os.fdopen(fd, "w") as f:
            f.write(new)
        os.chmod(tmp, os.stat(readme).st_mode & 0o7777)
        os.replace(tmp, readme)
    except BaseException:
        os.unlink(tmp)
        raise


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", nargs="?", default="results/accuracy.csv")
    ap.add_argument("--readme")
    args = ap.parse_args()
    try:
        text = table(accuracy_csv.read(args.csv))
        if args.readme:
            replace_in(args.readme, text)
    except BadInput as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
