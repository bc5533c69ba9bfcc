#!/usr/bin/env python3
"""The accuracy study's result scripts (plot_accuracy.py, accuracy_table.py) on a synthetic
results/accuracy.csv that follows the contract of scripts/accuracy.py: the plots are PNGs,
the table has its rows and the right factors, --readme replaces only between the markers,
and a malformed CSV exits 2 naming the file and line.

    tests/test_accuracy_scripts.py [unittest flags]
    tests/test_accuracy_scripts.py --write-synthetic FILE.csv   # the synthetic CSV alone
"""
import csv
import math
import os
import re
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "..", "scripts")
sys.path.insert(0, SCRIPTS)
import accuracy_csv  # noqa: E402

PY = sys.executable
COLUMNS = accuracy_csv.COLUMNS

# --- a synthetic sweep, shaped like the real one -----------------------------------------
L, E, RHO, V = 1.0, 1e4, 400.0, 0.05      # the bar: length, Young's modulus, density, amplitude
C = math.sqrt(E / RHO)                    # bar wave speed, 5 m/s
PERIOD = 2 * L / C                        # first mode's period
DX0 = 1 / 32                              # the bar's base dx
VARIANT = {  # (scheme, order, precision) -> (variant, impl, ns per particle per step)
    ("pic", 2, "f32"): ("avx2-pic", "avx2", 55.0), ("apic", 2, "f32"): ("avx2-apic", "avx2", 95.0),
    ("mls", 2, "f32"): ("avx2-mls", "avx2", 70.0), ("polypic", 2, "f32"): ("scalar-polypic", "scalar", 900.0),
    ("apic", 3, "f32"): ("avx2-apic-cubic-dense", "avx2", 260.0),
    ("mls", 3, "f32"): ("avx2-mls-cubic-dense", "avx2", 180.0),
    ("pic", 2, "f64"): ("ref-pic", "ref", 240.0), ("apic", 2, "f64"): ("ref-apic", "ref", 280.0),
    ("mls", 2, "f64"): ("ref-mls", "ref", 160.0), ("polypic", 2, "f64"): ("ref-polypic", "ref", 1500.0),
    ("apic", 3, "f64"): ("ref-apic-cubic", "ref", 700.0), ("mls", 3, "f64"): ("ref-mls-cubic", "ref", 420.0),
    ("mls", 1, "f64"): ("ref-mls-ck", "ref", 450.0),  # the compact kernel (order 1)
}
SPACE = {"pic": 40.0, "apic": 3.0, "mls": 3.4, "polypic": 1.6}   # error ~ SPACE (dx / L)^2


def bar_error(scheme, order, prec, frac, dx, ppc):
    space = SPACE[scheme] * (dx / L) ** 2 * {2: 1.0, 3: 0.45, 1: 0.4}[order] * (8 / ppc) ** 0.5
    time = (0.4 if scheme != "pic" else 1.5) * frac * dx / L   # symplectic Euler: O(dt), dt ~ frac dx
    return space + time + (2e-6 if prec == "f32" else 1e-14)


def row(problem, metric, value, scheme="mls", order=2, prec="f32", frac=0.25, dx=DX0, ppc=8, variant=None,
        end_time=PERIOD, cells=None, ns_factor=1.0):
    var, impl, ns = VARIANT[(scheme, order, prec)]
    if variant:
        var, impl, ns = variant
    dt = frac * dx / (V + C)
    steps = math.ceil(end_time / dt)
    particles = ppc * (cells if cells is not None else round(L / dx) * round(L / 8 / dx) ** 2)  # an L/8 square bar
    ns *= ns_factor
    return {"problem": problem, "metric": metric, "value": repr(value), "unit": accuracy_csv.METRICS[metric],
            "scheme": scheme, "order": order, "precision": prec, "variant": var, "impl": impl, "dt": repr(dt),
            "dt_cfl_fraction": repr(frac), "dx": repr(dx), "ppc": ppc, "particles": particles, "steps": steps,
            "end_time": repr(end_time), "ns_per_particle_step": repr(ns),
            "wall_s": repr(particles * steps * ns * 1e-9 + 0.002), "threads": 1,
            "cpu": "Intel(R) Xeon(R) Processor", "compiler": "gcc 12.2.0", "flags": "-O3 -march=x86-64-v3",
            "git_revision": "bfe2cf9a0481", "date": "2026-12-15T10:00:00Z"}


