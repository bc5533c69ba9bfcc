#!/usr/bin/env python3
"""simulate's output for every variant, compared with mpm_reference.py (an independent
implementation of docs/design.md §2, 8 and 9) of the variant's scheme (mls, apic, pic, polypic) and
kernel order (2 quadratic, 3 cubic, 1 the compact kernel), as `bench --list --csv` names them (where bench has no
--csv, the `bench --list` table, its variants quadratic unless it has an order column); a
scheme or order the Python model lacks is skipped with a line that says so, and so is a
model that this build of simulate leaves out (MPM_MODELS). New variants are picked up from
the list without edits here. Each case is one simulate run that writes every step
(--every=1 --frames), compared step by step. Three parts:

1. linear (docs/design.md §2), every variant, 1 and 5 steps, dt 1e-4, E 1e4, nu 0.3, gravity on, a
   slip boundary, on two particle sets:
     random   random interior particles, some touching the slip boundary (dx 0.05);
     special  lone particles at and within 1-3 ulps (of the double, or of its float
              rounding) of nodes, cell centres and the points half-way between, dx 0.008,
              with random v, C and F != I; the first is the particle of issue 8, at (40.5,
              43.5, 58.5) dx, which every float variant with FMA turned into inf.
2. materials (docs/design.md §9), every variant x every model (linear, corotated, neohookean,
   fluid, snow, sand), 3 steps (compared after each) at dx 1/16, a few hundred particles
   (jittered, a few exactly on cell centres, some near the slip boundary) with random v and
   C and F a random rotation times I + a random strain up to 0.15; snow's and sand's F_E
   are built from chosen singular values, a quarter each clearly inside the yield surface,
   clearly outside, at it (crossing within a step), and (snow) compressed / (sand) expanding
   to the cone's tip; snow's particles carry a jp column (0.85 .. 1.15, so the hardening
   matters), sand's have none (the default 1). The test checks, in the reference, that the
   kinds do what they claim at step 1 (inside: F and jp unchanged by the projection;
   outside: changed). jp is compared too. Snow and sand again with keys away from their
   defaults (NON_DEFAULT_KEYS), on the variants of part 3.
3. effects (docs/design.md §9, the collider contract of grid_update in mpm_reference.py): damping
   alone, and one scene per collider shape x surface (plane, sphere, box; slip with
   Coulomb friction, the box's also without; sticky), each moving and rotating, and one
   with two overlapping colliders and damping (scene order), with a slip domain boundary
   under them (applied last), and a slip plane through the band of a sticky domain
   boundary; 4 steps of dt 1e-3 so that the colliders move and turn. The
   reference counts the branches each collider took (check_effect_scene): a slip one must
   see nodes approaching and leaving, one with friction nodes stopped and sliding. Run on a few variants of
   each layout: ref-mls, avx2-mls, avx2-mls-dense, avx2-apic, avx2-mls-f64, ref-mls-ck (whose grid
   B sees the colliders and the boundary at nodes half a cell off grid A's) and, from the
   list, the first variant of every (layout, precision, isa) the list has. Every node with
   mass in the reference is checked to lie at least 1e-5 dx (MARGIN) from every collider
   surface (and from the box's normal switch), so that float rounding of a node position
   cannot move it across: a scene that fails this is an error of the test, said so.

Tolerances: the double variants must agree to 1e-9 relative, float variants to 1e-4 (the
measure of kernels/mpm/harness/compare.hpp: per quantity x, v, C, F (and jp), the largest
difference over the particles relative to that quantity's largest value), except float
APIC + gradN on the special set: its F update jumps where the far weight of a cell-centre
particle goes from e^2 / 2 to exactly 0, and float and double round e to zero at different
positions (tests/test_stability.cpp, case 1), so it gets 5e-2 there; so does float PIC,
which has the same gradN F update. The materials and effects keep 1e-4 in float: the
stresses are well-conditioned functions of F near I (F - R, ln sigma, the clamp: a float
SVD's error of some 1e-7 moves them by as much), measured at most 1.3e-5 (snow, whose
hardening exp(xi (1 - jp)) multiplies jp's rounding by xi = 10) and below 5e-6 otherwise;
in double below 3e-14. For scale, the reference against itself with theta_s 7.5e-3 ->
8e-3, or a friction angle of 29 degrees instead of 30, or damping 10 % off, deviates by
5e-4 to 8e-4 after one step.

simulate runs two at a time (the references are computed meanwhile); the whole file takes
well under a minute on a quiet 2-core machine.

Exit status: 0 when every comparison passed, 1 when one failed; 77 (ctest's SKIP_RETURN_CODE
for this test, tests/CMakeLists.txt) when all that ran passed but some variants were left out
because this processor cannot run them, named on one last line "SKIPPED on this processor
(no AVX-512): ...". MPM_TEST_PRETEND_UNAVAILABLE=avx512 (comma-separated instruction sets of
bench's isa column, parts of one such as avx2, or variant names) treats those variants as
unavailable, to try that path on a machine that has them.
"""
import argparse
import concurrent.futures
import csv
import math
import os
import random
import struct
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mpm_reference as ref  # noqa: E402
from skips import PRETEND, exit_code, pretended_unavailable, skipped_line  # noqa: E402

