#!/usr/bin/env python3
"""Runs simulate on every hard-case scene in scenes/ (see each file's opening comment)
with the references and the main optimized variants: all must finish (exit 0) except the
CFL blow-up, which must stop with a message naming the step and the particle (exit 1) and
write nothing; free fall must match the closed form of symplectic Euler. The scenes to
watch (README, "Scenes to watch") run a few steps each here, without a CFL warning, and
their scripts (scripts/render_frames.py, scripts/watch.sh, scripts/make_watch_scenes.py)
are tried on a tiny run.

A main variant that this processor cannot run (bench --list --csv's available column) is
left out; when all else passed, the run ends with one line naming those, "SKIPPED on this
processor (no AVX-512): avx512-mls", and exit 77 (ctest's SKIP_RETURN_CODE for this test,
tests/CMakeLists.txt). MPM_TEST_PRETEND_UNAVAILABLE=avx512 (comma-separated instruction sets
of the isa column, parts of one such as avx2, or variant names) treats those as unavailable,
to try that path on a machine that has them."""
import argparse
import csv
import filecmp
import glob
import os
import shutil
import subprocess
import sys
import tempfile
import unittest
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from skips import exit_code, pretended_unavailable, skipped_line  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
SCENES = os.path.join(ROOT, "scenes")
SIMULATE = BENCH = None
MAIN = ["ref-mls", "ref-apic", "avx2-mls", "avx2-apic", "avx512-mls", "baseline-apic"]
# Under the sanitizers (MPM_SANITIZE=1, tests/CMakeLists.txt) every scene runs with four of
# them (the scalar reference, AVX2 blocked MLS and APIC, AVX-512) instead of all six: ref-apic
# (the reference's class with another scheme) and baseline-apic run every model and effect
# under the sanitizers in the parameterized GoogleTest suites, and the release suite runs all
# six here. Measured: scenes under the sanitizers 52.5 s with the four on the Zen 3 (175 s
# with six in an earlier, busier run).
if os.environ.get("MPM_SANITIZE") == "1":
    MAIN = ["ref-mls", "avx2-mls", "avx2-apic", "avx512-mls"]
# The scenes to watch run for minutes: here only their first steps (WATCH_STEPS).
WATCH = {"jello_drop", "snowball_wall", "sand_column", "dam_break", "sphere_through_sand", "robot_sand", "plate_through_sand",
         "robot_sand_negative"}
WATCH_STEPS = 2
# Scenes that run the same code as another on a mirrored geometry: not run again here (each
# robot scene is 409,088 particles, a minute under the sanitizers).
SAME_AS = {"robot_sand_negative": "robot_sand"}
IMPLICIT = {"ref-mls", "avx2-mls"}  # the variants with implicit ops (mpm/implicit/ops.hpp)
# The MAIN variants that take the CPIC path (mpm/physics/cpic.hpp); the others refuse a scene
# with a cpic collider (exit 2).
CPIC = {"ref-mls", "ref-apic", "avx2-mls", "avx2-apic"}
# render_frames.py needs matplotlib: Debian's python3-matplotlib, for /usr/bin/python3.
PLOT_PYTHON = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
UNTESTED = {}  # name -> isa: the MAIN variants this processor cannot run


def available():
    """The variants this processor can run; the MAIN ones it cannot go to UNTESTED."""
    out = subprocess.run([BENCH, "--list", "--csv"], capture_output=True, text=True, check=True).stdout
    have = set()
    for r in csv.DictReader(out.splitlines()):
        if r["available"] == "yes" and not pretended_unavailable(r["name"], r["isa"]):
            have.add(r["name"])
        elif r["name"] in MAIN:
            UNTESTED[r["name"]] = r["isa"]
    return have