def bar_rows(problem, scheme, order, prec, frac=0.25, dx=DX0, ppc=8, variant=None, ns_factor=1.0):
    e = bar_error(scheme, order, prec, frac, dx, ppc)
    kw = dict(scheme=scheme, order=order, prec=prec, frac=frac, dx=dx, ppc=ppc, variant=variant,
              ns_factor=ns_factor)
    out = [row(problem, "velocity_error", e, **kw)]
    if problem == "bar":
        out += [row(problem, "period_error", 0.3 * e, **kw),
                row(problem, "energy_loss_per_period", (60 if scheme == "pic" else 1) * e, **kw)]
    return out


def synthetic_rows(bar_dx_dt="fixed"):
    """The sweep. bar_dx runs at one dt (1/4 of the CFL estimate at the finest dx), as
    scripts/accuracy.py does, or with bar_dx_dt="cfl" at the baseline's CFL fraction (dt
    halving with dx)."""
    rows = []
    # the scheme x order x precision grid on the bar (where a variant exists)
    for (scheme, order, prec) in VARIANT:
        rows += bar_rows("bar", scheme, order, prec)
    # one knob at a time from the baseline
    for frac in (0.5, 0.125, 0.0625):
        rows += bar_rows("bar", "mls", 2, "f32", frac=frac)
    for ppc in (1, 27):
        rows += bar_rows("bar", "mls", 2, "f32", ppc=ppc)
    # a second, slower implementation of the baseline configuration
    rows += bar_rows("bar", "mls", 2, "f32", variant=("avx2-mls-dense", "avx2", 90.0))
    # a blow-up: the error is not a number
    r = row("bar", "velocity_error", float("nan"), frac=1.0)
    rows.append(r)
    # spin: PIC loses angular momentum, the others keep it to rounding
    for (scheme, order, prec) in VARIANT:
        if order == 2:
            kw = dict(scheme=scheme, order=order, prec=prec, dx=1 / 64, end_time=1.0, cells=4000)
            am = 0.6 if scheme == "pic" else (3e-6 if prec == "f32" else 2e-14)
            rows.append(row("spin", "angular_momentum_error", am, **kw))
            rows.append(row("spin", "kinetic_energy_error", 1.5 * am, **kw))
    for frac in (0.125, 0.0625):
        rows.append(row("spin", "angular_momentum_error", 3e-6 * frac / 0.25, frac=frac, dx=1 / 64, end_time=1.0,
                        cells=4000))
    # free fall: exact in f64, to rounding (sometimes exactly) in f32
    for (scheme, order, prec), pos in (((("mls", 2, "f32")), 4.7e-7), (("apic", 2, "f32"), 0.0),
                                       (("pic", 2, "f32"), 2.4e-7), (("mls", 2, "f64"), 0.0),
                                       (("apic", 2, "f64"), 0.0), (("mls", 3, "f32"), 9.5e-7)):
        rows.append(row("free_fall", "position_error", pos, scheme=scheme, order=order, prec=prec, dx=0.01,
                        end_time=0.5, cells=1, ppc=1))
    # convergence: dx halving, dt halving at the base dx
    levels = (1 / 16, 1 / 32, 1 / 64, 1 / 128)
    for key in (("mls", 2, "f32"), ("mls", 2, "f64"), ("apic", 2, "f32"), ("pic", 2, "f32"), ("mls", 3, "f64"),
                ("mls", 1, "f64")):
        for dx in levels:
            frac = 0.25 * levels[-1] / dx if bar_dx_dt == "fixed" else 0.25
            rows += bar_rows("bar_dx", *key, dx=dx, frac=frac)
    for key in (("mls", 2, "f32"), ("mls", 2, "f64"), ("apic", 2, "f32")):
        for frac in (0.5, 0.25, 0.125, 0.0625, 0.03125):
            rows += bar_rows("bar_dt", *key, frac=frac)
    return rows