GROUPS = {"x": ["x", "y", "z"], "v": ["vx", "vy", "vz"],
          "C": [f"c{r}{c}" for r in range(3) for c in range(3)],
          "F": [f"f{r}{c}" for r in range(3) for c in range(3)]}

DT_LINEAR, E, NU, GRAVITY = 1e-4, 1e4, 0.3, [0.0, -9.8, 0.0]
MATERIAL_DX, MATERIAL_DT, MATERIAL_STEPS = 1.0 / 16, 1e-4, 3
EFFECT_DX, EFFECT_DT, EFFECT_STEPS = 1.0 / 16, 1e-3, 4
# The plastic models' keys (docs/design.md §11) away from their defaults, run on the effect variants.
NON_DEFAULT_KEYS = {"snow": dict(theta_c=0.04, theta_s=0.012, hardening=6.0), "sand": dict(friction_angle=40.0)}
EFFECT_VARIANTS = ("ref-mls", "avx2-mls", "avx2-mls-dense", "avx2-apic", "avx2-mls-f64", "ref-mls-ck")
# In dx: the least distance of a node with mass from a collider's surface (and from a box's
# normal switch). A float variant's node position i dx, collider pose and R^T (x - c) are
# each off by some 1e-7 relative, 1e-6 dx at most on this domain: 1e-5 dx keeps every node
# on the side the double reference puts it.
MARGIN = 1e-5


# ---- particle sets ---------------------------------------------------------------------------

def random_particles(n, dx, seed):
    rng = random.Random(seed)
    rows = []
    V = dx ** 3 / 8
    for k in range(n):
        # Most in the interior; every 10th near the lower y face, where slip nodes are.
        y = rng.uniform(0.06, 0.12) if k % 10 == 0 else rng.uniform(0.3, 0.7)
        row = {"x": rng.uniform(0.3, 0.7), "y": y, "z": rng.uniform(0.3, 0.7),
               "vx": rng.uniform(-1, 1), "vy": rng.uniform(-1, 1), "vz": rng.uniform(-1, 1),
               "mass": 400 * V, "volume": V}
        for r in range(3):
            for c in range(3):
                row[f"c{r}{c}"] = rng.uniform(-2, 2)
                row[f"f{r}{c}"] = (1.0 if r == c else 0.0) + rng.uniform(-0.1, 0.1)
        rows.append(row)
    return rows


