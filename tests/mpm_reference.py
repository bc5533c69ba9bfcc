"""An independent, deliberately plain implementation of DESIGN 2 and 8 (one explicit MPM
step, linear elasticity), in pure Python doubles.

Schemes (DESIGN 8, "Scheme"):
  mls      MLS-MPM: fused Q_p = -dt V_p M_p^-1 tau_p + m_p C_p, no gradN;
  apic     APIC + gradN (the traditional scheme): affine momentum, force -V_p tau_p gradN_i;
  pic      APIC + gradN with C_p = 0: P2G sends N_i m_p v_p and the gradN force, G2P sets v_p,
           keeps C_p = 0 and updates F_p with sum_i v_i gradN_i^T;
  polypic  MLS-MPM whose particle velocity field has the 27 tensor-product modes of
           1, d, g(d) per axis (Fu et al. 2017); see g2p_polypic and axis_modes below.
Kernel orders (DESIGN 2 and 8, "Kernel order"): 2, quadratic B-splines (27 nodes,
M_p^-1 = 4 inv_dx^2), and 3, cubic B-splines (64 nodes, M_p^-1 = 3 inv_dx^2).

It shares no code with the C++ kernels: it is written from DESIGN.md sections 2 and 8 alone,
keeps the gradN force f_i in its own grid channel and applies v_i = ((mv)_i + dt f_i) / m_i
+ dt g literally, so that it checks the C++ references rather than repeating them.

PolyPIC's particle carries 27 x 3 velocity coefficients: mode 1 is v_p, the modes d_a are
the columns of C_p, and the other 23 modes live in Particle.poly (state beyond the CSV's
columns: 0 when a particle is read from a CSV, kept from step to step).
"""
import math

COLUMNS = ("x,y,z,vx,vy,vz,c00,c01,c02,c10,c11,c12,c20,c21,c22,"
           "f00,f01,f02,f10,f11,f12,f20,f21,f22,mass,volume").split(",")

SCHEMES = ("mls", "apic", "pic", "polypic")
ORDERS = (2, 3)

# PolyPIC's 3D modes s_r, r = (kx, ky, kz): on each axis k = 0 is the constant 1, k = 1 is d,
# k = 2 is g(d). A mode's index in the lists below is 9 kx + 3 ky + kz.
MODES = [(kx, ky, kz) for kx in range(3) for ky in range(3) for kz in range(3)]
CONSTANT = MODES.index((0, 0, 0))                                 # coefficient v_p
LINEAR = [MODES.index(r) for r in ((1, 0, 0), (0, 1, 0), (0, 0, 1))]  # column a of C_p
HIGHER = [r for r in range(len(MODES)) if r != CONSTANT and r not in LINEAR]  # the other 23
DROP = 1e-6  # an axis's g is dropped where sum_a w_a g(d_a)^2 < DROP dx^4 (DESIGN 8)


class Particle:
    __slots__ = ("x", "v", "C", "F", "m", "V", "poly")

    def __init__(self):
        # PolyPIC's 23 higher-mode coefficients (3 components each), by mode index.
        self.poly = {r: [0.0, 0.0, 0.0] for r in HIGHER}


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


# ---- weights -------------------------------------------------------------------------

def weights(fx):
    """Quadratic B-spline weights and their derivatives (in grid units) for fx in [0.5, 1.5):
    nodes base + 0, 1, 2 (DESIGN 2)."""
    return ([0.5 * (1.5 - fx) ** 2, 0.75 - (fx - 1.0) ** 2, 0.5 * (fx - 0.5) ** 2],
            [fx - 1.5, -2.0 * (fx - 1.0), fx - 0.5])


def cubic_N(d):
    """Cubic B-spline: |d|^3/2 - d^2 + 2/3 for |d| < 1, (2 - |d|)^3/6 for 1 <= |d| < 2."""
    q = abs(d)
    if q < 1.0:
        return 0.5 * q ** 3 - q * q + 2.0 / 3.0
    if q < 2.0:
        return (2.0 - q) ** 3 / 6.0
    return 0.0


