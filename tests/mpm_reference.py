"""An independent, deliberately plain implementation of docs/design.md §2, 8 and 9 (one explicit MPM
step: the schemes and kernel orders, the six material models, damping and colliders), in
Python doubles (pure Python for the transfers, numpy for the materials' SVD and the
colliders' vectors).

Schemes (docs/design.md §8, "Scheme"):
  mls      MLS-MPM: fused Q_p = -dt V_p M_p^-1 tau_p + m_p C_p, no gradN;
  apic     APIC + gradN (the traditional scheme): affine momentum, force -V_p tau_p gradN_i;
  pic      APIC + gradN with C_p = 0: P2G sends N_i m_p v_p and the gradN force, G2P sets v_p,
           keeps C_p = 0 and updates F_p with sum_i v_i gradN_i^T;
  polypic  MLS-MPM whose particle velocity field has the 27 tensor-product modes of
           1, d, g(d) per axis (Fu et al. 2017); see g2p_polypic and axis_modes below.
Kernel orders (docs/design.md §2 and 8, "Kernel order"): 2, quadratic B-splines (27 nodes,
M_p^-1 = 4 inv_dx^2), 3, cubic B-splines (64 nodes, M_p^-1 = 3 inv_dx^2), and 1, the
compact kernel of CK-MPM (docs/design.md §8, "Compact kernel"; mls only): two grids, A with
nodes at i dx and B at (i + 1/2) dx, 8 nodes of each per particle, w(d) = 1 - |d| +
sin(2 pi |d|) / (2 pi), G2P averaging the grids. Written here in world coordinates, both
grids keyed by (grid, i, j, k) (the C++ holds B in a frame shifted by half a cell), with
M_p summed numerically over the 16 nodes (the C++ uses its closed form). The particle
holds C_p = B_p M_p^-1 at its current position, as simulate reports it: P2G's affine term
is then Q_p = (-dt V_p tau_p + m_p C_p M_p) M_p^-1, and G2P's F update uses
B_p M_p^-1 at the position before the advection.

It shares no code with the C++ kernels: it is written from docs/design.md §2 and 8 alone,
keeps the gradN force f_i in its own grid channel and applies v_i = ((mv)_i + dt f_i) / m_i
+ dt g literally, so that it checks the C++ references rather than repeating them.

PolyPIC's particle carries 27 x 3 velocity coefficients: mode 1 is v_p, the modes d_a are
the columns of C_p, and the other 23 modes live in Particle.poly (state beyond the CSV's
columns: 0 when a particle is read from a CSV, kept from step to step).

Materials (docs/design.md §9), class Material: linear (docs/design.md §2, the pure-Python kirchhoff below),
corotated, neohookean, fluid, snow and sand, written from docs/design.md §9's formulas (not from
kernels/mpm/physics/materials/): the SVD is numpy.linalg.svd with its signs fixed so that
det U = det V = +1 (svd_signed), the plastic projections run after the F update, and the
particle's plastic volume ratio is Particle.jp (the CSV's optional jp column, default 1).
Effects: damping and colliders (class Collider: plane, sphere, box; moving and rotating;
slip with Coulomb friction, sticky) in the grid update, with the order and poses of the
contract written out at grid_update.
"""
import math

import numpy as np

COLUMNS = ("x,y,z,vx,vy,vz,c00,c01,c02,c10,c11,c12,c20,c21,c22,"
           "f00,f01,f02,f10,f11,f12,f20,f21,f22,mass,volume").split(",")
JP = "jp"  # the optional last column: the plastic volume ratio (docs/design.md §9), default 1

SCHEMES = ("mls", "apic", "pic", "polypic")
COMPACT = 1  # the compact kernel's order (ref-mls-ck)
ORDERS = (2, 3, COMPACT)

# PolyPIC's 3D modes s_r, r = (kx, ky, kz): on each axis k = 0 is the constant 1, k = 1 is d,
# k = 2 is g(d). A mode's index in the lists below is 9 kx + 3 ky + kz.
MODES = [(kx, ky, kz) for kx in range(3) for ky in range(3) for kz in range(3)]
CONSTANT = MODES.index((0, 0, 0))                                 # coefficient v_p
LINEAR = [MODES.index(r) for r in ((1, 0, 0), (0, 1, 0), (0, 0, 1))]  # column a of C_p
HIGHER = [r for r in range(len(MODES)) if r != CONSTANT and r not in LINEAR]  # the other 23
DROP = 1e-6  # an axis's g is dropped where sum_a w_a g(d_a)^2 < DROP dx^4 (docs/design.md §8)


