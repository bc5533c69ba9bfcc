#!/usr/bin/env python3
"""scripts/accuracy.py --quick on the real simulate: the CSV contract (columns in order,
numbers finite, metadata filled), and what the known answers say the runs must show:
the bar's convergence order in dx, PIC losing angular momentum where APIC, MLS and PolyPIC
keep it, and free fall exact to rounding. A failed simulate run leaves no CSV."""
import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(os.path.dirname(HERE), "scripts", "accuracy.py")
SIMULATE = BENCH = None
COLUMNS = ("problem,metric,value,unit,scheme,order,precision,variant,impl,dt,dt_cfl_fraction,dx,ppc,"
           "particles,steps,end_time,ns_per_particle_step,wall_s,threads,cpu,compiler,flags,"
           "git_revision,date").split(",")
NUMERIC = ("value", "order", "dt", "dt_cfl_fraction", "dx", "ppc", "particles", "steps", "end_time",
           "ns_per_particle_step", "wall_s", "threads")
TEXT = ("problem", "metric", "unit", "scheme", "precision", "variant", "impl", "cpu", "compiler", "flags",
        "git_revision", "date")
METRICS = {"bar": {"velocity_error", "period_error", "energy_loss_per_period"},
           "spin": {"angular_momentum_error", "kinetic_energy_error"},
           "free_fall": {"position_error"}}
METRICS["bar_dx"] = METRICS["bar_dt"] = METRICS["bar"]


def accuracy(*args):
    return subprocess.run([sys.executable, SCRIPT, f"--simulate={SIMULATE}", f"--bench={BENCH}", *args],
                          capture_output=True, text=True, timeout=600)