def special_particles(dx, seed):
    """Lone particles (5 cells apart, so that no two share a node) at special points."""
    rng = random.Random(seed)
    V = dx ** 3 / 8

    def near(x):
        k = rng.choice([0, 0, 1, 2, 3, -1, -2, -3])
        if rng.random() < 0.5:
            for _ in range(abs(k)):
                x = math.nextafter(x, math.copysign(math.inf, k))
            return x
        f = struct.unpack("f", struct.pack("f", x))[0]  # its float rounding, then float ulps
        for _ in range(abs(k)):
            bits = struct.unpack("I", struct.pack("f", f))[0] + (1 if k > 0 else -1)
            f = struct.unpack("f", struct.pack("I", bits))[0]
        return f

    rows = []
    for k in range(64):
        cell = [40 + 5 * (k % 4), 40 + 5 * (k // 4 % 4), 40 + 5 * (k // 16)]
        frac = rng.choice([0.0, 0.5, 0.25, 0.75])  # the same kind of point on every axis
        x = [near((c + frac) * dx) for c in cell]
        row = {"x": x[0], "y": x[1], "z": x[2], "vx": rng.uniform(-0.5, 0.5), "vy": rng.uniform(-0.5, 0.5),
               "vz": rng.uniform(-0.5, 0.5), "mass": 400 * V, "volume": V}
        for r in range(3):
            for c in range(3):
                row[f"c{r}{c}"] = rng.uniform(-2, 2)
                row[f"f{r}{c}"] = (1.0 if r == c else 0.0) + rng.uniform(-0.05, 0.05)
        rows.append(row)
    issue8 = {"x": 0.324, "y": 0.34800000000000003, "z": 0.468}  # (40.5, 43.5, 58.5) dx
    rows[0].update(issue8)
    return rows


def random_rotation(rng, max_angle=math.pi):
    axis = np.array([rng.gauss(0, 1) for _ in range(3)])
    return ref.rodrigues(axis / np.linalg.norm(axis), rng.uniform(0.0, max_angle))


# The kinds of a plastic particle's F_E, by index k % 4 (see set_plastic_state).
KINDS = ("inside", "outside", "crossing", "other")


def set_plastic_state(row, material, kind, rng):
    """F_E = U diag(sigma) V^T with random rotations U, V and sigma chosen by kind, for
    material (a ref.Material, snow or sand, with its keys):
    snow, with [lo, hi] = [1 - theta_c, 1 + theta_s] ([0.975, 1.0075] by default)
      inside    every sigma in [lo + 0.005, hi - 0.0025] (a step changes sigma by < 1e-3 here)
      outside   one sigma stretched to hi + 0.0125 .. 0.0525, one compressed to
                lo - 0.075 .. 0.015
      crossing  one sigma within 2e-4 of a bound (either side), the others inside
      other     every sigma compressed below the interval (lo - 0.125 .. 0.025)
    sand, with eps = ln sigma and c = alpha (1 + nu) / (1 - 2 nu) (1.0614 for 30 degrees),
    yield where |eps^| = -c tr eps:
      inside    tr eps in [-0.06, -0.02], |eps^| < 0.5 c |tr eps|
      outside   tr eps in [-0.03, -0.01], |eps^| 2 .. 4 times the yield value
      crossing  tr eps -0.02, |eps^| within 1e-4 of the yield value (either side)
      other     tr eps in [0.005, 0.03] (expanding: to the tip)"""
    if material.model == "snow":
        lo, hi = 1.0 - material.theta_c, 1.0 + material.theta_s

        def inside():
            return rng.uniform(lo + 0.005, hi - 0.0025)
        if kind == "inside":
            s = [inside() for _ in range(3)]
        elif kind == "outside":
            s = [hi + rng.uniform(0.0125, 0.0525), lo - rng.uniform(0.015, 0.075), inside()]
        elif kind == "crossing":
            s = [rng.choice([lo, hi]) + rng.uniform(-2e-4, 2e-4), inside(), inside()]
        else:
            s = [lo - rng.uniform(0.025, 0.125) for _ in range(3)]
        row["jp"] = rng.uniform(0.85, 1.15)
        eps = np.log(s)
    else:
        yield_ratio = material.alpha * (1.0 + material.nu) / (1.0 - 2.0 * material.nu)
        if kind == "inside":
            tr, dev = rng.uniform(-0.06, -0.02), rng.uniform(0.0, 0.5)
        elif kind == "outside":
            tr, dev = rng.uniform(-0.03, -0.01), rng.uniform(2.0, 4.0)
        elif kind == "crossing":
            tr, dev = -0.02, 1.0 + rng.uniform(-1e-4, 1e-4) / (0.02 * yield_ratio)
        else:
            tr, dev = rng.uniform(0.005, 0.03), rng.uniform(0.0, 2.0)
        # A traceless direction of unit norm, scaled to |eps^| = dev * yield_ratio * |tr|.
        d = np.array([rng.gauss(0, 1) for _ in range(3)])
        d -= d.mean()
        d /= np.linalg.norm(d)
        eps = tr / 3.0 + d * dev * yield_ratio * abs(tr)
    U, V = random_rotation(rng), random_rotation(rng)
    F = U @ np.diag(np.exp(eps)) @ V.T
    for r in range(3):
        for c in range(3):
            row[f"f{r}{c}"] = float(F[r, c])


def material_particles(model, keys, n, dx, seed):
    """n particles in [0.3, 0.7]^3 (every 10th near the lower y face, 8 exactly on cell
    centres: dx = 1/16 makes (k + 1/2) dx exact in float and double), random v and C, and F
    by model: elastic models a random rotation (up to 0.8 rad) times I + a random matrix
    with entries up to 0.15; snow and sand as set_plastic_state, the kind by k % 4, with
    smaller v (0.2) so that a step moves F_E less than the margins of the kinds."""
    rng = random.Random(seed)
    V = dx ** 3 / 8
    vmax = 0.2 if model in ref.PLASTIC else 1.0
    rows = []
    for k in range(n):
        if k < 8:
            x = [(rng.randrange(6, 11) + 0.5) * dx for _ in range(3)]
        else:
            x = [rng.uniform(0.3, 0.7) for _ in range(3)]
            if k % 10 == 0:
                x[1] = rng.uniform(0.1, 0.2)
        row = {"x": x[0], "y": x[1], "z": x[2], "mass": 400 * V, "volume": V}
        for name in ("vx", "vy", "vz"):
            row[name] = rng.uniform(-vmax, vmax)
        for r in range(3):
            for c in range(3):
                row[f"c{r}{c}"] = rng.uniform(-2, 2)
        if model in ref.PLASTIC:
            set_plastic_state(row, ref.Material(model, E, NU, **keys), KINDS[k % 4], rng)
        else:
            F = random_rotation(rng, 0.8) @ (np.eye(3) + np.array([[rng.uniform(-0.15, 0.15) for _ in range(3)]
                                                                    for _ in range(3)]))
            for r in range(3):
                for c in range(3):
                    row[f"f{r}{c}"] = float(F[r, c])
        rows.append(row)
    return rows


def effect_particles(n, dx, seed):
    """A block [0.25, 0.7]^3 with some particles near the lower y face (the slip boundary
    under the colliders), 8 exactly on cell centres, v up to 1, C up to 2, F = I +- 0.05."""
    rng = random.Random(seed)
    V = dx ** 3 / 8
    rows = []
    for k in range(n):
        if k < 8:
            x = [(rng.randrange(5, 11) + 0.5) * dx for _ in range(3)]
        else:
            x = [rng.uniform(0.25, 0.7) for _ in range(3)]
            if k % 8 == 0:
                x[1] = rng.uniform(0.12, 0.22)
        row = {"x": x[0], "y": x[1], "z": x[2], "vx": rng.uniform(-1, 1), "vy": rng.uniform(-1, 1),
               "vz": rng.uniform(-1, 1), "mass": 400 * V, "volume": V}
        for r in range(3):
            for c in range(3):
                row[f"c{r}{c}"] = rng.uniform(-2, 2)
                row[f"f{r}{c}"] = (1.0 if r == c else 0.0) + rng.uniform(-0.05, 0.05)
        rows.append(row)
    return rows


# ---- effect scenes -------------------------------------------------------------------------

# name -> (damping, [collider keys as in the scene file]). Centres, planes and extents are
# placed off the nodes' lattice (see MARGIN); the velocities move a collider by up to a third
# of a cell per step and the angular velocities turn it by up to 0.1 rad over the run.
EFFECT_SCENES = {
    "damping": (8.0, []),
    "plane-slip-friction": (0.0, [dict(shape="plane", point=[0.4, 0.3711, 0.5], normal=[0.3, 1.0, -0.2],
                                       velocity=[0.5, 3.0, 0.0], angular_velocity=[0.0, 0.0, 20.0],
                                       surface="slip", friction=0.5)]),
    "plane-sticky": (0.0, [dict(shape="plane", point=[0.5, 0.4423, 0.5], normal=[-0.2, 1.0, 0.1],
                                velocity=[0.0, -2.0, 1.0], angular_velocity=[10.0, 0.0, 5.0],
                                surface="sticky")]),
    # With friction: a sphere's spin is tangential to it, so frictionless slip ignores it.
    "sphere-slip-friction": (0.0, [dict(shape="sphere", center=[0.4731, 0.5117, 0.4923], radius=0.1533,
                                        velocity=[-2.0, 1.0, 3.0], angular_velocity=[0.0, 15.0, 0.0],
                                        surface="slip", friction=0.3)]),
    "sphere-sticky": (0.0, [dict(shape="sphere", center=[0.5213, 0.4417, 0.4589], radius=0.1271,
                                 velocity=[1.0, -2.0, 0.5], angular_velocity=[10.0, 0.0, -5.0],
                                 surface="sticky")]),
    "box-slip-friction": (0.0, [dict(shape="box", center=[0.4613, 0.4771, 0.5137], half=[0.1213, 0.0817, 0.1419],
                                     velocity=[1.0, 2.0, -1.5], angular_velocity=[5.0, 20.0, -10.0],
                                     surface="slip", friction=0.3)]),
    # Frictionless: the turning box's normals still move the normal it removes.
    "box-slip": (0.0, [dict(shape="box", center=[0.4419, 0.5213, 0.4837], half=[0.1417, 0.1119, 0.0913],
                            velocity=[-1.5, 0.0, 2.0], angular_velocity=[15.0, -5.0, 10.0], surface="slip")]),
    "box-sticky": (0.0, [dict(shape="box", center=[0.5311, 0.4419, 0.4717], half=[0.0913, 0.1317, 0.0719],
                              velocity=[-1.0, 0.5, 2.0], angular_velocity=[0.0, -10.0, 25.0],
                              surface="sticky")]),
    # A sticky sphere first, then a slip plane with friction through it: nodes in both end
    # with the plane's rule applied to the sphere's velocity; damping before both.
    "overlap-damping": (5.0, [dict(shape="sphere", center=[0.4517, 0.3913, 0.5219], radius=0.1117,
                                   velocity=[0.0, 1.5, 0.0], angular_velocity=[0.0, 0.0, 12.0], surface="sticky"),
                              dict(shape="plane", point=[0.5, 0.4123, 0.5], normal=[0.1, 1.0, 0.3],
                                   velocity=[0.0, 1.0, 0.0], angular_velocity=[8.0, 0.0, 0.0],
                                   surface="slip", friction=0.4)]),
    # A slip plane through the band of the domain's lower y face, the boundary sticky there
    # (EFFECT_BOUNDARY): the boundary, applied last, zeroes what the plane left.
    "floor-sticky-boundary": (0.0, [dict(shape="plane", point=[0.5, 0.1617, 0.5], normal=[0.1, 1.0, 0.05],
                                         velocity=[0.0, 0.5, 0.0], angular_velocity=[0.0, 3.0, 0.0],
                                         surface="slip")]),
}
EFFECT_BOUNDARY = {"floor-sticky-boundary": "sticky"}  # the others: slip


def colliders_of(keys):
    out = []
    for c in keys:
        c = dict(c)
        if c["shape"] == "plane":
            c["center"] = c.pop("point")
        out.append(ref.Collider(**c))
    return out


def collider_margin(colliders, mass, dx, t):
    """The least distance, in dx, of a node with mass from any collider's surface at t, and
    (boxes) from the switch of the normal's axis (two axes equally near) or of its sign."""
    worst = math.inf
    for i, m in mass.items():
        if m <= 0:
            continue
        x = np.array(i, dtype=float) * dx
        for col in colliders:
            worst = min(worst, abs(col.signed_distance(x, t)) / dx)
            if col.shape == "box" and col.inside(x, t):
                c, R = col.pose(t)
                d = R.T @ (x - c)
                gaps = np.sort(col.half - np.abs(d))
                k = int(np.argmin(col.half - np.abs(d)))
                worst = min(worst, (gaps[1] - gaps[0]) / dx, abs(d[k]) / dx)
    return worst


def check_effect_scene(scene_name, variant, cols, masses, problems):
    """The scene is well posed (no node with mass within MARGIN of a surface at any step)
    and exercises what it is for: every collider acts on nodes, a slip one on nodes
    approaching it and on nodes leaving it, one with friction both stops and slows. Prints
    what the reference counted (for the MLS reference only, once per scene)."""
    where = f"effect scene {scene_name} ({variant['scheme']}, order {variant['order']})"
    margin = min(collider_margin(cols, m, EFFECT_DX, s * EFFECT_DT) for s, m in enumerate(masses))
    if margin < MARGIN:
        problems.append(f"{where}: a node with mass lies {margin:.2e} dx from a collider's surface or a box's "
                        f"normal switch (< {MARGIN} dx): move the collider")
    for k, col in enumerate(cols):
        c = col.counts
        need = ["sticky"] if col.surface == "sticky" else ["approaching", "leaving"]
        if col.friction > 0:
            need += ["stopped", "sliding"]
        lacking = [n for n in need if c[n] == 0]
        if lacking:
            problems.append(f"{where}: collider {k + 1} ({col.shape}, {col.surface}) has no node "
                            f"{' or '.join(lacking)} over the run: {c}")
    if variant["scheme"] == "mls" and variant["order"] == 2:
        counts = "; ".join(f"{col.shape} {col.surface}: " + ", ".join(f"{n} {v}" for n, v in col.counts.items() if v)
                           for col in cols)
        print(f"info {scene_name}: least node distance to a surface {margin:.1e} dx; nodes per branch over "
              f"{EFFECT_STEPS} steps: {counts}")


# ---- files ---------------------------------------------------------------------------------

def write_csv(path, rows, with_jp=False):
    columns = ref.COLUMNS + ([ref.JP] if with_jp else [])
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: repr(float(r[k])) for k in columns})


