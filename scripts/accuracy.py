#!/usr/bin/env python3
"""What accuracy costs in time (docs/design.md §8): problems with known answers, run by `simulate`
for each setting of the accuracy knobs, each run's error measured against the exact answer
and its time taken from `simulate --report`; one tidy CSV, results/accuracy.csv.

    scripts/accuracy.py [--quick] [--out results/accuracy.csv] [--simulate PATH] [--bench PATH]
                        [--threads N] [--problems bar,spin,...] [--keep DIR]

Problems (SI units; every one in an unbounded domain: no [effects] boundary):

  bar        the free-free bar of docs/design.md §8: 0 <= X <= L = 1 m along x, a cross-section of
             4 x 4 cells, E = 1e4 Pa, nu = 0 (lambda = 0: the free lateral faces carry no
             traction), rho = 400 kg/m^3, no gravity, F = I, v_x = V cos(k X), k = pi / L,
             V = 1e-3 c with c = sqrt(E / rho) = 5 m/s (linear theory), C = grad v (C = 0
             for PIC). Exact: v_x(X, t) = V cos(k X) cos(omega t), omega = k c, period
             T = 2 L / c = 0.4 s. Run for two periods, to t_end = 2 T. Base dx = L / 32.
             Metrics: velocity_error, the RMS over particles of |v_p - v_exact(X_p, t_end)|
             / V (X_p the particle's initial x); period_error, T_measured / T - 1 (signed),
             T_measured from the zero crossings of the modal amplitude
             a(t) = sum m v_x cos(k X) / sum m cos^2(k X) over the frames (cubic
             interpolation between frames, 32 frames a period; no row where it crosses
             fewer than twice, as PIC's at dx = L / 8 does); energy_loss_per_period,
             (E(0) - E(t_end)) / E(0) / (t_end / T), E = kinetic + linear-elastic energy.
             At a whole number of periods the velocity is at its peak, so a phase error
             enters the velocity error only to second order (the period error measures
             it), and so does the half-step lag of symplectic Euler's velocity, which at
             another phase would also tilt the kinetic/elastic energy split by O(omega dt).
  bar_dx     the bar at dx = L / 8 ... L / 128 (halving) at one small dt (1/4 of the CFL
             estimate at the finest dx, 1/16 of it at the base dx): convergence in dx;
             for mls quadratic in f32 and f64, and apic, pic and cubic mls in f64.
  bar_dt     the bar at the base dx with dt = 1/2 ... 1/32 of the CFL estimate (halving,
             the steps doubling exactly): convergence in dt; mls quadratic f32 and f64.
  spin       a stress-free (E = 0) cylinder, radius 8 cells, 4 cells long (z), dx = 1/64 m,
             rho = 400, in rigid rotation about its axis, omega = 2 pi rad/s, v = omega x r,
             C = grad v (0 for PIC), for one revolution (1 s). Stress-free, every material
             point moves in a straight line (the cylinder spreads to 6.4 times its radius),
             so the exact answer keeps the kinetic energy and the angular momentum.
             Metrics: angular_momentum_error |L(t_end) - L(0)| / |L(0)| and
             kinetic_energy_error KE(t_end) / KE(0) - 1 (signed).
  free_fall  a block of 4 x 4 x 4 cells, dx = 1/32 m, E = 1e4, nu = 0.3, rho = 400, under
             g = (0, -9.8, 0) for 0.25 s. Exact (the closed form of symplectic Euler):
             x_n = x_0 + g dt^2 n (n + 1) / 2. Metric: position_error, the largest
             |x_p - x_exact| over particles and axes, in m.

Energies and angular momenta are those of the particle state as it lands on the grid:
kinetic energy sum_p m_p (|v_p|^2 + D_p |C_p|_F^2) / 2 and angular momentum
sum_p (x_p - c) x m_p v_p + m_p D_p (C_21 - C_12, C_02 - C_20, C_10 - C_01), with
D_p = dx^2 / 4 (quadratic) or dx^2 / 3 (cubic): the affine part of APIC, MLS and PolyPIC
(C_p = 0 in PIC). For the compact kernel, whose M_p is a full 3x3 per particle, the same
with B_p = C_p M_p: kinetic energy m_p (|v_p|^2 + C_p : B_p) / 2 and the affine angular
momentum m_p (B_21 - B_12, B_02 - B_20, B_10 - B_01). Elastic energy sum_p V_p (mu |eps|^2 + lambda tr(eps)^2 / 2),
eps = (F + F^T) / 2 - I, the energy whose derivative is the pinned P(F).

Knobs (docs/design.md §8): scheme (pic, apic, mls, polypic), order (2 quadratic, 3 cubic,
1 the compact kernel of CK-MPM, for mls in f64: ref-mls-ck),
precision (f32, f64), dt as a fraction of the CFL estimate dx / (max |v| + sqrt((lambda +
2 mu) / rho)) (0.5, 0.25, 0.125; the step is then rounded down so that t_end is a whole
number of steps), dx (bar_dx), particles per cell (1, 8, 27; a regular lattice in each
cell). Not a full product: a baseline (mls, quadratic, f32, dt 0.25 CFL, the problem's base
dx, 8 ppc) and one knob changed at a time from it on bar, spin and free_fall, the scheme x
order x precision grid on the bar, the compact kernel on bar, spin and free_fall, and the
convergence runs (bar_dx, bar_dt; the compact kernel in bar_dx). --quick:
the baseline bar and the compact kernel's at dx = L / 16, a thinner spin (radius 4, 2 cells long) for each scheme
and the compact kernel,
free fall in f32 and f64, bar_dx at L / 8, 16, 32 and bar_dt at 1/2 and 1/4 CFL (f64).
Each (scheme, order, precision) runs on the fastest variant `bench --list --csv` offers,
by impl: avx2 blocked, avx2 dense, scalar, ref (the shortest name among equals); a
combination without one is skipped with a printed line.

Output columns, one row per configuration and metric (a contract: plots and the README
table are made from it):
  problem,metric,value,unit,scheme,order,precision,variant,impl,dt,dt_cfl_fraction,dx,ppc,
  particles,steps,end_time,ns_per_particle_step,wall_s,threads,cpu,compiler,flags,
  git_revision,date
unit is "1" for relative errors, "m" for position_error; dt_cfl_fraction is the knob's
value (dt itself is the step used; for bar_dx, dt over that dx's CFL estimate); wall_s is the wall time of the steps to reach the end
time (simulate --report: the steps alone), ns_per_particle_step the median over steps.
The file is written through a temporary file and renamed; a failed simulate run names
its configuration and exits 1, leaving --out untouched.
"""
import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