class Particle:
    __slots__ = ("x", "v", "C", "F", "m", "V", "poly", "jp")

    def __init__(self):
        self.jp = 1.0  # plastic volume ratio (snow, sand); 1 when the CSV has no jp column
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
    p.jp = row.get(JP, 1.0)
    return p


def to_row(p):
    row = {"x": p.x[0], "y": p.x[1], "z": p.x[2], "vx": p.v[0], "vy": p.v[1], "vz": p.v[2],
           "mass": p.m, "volume": p.V, JP: p.jp}
    for r in range(3):
        for c in range(3):
            row[f"c{r}{c}"] = p.C[r][c]
            row[f"f{r}{c}"] = p.F[r][c]
    return row


# ---- weights -------------------------------------------------------------------------

def weights(fx):
    """Quadratic B-spline weights and their derivatives (in grid units) for fx in [0.5, 1.5):
    nodes base + 0, 1, 2 (docs/design.md §2)."""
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
    """M_p^-1 = D_p^-1: 4 inv_dx^2 (quadratic), 3 inv_dx^2 (cubic) (docs/design.md §2)."""
    return (4.0 if order == 2 else 3.0) * inv_dx * inv_dx


def kirchhoff(F, mu, lam):
    tr = F[0][0] + F[1][1] + F[2][2]
    P = [[mu * (F[r][c] + F[c][r] - (2.0 if r == c else 0.0)) + (lam * (tr - 3.0) if r == c else 0.0)
          for c in range(3)] for r in range(3)]
    return [[sum(P[r][k] * F[c][k] for k in range(3)) for c in range(3)] for r in range(3)]


# ---- materials (docs/design.md §9) -----------------------------------------------------------------

MODELS = ("linear", "corotated", "neohookean", "fluid", "snow", "sand")
PLASTIC = ("snow", "sand")  # the models with a jp (written to the output CSV)

# Guards where the math is undefined, the same choice as the C++ (its materials.hpp header
# lists them) so that a state that reaches one compares; the test states never do:
#   ln J (neohookean) and ln sigma (sand) take max(., STRAIN_FLOOR); so do the removed-volume
#   ratios of snow and sand (sigma_old / sigma_new), so that jp stays > 0;
#   exp's argument (snow's hardening, sand's volume ratio) is capped at EXP_CAP.
# Not copied: the C++'s log1p-style correction of ln J near 1 and its J - 1 from F - I (both
# only rounding in double), and its floor of jp at the smallest normal number.
STRAIN_FLOOR = 1e-6
EXP_CAP = 80.0


def lame(E, nu):
    """mu = E / (2 (1 + nu)), lambda = E nu / ((1 + nu) (1 - 2 nu)) (docs/design.md §2)."""
    return E / (2.0 * (1.0 + nu)), E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))


def svd_signed(F):
    """F = U diag(sigma) V^T with det U = det V = +1 (docs/design.md §9): numpy's SVD (sigma >= 0,
    descending), then for each of U, V with det -1 its last column is negated together with
    sigma_2. Both -1 (det F > 0) flips the last pair u_2, v_2 and leaves sigma_2's sign; one
    of them (det F < 0, an inverted element) leaves sigma_2 < 0."""
    U, sigma, Vt = np.linalg.svd(np.asarray(F, dtype=float))
    V = Vt.T.copy()
    U = U.copy()
    if np.linalg.det(U) < 0:
        U[:, 2] = -U[:, 2]
        sigma[2] = -sigma[2]
    if np.linalg.det(V) < 0:
        V[:, 2] = -V[:, 2]
        sigma[2] = -sigma[2]
    return U, sigma, V


def polar_rotation(F):
    """R of the polar decomposition F = R S: R = U V^T (a rotation, det R = +1)."""
    U, _, V = svd_signed(F)
    return U @ V.T


def rodrigues(w, t):
    """The rotation by the angle |w| t about w / |w| (the identity for w = 0)."""
    w = np.asarray(w, dtype=float)
    n = np.linalg.norm(w)
    if n == 0.0 or t == 0.0:
        return np.eye(3)
    k = w / n
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    a = n * t
    return np.eye(3) + math.sin(a) * K + (1.0 - math.cos(a)) * (K @ K)