def read_csv(path):
    with open(path) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def toml_value(v):
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(repr(float(a)) for a in v) + "]"
    return repr(float(v))


def write_scene(path, dx, dt, steps, model="linear", model_keys=None, damping=0.0, colliders=(), boundary="slip"):
    lines = ["[grid]", f"dx = {dx!r}", "[time]", f"dt = {dt!r}", f"steps = {steps}", "[material]",
             f'model = "{model}"', f"E = {E!r}", f"nu = {NU!r}"]
    lines += [f"{k} = {v!r}" for k, v in (model_keys or {}).items()]
    lines += ["[effects]",
             f"gravity = {toml_value(GRAVITY)}", f'boundary = "{boundary}"']
    if damping:
        lines.append(f"damping = {damping!r}")
    for c in colliders:
        lines.append("[[collider]]")
        lines += [f"{k} = {toml_value(v)}" for k, v in c.items()]
    lines += ["[particles]", 'file = "particles.csv"', ""]
    with open(path, "w") as f:
        f.write("\n".join(lines))


def deviation(a, b, groups):
    worst = 0.0
    for cols in groups.values():
        diff = max(abs(ra[c] - rb[c]) for ra, rb in zip(a, b) for c in cols)
        scale = max(max(abs(rb[c]) for rb in b for c in cols), 1e-12)
        worst = max(worst, diff / scale)
    return worst