def cubic_dN(d):
    """The derivative of cubic_N with respect to d."""
    q, sign = abs(d), (1.0 if d >= 0 else -1.0)
    if q < 1.0:
        return sign * (1.5 * q * q - 2.0 * q)
    if q < 2.0:
        return -sign * 0.5 * (2.0 - q) ** 2
    return 0.0


def cubic_weights(fx):
    """Cubic weights and derivatives (grid units) for fx in [1, 2): nodes base + 0..3, with
    d = fx - a, so that N_i(x_p) = N((x_p - x_i) / dx) and dN_i/dx_p = inv_dx N'(d)."""
    return [cubic_N(fx - a) for a in range(4)], [cubic_dN(fx - a) for a in range(4)]


def m_inverse(order, inv_dx):
    """M_p^-1 = D_p^-1: 4 inv_dx^2 (quadratic), 3 inv_dx^2 (cubic) (DESIGN 2)."""
    return (4.0 if order == 2 else 3.0) * inv_dx * inv_dx


def kirchhoff(F, mu, lam):
    tr = F[0][0] + F[1][1] + F[2][2]
    P = [[mu * (F[r][c] + F[c][r] - (2.0 if r == c else 0.0)) + (lam * (tr - 3.0) if r == c else 0.0)
          for c in range(3)] for r in range(3)]
    return [[sum(P[r][k] * F[c][k] for k in range(3)) for c in range(3)] for r in range(3)]


def stencil(p, inv_dx, order=2):
    """Per axis: base node, fx = X - base, weights w[axis][a] and derivatives dw[axis][a]."""
    base, w, dw, fxs = [], [], [], []
    for d in range(3):
        X = p.x[d] * inv_dx
        if order == 2:
            b = math.floor(X - 0.5)
            wd, dwd = weights(X - b)
        else:
            b = math.floor(X - 1.0)
            wd, dwd = cubic_weights(X - b)
        base.append(b)
        fxs.append(X - b)
        w.append(wd)
        dw.append(dwd)
    return base, fxs, w, dw


def nodes(base, fxs, w, dw, dx, inv_dx):
    """Each node of the stencil: index i, offset (a, b, c), N_i, x_i - x_p, gradN_i."""
    n = len(w[0])
    for a in range(n):
        for b in range(n):
            for c in range(n):
                N = w[0][a] * w[1][b] * w[2][c]
                d = [(a - fxs[0]) * dx, (b - fxs[1]) * dx, (c - fxs[2]) * dx]
                g = [inv_dx * dw[0][a] * w[1][b] * w[2][c], inv_dx * w[0][a] * dw[1][b] * w[2][c],
                     inv_dx * w[0][a] * w[1][b] * dw[2][c]]
                yield (base[0] + a, base[1] + b, base[2] + c), (a, b, c), N, d, g


# ---- PolyPIC modes ---------------------------------------------------------------------

def axis_modes(w, d):
    """One axis's modes at its nodes, [1, d, g(d)], and g's norm sum_a w_a g(d_a)^2.

    g is d^2 made orthogonal to 1 and to d under the weights w (Gram-Schmidt; 1 and d are
    already orthogonal, sum_a w_a d_a = 0):
        g(d) = d^2 - (sum w d^2 / sum w) 1 - (sum w d^3 / sum w d^2) d."""
    n0 = sum(w)
    n1 = sum(wa * da * da for wa, da in zip(w, d))
    m2 = n1 / n0
    m3 = sum(wa * da ** 3 for wa, da in zip(w, d)) / n1
    g = [da * da - m2 - m3 * da for da in d]
    return [[1.0] * len(d), list(d), g], sum(wa * ga * ga for wa, ga in zip(w, g))