class Scenes(unittest.TestCase):
    def run_scene(self, scene, variant, out):
        name = os.path.basename(scene)[:-5]
        steps = [f"--steps={WATCH_STEPS}"] if name in WATCH else []
        return subprocess.run([SIMULATE, scene, f"--variant={variant}", f"--out={out}", "--quiet", *steps],
                              capture_output=True, text=True, timeout=600)

    def test_every_scene(self):
        scenes = sorted(glob.glob(os.path.join(SCENES, "*.toml")))
        self.assertGreaterEqual(len(scenes), 12)
        have = available()
        with tempfile.TemporaryDirectory() as tmp:
            for scene in scenes:
                name = os.path.basename(scene)[:-5]
                if name in SAME_AS:
                    continue
                with open(scene) as f:
                    text = f.read()
                implicit = 'integrator = "implicit"' in text
                cpic = "\ncpic = true" in text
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
                        elif cpic and v not in CPIC:
                            self.assertEqual(r.returncode, 2, r.stderr)
                            self.assertIn("cpic = true", r.stderr)
                            self.assertFalse(os.path.exists(out))
                        elif implicit and v not in IMPLICIT:  # docs/design.md §10: only some variants have implicit ops
                            self.assertEqual(r.returncode, 2, r.stderr)
                            self.assertIn("has no implicit ops", r.stderr)
                            self.assertFalse(os.path.exists(out))
                        else:
                            self.assertEqual(r.returncode, 0, r.stderr)
                            self.assertTrue(os.path.exists(out))
                        if name in WATCH:  # a stable dt: below simulate's CFL estimate
                            self.assertNotIn("CFL", r.stderr)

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


def have_matplotlib():
    return subprocess.run([PLOT_PYTHON, "-c", "import matplotlib, numpy"], capture_output=True).returncode == 0


# A tiny scene with every collider shape the renderer draws: sand on a tilted plane, a
# sphere moving through it, a rotating box; 2 x 2 x 2 cells of particles, 4 steps.
TINY = """
[grid]
dx = 0.0625
[time]
dt = 1e-4
steps = 4
[material]
model = "sand"
E = 1e4
nu = 0.3
[effects]
gravity = [0.0, -9.8, 0.0]
boundary = "slip"
[[collider]]
shape = "plane"
point = [0.5, 0.3, 0.5]
normal = [0.2, 1.0, 0.0]
surface = "slip"
friction = 0.3
[[collider]]
shape = "sphere"
center = [0.3, 0.5, 0.5]
radius = 0.1
velocity = [1.0, 0.0, 0.0]
surface = "sticky"
[[collider]]
shape = "box"
center = [0.7, 0.6, 0.5]
half = [0.1, 0.05, 0.1]
angular_velocity = [0.0, 0.0, 2.0]
surface = "sticky"
[particles]
lattice = { lower = [0.375, 0.5, 0.375], upper = [0.5, 0.625, 0.5], per_cell = 8 }
"""