# ---- variants ------------------------------------------------------------------------------

# Variants this processor cannot run (their instruction set, bench's available column) are
# left out and reported: one line naming them, exit 77 (tests/skips.py) if all else passed.


CSV_HEADER = "name,scheme,order,impl,layout,precision,isa,threading,available,summary"


def variants(bench):
    """One dict per variant (name, scheme, order, precision, available, layout, isa): from
    `bench --list --csv` where bench has it, else from the `bench --list` table (whose
    variants are all quadratic, layout and isa unknown)."""
    r = subprocess.run([bench, "--list", "--csv"], capture_output=True, text=True)
    lines = r.stdout.splitlines()
    if r.returncode == 0 and lines and lines[0].strip() == CSV_HEADER:
        return [dict(name=row["name"].strip(), scheme=row["scheme"].strip(), order=int(row["order"]),
                     precision=row["precision"].strip(), available=row["available"].strip() == "yes",
                     layout=row["layout"].strip(), isa=row["isa"].strip())
                for row in csv.DictReader(lines) if row["name"].strip()]
    table = subprocess.run([bench, "--list"], capture_output=True, text=True, check=True).stdout.splitlines()
    col = {name: k for k, name in enumerate(table[0].split())}  # the summary, last, has spaces
    out = []
    for line in table[1:]:
        f = line.split()
        if f:
            order = int(f[col["order"]]) if "order" in col else 2
            out.append(dict(name=f[col["name"]], scheme=f[col["scheme"]], order=order, precision=f[col["prec"]],
                            available=f[col["available"]] == "yes", layout=None, isa=None))
    return out


