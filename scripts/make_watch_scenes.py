#!/usr/bin/env python3
"""Writes the particle files of the scenes to watch (README, "Scenes to watch") whose shape
a [particles] lattice box cannot give: a sphere with an initial velocity. Deterministic; the
scenes' TOML files are written by hand. Run from the repository root:

    scripts/make_watch_scenes.py

Positions and velocities are written with 6 significant digits (positions to 1e-6 m, far
below dx) to keep the committed files small; mass and volume in full.
"""
import math
import os
import random

COLUMNS = ("x,y,z,vx,vy,vz,c00,c01,c02,c10,c11,c12,c20,c21,c22,"
           "f00,f01,f02,f10,f11,f12,f20,f21,f22,mass,volume").split(",")


def num(x):
    """Short text for a number: integers without a point, others to 6 significant digits."""
    return str(int(x)) if float(x).is_integer() else f"{x:.6g}"


def sphere(center, radius, dx, per_axis=2, seed=1):
    """Particle positions filling a sphere: per_axis^3 per grid cell, each jittered
    uniformly within its sub-cell (simulate's "jittered" lattice), kept where they fall
    inside the sphere."""
    rng = random.Random(seed)
    sub = dx / per_axis
    lo = [int(math.floor((c - radius) / sub)) for c in center]
    hi = [int(math.ceil((c + radius) / sub)) for c in center]
    pts = []
    for i in range(lo[0], hi[0]):
        for j in range(lo[1], hi[1]):
            for k in range(lo[2], hi[2]):
                p = ((i + rng.random()) * sub, (j + rng.random()) * sub, (k + rng.random()) * sub)
                if math.dist(p, center) <= radius:
                    pts.append(p)
    return pts


def write(name, points, velocity, density, dx, per_axis=2):
    volume = dx ** 3 / per_axis ** 3
    rest = [*velocity, *[0] * 9, 1, 0, 0, 0, 1, 0, 0, 0, 1]
    tail = ",".join(num(v) for v in rest) + f",{density * volume!r},{volume!r}"  # mass, volume exactly
    with open(os.path.join("scenes", name), "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for p in points:
            f.write(f"{num(p[0])},{num(p[1])},{num(p[2])},{tail}\n")
    print(f"scenes/{name}: {len(points)} particles")


def main():
    # scenes/snowball_wall.toml: a snowball of radius 0.1 m at dx = 1/80, density 400 kg/m^3,
    # thrown at 9 m/s toward the wall at x = 1, obliquely (3 m/s along z) and 1.5 m/s up.
    dx = 0.0125
    write("snowball.csv", sphere((0.4, 0.3, 0.15), 0.1, dx, seed=2026), (9.0, 1.5, 3.0), 400.0, dx)


if __name__ == "__main__":
    main()
