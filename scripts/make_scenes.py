#!/usr/bin/env python3
"""Writes the particle files of the hard-case scenes in scenes/ (deterministic; the
scenes' TOML files are written by hand). Run from the repository root:

    scripts/make_scenes.py
"""
import math
import os
import random

COLUMNS = ("x,y,z,vx,vy,vz,c00,c01,c02,c10,c11,c12,c20,c21,c22,"
           "f00,f01,f02,f10,f11,f12,f20,f21,f22,mass,volume").split(",")
DX = 0.0625  # the scenes' grid spacing


def particle(x, v=(0, 0, 0), C=None, F=None, density=400.0, dx=DX):
    vol = dx ** 3 / 8
    row = {"x": x[0], "y": x[1], "z": x[2], "vx": v[0], "vy": v[1], "vz": v[2], "mass": density * vol, "volume": vol}
    C = C or [[0] * 3 for _ in range(3)]
    F = F or [[1 if r == c else 0 for c in range(3)] for r in range(3)]
    for r in range(3):
        for c in range(3):
            row[f"c{r}{c}"] = C[r][c]
            row[f"f{r}{c}"] = F[r][c]
    return row


def write(name, rows):
    with open(os.path.join("scenes", name), "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for r in rows:
            f.write(",".join(repr(float(r[c])) for c in COLUMNS) + "\n")


def main():
    rng = random.Random(2026)
    write("free_fall.csv", [particle((0.51, 0.83, 0.47))])
    faces = []
    for i in range(4, 8):
        for f in (0.5, 1.0, math.nextafter(1.5, 0.0), 1.5 - 1e-7, 0.75):
            faces.append(particle(((i + f) * DX, (i + 2.0 - f) * DX, (i + f) * DX)))
    write("faces.csv", faces)
    impact = []
    for face in range(6):
        for _ in range(20):
            x = [rng.uniform(0.2, 0.8) for _ in range(3)]
            x[face // 2] = 1 - rng.uniform(0.3, 2) * DX if face % 2 else rng.uniform(0.3, 2) * DX
            v = [0.0, 0.0, 0.0]
            v[face // 2] = 20.0 if face % 2 else -20.0
            impact.append(particle(x, v))
    write("impact.csv", impact)
    rot = []
    w, c = 2.0, 0.375
    for i in range(8, 16):
        for j in range(8, 16):
            for k in range(8, 12):
                x = ((i + rng.random()) * DX / 2, (j + rng.random()) * DX / 2, (k + rng.random()) * DX / 2 + 0.25)
                rot.append(particle(x, (-w * (x[1] - c), w * (x[0] - c), 0), C=[[0, -w, 0], [w, 0, 0], [0, 0, 0]]))
    write("rigid_rotation.csv", rot)
    comp = []
    for n in range(64):
        x = ((5 + (n % 4 + 0.5) / 4) * DX, (5 + (n // 4 % 4 + 0.5) / 4) * DX, (5 + (n // 16 + 0.5) / 4) * DX)
        F = [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]] if n % 2 else [[-1, 0, 0], [0, 1, 0], [0, 0, 1]]
        comp.append(particle(x, F=F))
    write("compressed_inverted.csv", comp)
    crowd = [particle(((5 + (n % 4 + 0.5) / 4) * DX, (5 + (n // 4 % 4 + 0.5) / 4) * DX, (5 + (n // 16 + 0.5) / 4) * DX),
                      (rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3))) for n in range(64)]
    crowd += [particle((11.3 * DX + 0.01 * k, 4.5 * DX, 13.2 * DX)) for k in range(8)]
    write("crowded_and_empty.csv", crowd)
    # Lone particles exactly at cell centres (all three axes), at dx = 0.008 where x / dx is
    # inexact, with a random state; the first is the particle of issue 8.
    centres = [dict(zip(COLUMNS, [0.324, 0.34800000000000003, 0.468, 0.04812936642451383, 0.1868324887601334,
                                  0.11729957071328641, 0.42431191406526375, 0.24226215346618002,
                                  -0.16900820095106645, 0.009848477045176175, 0.10757461982648207,
                                  1.0193626634212287, -0.30881193663533263, 0.23353448949499442,
                                  0.3631839629909702, 0.9701080198379611, 0.006815911195810537,
                                  -0.0508151987904827, -0.028933384897608418, 1.0054758980118166,
                                  -0.018952921979231197, 0.02739827403515246, 0.004152493557496486,
                                  0.9316889348989428, 2.5600000000000002e-05, 6.4e-08]))]
    for n in range(26):
        cell = (10 + 5 * (n % 3), 10 + 5 * (n // 3 % 3), 10 + 5 * (n // 9))
        v = [rng.uniform(-0.5, 0.5) for _ in range(3)]
        C = [[rng.uniform(-1, 1) for _ in range(3)] for _ in range(3)]
        F = [[(1 if r == c else 0) + rng.uniform(-0.05, 0.05) for c in range(3)] for r in range(3)]
        centres.append(particle([(c + 0.5) * 0.008 for c in cell], v, C, F, dx=0.008))
    write("cell_centres.csv", centres)


if __name__ == "__main__":
    main()