def effect_variants(vs):
    """EFFECT_VARIANTS and the first variant of each (layout, precision, isa), in list order."""
    chosen, seen = [], set()
    for v in vs:
        key = (v["layout"], v["precision"], v["isa"])
        if v["name"] in EFFECT_VARIANTS or key not in seen:
            chosen.append(v)
        seen.add(key)
    missing = sorted(set(EFFECT_VARIANTS) - {v["name"] for v in vs})
    return chosen, missing


# ---- running -------------------------------------------------------------------------------

class Case:
    """One simulate run (a scene, a variant, steps) and what its frames are compared with."""

    def __init__(self, part, label, folder, variant, steps, compare_steps, reference, tol, groups):
        self.part, self.label, self.folder, self.variant = part, label, folder, variant
        self.steps, self.compare_steps, self.reference, self.tol, self.groups = steps, compare_steps, reference, tol, groups
        self.frames = os.path.join(folder, f"frames-{variant['name']}")

    def run(self, simulate):
        os.makedirs(self.frames, exist_ok=True)
        return subprocess.run([simulate, os.path.join(self.folder, "scene.toml"), f"--variant={self.variant['name']}",
                               f"--steps={self.steps}", "--every=1", f"--frames={self.frames}", "--quiet"],
                              capture_output=True, text=True)


def reference_run(rows, scheme, order, dx, dt, steps, model="linear", model_keys=None, damping=0.0, colliders=(),
                  boundary="slip"):
    """The reference's particles (as rows) after each step 1..steps, and each step's grid mass."""
    ps = [ref.from_row(r) for r in rows]
    out, masses = [], []
    for s in range(steps):
        mass, _ = ref.step(ps, scheme, dx, dt, E, NU, GRAVITY, boundary, [0, 0, 0], [1, 1, 1], order=order,
                           model=model, model_keys=model_keys, damping=damping, colliders=colliders, t=s * dt)
        out.append([ref.to_row(p) for p in ps])
        masses.append(mass)
    return out, masses


