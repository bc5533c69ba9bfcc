#!/usr/bin/env python3
"""The result scripts on a small real run: make_table.py, plot_results.py and claims.py
produce their outputs from bench CSVs and fail clearly (exit 2, file and line) on
malformed ones."""
import argparse
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "..", "scripts")
BENCH = None
PY = sys.executable


def run(*args):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=600)


class Scripts(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.dir = cls.tmp.name
        cls.one = os.path.join(cls.dir, "one.csv")
        cls.two = os.path.join(cls.dir, "two.csv")
        for threads, path in ((1, cls.one), (2, cls.two)):
            r = run(BENCH, "--variant=baseline-apic,avx2-apic,avx2-mls", "--cells=2", f"--threads={threads}",
                    "--benchmark_repetitions=2", "--benchmark_min_time=0.005", f"--csv={path}")
            assert r.returncode == 0, r.stderr
        cls.bad = os.path.join(cls.dir, "bad.csv")
        with open(cls.one) as f, open(cls.bad, "w") as g:
            lines = f.read().splitlines()
            g.write("\n".join(lines[:3] + [lines[3].rsplit(",", 5)[0]]) + "\n")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_plots(self):
        out = os.path.join(self.dir, "plots")
        r = run(PY, os.path.join(SCRIPTS, "plot_results.py"), self.one, self.two, f"--outdir={out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        for png in ("ladder.png", "roofline.png", "scaling.png"):
            with open(os.path.join(out, png), "rb") as f:
                self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n", png)

    def test_plots_reject_malformed(self):
        r = run(PY, os.path.join(SCRIPTS, "plot_results.py"), self.bad, f"--outdir={self.dir}")
        self.assertEqual(r.returncode, 2)
        self.assertIn("bad.csv:4:", r.stderr)

    def test_table(self):
        r = run(PY, os.path.join(SCRIPTS, "make_table.py"), self.one)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("| `avx2-mls` |", r.stdout)
        r = run(PY, os.path.join(SCRIPTS, "make_table.py"), self.bad)
        self.assertEqual(r.returncode, 2)
        self.assertIn("bad.csv:4:", r.stderr)

    def test_compare_runs(self):
        out = os.path.join(self.dir, "compare.md")
        r = run(PY, os.path.join(SCRIPTS, "compare_runs.py"), "--a", self.one, self.one, "--b", self.one,
                "--names", "one", "two", f"--out={out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(out) as f:
            text = f.read()
        self.assertIn("| two / one |", text)
        self.assertRegex(text, r"\| `avx2-mls` \| p2g \| ")
        # rows of A missing from B, and a malformed CSV, are errors that say so
        r = run(PY, os.path.join(SCRIPTS, "compare_runs.py"), "--a", self.one, "--b", self.two)
        self.assertEqual(r.returncode, 2)
        self.assertIn("but not in the B runs", r.stderr)
        r = run(PY, os.path.join(SCRIPTS, "compare_runs.py"), "--a", self.one, "--b", self.bad)
        self.assertEqual(r.returncode, 2)
        self.assertIn("bad.csv:4:", r.stderr)

    def test_claims_from_csv(self):
        out = os.path.join(self.dir, "claims.csv")
        r = run(PY, os.path.join(SCRIPTS, "claims.py"), "--from-csv", self.one, self.two, f"--out={out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("FPU utilization of MLS-MPM over the baseline", r.stdout)
        self.assertIn("| 1.93 |", r.stdout)
        with open(out) as f:
            self.assertGreater(len(f.read().splitlines()), 10)


def main():
    global BENCH
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", required=True)
    args, rest = ap.parse_known_args()
    BENCH = args.bench
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)


if __name__ == "__main__":
    main()