class Material:
    """One of docs/design.md §9's models with its keys (docs/design.md §11 names and defaults).

    tau(F, jp)        the Kirchhoff stress tau = P F^T (3x3 list of lists)
    energy(F, jp)     the energy density psi whose derivative gives it: tau = (d psi/dF) F^T
                      (for the self-checks)
    project(F, jp)    after the F update: (F, jp), changed only by fluid, snow and sand
    """

    def __init__(self, model="linear", E=1e4, nu=0.3, theta_c=2.5e-2, theta_s=7.5e-3, hardening=10.0,
                 friction_angle=30.0):
        if model not in MODELS:
            raise ValueError(f"unknown model {model!r}: one of {', '.join(MODELS)}")
        self.model, self.E, self.nu = model, E, nu
        self.mu, self.lam = lame(E, nu)
        self.theta_c, self.theta_s, self.xi = theta_c, theta_s, hardening
        self.phi = math.radians(friction_angle)
        # sand: alpha = sqrt(2/3) 2 sin(phi) / (3 - sin(phi)) (Klar et al. 2016, cohesion 0)
        sphi = math.sin(self.phi)
        self.alpha = math.sqrt(2.0 / 3.0) * 2.0 * sphi / (3.0 - sphi)

    # -- stress ---------------------------------------------------------------------------

    def hardened(self, jp):
        """Snow's mu, lambda times exp(xi (1 - jp)) (argument capped at EXP_CAP); others' mu, lambda."""
        if self.model != "snow":
            return self.mu, self.lam
        h = math.exp(min(self.xi * (1.0 - jp), EXP_CAP))
        return self.mu * h, self.lam * h

    def tau(self, F, jp=1.0):
        if self.model == "linear":
            return kirchhoff(F, self.mu, self.lam)
        F = np.asarray(F, dtype=float)
        J = float(np.linalg.det(F))
        I = np.eye(3)
        if self.model in ("corotated", "snow"):
            # tau = 2 mu (F - R) F^T + lambda (J - 1) J I (snow: on F_E, with hardened mu, lambda)
            mu, lam = self.hardened(jp)
            R = polar_rotation(F)
            t = 2.0 * mu * (F - R) @ F.T + lam * (J - 1.0) * J * I
        elif self.model == "neohookean":
            # tau = mu (F F^T - I) + lambda ln(J) I
            t = self.mu * (F @ F.T - I) + self.lam * math.log(max(J, STRAIN_FLOOR)) * I
        elif self.model == "fluid":
            # tau = K J (J - 1) I, K = E / (3 (1 - 2 nu)): the bulk modulus
            K = self.E / (3.0 * (1.0 - 2.0 * self.nu))
            t = K * J * (J - 1.0) * I
        else:  # sand: StVK with Hencky strain eps = ln Sigma, tau = U (2 mu eps + lambda tr(eps) I) U^T
            U, sigma, _ = svd_signed(F)
            eps = np.log(np.maximum(sigma, STRAIN_FLOOR))
            t = U @ np.diag(2.0 * self.mu * eps + self.lam * eps.sum()) @ U.T
        return t.tolist()

    def energy(self, F, jp=1.0):
        """psi(F): linear mu eps:eps + lambda/2 tr(eps)^2 (eps = sym F - I); corotated and snow
        mu |F - R|^2 + lambda/2 (J - 1)^2; neohookean mu/2 (tr F^T F - 3) - mu ln J + lambda/2
        (ln J)^2; fluid K/2 (J - 1)^2; sand mu tr(eps^2) + lambda/2 (tr eps)^2 (eps = ln Sigma)."""
        F = np.asarray(F, dtype=float)
        J = float(np.linalg.det(F))
        if self.model == "linear":
            e = 0.5 * (F + F.T) - np.eye(3)
            return self.mu * float(np.sum(e * e)) + 0.5 * self.lam * float(np.trace(e)) ** 2
        if self.model in ("corotated", "snow"):
            mu, lam = self.hardened(jp)
            D = F - polar_rotation(F)
            return mu * float(np.sum(D * D)) + 0.5 * lam * (J - 1.0) ** 2
        if self.model == "neohookean":
            lnJ = math.log(J)
            return 0.5 * self.mu * (float(np.sum(F * F)) - 3.0) - self.mu * lnJ + 0.5 * self.lam * lnJ ** 2
        if self.model == "fluid":
            K = self.E / (3.0 * (1.0 - 2.0 * self.nu))
            return 0.5 * K * (J - 1.0) ** 2
        eps = np.log(np.abs(svd_signed(F)[1]))
        return self.mu * float(np.sum(eps * eps)) + 0.5 * self.lam * float(eps.sum()) ** 2

    # -- projection after the F update ------------------------------------------------------

    def project(self, F, jp=1.0):
        """(F, jp) after the F update: fluid F = cbrt(J) I; snow's clamp; sand's return mapping."""
        if self.model == "fluid":
            c = float(np.cbrt(np.linalg.det(np.asarray(F, dtype=float))))  # defined for J < 0
            return [[c if r == k else 0.0 for k in range(3)] for r in range(3)], jp
        if self.model == "snow":
            return self._project_snow(F, jp)
        if self.model == "sand":
            return self._project_sand(F, jp)
        return F, jp

    def _project_snow(self, F, jp):
        """Singular values of F_E clamped to [1 - theta_c, 1 + theta_s]; jp *= prod sigma /
        sigma_clamped (so that jp det F_E, the volume of F_E F_P, is kept). Unchanged where
        every sigma is inside."""
        U, sigma, V = svd_signed(F)
        lo, hi = 1.0 - self.theta_c, 1.0 + self.theta_s
        if sigma.min() >= lo and sigma.max() <= hi:
            return F, jp
        clamped = np.clip(sigma, lo, hi)
        jp = jp * float(np.prod(np.maximum(sigma, STRAIN_FLOOR) / clamped))
        return (U @ np.diag(clamped) @ V.T).tolist(), jp

    def _project_sand(self, F, jp):
        """Drucker-Prager return mapping in eps = ln sigma (Klar et al. 2016, cohesion 0):
        eps^ = eps - tr(eps)/3, dgamma = |eps^| + (3 lambda + 2 mu) / (2 mu) tr(eps) alpha;
        dgamma <= 0 unchanged; tr(eps) > 0 or |eps^| = 0: sigma = 1 and jp *= exp(tr eps);
        else eps -= dgamma eps^ / |eps^| (tr eps kept, jp unchanged). F = U diag(exp eps) V^T.
        (3 lambda + 2 mu) / (2 mu) is written (1 + nu) / (1 - 2 nu), the same number for
        E > 0 and no 0/0 at E = 0."""
        U, sigma, V = svd_signed(F)
        eps = np.log(np.maximum(sigma, STRAIN_FLOOR))
        tr = float(eps.sum())
        dev = eps - tr / 3.0
        ndev = float(np.linalg.norm(dev))
        dgamma = ndev + (1.0 + self.nu) / (1.0 - 2.0 * self.nu) * tr * self.alpha
        if dgamma <= 0.0:
            return F, jp
        if tr > 0.0 or ndev == 0.0:
            return (U @ V.T).tolist(), jp * math.exp(min(tr, EXP_CAP))
        eps = eps - dgamma * dev / ndev
        return (U @ np.diag(np.exp(eps)) @ V.T).tolist(), jp


