#!/usr/bin/env python3
"""Self-checks of tests/mpm_reference.py, the independent Python model of docs/design.md §2 and 8,
on properties that follow from the equations alone (no C++ involved):
  - PolyPIC with its 23 higher modes dropped is MLS-MPM (1e-12), and full PolyPIC from zero
    higher modes matches MLS for one step, then differs;
  - a rigidly spinning stress-free body (E = 0): APIC, MLS and PolyPIC keep the angular
    momentum, affine part included (1e-6 relative over 20 steps), PIC loses it;
  - cubic (and quadratic) weights: partition of unity, first and second moments, gradients;
  - PolyPIC's G2P reproduces a grid velocity field in the span of its 27 modes;
  - PolyPIC's drop rule at fx = 0.5 exactly (a cell-centre particle) gives no NaN;
  - materials (docs/design.md §9): the SVD's sign convention (det U = det V = +1, sigma_2 < 0 only
    for det F < 0); every model's tau equals a central difference of its energy times F^T,
    and is objective (tau(Q F) = Q tau(F) Q^T); fluid's projection keeps J; snow's keeps
    jp det F_E (the volume of F_E F_P) and clamps; sand's keeps tr(eps) on the cone, lands on
    the yield surface, and keeps jp det F_E at the tip; states inside come back unchanged;
  - colliders: poses at t (Rodrigues), a sticky node takes v + w x (x - c(t)), slip removes
    the approaching normal velocity and applies Coulomb friction, nodes leaving or outside
    are untouched, the box's normal; the grid update's order (damping, colliders in order,
    the domain boundary last); the jp column read and written.
Runs in a few seconds: python3 tests/test_reference_model.py
"""
import math
import os
import random
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mpm_reference as ref  # noqa: E402

MEASURED = []  # (what, value) lines printed at the end


def random_rows(n, dx, seed, lo=0.3, hi=0.7):
    rng = random.Random(seed)
    V = dx ** 3 / 8
    rows = []
    for _ in range(n):
        row = {"x": rng.uniform(lo, hi), "y": rng.uniform(lo, hi), "z": rng.uniform(lo, hi),
               "vx": rng.uniform(-1, 1), "vy": rng.uniform(-1, 1), "vz": rng.uniform(-1, 1),
               "mass": 400 * V, "volume": V}
        for r in range(3):
            for c in range(3):
                row[f"c{r}{c}"] = rng.uniform(-2, 2)
                row[f"f{r}{c}"] = (1.0 if r == c else 0.0) + rng.uniform(-0.1, 0.1)
        rows.append(row)
    return rows


def run(rows, scheme, order, steps, dx, dt=1e-4, E=1e4, nu=0.3, gravity=(0.0, -9.8, 0.0), boundary="slip",
        **kw):
    ps = [ref.from_row(r) for r in rows]
    for _ in range(steps):
        ref.step(ps, scheme, dx, dt, E, nu, list(gravity), boundary, [0, 0, 0], [1, 1, 1], order=order, **kw)
    return ps


def max_rel_dev(a, b):
    """Largest deviation per quantity (x, v, C, F) relative to that quantity's largest value."""
    worst = 0.0
    for get in (lambda p: p.x, lambda p: p.v, lambda p: sum(p.C, []), lambda p: sum(p.F, [])):
        diff = max(abs(s - t) for pa, pb in zip(a, b) for s, t in zip(get(pa), get(pb)))
        scale = max(max(abs(t) for pb in b for t in get(pb)), 1e-300)
        worst = max(worst, diff / scale)
    return worst


def angular_momentum(ps, dx, order):
    """L = sum_p m_p x_p x v_p + sum_p m_p (B_21 - B_12, B_02 - B_20, B_10 - B_01), B_p =
    C_p D_p with D_p = D0 I, D0 = dx^2/4 (quadratic) or dx^2/3 (cubic), or the compact
    kernel's per-particle M_p (order 1): the affine part sum_i N_i m_p (x_i - x_p) x C_p (x_i - x_p)."""
    L = [0.0, 0.0, 0.0]
    for p in ps:
        x, v, C = p.x, p.v, p.C
        if order == ref.COMPACT:
            M, _ = ref.compact_moment(ref.compact_nodes(x, dx))
            B = [[sum(C[r][k] * M[k][c] for k in range(3)) for c in range(3)] for r in range(3)]
        else:
            D0 = dx * dx / (4.0 if order == 2 else 3.0)
            B = [[D0 * C[r][c] for c in range(3)] for r in range(3)]
        cross = [x[1] * v[2] - x[2] * v[1], x[2] * v[0] - x[0] * v[2], x[0] * v[1] - x[1] * v[0]]
        affine = [B[2][1] - B[1][2], B[0][2] - B[2][0], B[1][0] - B[0][1]]
        for k in range(3):
            L[k] += p.m * (cross[k] + affine[k])
    return L