class Accuracy(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        out = os.path.join(cls.tmp.name, "accuracy.csv")
        r = accuracy("--quick", f"--out={out}")
        if r.returncode != 0:
            raise AssertionError(f"accuracy.py --quick failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
        cls.log = r.stdout
        with open(out, newline="") as f:
            reader = csv.DictReader(f)
            cls.header = reader.fieldnames
            cls.rows = list(reader)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def select(self, problem, metric, **match):
        return [r for r in self.rows if r["problem"] == problem and r["metric"] == metric
                and all(r[k] == str(v) for k, v in match.items())]

    def test_columns_and_values(self):
        self.assertEqual(self.header, COLUMNS)
        self.assertGreater(len(self.rows), 10)
        for r in self.rows:
            self.assertNotIn(None, r.values(), r)
            for c in NUMERIC:
                self.assertTrue(math.isfinite(float(r[c])), f"{c} = {r[c]!r} in {r}")
            for c in TEXT:
                self.assertNotEqual(r[c].strip(), "", f"{c} empty in {r}")
            self.assertIn(r["metric"], METRICS[r["problem"]], r)
            self.assertEqual(r["unit"], "m" if r["metric"] == "position_error" else "1", r)
            self.assertGreater(float(r["wall_s"]), 0, r)
            self.assertGreater(float(r["ns_per_particle_step"]), 0, r)
            self.assertAlmostEqual(float(r["end_time"]), float(r["dt"]) * int(r["steps"]), delta=1e-9, msg=r)
        self.assertEqual({r["problem"] for r in self.rows}, set(METRICS))
        self.assertIn("accuracy: [1/", self.log)  # a progress line per configuration

    def test_convergence_in_dx(self):
        # The bar's velocity error at a whole number of periods, where the velocity peaks:
        # the phase error (period error O(dx^2)) enters squared and the amplitude error is
        # the transfers' dissipation, measured O(dx^3.8) per period; so the expected order
        # is 4. Band 3.2 to 4.8: the quick run's levels are coarse (k dx = 0.1 to 0.4),
        # where higher-order terms still show (measured: 3.6 on the finest pair here, 3.8
        # in the full sweep at dx = L/32 to L/128 and a smaller dt).
        rows = sorted(self.select("bar_dx", "velocity_error", scheme="mls", order=2), key=lambda r: -float(r["dx"]))
        self.assertGreaterEqual(len(rows), 3)
        self.assertEqual(len({r["precision"] for r in rows}), 1)
        (dx1, e1), (dx2, e2) = [(float(r["dx"]), float(r["value"])) for r in rows[-2:]]
        self.assertAlmostEqual(dx1 / dx2, 2.0)
        order = math.log(e1 / e2) / math.log(dx1 / dx2)
        self.assertTrue(3.2 <= order <= 4.8, f"measured order {order:.2f} in dx: errors {e1:.3g} at dx {dx1:g}, "
                        f"{e2:.3g} at dx {dx2:g}")
        # One fixed dt for all levels.
        self.assertEqual(len({r["dt"] for r in rows}), 1)

    def test_pic_loses_angular_momentum(self):
        # A stress-free spinning cylinder for one revolution. PIC's G2P throws away the
        # affine part of each particle's velocity every step, so the rotation decays: it
        # loses most of its angular momentum (measured 0.88; asserted > 0.2). APIC, MLS
        # and PolyPIC conserve it in both transfers, so only float rounding remains
        # (measured < 1e-6 in f32 over 100 steps; asserted < 1e-5).
        errors = {r["scheme"]: float(r["value"]) for r in self.select("spin", "angular_momentum_error", order=2)}
        self.assertEqual(set(errors), {"pic", "apic", "mls", "polypic"})
        self.assertGreater(errors["pic"], 0.2)
        for scheme in ("apic", "mls", "polypic"):
            self.assertLess(errors[scheme], 1e-5, scheme)
        ke = {r["scheme"]: float(r["value"]) for r in self.select("spin", "kinetic_energy_error", order=2)}
        self.assertLess(ke["pic"], -0.5)  # and most of its kinetic energy

    def test_compact_kernel_keeps_angular_momentum_and_beats_quadratic_on_the_bar(self):
        # ref-mls-ck keeps B_p and applies its per-particle M_p^-1 where it is used
        # (docs/design.md section 8), so the spinning cylinder keeps its angular momentum to
        # rounding in double (measured 2.8e-15 over 100 steps; asserted < 1e-11: forming C_p
        # at the gather and using it at the next P2G's position drifted by 3.5e-4).
        (spin,) = self.select("spin", "angular_momentum_error", order=1)
        self.assertEqual(spin["variant"], "ref-mls-ck")
        self.assertLess(float(spin["value"]), 1e-11)
        # On the bar at the same dx and dt fraction it is the more accurate of the two
        # kernels (measured at dx = L/16: velocity error 0.0020 against quadratic MLS's
        # 0.0053, period error 0.0022 against 0.0040).
        (ck,) = self.select("bar", "velocity_error", order=1)
        (quad,) = self.select("bar", "velocity_error", scheme="mls", order=2)
        self.assertEqual((ck["dx"], ck["dt_cfl_fraction"]), (quad["dx"], quad["dt_cfl_fraction"]))
        self.assertLess(float(ck["value"]), float(quad["value"]))

    def test_free_fall_is_exact_to_rounding(self):
        # Every scheme reproduces symplectic Euler's closed form; what remains is rounding:
        # each step's x += dt v rounds at most half an ulp of |x| < 1 m, and v's rounding
        # adds as much again, so n steps stay within n ulps of 1 m.
        rows = self.select("free_fall", "position_error")
        self.assertEqual({r["precision"] for r in rows}, {"f32", "f64"})
        for r in rows:
            ulp = 2.0 ** -23 if r["precision"] == "f32" else 2.0 ** -52
            self.assertLessEqual(float(r["value"]), int(r["steps"]) * ulp, r)

    def test_failed_run_writes_nothing(self):
        out = os.path.join(self.tmp.name, "failed.csv")
        r = subprocess.run([sys.executable, SCRIPT, "--quick", "--simulate=/bin/false", f"--bench={BENCH}",
                            f"--out={out}"], capture_output=True, text=True, timeout=600)
        self.assertEqual(r.returncode, 1, r.stderr)
        self.assertIn("bar mls order 2 f32", r.stderr)
        self.assertIn("simulate exited 1", r.stderr)
        self.assertFalse(os.path.exists(out))
        self.assertEqual([f for f in os.listdir(self.tmp.name) if ".tmp-" in f], [])


def main():
    global SIMULATE, BENCH
    ap = argparse.ArgumentParser()
    ap.add_argument("--simulate", required=True)
    ap.add_argument("--bench", required=True)
    args, rest = ap.parse_known_args()
    SIMULATE, BENCH = args.simulate, args.bench
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)


if __name__ == "__main__":
    main()