# ---- colliders (docs/design.md §9 and 11) ----------------------------------------------------------

class Collider:
    """An analytic kinematic collider, applied to grid nodes inside or on it.

    Pose at time t: centre (plane: its point) c(t) = c0 + velocity t; orientation R(t) the
    rotation by |w| t about w / |w| (w = angular_velocity), which turns the plane's normal
    and the box's axes (a sphere's shape does not change).
    Inside or on: plane (x - c).n <= 0 (n the unit normal out of the solid); sphere
    |x - c| <= r; box |(R^T (x - c))_k| <= half_k for every k.
    Outward normal: plane n; sphere (x - c)/|x - c| ((0, 1, 0) at x = c); box: with
    d = R^T (x - c), the axis k* with the smallest half_k - |d_k| (the lowest on ties),
    R e_k* sign(d_k*) (sign(0) = +1).
    Velocity at x: velocity + w x (x - c(t)).
    sticky: v = v_c. slip: v_rel = v - v_c, vn = v_rel.n; for vn < 0, v_t = v_rel - vn n,
    with friction mu > 0 scaled by max(0, 1 + mu vn / |v_t|) (0 if |v_t| = 0), v = v_c + v_t;
    vn >= 0 leaves the node as it is."""

    def __init__(self, shape, center=(0.0, 0.0, 0.0), normal=(0.0, 1.0, 0.0), radius=0.0, half=(0.0, 0.0, 0.0),
                 velocity=(0.0, 0.0, 0.0), angular_velocity=(0.0, 0.0, 0.0), surface="slip", friction=0.0):
        if shape not in ("plane", "sphere", "box"):
            raise ValueError(f"unknown collider shape {shape!r}: plane, sphere or box")
        if surface not in ("slip", "sticky"):
            raise ValueError(f"unknown collider surface {surface!r}: slip or sticky")
        self.shape, self.surface, self.friction, self.radius = shape, surface, float(friction), float(radius)
        self.c0 = np.asarray(center, dtype=float)
        n = np.asarray(normal, dtype=float)
        self.n0 = n / np.linalg.norm(n)
        self.half = np.asarray(half, dtype=float)
        self.velocity = np.asarray(velocity, dtype=float)
        self.w = np.asarray(angular_velocity, dtype=float)
        # How often apply took each branch (for tests that check their scenes' coverage):
        # sticky, approaching (slip, vn < 0), leaving (slip, vn >= 0), stopped (friction
        # took all of v_t), sliding (friction took part of it).
        self.counts = dict.fromkeys(("sticky", "approaching", "leaving", "stopped", "sliding"), 0)

    def pose(self, t):
        """(c(t), R(t))."""
        return self.c0 + self.velocity * t, rodrigues(self.w, t)

    def signed_distance(self, x, t):
        """<= 0 inside or on: plane (x - c).n, sphere |x - c| - r, box max_k (|d_k| - half_k)
        (the box's is not a Euclidean distance outside, only its sign and its zero matter)."""
        c, R = self.pose(t)
        r = np.asarray(x, dtype=float) - c
        if self.shape == "plane":
            return float(r @ (R @ self.n0))
        if self.shape == "sphere":
            return float(np.linalg.norm(r)) - self.radius
        return float(np.max(np.abs(R.T @ r) - self.half))

    def inside(self, x, t):
        c, R = self.pose(t)
        r = np.asarray(x, dtype=float) - c
        if self.shape == "plane":
            return float(r @ (R @ self.n0)) <= 0.0
        if self.shape == "sphere":
            return float(r @ r) <= self.radius * self.radius
        return bool(np.all(np.abs(R.T @ r) <= self.half))

    def normal(self, x, t):
        c, R = self.pose(t)
        r = np.asarray(x, dtype=float) - c
        if self.shape == "plane":
            return R @ self.n0
        if self.shape == "sphere":
            n = float(np.linalg.norm(r))
            return np.array([0.0, 1.0, 0.0]) if n == 0.0 else r / n
        d = R.T @ r
        k = int(np.argmin(self.half - np.abs(d)))  # argmin: the first of equal values
        return R[:, k] * (1.0 if d[k] >= 0.0 else -1.0)

    def velocity_at(self, x, t):
        c, _ = self.pose(t)
        return self.velocity + np.cross(self.w, np.asarray(x, dtype=float) - c)

    def apply(self, v, x, t):
        """The node velocity v at x after this collider (v itself where x is outside)."""
        if not self.inside(x, t):
            return v
        vc = self.velocity_at(x, t)
        if self.surface == "sticky":
            self.counts["sticky"] += 1
            return [float(a) for a in vc]
        n = self.normal(x, t)
        rel = np.asarray(v, dtype=float) - vc
        vn = float(rel @ n)
        if vn >= 0.0:
            self.counts["leaving"] += 1
            return v
        self.counts["approaching"] += 1
        vt = rel - vn * n
        if self.friction > 0.0:
            nt = float(np.linalg.norm(vt))
            scale = max(0.0, 1.0 + self.friction * vn / nt) if nt > 0.0 else 0.0
            self.counts["stopped" if scale == 0.0 else "sliding"] += 1
            vt = vt * scale
        return [float(a) for a in vc + vt]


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