class PolyPicIsMlsWithLinearModes(unittest.TestCase):
    def test_linear_modes_equal_mls(self):
        dx = 0.05
        rows = random_rows(30, dx, seed=11)
        for order in (2, 3):
            mls = run(rows, "mls", order, 3, dx)
            poly = run(rows, "polypic", order, 3, dx, polypic_modes="linear")
            dev = max_rel_dev(poly, mls)
            MEASURED.append((f"polypic(linear) vs mls, order {order}, 3 steps: max rel. dev", dev))
            self.assertLess(dev, 1e-12)
            self.assertTrue(all(c == 0.0 for p in poly for r in ref.HIGHER for c in p.poly[r]))

    def test_full_polypic_from_zero_modes(self):
        """Higher modes start at 0: step 1 is MLS (they only enter P2G); from step 2 they matter."""
        dx = 0.05
        rows = random_rows(30, dx, seed=12)
        for order in (2, 3):
            dev1 = max_rel_dev(run(rows, "polypic", order, 1, dx), run(rows, "mls", order, 1, dx))
            poly2 = run(rows, "polypic", order, 2, dx)
            dev2 = max_rel_dev(poly2, run(rows, "mls", order, 2, dx))
            MEASURED.append((f"polypic vs mls, order {order}: 1 step / 2 steps", f"{dev1:.2e} / {dev2:.2e}"))
            self.assertLess(dev1, 1e-12)
            self.assertGreater(dev2, 1e-9)
            self.assertTrue(any(c != 0.0 for p in poly2 for r in ref.HIGHER for c in p.poly[r]))


class AngularMomentum(unittest.TestCase):
    def test_spinning_body(self):
        dx, dt, steps = 0.1, 0.01, 20
        omega = [0.3, -0.5, 1.0]
        centre = [0.5, 0.5, 0.5]
        rng = random.Random(5)
        rows = []
        while len(rows) < 40:
            r = [rng.uniform(-0.3, 0.3) for _ in range(3)]
            if sum(t * t for t in r) > 0.3 ** 2:
                continue
            v = [omega[1] * r[2] - omega[2] * r[1], omega[2] * r[0] - omega[0] * r[2],
                 omega[0] * r[1] - omega[1] * r[0]]
            W = [[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]], [-omega[1], omega[0], 0.0]]
            row = {"x": centre[0] + r[0], "y": centre[1] + r[1], "z": centre[2] + r[2],
                   "vx": v[0], "vy": v[1], "vz": v[2], "mass": 1.0, "volume": dx ** 3 / 8}
            for a in range(3):
                for b in range(3):
                    row[f"c{a}{b}"] = W[a][b]  # the rigid rotation's velocity gradient
                    row[f"f{a}{b}"] = 1.0 if a == b else 0.0
            rows.append(row)
        # the B-splines with every scheme, and the compact kernel (mls only)
        cases = [(o, sc) for o in (2, 3) for sc in ("pic", "apic", "mls", "polypic")] + [(ref.COMPACT, "mls")]
        for order, scheme in cases:
            ps = [ref.from_row(r) for r in rows]
            if scheme == "pic":  # PIC's particles carry no affine field
                for p in ps:
                    p.C = [[0.0] * 3 for _ in range(3)]
            L0 = angular_momentum(ps, dx, order)
            for _ in range(steps):
                ref.step(ps, scheme, dx, dt, 0.0, 0.3, [0.0, 0.0, 0.0], "none", [0, 0, 0], [1, 1, 1],
                         order=order)
            L = angular_momentum(ps, dx, order)
            rel = math.dist(L, L0) / math.hypot(*L0)
            MEASURED.append((f"angular momentum change, {scheme}, order {order}, {steps} steps", rel))
            if scheme == "pic":
                self.assertGreater(rel, 1e-2)
            else:
                self.assertLess(rel, 1e-6)


class Weights(unittest.TestCase):
    def check(self, fn, n, lo, second, seed):
        """Worst error of the moment identities and of dw against a finite difference of w."""
        rng = random.Random(seed)
        moments = derivative = 0.0
        for k in range(1000):
            fx = lo if k == 0 else rng.uniform(lo, lo + 1.0)
            w, dw = fn(fx)
            self.assertEqual(len(w), n)
            self.assertTrue(all(t >= 0.0 for t in w))
            checks = [sum(w) - 1.0,                                          # partition of unity
                      sum(wa * (a - fx) for a, wa in enumerate(w)),          # first moment 0
                      sum(wa * (a - fx) ** 2 for a, wa in enumerate(w)) - second,
                      sum(dw),                                               # d/dfx of the above
                      sum(da * (a - fx) for a, da in enumerate(dw)) - 1.0]
            moments = max(moments, max(abs(c) for c in checks))
            h = 1e-6
            if lo + h <= fx <= lo + 1.0 - h:
                wp, wm = fn(fx + h)[0], fn(fx - h)[0]
                derivative = max(derivative, max(abs((wp[a] - wm[a]) / (2 * h) - dw[a]) for a in range(n)))
        return moments, derivative

    def test_cubic(self):
        moments, derivative = self.check(ref.cubic_weights, 4, 1.0, 1.0 / 3.0, seed=3)
        MEASURED.append(("cubic weights, 1000 random fx: moments / dw vs central difference",
                         f"{moments:.2e} / {derivative:.2e}"))
        self.assertLess(moments, 1e-14)
        self.assertLess(derivative, 1e-8)

    def test_quadratic(self):
        moments, derivative = self.check(ref.weights, 3, 0.5, 0.25, seed=4)
        MEASURED.append(("quadratic weights, 1000 random fx: moments / dw vs central difference",
                         f"{moments:.2e} / {derivative:.2e}"))
        self.assertLess(moments, 1e-14)
        self.assertLess(derivative, 1e-8)

    def test_cubic_spline_values(self):
        self.assertAlmostEqual(ref.cubic_N(0.0), 2.0 / 3.0, places=15)
        self.assertAlmostEqual(ref.cubic_N(1.0), 1.0 / 6.0, places=15)
        self.assertAlmostEqual(ref.cubic_N(-1.5), 1.0 / 48.0, places=15)
        self.assertEqual(ref.cubic_N(2.0), 0.0)
        self.assertAlmostEqual(ref.cubic_dN(1.0), -0.5, places=15)
        self.assertAlmostEqual(ref.cubic_dN(-1.0), 0.5, places=15)

    def test_cubic_stencil(self):
        """base = floor(X - 1), fx in [1, 2), also for negative X."""
        p = ref.Particle()
        for x in (0.0, 0.37, -0.2, 0.5, 1.0 - 1e-12):
            p.x = [x, x, x]
            base, fxs, w, dw = ref.stencil(p, 10.0, order=3)
            self.assertEqual(base[0], math.floor(x * 10.0 - 1.0))
            self.assertTrue(1.0 <= fxs[0] < 2.0)
            self.assertEqual(len(w[0]), 4)


