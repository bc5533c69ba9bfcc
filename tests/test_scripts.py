#!/usr/bin/env python3
"""The result scripts on a small real run: make_table.py, plot_results.py and claims.py
produce their outputs from bench CSVs and fail clearly (exit 2, file and line) on
malformed ones, and show a peer's rows (a small fake peer CSV: no Taichi needed);
effects.py (the effect sweep) runs on a tiny setup; plate.py (CPIC's thin plate) on a few steps."""
import argparse
import csv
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
            r = run(BENCH, "--variant=baseline-apic,avx2-apic,avx2-mls,avx2-mls-node4", "--cells=2", "--setup=falling",
                    f"--threads={threads}", "--benchmark_repetitions=6", "--benchmark_min_time=0.002", f"--csv={path}")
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
        # How many rows reached the protocol's +-3 %, from the CSV's intervals.
        self.assertRegex(r.stdout, r"Intervals at 1 thread: [0-9]+ of [1-9][0-9]* step, P2G and G2P rows within \+-3 % "
                                   r"of their median; the widest, `[a-z0-9-]+` (step|p2g|g2p), \+-[0-9.]+ % at [0-9]+ samples\.")
        r = run(PY, os.path.join(SCRIPTS, "make_table.py"), self.bad)
        self.assertEqual(r.returncode, 2)
        self.assertIn("bad.csv:4:", r.stderr)

    def test_table_fused_row(self):
        # A fused variant's P2G row times an empty call (its G2P does both transfers): the
        # table compares its G2P with the baseline's P2G + G2P, not a ratio over ~0 ns.
        with open(self.one) as f:
            rows = list(csv.DictReader(f))
        fields = list(rows[0].keys())
        mine = {x["phase"]: dict(x) for x in rows if x["variant"] == "avx2-mls"}
        mine["g2p"]["ns_per_particle_median"] = str(float(mine["p2g"]["ns_per_particle_median"])
                                                    + float(mine["g2p"]["ns_per_particle_median"]))
        mine["p2g"]["ns_per_particle_median"] = "0.0002"
        for x in mine.values():
            x["variant"] = "avx2-mls-fused"
        base = {x["phase"]: float(x["ns_per_particle_median"]) for x in rows if x["variant"] == "baseline-apic"}
        path = os.path.join(self.dir, "fused.csv")
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, lineterminator="\n")
            w.writeheader()
            w.writerows(rows + list(mine.values()))
        r = run(PY, os.path.join(SCRIPTS, "make_table.py"), path)
        self.assertEqual(r.returncode, 0, r.stderr)
        line = next(x for x in r.stdout.splitlines() if x.startswith("| `avx2-mls-fused` |"))
        want = (base["p2g"] + base["g2p"]) / float(mine["g2p"]["ns_per_particle_median"])
        self.assertTrue(line.endswith(f"| in G2P | {want:.2f}x (P2G+G2P) |"), line)

    def test_floor_table(self):
        # The floors of the real run: bytes / bandwidth (read-for-ownership added: 1.5 x
        # likwid-bench copy's figure, 1 x the built-in memcpy's) and FLOPs / peak; the step
        # moves what its phases do; the table names the floor that binds.
        with open(self.one) as f:
            rows = list(csv.DictReader(f))
        by = {(x["variant"], x["phase"]): x for x in rows}
        for x in rows:
            b, floor, bw = float(x["bytes_per_particle"]), float(x["memory_floor_ns"]), float(x["bandwidth_gbs"])
            factor = b / floor / bw
            self.assertTrue(abs(factor - 1.5) < 2e-3 or abs(factor - 1.0) < 2e-3, x)
            flop_floor = float(x["useful_flops_per_particle"]) / float(x["peak_gflops"])  # (all float here)
            self.assertAlmostEqual(float(x["flop_floor_ns"]), flop_floor, delta=1e-3 * flop_floor + 1e-9)
            self.assertEqual(x["floor_bound"], "memory" if floor >= flop_floor else "flops", x)
        for v in ("avx2-mls", "baseline-apic"):
            parts = sum(float(by[(v, p)]["bytes_per_particle"]) for p in ("sort", "p2g", "grid", "g2p") if (v, p) in by)
            self.assertAlmostEqual(float(by[(v, "step")]["bytes_per_particle"]) / parts, 1, delta=1e-3)
            # at least the particle fields: 26 floats read by P2G, 26 read and 24 written by G2P
            self.assertGreater(float(by[(v, "p2g")]["bytes_per_particle"]), 104)
            self.assertGreater(float(by[(v, "g2p")]["bytes_per_particle"]), 200)
        doc = os.path.join(self.dir, "ROOFLINE.md")
        with open(doc, "w") as f:
            f.write("# Floors\n<!-- floors:begin -->\nold\n<!-- floors:end -->\n")
        r = run(PY, os.path.join(SCRIPTS, "floor_table.py"), self.one, "--variants=avx2-mls,baseline-apic", f"--doc={doc}")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertRegex(r.stdout, r"\| `avx2-mls` \| p2g \| [0-9.]+ \| [0-9.]+ \| [0-9.]+ \| [0-9.]+ \| (memory|flops) \| [0-9.]+x \|")
        with open(doc) as f:
            text = f.read()
        self.assertIn("| `baseline-apic` | g2p |", text)
        self.assertNotIn("old", text)
        self.assertNotIn("avx2-apic", text)
        # A CSV from before the floors, and a variant the CSV lacks: exit 2, naming them.
        old = os.path.join(self.dir, "old.csv")
        with open(old, "w", newline="") as f:
            keep = [c for c in rows[0] if c not in ("bytes_per_particle", "memory_floor_ns", "flop_floor_ns", "floor_bound")]
            w = csv.DictWriter(f, fieldnames=keep, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        r = run(PY, os.path.join(SCRIPTS, "floor_table.py"), old)
        self.assertEqual(r.returncode, 2)
        self.assertIn("old.csv:1: missing column(s): bytes_per_particle", r.stderr)
        r = run(PY, os.path.join(SCRIPTS, "floor_table.py"), self.one, "--variants=avx9-mls")
        self.assertEqual(r.returncode, 2)
        self.assertIn("avx9-mls not in the CSV", r.stderr)
        # The roofline still draws from the old CSV (the legacy bytes).
        r = run(PY, os.path.join(SCRIPTS, "plot_results.py"), old, f"--outdir={self.dir}")
        self.assertEqual(r.returncode, 0, r.stderr)

    def fake_peer(self, scene=None):
        """A peer CSV as scripts/peer_taichi.py writes it, made from avx2-mls's rows: impl
        "peer", no sort, no peak, FLOPs or utilization."""
        import csv
        path = os.path.join(self.dir, f"peer-{scene}.csv")
        with open(self.one, newline="") as f:
            reader = csv.DictReader(f)
            fields, rows = reader.fieldnames, [r for r in reader if r["variant"] == "avx2-mls" and r["phase"] != "sort"]
        for r in rows:
            r.update(variant="taichi-mls", impl="peer", layout="dense", threading="taichi", isa="taichi-llvm-cpu", compiler="taichi 0.0.0")
            r["ns_per_particle_median"] = str(10 * float(r["ns_per_particle_median"]))
            if scene:
                r["scene"] = scene
            for c in ("useful_flops_per_particle", "gflops_median", "peak_gflops", "peak_source", "fpu_utilization",
                      "bandwidth_gbs"):
                r[c] = ""
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, lineterminator="\n")
            w.writeheader()
            w.writerows(rows)
        return path

    def test_peer(self):
        peer = self.fake_peer()
        r = run(PY, os.path.join(SCRIPTS, "make_table.py"), self.one, self.two, "--peer", peer)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertRegex(r.stdout, r"\| `taichi-mls` \(peer\) \| mls \| peer \| dense \| f32 \| 1 \| ")
        # Compared on the peer's own setup, each side with when it was measured.
        self.assertRegex(r.stdout, r"\(peer\) `taichi-mls`: .*taichi 0\.0\.0.*the falling setup.*at 1 thread `[a-z0-9-]+` "
                                   r"\([0-9.]+ ns, 20[0-9T:Z-]+\) is [0-9.]+x faster than the peer \([0-9.]+ ns, 20[0-9T:Z-]+; "
                                   r"measured 0\.0 h apart\)")
        self.assertNotIn("(peer) `avx2-mls`", r.stdout)
        # A peer of another setup is not compared with these rows, unless --peer-against gives its own.
        other = self.fake_peer(scene="steady")
        r = run(PY, os.path.join(SCRIPTS, "make_table.py"), self.one, self.two, "--peer", other)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("no step rows of ours on the steady setup to compare", r.stdout)
        r = run(PY, os.path.join(SCRIPTS, "make_table.py"), self.two, "--peer", peer, "--peer-against", self.one)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertRegex(r.stdout, r"at 1 thread `[a-z0-9-]+` \([0-9.]+ ns, ")
        out = os.path.join(self.dir, "peer-plots")
        r = run(PY, os.path.join(SCRIPTS, "plot_results.py"), self.one, self.two, "--peer", peer, f"--outdir={out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        for png in ("ladder.png", "roofline.png"):
            with open(os.path.join(out, png), "rb") as f:
                self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n", png)
        # a CSV of ours given as --peer is refused, naming file, line and why
        for script in ("make_table.py", "plot_results.py"):
            extra = [f"--outdir={out}"] if script == "plot_results.py" else []
            r = run(PY, os.path.join(SCRIPTS, script), self.one, "--peer", self.one, *extra)
            self.assertEqual(r.returncode, 2, script)
            self.assertIn("one.csv:2: --peer: impl is", r.stderr)

    def test_peer_script_arguments(self):
        # checked before Taichi is imported: no Taichi needed
        for arg, msg in (("--threads=0", "not a thread count"), ("--cells=500", "--cells must be in 1..100"),
                         ("--csv=/nonexistent/x.csv", "does not exist")):
            r = run(PY, os.path.join(SCRIPTS, "peer_taichi.py"), arg)
            self.assertEqual(r.returncode, 1, arg)
            self.assertIn(msg, r.stderr)

    def test_peer_scene_keys(self):
        # a scene the peer cannot run is refused before Taichi is imported, naming the key
        good = ('[grid]\ndx = 0.01\nsize = [1.0, 1.0, 1.0]\n[time]\ndt = 1e-4\n[material]\nmodel = "snow"\n'
                'E = 1e5\nnu = 0.3\n[particles]\nfile = "p.csv"\n')
        cases = ((good.replace('[particles]', '[colliders]\nkind = "plane"\n[particles]'), "table [colliders] is not run"),
                 (good.replace('nu = 0.3', 'nu = 0.3\ndamping = 1.0'), "key 'damping' in [material]"),
                 (good.replace('"snow"', '"jelly"'), "material.model 'jelly' is not one the peer runs (valid: linear"),
                 (good + "[effects]\nboundary = \"wall\"\n", "effects.boundary 'wall' (valid: slip, sticky, none)"),
                 (good.replace('nu = 0.3', 'nu = 0.3\nfriction_angle = 30.0'), "material.friction_angle is used by model 'sand' only"),
                 (good.replace('dx = 0.01\n', ''), "the peer needs key 'dx'"))
        for i, (text, msg) in enumerate(cases):
            scene = os.path.join(self.dir, f"peer_scene_{i}.toml")
            with open(scene, "w") as f:
                f.write(text)
            r = run(PY, os.path.join(SCRIPTS, "peer_taichi.py"), f"--scene={scene}")
            self.assertEqual(r.returncode, 1, msg)
            self.assertIn(msg, r.stderr)
            self.assertIn(scene, r.stderr)

    def test_plate(self):
        """plate.py runs the thin-plate scene with and without cpic and counts the particles that
        went through the plate; a bad --steps is refused."""
        simulate = os.path.join(os.path.dirname(BENCH), "simulate")
        out = os.path.join(self.dir, "plate.csv")
        r = run(PY, os.path.join(SCRIPTS, "plate.py"), "--variants=ref-mls", "--steps=20", f"--csv={out}",
                f"--simulate={simulate}")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(out) as f:
            rows = list(csv.DictReader(f))
        self.assertEqual([row["cpic"] for row in rows], ["true", "false"])
        self.assertEqual(rows[0]["behind"], "0")
        self.assertEqual(rows[0]["particles"], "17472")
        self.assertIn("| `ref-mls` | true | 0 | 17472 |", r.stdout)
        r = run(PY, os.path.join(SCRIPTS, "plate.py"), "--steps=0", f"--csv={out}", f"--simulate={simulate}")
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("--steps must be at least 1", r.stderr)

    def test_compare_runs(self):
        out = os.path.join(self.dir, "compare.md")
        r = run(PY, os.path.join(SCRIPTS, "compare_runs.py"), "--a", self.one, self.one, "--b", self.one,
                "--names", "one", "two", f"--out={out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(out) as f:
            text = f.read()
        self.assertIn("| two / one | 95 % interval | verdict |", text)
        self.assertRegex(text, r"\| `avx2-mls` \| p2g \| ")
        self.assertIn("| - | too few runs |", text)  # one run of B: no interval
        # Three runs of the same file on each side: ratio 1, an interval that holds it.
        r = run(PY, os.path.join(SCRIPTS, "compare_runs.py"), "--a", self.one, self.one, self.one, "--b", self.one,
                self.one, self.one)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertRegex(r.stdout, r"\| 1\.000 \| 1\.000-1\.000 \| not distinguishable \|")
        # Two variants of the same runs, paired per run.
        r = run(PY, os.path.join(SCRIPTS, "compare_runs.py"), "--a", self.one, self.one, self.one,
                "--variants", "avx2-mls", "avx2-mls")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertRegex(r.stdout, r"\| p2g \| [0-9]+ \| [0-9.]+ \| [0-9.]+ \| 3 \| 1\.000 \| 1\.000-1\.000 \(bootstrap\) \| "
                                   r"not distinguishable \|")
        r = run(PY, os.path.join(SCRIPTS, "compare_runs.py"), "--a", self.one, "--variants", "avx2-mls", "nope")
        self.assertEqual(r.returncode, 2)
        self.assertIn("no phase has both avx2-mls and nope", r.stderr)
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
        # Like with like beside the paper's pairing, each ratio with its interval and its run's date.
        self.assertIn("optimized traditional MPM, same design, 1 thread", r.stdout)
        self.assertIn("Setup: falling", r.stdout)
        with open(out) as f:
            rows = list(csv.DictReader(f))
        self.assertGreater(len(rows), 10)
        speedup = next(x for x in rows if x["claim"] == "P2G speedup of MLS-MPM over the baseline, 1 thread")
        lo, hi = (float(v) for v in speedup["interval_95"].split(" to "))
        self.assertLessEqual(lo, float(speedup["this_machine"]))
        self.assertLessEqual(float(speedup["this_machine"]), hi)
        self.assertRegex(speedup["measured"], r"^20[0-9][0-9]-")
        # Measured here: the cycles use this machine's clock.
        cycles = next(x for x in rows if x["claim"] == "P2G cycles per particle, MLS-MPM, 1 thread")
        self.assertGreater(float(cycles["this_machine"]), 0)

    def test_arrangement_table_only_compares_one_machine(self):
        def arranged(arrangement, cpu=None):
            with open(self.one, newline="") as f:
                rows = list(csv.DictReader(f))
            for r in rows:
                r["arrangement"] = arrangement
                r["cpu"] = cpu or r["cpu"]
            path = os.path.join(self.dir, f"{arrangement}-{cpu is not None}.csv")
            with open(path, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
                w.writeheader()
                w.writerows(rows)
            return path
        script = os.path.join(SCRIPTS, "arrangement_table.py")
        r = run(PY, script, arranged("lattice"), arranged("jittered"), arranged("shuffled"))
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("| `avx2-mls` | blocked | p2g |", r.stdout)
        self.assertIn("| 1.00x |", r.stdout)
        self.assertNotIn("different processors", r.stdout)
        r = run(PY, script, arranged("lattice"), arranged("jittered"), arranged("shuffled", "Some Other Processor"))
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("Measured on different processors", r.stdout)
        self.assertIn("shuffled: Some Other Processor", r.stdout)
        self.assertNotIn("| 1.00x |", r.stdout)

    def test_claims_cycles_only_from_the_measuring_machine(self):
        # The tables are remade wherever the latest part ran, so a claims run from another
        # processor must not be multiplied by this machine's clock.
        def elsewhere(src, name):
            with open(src, newline="") as f:
                rows = list(csv.DictReader(f))
            for r in rows:
                r["cpu"] = "Some Other Processor"
            path = os.path.join(self.dir, name)
            with open(path, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
                w.writeheader()
                w.writerows(rows)
            return path
        one, two = elsewhere(self.one, "one-other.csv"), elsewhere(self.two, "two-other.csv")
        out = os.path.join(self.dir, "claims-other.csv")
        claim = "G2P cycles per particle, MLS-MPM, 1 thread"

        def cycles():
            r = run(PY, os.path.join(SCRIPTS, "claims.py"), "--from-csv", one, two, f"--out={out}")
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertIn("on Some Other Processor", r.stdout)
            with open(out) as f:
                return {x["claim"]: x for x in csv.DictReader(f)}
        rows = cycles()
        self.assertEqual(rows[claim]["this_machine"], "")
        self.assertIn("clock unknown", rows[claim]["note"])
        # A previous claims file of the same run (same 'measured') keeps its figure; of another run, not.
        rows[claim]["this_machine"], rows[claim]["note"] = "123", "at the 9.99 GHz"
        with open(out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[claim].keys()))
            w.writeheader()
            w.writerows(rows.values())
        self.assertEqual(cycles()[claim]["this_machine"], "123")
        rows[claim]["measured"] = "1999-01-01T00:00:00Z"
        with open(out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[claim].keys()))
            w.writeheader()
            w.writerows(rows.values())
        self.assertEqual(cycles()[claim]["this_machine"], "")


class EffectSweep(unittest.TestCase):
    """scripts/effects.py on a tiny setup (4^3 cells, 1 round, 1 repetition, every
    configuration): it runs, writes a well-formed CSV with a row per variant, configuration
    and phase, the differences from bare, the table and the README section; and its bare
    scene file is the benchmark scene (bench gives the same particles, grid and check)."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.dir = cls.tmp.name
        listed = run(BENCH, "--list", "--csv")
        assert listed.returncode == 0, listed.stderr
        import csv
        avail = {r["name"] for r in csv.DictReader(listed.stdout.splitlines()) if r["available"] == "yes"}
        cls.variants = [v for v in ("avx2-mls", "scalar-mls") if v in avail]
        cls.readme = os.path.join(cls.dir, "README.md")
        with open(cls.readme, "w") as f:
            f.write("# title\n\n<!-- effects:begin -->\nold table\n<!-- effects:end -->\n\nafter\n")
        cls.out = os.path.join(cls.dir, "effects.csv")
        cls.keep = os.path.join(cls.dir, "scenes")
        cls.result = run(PY, os.path.join(SCRIPTS, "effects.py"), f"--bench={BENCH}", "--cells=4", "--rounds=1",
                         "--model-rounds=1",
                         "--repetitions=1", "--min-time=0.002", "--variants=" + ",".join(cls.variants),
                         f"--out={cls.out}", f"--readme={cls.readme}", f"--keep={cls.keep}", "--no-plot")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_csv(self):
        self.assertEqual(self.result.returncode, 0, self.result.stderr)
        sys.path.insert(0, SCRIPTS)
        import effects
        rows = effects.read_csv(self.out)  # strict: every column, complete rows
        configs = [c[0] for c in effects.configurations(4)]
        phases = {"avx2-mls": ["sort", "p2g", "grid", "g2p", "step"], "scalar-mls": ["p2g", "grid", "g2p", "step"]}
        want = {(v, c, p) for v in self.variants for c in configs for p in phases[v]}
        self.assertEqual({(r["variant"], r["config"], r["phase"]) for r in rows}, want)
        by = {(r["variant"], r["config"], r["phase"]): r for r in rows}
        for r in rows:
            self.assertGreater(r["ns_per_particle_median"], 0)
            self.assertEqual(r["particles"], str(8 * 4 ** 3))
            self.assertEqual(r["samples"], 1)
            self.assertIsNone(r["ns_per_particle_cv"])  # one sample: no cv
            bare = by[(r["variant"], "bare", r["phase"])]["ns_per_particle_median"]
            self.assertAlmostEqual(r["delta_ns"], r["ns_per_particle_median"] - bare, delta=1e-4 * max(bare, r["ns_per_particle_median"]))
        v = self.variants[0]
        expect = {"bare": ("linear", "gravity", "compiled"), "snow": ("snow", "gravity", "compiled"),
                  "no-gravity": ("linear", "none", "compiled"), "boundary": ("linear", "gravity+boundary:slip", "compiled"),
                  "plane": ("linear", "gravity+collider:plane", "compiled"),
                  "lazy-sphere": ("linear", "gravity+collider:sphere", "lazy"),
                  "damping": ("linear", "gravity+damping", "compiled"), "benchmark": ("linear", "gravity", "compiled")}
        for c, (model, fx, dispatch) in expect.items():
            r = by[(v, c, "p2g")]
            self.assertEqual((r["model"], r["effects"], r["dispatch"]), (model, fx, dispatch), c)
        self.assertEqual(by[(v, "benchmark", "p2g")]["scene"], "falling")
        self.assertEqual(by[(v, "snow", "p2g")]["useful_flops_per_particle"], "1195")  # the model's count (snow: corotated by Newton, near I)

    def test_tables(self):
        self.assertEqual(self.result.returncode, 0, self.result.stderr)
        with open(self.readme) as f:
            text = f.read()
        self.assertNotIn("old table", text)
        self.assertIn("| configuration | effects | dispatch |", text)
        self.assertRegex(text, r"\| lazy-plane \| gravity\+collider:plane \| lazy \|")
        self.assertTrue(text.endswith("<!-- effects:end -->\n\nafter\n"))
        with open(os.path.splitext(self.out)[0] + ".md") as f:
            self.assertIn("| sand |", f.read())
        # Bad input: a malformed CSV names file and line; unknown configurations are listed.
        bad = os.path.join(self.dir, "bad.csv")
        with open(self.out) as f, open(bad, "w") as g:
            lines = f.read().splitlines()
            g.write("\n".join(lines[:2] + [lines[2].rsplit(",", 3)[0]]) + "\n")
        r = run(PY, os.path.join(SCRIPTS, "effects.py"), f"--from-csv={bad}", "--no-plot")
        self.assertEqual(r.returncode, 2)
        self.assertIn("bad.csv:3:", r.stderr)
        r = run(PY, os.path.join(SCRIPTS, "effects.py"), f"--bench={BENCH}", "--configs=bare,lava", f"--out={bad}")
        self.assertEqual(r.returncode, 2)
        self.assertIn("unknown configuration(s) lava", r.stderr)

    def test_model_rounds(self):
        # --configs keeps bare; the models run in the first --model-rounds rounds only.
        out = os.path.join(self.dir, "rounds.csv")
        r = run(PY, os.path.join(SCRIPTS, "effects.py"), f"--bench={BENCH}", "--cells=2", "--rounds=2", "--model-rounds=1",
                "--repetitions=1", "--min-time=0.002", "--variants=" + self.variants[0], "--configs=snow,plane",
                f"--out={out}", "--no-plot")
        self.assertEqual(r.returncode, 0, r.stderr)
        sys.path.insert(0, SCRIPTS)
        import effects
        rows = effects.read_csv(out)
        self.assertEqual({r["config"] for r in rows}, {"bare", "snow", "plane"})
        for r in rows:
            want = 1 if r["config"] == "snow" else 2
            self.assertEqual((r["samples"], r["rounds"]), (want, str(want)), r["config"])
            self.assertGreaterEqual(float(r["load_avg_max"]), 0)
            if r["config"] != "snow":
                self.assertIsNotNone(r["ns_per_particle_cv"])

    def test_bare_scene_is_the_benchmark(self):
        # The same particles, grid, FLOPs and check as bench --cells=4 (the times differ only by noise).
        self.assertEqual(self.result.returncode, 0, self.result.stderr)
        import csv
        rows = {}
        for name, args in (("default", ["--cells=4", "--setup=falling"]), ("scene", ["--scene=" + os.path.join(self.keep, "bare.toml")])):
            path = os.path.join(self.dir, name + ".csv")
            r = run(BENCH, "--variant=" + self.variants[0], "--benchmark_repetitions=1", "--benchmark_min_time=0.002",
                    "--no-peak", f"--csv={path}", *args)
            self.assertEqual(r.returncode, 0, r.stderr)
            with open(path) as f:
                rows[name] = list(csv.DictReader(f))
        same = ("variant", "phase", "arrangement", "cells", "particles", "grid_nodes", "verify_max_rel_error",
                "useful_flops_per_particle", "state_bytes", "model", "effects", "dispatch")
        for a, b in zip(rows["default"], rows["scene"]):
            self.assertEqual({k: a[k] for k in same}, {k: b[k] for k in same})
        self.assertEqual((rows["default"][0]["scene"], rows["scene"][0]["scene"]), ("falling", "bare.toml"))


class ReproduceStatus(unittest.TestCase):
    """reproduce-results.sh --status in a clone: a part is kept while neither the build nor its
    own scripts change, and goes stale, naming the changed file, when one of them does."""

    def setUp(self):
        root = os.path.abspath(os.path.join(HERE, ".."))
        if run("git", "-C", root, "rev-parse", "--git-dir").returncode != 0:
            self.skipTest(f"{root} is not a git clone")
        self.tmp = tempfile.TemporaryDirectory()
        self.repo = os.path.join(self.tmp.name, "clone")
        r = run("git", "clone", "-q", "--shared", root, self.repo)
        self.assertEqual(r.returncode, 0, r.stderr)
        # the script under test is this tree's, committed in the clone
        with open(os.path.join(SCRIPTS, "reproduce-results.sh")) as f:
            text = f.read()
        self.write("scripts/reproduce-results.sh", text)
        os.makedirs(os.path.join(self.repo, "build/release/bench"), exist_ok=True)
        os.symlink(os.path.abspath(BENCH), os.path.join(self.repo, "build/release/bench/bench"))
        self.commit("the script under test")
        head = self.git("rev-parse", "--short=12", "HEAD").strip()
        self.write("results/svd.csv", f"kernel,git_revision\nsvd3,{head}\n")
        self.write("results/materials-1thread.csv", f"model,git_revision\nlinear,{head}\n")
        self.write("results/bench-2threads.csv", f"variant,git_revision\navx2-mls,{head}-dirty\n")
        # a part with no CSV: whatever the committed results hold, this one is missing here
        self.git("rm", "-q", "--ignore-unmatch", "results/bench-slow-1thread.csv")
        # no recorded commands: the committed parts.csv's hashes are of the real runs' commands
        self.write("results/parts.csv", "part,seconds,revision,finished,command_sha\n")
        self.commit("results")

    def tearDown(self):
        self.tmp.cleanup()

    def git(self, *args):
        r = run("git", "-C", self.repo, "-c", "user.name=t", "-c", "user.email=t@t", *args)
        self.assertEqual(r.returncode, 0, r.stderr)
        return r.stdout

    def write(self, rel, text, append=False):
        with open(os.path.join(self.repo, rel), "a" if append else "w") as f:
            f.write(text)

    def commit(self, message):
        self.git("add", "-A", "-f", "--", ".", ":!build")
        self.git("commit", "-q", "--allow-empty", "-m", message)

    def status(self):
        r = run(os.path.join(self.repo, "scripts/reproduce-results.sh"), "--status")
        self.assertEqual(r.returncode, 0, r.stderr)
        return {line.split()[0]: line.split(None, 1)[1] for line in r.stdout.splitlines()}

    def test_kept_until_its_own_inputs_change(self):
        s = self.status()
        self.assertIn("bench-1thread", s)
        self.assertTrue(s["svd"].startswith("kept"), s["svd"])
        self.assertTrue(s["materials-1thread"].startswith("kept"), s["materials-1thread"])
        self.assertIn("dirty tree", s["bench-2threads"])
        self.assertIn("no results/bench-slow-1thread.csv", s["bench-slow-1thread"])
        # a script only the materials parts run: svd stays, materials goes stale
        self.write("scripts/materials.py", "\n# touched\n", append=True)
        self.commit("touch materials.py")
        s = self.status()
        self.assertTrue(s["svd"].startswith("kept"), s["svd"])
        self.assertIn("scripts/materials.py", s["materials-1thread"])
        # the build: every part goes stale
        self.write("kernels/CMakeLists.txt", "\n# touched\n", append=True)
        self.commit("touch the build")
        s = self.status()
        self.assertIn("changed since", s["svd"])
        self.assertIn("kernels/CMakeLists.txt", s["svd"])
        # a part whose recorded command differs is stale
        self.git("reset", "-q", "--hard", "HEAD~2")
        self.write("results/parts.csv", "part,seconds,revision,finished,command_sha\nsvd,1,x,y,0123456789ab\n")
        self.commit("parts")
        s = self.status()
        self.assertIn("its command changed", s["svd"])
        self.assertNotIn("measured on", s["svd"])
        # ... and says so when the CSV was measured on another processor, whose variant list
        # (bench --list's 'available') may differ from this machine's
        head = self.git("rev-parse", "--short=12", "HEAD").strip()
        self.write("results/svd.csv", f"kernel,git_revision,cpu\nsvd3,{head},Some Other Processor\n")
        self.commit("svd from elsewhere")
        s = self.status()
        self.assertIn("measured on Some Other Processor", s["svd"])
        self.assertIn("runs another variant list", s["svd"])
        self.assertIn("kept (from this code already)", s["materials-1thread"])

    def test_bad_argument_names_the_valid_ones(self):
        r = run(os.path.join(self.repo, "scripts/reproduce-results.sh"), "--stauts")
        self.assertEqual(r.returncode, 2)
        self.assertIn("unknown argument '--stauts'", r.stderr)
        self.assertIn("--status", r.stderr)


def main():
    global BENCH
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", required=True)
    args, rest = ap.parse_known_args()
    BENCH = args.bench
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)


if __name__ == "__main__":
    main()