def p2g(particles, scheme, dx, dt, E, nu, order=2, polypic_modes="all", material=None):
    """Scatter: node mass m_i, momentum (mv)_i and (apic, pic) the gradN force f_i. The
    stress is material's (a Material; None: linear with E, nu)."""
    inv_dx = 1.0 / dx
    material = material or Material("linear", E, nu)
    m_inv = m_inverse(order, inv_dx)
    mass, mom, force = {}, {}, {}
    for p in particles:
        base, fxs, w, dw = stencil(p, inv_dx, order)
        tau = material.tau(p.F, p.jp)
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


def grid_update(mass, mom, force, dx, dt, gravity, boundary, origin, size, damping=0.0, colliders=(), t=0.0):
    """The grid update of the step that runs at time t (step n at t = (n - 1) dt), per node:
    m_i > 0: v_i = ((mv)_i + dt f_i) / m_i + dt g, then the damping v_i *= exp(-damping dt),
    then each collider in order (Collider.apply, at the node's position i dx and time t),
    then the domain boundary (docs/design.md §2, nodes within 3 cells of a face) last;
    m_i = 0: v_i = 0 (no collider, no boundary)."""
    lo = [math.floor(origin[a] / dx) for a in range(3)]
    hi = [math.ceil((origin[a] + size[a]) / dx) for a in range(3)]
    decay = math.exp(-damping * dt)
    vel = {}
    for i, m in mass.items():
        if m <= 0:
            vel[i] = [0.0, 0.0, 0.0]
            continue
        f = force.get(i, [0.0, 0.0, 0.0])
        v = [(mom[i][r] + dt * f[r]) / m + dt * gravity[r] for r in range(3)]
        vel[i] = node_effects(v, i, [i[0] * dx, i[1] * dx, i[2] * dx], lo, hi, boundary, decay if damping else None,
                              colliders, t)
    return vel