class PolyPicModes(unittest.TestCase):
    def test_modes_orthogonal(self):
        rng = random.Random(7)
        for order, lo in ((2, 0.5), (3, 1.0)):
            fn = ref.weights if order == 2 else ref.cubic_weights
            worst = 0.0
            for _ in range(200):
                fx = rng.uniform(lo, lo + 1.0)
                w, _ = fn(fx)
                d = [(a - fx) * 0.1 for a in range(len(w))]
                table, gnorm = ref.axis_modes(w, d)
                for j in range(3):
                    for k in range(j):
                        worst = max(worst, abs(sum(wa * sj * sk for wa, sj, sk in zip(w, table[j], table[k]))))
                self.assertAlmostEqual(gnorm, sum(wa * ga * ga for wa, ga in zip(w, table[2])), places=18)
            MEASURED.append((f"order {order}: largest weighted inner product of two modes (dx 0.1)", worst))
            self.assertLess(worst, 1e-15)

    def test_reproduces_span(self):
        """A grid field that is a tensor-product polynomial of degree <= 2 per axis is in the
        span of the 27 modes: G2P's coefficients rebuild it at every node of the stencil."""
        dx = 0.1
        rng = random.Random(9)
        coeffs = [[rng.uniform(-1, 1) for _ in ref.MODES] for _ in range(3)]

        def field(x):
            return [sum(a * x[0] ** kx * x[1] ** ky * x[2] ** kz for a, (kx, ky, kz) in zip(coeffs[c], ref.MODES))
                    for c in range(3)]

        for order in (2, 3):
            worst = 0.0
            for _ in range(5):
                p = ref.from_row(random_rows(1, dx, seed=rng.randrange(1 << 30))[0])
                base, fxs, w, dw = ref.stencil(p, 1.0 / dx, order)
                vel = {}
                for i, off, N, d, g in ref.nodes(base, fxs, w, dw, dx, 1.0 / dx):
                    vel[i] = field([i[0] * dx, i[1] * dx, i[2] * dx])
                x_before = list(p.x)
                ref.g2p([p], vel, "polypic", dx, 1e-4, order)
                p.x = x_before  # evaluate the modes where G2P did
                tables, _ = ref.polypic_axes(fxs, w, dx)
                coef = ref.polypic_coefficients(p)
                scale = max(abs(t) for vi in vel.values() for t in vi)
                for i, off, N, d, g in ref.nodes(base, fxs, w, dw, dx, 1.0 / dx):
                    s = ref.mode_values(tables, off)
                    for c in range(3):
                        u = sum(coef[r][c] * s[r] for r in range(len(ref.MODES)))
                        worst = max(worst, abs(u - vel[i][c]) / scale)
            MEASURED.append((f"order {order}: PolyPIC rebuilds a degree-2 tensor field, worst rel. error", worst))
            self.assertLess(worst, 1e-9)