def polypic_axes(fxs, w, dx):
    """The three axes' mode tables and which axes' g is dropped (norm < DROP dx^4)."""
    tables, dropped = [], []
    for axis in range(3):
        d = [(a - fxs[axis]) * dx for a in range(len(w[axis]))]
        table, gnorm = axis_modes(w[axis], d)
        tables.append(table)
        dropped.append(gnorm < DROP * dx ** 4)
    return tables, dropped


def mode_values(tables, off):
    """s_r(i) for the 27 modes r (in MODES order) at the node with offset off."""
    sx = [tables[0][k][off[0]] for k in range(3)]
    sy = [tables[1][k][off[1]] for k in range(3)]
    sz = [tables[2][k][off[2]] for k in range(3)]
    return [sx[kx] * sy[ky] * sz[kz] for kx, ky, kz in MODES]


def polypic_coefficients(p, modes="all"):
    """The particle's 27 coefficient vectors c_r: v_p, the columns of C_p, and p.poly."""
    c = [None] * len(MODES)
    c[CONSTANT] = list(p.v)
    for a, r in enumerate(LINEAR):
        c[r] = [p.C[0][a], p.C[1][a], p.C[2][a]]
    for r in HIGHER:
        c[r] = list(p.poly[r]) if modes == "all" else [0.0, 0.0, 0.0]
    return c


# ---- the step ----------------------------------------------------------------------------

def p2g(particles, scheme, dx, dt, E, nu, order=2, polypic_modes="all"):
    """Scatter: node mass m_i, momentum (mv)_i and (apic, pic) the gradN force f_i."""
    inv_dx = 1.0 / dx
    mu = E / (2.0 * (1.0 + nu))
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    m_inv = m_inverse(order, inv_dx)
    mass, mom, force = {}, {}, {}
    for p in particles:
        base, fxs, w, dw = stencil(p, inv_dx, order)
        tau = kirchhoff(p.F, mu, lam)
        stress = [[-dt * p.V * m_inv * tau[r][c] for c in range(3)] for r in range(3)]  # Q'_p
        if scheme == "mls":
            Q = [[stress[r][c] + p.m * p.C[r][c] for c in range(3)] for r in range(3)]
        elif scheme == "polypic":
            tables, _ = polypic_axes(fxs, w, dx)
            coef = polypic_coefficients(p, polypic_modes)
            columns = [[cr[comp] for cr in coef] for comp in range(3)]
        else:  # apic, pic: the affine term, with C_p = 0 for pic
            A = p.C if scheme == "apic" else [[0.0] * 3 for _ in range(3)]
        for i, off, N, d, g in nodes(base, fxs, w, dw, dx, inv_dx):
            mass[i] = mass.get(i, 0.0) + N * p.m
            mv = mom.setdefault(i, [0.0, 0.0, 0.0])
            if scheme == "mls":
                # (mv)_i += N_i (m_p v_p + Q_p (x_i - x_p))
                for r in range(3):
                    mv[r] += N * (p.m * p.v[r] + sum(Q[r][k] * d[k] for k in range(3)))
            elif scheme == "polypic":
                # (mv)_i += N_i m_p sum_r c_r s_r(i) + N_i Q'_p (x_i - x_p)
                s = mode_values(tables, off)
                for r in range(3):
                    u = sum(cr * sr for cr, sr in zip(columns[r], s))
                    mv[r] += N * p.m * u + N * sum(stress[r][k] * d[k] for k in range(3))
            else:
                # (mv)_i += N_i m_p (v_p + C_p (x_i - x_p)), f_i += -V_p tau_p gradN_i
                f = force.setdefault(i, [0.0, 0.0, 0.0])
                for r in range(3):
                    mv[r] += N * p.m * (p.v[r] + sum(A[r][k] * d[k] for k in range(3)))
                    f[r] += -p.V * sum(tau[r][k] * g[k] for k in range(3))
    return mass, mom, force


def grid_update(mass, mom, force, dx, dt, gravity, boundary, origin, size):
    """v_i = ((mv)_i + dt f_i) / m_i + dt g for m_i > 0 (else 0), then the boundary."""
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
    return vel


