#!/usr/bin/env python3
"""Runs simulate on every hard-case scene in scenes/ (see each file's opening comment)
with the references and the main optimized variants: all must finish (exit 0) except the
CFL blow-up, which must stop with a message naming the step and the particle (exit 1) and
write nothing; free fall must match the closed form of symplectic Euler."""
import argparse
import csv
import glob
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SCENES = os.path.join(HERE, "..", "scenes")
SIMULATE = BENCH = None
MAIN = ["ref-mls", "ref-apic", "avx2-mls", "avx2-apic", "avx512-mls", "baseline-apic"]


def available():
    out = subprocess.run([BENCH, "--list", "--csv"], capture_output=True, text=True, check=True).stdout
    return {r["name"] for r in csv.DictReader(out.splitlines()) if r["available"] == "yes"}


class Scenes(unittest.TestCase):
    def run_scene(self, scene, variant, out):
        return subprocess.run([SIMULATE, scene, f"--variant={variant}", f"--out={out}", "--quiet"],
                              capture_output=True, text=True, timeout=600)

    def test_every_scene(self):
        scenes = sorted(glob.glob(os.path.join(SCENES, "*.toml")))
        self.assertGreaterEqual(len(scenes), 12)
        have = available()
        with tempfile.TemporaryDirectory() as tmp:
            for scene in scenes:
                name = os.path.basename(scene)[:-5]
                for v in MAIN:
                    if v not in have:
                        continue
                    out = os.path.join(tmp, f"{name}-{v}.csv")
                    with self.subTest(scene=name, variant=v):
                        r = self.run_scene(scene, v, out)
                        if name == "cfl_blowup":
                            self.assertEqual(r.returncode, 1, r.stderr)
                            self.assertIn("exceeds the CFL estimate", r.stderr)
                            self.assertRegex(r.stderr, r"simulation failed: step [0-9]+: particle [0-9]+: ")
                            self.assertFalse(os.path.exists(out))
                        else:
                            self.assertEqual(r.returncode, 0, r.stderr)
                            self.assertTrue(os.path.exists(out))

    def test_free_fall_closed_form(self):
        with tempfile.TemporaryDirectory() as tmp:
            for v in MAIN:
                if v not in available():
                    continue
                out = os.path.join(tmp, f"{v}.csv")
                r = self.run_scene(os.path.join(SCENES, "free_fall.toml"), v, out)
                self.assertEqual(r.returncode, 0, r.stderr)
                with open(out) as f:
                    p = next(csv.DictReader(f))
                n, dt, g = 40, 1e-3, -9.8
                tol = 1e-12 if v.startswith("ref") else 2e-6
                self.assertAlmostEqual(float(p["vy"]), n * g * dt, delta=10 * tol, msg=v)
                self.assertAlmostEqual(float(p["y"]), 0.83 + g * dt * dt * n * (n + 1) / 2, delta=tol, msg=v)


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
