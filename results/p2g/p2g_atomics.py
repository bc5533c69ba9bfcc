#!/usr/bin/env python3
"""An experiment behind results/peer/PEER.md, not the peer: the Taichi peer's P2G at one
thread as written (struct-for, `+=` into the grid as atomic adds), against the same kernel
as a range-for under ti.loop_config(serialize=True) (Taichi ignores serialize on a
struct-for), which runs the loop on one thread in order, so that Taichi may demote the
atomic adds to plain loads and stores (the --ir output says whether it did). The difference is what the atomics
cost a single thread. Run with the peer's environment:

    .venv-peer/bin/python results/p2g/p2g_atomics.py [--cells=50] [--ir DIR]
"""
import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
import numpy as np
import taichi as ti

import peer_taichi as pt

ap = argparse.ArgumentParser()
ap.add_argument("--cells", type=int, default=50)
ap.add_argument("--repetitions", type=int, default=5)
ap.add_argument("--ir", help="write Taichi's optimized LLVM IR of every kernel to this folder")
args = ap.parse_args()
if args.ir:
    os.makedirs(args.ir, exist_ok=True)
    os.chdir(args.ir)
ti.init(arch=ti.cpu, cpu_max_num_threads=1, default_fp=ti.f32, offline_cache=False,
        print_kernel_llvm_ir_optimized=bool(args.ir))

x0 = pt.lattice_positions(args.cells, np).astype(np.float32)
n = len(x0)
sim = pt.make_program(ti, n, pt.grid_nodes_per_axis(args.cells))
sim.load(x0, np.zeros((n, 3), np.float32), np.zeros((n, 3, 3), np.float32),
         np.broadcast_to(np.eye(3, dtype=np.float32), (n, 3, 3)).copy())
dx, inv_dx, dt = pt.DX, 1.0 / pt.DX, pt.DT
p_mass, p_vol = pt.particle_mass_volume()
m_inv = 4 * inv_dx * inv_dx


@ti.kernel
def p2g_serial():
    ti.loop_config(serialize=True)
    for p in range(n):  # the peer's p2g, line for line
        Xp = sim.x[p] * inv_dx
        base = ti.floor(Xp - 0.5).cast(ti.i32)
        fx = Xp - base
        w = [0.5 * (1.5 - fx) ** 2, 0.75 - (fx - 1.0) ** 2, 0.5 * (fx - 0.5) ** 2]
        F = sim.F[p]
        I3 = ti.Matrix.identity(ti.f32, 3)
        mu = pt.E / (2 * (1 + pt.NU))
        lam = pt.E * pt.NU / ((1 + pt.NU) * (1 - 2 * pt.NU))
        P = mu * (F + F.transpose() - 2.0 * I3) + lam * (F.trace() - 3.0) * I3
        tau = P @ F.transpose()
        affine = -dt * p_vol * m_inv * tau + p_mass * sim.C[p]
        mv = p_mass * sim.v[p]
        for offset in ti.static(ti.grouped(ti.ndrange(3, 3, 3))):
            dpos = (offset - fx) * dx
            weight = w[offset[0]][0] * w[offset[1]][1] * w[offset[2]][2]
            sim.grid_v[base + offset] += weight * (mv + affine @ dpos)
            sim.grid_m[base + offset] += weight * p_mass


def timed(kernel):
    sim.clear_grid()
    ti.sync()
    t = time.perf_counter()
    kernel()
    ti.sync()
    return (time.perf_counter() - t) * 1e9 / n


for k in (sim.p2g, p2g_serial):
    timed(k)  # compile
res = {"atomic": [], "serialized": []}
for _ in range(args.repetitions):  # interleaved
    res["atomic"].append(timed(sim.p2g))
    res["serialized"].append(timed(p2g_serial))
for name, v in res.items():
    print(f"p2g {name:<10} {statistics.median(v):7.1f} ns/particle (min {min(v):.1f}, max {max(v):.1f}), "
          f"{n} particles, 1 thread, median of {len(v)}")