def g2p(particles, vel, scheme, dx, dt, order=2, polypic_modes="all"):
    """Gather v_p, C_p (and PolyPIC's higher modes), update F_p, advect x_p."""
    inv_dx = 1.0 / dx
    m_inv = m_inverse(order, inv_dx)
    for p in particles:
        base, fxs, w, dw = stencil(p, inv_dx, order)
        if scheme == "polypic":
            tables, dropped = polypic_axes(fxs, w, dx)
            num = [[0.0] * len(MODES) for _ in range(3)]  # sum_i N_i v_i s_r(i), per component
            den = [0.0] * len(MODES)                       # sum_i N_i s_r(i)^2
        v = [0.0, 0.0, 0.0]
        B = [[0.0] * 3 for _ in range(3)]
        G = [[0.0] * 3 for _ in range(3)]
        for i, off, N, d, g in nodes(base, fxs, w, dw, dx, inv_dx):
            vi = vel.get(i, [0.0, 0.0, 0.0])
            for r in range(3):
                v[r] += N * vi[r]
                for c in range(3):
                    B[r][c] += N * vi[r] * d[c]
                    G[r][c] += vi[r] * g[c]
            if scheme == "polypic":
                s = mode_values(tables, off)
                for r in range(3):
                    num[r] = [acc + N * vi[r] * sr for acc, sr in zip(num[r], s)]
                den = [acc + N * sr * sr for acc, sr in zip(den, s)]
        if scheme == "polypic":
            # c_r = sum_i N_i v_i s_r(i) / sum_i N_i s_r(i)^2; a mode with g on a dropped axis
            # gets 0 (and, with polypic_modes="linear", every mode but 1 and the three d).
            coef = []
            for r, k in enumerate(MODES):
                drop = any(k[a] == 2 and dropped[a] for a in range(3))
                drop = drop or (polypic_modes == "linear" and r in HIGHER)
                coef.append([0.0, 0.0, 0.0] if drop else [num[comp][r] / den[r] for comp in range(3)])
            v = coef[CONSTANT]
            p.C = [[coef[LINEAR[c]][r] for c in range(3)] for r in range(3)]
            p.poly = {r: coef[r] for r in HIGHER}
        elif scheme == "pic":
            p.C = [[0.0] * 3 for _ in range(3)]
        else:
            p.C = [[m_inv * B[r][c] for c in range(3)] for r in range(3)]
        p.v = v
        # F_p = (I + dt L) F_p, L = C_p (mls, polypic) or sum_i v_i gradN_i^T (apic, pic)
        L = p.C if scheme in ("mls", "polypic") else G
        p.F = [[p.F[r][c] + dt * sum(L[r][k] * p.F[k][c] for k in range(3)) for c in range(3)] for r in range(3)]
        p.x = [p.x[r] + dt * v[r] for r in range(3)]


def step(particles, scheme, dx, dt, E, nu, gravity, boundary, origin, size, order=2, polypic_modes="all"):
    """One explicit step (P2G, grid update, G2P) of scheme (mls, apic, pic, polypic) with
    B-splines of the given order (2 quadratic, 3 cubic). polypic_modes="linear" is a test
    switch: PolyPIC with its 23 higher modes dropped (which is MLS)."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}: one of {', '.join(SCHEMES)}")
    if order not in ORDERS:
        raise ValueError(f"unknown kernel order {order!r}: 2 (quadratic) or 3 (cubic)")
    if polypic_modes not in ("all", "linear"):
        raise ValueError(f"polypic_modes is 'all' or 'linear', not {polypic_modes!r}")
    mass, mom, force = p2g(particles, scheme, dx, dt, E, nu, order, polypic_modes)
    vel = grid_update(mass, mom, force, dx, dt, gravity, boundary, origin, size)
    g2p(particles, vel, scheme, dx, dt, order, polypic_modes)