class PolyPicDropRule(unittest.TestCase):
    def test_cell_centre(self):
        """fx = 0.5 exactly (dx a power of two, so x / dx is exact): the far weight is 0, g has
        norm 0 on every axis, every mode with a g is dropped, nothing is NaN."""
        dx = 1.0 / 64
        rows = random_rows(1, dx, seed=21)
        rows[0].update({"x": 20.5 * dx, "y": 31.5 * dx, "z": 40.5 * dx})
        p = ref.from_row(rows[0])
        _, fxs, w, _ = ref.stencil(p, 1.0 / dx, 2)
        self.assertEqual(fxs, [0.5, 0.5, 0.5])
        self.assertEqual([wa[2] for wa in w], [0.0, 0.0, 0.0])
        self.assertEqual(ref.polypic_axes(fxs, w, dx)[1], [True, True, True])
        ps = [p]
        ref.step(ps, "polypic", dx, 1e-4, 1e4, 0.3, [0, -9.8, 0], "none", [0, 0, 0], [1, 1, 1])
        values = p.x + p.v + sum(p.C, []) + sum(p.F, []) + [c for r in ref.HIGHER for c in p.poly[r]]
        self.assertTrue(all(math.isfinite(t) for t in values))
        for r in ref.HIGHER:  # modes with a g are dropped; d_x d_y, d_x d_y d_z ... are not
            if 2 in ref.MODES[r]:
                self.assertEqual(p.poly[r], [0.0, 0.0, 0.0])
            else:
                self.assertTrue(any(c != 0.0 for c in p.poly[r]))
        # Steps after it moved off the centre: finite, and its g modes come back.
        for _ in range(3):
            ref.step(ps, "polypic", dx, 1e-2, 1e4, 0.3, [0, -9.8, 0], "none", [0, 0, 0], [1, 1, 1])
        values = p.x + p.v + sum(p.C, []) + sum(p.F, []) + [c for r in ref.HIGHER for c in p.poly[r]]
        self.assertTrue(all(math.isfinite(t) for t in values))

    def test_one_axis_on_centre(self):
        """Only y at a cell centre: modes with g along y are 0, the others are not."""
        dx = 1.0 / 64
        rows = random_rows(8, dx, seed=22)
        for k, row in enumerate(rows):  # neighbours, so that the grid field is not trivial
            row.update({"x": (20.3 + 0.2 * k) * dx, "y": (31.5 if k == 0 else 31.1 + 0.1 * k) * dx,
                        "z": (40.2 + 0.15 * k) * dx})
        ps = run(rows, "polypic", 2, 1, dx, boundary="none")
        p = ps[0]
        # G2P ran at y = 31.5 dx; it moved by dt v afterwards.
        for r in ref.HIGHER:
            values = p.poly[r]
            self.assertTrue(all(math.isfinite(c) for c in values))
            if ref.MODES[r][1] == 2:
                self.assertEqual(values, [0.0, 0.0, 0.0])
            else:
                self.assertTrue(any(c != 0.0 for c in values))

    def test_issue8_particle(self):
        """The particle of issue 8, (40.5, 43.5, 58.5) dx with dx 0.008: fx within rounding of 0.5."""
        rows = random_rows(1, 0.008, seed=23)
        rows[0].update({"x": 0.324, "y": 0.34800000000000003, "z": 0.468})
        for order in (2, 3):
            ps = run(rows, "polypic", order, 3, 0.008)
            values = ps[0].x + ps[0].v + sum(ps[0].C, []) + sum(ps[0].F, [])
            values += [c for r in ref.HIGHER for c in ps[0].poly[r]]
            self.assertTrue(all(math.isfinite(t) for t in values))


class Pic(unittest.TestCase):
    def test_pic_keeps_c_zero_and_ignores_it(self):
        dx = 0.05
        rows = random_rows(20, dx, seed=31)
        pic = run(rows, "pic", 2, 2, dx)
        self.assertTrue(all(c == 0.0 for p in pic for row in p.C for c in row))
        zero_c = [dict(r, **{f"c{a}{b}": 0.0 for a in range(3) for b in range(3)}) for r in rows]
        # PIC ignores C_p; with C_p = 0 its first P2G is APIC's.
        self.assertEqual(max_rel_dev(run(rows, "pic", 2, 1, dx), run(zero_c, "pic", 2, 1, dx)), 0.0)
        apic = run(zero_c, "apic", 2, 1, dx)
        pic1 = run(zero_c, "pic", 2, 1, dx)
        for a, b in zip(pic1, apic):
            self.assertEqual(a.v, b.v)
            self.assertEqual(a.F, b.F)
            self.assertEqual(a.x, b.x)


# ---- materials (docs/design.md §9) ---------------------------------------------------------------------

def random_F(rng, strain=0.15, angle=1.0):
    """A random rotation (up to angle rad) times I + a random matrix with entries up to strain."""
    axis = np.array([rng.gauss(0, 1) for _ in range(3)])
    Q = ref.rodrigues(axis / np.linalg.norm(axis), rng.uniform(0, angle))
    return Q @ (np.eye(3) + np.array([[rng.uniform(-strain, strain) for _ in range(3)] for _ in range(3)]))


def rotation_with_angle(rng, angle):
    axis = np.array([rng.gauss(0, 1) for _ in range(3)])
    return ref.rodrigues(axis / np.linalg.norm(axis), angle)


class Svd(unittest.TestCase):
    def check(self, F):
        U, s, V = ref.svd_signed(F)
        self.assertAlmostEqual(np.linalg.det(U), 1.0, places=12)
        self.assertAlmostEqual(np.linalg.det(V), 1.0, places=12)
        self.assertLess(np.abs(U @ np.diag(s) @ V.T - F).max(), 1e-13 * max(1.0, np.abs(F).max()))
        self.assertTrue(s[0] >= s[1] >= abs(s[2]))
        self.assertEqual(s[2] < 0, np.linalg.det(F) < 0)
        R = ref.polar_rotation(F)
        self.assertLess(np.abs(R @ R.T - np.eye(3)).max(), 1e-13)
        self.assertAlmostEqual(np.linalg.det(R), 1.0, places=12)
        return U, s, V

    def test_signs(self):
        rng = random.Random(41)
        for _ in range(200):
            self.check(random_F(rng, 0.5, math.pi))
        reflect = np.diag([1.0, 1.0, -1.0])
        for _ in range(50):  # inverted elements: det F < 0, one sign flip, sigma_2 < 0
            self.check(random_F(rng, 0.3, math.pi) @ reflect)
        for F in (np.eye(3), -np.eye(3), np.diag([2.0, 2.0, 1e-9]), np.diag([1.0, -1.0, 1.0]), np.zeros((3, 3))):
            self.check(F)

    def test_polar_of_rotation_times_stretch(self):
        """F = Q S with S symmetric positive: the polar rotation is Q."""
        rng = random.Random(42)
        for _ in range(50):
            Q = rotation_with_angle(rng, rng.uniform(0, 3.0))
            A = np.array([[rng.uniform(-0.2, 0.2) for _ in range(3)] for _ in range(3)])
            S = np.eye(3) + 0.5 * (A + A.T)
            self.assertLess(np.abs(ref.polar_rotation(Q @ S) - Q).max(), 1e-12)