def float_tolerance(variant, special=False):
    if variant["precision"] == "f64":
        return 1e-9
    # Float APIC + gradN and PIC share the gradN jump at cell centres (see the top);
    # quadratic only: cubic weights are C^2 and the far node's term vanishes.
    if special and variant["scheme"] in ("apic", "pic") and variant["order"] == 2:
        return 5e-2
    return 1e-4


def check_plastic_kinds(model, keys, rows, failures):
    """The reference's projection of the input F: 'inside' particles keep F and jp,
    'outside' and 'other' (snow's compressed, sand's expanding) ones change ('crossing'
    ones may do either). Returns the line that says how many of each did what."""
    material = ref.Material(model, E, NU, **keys)
    counts = {}
    for k, row in enumerate(rows):
        kind = KINDS[k % 4]
        p = ref.from_row(row)
        F, jp = material.project(p.F, p.jp)
        changed = F != p.F or jp != p.jp
        counts.setdefault(kind, [0, 0])[changed] += 1
    bad = [kind for kind in ("inside",) if counts[kind][1]] + [k for k in ("outside", "other") if counts[k][0]]
    if bad:
        failures.append(f"{model}: the particle kinds {bad} do not do what set_plastic_state says: {counts}")
    return ", ".join(f"{kind} {c[1]}/{c[0] + c[1]} projected" for kind, c in counts.items())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--simulate", required=True)
    ap.add_argument("--bench", default=None)
    ap.add_argument("--part", choices=("all", "linear", "materials", "effects"), default="all",
                    help="run one part only (for debugging)")
    args = ap.parse_args()
    bench = args.bench or os.path.join(os.path.dirname(args.simulate), "bench")
    all_variants = variants(bench)
    runnable, untested = [], []  # untested: (name, isa) of those this processor cannot run
    for v in all_variants:
        if v["scheme"] not in ref.SCHEMES or v["order"] not in ref.ORDERS:
            print(f"skip {v['name']}: mpm_reference.py has no scheme {v['scheme']!r} of kernel order {v['order']}")
        elif not v["available"] or pretended_unavailable(v["name"], v["isa"]):
            pretended = f" (pretended: {PRETEND})" if v["available"] else ""
            print(f"skip {v['name']}: not available on this processor{pretended}")
            untested.append((v["name"], v["isa"]))
        else:
            runnable.append(v)
    if os.environ.get("MPM_SANITIZE") == "1":
        # Under the sanitizers (tests/CMakeLists.txt sets it) every part runs on part 3's
        # variants, one or more of each (layout, precision, isa): what this test adds there is
        # simulate's code paths, which those share with the others; the release suite runs
        # every variant. Measured on the Zen 3: 74 s under the sanitizers with all of them.
        runnable = effect_variants(runnable)[0]
        print("MPM_SANITIZE=1: variants " + ", ".join(v["name"] for v in runnable))
    with_jp = dict(GROUPS, jp=[ref.JP])
    failures, problems = [], []
    with tempfile.TemporaryDirectory() as tmp:
        cases, refs = [], {}  # refs: key -> a function that computes the reference frames

        def add_reference(key, fn):
            if key not in refs:
                refs[key] = fn

        # 1. linear, the two sets of docs/design.md §2
        if args.part in ("all", "linear"):
            for set_name, dx, rows in (("random", 0.05, random_particles(120, 0.05, seed=2024)),
                                       ("special", 0.008, special_particles(0.008, seed=8))):
                folder = os.path.join(tmp, f"linear-{set_name}")
                os.makedirs(folder)
                write_csv(os.path.join(folder, "particles.csv"), rows)
                write_scene(os.path.join(folder, "scene.toml"), dx, DT_LINEAR, 5)
                for v in runnable:
                    key = ("linear", set_name, v["scheme"], v["order"])
                    add_reference(key, lambda rows=rows, dx=dx, v=v: reference_run(rows, v["scheme"], v["order"], dx,
                                                                                  DT_LINEAR, 5)[0])
                    cases.append(Case("linear", set_name, folder, v, 5, (1, 5), key,
                                      float_tolerance(v, special=set_name == "special"), GROUPS))

        # 2. materials: every variant x every model with its default keys; the plastic
        # models with other keys on the effect variants (the keys reach the physics)
        if args.part in ("all", "materials"):
            subset = effect_variants(runnable)[0]
            material_cases = [(model, model, {}, runnable) for model in ref.MODELS]
            material_cases += [("snow-keys", "snow", NON_DEFAULT_KEYS["snow"], subset),
                               ("sand-keys", "sand", NON_DEFAULT_KEYS["sand"], subset)]
            for mi, (label, model, keys, chosen) in enumerate(material_cases):
                rows = material_particles(model, keys, 240, MATERIAL_DX, seed=900 + mi)
                folder = os.path.join(tmp, f"material-{label}")
                os.makedirs(folder)
                jp_in = model == "snow"  # sand's particles leave the column out: the default 1
                write_csv(os.path.join(folder, "particles.csv"), rows, with_jp=jp_in)
                write_scene(os.path.join(folder, "scene.toml"), MATERIAL_DX, MATERIAL_DT, MATERIAL_STEPS, model=model,
                            model_keys=keys)
                if model in ref.PLASTIC:
                    print(f"info {label}: particle kinds in the reference's projection of the input F: "
                          f"{check_plastic_kinds(model, keys, rows, problems)}")
                for v in chosen:
                    key = ("material", label, v["scheme"], v["order"])
                    add_reference(key, lambda rows=rows, v=v, model=model, keys=keys: reference_run(
                        rows, v["scheme"], v["order"], MATERIAL_DX, MATERIAL_DT, MATERIAL_STEPS, model=model,
                        model_keys=keys)[0])
                    cases.append(Case("material", label, folder, v, MATERIAL_STEPS, tuple(range(1, MATERIAL_STEPS + 1)),
                                      key, float_tolerance(v), with_jp if model in ref.PLASTIC else GROUPS))

        # 3. effects: damping and colliders on a few variants of each layout
        if args.part in ("all", "effects"):
            chosen, missing = effect_variants(runnable)
            for name in missing:
                print(f"note: effect variant {name} is not in the list (or not runnable here)")
            rows = effect_particles(300, EFFECT_DX, seed=77)
            for scene_name, (damping, keys) in EFFECT_SCENES.items():
                boundary = EFFECT_BOUNDARY.get(scene_name, "slip")
                folder = os.path.join(tmp, f"effect-{scene_name}")
                os.makedirs(folder)
                write_csv(os.path.join(folder, "particles.csv"), rows)
                write_scene(os.path.join(folder, "scene.toml"), EFFECT_DX, EFFECT_DT, EFFECT_STEPS, damping=damping,
                            colliders=keys, boundary=boundary)
                for v in chosen:
                    key = ("effect", scene_name, v["scheme"], v["order"])

                    def compute(v=v, damping=damping, keys=keys, scene_name=scene_name, boundary=boundary):
                        cols = colliders_of(keys)  # its own, for its own branch counts
                        frames, masses = reference_run(rows, v["scheme"], v["order"], EFFECT_DX, EFFECT_DT,
                                                       EFFECT_STEPS, damping=damping, colliders=cols, boundary=boundary)
                        if cols:
                            check_effect_scene(scene_name, v, cols, masses, problems)
                        return frames
                    add_reference(key, compute)
                    cases.append(Case("effect", scene_name, folder, v, EFFECT_STEPS, tuple(range(1, EFFECT_STEPS + 1)),
                                      key, float_tolerance(v), GROUPS))

        # simulate two at a time; the references meanwhile, here
        with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
            futures = [pool.submit(c.run, args.simulate) for c in cases]
            expected = {key: fn() for key, fn in refs.items()}
            results = [f.result() for f in futures]

        skipped_models = set()
        for case, r in zip(cases, results):
            name = case.variant["name"]
            what = f"{case.part:<8} {case.label:<21} {name:<22}"
            if r.returncode != 0:
                if "is not in this build" in r.stderr and case.part == "material":
                    if case.label not in skipped_models:
                        print(f"skip material {case.label}: {r.stderr.strip()}")
                    skipped_models.add(case.label)
                    continue
                failures.append(f"{what}: exit {r.returncode}: {r.stderr.strip()}")
                print(f"FAIL {what}: exit {r.returncode}: {r.stderr.strip()}")
                continue
            frames = expected[case.reference]
            for s in case.compare_steps:
                out = read_csv(os.path.join(case.frames, f"frame_{s:06d}.csv"))
                dev = deviation(out, frames[s - 1], case.groups)
                ok = dev <= case.tol
                if not ok:
                    failures.append(f"{what} step {s}: {dev:.2e} > {case.tol:.0e}")
                print(f"{'ok  ' if ok else 'FAIL'} {what} step {s}: max rel. deviation {dev:.2e} "
                      f"(tolerance {case.tol:.0e})")
    for p in problems:
        print(f"FAIL (test set-up) {p}")
    n = sum(len(c.compare_steps) for c in cases)
    print(f"{len(cases)} simulate runs, {n} comparisons: {len(failures)} failed; {len(problems)} set-up problems")
    if untested:
        print(skipped_line(untested))
    return exit_code(not (failures or problems), untested)


if __name__ == "__main__":
    sys.exit(main())
