#!/usr/bin/env python3
"""A peer in the same table: the benchmark's MLS-MPM step written as an idiomatic Taichi
program, run on Taichi's CPU backend (LLVM JIT), timed like bench and written as rows of
bench's CSV, marked as a peer (impl "peer", variant "taichi-mls", threading "taichi").

    scripts/peer_taichi.py [--threads=1,all] [--cells=100] [--csv=results/peer-taichi.csv]
    scripts/peer_taichi.py --scene=FILE.toml [--threads=1] [--repetitions=7] [--csv=FILE]

Normally run through scripts/peer_taichi.sh, which makes a virtual environment with Taichi
from PyPI; nothing in the build or the tests needs Taichi.

The physics is docs/design.md §2 (quadratic B-splines, the pinned linear elasticity, the fused MLS
P2G Q_p = -dt V_p M_p^-1 tau_p + m_p C_p with M_p^-1 = 4 inv_dx^2, the grid update
v_i = (mv)_i / m_i + dt g for m_i > 0, the G2P of v_p, C_p, F_p = (I + dt C_p) F_p, x_p +=
dt v_p) and the setup is docs/design.md §3 as bench builds it (mpm::benchmark_params and
mpm::benchmark_lattice: dx = 1/125, dt = 1e-2, E = 100, nu = 0.3, gravity (0, -9.8, 0), no
boundary, density 400, 2 x 2 x 2 particles per cell at the sub-cell centres of cells
13 .. 13 + cells, in make_lattice's order, v = 0, C = 0, F = I, float32; the grid is the
same padded box of (cells + 26 + 4)^3 nodes, node i at i dx, indices from -2).

The Taichi program is written as a Taichi user writes it (after Taichi's own mpm3d
example): particle fields x, v, C, F (ti.Vector/ti.Matrix fields, SoA layout), a dense
grid of a momentum/velocity vector field and a mass field, struct-for loops over the
particles whose `+=` into the grid Taichi turns into atomic adds, a ti.static-unrolled
3 x 3 x 3 stencil.

What is timed (ti.sync() before and after each phase, time.perf_counter): p2g = clearing
the grid and the scatter (our variants zero their grid in P2G too), grid = the grid update,
g2p = the gather, F update and advection; step = their sum. One warm-up step (it also
compiles the kernels) is not timed; then --repetitions repetitions of K steps each (K from
the warm-up step: enough for --min-time of work, at most 10), the value of a repetition
being the mean over its steps; the CSV has the median, min and max over the repetitions.
As in bench, the particle state is reset (untimed) every 10 steps.

Correctness first: before timing, one step on a small problem (a 6^3-cell lattice, 1728
particles, velocities, C and F randomized) is compared with our double-precision `ref-mls`
(build/release/bench/simulate --variant=ref-mls, from the same float32 start; without that
binary, with tests/mpm_reference.py, the independent numpy reference); the error measure is
bench's (per group x, v, C, F: max |a - ref| / max |ref|) and its maximum goes to
verify_max_rel_error. Above 1e-4 (the float variants' tolerance) nothing is timed (exit 1).

With --scene=FILE (scripts/materials.py's scenes: a particle file, one of the six material
models, gravity, a slip, sticky or no boundary) the peer runs that scene instead: the same
program with per-particle mass and volume, the model's Kirchhoff stress (ti.polar_decompose
for corotated and snow, ti.svd for sand, as Taichi's own examples write them), the fluid's
and the plastic models' projection after the F update (jp for snow and sand) and the
boundary in the grid update (docs/design.md §2 and §9). It is first checked for one step
against ref-mls (simulate) on the 6^3-cell problem above, at the scene's dx, dt, model and
boundary, in a domain just around the particles so that the boundary acts, with random jp
for the plastic models; then each sample is a 10-step reset cycle from the file's state, as
`bench --scene` times it. Any key the peer does not run is an error naming the valid ones.

Each thread count runs in a fresh process (`--worker`), since ti.init's cpu_max_num_threads
holds for the whole process; the rows of all thread counts go to one CSV, written
atomically (a temporary file, then a rename).
"""
import argparse
import copy
import csv
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import bench_csv  # noqa: E402  (the median's interval, as bench computes it)

# bench's CSV header (bench/bench.cpp, write_csv), in its order.
HEADER = ("variant,scheme,order,impl,layout,precision,isa,threading,phase,arrangement,cells,particles,grid_nodes,threads,"
          "repetitions,ns_per_particle_median,ns_per_particle_min,ns_per_particle_max,particles_per_second_median,"
          "verify_max_rel_error,useful_flops_per_particle,gflops_median,peak_gflops,peak_source,fpu_utilization,bandwidth_gbs,"
          "hw_flops_per_particle,hw_flops_note,state_bytes,peak_rss_bytes,cpu,compiler,flags,git_revision,date,"
          "scene,model,effects,dispatch,grid_plain_tile_fraction,grid_edge_tile_fraction,newton_per_step,cg_per_step,"
          "samples,ci_low,ci_high,ci_coverage").split(",")
PHASES = ("p2g", "grid", "g2p", "step")
TOLERANCE = 1e-4  # tolerance_for(Precision::f32), kernels/src/harness/verify.cpp
RESET_STEPS = 10   # bench --setup=falling resets every 10 steps

# The benchmark scene (kernels/src/harness/scene.cpp: benchmark_params, benchmark_lattice).
DX = 1.0 / 125.0
DT = 1e-2
E, NU = 100.0, 0.3
GRAVITY = (0.0, -9.8, 0.0)
DENSITY = 400.0
CELL_LO = 13
PER_AXIS = 2
PADDING = 2  # kGridPadding


class PeerError(Exception):
    pass


# ---- the scene ---------------------------------------------------------------------------

def lattice_positions(cells, np):
    """make_lattice's positions (lattice arrangement), in its order (x outer, z inner), as
    float64 of shape (n, 3)."""
    count = cells * PER_AXIS
    sub = DX / PER_AXIS
    axis = CELL_LO * DX + (np.arange(count, dtype=np.float64) + 0.5) * sub
    gx, gy, gz = np.meshgrid(axis, axis, axis, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)


def particle_mass_volume():
    volume = DX ** 3 / PER_AXIS ** 3
    return DENSITY * volume, volume