def node_effects(v, i, x, lo, hi, boundary, decay, colliders, t):
    """A node's velocity after the effects, in the contract's order: the damping (decay,
    None for none), each collider at the node's position x, then the domain boundary for
    a node within 3 of the first (lo) or last (hi) node index inside the domain."""
    if decay is not None:
        v = [vr * decay for vr in v]
    for col in colliders:
        v = col.apply(v, x, t)
    for a in range(3):
        near_lo, near_hi = i[a] - lo[a] < 3, hi[a] - i[a] < 3
        if boundary == "sticky" and (near_lo or near_hi):
            return [0.0, 0.0, 0.0]
        if boundary == "slip":
            if near_lo and v[a] < 0:
                v[a] = 0.0
            if near_hi and v[a] > 0:
                v[a] = 0.0
    return v


def g2p(particles, vel, scheme, dx, dt, order=2, polypic_modes="all", material=None):
    """Gather v_p, C_p (and PolyPIC's higher modes), update F_p, project it (material's
    project: fluid, snow, sand), advect x_p."""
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
        if material is not None:  # after the F update, before the advection (docs/design.md §9)
            p.F, p.jp = material.project(p.F, p.jp)
        p.x = [p.x[r] + dt * v[r] for r in range(3)]


# ---- the compact kernel (order 1) ---------------------------------------------------------

def compact_nodes(x, dx):
    """The 16 nodes of a particle at x: (grid, i, j, k), N_i, d = x_i - x_p, both grids."""
    out = []
    for g in (0, 1):
        shift = 0.5 * g
        base, f = [], []
        for a in range(3):
            X = x[a] / dx - shift
            b = math.floor(X)
            base.append(b)
            f.append(X - b)
        w = [[1 - fa + math.sin(2 * math.pi * fa) / (2 * math.pi), fa - math.sin(2 * math.pi * fa) / (2 * math.pi)]
             for fa in f]
        for a in range(2):
            for b in range(2):
                for c in range(2):
                    node = (g, base[0] + a, base[1] + b, base[2] + c)
                    pos = [(node[1 + k] + shift) * dx for k in range(3)]
                    out.append((node, w[0][a] * w[1][b] * w[2][c], [pos[k] - x[k] for k in range(3)]))
    return out


def compact_moment(nodes_):
    """M_p = 1/2 sum over both grids' nodes of N_i d_i d_i^T, and its inverse."""
    M = np.zeros((3, 3))
    for _node, N, d in nodes_:
        M += 0.5 * N * np.outer(d, d)
    return M, np.linalg.inv(M)


def p2g_compact(particles, dx, dt, material):
    mass, mom = {}, {}
    for p in particles:
        ns = compact_nodes(p.x, dx)
        M, M_inv = compact_moment(ns)
        tau = np.array(material.tau(p.F, p.jp), dtype=float)
        B = np.array(p.C, dtype=float) @ M  # the particle's affine moment at its position
        Q = (-dt * p.V * tau + p.m * B) @ M_inv
        for node, N, d in ns:
            mass[node] = mass.get(node, 0.0) + N * p.m
            mv = mom.setdefault(node, [0.0, 0.0, 0.0])
            for r in range(3):
                mv[r] += N * (p.m * p.v[r] + float(Q[r] @ np.asarray(d)))
    return mass, mom