@unittest.skipUnless(have_matplotlib(), f"{PLOT_PYTHON} has no matplotlib (Debian: python3-matplotlib)")
class WatchScripts(unittest.TestCase):
    def tiny_frames(self, tmp):
        scene = os.path.join(tmp, "tiny.toml")
        with open(scene, "w") as f:
            f.write(TINY)
        frames = os.path.join(tmp, "frames")
        os.mkdir(frames)
        r = subprocess.run([SIMULATE, scene, "--every=2", f"--frames={frames}", "--quiet"],
                           capture_output=True, text=True, timeout=120)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(sorted(os.listdir(frames)), ["frame_000002.csv", "frame_000004.csv"])
        return scene, frames

    def render(self, *args):
        return subprocess.run([PLOT_PYTHON, os.path.join(ROOT, "scripts", "render_frames.py"), *args, "--quiet"],
                              capture_output=True, text=True, timeout=300)

    def assert_pngs(self, folder, names):
        self.assertEqual(sorted(n for n in os.listdir(folder) if n.endswith(".png")), names)
        for n in names:
            with open(os.path.join(folder, n), "rb") as f:
                self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n", n)

    def test_render_3d_and_projection(self):
        with tempfile.TemporaryDirectory() as tmp:
            scene, frames = self.tiny_frames(tmp)
            r = self.render(frames, f"--scene={scene}")  # 3d view, colour auto (sand: layers), PNGs in frames/png
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assert_pngs(os.path.join(frames, "png"), ["frame_000002.png", "frame_000004.png"])
            self.assertIn("2 PNG frames", r.stdout)
            self.assertIn("colour: layers", r.stdout)
            if not shutil.which("ffmpeg"):
                self.assertIn("ffmpeg is not installed", r.stdout)
            side = os.path.join(tmp, "side")
            r = self.render(frames, f"--scene={scene}", "--view=side", "--color=jp", "--stride=2", f"--out={side}")
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assert_pngs(side, ["frame_000002.png"])
            r = self.render(frames, "--view=top", "--color=speed", "--stride=2", "--last", f"--out={side}", "--no-movie")
            self.assertEqual(r.returncode, 0, r.stderr)  # no scene: axes from the particles, no colliders
            self.assert_pngs(side, ["frame_000002.png", "frame_000004.png"])

    def test_render_errors(self):
        with tempfile.TemporaryDirectory() as tmp:
            r = self.render(os.path.join(tmp, "nowhere"))
            self.assertEqual(r.returncode, 2)
            self.assertIn("nowhere: no such folder", r.stderr)
            r = self.render(tmp)
            self.assertEqual(r.returncode, 2)
            self.assertIn("no frame_NNNNNN.csv files", r.stderr)
            with open(os.path.join(tmp, "frame_000001.csv"), "w") as f:
                f.write("a,b\n1,2\n")
            r = self.render(tmp)
            self.assertEqual(r.returncode, 2)
            self.assertIn("not a particle CSV", r.stderr)

    def test_watch_sh_tiny_scene(self):
        with tempfile.TemporaryDirectory() as tmp:
            scene = os.path.join(tmp, "tiny.toml")
            with open(scene, "w") as f:
                f.write(TINY)
            env = dict(os.environ, SIMULATE=os.path.abspath(SIMULATE), OUT=os.path.join(tmp, "out"), FRAMES="2",
                       VARIANT="ref-mls", PY=PLOT_PYTHON)
            r = subprocess.run([os.path.join(ROOT, "scripts", "watch.sh"), scene], capture_output=True, text=True,
                               env=env, timeout=300)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assert_pngs(os.path.join(tmp, "out", "tiny", "png"), ["frame_000002.png", "frame_000004.png"])
            r = subprocess.run([os.path.join(ROOT, "scripts", "watch.sh"), "no_such_scene"], capture_output=True,
                               text=True, env=env, timeout=60)
            self.assertEqual(r.returncode, 2)
            self.assertIn("no scene 'no_such_scene'", r.stderr)

    def test_watch_scene_particles_reproducible(self):
        # scripts/make_watch_scenes.py writes the committed particle files byte for byte.
        with tempfile.TemporaryDirectory() as tmp:
            os.mkdir(os.path.join(tmp, "scenes"))
            r = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "make_watch_scenes.py")], cwd=tmp,
                               capture_output=True, text=True, timeout=120)
            self.assertEqual(r.returncode, 0, r.stderr)
            written = os.listdir(os.path.join(tmp, "scenes"))
            self.assertIn("snowball.csv", written)
            for name in written:
                self.assertTrue(filecmp.cmp(os.path.join(tmp, "scenes", name), os.path.join(SCENES, name),
                                            shallow=False), name)


def main():
    global SIMULATE, BENCH
    ap = argparse.ArgumentParser()
    ap.add_argument("--simulate", required=True)
    ap.add_argument("--bench", required=True)
    args, rest = ap.parse_known_args()
    SIMULATE, BENCH = args.simulate, args.bench
    ok = unittest.main(argv=[sys.argv[0]] + rest, verbosity=2, exit=False).result.wasSuccessful()
    if UNTESTED:
        print(skipped_line([(v, UNTESTED[v]) for v in MAIN if v in UNTESTED]), flush=True)
    sys.exit(exit_code(ok, UNTESTED))


if __name__ == "__main__":
    main()