def write_csv(path, rows, columns=COLUMNS):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def find(rows, problem, variant, metric="velocity_error", **knobs):
    """The one synthetic row of a configuration, with its numbers as floats."""
    out = []
    for r in rows:
        if r["problem"] == problem and r["variant"] == variant and r["metric"] == metric and all(
                math.isclose(float(r[k]), v, rel_tol=1e-9) for k, v in knobs.items()):
            out.append(r)
    assert len(out) == 1, (problem, variant, knobs, len(out))
    return {k: (float(v) if k in accuracy_csv.NUMERIC else v) for k, v in out[0].items()}


# --- the tests ---------------------------------------------------------------------------
def run(*args):
    return subprocess.run([PY] + [str(a) for a in args], capture_output=True, text=True, timeout=120)


def table_rows(text):
    """The table's rows as lists of cells, keyed by their first cell."""
    out = {}
    for line in text.splitlines():
        if line.startswith("| ") and not line.startswith("| step up"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            out[cells[0]] = cells
    return out


def parse_factor(cell):
    m = re.fullmatch(r"([0-9.e+-]+)x", cell)
    assert m, cell
    return float(m.group(1))


STEPS = ["f32 -> f64", "quadratic -> cubic", "PIC -> APIC", "APIC -> MLS", "MLS -> PolyPIC", "dt -> dt/2",
         "dx -> dx/2", "1 -> 8 particles per cell", "8 -> 27 particles per cell", "APIC -> MLS at equal error",
         "quadratic -> compact kernel (CK-MPM)", "quadratic -> compact kernel at equal error"]


class AccuracyScripts(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.dir = cls.tmp.name
        cls.rows = synthetic_rows()
        cls.csv = os.path.join(cls.dir, "accuracy.csv")
        write_csv(cls.csv, cls.rows)
        r = run(os.path.join(SCRIPTS, "accuracy_table.py"), cls.csv)
        assert r.returncode == 0, r.stderr
        cls.table = r.stdout
        cls.by_step = table_rows(r.stdout)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def bad_csv(self, name, mutate, columns=COLUMNS):
        rows = [dict(r) for r in self.rows[:6]]
        mutate(rows)
        path = os.path.join(self.dir, name)
        write_csv(path, rows, columns)
        return path

    # plots
    def test_plots(self):
        out = os.path.join(self.dir, "plots")
        r = run(os.path.join(SCRIPTS, "plot_accuracy.py"), self.csv, f"--outdir={out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        for png in ("accuracy.png", "convergence.png"):
            with open(os.path.join(out, png), "rb") as f:
                self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n", png)
        self.assertEqual(sorted(os.listdir(out)), ["accuracy.png", "convergence.png"])  # no temporary files
        # the NaN blow-up is dropped with a note naming its line; free fall's exact zeros sit at a floor
        self.assertRegex(r.stderr, r"bar velocity_error: line \d+ .*not plotted on a log scale: error nan")
        self.assertIn("free_fall position_error: 3 configuration(s) with error exactly 0 drawn at the floor", r.stderr)

    def test_plots_of_one_problem(self):
        """A CSV with only a convergence problem, or only zeros and negatives, still plots."""
        path = os.path.join(self.dir, "dx_only.csv")
        write_csv(path, [r for r in self.rows if r["problem"] == "bar_dx"])
        out = os.path.join(self.dir, "dx_only")
        r = run(os.path.join(SCRIPTS, "plot_accuracy.py"), path, f"--outdir={out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(os.listdir(out), ["convergence.png"])
        rows = [dict(r) for r in self.rows if r["problem"] == "free_fall"]
        for k, r in enumerate(rows):
            r["value"] = ["0.0", "-1e-9", "0.0"][k % 3]
        path = os.path.join(self.dir, "zeros.csv")
        write_csv(path, rows)
        r = run(os.path.join(SCRIPTS, "plot_accuracy.py"), path, f"--outdir={os.path.join(self.dir, 'zeros')}")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("error -1e-09", r.stderr)

    def test_metric_option(self):
        out = os.path.join(self.dir, "period")
        r = run(os.path.join(SCRIPTS, "plot_accuracy.py"), self.csv, f"--outdir={out}", "--metric",
                "bar=period_error")
        self.assertEqual(r.returncode, 0, r.stderr)
        r = run(os.path.join(SCRIPTS, "plot_accuracy.py"), self.csv, f"--outdir={out}", "--metric", "bar=speed")
        self.assertEqual(r.returncode, 2)
        self.assertIn("--metric bar=speed", r.stderr)

    # malformed input, for both scripts
    def check_rejected(self, path, where, what):
        for script in ("plot_accuracy.py", "accuracy_table.py"):
            r = run(os.path.join(SCRIPTS, script), path, f"--outdir={self.dir}") if script == "plot_accuracy.py" \
                else run(os.path.join(SCRIPTS, script), path)
            self.assertEqual(r.returncode, 2, (script, r.stderr))
            self.assertIn(f"{os.path.basename(path)}:{where}:", r.stderr, script)
            self.assertIn(what, r.stderr, script)
            self.assertNotIn("Traceback", r.stderr)

    def test_missing_column(self):
        path = self.bad_csv("nocol.csv", lambda rows: None, [c for c in COLUMNS if c != "wall_s"])
        self.check_rejected(path, 1, "missing column(s): wall_s")

    def test_not_a_number(self):
        path = self.bad_csv("nan.csv", lambda rows: rows[2].update(dt="fast"))
        self.check_rejected(path, 4, "column dt: 'fast' is not a number")

    def test_unknown_problem(self):
        path = self.bad_csv("problem.csv", lambda rows: rows[4].update(problem="beam"))
        self.check_rejected(path, 6, "unknown problem 'beam'")

    def test_unknown_metric(self):
        path = self.bad_csv("metric.csv", lambda rows: rows[0].update(metric="speed_error"))
        self.check_rejected(path, 2, "unknown metric 'speed_error'")

    def test_other_bad_values(self):
        self.check_rejected(self.bad_csv("scheme.csv", lambda rows: rows[1].update(scheme="flip")), 3,
                            "unknown scheme 'flip'")
        self.check_rejected(self.bad_csv("unit.csv", lambda rows: rows[1].update(unit="m")), 3,
                            "has unit 'm', expected '1'")
        self.check_rejected(self.bad_csv("dx.csv", lambda rows: rows[3].update(dx="0")), 5, "column dx")
        path = os.path.join(self.dir, "short.csv")
        write_csv(path, self.rows[:3])
        with open(path) as f:
            lines = f.read().splitlines()
        with open(path, "w") as f:
            f.write("\n".join(lines[:2] + [lines[2].rsplit(",", 3)[0]]) + "\n")
        self.check_rejected(path, 3, "values, expected 24")
        path = os.path.join(self.dir, "empty.csv")
        write_csv(path, [])
        for script in ("plot_accuracy.py", "accuracy_table.py"):
            r = run(os.path.join(SCRIPTS, script), path)
            self.assertEqual(r.returncode, 2)
            self.assertIn("empty.csv: no result rows", r.stderr)

    # the table
    def test_table_rows(self):
        self.assertEqual(list(self.by_step), STEPS)
        for step in STEPS:
            self.assertNotEqual(self.by_step[step][1], "not measured", step)
        self.assertIn("Baseline: mls, quadratic, f32, dt = 0.25 of the CFL estimate, 8 particles per cell",
                      self.table)

    def check_step(self, step, before, after, variants):
        cells = self.by_step[step]
        self.assertEqual(re.findall(r"`([^`]+)`", cells[1]), variants, step)
        self.assertEqual(cells[2], f"{before['value']:.3g} -> {after['value']:.3g}", step)
        for col, key in ((3, "value"), (5, "wall_s"), (7, "ns_per_particle_step")):
            want = after[key] / before[key]
            self.assertTrue(math.isclose(parse_factor(cells[col]), want, rel_tol=5e-3),
                            f"{step} {key}: table {cells[col]}, want {want:.4g}")

    def test_factors(self):
        rows = self.rows
        base = find(rows, "bar", "avx2-mls", dt_cfl_fraction=0.25, ppc=8)   # not the slower avx2-mls-dense
        self.check_step("f32 -> f64", base, find(rows, "bar", "ref-mls"), ["avx2-mls", "ref-mls"])
        self.check_step("quadratic -> cubic", base, find(rows, "bar", "avx2-mls-cubic-dense"),
                        ["avx2-mls", "avx2-mls-cubic-dense"])
        # the compact kernel exists in f64 only: both sides in f64
        self.check_step("quadratic -> compact kernel (CK-MPM)", find(rows, "bar", "ref-mls"),
                        find(rows, "bar", "ref-mls-ck"), ["ref-mls", "ref-mls-ck"])
        self.check_step("PIC -> APIC", find(rows, "bar", "avx2-pic"), find(rows, "bar", "avx2-apic"),
                        ["avx2-pic", "avx2-apic"])
        self.check_step("APIC -> MLS", find(rows, "bar", "avx2-apic"), base, ["avx2-apic", "avx2-mls"])
        self.check_step("MLS -> PolyPIC", base, find(rows, "bar", "scalar-polypic"), ["avx2-mls", "scalar-polypic"])
        self.check_step("1 -> 8 particles per cell", find(rows, "bar", "avx2-mls", ppc=1), base, ["avx2-mls"])
        self.check_step("8 -> 27 particles per cell", base, find(rows, "bar", "avx2-mls", ppc=27), ["avx2-mls"])
        self.check_step("dt -> dt/2", find(rows, "bar_dt", "avx2-mls", dt_cfl_fraction=0.25),
                        find(rows, "bar_dt", "avx2-mls", dt_cfl_fraction=0.125), ["avx2-mls"])
        self.check_step("dx -> dx/2", find(rows, "bar_dx", "avx2-mls", dx=DX0),
                        find(rows, "bar_dx", "avx2-mls", dx=DX0 / 2), ["avx2-mls"])
        self.assertIn("at dt ", self.by_step["dx -> dx/2"][1])

    def test_dx_at_fixed_cfl(self):
        """bar_dx with dt halving with dx: the pair shares the CFL fraction."""
        rows = synthetic_rows(bar_dx_dt="cfl")
        path = os.path.join(self.dir, "cfl.csv")
        write_csv(path, rows)
        r = run(os.path.join(SCRIPTS, "accuracy_table.py"), path)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.by_step = table_rows(r.stdout)
        self.check_step("dx -> dx/2", find(rows, "bar_dx", "avx2-mls", dx=DX0),
                        find(rows, "bar_dx", "avx2-mls", dx=DX0 / 2), ["avx2-mls"])
        # 8x the particles, 2x the steps
        self.assertTrue(15 < parse_factor(self.by_step["dx -> dx/2"][5]) < 17)

    def test_equal_error(self):
        """APIC's wall time at MLS's base-dx error, interpolated log-log on bar_dx, over MLS's."""
        cells = self.by_step["APIC -> MLS at equal error"]
        m = find(self.rows, "bar_dx", "avx2-mls", dx=DX0)
        curve = sorted(((find(self.rows, "bar_dx", "avx2-apic", dx=dx)["value"],
                         find(self.rows, "bar_dx", "avx2-apic", dx=dx)["wall_s"])
                        for dx in (1 / 16, 1 / 32, 1 / 64, 1 / 128)), reverse=True)
        for (e1, w1), (e2, w2) in zip(curve, curve[1:]):
            if e2 <= m["value"] <= e1:
                t = math.log(m["value"] / e1) / math.log(e2 / e1)
                t_apic = w1 * (w2 / w1) ** t
        self.assertEqual(cells[3], "1.00x")
        self.assertTrue(math.isclose(parse_factor(cells[5]), m["wall_s"] / t_apic, rel_tol=5e-3),
                        (cells[5], m["wall_s"] / t_apic))

    def test_not_measured(self):
        path = os.path.join(self.dir, "bar_only.csv")
        write_csv(path, [r for r in self.rows if r["problem"] == "bar" and r["scheme"] != "polypic"
                         and r["precision"] == "f32"])
        r = run(os.path.join(SCRIPTS, "accuracy_table.py"), path)
        self.assertEqual(r.returncode, 0, r.stderr)
        got = table_rows(r.stdout)
        self.assertEqual(list(got), STEPS)
        for step in ("f32 -> f64", "MLS -> PolyPIC", "dt -> dt/2", "dx -> dx/2"):
            self.assertEqual(got[step][1], "not measured", step)
        self.assertEqual(got["quadratic -> cubic"][1].count("`"), 4)
        # equal error falls back to the time ratio on the same bar
        self.assertIn("time ratio at the same problem", got["APIC -> MLS at equal error"][8])

    def test_f64_fallback(self):
        """PIC -> APIC uses f64 where PIC has no f32 row."""
        path = os.path.join(self.dir, "no_f32_pic.csv")
        write_csv(path, [r for r in self.rows if not (r["scheme"] == "pic" and r["precision"] == "f32")])
        r = run(os.path.join(SCRIPTS, "accuracy_table.py"), path)
        self.assertEqual(r.returncode, 0, r.stderr)
        cells = table_rows(r.stdout)["PIC -> APIC"]
        self.assertEqual(re.findall(r"`([^`]+)`", cells[1]), ["ref-pic", "ref-apic"])
        self.assertIn("f64", cells[8])

    def test_readme(self):
        readme = os.path.join(self.dir, "README.md")
        before = "# title\n\n<!-- results:begin -->\nkeep\n<!-- results:end -->\n\n### What accuracy costs\n\n"
        after = "\n\n![accuracy](results/accuracy.png)\n\n## Variants\n"
        with open(readme, "w") as f:
            f.write(before + "<!-- accuracy:begin -->\nplaceholder\n<!-- accuracy:end -->" + after)
        r = run(os.path.join(SCRIPTS, "accuracy_table.py"), self.csv, f"--readme={readme}")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(readme) as f:
            text = f.read()
        self.assertEqual(text, before + "<!-- accuracy:begin -->\n" + r.stdout + "<!-- accuracy:end -->" + after)
        # twice gives the same file
        run(os.path.join(SCRIPTS, "accuracy_table.py"), self.csv, f"--readme={readme}")
        with open(readme) as f:
            self.assertEqual(f.read(), text)
        # no markers: an error, and the file untouched
        with open(readme, "w") as f:
            f.write(before + after)
        r = run(os.path.join(SCRIPTS, "accuracy_table.py"), self.csv, f"--readme={readme}")
        self.assertEqual(r.returncode, 2)
        self.assertIn("markers <!-- accuracy:begin --> and <!-- accuracy:end --> not found", r.stderr)
        with open(readme) as f:
            self.assertEqual(f.read(), before + after)
        self.assertEqual(sorted(p for p in os.listdir(self.dir) if p.startswith("tmp")), [])


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--write-synthetic":
        write_csv(sys.argv[2], synthetic_rows())
        return
    unittest.main(verbosity=2)


if __name__ == "__main__":
    main()