COLUMNS = ("x,y,z,vx,vy,vz,c00,c01,c02,c10,c11,c12,c20,c21,c22,"
           "f00,f01,f02,f10,f11,f12,f20,f21,f22,mass,volume").split(",")
OUT_COLUMNS = ("problem,metric,value,unit,scheme,order,precision,variant,impl,dt,dt_cfl_fraction,dx,ppc,"
               "particles,steps,end_time,ns_per_particle_step,wall_s,threads,cpu,compiler,flags,"
               "git_revision,date").split(",")
SCHEMES = ("pic", "apic", "mls", "polypic")
ORDERS = (2, 3)
PRECISIONS = ("f32", "f64")
# Fastest first: (impl, layout or None for any).
PREFERENCE = (("avx2", "blocked"), ("avx2", "dense"), ("scalar", None), ("ref", None))

BASELINE = dict(scheme="mls", order=2, precision="f32", dt_frac=0.25, ppc=8)
DT_FRACTIONS = (0.5, 0.125)  # besides the baseline's 0.25
PPCS = (1, 27)               # besides the baseline's 8
FRAMES_PER_PERIOD = 32


class Failure(Exception):
    pass


# --- variants ----------------------------------------------------------------------------

def list_variants(bench):
    r = subprocess.run([bench, "--list", "--csv"], capture_output=True, text=True)
    if r.returncode != 0:
        raise Failure(f"{bench} --list --csv failed (exit {r.returncode}): {r.stderr.strip()}")
    return list(csv.DictReader(r.stdout.splitlines()))


def pick_variant(rows, scheme, order, precision):
    """The fastest available variant of (scheme, order, precision), by PREFERENCE, or None."""
    cands = [v for v in rows if v["scheme"] == scheme and int(v["order"]) == order and v["precision"] == precision
             and v["available"] == "yes"]
    for impl, layout in PREFERENCE:
        fit = [v for v in cands if v["impl"] == impl and (layout is None or v["layout"] == layout)]
        if fit:
            return min(fit, key=lambda v: (len(v["name"]), v["name"]))
    return None


# --- writing the inputs ------------------------------------------------------------------

def identity():
    return [[1.0 if r == c else 0.0 for c in range(3)] for r in range(3)]