def fd_tau(material, F, jp, h=1e-6):
    """(d psi / dF) F^T by central differences of material.energy."""
    P = np.zeros((3, 3))
    for r in range(3):
        for c in range(3):
            Fp, Fm = F.copy(), F.copy()
            Fp[r, c] += h
            Fm[r, c] -= h
            P[r, c] = (material.energy(Fp, jp) - material.energy(Fm, jp)) / (2 * h)
    return P @ F.T


class MaterialStress(unittest.TestCase):
    def test_tau_is_energy_derivative(self):
        rng = random.Random(51)
        for model in ref.MODELS:
            worst = 0.0
            for k in range(30):
                mat = ref.Material(model, E=1e4, nu=0.3)
                F = random_F(rng, 0.2, math.pi)
                jp = rng.uniform(0.8, 1.2) if model == "snow" else 1.0
                tau = np.array(mat.tau(F.tolist(), jp))
                fd = fd_tau(mat, F, jp)
                worst = max(worst, np.abs(tau - fd).max() / max(np.abs(tau).max(), 1.0))
            MEASURED.append((f"{model}: tau vs central difference of psi times F^T, worst rel.", worst))
            self.assertLess(worst, 1e-6, model)

    def test_objective(self):
        """tau(Q F) = Q tau(F) Q^T for a rotation Q (linear is not objective: skipped)."""
        rng = random.Random(52)
        for model in ref.MODELS[1:]:
            mat = ref.Material(model, E=1e4, nu=0.3)
            worst = 0.0
            for _ in range(30):
                F, Q = random_F(rng, 0.2, 0.5), rotation_with_angle(rng, rng.uniform(0, 3.0))
                t1 = np.array(mat.tau((Q @ F).tolist(), 0.9))
                t2 = Q @ np.array(mat.tau(F.tolist(), 0.9)) @ Q.T
                worst = max(worst, np.abs(t1 - t2).max() / np.abs(t2).max())
            self.assertLess(worst, 1e-10, model)

    def test_rest_state_and_formulas(self):
        """tau(I) = 0 for every model; a few values by hand."""
        for model in ref.MODELS:
            self.assertLess(np.abs(np.array(ref.Material(model).tau(np.eye(3).tolist()))).max(), 1e-12, model)
        mu, lam = ref.lame(1e4, 0.3)
        a = 1.1
        F = np.diag([a, a, a])
        J = a ** 3
        self.assertAlmostEqual(ref.Material("neohookean").tau(F.tolist())[0][0], mu * (a * a - 1) + lam * math.log(J),
                               places=9)
        K = 1e4 / (3 * (1 - 0.6))
        self.assertAlmostEqual(ref.Material("fluid").tau(F.tolist())[1][1], K * J * (J - 1), places=9)
        self.assertAlmostEqual(ref.Material("corotated").tau(F.tolist())[2][2],
                               2 * mu * (a - 1) * a + lam * (J - 1) * J, places=9)
        self.assertAlmostEqual(ref.Material("sand").tau(F.tolist())[0][0],
                               2 * mu * math.log(a) + lam * 3 * math.log(a), places=9)
        # snow: corotated with mu, lambda times exp(xi (1 - jp))
        h = math.exp(10.0 * (1 - 0.95))
        self.assertAlmostEqual(ref.Material("snow").tau(F.tolist(), 0.95)[2][2],
                               h * (2 * mu * (a - 1) * a + lam * (J - 1) * J), places=8)
        self.assertEqual(ref.Material("snow").hardened(1.0), ref.lame(1e4, 0.3))

    def test_guards(self):
        """ln J and ln sigma floored at 1e-6: an inverted F gives a finite stress."""
        F = np.diag([1.0, 1.0, -0.5]).tolist()
        for model in ("neohookean", "sand"):
            tau = ref.Material(model).tau(F)
            self.assertTrue(all(math.isfinite(t) for row in tau for t in row), model)
        mu, lam = ref.lame(1e4, 0.3)
        self.assertAlmostEqual(ref.Material("neohookean").tau(F)[0][0], lam * math.log(1e-6), places=6)