def grid_update_compact(mass, mom, dx, dt, gravity, boundary, origin, size, damping, colliders, t):
    """Each grid's ordinary update (grid_update's rules) at the nodes' world positions;
    grid B's boundary band is the nodes within 3 of its own first and last index inside
    the domain's faces (floor and ceil of the faces' positions in B's units)."""
    vel = {}
    for g in (0, 1):
        shift = 0.5 * g
        lo = [math.floor(origin[a] / dx - shift) for a in range(3)]
        hi = [math.ceil((origin[a] + size[a]) / dx - shift) for a in range(3)]
        decay = math.exp(-damping * dt)
        for node, m in mass.items():
            if node[0] != g:
                continue
            i = node[1:]
            if m <= 0:
                vel[node] = [0.0, 0.0, 0.0]
                continue
            v = [mom[node][r] / m + dt * gravity[r] for r in range(3)]
            vel[node] = node_effects(v, i, [(i[a] + shift) * dx for a in range(3)], lo, hi, boundary,
                                     decay if damping else None, colliders, t)
    return vel


def g2p_compact(particles, vel, dx, dt, material):
    for p in particles:
        ns = compact_nodes(p.x, dx)
        _M, M_inv = compact_moment(ns)
        v = np.zeros(3)
        B = np.zeros((3, 3))
        for node, N, d in ns:
            vi = np.asarray(vel.get(node, [0.0, 0.0, 0.0]), dtype=float)
            v += 0.5 * N * vi
            B += 0.5 * N * np.outer(vi, d)
        C = B @ M_inv  # at the gather's position
        F = np.array(p.F, dtype=float)
        F = F + dt * C @ F
        p.F = [[float(a) for a in row] for row in F]
        if material is not None:
            p.F, p.jp = material.project(p.F, p.jp)
        p.v = [float(a) for a in v]
        p.x = [p.x[r] + dt * p.v[r] for r in range(3)]
        _M, M_inv_new = compact_moment(compact_nodes(p.x, dx))
        p.C = [[float(a) for a in row] for row in B @ M_inv_new]  # C_p reported at the new position


def step(particles, scheme, dx, dt, E, nu, gravity, boundary, origin, size, order=2, polypic_modes="all",
         model="linear", model_keys=None, damping=0.0, colliders=(), t=0.0):
    """One explicit step (P2G, grid update, G2P) of scheme (mls, apic, pic, polypic) with
    B-splines of the given order (2 quadratic, 3 cubic) or the compact kernel (1, mls), at time t (step n of a run at
    t = (n - 1) dt: the colliders' poses). model and model_keys (theta_c, theta_s,
    hardening, friction_angle) make the Material with E, nu; damping in 1/s; colliders a
    sequence of Collider, applied in order. polypic_modes="linear" is a test switch:
    PolyPIC with its 23 higher modes dropped (which is MLS). Returns the grid (mass and
    velocity dicts by node index), for tests that look at the nodes."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}: one of {', '.join(SCHEMES)}")
    if order not in ORDERS:
        raise ValueError(f"unknown kernel order {order!r}: 2 (quadratic), 3 (cubic) or 1 (compact)")
    if polypic_modes not in ("all", "linear"):
        raise ValueError(f"polypic_modes is 'all' or 'linear', not {polypic_modes!r}")
    material = Material(model, E, nu, **(model_keys or {}))
    if order == COMPACT:
        if scheme != "mls":
            raise ValueError(f"the compact kernel (order 1) is for mls only, not {scheme!r}")
        mass, mom = p2g_compact(particles, dx, dt, material)
        vel = grid_update_compact(mass, mom, dx, dt, gravity, boundary, origin, size, damping, colliders, t)
        g2p_compact(particles, vel, dx, dt, material)
        # grid A, keyed as the B-spline orders' grids are
        return ({n[1:]: m for n, m in mass.items() if n[0] == 0}, {n[1:]: v for n, v in vel.items() if n[0] == 0})
    mass, mom, force = p2g(particles, scheme, dx, dt, E, nu, order, polypic_modes, material)
    vel = grid_update(mass, mom, force, dx, dt, gravity, boundary, origin, size, damping, colliders, t)
    g2p(particles, vel, scheme, dx, dt, order, polypic_modes, material)
    return mass, vel
