#!/usr/bin/env python3
"""A peer in the same table: the benchmark's MLS-MPM step written as an idiomatic Taichi
program, run on Taichi's CPU backend (LLVM JIT), timed like bench and written as rows of
bench's CSV, marked as a peer (impl "peer", variant "taichi-mls", threading "taichi").

    scripts/peer_taichi.py [--threads=1,all] [--cells=100] [--csv=results/peer-taichi.csv]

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

Each thread count runs in a fresh process (`--worker`), since ti.init's cpu_max_num_threads
holds for the whole process; the rows of all thread counts go to one CSV, written
atomically (a temporary file, then a rename).
"""
import argparse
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

# bench's CSV header (bench/bench.cpp, write_csv), in its order.
HEADER = ("variant,scheme,order,impl,layout,precision,isa,threading,phase,arrangement,cells,particles,grid_nodes,threads,"
          "repetitions,ns_per_particle_median,ns_per_particle_min,ns_per_particle_max,particles_per_second_median,"
          "verify_max_rel_error,useful_flops_per_particle,gflops_median,peak_gflops,peak_source,fpu_utilization,bandwidth_gbs,"
          "hw_flops_per_particle,hw_flops_note,state_bytes,peak_rss_bytes,cpu,compiler,flags,git_revision,date,"
          "scene,model,effects,dispatch,grid_plain_tile_fraction,grid_edge_tile_fraction,newton_per_step,cg_per_step").split(",")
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
            """One step, each phase timed between ti.sync()s: seconds for p2g, grid, g2p."""
            ti.sync()
            t0 = time.perf_counter()
            self.clear_grid()
            self.p2g()
            ti.sync()
            t1 = time.perf_counter()
            self.grid_update()
            ti.sync()
            t2 = time.perf_counter()
            self.g2p()
            ti.sync()
            t3 = time.perf_counter()
            return t1 - t0, t2 - t1, t3 - t2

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


def reference_simulate(simulate, x, v, C, F, np):
    """One ref-mls step with bench's simulate, from the same start (float32 values, in
    double)."""
    mass, volume = particle_mass_volume()
    with tempfile.TemporaryDirectory() as d:
        pin, pout, scene = (os.path.join(d, f) for f in ("in.csv", "out.csv", "scene.toml"))
        with open(pin, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(COLUMNS)
            for p in range(len(x)):
                w.writerow([repr(float(a)) for a in (*x[p], *v[p], *C[p].ravel(), *F[p].ravel())]
                           + [repr(mass), repr(volume)])
        with open(scene, "w") as f:
            f.write(f"[grid]\ndx = {DX!r}\norigin = [0.0, 0.0, 0.0]\nsize = [1.0, 1.0, 1.0]\n"
                    f"[time]\ndt = {DT!r}\nsteps = 1\n"
                    f"[material]\nmodel = \"linear\"\nE = {E!r}\nnu = {NU!r}\ndensity = {DENSITY!r}\n"
                    f"[effects]\ngravity = [{', '.join(repr(g) for g in GRAVITY)}]\nboundary = \"none\"\n"
                    f"[particles]\nfile = \"in.csv\"\n")
        r = subprocess.run([simulate, scene, "--variant=ref-mls", f"--out={pout}", "--quiet"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise PeerError(f"{simulate} failed (exit {r.returncode}): {r.stderr.strip()}")
        with open(pout, newline="") as f:
            rows = list(csv.DictReader(f))
    get = lambda cols: np.array([[float(row[c]) for c in cols] for row in rows])
    return (get(COLUMNS[0:3]), get(COLUMNS[3:6]), get(COLUMNS[6:15]).reshape(-1, 3, 3),
            get(COLUMNS[15:24]).reshape(-1, 3, 3))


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


def deviation(mine, ref, np):
    """bench's measure (kernels/src/harness/compare.cpp): per group, max |a - r| / max |r|."""
    out = {}
    for name, a, r in zip(("x", "v", "C", "F"), mine, ref):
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
            "git_revision": git_revision(), "date": date, "scene": "falling", "model": "linear", "effects": "gravity",
            "dispatch": "compiled", "grid_plain_tile_fraction": "", "grid_edge_tile_fraction": "",
            "newton_per_step": "", "cg_per_step": "",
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
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.repetitions < 1:
        print("peer_taichi.py: error: --repetitions must be at least 1", file=sys.stderr)
        return 2
    try:
        if args.worker:
            args.threads = int(args.threads)
            return worker(args)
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