class Projections(unittest.TestCase):
    def test_elastic_models_do_not_project(self):
        F = random_F(random.Random(60)).tolist()
        for model in ("linear", "corotated", "neohookean"):
            self.assertEqual(ref.Material(model).project(F, 0.7), (F, 0.7))

    def test_fluid_keeps_J(self):
        rng = random.Random(61)
        mat = ref.Material("fluid")
        for k in range(50):
            F = random_F(rng, 0.3, math.pi)
            if k % 10 == 0:
                F = F @ np.diag([1.0, 1.0, -1.0])  # J < 0: cbrt is defined there
            Fn, jp = mat.project(F.tolist(), 1.0)
            Fn = np.array(Fn)
            self.assertEqual(jp, 1.0)
            self.assertAlmostEqual(np.linalg.det(Fn), np.linalg.det(F), places=12)
            self.assertLess(np.abs(Fn - Fn[0, 0] * np.eye(3)).max(), 1e-15)  # J^(1/3) I

    def test_snow(self):
        rng = random.Random(62)
        mat = ref.Material("snow")
        lo, hi = 1 - 2.5e-2, 1 + 7.5e-3
        clamped = 0
        for k in range(200):
            U, V = rotation_with_angle(rng, rng.uniform(0, 3)), rotation_with_angle(rng, rng.uniform(0, 3))
            s = np.array([rng.uniform(0.965, 1.015) for _ in range(3)])  # about a quarter inside
            F = U @ np.diag(s) @ V.T
            jp = rng.uniform(0.8, 1.2)
            Fn, jpn = mat.project(F.tolist(), jp)
            Fn = np.array(Fn)
            sn = ref.svd_signed(Fn)[1]
            self.assertTrue(np.all(sn >= lo - 1e-12) and np.all(sn <= hi + 1e-12))
            # the volume of F_E F_P: jp det F_E is kept
            self.assertAlmostEqual(jpn * np.linalg.det(Fn), jp * np.linalg.det(F), places=12)
            if np.all((s >= lo) & (s <= hi)):
                self.assertIs(Fn.tolist() == F.tolist(), True)  # unchanged, exactly
                self.assertEqual(jpn, jp)
            else:
                clamped += 1
                # the singular vectors stay: Fn = U diag(clip(s)) V^T
                self.assertLess(np.abs(Fn - U @ np.diag(np.clip(s, lo, hi)) @ V.T).max(), 1e-12)
        MEASURED.append(("snow: of 200 random F_E, clamped", f"{clamped}"))
        self.assertTrue(50 < clamped < 180, clamped)

    def test_sand(self):
        rng = random.Random(63)
        mat = ref.Material("sand")
        mu, lam = ref.lame(1e4, 0.3)
        cases = {"inside": 0, "cone": 0, "tip": 0}
        for k in range(300):
            U, V = rotation_with_angle(rng, rng.uniform(0, 3)), rotation_with_angle(rng, rng.uniform(0, 3))
            eps = np.array([rng.uniform(-0.08, 0.04) for _ in range(3)])
            F = U @ np.diag(np.exp(eps)) @ V.T
            jp = rng.uniform(0.8, 1.2)
            Fn, jpn = mat.project(F.tolist(), jp)
            Fn = np.array(Fn)
            tr, dev = eps.sum(), eps - eps.mean()
            dgamma = np.linalg.norm(dev) + (3 * lam + 2 * mu) / (2 * mu) * tr * mat.alpha
            e2 = np.log(np.abs(ref.svd_signed(Fn)[1]))
            self.assertAlmostEqual(jpn * np.linalg.det(Fn), jp * np.linalg.det(F), places=12)
            if dgamma <= 0:
                cases["inside"] += 1
                self.assertEqual(Fn.tolist(), F.tolist())
                self.assertEqual(jpn, jp)
            elif tr > 0:
                cases["tip"] += 1
                self.assertLess(np.abs(Fn - U @ V.T).max(), 1e-12)  # sigma = 1
                self.assertAlmostEqual(jpn, jp * math.exp(tr), places=12)
            else:
                cases["cone"] += 1
                self.assertAlmostEqual(e2.sum(), tr, places=12)  # the volume is kept
                self.assertEqual(jpn, jp)
                d2 = e2 - e2.mean()
                # on the yield surface: |eps^| = -(3 lambda + 2 mu) / (2 mu) alpha tr(eps)
                self.assertAlmostEqual(np.linalg.norm(d2), -(3 * lam + 2 * mu) / (2 * mu) * mat.alpha * tr, places=12)
                # the deviatoric direction is kept (the singular values' order may not be)
                self.assertLess(np.abs(np.sort(d2) / np.linalg.norm(d2) - np.sort(dev) / np.linalg.norm(dev)).max(),
                                1e-9)
        MEASURED.append(("sand: of 300 random F_E, inside / cone / tip", "{inside} / {cone} / {tip}".format(**cases)))
        self.assertTrue(all(n > 30 for n in cases.values()), cases)

    def test_alpha(self):
        self.assertAlmostEqual(ref.Material("sand", friction_angle=30.0).alpha,
                               math.sqrt(2 / 3) * 2 * 0.5 / 2.5, places=15)


class ModelSteps(unittest.TestCase):
    def test_jp_column(self):
        rows = random_rows(3, 0.05, seed=70)
        self.assertEqual(ref.from_row(rows[0]).jp, 1.0)  # no jp column: 1
        rows[1]["jp"] = 0.8
        p = ref.from_row(rows[1])
        self.assertEqual(p.jp, 0.8)
        self.assertEqual(ref.to_row(p)["jp"], 0.8)

    def test_linear_model_is_design2(self):
        """model='linear' is the pure-Python docs/design.md §2 path, bit for bit."""
        rows = random_rows(20, 0.05, seed=71)
        a = run(rows, "mls", 2, 2, 0.05)
        b = run(rows, "mls", 2, 2, 0.05, model="linear")
        self.assertEqual(max_rel_dev(a, b), 0.0)

    def test_fluid_step_keeps_isotropy(self):
        rows = random_rows(30, 0.05, seed=72)
        for scheme in ("mls", "apic", "pic", "polypic"):
            for p in run(rows, scheme, 2, 2, 0.05, model="fluid"):
                self.assertLess(max(abs(p.F[r][c] - (p.F[0][0] if r == c else 0.0)) for r in range(3) for c in range(3)),
                                1e-15)

    def test_plastic_steps_finite(self):
        rows = random_rows(30, 0.05, seed=73)
        for model in ("snow", "sand"):
            for order in (2, 3):
                ps = run(rows, "mls", order, 3, 0.05, model=model)
                self.assertTrue(all(math.isfinite(t) for p in ps for t in sum(p.F, []) + [p.jp]))
                self.assertTrue(any(p.jp != 1.0 for p in ps))


# ---- colliders and the grid update -------------------------------------------------------------

