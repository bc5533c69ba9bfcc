"""An independent, deliberately plain implementation of DESIGN 2 (one explicit MPM step,
quadratic B-splines, linear elasticity, MLS-MPM or APIC + gradN), in pure Python doubles.

It shares no code with the C++ kernels: it is written from DESIGN.md section 2 alone, keeps
the APIC force f_i in its own grid channel and applies v_i = ((mv)_i + dt f_i) / m_i + dt g
literally, so that it checks the C++ references rather than repeating them.
"""
import math

COLUMNS = ("x,y,z,vx,vy,vz,c00,c01,c02,c10,c11,c12,c20,c21,c22,"
           "f00,f01,f02,f10,f11,f12,f20,f21,f22,mass,volume").split(",")


class Particle:
    __slots__ = ("x", "v", "C", "F", "m", "V")


def from_row(row):
    p = Particle()
    p.x = [row["x"], row["y"], row["z"]]
    p.v = [row["vx"], row["vy"], row["vz"]]
    p.C = [[row[f"c{r}{c}"] for c in range(3)] for r in range(3)]
    p.F = [[row[f"f{r}{c}"] for c in range(3)] for r in range(3)]
    p.m = row["mass"]
    p.V = row["volume"]
    return p


def to_row(p):
    row = {"x": p.x[0], "y": p.x[1], "z": p.x[2], "vx": p.v[0], "vy": p.v[1], "vz": p.v[2],
           "mass": p.m, "volume": p.V}
    for r in range(3):
        for c in range(3):
            row[f"c{r}{c}"] = p.C[r][c]
            row[f"f{r}{c}"] = p.F[r][c]
    return row


def weights(fx):
    return ([0.5 * (1.5 - fx) ** 2, 0.75 - (fx - 1.0) ** 2, 0.5 * (fx - 0.5) ** 2],
            [fx - 1.5, -2.0 * (fx - 1.0), fx - 0.5])


def kirchhoff(F, mu, lam):
    tr = F[0][0] + F[1][1] + F[2][2]
    P = [[mu * (F[r][c] + F[c][r] - (2.0 if r == c else 0.0)) + (lam * (tr - 3.0) if r == c else 0.0)
          for c in range(3)] for r in range(3)]
    return [[sum(P[r][k] * F[c][k] for k in range(3)) for c in range(3)] for r in range(3)]


def stencil(p, inv_dx):
    base, w, dw, fxs = [], [], [], []
    for d in range(3):
        X = p.x[d] * inv_dx
        b = math.floor(X - 0.5)
        fx = X - b
        wd, dwd = weights(fx)
        base.append(b)
        fxs.append(fx)
        w.append(wd)
        dw.append(dwd)
    return base, fxs, w, dw


def nodes(base, fxs, w, dw, dx, inv_dx):
    for a in range(3):
        for b in range(3):
            for c in range(3):
                N = w[0][a] * w[1][b] * w[2][c]
                d = [(a - fxs[0]) * dx, (b - fxs[1]) * dx, (c - fxs[2]) * dx]
                g = [inv_dx * dw[0][a] * w[1][b] * w[2][c], inv_dx * w[0][a] * dw[1][b] * w[2][c],
                     inv_dx * w[0][a] * w[1][b] * dw[2][c]]
                yield (base[0] + a, base[1] + b, base[2] + c), N, d, g


def step(particles, scheme, dx, dt, E, nu, gravity, boundary, origin, size):
    inv_dx = 1.0 / dx
    mu = E / (2.0 * (1.0 + nu))
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    m_inv = 4.0 * inv_dx * inv_dx
    mass, mom, force = {}, {}, {}
    for p in particles:
        base, fxs, w, dw = stencil(p, inv_dx)
        tau = kirchhoff(p.F, mu, lam)
        Q = [[-dt * p.V * m_inv * tau[r][c] + p.m * p.C[r][c] for c in range(3)] for r in range(3)]
        for i, N, d, g in nodes(base, fxs, w, dw, dx, inv_dx):
            mass[i] = mass.get(i, 0.0) + N * p.m
            mv = mom.setdefault(i, [0.0, 0.0, 0.0])
            if scheme == "mls":
                for r in range(3):
                    mv[r] += N * (p.m * p.v[r] + sum(Q[r][k] * d[k] for k in range(3)))
            else:
                f = force.setdefault(i, [0.0, 0.0, 0.0])
                for r in range(3):
                    mv[r] += N * p.m * (p.v[r] + sum(p.C[r][k] * d[k] for k in range(3)))
                    f[r] += -p.V * sum(tau[r][k] * g[k] for k in range(3))
    lo = [math.floor(origin[a] / dx) for a in range(3)]
    hi = [math.ceil((origin[a] + size[a]) / dx) for a in range(3)]
    vel = {}
    for i, m in mass.items():
        if m <= 0:
            vel[i] = [0.0, 0.0, 0.0]
            continue
        f = force.get(i, [0.0, 0.0, 0.0])
        v = [(mom[i][r] + dt * f[r]) / m + dt * gravity[r] for r in range(3)]
        for a in range(3):
            near_lo, near_hi = i[a] - lo[a] < 3, hi[a] - i[a] < 3
            if boundary == "sticky" and (near_lo or near_hi):
                v = [0.0, 0.0, 0.0]
                break
            if boundary == "slip":
                if near_lo and v[a] < 0:
                    v[a] = 0.0
                if near_hi and v[a] > 0:
                    v[a] = 0.0
        vel[i] = v
    for p in particles:
        base, fxs, w, dw = stencil(p, inv_dx)
        v = [0.0, 0.0, 0.0]
        B = [[0.0] * 3 for _ in range(3)]
        G = [[0.0] * 3 for _ in range(3)]
        for i, N, d, g in nodes(base, fxs, w, dw, dx, inv_dx):
            vi = vel.get(i, [0.0, 0.0, 0.0])
            for r in range(3):
                v[r] += N * vi[r]
                for c in range(3):
                    B[r][c] += N * vi[r] * d[c]
                    G[r][c] += vi[r] * g[c]
        p.v = v
        p.C = [[m_inv * B[r][c] for c in range(3)] for r in range(3)]
        L = p.C if scheme == "mls" else G
        p.F = [[p.F[r][c] + dt * sum(L[r][k] * p.F[k][c] for k in range(3)) for c in range(3)] for r in range(3)]
        p.x = [p.x[r] + dt * v[r] for r in range(3)]