def grid_nodes_per_axis(cells):
    # benchmark_params: the domain [0, (cells + 25) dx]^3, nodes 0 .. cells + 25, plus padding.
    return cells + 25 + 1 + 2 * PADDING


# ---- the Taichi program ------------------------------------------------------------------

def timed_phases(ti, sim):
    """One step of either program, each phase timed between ti.sync()s: seconds for p2g
    (clearing the grid and the scatter), grid and g2p."""
    ti.sync()
    t0 = time.perf_counter()
    sim.clear_grid()
    sim.p2g()
    ti.sync()
    t1 = time.perf_counter()
    sim.grid_update()
    ti.sync()
    t2 = time.perf_counter()
    sim.g2p()
    ti.sync()
    t3 = time.perf_counter()
    return t1 - t0, t2 - t1, t3 - t2


def make_program(ti, n_particles, n_grid):
    """The MLS-MPM step as a Taichi user writes it (after Taichi's mpm3d example)."""
    dx, inv_dx, dt = DX, 1.0 / DX, DT
    p_mass, p_vol = particle_mass_volume()
    mu = E / (2 * (1 + NU))
    lam = E * NU / ((1 + NU) * (1 - 2 * NU))
    m_inv = 4 * inv_dx * inv_dx  # M_p^-1 for quadratic B-splines
    gravity = ti.Vector(list(GRAVITY))

    @ti.data_oriented
    class MLSMPM:
        def __init__(self):
            soa = ti.Layout.SOA
            self.x = ti.Vector.field(3, ti.f32, shape=n_particles, layout=soa)
            self.v = ti.Vector.field(3, ti.f32, shape=n_particles, layout=soa)
            self.C = ti.Matrix.field(3, 3, ti.f32, shape=n_particles, layout=soa)
            self.F = ti.Matrix.field(3, 3, ti.f32, shape=n_particles, layout=soa)
            shape, offset = (n_grid,) * 3, (-PADDING,) * 3
            self.grid_v = ti.Vector.field(3, ti.f32, shape=shape, offset=offset)  # momentum, then velocity
            self.grid_m = ti.field(ti.f32, shape=shape, offset=offset)

        def state_bytes(self):
            return 4 * (24 * n_particles + 4 * n_grid ** 3)

        @ti.kernel
        def clear_grid(self):
            for I in ti.grouped(self.grid_m):
                self.grid_v[I] = ti.Vector.zero(ti.f32, 3)
                self.grid_m[I] = 0.0

        @ti.kernel
        def p2g(self):
            for p in self.x:
                Xp = self.x[p] * inv_dx
                base = ti.floor(Xp - 0.5).cast(ti.i32)
                fx = Xp - base
                w = [0.5 * (1.5 - fx) ** 2, 0.75 - (fx - 1.0) ** 2, 0.5 * (fx - 0.5) ** 2]
                F = self.F[p]
                I3 = ti.Matrix.identity(ti.f32, 3)
                P = mu * (F + F.transpose() - 2.0 * I3) + lam * (F.trace() - 3.0) * I3  # linear elasticity
                tau = P @ F.transpose()                                                 # Kirchkoff stress
                affine = -dt * p_vol * m_inv * tau + p_mass * self.C[p]                 # Q_p
                mv = p_mass * self.v[p]
                for offset in ti.static(ti.grouped(ti.ndrange(3, 3, 3))):
                    dpos = (offset - fx) * dx
                    weight = w[offset[0]][0] * w[offset[1]][1] * w[offset[2]][2]
                    self.grid_v[base + offset] += weight * (mv + affine @ dpos)
                    self.grid_m[base + offset] += weight * p_mass

        @ti.kernel
        def grid_update(self):
            for I in ti.grouped(self.grid_m):
                m = self.grid_m[I]
                if m > 0:
                    self.grid_v[I] = self.grid_v[I] / m + dt * gravity
                else:
                    self.grid_v[I] = ti.Vector.zero(ti.f32, 3)

        @ti.kernel
        def g2p(self):
            for p in self.x:
                Xp = self.x[p] * inv_dx
                base = ti.floor(Xp - 0.5).cast(ti.i32)
                fx = Xp - base
                w = [0.5 * (1.5 - fx) ** 2, 0.75 - (fx - 1.0) ** 2, 0.5 * (fx - 0.5) ** 2]
                new_v = ti.Vector.zero(ti.f32, 3)
                new_C = ti.Matrix.zero(ti.f32, 3, 3)
                for offset in ti.static(ti.grouped(ti.ndrange(3, 3, 3))):
                    dpos = (offset - fx) * dx
                    weight = w[offset[0]][0] * w[offset[1]][1] * w[offset[2]][2]
                    g_v = self.grid_v[base + offset]
                    new_v += weight * g_v
                    new_C += m_inv * weight * g_v.outer_product(dpos)
                self.v[p] = new_v
                self.C[p] = new_C
                self.F[p] = (ti.Matrix.identity(ti.f32, 3) + dt * new_C) @ self.F[p]
                self.x[p] += dt * new_v

        def load(self, x, v, C, F):
            self.x.from_numpy(x)
            self.v.from_numpy(v)
            self.C.from_numpy(C)
            self.F.from_numpy(F)

        def timed_step(self):
            return timed_phases(ti, self)

    return MLSMPM()


# ---- correctness: one step against ref-mls -----------------------------------------------

COLUMNS = ("x,y,z,vx,vy,vz,c00,c01,c02,c10,c11,c12,c20,c21,c22,"
           "f00,f01,f02,f10,f11,f12,f20,f21,f22,mass,volume").split(",")


def verification_state(np, seed=1):
    """A 6^3-cell benchmark lattice (1728 particles) with v in +-0.05, C in +-1, F = I +-
    0.05 (the ranges of mpm::verification_problem), rounded to float32."""
    rng = np.random.default_rng(seed)
    x = lattice_positions(6, np).astype(np.float32)
    n = len(x)
    v = rng.uniform(-0.05, 0.05, (n, 3)).astype(np.float32)
    C = rng.uniform(-1.0, 1.0, (n, 3, 3)).astype(np.float32)
    F = (np.eye(3) + rng.uniform(-0.05, 0.05, (n, 3, 3))).astype(np.float32)
    return x, v, C, F