class Colliders(unittest.TestCase):
    def test_rodrigues(self):
        R = ref.rodrigues([0.0, 0.0, 2.0], math.pi / 4)  # |w| t = pi / 2 about z
        self.assertLess(np.abs(R @ [1.0, 0.0, 0.0] - [0.0, 1.0, 0.0]).max(), 1e-15)
        self.assertEqual(ref.rodrigues([0.0, 0.0, 0.0], 1.0).tolist(), np.eye(3).tolist())
        rng = random.Random(80)
        for _ in range(20):
            w = [rng.uniform(-5, 5) for _ in range(3)]
            R = ref.rodrigues(w, rng.uniform(0, 1))
            self.assertLess(np.abs(R @ R.T - np.eye(3)).max(), 1e-14)
            self.assertLess(np.abs(R @ w - w).max(), 1e-14)  # the axis stays

    def test_poses_and_inside(self):
        plane = ref.Collider("plane", center=[0, 0.2, 0], normal=[0, 2, 0], velocity=[0, 1, 0])
        self.assertTrue(plane.inside([0.3, 0.2, 0.7], 0.0))            # on it counts
        self.assertFalse(plane.inside([0.3, 0.25, 0.7], 0.0))
        self.assertTrue(plane.inside([0.3, 0.25, 0.7], 0.06))          # it moved up by 0.06
        tilted = ref.Collider("plane", center=[0, 0, 0], normal=[1, 0, 0], angular_velocity=[0, 0, 1])
        n = tilted.normal([0, 0, 0], math.pi / 2)                      # turned to +y
        self.assertLess(np.abs(n - [0, 1, 0]).max(), 1e-15)
        sphere = ref.Collider("sphere", center=[0.5, 0.5, 0.5], radius=0.1, velocity=[1, 0, 0])
        self.assertTrue(sphere.inside([0.69, 0.5, 0.5], 0.1))
        self.assertFalse(sphere.inside([0.69, 0.5, 0.5], 0.0))
        self.assertEqual(sphere.normal([0.5, 0.5, 0.5], 0.0).tolist(), [0.0, 1.0, 0.0])  # at the centre
        box = ref.Collider("box", center=[0, 0, 0], half=[0.3, 0.1, 0.2], angular_velocity=[0, 0, 1])
        self.assertTrue(box.inside([0.25, 0.05, 0.1], 0.0))
        self.assertFalse(box.inside([0.25, 0.05, 0.1], math.pi / 2))   # x axis turned to y: |d_y| = 0.25 > 0.1
        self.assertTrue(box.inside([0.05, 0.25, 0.1], math.pi / 2))

    def test_box_normal(self):
        box = ref.Collider("box", center=[0, 0, 0], half=[0.3, 0.1, 0.2])
        self.assertEqual(box.normal([0.05, -0.08, 0.0], 0.0).tolist(), [0.0, -1.0, 0.0])  # nearest face: -y
        self.assertEqual(box.normal([0.28, 0.0, 0.0], 0.0).tolist(), [1.0, 0.0, 0.0])
        self.assertEqual(box.normal([0.0, 0.0, -0.15], 0.0).tolist(), [0.0, 0.0, -1.0])
        self.assertEqual(box.normal([0.2, 0.0, 0.1], 0.0).tolist(), [1.0, 0.0, 0.0])  # tie x, y, z: the lowest, x
        self.assertEqual(box.normal([0.0, 0.0, 0.0], 0.0).tolist(), [0.0, 1.0, 0.0])  # sign(0) = +1
        turned = ref.Collider("box", center=[0, 0, 0], half=[0.3, 0.1, 0.2], angular_velocity=[0, 0, 1])
        n = turned.normal([0.0, 0.28, 0.0], math.pi / 2)  # the x axis now points along y
        self.assertLess(np.abs(n - [0, 1, 0]).max(), 1e-15)

    def test_sticky(self):
        """A node inside a sticky collider gets the collider's velocity v + w x (x - c(t))."""
        for shape, extra in (("sphere", dict(radius=0.2)), ("box", dict(half=[0.2, 0.2, 0.2])),
                             ("plane", dict(normal=[0, 1, 0]))):
            col = ref.Collider(shape, center=[0.5, 0.5, 0.5], velocity=[1.0, -2.0, 0.5],
                               angular_velocity=[0.0, 0.0, 3.0], surface="sticky", **extra)
            t = 0.01
            x = [0.55, 0.45, 0.5]
            c = np.array([0.5, 0.5, 0.5]) + t * np.array([1.0, -2.0, 0.5])
            expect = np.array([1.0, -2.0, 0.5]) + np.cross([0.0, 0.0, 3.0], np.array(x) - c)
            v = col.apply([7.0, 8.0, 9.0], x, t)
            self.assertLess(np.abs(np.array(v) - expect).max(), 1e-15, shape)
            self.assertEqual(col.apply([7.0, 8.0, 9.0], [0.5, 0.9, 0.5], t), [7.0, 8.0, 9.0])  # outside

    def test_slip(self):
        floor = ref.Collider("plane", center=[0, 0.5, 0], normal=[0, 1, 0], velocity=[0.0, 0.5, 0.0])
        x = [0.3, 0.4, 0.3]
        # approaching (v_rel.n = -2.5 < 0): the normal part goes, the tangential stays
        self.assertEqual(floor.apply([1.0, -2.0, 3.0], x, 0.0), [1.0, 0.5, 3.0])
        # leaving (v_rel.n = 0.5 >= 0) and at rest relative to it: unchanged
        self.assertEqual(floor.apply([1.0, 1.0, 3.0], x, 0.0), [1.0, 1.0, 3.0])
        self.assertEqual(floor.apply([1.0, 0.5, 3.0], x, 0.0), [1.0, 0.5, 3.0])
        # Coulomb friction: |v_t| shrinks by mu |vn|, to 0 at most
        rough = ref.Collider("plane", center=[0, 0.5, 0], normal=[0, 1, 0], friction=0.5)
        v = rough.apply([3.0, -2.0, 4.0], x, 0.0)  # |v_t| = 5, mu |vn| = 1: |v_t| -> 4
        self.assertLess(np.abs(np.array(v) - [2.4, 0.0, 3.2]).max(), 1e-15)
        self.assertEqual(rough.apply([0.3, -2.0, 0.4], x, 0.0), [0.0, 0.0, 0.0])  # stopped
        self.assertEqual(rough.apply([0.0, -2.0, 0.0], x, 0.0), [0.0, 0.0, 0.0])  # |v_t| = 0
        # a rotating sphere: relative to the surface velocity
        ball = ref.Collider("sphere", center=[0, 0, 0], radius=1.0, angular_velocity=[0, 0, 2.0])
        x = [0.0, 0.9, 0.0]  # n = +y, v_c = w x x = (-1.8, 0, 0)
        self.assertLess(np.abs(np.array(ball.apply([0.0, -1.0, 0.0], x, 0.0)) - [0.0, 0.0, 0.0]).max(), 1e-15)

    def test_grid_update_order(self):
        """damping, then the colliders in order, then the domain boundary; empty nodes 0."""
        dx, dt = 0.1, 0.01
        node = (5, 1, 5)  # y = 0.1: within 3 cells of the lower y face, slip boundary there
        mass = {node: 2.0, (5, 5, 5): 0.0}
        mom = {node: [2.0, 4.0, -2.0], (5, 5, 5): [0.0, 0.0, 0.0]}
        g = [0.0, -10.0, 0.0]
        damping = 3.0
        decay = math.exp(-damping * dt)
        plain = [1.0 * decay, (2.0 - 0.1) * decay, -1.0 * decay]
        vel = ref.grid_update(mass, mom, {}, dx, dt, g, "none", [0, 0, 0], [1, 1, 1], damping=damping)
        self.assertLess(max(abs(a - b) for a, b in zip(vel[node], plain)), 1e-15)
        self.assertEqual(vel[(5, 5, 5)], [0.0, 0.0, 0.0])
        # A sticky box moving down, then a slip plane whose normal is +x moving at +3 in x:
        # the node ends with the box's velocity, then the plane's rule on it, then the slip
        # boundary zeroes the y component (pointing out of the domain).
        box = ref.Collider("box", center=[0.5, 0.1, 0.5], half=[0.2, 0.2, 0.2], velocity=[0.0, -1.0, 0.0],
                           surface="sticky")
        wall = ref.Collider("plane", center=[0.9, 0, 0], normal=[1, 0, 0], velocity=[3.0, 0.0, 0.0])
        vel = ref.grid_update(mass, mom, {}, dx, dt, g, "slip", [0, 0, 0], [1, 1, 1], damping=damping,
                              colliders=[box, wall])
        self.assertEqual(vel[node], [3.0, 0.0, 0.0])
        vel = ref.grid_update(mass, mom, {}, dx, dt, g, "none", [0, 0, 0], [1, 1, 1], colliders=[box, wall])
        self.assertEqual(vel[node], [3.0, -1.0, 0.0])
        vel = ref.grid_update(mass, mom, {}, dx, dt, g, "none", [0, 0, 0], [1, 1, 1], colliders=[wall, box])
        self.assertEqual(vel[node], [0.0, -1.0, 0.0])  # the box last wins

    def test_step_time(self):
        """step's t moves the colliders: a sticky plane above the particles at t = 0 holds
        none of their nodes; at a later t it has moved over them."""
        dx = 0.05
        rows = random_rows(10, dx, seed=81, lo=0.45, hi=0.55)
        plane = ref.Collider("plane", center=[0, 0.3, 0], normal=[0, 1, 0], velocity=[0, 1.0, 0], surface="sticky")
        a = [ref.from_row(r) for r in rows]
        ref.step(a, "mls", dx, 1e-4, 1e4, 0.3, [0, 0, 0], "none", [0, 0, 0], [1, 1, 1], colliders=[plane], t=0.0)
        b = [ref.from_row(r) for r in rows]
        ref.step(b, "mls", dx, 1e-4, 1e4, 0.3, [0, 0, 0], "none", [0, 0, 0], [1, 1, 1])
        self.assertEqual(max_rel_dev(a, b), 0.0)
        c = [ref.from_row(r) for r in rows]
        ref.step(c, "mls", dx, 1e-4, 1e4, 0.3, [0, 0, 0], "none", [0, 0, 0], [1, 1, 1], colliders=[plane], t=1.0)
        for p in c:  # every node under the plane at 1.3: the particle moves with it
            self.assertLess(max(abs(p.v[0]), abs(p.v[1] - 1.0), abs(p.v[2])), 1e-12)


if __name__ == "__main__":
    result = unittest.main(exit=False, verbosity=1).result
    for what, value in sorted(MEASURED):
        print(f"  {what}: {value if isinstance(value, str) else f'{value:.2e}'}", file=sys.stderr)
    sys.exit(0 if result.wasSuccessful() else 1)
