#!/usr/bin/env python3
"""Command-line behaviour of bench and simulate: exit codes, messages that name the
problem, and nothing written to --out or --csv when a run fails."""
import argparse
import csv
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mpm_reference as ref  # noqa: E402

BENCH = SIMULATE = None
HEADER = ",".join(ref.COLUMNS)
ROW = "0.5,0.5,0.5,0,0,0,0,0,0,0,0,0,0,0,0,1,0,0,0,1,0,0,0,1,5e-5,1.25e-7"
SCENE = """[grid]
dx = 0.05
[time]
dt = 1e-4
steps = 2
[material]
model = "linear"
E = 1e4
nu = 0.3
[effects]
gravity = [0.0, -9.8, 0.0]
boundary = "slip"
[particles]
{particles}
"""


def run(*args):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=600)


class Cli(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name
        self.out = os.path.join(self.dir, "out.csv")

    def tearDown(self):
        self.tmp.cleanup()

    def write(self, name, text):
        path = os.path.join(self.dir, name)
        with open(path, "w") as f:
            f.write(text)
        return path

    def scene(self, particles='file = "p.csv"', **replace):
        text = SCENE.format(particles=particles)
        for old, new in replace.items():
            text = text.replace(old.replace("_", " "), new)
        return self.write("scene.toml", text)

    def assert_fails(self, r, code, *fragments):
        self.assertEqual(r.returncode, code, r.stderr)
        for f in fragments:
            self.assertIn(f, r.stderr)
        self.assertFalse(os.path.exists(self.out), "a failed run left --out behind")
        self.assertEqual([f for f in os.listdir(self.dir) if ".tmp-" in f], [], "temporary file left behind")

    # --- bench ---
    def test_bench_list(self):
        r = run(BENCH, "--list")
        self.assertEqual(r.returncode, 0, r.stderr)
        for word in ("name", "scheme", "layout", "isa", "available", "ref-mls", "ref-apic", "scalar-mls", "baseline-apic"):
            self.assertIn(word, r.stdout)

    def test_bench_unknown_variant(self):
        r = run(BENCH, "--variant=avx9-mls", f"--csv={self.out}")
        self.assert_fails(r, 2, "unknown variant 'avx9-mls'", "valid names", "ref-mls", "scalar-apic")

    def test_bench_bad_flags(self):
        self.assert_fails(run(BENCH, "--cells=0", f"--csv={self.out}"), 2)
        self.assert_fails(run(BENCH, "--arrangement=spiral", f"--csv={self.out}"), 2, "spiral")
        self.assert_fails(run(BENCH, "--benchmark_nonsense=1", f"--csv={self.out}"), 2)
        self.assert_fails(run(BENCH, "--variant=ref-mls", "--csv=/no/such/dir/x.csv"), 2, "does not exist")

    def test_bench_help(self):
        r = run(BENCH, "--help")
        self.assertEqual(r.returncode, 0)
        for word in ("--variant", "--cells", "--threads", "--csv", "--list", "benchmark_repetitions"):
            self.assertIn(word, r.stdout)

    def test_bench_small_run_writes_tidy_csv(self):
        r = run(BENCH, "--variant=scalar-mls,ref-apic", "--cells=2", "--benchmark_repetitions=3",
                "--benchmark_min_time=0.005", f"--csv={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("verify scalar-mls", r.stderr)
        # the state the timed steps left, checked after the last round
        self.assertRegex(r.stderr, r"scalar-mls: timed state ok: finite, mass exact, momentum within [0-9.e+-]+ of p0 \+ M g t")
        with open(self.out) as f:
            rows = list(csv.DictReader(f))
        self.assertEqual(sorted((x["variant"], x["phase"]) for x in rows),
                         sorted((v, p) for v in ("scalar-mls", "ref-apic") for p in ("p2g", "grid", "g2p", "step")))
        for x in rows:
            self.assertEqual(x["particles"], "64")
            self.assertEqual(x["repetitions"], "3")
            self.assertGreater(float(x["ns_per_particle_median"]), 0)
            self.assertLessEqual(float(x["ns_per_particle_min"]), float(x["ns_per_particle_median"]))
            self.assertLessEqual(float(x["ns_per_particle_median"]), float(x["ns_per_particle_max"]))
            for key in ("cpu", "compiler", "flags", "git_revision", "date", "peak_rss_bytes", "threads"):
                self.assertNotEqual(x[key], "", key)
        flags = {x["variant"]: x["flags"] for x in rows}
        self.assertIn("-fno-tree-vectorize", flags["scalar-mls"])
        self.assertNotIn("-fno-tree-vectorize", flags["ref-apic"])
        self.assertEqual({x["order"] for x in rows}, {"2"})
        # The summary at the end: one line per variant and phase, ratios to the first variant.
        self.assertIn("summary: ns per particle and step, median of the samples [3 samples (all phases); 3 round(s)", r.stdout)
        # (3 repetitions: too few for a 95 % interval of the median, so '-' in its column)
        self.assertRegex(r.stdout, r"\nscalar-mls +p2g +[0-9.]+ +[0-9.]+% +- +[0-9]+% +1\.00x")
        self.assertRegex(r.stdout, r"\nref-apic +g2p +[0-9.]+ +[0-9.]+% +- +[0-9]+% +[0-9.]+x")
        for x in rows:
            self.assertEqual((x["samples"], x["ci_low"], x["ci_high"], x["ci_coverage"]), ("3", "", "", ""))
        self.assertNotIn("nan", r.stdout.lower())

    def test_bench_hw_flops_from_a_fake_reading(self):
        # Every region call reads these counts: (8 * 8000 + 1 * 640) FLOPs per call over the
        # 64 particles = 1010.0 per particle and phase, 4 phases in the step (sort included).
        fake = "INSTR_RETIRED_ANY=1e6,FP_ARITH_INST_RETIRED_256B_PACKED_SINGLE=8000,FP_ARITH_INST_RETIRED_SCALAR_SINGLE=640"
        env = dict(os.environ, MPM_LIKWID_FAKE_READING=fake)
        r = subprocess.run([str(BENCH), "--variant=scalar-mls", "--cells=2", "--benchmark_repetitions=2",
                            "--benchmark_min_time=0.005", "--no-peak", f"--csv={self.out}"],
                           capture_output=True, text=True, timeout=600, env=env)
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(self.out) as f:
            rows = {x["phase"]: x for x in csv.DictReader(f)}
        for phase in ("p2g", "grid", "g2p"):
            self.assertEqual(rows[phase]["hw_flops_per_particle"], "1010", phase)
            self.assertIn("FP_ARITH_INST_RETIRED_256B_PACKED_SINGLE+FP_ARITH_INST_RETIRED_SCALAR_SINGLE",
                          rows[phase]["hw_flops_note"])
        self.assertEqual(rows["step"]["hw_flops_per_particle"], "4040")
        # A bad reading is a usage error naming the item.
        env["MPM_LIKWID_FAKE_READING"] = "FP_ARITH_INST_RETIRED_SCALAR_SINGLE=lots"
        r = subprocess.run([str(BENCH), "--variant=scalar-mls", "--cells=2", "--no-peak"], capture_output=True,
                           text=True, timeout=600, env=env)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn("'lots' is not a count", r.stderr)
        # Without a reading (no counters here) the column stays empty and the note says why.
        r = run(BENCH, "--variant=scalar-mls", "--cells=2", "--benchmark_repetitions=1", "--benchmark_min_time=0.005",
                "--no-peak", f"--csv={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(self.out) as f:
            for x in csv.DictReader(f):
                self.assertEqual(x["hw_flops_per_particle"], "")
                self.assertNotEqual(x["hw_flops_note"], "")

    def test_bench_median_interval(self):
        # 6 repetitions: the interval is [min, max] at 96.9 % coverage, in the CSV and summary.
        r = run(BENCH, "--variant=ref-mls", "--cells=2", "--benchmark_repetitions=6", "--benchmark_min_time=0.002",
                "--no-peak", f"--csv={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(self.out) as f:
            rows = list(csv.DictReader(f))
        for x in rows:
            self.assertEqual(x["samples"], "6")
            self.assertEqual(x["ci_low"], x["ns_per_particle_min"])
            self.assertEqual(x["ci_high"], x["ns_per_particle_max"])
            self.assertEqual(x["ci_coverage"], "0.9688")
        self.assertRegex(r.stdout, r"\nref-mls +p2g +[0-9.]+ +[0-9.]+% +[0-9.]+%[! ] +")

    def test_bench_require_quiet_fails_beside_a_busy_process(self):
        # Two processes spinning beside bench take two cores' worth of CPU time while it times:
        # --require-quiet must fail the run and write nothing; --allow-noisy keeps the results,
        # marked NOISY in the CSV. (ctest may run other tests beside this one, so the quiet
        # case is not asserted.)
        spin = [subprocess.Popen([sys.executable, "-c", "import time\nt=time.time()\nwhile time.time()-t<60: pass"])
                for _ in range(2)]
        try:
            args = [BENCH, "--variant=ref-mls", "--cells=4", "--benchmark_repetitions=2", "--benchmark_min_time=0.2",
                    "--no-peak", "--require-quiet", f"--csv={self.out}"]
            if os.path.exists(self.out):
                os.remove(self.out)
            r = run(*args)
            self.assertEqual(r.returncode, 1, r.stderr)
            self.assertIn("--require-quiet: the machine was not quiet", r.stderr)
            self.assertIn("NOISY: other processes took", r.stdout)
            self.assertFalse(os.path.exists(self.out), "nothing written")
            r = run(*args, "--allow-noisy")
            self.assertEqual(r.returncode, 0, r.stderr)
        finally:
            for p in spin:
                p.kill()
                p.wait()
        with open(self.out) as f:
            rows = list(csv.DictReader(f))
        for x in rows:
            self.assertTrue(x["quiet_note"].startswith("NOISY: "), x["quiet_note"])
            self.assertGreater(float(x["other_cpu_cores"]), 0.1)
            self.assertNotEqual(x["load_before"], "")

    def test_bench_sort_phase_has_no_nan(self):
        r = run(BENCH, "--variant=avx2-mls", "--cells=2", "--benchmark_repetitions=2", "--benchmark_min_time=0.005")
        if r.returncode == 2 and "lacks" in r.stderr:
            self.skipTest("no AVX2")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("avx2-mls/sample", r.stdout)
        self.assertRegex(r.stdout, r"\navx2-mls +sort +[0-9.]+ ")
        self.assertNotIn("nan", r.stdout.lower())

    def test_bench_step_is_the_sum_of_its_phases(self):
        # Every phase of a sample is timed inside the same steps: the summary checks the step's
        # median against the sum of its phases' medians, and the CSV has the difference. The
        # per-step CSV has one row per timed step, each step's clock holding its phases'.
        steps = os.path.join(self.dir, "steps.csv")
        r = run(BENCH, "--variant=scalar-mls,ref-apic", "--cells=4", "--benchmark_repetitions=4",
                "--benchmark_min_time=0.01", "--no-peak", f"--csv={self.out}", f"--steps-csv={steps}")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertRegex(r.stdout, r"summary: step = sum of phases in every sample within 1 % \(largest difference 0\.[0-9]+ %")
        self.assertRegex(r.stdout, r"summary: step median = sum of its phases' medians (within 1 % for every variant|NOT within)")
        with open(self.out) as f:
            rows = list(csv.DictReader(f))
        for x in rows:
            # (the medians' difference depends on the samples' spread, which another test
            # beside this one can widen: only its presence is asserted; the per-sample
            # identity is, through clock_gap and the per-step rows below)
            self.assertTrue(math.isfinite(float(x["phase_sum_deviation"])), x)
            self.assertLess(float(x["clock_gap"]), 0.05, x)
            self.assertEqual(x["scene"], "steady")
            self.assertEqual(x["reset_steps"], "20")
            self.assertGreater(int(x["steps_per_sample"]), 0)
        with open(steps) as f:
            srows = list(csv.DictReader(f))
        per_variant = {}
        for s in srows:
            parts = sum(float(s[k]) for k in ("sort_ns", "p2g_ns", "grid_ns", "g2p_ns"))
            self.assertLessEqual(parts, float(s["step_ns"]) * 1.0001, s)
            self.assertLess(int(s["cycle_step"]), 20)
            per_variant.setdefault(s["variant"], set()).add(int(s["sample"]))
        self.assertEqual(per_variant, {"scalar-mls": {0, 1, 2, 3}, "ref-apic": {0, 1, 2, 3}})
        by = {(x["variant"], x["phase"]): x for x in rows}
        n = int(by[("scalar-mls", "step")]["steps_per_sample"]) * 4
        self.assertEqual(sum(1 for s in srows if s["variant"] == "scalar-mls"), n)

    def test_bench_setups_say_how_far_their_particles_move(self):
        # The falling setup (the paper's) reaches 55 g dt^2 / dx = 1.2 cells per step at the end
        # of its 10-step cycle, and its samples are whole cycles; the steady one spins a cube
        # whose particles move at most 0.25 cells per step, in any stretch of steps.
        for setup, lo, hi, whole in (("falling", 1.1, 1.3, True), ("steady", 0.0, 0.26, False)):
            r = run(BENCH, "--variant=scalar-mls", "--cells=4", f"--setup={setup}", "--benchmark_repetitions=2",
                    "--benchmark_min_time=0.005", "--no-peak", f"--csv={self.out}")
            self.assertEqual(r.returncode, 0, r.stderr)
            with open(self.out) as f:
                rows = list(csv.DictReader(f))
            for x in rows:
                self.assertEqual(x["scene"], setup)
                self.assertGreaterEqual(float(x["max_cells_per_step"]), lo, x)
                self.assertLessEqual(float(x["max_cells_per_step"]), hi, x)
                if whole:
                    self.assertEqual(int(x["steps_per_sample"]) % 10, 0, x)
            self.assertIn(f"summary: scene {setup}:", r.stdout)
        os.remove(self.out)
        self.assert_fails(run(BENCH, "--setup=spinning", f"--csv={self.out}"), 2, "spinning")

    def test_bench_samples_until_the_intervals_are_narrow(self):
        # Adaptive: at least --min-samples, at most --max-samples; a target no run reaches
        # takes the most.
        r = run(BENCH, "--variant=scalar-mls", "--cells=2", "--benchmark_min_time=0.002", "--no-peak",
                "--min-samples=6", "--max-samples=9", "--ci-target=0.0001", f"--csv={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(self.out) as f:
            rows = list(csv.DictReader(f))
        self.assertEqual({x["samples"] for x in rows}, {"9"})
        self.assertIn("round 9: 1 variant(s) sampling; widest interval scalar-mls", r.stderr)
        # A loose target stops at the minimum, unless the step median is not yet within 1 % of
        # its phases' medians (which the clocks' own cost can keep it from in steps this short).
        r = run(BENCH, "--variant=scalar-mls", "--cells=2", "--benchmark_min_time=0.002", "--no-peak",
                "--min-samples=6", "--max-samples=9", "--ci-target=1", f"--csv={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(self.out) as f:
            n = {int(x["samples"]) for x in csv.DictReader(f)}
        self.assertEqual(len(n), 1)
        self.assertIn(n.pop(), range(6, 10))
        os.remove(self.out)
        self.assert_fails(run(BENCH, "--min-samples=9", "--max-samples=6", f"--csv={self.out}"), 2, "--min-samples")
        self.assert_fails(run(BENCH, "--benchmark_filter=/p2g", f"--csv={self.out}"), 2, "cannot be filtered")
        # --max-seconds is each variant's own: a cap already spent stops every variant at the
        # minimum, however many variants share the run.
        r = run(BENCH, "--variant=scalar-mls,scalar-apic", "--cells=2", "--benchmark_min_time=0.002", "--no-peak",
                "--min-samples=6", "--ci-target=0.0001", "--max-seconds=0.001", f"--csv={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(self.out) as f:
            self.assertEqual({(x["variant"], x["samples"]) for x in csv.DictReader(f) if x["phase"] == "step"},
                             {("scalar-mls", "6"), ("scalar-apic", "6")})
        os.remove(self.out)

    def test_bench_unstable_scene_is_a_fail(self):
        """A scene whose dt is past the explicit limit: bench's untimed check of one reset cycle
        finds the particle that left, a FAIL (exit 1) naming it, and nothing written (before,
        the timed steps scattered it outside the grid: a segmentation fault)."""
        scene = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scenes", "cfl_blowup.toml")
        r = run(BENCH, f"--scene={scene}", "--variant=scalar-mls", "--benchmark_repetitions=1", "--no-peak",
                f"--csv={self.out}")
        self.assert_fails(r, 1, "FAIL scalar-mls on cfl_blowup.toml: in an untimed check of one reset cycle",
                          "the scene is not stable at dt = 0.05")

    def test_bench_list_csv(self):
        r = run(BENCH, "--list", "--csv")
        self.assertEqual(r.returncode, 0, r.stderr)
        rows = list(csv.DictReader(r.stdout.splitlines()))
        self.assertEqual(list(rows[0].keys()),
                         "name,scheme,order,impl,layout,precision,isa,threading,available,summary".split(","))
        names = {x["name"]: x for x in rows}
        self.assertEqual(names["ref-mls-cubic"]["order"], "3")
        self.assertEqual(names["ref-pic"]["scheme"], "pic")
        out = os.path.join(self.dir, "list.csv")
        self.assertEqual(run(BENCH, "--list", f"--csv={out}").returncode, 0)
        with open(out) as f:
            self.assertEqual(f.read(), r.stdout)
        self.assert_fails(run(BENCH, "--variant=ref-mls", "--csv"), 2, "--csv needs a file name")

    # --- simulate: bad input ---
    def test_simulate_unknown_variant(self):
        self.write("p.csv", f"{HEADER}\n{ROW}\n")
        r = run(SIMULATE, self.scene(), "--variant=fast-mls", f"--out={self.out}")
        self.assert_fails(r, 2, "unknown variant 'fast-mls'", "ref-mls", "baseline-apic")

    def test_simulate_missing_column(self):
        self.write("p.csv", HEADER.replace(",volume", "") + "\n" + ROW.rsplit(",", 1)[0] + "\n")
        self.assert_fails(run(SIMULATE, self.scene(), f"--out={self.out}"), 2, "p.csv:1:", "missing column 'volume'")

    def test_simulate_not_a_number(self):
        self.write("p.csv", f"{HEADER}\n{ROW}\n{ROW.replace('5e-5', 'abc')}\n")
        self.assert_fails(run(SIMULATE, self.scene(), f"--out={self.out}"), 2, "p.csv:3:", "'mass'", "'abc'")

    def test_simulate_short_row(self):
        self.write("p.csv", f"{HEADER}\n{ROW}\n0.5,0.5,0.5\n")
        self.assert_fails(run(SIMULATE, self.scene(), f"--out={self.out}"), 2, "p.csv:3:", "short row")

    def test_simulate_scene_unknown_key(self):
        self.write("p.csv", f"{HEADER}\n{ROW}\n")
        scene = self.scene(**{"nu = 0.3": "nu = 0.3\nyoungs = 1"})
        self.assert_fails(run(SIMULATE, scene, f"--out={self.out}"), 2, "unknown key 'youngs' in [material]")

    def test_simulate_scene_wrong_type(self):
        self.write("p.csv", f"{HEADER}\n{ROW}\n")
        scene = self.scene(**{"dt = 1e-4": 'dt = "small"'})
        self.assert_fails(run(SIMULATE, scene, f"--out={self.out}"), 2, "[time] dt: expected a number, got a string")

    def test_simulate_particle_outside_domain(self):
        self.write("p.csv", f"{HEADER}\n{ROW}\n{ROW.replace('0.5,0.5,0.5', '0.5,1.25,0.5', 1)}\n")
        self.assert_fails(run(SIMULATE, self.scene(), f"--out={self.out}"), 2, "particle 1", "outside the domain")

    def test_simulate_mass_and_volume_must_be_positive(self):
        for col, bad in (("'mass'", ROW.replace("5e-5", "0")), ("'volume'", ROW.replace("1.25e-7", "-1e-7"))):
            self.write("p.csv", f"{HEADER}\n{ROW}\n{bad}\n")
            self.assert_fails(run(SIMULATE, self.scene(), f"--out={self.out}"), 2, "p.csv:3:", col, "must be positive")

    def test_simulate_float_range(self):
        # A value float cannot hold is refused for a float variant (it would become inf or
        # a subnormal) and accepted by a double one.
        self.write("p.csv", f"{HEADER}\n{ROW}\n{ROW.replace('0.5,0.5,0.5,0,', '0.5,0.5,0.5,1e39,', 1)}\n")
        self.assert_fails(run(SIMULATE, self.scene(), "--variant=avx2-mls", "--steps=0", f"--out={self.out}"), 2,
                          "particle 1", "vx = 1e+39 is beyond float's range", "ref-mls")
        self.write("p.csv", f"{HEADER}\n{ROW.replace('5e-5,1.25e-7', '1e-40,1.25e-7')}\n")
        self.assert_fails(run(SIMULATE, self.scene(), "--variant=scalar-mls", f"--out={self.out}"), 2,
                          "mass = 1e-40 is below float's smallest normal number")
        r = run(SIMULATE, self.scene(), "--variant=ref-mls", "--steps=0", f"--out={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        os.remove(self.out)
        self.write("p.csv", f"{HEADER}\n{ROW}\n")
        self.assert_fails(run(SIMULATE, self.scene(**{"E = 1e4": "E = 1e39"}), "--variant=avx2-apic", f"--out={self.out}"),
                          2, "[material] E = 1e+39 is outside float's normal range")

    def test_simulate_grid_too_large(self):
        self.write("p.csv", f"{HEADER}\n{ROW}\n")
        self.assert_fails(run(SIMULATE, self.scene(**{"dx = 0.05": "dx = 1e-6"}), f"--out={self.out}"), 2,
                          "nodes", "use a larger dx")

    def test_simulate_missing_files(self):
        self.assert_fails(run(SIMULATE, os.path.join(self.dir, "none.toml"), f"--out={self.out}"), 2, "no such scene file")
        self.assert_fails(run(SIMULATE, self.scene(), f"--out={self.out}"), 2, "cannot open particle file")
        self.assert_fails(run(SIMULATE, f"--out={self.out}"), 2)

    # --- simulate: bad [material] keys, damping and [[collider]] tables ---
    def material_scene(self, material='model = "linear"', effects="", colliders="", top=""):
        """The scene with its model line replaced by `material`, `effects` lines added to
        [effects], `colliders` appended and `top` put before [grid]; returns its path."""
        text = SCENE.format(particles='file = "p.csv"')
        text = text.replace('model = "linear"', material, 1)
        text = text.replace('boundary = "slip"\n', 'boundary = "slip"\n' + effects, 1)
        return self.write("scene.toml", top + text + colliders)

    def line_of(self, path, fragment):
        """The 1-based line of the scene file on which `fragment` first appears."""
        with open(path) as f:
            for n, line in enumerate(f, 1):
                if fragment in line:
                    return n
        self.fail(f"{fragment!r} not in {path}")

    def assert_scene_error(self, path, at, *fragments):
        """simulate refuses the scene: exit 2, the file and the line of `at` in the message,
        the fragments too, and no --out written."""
        self.write("p.csv", f"{HEADER}\n{ROW}\n")
        r = run(SIMULATE, path, f"--out={self.out}")
        self.assert_fails(r, 2, f"{path}:{self.line_of(path, at)}:", *fragments)

    def test_simulate_material_key_wrong_type_or_range(self):
        cases = [
            ('model = "snow"\ntheta_c = "a"', "theta_c", "[material] theta_c: expected a number, got a string"),
            ('model = "snow"\ntheta_c = 1.5', "theta_c", "[material] theta_c: must be in [0, 1), got 1.5"),
            ('model = "snow"\ntheta_c = -0.1', "theta_c", "[material] theta_c: must be in [0, 1)"),
            ('model = "snow"\ntheta_s = [1]', "theta_s", "[material] theta_s: expected a number, got an array"),
            ('model = "snow"\nhardening = -1', "hardening", "[material] hardening: must be in [0, 1000], got -1"),
            ('model = "sand"\nfriction_angle = 95', "friction_angle", "[material] friction_angle: must be in [0, 90), got 95"),
            ('model = "sand"\nfriction_angle = 90', "friction_angle", "[material] friction_angle: must be in [0, 90)"),
            ('model = "sand"\nfriction_angle = true', "friction_angle", "expected a number, got a boolean"),
            ('model = 3', "model", "[material] model: expected a string, got an integer"),
        ]
        for material, at, message in cases:
            with self.subTest(material=material):
                self.assert_scene_error(self.material_scene(material), at, message)

    def test_simulate_material_key_of_another_model(self):
        # The message names the model that uses the key, and the scene's model.
        cases = [
            ('model = "sand"\ntheta_c = 0.02', "theta_c", "[material] theta_c: used by model 'snow' only", "'sand'"),
            ('model = "linear"\nfriction_angle = 30', "friction_angle", "[material] friction_angle: used by model 'sand' only",
             "'linear'"),
            ('model = "fluid"\nhardening = 10', "hardening", "used by model 'snow' only", "'fluid'"),
            ('model = "snow"\nfriction_angle = 30', "friction_angle", "used by model 'sand' only", "'snow'"),
            # No model line: the default is linear, and a snow key is still refused.
            ('theta_s = 0.01', "theta_s", "used by model 'snow' only", "'linear'"),
        ]
        for material, at, *fragments in cases:
            with self.subTest(material=material):
                self.assert_scene_error(self.material_scene(material), at, *fragments)

    def test_simulate_unknown_model_lists_valid_ones(self):
        path = self.material_scene('model = "jelly"')
        self.assert_scene_error(path, "jelly", "unknown model 'jelly'", "linear, corotated, neohookean, fluid, snow, sand")

    def test_simulate_non_finite_vector(self):
        # TOML has inf and nan; a vector key refuses them as a number key does.
        text = SCENE.format(particles='file = "p.csv"').replace("[0.0, -9.8, 0.0]", "[0.0, -inf, 0.0]")
        self.assert_scene_error(self.write("scene.toml", text), "gravity", "[effects] gravity[1]: must be finite")

    def test_simulate_negative_damping(self):
        path = self.material_scene(effects="damping = -0.5\n")
        self.assert_scene_error(path, "damping", "[effects] damping: must be >= 0", "-0.5")
        path = self.material_scene(effects='damping = "some"\n')
        self.assert_scene_error(path, "damping", "[effects] damping: expected a number, got a string")

    def test_simulate_collider_errors(self):
        sphere = '\n[[collider]]\nshape = "sphere"\ncenter = [0.5, 0.2, 0.5]\nradius = 0.1\n'
        plane = '\n[[collider]]\nshape = "plane"\npoint = [0.0, 0.1, 0.0]\nnormal = [0.0, 1.0, 0.0]\n'
        cases = [
            # (the [[collider]] text, the fragment on the line the error is about, message fragments)
            ('\n[[collider]]\ncenter = [0.5, 0.2, 0.5]\nradius = 0.1\n', "[[collider]]",
             "[[collider]] #1 shape: missing (plane, sphere, box or arc)"),
            (sphere.replace('"sphere"', '"cone"'), "cone", "unknown shape 'cone'", "valid: plane, sphere, box, arc"),
            (plane + "radius = 0.1\n", "radius", "[[collider]] #1 radius: used by shape sphere and arc only", "a plane"),
            (sphere + "normal = [0.0, 1.0, 0.0]\n", "normal", "normal: used by shape plane only", "a sphere"),
            (sphere.replace("radius = 0.1\n", ""), "[[collider]]", "[[collider]] #1 radius: missing (a sphere needs it)"),
            (sphere.replace("radius = 0.1", "radius = 0.0"), "radius", "radius: must be positive"),
            (plane.replace("normal = [0.0, 1.0, 0.0]", "normal = [0.0, 0.0, 0.0]"), "normal",
             "[[collider]] #1 normal: must not be zero"),
            (sphere + 'surface = "sticky"\nfriction = 0.3\n', "friction", "friction: used by surface 'slip' only"),
            (sphere + "friction = -0.1\n", "friction", "[[collider]] #1 friction: must be >= 0, got -0.1"),
            (sphere + 'surface = "glue"\n', "glue", "unknown value 'glue'", "valid: slip, sticky"),
            (sphere + "colour = 1\n", "colour", "unknown key 'colour' in [[collider]] #1", "valid keys"),
            (sphere + "velocity = [1.0, 2.0]\n", "velocity", "velocity: expected an array of 3 numbers"),
            (sphere.replace("[0.5, 0.2, 0.5]", "[0.5, inf, 0.5]"), "center", "[[collider]] #1 center[1]: must be finite"),
            (sphere + "angular_velocity = [0.0, nan, 0.0]\n", "angular_velocity", "angular_velocity[1]: must be finite"),
            # The error names the collider by its place in the file.
            (plane + sphere + "friction = -1.0\n", "friction", "[[collider]] #2 friction: must be >= 0"),
            ('\n[[collider]]\nshape = "box"\ncenter = [0.5, 0.5, 0.5]\n', "[[collider]]", "half: missing (a box needs it)"),
            ('\n[[collider]]\nshape = "box"\ncenter = [0.5, 0.5, 0.5]\nhalf = [0.1, 0.0, 0.1]\n', "half",
             "every half extent must be positive"),
            # A free body: mass > 0, on a sphere or a box only.
            (sphere + "mass = 0.0\n", "mass", "[[collider]] #1 mass: must be positive", "leave it out"),
            (sphere + "mass = -2.0\n", "mass", "mass: must be positive (kg", "got -2"),
            (sphere + 'mass = "heavy"\n', "mass", "[[collider]] #1 mass: expected a number, got a string"),
            (plane + "mass = 1.0\n", "mass", "[[collider]] #1 mass: used by shape sphere and box only", "a plane"),
            # The arc (a curved plate) and a kinematic child of a free body.
            ('\n[[collider]]\nshape = "arc"\ncenter = [0.5, 0.5, 0.5]\nradius = 0.1\nthickness = 0.01\n', "[[collider]]",
             "width: missing (a arc needs it)"),
            ('\n[[collider]]\nshape = "arc"\ncenter = [0.5, 0.5, 0.5]\nradius = 0.1\nthickness = 0.3\nwidth = 0.1\n'
             'arc = [0.0, 1.0]\n', "thickness", "thickness: must be in (0, 2 radius), got 0.3"),
            ('\n[[collider]]\nshape = "arc"\ncenter = [0.5, 0.5, 0.5]\nradius = 0.1\nthickness = 0.01\nwidth = 0.1\n'
             'arc = [1.0, 0.5]\n', "arc =", "arc: the angles must be finite with arc[0] < arc[1]"),
            ('\n[[collider]]\nshape = "arc"\ncenter = [0.5, 0.5, 0.5]\nradius = 0.1\nthickness = 0.01\nwidth = 0.1\n'
             'arc = [0.0]\n', "arc =", "arc: expected an array of 2 numbers"),
            (sphere + "parent = 1\n", "parent", "[[collider]] #1 parent: must be the number of an earlier [[collider]] "
             "with a mass"),
            (sphere + "mass = 0.1\n" + sphere + "parent = 1\nvelocity = [1.0, 0.0, 0.0]\n", "velocity = [1.0",
             "[[collider]] #2 velocity: a child moves with its parent"),
            (sphere + "motor_speed = 3.0\n", "motor_speed", "motor_speed: used by a child of a free body only",
             "parent = N"),
            (sphere + "mass = 0.1\n" + sphere + "parent = 1\nhip_axis = [0.0, 0.0, 0.0]\n", "hip_axis",
             "[[collider]] #2 hip_axis: must not be zero"),
            (plane + "parent = 1\n", "parent", "parent: used by shape sphere, box and arc only", "a plane"),
            # CPIC's compatibility rule: a boolean, not on a plane, at most 16 colliders.
            (plane + "cpic = true\n", "cpic", "[[collider]] #1 cpic: used by shape sphere, box and arc only", "a plane"),
            (sphere + "cpic = 1\n", "cpic", "[[collider]] #1 cpic: expected true or false"),
            ((sphere + "cpic = true\n") * 16 + sphere + "cpic = true  # 17\n", "cpic = true  # 17", "[[collider]] #17 cpic: at most 16 colliders of a scene take the CPIC "
             "rule"),
        ]
        for colliders, at, *fragments in cases:
            with self.subTest(colliders=colliders):
                path = self.material_scene(colliders=colliders)
                self.assert_scene_error(path, at, *fragments)

    def test_simulate_collider_not_an_array_of_tables(self):
        for top in ("collider = 3\n", 'collider = ["plane"]\n', "collider = {shape = \"plane\"}\n"):
            with self.subTest(top=top):
                path = self.material_scene(top=top)
                self.assert_scene_error(path, "collider =", "'collider' must be an array of tables ([[collider]])")

    def test_simulate_bad_jp_column(self):
        self.write("p.csv", f"{HEADER},jp\n{ROW},1\n{ROW},0\n")
        path = self.material_scene('model = "snow"')
        self.assert_fails(run(SIMULATE, path, f"--out={self.out}"), 2, "p.csv:3:", "'jp'", "must be positive")
        self.write("p.csv", f"{HEADER},jp\n{ROW},nan\n")
        self.assert_fails(run(SIMULATE, path, f"--out={self.out}"), 2, "p.csv:2:", "'jp'", "not a finite number")

    def test_simulate_writes_jp_for_the_plastic_models_only(self):
        # snow and sand write the jp column (read from the input when given); the elastic
        # models and the fluid keep docs/design.md §6's columns exactly.
        self.write("p.csv", f"{HEADER},jp\n{ROW},0.875\n")
        for model, with_jp in (("snow", True), ("sand", True), ("linear", False), ("corotated", False),
                               ("neohookean", False), ("fluid", False)):
            with self.subTest(model=model):
                r = run(SIMULATE, self.material_scene(f'model = "{model}"'), "--steps=0", f"--out={self.out}")
                self.assertEqual(r.returncode, 0, r.stderr)
                with open(self.out) as f:
                    lines = f.read().splitlines()
                os.remove(self.out)
                self.assertEqual(lines[0], HEADER + (",jp" if with_jp else ""))
                if with_jp:
                    self.assertEqual(float(lines[1].split(",")[-1]), 0.875)

    # --- simulate: runs ---
    def test_simulate_zero_steps_round_trips(self):
        self.write("p.csv", f"{HEADER}\n{ROW}\n{ROW.replace('0.5,0.5,0.5', '0.25,0.5,0.75', 1)}\n")
        r = run(SIMULATE, self.scene(), "--steps=0", f"--out={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(self.out) as f:
            lines = f.read().splitlines()
        self.assertEqual(lines[0], HEADER)
        self.assertEqual([[float(v) for v in l.split(",")] for l in lines[1:]],
                         [[float(v) for v in l.split(",")] for l in (ROW, ROW.replace("0.5,0.5,0.5", "0.25,0.5,0.75", 1))])

    def test_simulate_lattice_and_frames(self):
        frames = os.path.join(self.dir, "frames")
        os.mkdir(frames)
        scene = self.scene(particles="lattice = { lower = [0.4, 0.4, 0.4], upper = [0.6, 0.6, 0.6], per_cell = 8 }")
        r = run(SIMULATE, scene, "--variant=scalar-apic", "--steps=4", "--every=2", f"--frames={frames}", f"--out={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(sorted(os.listdir(frames)), ["frame_000002.csv", "frame_000004.csv"])
        with open(self.out) as f:
            self.assertEqual(len(f.read().splitlines()), 1 + 4 * 4 * 4 * 8)

    def test_simulate_frames_ply_and_vtk(self):
        # --format=ply|vtk: the frames as binary PLY (little-endian) and legacy VTK polydata
        # (big-endian), one vertex per particle with the CSV frame's values in float.
        scene = self.scene(particles="lattice = { lower = [0.4, 0.4, 0.4], upper = [0.6, 0.6, 0.6], per_cell = 8 }")
        files = {}
        for form in ("csv", "ply", "vtk"):
            d = os.path.join(self.dir, form)
            os.mkdir(d)
            r = run(SIMULATE, scene, "--variant=scalar-mls", "--steps=2", "--every=2", f"--frames={d}", f"--format={form}", "--quiet")
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertEqual(os.listdir(d), [f"frame_000002.{form}"])
            files[form] = os.path.join(d, f"frame_000002.{form}")
        with open(files["csv"]) as f:
            rows = list(csv.DictReader(f))
        n = len(rows)
        self.assertEqual(n, 4 * 4 * 4 * 8)
        with open(files["ply"], "rb") as f:
            head, body = f.read().split(b"end_header\n", 1)
        lines = head.decode().splitlines()
        self.assertEqual(lines[:2], ["ply", "format binary_little_endian 1.0"])
        self.assertIn(f"element vertex {n}", lines)
        self.assertTrue(any(line.startswith("comment step 2, t = ") for line in lines), lines)
        props = [line.split()[-1] for line in lines if line.startswith("property float")]
        self.assertEqual(props, ["x", "y", "z", "vx", "vy", "vz", "mass", "volume", "J"])
        self.assertEqual(len(body), 4 * len(props) * n)
        values = struct.unpack(f"<{len(props) * n}f", body)
        for i in (0, n // 2, n - 1):
            record = values[i * len(props):(i + 1) * len(props)]
            for k, c in enumerate(props[:8]):
                want = float(rows[i][c])
                self.assertAlmostEqual(record[k], want, delta=1e-6 * max(1.0, abs(want)), msg=(i, c))
            self.assertAlmostEqual(record[8], 1.0, delta=0.05)  # J after two small steps
        with open(files["vtk"], "rb") as f:
            data = f.read()
        self.assertTrue(data.startswith(b"# vtk DataFile Version 3.0\n"))
        self.assertIn(b"\nBINARY\nDATASET POLYDATA\n", data)
        start = data.index(b"POINTS %d float\n" % n) + len(b"POINTS %d float\n" % n)
        points = struct.unpack(f">{3 * n}f", data[start:start + 12 * n])
        for i in (0, n - 1):
            for d, c in enumerate(("x", "y", "z")):
                self.assertAlmostEqual(points[3 * i + d], float(rows[i][c]), delta=1e-6)
        for key in (b"VERTICES %d %d\n" % (n, 2 * n), b"POINT_DATA %d\n" % n, b"VECTORS velocity float\n",
                    b"SCALARS mass float 1\n", b"SCALARS J float 1\n"):
            self.assertIn(key, data)
        self.assertNotIn(b"SCALARS jp", data)  # linear elasticity: no jp
        # A format that does not exist, and a format without frames: exit 2, naming them.
        self.assert_fails(run(SIMULATE, scene, f"--frames={self.dir}", "--every=1", "--format=obj", f"--out={self.out}"), 2,
                          "unknown frame format 'obj'", "csv, ply, vtk")
        self.assert_fails(run(SIMULATE, scene, "--format=ply", f"--out={self.out}"), 2, "--format", "--frames")

    def test_simulate_bodies(self):
        # --bodies: a free sphere dropped onto a block of material writes one row per step,
        # its time, centre, velocity and a unit quaternion; the sphere slows down as it meets
        # the material. Without a free body the file holds the header only; a bad folder is
        # exit 2 and a failed run leaves no file.
        bodies = os.path.join(self.dir, "bodies.csv")
        sphere = ('\n[[collider]]\nshape = "sphere"\ncenter = [0.5, 0.75, 0.5]\nradius = 0.05\n'
                  'velocity = [0.0, -3.0, 0.0]\nmass = 0.01\n')
        lattice = 'lattice = { lower = [0.4, 0.4, 0.4], upper = [0.6, 0.6, 0.6], per_cell = 8 }'

        def scene_with(name, colliders):
            with open(self.material_scene(colliders=colliders)) as f:
                return self.write(name, f.read().replace('file = "p.csv"', lattice))

        path = scene_with("free.toml", sphere)
        r = run(SIMULATE, path, "--variant=scalar-mls", "--steps=400", f"--bodies={bodies}", f"--out={self.out}", "--quiet")
        self.assertEqual(r.returncode, 0, r.stderr)
        rows = list(csv.DictReader(open(bodies)))
        self.assertEqual(len(rows), 400)
        self.assertEqual([int(x["step"]) for x in rows[:3]], [1, 2, 3])
        self.assertEqual(rows[0]["body"], "1")
        for x in rows:
            q = [float(x[k]) for k in ("qw", "qx", "qy", "qz")]
            self.assertAlmostEqual(sum(c * c for c in q), 1.0, delta=1e-9)
            self.assertAlmostEqual(float(x["py"]), 0.01 * float(x["vy"]), delta=1e-12)
        self.assertAlmostEqual(float(rows[1]["t"]) - float(rows[0]["t"]), 1e-4, delta=1e-12)
        vy = [float(x["vy"]) for x in rows]
        # Free flight first (gravity makes it faster), then the material holds it back.
        self.assertLess(vy[10], vy[0])
        self.assertGreater(vy[-1], vy[0] + 1.0, "the sphere never met the material")
        # No free body: the header only.
        path2 = scene_with("kinematic.toml", sphere.replace("mass = 0.01\n", ""))
        r = run(SIMULATE, path2, "--variant=scalar-mls", "--steps=3", f"--bodies={bodies}", f"--out={self.out}", "--quiet")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(open(bodies).read().strip().split(","), ["step", "t", "body", "x", "y", "z", "vx", "vy", "vz", "wx",
                                                                 "wy", "wz", "qw", "qx", "qy", "qz", "px", "py", "pz"])
        os.remove(self.out)
        self.assert_fails(run(SIMULATE, path, "--bodies=/no/such/dir/b.csv", f"--out={self.out}"), 2, "--bodies",
                          "does not exist")
        # A free body that leaves the domain stops the run (exit 1), naming it and the step.
        thrown = scene_with("thrown.toml", sphere.replace("velocity = [0.0, -3.0, 0.0]", "velocity = [0.0, 30.0, 0.0]"))
        os.remove(bodies)
        self.assert_fails(run(SIMULATE, thrown, "--variant=scalar-mls", "--steps=200", f"--bodies={bodies}",
                              f"--out={self.out}"), 1, "the free body of [[collider]] #1 left the domain", "step ")
        self.assertFalse(os.path.exists(bodies), "a failed run left --bodies behind")
        # The compact kernel's variants refuse a free body (exit 2, as for bad input).
        self.assert_fails(run(SIMULATE, path, "--variant=ref-mls-ck", "--steps=3", f"--bodies={bodies}",
                              f"--out={self.out}"), 2, "free rigid body", "does not couple")
        self.assertFalse(os.path.exists(bodies), "a failed run left --bodies behind")

    def test_simulate_report(self):
        # --report: a JSON object with the run's facts, the steps' time and bench's metadata;
        # a failed run writes none.
        report = os.path.join(self.dir, "report.json")
        scene = self.scene(particles="lattice = { lower = [0.4, 0.4, 0.4], upper = [0.6, 0.6, 0.6], per_cell = 8 }")
        r = run(SIMULATE, scene, "--variant=scalar-mls", "--steps=5", f"--report={report}", "--quiet")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(report) as f:
            j = json.load(f)
        self.assertEqual((j["variant"], j["scheme"], j["order"], j["precision"], j["impl"]), ("scalar-mls", "mls", 2, "f32", "scalar"))
        self.assertEqual((j["particles"], j["steps"], j["dt"], j["threads"]), (4 * 4 * 4 * 8, 5, 1e-4, 1))
        self.assertGreater(j["wall_s"], 0)
        self.assertLessEqual(j["ns_per_particle_step_min"], j["ns_per_particle_step_median"])
        self.assertLessEqual(j["ns_per_particle_step_min"] * 1e-9 * j["particles"] * j["steps"], j["wall_s"] * (1 + 1e-9))
        for key in ("cpu", "compiler", "flags", "git_revision", "date"):
            self.assertNotEqual(j[key], "", key)
        os.remove(report)
        blowup = self.scene(particles="lattice = { lower = [0.3, 0.3, 0.3], upper = [0.7, 0.7, 0.7], per_cell = 8 }",
                            **{"dt = 1e-4": "dt = 0.05", "steps = 2": "steps = 200", "E = 1e4": "E = 1e6"})
        self.assert_fails(run(SIMULATE, blowup, f"--report={report}", f"--out={self.out}"), 1, "simulation failed")
        self.assertFalse(os.path.exists(report), "a failed run left --report behind")
        self.assert_fails(run(SIMULATE, scene, "--report=/no/such/dir/r.json", f"--out={self.out}"), 2, "--report", "does not exist")

    def test_simulate_warns_past_the_compact_kernels_step(self):
        # dt = 0.006 is 0.70 of the CFL estimate (0.00862 s here): fine for quadratic, past
        # the compact kernel's ~0.6 (docs/design.md section 8).
        scene = self.scene(particles="lattice = { lower = [0.3, 0.3, 0.3], upper = [0.7, 0.7, 0.7], per_cell = 8 }",
                           **{"dt = 1e-4": "dt = 0.006", "steps = 2": "steps = 1"})
        r = run(SIMULATE, scene, "--variant=ref-mls-ck", f"--out={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("the compact kernel is stable to about 0.6", r.stderr)
        r = run(SIMULATE, scene, "--variant=ref-mls", f"--out={self.out}")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertNotIn("warning", r.stderr)

    def test_simulate_blow_up_is_caught(self):
        # dt far above the CFL limit (dx / c = 0.05 / 5.8 m/s): the elastic response explodes.
        scene = self.scene(particles="lattice = { lower = [0.3, 0.3, 0.3], upper = [0.7, 0.7, 0.7], per_cell = 8 }",
                           **{"dt = 1e-4": "dt = 0.05", "steps = 2": "steps = 200", "E = 1e4": "E = 1e6"})
        r = run(SIMULATE, scene, "--variant=ref-mls", f"--out={self.out}")
        self.assert_fails(r, 1, "exceeds the CFL estimate", "simulation failed: step ", ": particle ")


def main():
    global BENCH, SIMULATE
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", required=True)
    ap.add_argument("--simulate", required=True)
    args, rest = ap.parse_known_args()
    BENCH, SIMULATE = args.bench, args.simulate
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)


if __name__ == "__main__":
    main()