def ref_mls_step(simulate, scene_text, np, x, v, C, F, mass, volume, jp=None):
    """One ref-mls step with bench's simulate of scene_text (whose particle file is
    "in.csv"), from the given start (float32 values, in double): x, v, C, F (and jp) after it."""
    with tempfile.TemporaryDirectory() as d:
        pin, pout, scene = (os.path.join(d, f) for f in ("in.csv", "out.csv", "scene.toml"))
        with open(pin, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(COLUMNS + (["jp"] if jp is not None else []))
            for p in range(len(x)):
                w.writerow([repr(float(a)) for a in (*x[p], *v[p], *C[p].ravel(), *F[p].ravel(), mass[p], volume[p])]
                           + ([repr(float(jp[p]))] if jp is not None else []))
        with open(scene, "w") as f:
            f.write(scene_text)
        r = subprocess.run([simulate, scene, "--variant=ref-mls", f"--out={pout}", "--quiet"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise PeerError(f"{simulate} failed (exit {r.returncode}): {r.stderr.strip()}")
        with open(pout, newline="") as f:
            rows = list(csv.DictReader(f))
    get = lambda cols: np.array([[float(row[c]) for c in cols] for row in rows])
    out = (get(COLUMNS[0:3]), get(COLUMNS[3:6]), get(COLUMNS[6:15]).reshape(-1, 3, 3), get(COLUMNS[15:24]).reshape(-1, 3, 3))
    return out + ((get(["jp"])[:, 0],) if jp is not None else ())


def reference_simulate(simulate, x, v, C, F, np):
    """One ref-mls step of the benchmark scene from the same start."""
    mass, volume = particle_mass_volume()
    scene = (f"[grid]\ndx = {DX!r}\norigin = [0.0, 0.0, 0.0]\nsize = [1.0, 1.0, 1.0]\n"
             f"[time]\ndt = {DT!r}\nsteps = 1\n"
             f"[material]\nmodel = \"linear\"\nE = {E!r}\nnu = {NU!r}\ndensity = {DENSITY!r}\n"
             f"[effects]\ngravity = [{', '.join(repr(g) for g in GRAVITY)}]\nboundary = \"none\"\n"
             f"[particles]\nfile = \"in.csv\"\n")
    n = len(x)
    return ref_mls_step(simulate, scene, np, x, v, C, F, [mass] * n, [volume] * n)


def reference_python(x, v, C, F, np):
    """One MLS step of tests/mpm_reference.py (independent, pure Python doubles)."""
    sys.path.insert(0, os.path.join(ROOT, "tests"))
    import mpm_reference as ref
    mass, volume = particle_mass_volume()
    ps = []
    for p in range(len(x)):
        row = dict(zip(COLUMNS, [float(a) for a in (*x[p], *v[p], *C[p].ravel(), *F[p].ravel())] + [mass, volume]))
        ps.append(ref.from_row(row))
    ref.step(ps, "mls", DX, DT, E, NU, list(GRAVITY), "none", [0.0] * 3, [1.0] * 3)
    return (np.array([p.x for p in ps]), np.array([p.v for p in ps]), np.array([p.C for p in ps]),
            np.array([p.F for p in ps]))


def deviation(mine, ref, np, names=("x", "v", "C", "F")):
    """bench's measure (kernels/src/harness/compare.cpp): per group, max |a - r| / max |r|."""
    out = {}
    for name, a, r in zip(names, mine, ref):
        d = np.abs(np.asarray(a, np.float64).reshape(r.shape) - r)
        out[name] = math.inf if np.isnan(d).any() else float(d.max() / max(1e-12, float(np.abs(r).max())))
    return out


def verify(ti, np, reference):
    x, v, C, F = verification_state(np)
    sim = make_program(ti, len(x), grid_nodes_per_axis(100))
    sim.load(x, v, C, F)
    sim.timed_step()
    mine = (sim.x.to_numpy(), sim.v.to_numpy(), sim.C.to_numpy(), sim.F.to_numpy())
    simulate = os.path.join(ROOT, "build", "release", "bench", "simulate")
    if reference == "auto":
        reference = "ref-mls" if os.access(simulate, os.X_OK) else "python"
    if reference == "ref-mls":
        if not os.access(simulate, os.X_OK):
            raise PeerError(f"--reference=ref-mls needs {simulate} (build it: cmake --build --preset release)")
        ref = reference_simulate(simulate, x, v, C, F, np)
        name = "ref-mls (build/release/bench/simulate)"
    else:
        ref = reference_python(x, v, C, F, np)
        name = "tests/mpm_reference.py"
    return deviation(mine, ref, np), name, len(x)


# ---- a scene file: the material models (scripts/materials.py's scenes) ------------------

# The scene keys the peer runs (docs/design.md §11's format); any other key is refused.
SCENE_KEYS = {"grid": {"dx", "origin", "size"}, "time": {"dt", "steps"},
              "material": {"model", "E", "nu", "density", "theta_c", "theta_s", "hardening", "friction_angle"},
              "effects": {"gravity", "boundary"}, "particles": {"file"}}
MODEL_KEYS = {"snow": {"theta_c", "theta_s", "hardening"}, "sand": {"friction_angle"}}
MODELS = ("linear", "corotated", "neohookean", "fluid", "snow", "sand")
BOUNDARY_CELLS = 3      # kBoundaryCells: the band of nodes a boundary acts on
STRAIN_FLOOR = 1e-6     # kStrainFloor: J and sigma below it count as it (materials.hpp)
EXP_CAP = 80.0          # kExpCap
FLT_MIN = 1.17549435e-38


class Scene:
    """What the peer needs of a scene file, checked: the grid, dt, the model and its keys,
    gravity, the boundary and the particle file."""

    def __init__(self, path):
        import tomllib
        self.path = os.path.abspath(path)
        try:
            with open(path, "rb") as f:
                doc = tomllib.load(f)
        except OSError as e:
            raise PeerError(f"--scene: cannot read {path}: {e.strerror}")
        except tomllib.TOMLDecodeError as e:
            raise PeerError(f"--scene: {path}: {e}")
        for table, keys in doc.items():
            if table not in SCENE_KEYS:
                raise PeerError(f"{path}: table [{table}] is not run by the peer (it runs: "
                                f"{', '.join('[' + t + ']' for t in SCENE_KEYS)})")
            for k in keys:
                if k not in SCENE_KEYS[table]:
                    raise PeerError(f"{path}: key '{k}' in [{table}] is not run by the peer (valid there: "
                                    f"{', '.join(sorted(SCENE_KEYS[table]))})")
        g, t, m = doc.get("grid", {}), doc.get("time", {}), doc.get("material", {})
        e, parts = doc.get("effects", {}), doc.get("particles", {})
        try:
            self.dx = float(g["dx"])
            self.size = [float(a) for a in g["size"]]
            self.dt = float(t["dt"])
            self.E, self.nu = float(m["E"]), float(m["nu"])
            pfile = parts["file"]
        except KeyError as k:
            raise PeerError(f"{path}: the peer needs key {k} (grid.dx, grid.size, time.dt, material.E, "
                            "material.nu, particles.file)")
        self.origin = [float(a) for a in g.get("origin", [0.0, 0.0, 0.0])]
        self.model = m.get("model", "linear")
        if self.model not in MODELS:
            raise PeerError(f"{path}: material.model '{self.model}' is not one the peer runs (valid: {', '.join(MODELS)})")
        for k in set(m) & set().union(*MODEL_KEYS.values()):
            if k not in MODEL_KEYS.get(self.model, ()):
                raise PeerError(f"{path}: material.{k} is used by model "
                                f"'{next(n for n, ks in MODEL_KEYS.items() if k in ks)}' only")
        self.density = float(m.get("density", 400.0))
        self.theta_c = float(m.get("theta_c", 2.5e-2))
        self.theta_s = float(m.get("theta_s", 7.5e-3))
        self.hardening = float(m.get("hardening", 10.0))
        self.friction_angle = float(m.get("friction_angle", 30.0))
        self.gravity = [float(a) for a in e.get("gravity", [0.0, 0.0, 0.0])]
        self.boundary = e.get("boundary", "none")
        if self.boundary not in ("none", "slip", "sticky"):
            raise PeerError(f"{path}: effects.boundary '{self.boundary}' (valid: slip, sticky, none)")
        self.particles = os.path.join(os.path.dirname(self.path), pfile)

    # docs/design.md §2, "Boundary": the domain's node range (the grid adds kGridPadding)
    @property
    def node_lo(self):
        return [math.floor(o / self.dx) for o in self.origin]

    @property
    def node_hi(self):
        return [math.ceil((o + s) / self.dx) for o, s in zip(self.origin, self.size)]

    def with_domain(self, origin, size):
        """This scene in another domain (the verification problem's)."""
        other = copy.copy(self)
        other.origin, other.size = list(origin), list(size)
        return other

    @property
    def plastic(self):
        return self.model in ("snow", "sand")

    def effects(self):
        parts = (["gravity"] if any(self.gravity) else []) + \
            ([f"boundary:{self.boundary}"] if self.boundary != "none" else [])
        return "+".join(parts) or "none"

    def toml(self, particles, steps=1):
        """This scene as a file for simulate, with another particle file."""
        o, s = self.origin, self.size
        keys = {"E": self.E, "nu": self.nu, "density": self.density}
        if self.model == "snow":
            keys.update(theta_c=self.theta_c, theta_s=self.theta_s, hardening=self.hardening)
        if self.model == "sand":
            keys["friction_angle"] = self.friction_angle
        vec = lambda a: "[" + ", ".join(repr(float(x)) for x in a) + "]"
        return (f"[grid]\ndx = {self.dx!r}\norigin = {vec(o)}\nsize = {vec(s)}\n[time]\ndt = {self.dt!r}\nsteps = {steps}\n"
                f"[material]\nmodel = \"{self.model}\"\n" + "".join(f"{k} = {v!r}\n" for k, v in keys.items()) +
                f"[effects]\ngravity = {vec(self.gravity)}\nboundary = \"{self.boundary}\"\n"
                f"[particles]\nfile = \"{particles}\"\n")


def read_particles(path, np):
    """A particle file (docs/design.md §11: x..f22, mass, volume, optional jp) as float32
    arrays x, v, C, F, mass, volume, jp."""
    try:
        with open(path, newline="") as f:
            header = next(csv.reader(f))
    except (OSError, StopIteration) as e:
        raise PeerError(f"cannot read the particle file {path}: {e}")
    names = [h.strip() for h in header]
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        raise PeerError(f"{path}, line 1: missing column(s) {', '.join(missing)} (needed: {', '.join(COLUMNS)}[, jp])")
    data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.float64, ndmin=2)
    col = lambda c: data[:, names.index(c)]
    stack = lambda cs: np.stack([col(c) for c in cs], axis=1).astype(np.float32)
    n = len(data)
    jp = col("jp").astype(np.float32) if "jp" in names else np.ones(n, np.float32)
    return (stack(COLUMNS[0:3]), stack(COLUMNS[3:6]), stack(COLUMNS[6:15]).reshape(n, 3, 3),
            stack(COLUMNS[15:24]).reshape(n, 3, 3), col("mass").astype(np.float32),
            col("volume").astype(np.float32), jp)


def make_scene_program(ti, sc, n_particles):
    """The MLS-MPM step of a scene, as a Taichi user writes it: per-particle mass and
    volume, the scene's material model (ti.polar_decompose and ti.svd where the model needs
    a rotation or singular values, as in Taichi's own mpm99/mpm3d examples), the plastic
    models' projection after the F update, gravity and the domain boundary."""
    dx, inv_dx, dt = sc.dx, 1.0 / sc.dx, sc.dt
    mu = sc.E / (2 * (1 + sc.nu))
    lam = sc.E * sc.nu / ((1 + sc.nu) * (1 - 2 * sc.nu))
    bulk = sc.E / (3 * (1 - 2 * sc.nu))
    m_inv = 4 * inv_dx * inv_dx
    gravity = ti.Vector(sc.gravity)
    model, boundary, plastic = sc.model, sc.boundary, sc.plastic
    lo, hi = tuple(sc.node_lo), tuple(sc.node_hi)
    lo_c, hi_c = 1.0 - sc.theta_c, 1.0 + sc.theta_s
    xi = sc.hardening
    sin_phi = math.sin(math.radians(sc.friction_angle))
    alpha = math.sqrt(2.0 / 3.0) * 2.0 * sin_phi / (3.0 - sin_phi)
    dp_factor = (1 + sc.nu) / (1 - 2 * sc.nu)
    shape = tuple(h - l + 1 + 2 * PADDING for l, h in zip(lo, hi))
    offset = tuple(l - PADDING for l in lo)

    @ti.data_oriented
    class SceneMPM:
        def __init__(self):
            soa = ti.Layout.SOA
            self.x = ti.Vector.field(3, ti.f32, shape=n_particles, layout=soa)
            self.v = ti.Vector.field(3, ti.f32, shape=n_particles, layout=soa)
            self.C = ti.Matrix.field(3, 3, ti.f32, shape=n_particles, layout=soa)
            self.F = ti.Matrix.field(3, 3, ti.f32, shape=n_particles, layout=soa)
            self.mass = ti.field(ti.f32, shape=n_particles)
            self.vol = ti.field(ti.f32, shape=n_particles)
            self.jp = ti.field(ti.f32, shape=n_particles if plastic else 1)
            self.grid_v = ti.Vector.field(3, ti.f32, shape=shape, offset=offset)
            self.grid_m = ti.field(ti.f32, shape=shape, offset=offset)

        def state_bytes(self):
            return 4 * ((26 + plastic) * n_particles + 4 * shape[0] * shape[1] * shape[2])

        @ti.func
        def kirchhoff(self, F, jp):
            I3 = ti.Matrix.identity(ti.f32, 3)
            J = F.determinant()
            tau = ti.Matrix.zero(ti.f32, 3, 3)
            if ti.static(model == "linear"):
                P = mu * (F + F.transpose() - 2.0 * I3) + lam * (F.trace() - 3.0) * I3
                tau = P @ F.transpose()
            elif ti.static(model == "corotated"):
                R, S = ti.polar_decompose(F)
                tau = 2.0 * mu * (F - R) @ F.transpose() + lam * (J - 1.0) * J * I3
            elif ti.static(model == "neohookean"):
                tau = mu * (F @ F.transpose() - I3) + lam * ti.log(ti.max(J, STRAIN_FLOOR)) * I3
            elif ti.static(model == "fluid"):
                tau = bulk * J * (J - 1.0) * I3
            elif ti.static(model == "snow"):
                h = ti.exp(ti.min(xi * (1.0 - jp), EXP_CAP))
                R, S = ti.polar_decompose(F)
                tau = 2.0 * mu * h * (F - R) @ F.transpose() + lam * h * (J - 1.0) * J * I3
            else:  # sand: StVK on the Hencky strain
                U, sig, V = ti.svd(F)
                eps = ti.Vector([ti.log(ti.max(sig[i, i], STRAIN_FLOOR)) for i in ti.static(range(3))])
                d = 2.0 * mu * eps + lam * eps.sum()
                tau = U @ ti.Matrix([[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]]) @ U.transpose()
            return tau

        @ti.kernel
        def clear_grid(self):
            for I in ti.grouped(self.grid_m):
                self.grid_v[I] = ti.Vector.zero(ti.f32, 3)
                self.grid_m[I] = 0.0

        @ti.kernel
        def p2g(self):
            for p in self.x:
                Xp = self.x[p] * inv_dx
                base = ti.floor(Xp - 0.5).cast(ti.i32)
                fx = Xp - base
                w = [0.5 * (1.5 - fx) ** 2, 0.75 - (fx - 1.0) ** 2, 0.5 * (fx - 0.5) ** 2]
                jp = 1.0
                if ti.static(plastic):
                    jp = self.jp[p]
                m = self.mass[p]
                affine = -dt * self.vol[p] * m_inv * self.kirchhoff(self.F[p], jp) + m * self.C[p]
                mv = m * self.v[p]
                for o in ti.static(ti.grouped(ti.ndrange(3, 3, 3))):
                    dpos = (o - fx) * dx
                    weight = w[o[0]][0] * w[o[1]][1] * w[o[2]][2]
                    self.grid_v[base + o] += weight * (mv + affine @ dpos)
                    self.grid_m[base + o] += weight * m

        @ti.kernel
        def grid_update(self):
            for I in ti.grouped(self.grid_m):
                m = self.grid_m[I]
                v = ti.Vector.zero(ti.f32, 3)
                if m > 0:
                    v = self.grid_v[I] / m + dt * gravity
                    if ti.static(boundary == "slip"):
                        for a in ti.static(range(3)):
                            if I[a] - lo[a] < BOUNDARY_CELLS and v[a] < 0:
                                v[a] = 0.0
                            if hi[a] - I[a] < BOUNDARY_CELLS and v[a] > 0:
                                v[a] = 0.0
                    elif ti.static(boundary == "sticky"):
                        near = False
                        for a in ti.static(range(3)):
                            if I[a] - lo[a] < BOUNDARY_CELLS or hi[a] - I[a] < BOUNDARY_CELLS:
                                near = True
                        if near:
                            v = ti.Vector.zero(ti.f32, 3)
                self.grid_v[I] = v

        @ti.kernel
        def g2p(self):
            for p in self.x:
                Xp = self.x[p] * inv_dx
                base = ti.floor(Xp - 0.5).cast(ti.i32)
                fx = Xp - base
                w = [0.5 * (1.5 - fx) ** 2, 0.75 - (fx - 1.0) ** 2, 0.5 * (fx - 0.5) ** 2]
                new_v = ti.Vector.zero(ti.f32, 3)
                new_C = ti.Matrix.zero(ti.f32, 3, 3)
                for o in ti.static(ti.grouped(ti.ndrange(3, 3, 3))):
                    dpos = (o - fx) * dx
                    weight = w[o[0]][0] * w[o[1]][1] * w[o[2]][2]
                    g_v = self.grid_v[base + o]
                    new_v += weight * g_v
                    new_C += m_inv * weight * g_v.outer_product(dpos)
                self.v[p] = new_v
                self.C[p] = new_C
                F = (ti.Matrix.identity(ti.f32, 3) + dt * new_C) @ self.F[p]
                if ti.static(model == "fluid"):  # no shear memory: F = J^(1/3) I
                    J = F.determinant()
                    s = ti.pow(ti.abs(J), 1.0 / 3.0)
                    if J < 0:
                        s = -s
                    F = s * ti.Matrix.identity(ti.f32, 3)
                elif ti.static(model == "snow"):  # singular values clamped, jp takes the removed volume
                    U, sig, V = ti.svd(F)
                    ratio = 1.0
                    for i in ti.static(range(3)):
                        clamped = ti.min(ti.max(sig[i, i], lo_c), hi_c)
                        ratio *= ti.max(sig[i, i], STRAIN_FLOOR) / clamped
                        sig[i, i] = clamped
                    self.jp[p] = ti.max(self.jp[p] * ratio, FLT_MIN)
                    F = U @ sig @ V.transpose()
                elif ti.static(model == "sand"):  # Drucker-Prager return mapping in Hencky strain
                    U, sig, V = ti.svd(F)
                    eps = ti.Vector([ti.log(ti.max(sig[i, i], STRAIN_FLOOR)) for i in ti.static(range(3))])
                    tr = eps.sum()
                    dev = eps - tr / 3.0
                    dev_norm = dev.norm()
                    dgamma = dev_norm + dp_factor * tr * alpha
                    if dgamma > 0:  # outside the cone
                        if tr > 0:  # expanding: to the tip
                            eps = ti.Vector.zero(ti.f32, 3)
                            self.jp[p] = ti.max(self.jp[p] * ti.exp(ti.min(tr, EXP_CAP)), FLT_MIN)
                        else:  # to the cone's surface
                            eps -= dgamma / ti.max(dev_norm, FLT_MIN) * dev
                        F = U @ ti.Matrix([[ti.exp(eps[0]), 0.0, 0.0], [0.0, ti.exp(eps[1]), 0.0],
                                           [0.0, 0.0, ti.exp(eps[2])]]) @ V.transpose()
                self.F[p] = F
                self.x[p] += dt * new_v

        def load(self, x, v, C, F, mass, vol, jp):
            self.x.from_numpy(x)
            self.v.from_numpy(v)
            self.C.from_numpy(C)
            self.F.from_numpy(F)
            self.mass.from_numpy(mass)
            self.vol.from_numpy(vol)
            if plastic:
                self.jp.from_numpy(jp)

        def state(self):
            out = (self.x.to_numpy(), self.v.to_numpy(), self.C.to_numpy(), self.F.to_numpy())
            return out + ((self.jp.to_numpy(),) if plastic else ())

        def timed_step(self):
            return timed_phases(ti, self)

    return SceneMPM()


def scene_verification_state(sc, np, seed=1):
    """verification_state's 6^3-cell lattice at the scene's dx, with random jp in [0.95,
    1.05] for the plastic models, the scene's density, and a domain just around it (nodes
    10 .. 22, as bench's verification problem), so that the boundary acts."""
    rng = np.random.default_rng(seed)
    x, v, C, F = verification_state(np, seed)
    x = (x.astype(np.float64) * (sc.dx / DX)).astype(np.float32)
    n = len(x)
    vol = np.full(n, (sc.dx / PER_AXIS) ** 3, np.float32)
    mass = (sc.density * vol).astype(np.float32)
    jp = rng.uniform(0.95, 1.05, n).astype(np.float32) if sc.plastic else np.ones(n, np.float32)
    return (x, v, C, F, mass, vol, jp), [10 * sc.dx] * 3, [12 * sc.dx] * 3


def verify_scene(ti, np, sc, simulate):
    """One step of the peer's scene program against ref-mls (simulate) on the small problem."""
    state, origin, size = scene_verification_state(sc, np)
    small = sc.with_domain(origin, size)
    sim = make_scene_program(ti, small, len(state[0]))
    sim.load(*state)
    sim.timed_step()
    mine = sim.state()
    if not os.access(simulate, os.X_OK):
        raise PeerError(f"--scene needs {simulate} for its check against ref-mls (build it: cmake --build --preset release)")
    x, v, C, F, mass, vol, jp = state
    ref = ref_mls_step(simulate, small.toml("in.csv"), np, x, v, C, F, mass, vol, jp if sc.plastic else None)
    names = ("x", "v", "C", "F") + (("jp",) if sc.plastic else ())
    return deviation(mine, ref, np, names), len(x)


def scene_worker(args):
    import numpy as np
    import taichi as ti
    ti.init(arch=ti.cpu, cpu_max_num_threads=args.threads, default_fp=ti.f32, default_ip=ti.i32,
            offline_cache=False)
    log = lambda msg: print(f"peer_taichi [{args.threads} thread(s)]: {msg}", file=sys.stderr, flush=True)
    sc = Scene(args.scene)
    simulate = os.path.join(ROOT, "build", "release", "bench", "simulate")
    dev, n_small = verify_scene(ti, np, sc, simulate)
    worst = max(dev.values())
    log(f"verify taichi-mls ({sc.model}) vs ref-mls, {n_small} particles, 1 step: max rel. error {worst:.2e} ("
        + ", ".join(f"{k} {v:.1e}" for k, v in dev.items()) + f"; tolerance {TOLERANCE:.0e})")
    if not worst <= TOLERANCE:
        raise PeerError(f"taichi-mls ({sc.model}) FAILED verification against ref-mls (max rel. error {worst:.2e} > "
                        f"{TOLERANCE:.0e}); not timed")
    state = read_particles(sc.particles, np)
    n = len(state[0])
    log(f"{os.path.basename(sc.path)}: {n} particles of {sc.model}, {sc.effects()}")
    sim = make_scene_program(ti, sc, n)
    sim.load(*state)
    t = time.perf_counter()
    sim.timed_step()  # compiles the kernels, not timed
    log(f"warm-up step (with compilation) {time.perf_counter() - t:.2f} s; {args.repetitions} samples of a "
        f"{RESET_STEPS}-step reset cycle from the scene's state")
    samples = {p: [] for p in PHASES}
    for rep in range(args.repetitions):
        sim.load(*state)  # untimed, as bench --scene resets to the file's state
        acc = [0.0, 0.0, 0.0]
        for _ in range(RESET_STEPS):
            acc = [a + b for a, b in zip(acc, sim.timed_step())]
        ns = [a * 1e9 / (RESET_STEPS * n) for a in acc]
        for p, value in zip(PHASES, ns + [sum(ns)]):
            samples[p].append(value)
        log(f"sample {rep + 1}: p2g {ns[0]:.1f}, grid {ns[1]:.2f}, g2p {ns[2]:.1f}, step {sum(ns):.1f} ns/particle")
    if not all(np.isfinite(a).all() for a in sim.state()):
        raise PeerError("the timed state holds NaN or inf: its times would be those of NaNs")
    json.dump({"threads": args.threads, "cells": "", "particles": n, "grid_nodes": int(np.prod(sim.grid_m.shape)),
               "verify_max_rel_error": worst, "verify_reference": "ref-mls (build/release/bench/simulate)",
               "samples": samples, "state_bytes": sim.state_bytes(),
               "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
               "scene": os.path.basename(sc.path), "model": sc.model, "effects": sc.effects(),
               "taichi": ti.__version__ if isinstance(ti.__version__, str) else ".".join(str(k) for k in ti.__version__)}, sys.stdout)
    return 0


# ---- one thread count (a worker process) -------------------------------------------------

def worker(args):
    import numpy as np
    import taichi as ti
    ti.init(arch=ti.cpu, cpu_max_num_threads=args.threads, default_fp=ti.f32, default_ip=ti.i32,
            offline_cache=False)
    log = lambda msg: print(f"peer_taichi [{args.threads} thread(s)]: {msg}", file=sys.stderr, flush=True)

    dev, ref_name, n_small = verify(ti, np, args.reference)
    worst = max(dev.values())
    log(f"verify taichi-mls vs {ref_name}, {n_small} particles, 1 step: max rel. error {worst:.2e} "
        f"(x {dev['x']:.1e}, v {dev['v']:.1e}, C {dev['C']:.1e}, F {dev['F']:.1e}; tolerance {TOLERANCE:.0e})")
    if not worst <= TOLERANCE:
        raise PeerError(f"taichi-mls FAILED verification against {ref_name} (max rel. error {worst:.2e} > "
                        f"{TOLERANCE:.0e}); not timed")

    n_grid = grid_nodes_per_axis(args.cells)
    log(f"generating the scene: {args.cells}^3 cells x 8 = {8 * args.cells ** 3} particles (lattice), "
        f"grid {n_grid}^3 nodes ...")
    x0 = lattice_positions(args.cells, np).astype(np.float32)
    n = len(x0)
    v0 = np.zeros((n, 3), np.float32)
    C0 = np.zeros((n, 3, 3), np.float32)
    F0 = np.broadcast_to(np.eye(3, dtype=np.float32), (n, 3, 3)).copy()
    sim = make_program(ti, n, n_grid)
    sim.load(x0, v0, C0, F0)
    t = time.perf_counter()
    warm = sim.timed_step()  # compiles the kernels, not timed
    steps_since_reset = 1
    log(f"warm-up step (with compilation) {time.perf_counter() - t:.2f} s")
    warm = sim.timed_step()
    steps_since_reset += 1
    per_rep = max(1, min(10, math.ceil(args.min_time / max(sum(warm), 1e-9))))
    log(f"second step {sum(warm):.2f} s (p2g {warm[0]:.2f}, grid {warm[1]:.3f}, g2p {warm[2]:.2f}); "
        f"{args.repetitions} repetitions of {per_rep} step(s)")
    samples = {p: [] for p in PHASES}
    for rep in range(args.repetitions):
        acc = [0.0, 0.0, 0.0]
        for _ in range(per_rep):
            if steps_since_reset >= RESET_STEPS:
                sim.load(x0, v0, C0, F0)
                steps_since_reset = 0
            times = sim.timed_step()
            steps_since_reset += 1
            acc = [a + b for a, b in zip(acc, times)]
        ns = [a * 1e9 / (per_rep * n) for a in acc]
        for p, value in zip(PHASES, ns + [sum(ns)]):
            samples[p].append(value)
        log(f"repetition {rep + 1}: p2g {ns[0]:.1f}, grid {ns[1]:.2f}, g2p {ns[2]:.1f}, step {sum(ns):.1f} ns/particle")
    fin = sim.x.to_numpy()
    if not np.isfinite(fin).all():
        raise PeerError("the timed state holds NaN or inf: its times would be those of NaNs")
    json.dump({"threads": args.threads, "cells": args.cells, "particles": n, "grid_nodes": n_grid ** 3,
               "verify_max_rel_error": worst, "verify_reference": ref_name, "samples": samples,
               "state_bytes": sim.state_bytes(),
               "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
               "taichi": ti.__version__ if isinstance(ti.__version__, str) else ".".join(str(k) for k in ti.__version__)}, sys.stdout)
    return 0


# ---- the driver: every thread count, one CSV ---------------------------------------------

def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def git_revision():
    r = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True)
    return r.stdout.strip() if r.returncode == 0 else "unknown"


def useful_flops(path):
    """Useful FLOPs per particle of MLS-MPM (quadratic) by phase, from a bench CSV of the
    same scene (they are the scheme's, counted by bench on the reference kernels)."""
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row.get("scheme") == "mls" and row.get("order", "2") == "2" and row.get("impl") != "peer" \
                    and row.get("arrangement") == "lattice" and row.get("phase") in PHASES:
                out.setdefault((row["cells"], row["phase"]), float(row["useful_flops_per_particle"]))
    return out


def rows_for(res, llvm, date, flops, threads_note):
    n = res["particles"]
    for phase in PHASES:
        vals = res["samples"][phase]
        med = statistics.median(vals)
        fl = flops.get((str(res["cells"]), phase))
        ci = bench_csv.order_statistic_interval(vals)
        yield {
            "variant": "taichi-mls", "scheme": "mls", "order": 2, "impl": "peer", "layout": "dense", "precision": "f32",
            "isa": "taichi-llvm-cpu", "threading": "taichi", "phase": phase, "arrangement": "lattice",
            "cells": res["cells"], "particles": n, "grid_nodes": res["grid_nodes"], "threads": res["threads"],
            "repetitions": len(vals), "ns_per_particle_median": f"{med:.6g}", "ns_per_particle_min": f"{min(vals):.6g}",
            "ns_per_particle_max": f"{max(vals):.6g}", "particles_per_second_median": f"{1e9 / med:.6g}",
            "verify_max_rel_error": f"{res['verify_max_rel_error']:.3g}",
            "useful_flops_per_particle": f"{fl:.6g}" if fl is not None else "",
            "gflops_median": f"{fl / med:.6g}" if fl is not None else "",
            "peak_gflops": "", "peak_source": "", "fpu_utilization": "", "bandwidth_gbs": "",
            "hw_flops_per_particle": "", "hw_flops_note": "not measured for the peer",
            "state_bytes": res["state_bytes"], "peak_rss_bytes": res["peak_rss_bytes"], "cpu": cpu_model(),
            "compiler": f"taichi {res['taichi']}" + (f" (llvm {llvm})" if llvm else ""),
            "flags": f"ti.init(arch=ti.cpu, cpu_max_num_threads={res['threads']}{threads_note}, default_fp=ti.f32) "
                     "LLVM JIT for the host CPU, fast_math default; SoA particle fields, dense grid, atomic-add P2G; "
                     f"verified against {res['verify_reference']}",
            "git_revision": git_revision(), "date": date, "scene": res.get("scene", "falling"),
            "model": res.get("model", "linear"), "effects": res.get("effects", "gravity"),
            "dispatch": "compiled", "grid_plain_tile_fraction": "", "grid_edge_tile_fraction": "",
            "newton_per_step": "", "cg_per_step": "", "samples": len(vals),
            "ci_low": f"{ci[0]:.6g}" if ci else "", "ci_high": f"{ci[1]:.6g}" if ci else "", "ci_coverage": "",
        }


def write_atomically(path, rows):
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".peer-", suffix=".csv")
    try:
        with os.fdopen(fd, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=HEADER, lineterminator="\n")
            w.writeheader()
            w.writerows(rows)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600; a result file is for everyone to read
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def parse_threads(text):
    out = []
    for t in text.split(","):
        t = t.strip()
        if t == "all":
            out.append(os.cpu_count() or 1)
        elif t.isdigit() and int(t) >= 1:
            out.append(int(t))
        else:
            raise PeerError(f"--threads: '{t}' is not a thread count (a positive integer or 'all')")
    return list(dict.fromkeys(out))