def write_particles(path, parts):
    """parts: (x, v, C, F, mass, volume) tuples."""
    with open(path, "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for x, v, C, F, m, vol in parts:
            vals = list(x) + list(v) + [C[r][c] for r in range(3) for c in range(3)] + \
                [F[r][c] for r in range(3) for c in range(3)] + [m, vol]
            f.write(",".join(repr(float(a)) for a in vals) + "\n")


def write_scene(path, dx, size, dt, steps, E, nu, gravity=None):
    text = (f"[grid]\ndx = {dx!r}\norigin = [0.0, 0.0, 0.0]\nsize = [{size[0]!r}, {size[1]!r}, {size[2]!r}]\n"
            f"[time]\ndt = {dt!r}\nsteps = {steps}\n"
            f"[material]\nmodel = \"linear\"\nE = {float(E)!r}\nnu = {float(nu)!r}\n")
    if gravity is not None:
        text += f"[effects]\ngravity = [{gravity[0]!r}, {gravity[1]!r}, {gravity[2]!r}]\nboundary = \"none\"\n"
    text += "[particles]\nfile = \"particles.csv\"\n"
    with open(path, "w") as f:
        f.write(text)


def lattice(cells_lo, cells_hi, dx, ppc):
    """Particle positions on a regular lattice of ppc points in each cell of the box."""
    pa = round(ppc ** (1 / 3))
    assert pa ** 3 == ppc, ppc
    axes = [[(c + (j + 0.5) / pa) * dx for c in range(lo, hi) for j in range(pa)] for lo, hi in zip(cells_lo, cells_hi)]
    return [(x, y, z) for x in axes[0] for y in axes[1] for z in axes[2]]


def read_column(path, col):
    """One column of a particle CSV as floats (splitting each line only as far as needed)."""
    with open(path) as f:
        i = f.readline().rstrip("\n").split(",").index(col)
        return [float(line.split(",", i + 1)[i]) for line in f]


def read_particles(path, cols):
    """Columns of a particle CSV as lists of floats, rows in file order."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        idx = [header.index(c) for c in cols]
        out = [[] for _ in cols]
        for row in reader:
            for o, i in zip(out, idx):
                o.append(float(row[i]))
    return dict(zip(cols, out))


# --- physics helpers ---------------------------------------------------------------------

def lame(E, nu):
    return E / (2 * (1 + nu)), E * nu / ((1 + nu) * (1 - 2 * nu))


def cfl_dt(dx, vmax, E, nu, rho):
    mu, lam = lame(E, nu)
    return dx / (vmax + math.sqrt((lam + 2 * mu) / rho))


COMPACT = 1  # the compact kernel's order (ref-mls-ck; docs/design.md section 8)


def compact_moment(x, dx):
    """The compact kernel's M_p of a particle at x (docs/design.md section 8): per axis the
    two grids' mean second moment 1/2 (g(f_A) + g(f_B)) dx^2, g(f) = w0 f^2 + w1 (1 - f)^2,
    and off the diagonal the product of one grid's first moments, s(f_a) s(f_b) dx^2."""
    def s_of(f):
        return math.sin(2 * math.pi * f) / (2 * math.pi)

    def g(f):
        return (1 - f + s_of(f)) * f * f + (f - s_of(f)) * (1 - f) ** 2

    fa = [x[a] / dx - math.floor(x[a] / dx) for a in range(3)]
    fb = [(x[a] / dx - 0.5) - math.floor(x[a] / dx - 0.5) for a in range(3)]
    return [[dx * dx * (0.5 * (g(fa[r]) + g(fb[r])) if r == c else s_of(fa[r]) * s_of(fa[c])) for c in range(3)]
            for r in range(3)]


def moment_of(order, dx, affine=True):
    """M_p of particle p of a state s, as a function (s, p) -> 3x3: D_p I with D_p = dx^2 / 4
    (quadratic) or dx^2 / 3 (cubic), the compact kernel's per-particle M_p, or zero where the
    scheme carries no affine part (PIC)."""
    if not affine:
        return lambda s, p: [[0.0] * 3 for _ in range(3)]
    if order == COMPACT:
        return lambda s, p: compact_moment((s["x"][p], s["y"][p], s["z"][p]), dx)
    D = dx * dx / 4 if order == 2 else dx * dx / 3
    return lambda s, p: [[D if r == c else 0.0 for c in range(3)] for r in range(3)]


C_COLS = [f"c{r}{c}" for r in range(3) for c in range(3)]


def affine_b(s, p, moment):
    """B_p = C_p M_p: the affine moment, whose antisymmetric part is angular momentum."""
    M = moment(s, p)
    return [[sum(s[f"c{r}{k}"][p] * M[k][c] for k in range(3)) for c in range(3)] for r in range(3)]


def kinetic_energy(s, moment):
    """sum_p m_p (|v_p|^2 + tr(C_p M_p C_p^T)) / 2."""
    e = 0.0
    for p in range(len(s["mass"])):
        v2 = s["vx"][p] ** 2 + s["vy"][p] ** 2 + s["vz"][p] ** 2
        B = affine_b(s, p, moment)
        c2 = sum(s[f"c{r}{c}"][p] * B[r][c] for r in range(3) for c in range(3))
        e += 0.5 * s["mass"][p] * (v2 + c2)
    return e


def elastic_energy(s, E, nu):
    mu, lam = lame(E, nu)
    e = 0.0
    for p in range(len(s["mass"])):
        F = [[s[f"f{r}{c}"][p] for c in range(3)] for r in range(3)]
        eps = [[0.5 * (F[r][c] + F[c][r]) - (1.0 if r == c else 0.0) for c in range(3)] for r in range(3)]
        tr = eps[0][0] + eps[1][1] + eps[2][2]
        e += s["volume"][p] * (mu * sum(eps[r][c] ** 2 for r in range(3) for c in range(3)) + 0.5 * lam * tr * tr)
    return e


def angular_momentum(s, moment, centre):
    L = [0.0, 0.0, 0.0]
    for p in range(len(s["mass"])):
        m = s["mass"][p]
        r = (s["x"][p] - centre[0], s["y"][p] - centre[1], s["z"][p] - centre[2])
        v = (s["vx"][p], s["vy"][p], s["vz"][p])
        B = affine_b(s, p, moment)
        L[0] += m * (r[1] * v[2] - r[2] * v[1]) + m * (B[2][1] - B[1][2])
        L[1] += m * (r[2] * v[0] - r[0] * v[2]) + m * (B[0][2] - B[2][0])
        L[2] += m * (r[0] * v[1] - r[1] * v[0]) + m * (B[1][0] - B[0][1])
    return L


def state_of(parts):
    """The columns of generated particles, as read_particles gives them."""
    s = {c: [] for c in COLUMNS}
    for x, v, C, F, m, vol in parts:
        for a, name in enumerate(("x", "y", "z")):
            s[name].append(x[a])
        for a, name in enumerate(("vx", "vy", "vz")):
            s[name].append(v[a])
        for r in range(3):
            for c in range(3):
                s[f"c{r}{c}"].append(C[r][c])
                s[f"f{r}{c}"].append(F[r][c])
        s["mass"].append(m)
        s["volume"].append(vol)
    return s


def lagrange_root(ts, ys):
    """The root in [ts[1], ts[2]] of the cubic through four points (ys[1], ys[2] differ in
    sign), by bisection; with fewer points, the linear one between the middle two."""
    def f(t):
        total = 0.0
        for i, (ti, yi) in enumerate(zip(ts, ys)):
            w = 1.0
            for j, tj in enumerate(ts):
                if j != i:
                    w *= (t - tj) / (ti - tj)
            total += w * yi
        return total
    if len(ts) < 4:
        t0, t1, y0, y1 = ts[-2], ts[-1], ys[-2], ys[-1]
        return t0 - y0 * (t1 - t0) / (y1 - y0)
    lo, hi = ts[1], ts[2]
    flo = f(lo)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        fm = f(mid)
        if (fm < 0) == (flo < 0):
            lo, flo = mid, fm
        else:
            hi = mid
    return 0.5 * (lo + hi)


def zero_crossings(ts, ys):
    out = []
    for j in range(len(ys) - 1):
        if ys[j] == 0.0:
            out.append(ts[j])
        elif (ys[j] < 0) != (ys[j + 1] < 0) and ys[j + 1] != 0.0:
            if 1 <= j and j + 2 < len(ys):
                out.append(lagrange_root(ts[j - 1:j + 3], ys[j - 1:j + 3]))
            else:
                out.append(lagrange_root(ts[j:j + 2], ys[j:j + 2]))
    return out


# --- problems ----------------------------------------------------------------------------
#
# A problem's set_up(cfg, folder) writes scene.toml and particles.csv into folder and
# returns a Run: steps, dt, frames-every K (0: none), and an analyse(folder) that returns
# [(metric, value, unit)].

class Run:
    def __init__(self, dt, steps, every, particles, analyse):
        self.dt, self.steps, self.every, self.particles, self.analyse = dt, steps, every, particles, analyse


def steps_for(t_end, dt_max):
    """Steps of dt <= dt_max that end exactly at t_end."""
    n = max(1, math.ceil(t_end / dt_max * (1 - 1e-12)))
    return n, t_end / n


class Bar:
    name = "bar"
    L, E, nu, rho = 1.0, 1e4, 0.0, 400.0
    cross = 4          # cells across
    margin = 4         # empty cells around the bar
    periods = 2
    base_cells = 32    # along L at the base dx

    def __init__(self):
        self.c = math.sqrt(self.E / self.rho)
        self.V = 1e-3 * self.c
        self.k = math.pi / self.L
        self.omega = self.k * self.c
        self.T = 2 * math.pi / self.omega
        self.t_end = self.periods * self.T

    def base_dx(self):
        return self.L / self.base_cells

    def cfl(self, dx):
        return cfl_dt(dx, self.V, self.E, self.nu, self.rho)

    def set_up(self, cfg, folder):
        dx = cfg["dx"]
        n = round(self.L / dx)
        m = self.margin
        x0 = m * dx
        size = ((n + 2 * m) * dx, (self.cross + 2 * m) * dx, (self.cross + 2 * m) * dx)
        mass = self.rho * dx ** 3 / cfg["ppc"]
        vol = dx ** 3 / cfg["ppc"]
        affine = cfg["scheme"] != "pic"
        parts, X = [], []
        for x in lattice((m, m, m), (m + n, m + self.cross, m + self.cross), dx, cfg["ppc"]):
            Xp = x[0] - x0
            C = [[0.0] * 3 for _ in range(3)]
            if affine:
                C[0][0] = -self.V * self.k * math.sin(self.k * Xp)
            parts.append((x, (self.V * math.cos(self.k * Xp), 0.0, 0.0), C, identity(), mass, vol))
            X.append(Xp)
        write_particles(os.path.join(folder, "particles.csv"), parts)
        dt_max = cfg["dt_fixed"] if cfg.get("dt_fixed") else cfg["dt_frac"] * self.cfl(dx)
        steps, dt = steps_for(self.t_end, dt_max)
        if cfg.get("steps_scale"):
            steps, dt = steps * cfg["steps_scale"], dt / cfg["steps_scale"]
        every = max(1, round(steps / (self.periods * FRAMES_PER_PERIOD)))
        write_scene(os.path.join(folder, "scene.toml"), dx, size, dt, steps, self.E, self.nu)
        start = state_of(parts)
        moment = moment_of(cfg["order"], dx, affine)

        def analyse(folder):
            cos_kx = [math.cos(self.k * Xp) for Xp in X]
            mass_w = start["mass"]
            norm = sum(mm * cx * cx for mm, cx in zip(mass_w, cos_kx))
            ts, amps = [0.0], [sum(mm * v * cx for mm, v, cx in zip(mass_w, start["vx"], cos_kx)) / norm]
            for s in range(every, steps + 1, every):
                vx = read_column(os.path.join(folder, "frames", f"frame_{s:06d}.csv"), "vx")
                ts.append(s * dt)
                amps.append(sum(mm * v * cx for mm, v, cx in zip(mass_w, vx, cos_kx)) / norm)
            zeros = zero_crossings(ts, amps)
            # Fewer than two crossings (PIC at a coarse dx and a small dt damps the mode out
            # before it swings back): no period, and no period_error row.
            period = 2 * (zeros[-1] - zeros[0]) / (len(zeros) - 1) if len(zeros) >= 2 else None
            end = read_particles(os.path.join(folder, "out.csv"), COLUMNS)
            t = steps * dt
            ct = math.cos(self.omega * t)
            sq = 0.0
            for p in range(len(X)):
                ex = self.V * cos_kx[p] * ct
                sq += (end["vx"][p] - ex) ** 2 + end["vy"][p] ** 2 + end["vz"][p] ** 2
            vel = math.sqrt(sq / len(X)) / self.V
            e0 = kinetic_energy(start, moment) + elastic_energy(start, self.E, self.nu)
            e1 = kinetic_energy(end, moment) + elastic_energy(end, self.E, self.nu)
            loss = (e0 - e1) / e0 / (t / self.T)
            return [("velocity_error", vel, "1"), ("period_error", None if period is None else period / self.T - 1, "1"),
                    ("energy_loss_per_period", loss, "1")]

        return Run(dt, steps, every, len(parts), analyse)


class Spin:
    name = "spin"
    E, nu, rho = 0.0, 0.3, 400.0
    radius = 8        # cells
    length = 4        # cells along z
    margin = 4
    omega = 2 * math.pi
    revolutions = 1.0
    base = 1 / 64

    def base_dx(self):
        return self.base

    def set_up(self, cfg, folder):
        dx = cfg["dx"]
        R = self.radius * dx
        t_end = self.revolutions * 2 * math.pi / self.omega
        spread = math.sqrt(1 + (self.omega * t_end) ** 2)  # ballistic: |r(t)| = |r0| sqrt(1 + (omega t)^2)
        half = math.ceil(R * spread / dx) + self.margin
        cz = self.margin + self.length
        size = (2 * half * dx, 2 * half * dx, (self.length + 2 * self.margin) * dx)
        centre = (half * dx, half * dx, 0.0)
        mass = self.rho * dx ** 3 / cfg["ppc"]
        vol = dx ** 3 / cfg["ppc"]
        w = self.omega
        affine = cfg["scheme"] != "pic"
        W = [[0.0, -w, 0.0], [w, 0.0, 0.0], [0.0, 0.0, 0.0]] if affine else [[0.0] * 3 for _ in range(3)]
        parts = []
        for x in lattice((half - self.radius, half - self.radius, self.margin),
                         (half + self.radius, half + self.radius, cz), dx, cfg["ppc"]):
            rx, ry = x[0] - centre[0], x[1] - centre[1]
            if rx * rx + ry * ry < R * R:
                parts.append((x, (-w * ry, w * rx, 0.0), W, identity(), mass, vol))
        write_particles(os.path.join(folder, "particles.csv"), parts)
        vmax = max(math.hypot(p[1][0], p[1][1]) for p in parts)
        steps, dt = steps_for(t_end, cfg["dt_frac"] * cfl_dt(dx, vmax, self.E, self.nu, self.rho))
        write_scene(os.path.join(folder, "scene.toml"), dx, size, dt, steps, self.E, self.nu)
        start = state_of(parts)
        moment = moment_of(cfg["order"], dx, affine)

        def analyse(folder):
            end = read_particles(os.path.join(folder, "out.csv"), COLUMNS)
            L0, L1 = angular_momentum(start, moment, centre), angular_momentum(end, moment, centre)
            k0, k1 = kinetic_energy(start, moment), kinetic_energy(end, moment)
            return [("angular_momentum_error", math.dist(L0, L1) / math.hypot(*L0), "1"),
                    ("kinetic_energy_error", k1 / k0 - 1, "1")]

        return Run(dt, steps, 0, len(parts), analyse)


class FreeFall:
    name = "free_fall"
    E, nu, rho = 1e4, 0.3, 400.0
    g = -9.8
    block = 4
    margin = 4
    t_end = 0.25
    base = 1 / 32

    def base_dx(self):
        return self.base

    def set_up(self, cfg, folder):
        dx = cfg["dx"]
        fall = math.ceil(0.5 * abs(self.g) * self.t_end ** 2 / dx) + 2
        m, b = self.margin, self.block
        size = ((b + 2 * m) * dx, (b + fall + 2 * m) * dx, (b + 2 * m) * dx)
        mass = self.rho * dx ** 3 / cfg["ppc"]
        vol = dx ** 3 / cfg["ppc"]
        zero = [[0.0] * 3 for _ in range(3)]
        parts = [(x, (0.0, 0.0, 0.0), zero, identity(), mass, vol)
                 for x in lattice((m, m + fall, m), (m + b, m + fall + b, m + b), dx, cfg["ppc"])]
        write_particles(os.path.join(folder, "particles.csv"), parts)
        steps, dt = steps_for(self.t_end, cfg["dt_frac"] * cfl_dt(dx, 0.0, self.E, self.nu, self.rho))
        write_scene(os.path.join(folder, "scene.toml"), dx, size, dt, steps, self.E, self.nu, (0.0, self.g, 0.0))

        def analyse(folder):
            end = read_particles(os.path.join(folder, "out.csv"), ["x", "y", "z"])
            drop = self.g * dt * dt * steps * (steps + 1) / 2
            err = 0.0
            for p, (x, *_rest) in enumerate(parts):
                err = max(err, abs(end["x"][p] - x[0]), abs(end["y"][p] - (x[1] + drop)), abs(end["z"][p] - x[2]))
            return [("position_error", err, "m")]

        return Run(dt, steps, 0, len(parts), analyse)


# --- the sweep ---------------------------------------------------------------------------

def configurations(quick, bar, spin, fall):
    """(problem object, problem name, cfg) in run order."""
    out = []

    def add(problem, name, **changes):
        cfg = dict(BASELINE, dx=problem.base_dx())
        cfg.update(changes)
        out.append((problem, name, cfg))

    def one_at_a_time(problem, schemes=("pic", "apic", "polypic"), orders=(3,), precisions=("f64",),
                      dts=DT_FRACTIONS, ppcs=PPCS):
        add(problem, problem.name)
        for s in schemes:
            add(problem, problem.name, scheme=s)
        for o in orders:
            add(problem, problem.name, order=o)
        for p in precisions:
            add(problem, problem.name, precision=p)
        for f in dts:
            add(problem, problem.name, dt_frac=f)
        for n in ppcs:
            add(problem, problem.name, ppc=n)

    if quick:
        # Small versions: the bar at dx = L / 16, a thinner cylinder, three dx levels.
        bar.base_cells = 16
        spin.radius, spin.length = 4, 2
        add(bar, "bar")
        add(bar, "bar", order=COMPACT, precision="f64")
        one_at_a_time(spin, dts=(), ppcs=(), orders=(), precisions=())
        add(spin, "spin", order=COMPACT, precision="f64")
        add(fall, "free_fall")
        add(fall, "free_fall", precision="f64")
        levels = (8, 16, 32)
        fine = bar.L / levels[-1]
        for n in levels:
            add(bar, "bar_dx", precision="f64", dx=bar.L / n, dt_fixed=0.25 * bar.cfl(fine))
        for scale in (1, 2):
            add(bar, "bar_dt", precision="f64", dt_frac=0.5, steps_scale=scale)
        return out

    # The bar: the scheme x order x precision grid (the baseline among them), dt and ppc.
    for s in SCHEMES:
        for o in ORDERS:
            for p in PRECISIONS:
                add(bar, "bar", scheme=s, order=o, precision=p)
    add(bar, "bar", order=COMPACT, precision="f64")  # the compact kernel: ref-mls-ck, double only
    for f in DT_FRACTIONS:
        add(bar, "bar", dt_frac=f)
    for n in PPCS:
        add(bar, "bar", ppc=n)
    one_at_a_time(spin)
    one_at_a_time(fall)
    add(spin, "spin", order=COMPACT, precision="f64")
    add(fall, "free_fall", order=COMPACT, precision="f64")
    # Convergence in dx: the baseline in f32 and f64, and in f64 the other schemes with a
    # variant fast enough (PolyPIC's are 30 times slower) and cubic MLS.
    levels = (8, 16, 32, 64, 128)
    fine = bar.L / levels[-1]
    for knobs in (dict(precision="f32"), dict(precision="f64"), dict(precision="f64", scheme="apic"),
                  dict(precision="f64", scheme="pic"), dict(precision="f64", order=3),
                  dict(precision="f64", order=COMPACT)):
        for n in levels:
            add(bar, "bar_dx", dx=bar.L / n, dt_fixed=0.25 * bar.cfl(fine), **knobs)
    for p in PRECISIONS:
        for scale in (1, 2, 4, 8, 16):
            add(bar, "bar_dt", precision=p, dt_frac=0.5, steps_scale=scale)
    return out


def describe(name, cfg, variant=None):
    dt = f"dt {cfg['dt_fixed']:.3g} s" if cfg.get("dt_fixed") else f"dt {cfg['dt_frac'] / cfg.get('steps_scale', 1):g} CFL"
    return (f"{name} {cfg['scheme']} order {cfg['order']} {cfg['precision']}"
            f"{' (' + variant + ')' if variant else ''}, {dt}, dx {cfg['dx']:g}, {cfg['ppc']} ppc")


def run_one(simulate, problem, name, cfg, variant, folder, threads):
    os.makedirs(folder)
    run = problem.set_up(cfg, folder)
    cmd = [simulate, os.path.join(folder, "scene.toml"), f"--variant={variant['name']}",
           f"--out={os.path.join(folder, 'out.csv')}", f"--report={os.path.join(folder, 'report.json')}",
           f"--threads={threads}", "--quiet"]
    if run.every:
        os.makedirs(os.path.join(folder, "frames"))
        cmd += [f"--every={run.every}", f"--frames={os.path.join(folder, 'frames')}"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise Failure(f"{describe(name, cfg, variant['name'])}: simulate exited {r.returncode}:\n"
                      f"  {' '.join(cmd)}\n  {r.stderr.strip()}")
    with open(os.path.join(folder, "report.json")) as f:
        report = json.load(f)
    metrics = run.analyse(folder)
    frac = cfg["dt_frac"] / cfg.get("steps_scale", 1) if not cfg.get("dt_fixed") else run.dt / problem.cfl(cfg["dx"])
    rows = []
    for metric, value, unit in metrics:
        if value is None:
            print(f"accuracy: {describe(name, cfg, variant['name'])}: no {metric} (the modal amplitude crosses zero "
                  "fewer than twice: overdamped)", flush=True)
            continue
        if not math.isfinite(value):
            raise Failure(f"{describe(name, cfg, variant['name'])}: {metric} is {value}")
        rows.append({
            "problem": name, "metric": metric, "value": repr(value), "unit": unit,
            "scheme": cfg["scheme"], "order": cfg["order"], "precision": cfg["precision"],
            "variant": variant["name"], "impl": variant["impl"], "dt": repr(run.dt),
            "dt_cfl_fraction": f"{frac:.6g}", "dx": repr(cfg["dx"]), "ppc": cfg["ppc"],
            "particles": run.particles, "steps": run.steps, "end_time": repr(run.dt * run.steps),
            "ns_per_particle_step": repr(report["ns_per_particle_step_median"]), "wall_s": repr(report["wall_s"]),
            "threads": report["threads"], "cpu": report["cpu"], "compiler": report["compiler"],
            "flags": report["flags"], "git_revision": report["git_revision"], "date": report["date"]})
    return rows, metrics, report


def write_csv_atomically(path, rows):
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise Failure(f"--out: folder '{folder}' does not exist")
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=os.path.basename(path) + ".tmp-")
    try:
        with os.fdopen(fd, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=OUT_COLUMNS, lineterminator="\n")
            w.writeheader()
            w.writerows(rows)
        os.chmod(tmp, 0o644)  # mkstemp makes it 0600
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main():
    ap = argparse.ArgumentParser(description="Accuracy against time of the MPM knobs on problems with known answers "
                                 "(docs/design.md §8); writes a tidy CSV.")
    ap.add_argument("--quick", action="store_true", help="a handful of small runs (for the test)")
    ap.add_argument("--out", default=os.path.join(ROOT, "results", "accuracy.csv"))
    ap.add_argument("--simulate", default=os.path.join(ROOT, "build", "release", "bench", "simulate"))
    ap.add_argument("--bench", default=os.path.join(ROOT, "build", "release", "bench", "bench"))
    ap.add_argument("--threads", type=int, default=1, help="simulate --threads (default 1)")
    ap.add_argument("--problems", default="", help="comma list: only these problems (bar,bar_dx,bar_dt,spin,free_fall)")
    ap.add_argument("--keep", default="", help="keep the runs' files in this folder (must not exist)")
    args = ap.parse_args()

    try:
        for tool in (args.simulate, args.bench):
            if not os.access(tool, os.X_OK):
                raise Failure(f"'{tool}' is not an executable (build first: cmake --build --preset release)")
        out_folder = os.path.dirname(os.path.abspath(args.out))
        if not os.path.isdir(out_folder):
            raise Failure(f"--out: folder '{out_folder}' does not exist")
        variants = list_variants(args.bench)
        configs = configurations(args.quick, Bar(), Spin(), FreeFall())
        if args.problems:
            only = set(args.problems.split(","))
            unknown = only - {"bar", "bar_dx", "bar_dt", "spin", "free_fall"}
            if unknown:
                raise Failure(f"--problems: unknown problem(s) {', '.join(sorted(unknown))}")
            configs = [c for c in configs if c[1] in only]
        work = args.keep or tempfile.mkdtemp(prefix="mpm-accuracy-")
        if args.keep:
            os.makedirs(work)
        rows, skipped = [], set()
        start = time.monotonic()
        try:
            for i, (problem, name, cfg) in enumerate(configs, 1):
                v = pick_variant(variants, cfg["scheme"], cfg["order"], cfg["precision"])
                if v is None:
                    key = (cfg["scheme"], cfg["order"], cfg["precision"])
                    if key not in skipped:
                        print(f"accuracy: skip {cfg['scheme']} order {cfg['order']} {cfg['precision']}: no variant",
                              flush=True)
                        skipped.add(key)
                    continue
                t0 = time.monotonic()
                new, metrics, report = run_one(args.simulate, problem, name, cfg, v, os.path.join(work, f"run{i:03d}"),
                                               args.threads)
                rows += new
                shown = ", ".join(f"{m} {val:.3g}" for m, val, _ in metrics if val is not None)
                print(f"accuracy: [{i}/{len(configs)}] {describe(name, cfg, v['name'])}: {new[0]['steps']} steps, "
                      f"{report['wall_s']:.2f} s ({report['ns_per_particle_step_median']:.0f} ns/particle-step); "
                      f"{shown} [{time.monotonic() - t0:.1f} s]", flush=True)
        finally:
            if not args.keep:
                shutil.rmtree(work, ignore_errors=True)
        if not rows:
            raise Failure("no configuration ran")
        write_csv_atomically(args.out, rows)
        print(f"accuracy: wrote {len(rows)} rows to {args.out} in {time.monotonic() - start:.0f} s", flush=True)
    except Failure as e:
        print(f"accuracy: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
