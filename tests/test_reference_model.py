#!/usr/bin/env python3
"""Self-checks of tests/mpm_reference.py, the independent Python model of DESIGN 2 and 8,
on properties that follow from the equations alone (no C++ involved):
  - PolyPIC with its 23 higher modes dropped is MLS-MPM (1e-12), and full PolyPIC from zero
    higher modes matches MLS for one step, then differs;
  - a rigidly spinning stress-free body (E = 0): APIC, MLS and PolyPIC keep the angular
    momentum, affine part included (1e-6 relative over 20 steps), PIC loses it;
  - cubic (and quadratic) weights: partition of unity, first and second moments, gradients;
  - PolyPIC's G2P reproduces a grid velocity field in the span of its 27 modes;
  - PolyPIC's drop rule at fx = 0.5 exactly (a cell-centre particle) gives no NaN.
Runs in a few seconds: python3 tests/test_reference_model.py
"""
import math
import os
import random
import sys
import unittest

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
    """L = sum_p m_p x_p x v_p + sum_p m_p D0 (C_21 - C_12, C_02 - C_20, C_10 - C_01), with
    D_p = D0 I, D0 = dx^2/4 (quadratic) or dx^2/3 (cubic): the affine part
    sum_i N_i m_p (x_i - x_p) x C_p (x_i - x_p)."""
    D0 = dx * dx / (4.0 if order == 2 else 3.0)
    L = [0.0, 0.0, 0.0]
    for p in ps:
        x, v, C = p.x, p.v, p.C
        cross = [x[1] * v[2] - x[2] * v[1], x[2] * v[0] - x[0] * v[2], x[0] * v[1] - x[1] * v[0]]
        affine = [C[2][1] - C[1][2], C[0][2] - C[2][0], C[1][0] - C[0][1]]
        for k in range(3):
            L[k] += p.m * (cross[k] + D0 * affine[k])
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
        for order in (2, 3):
            for scheme in ("pic", "apic", "mls", "polypic"):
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


if __name__ == "__main__":
    result = unittest.main(exit=False, verbosity=1).result
    for what, value in sorted(MEASURED):
        print(f"  {what}: {value if isinstance(value, str) else f'{value:.2e}'}", file=sys.stderr)
    sys.exit(0 if result.wasSuccessful() else 1)