def driver(args):
    threads = parse_threads(args.threads)
    if args.scene:
        Scene(args.scene)  # its errors before any process starts
    if not 1 <= args.cells <= 100:
        raise PeerError(f"--cells must be in 1..100 (the paper's setup is 100), got {args.cells}")
    parent = os.path.dirname(os.path.abspath(args.csv))
    if not os.path.isdir(parent):
        raise PeerError(f"--csv: folder '{parent}' does not exist")
    flops = useful_flops(args.flops_from) if args.flops_from else {}
    date = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    rows = []
    for t in threads:
        print(f"peer_taichi: {t} thread(s): a fresh process (ti.init(cpu_max_num_threads={t}))", file=sys.stderr, flush=True)
        cmd = [sys.executable, os.path.abspath(__file__), "--worker", f"--threads={t}", f"--cells={args.cells}",
               f"--repetitions={args.repetitions}", f"--min-time={args.min_time}", f"--reference={args.reference}"]
        if args.scene:
            cmd.append(f"--scene={args.scene}")
        r = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)
        if r.returncode != 0:
            raise PeerError(f"the {t}-thread run failed (exit {r.returncode}); see its messages above")
        lines = r.stdout.splitlines()
        res = json.loads(lines[-1])
        llvm = ""
        for line in lines[:-1]:  # Taichi's banner: "[Taichi] version 1.7.4, llvm 15.0.4, commit ..."
            if "llvm" in line:
                llvm = line.split("llvm", 1)[1].split(",")[0].strip()
        note = " (all cores)" if t == (os.cpu_count() or 1) and t > 1 else ""
        rows.extend(rows_for(res, llvm, date, flops, note))
        step = statistics.median(res["samples"]["step"])
        print(f"peer_taichi: {t} thread(s): step {step:.1f} ns/particle (p2g "
              f"{statistics.median(res['samples']['p2g']):.1f}, grid {statistics.median(res['samples']['grid']):.2f}, "
              f"g2p {statistics.median(res['samples']['g2p']):.1f})", file=sys.stderr, flush=True)
    write_atomically(args.csv, rows)
    print(f"peer_taichi: wrote {args.csv} ({len(rows)} rows)", file=sys.stderr)
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", default="1,all", help="thread counts, comma-separated ('all': every core); default 1,all")
    ap.add_argument("--cells", type=int, default=100, help="cells per axis (the paper's setup: 100)")
    ap.add_argument("--repetitions", type=int, default=5)
    ap.add_argument("--min-time", type=float, default=1.0, help="seconds of steps per repetition, at least (at most 10 steps)")
    ap.add_argument("--csv", default=os.path.join(ROOT, "results", "peer-taichi.csv"))
    ap.add_argument("--reference", choices=("auto", "ref-mls", "python"), default="auto",
                    help="what the one-step check compares with: ref-mls via build/release/bench/simulate, "
                         "tests/mpm_reference.py, or auto (ref-mls where built)")
    ap.add_argument("--flops-from", help="a bench CSV of the same scene to take MLS-MPM's useful FLOPs from")
    ap.add_argument("--scene", help="a scene file (scripts/materials.py's: a particle file, a material model, gravity, a "
                    "boundary) instead of the falling setup: verified against ref-mls on a small problem of its "
                    "model, then timed in samples of a 10-step reset cycle from the file's state")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.repetitions < 1:
        print("peer_taichi.py: error: --repetitions must be at least 1", file=sys.stderr)
        return 2
    try:
        if args.worker:
            args.threads = int(args.threads)
            return scene_worker(args) if args.scene else worker(args)
        return driver(args)
    except PeerError as e:
        print(f"peer_taichi.py: error: {e}", file=sys.stderr)
        return 1
    except ImportError as e:
        print(f"peer_taichi.py: error: {e}; run scripts/peer_taichi.sh, which installs Taichi into .venv-peer/",
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
