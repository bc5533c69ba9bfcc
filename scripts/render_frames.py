#!/usr/bin/python3
"""Renders the frames `simulate --every=K --frames=DIR` writes (DIR/frame_NNNNNN.csv, the
particle CSV of docs/design.md §6 after step NNNNNN) to PNG images, and to an MP4 where ffmpeg is
installed (or an animated GIF with --gif, where Pillow is). Uses matplotlib's Agg backend
(Debian's python3-matplotlib; run it with /usr/bin/python3).

    scripts/render_frames.py DIR --scene=SCENE.toml [--out=PNGDIR] [--stride=N]
                             [--view=3d|side|front|top] [--color=auto|speed|jp|height|layers]

The scene file gives the axes (the domain, the same for every frame), the time of each frame
(step x dt) and the colliders, drawn at their pose at that time: a plane as the patch where
it cuts the domain, a sphere as a sphere (a circle in a projection), a box by its edges.
Colours, on one scale for all frames: speed |v|; jp (log2 of the plastic volume ratio of
snow and sand: blue compacted, red loosened); height (y); layers (each particle's height in
the first frame, so that strata show how the material moved). auto: jp for snow, layers for
sand, speed otherwise. Without --scene the axes are the particles' bounding box over all
frames and no colliders or times are drawn.

Exit status: 0 done, 2 bad input (no such folder, no frames, a bad scene file).
"""
import argparse
import glob
import math
import os
import re
import shutil
import subprocess
import sys
import tomllib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import LinearSegmentedColormap, Normalize, TwoSlopeNorm  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

FRAME = re.compile(r"frame_(\d+)\.csv$")
# A projection view: (horizontal axis, vertical axis, the axis looked along); 0 = x, 1 = y, 2 = z.
VIEWS = {"side": (0, 1, 2), "front": (2, 1, 0), "top": (0, 2, 1)}
AXIS = "xyz"


class InputError(Exception):
    """Bad input: reported as one line, exit status 2."""


def frame_files(folder):
    """The frame files in folder, sorted by step, as (step, path)."""
    if not os.path.isdir(folder):
        raise InputError(f"{folder}: no such folder")
    frames = []
    for path in glob.glob(os.path.join(folder, "frame_*.csv")):
        m = FRAME.search(os.path.basename(path))
        if m:
            frames.append((int(m.group(1)), path))
    if not frames:
        raise InputError(f"{folder}: no frame_NNNNNN.csv files (write them with simulate --every=K --frames={folder})")
    return sorted(frames)


def read_frame(path):
    """Positions (n, 3), velocities (n, 3) and jp (n,) or None, as float32 arrays."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    need = ["x", "y", "z", "vx", "vy", "vz"]
    missing = [c for c in need if c not in header]
    if missing:
        raise InputError(f"{path}: not a particle CSV (no column {', '.join(missing)})")
    cols = [header.index(c) for c in need] + ([header.index("jp")] if "jp" in header else [])
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=cols, dtype=np.float64, ndmin=2)
    data = data.astype(np.float32)
    return data[:, 0:3], data[:, 3:6], (data[:, 6] if len(cols) == 7 else None)


def rotation(w, t):
    """The rotation by |w| t about w / |w| (Rodrigues), as a 3x3 array."""
    w = np.asarray(w, dtype=float)
    n = np.linalg.norm(w)
    if n == 0 or t == 0:
        return np.eye(3)
    k = w / n
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    a = n * t
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


class Scene:
    """What rendering needs from a scene file: domain, dt, model and colliders."""

    def __init__(self, path):
        try:
            with open(path, "rb") as f:
                doc = tomllib.load(f)
        except OSError as e:
            raise InputError(f"{path}: {e.strerror}")
        except tomllib.TOMLDecodeError as e:
            raise InputError(f"{path}: {e}")
        self.name = os.path.splitext(os.path.basename(path))[0]
        grid, time = doc.get("grid", {}), doc.get("time", {})
        self.origin = np.array(grid.get("origin", [0.0, 0.0, 0.0]), dtype=float)
        self.size = np.array(grid.get("size", [1.0, 1.0, 1.0]), dtype=float)
        if "dt" not in time:
            raise InputError(f"{path}: [time] dt is missing")
        self.dt = float(time["dt"])
        self.model = doc.get("material", {}).get("model", "linear")
        self.colliders = doc.get("collider", [])
        for i, c in enumerate(self.colliders):
            if c.get("shape") not in ("plane", "sphere", "box"):
                raise InputError(f"{path}: [[collider]] {i + 1}: unknown shape {c.get('shape')!r}")

    def box_corners(self):
        lo, hi = self.origin, self.origin + self.size
        return lo, hi


def plane_polygon(point, normal, lo, hi):
    """The polygon where the plane (x - point) . normal = 0 cuts the box [lo, hi], ordered
    around its centre; empty when they do not meet."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    p0 = np.asarray(point, float)
    corners = np.array([[lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1], lo[2] if i & 4 == 0 else hi[2]]
                        for i in range(8)])
    d = (corners - p0) @ n
    pts = []
    for a in range(8):
        for b in range(a + 1, 8):
            if bin(a ^ b).count("1") != 1:  # the 12 edges join corners one bit apart
                continue
            if d[a] == 0:
                pts.append(corners[a])
            if (d[a] < 0) != (d[b] < 0) and d[a] != 0 and d[b] != 0:
                s = d[a] / (d[a] - d[b])
                pts.append(corners[a] + s * (corners[b] - corners[a]))
    if len(pts) < 3:
        return np.zeros((0, 3))
    pts = np.unique(np.round(np.array(pts), 12), axis=0)
    c = pts.mean(axis=0)
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    ang = np.arctan2((pts - c) @ v, (pts - c) @ u)
    return pts[np.argsort(ang)]


def box_edges(center, half, R):
    """The 12 edges of a box as pairs of 3D points."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    corners = np.asarray(center, float) + (signs * np.asarray(half, float)) @ R.T
    return [(corners[a], corners[b]) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]


def collider_pose(c, t):
    """The collider's centre (or plane point) and rotation at time t, as the grid update
    places it (README, File formats): c0 + velocity t, rotated by |w| t about w."""
    c0 = np.asarray(c.get("point", c.get("center", [0.0, 0.0, 0.0])), float)
    return c0 + np.asarray(c.get("velocity", [0.0, 0.0, 0.0]), float) * t, rotation(c.get("angular_velocity", [0, 0, 0]), t)


COLLIDER_STYLE = dict(color="0.35", alpha=0.35)


def draw_colliders_3d(ax, scene, t, to_plot, planes):
    """Planes (planes=True) go under the particles, which mostly sit on top of them; spheres
    and boxes over them, so that a buried one still shows (translucent)."""
    lo, hi = scene.box_corners()
    for c in scene.colliders:
        if (c["shape"] == "plane") != planes:
            continue
        centre, R = collider_pose(c, t)
        if c["shape"] == "plane":
            poly = plane_polygon(centre, R @ np.asarray(c["normal"], float), lo, hi)
            if len(poly):
                ax.add_collection3d(Poly3DCollection([to_plot(poly)], facecolor="0.5", edgecolor="0.25", alpha=0.3))
        elif c["shape"] == "sphere":
            r = float(c["radius"])
            u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
            pts = np.stack([np.cos(u) * np.sin(v), np.cos(v), np.sin(u) * np.sin(v)], axis=-1) * r + centre
            q = to_plot(pts.reshape(-1, 3)).reshape(pts.shape)
            ax.plot_surface(q[..., 0], q[..., 1], q[..., 2], color="0.45", alpha=0.45, linewidth=0, shade=True)
        else:
            for a, b in box_edges(centre, c["half"], R):
                seg = to_plot(np.array([a, b]))
                ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="0.25", lw=1.2)


def draw_colliders_2d(ax, scene, t, h, v):
    lo, hi = scene.box_corners()
    for c in scene.colliders:
        centre, R = collider_pose(c, t)
        if c["shape"] == "plane":
            poly = plane_polygon(centre, R @ np.asarray(c["normal"], float), lo, hi)
            if len(poly):
                ax.fill(poly[:, h], poly[:, v], facecolor="0.5", alpha=0.25, zorder=1)
                closed = np.vstack([poly, poly[:1]])
                ax.plot(closed[:, h], closed[:, v], color="0.25", lw=1.5, zorder=3)
        elif c["shape"] == "sphere":
            ax.add_patch(plt.Circle((centre[h], centre[v]), float(c["radius"]), facecolor="0.5", edgecolor="0.2",
                                    alpha=0.6, zorder=3))
        else:
            for a, b in box_edges(centre, c["half"], R):
                ax.plot([a[h], b[h]], [a[v], b[v]], color="0.25", lw=1.2, zorder=3)


def colour_values(mode, frames, layers):
    """The value each particle is coloured by in each frame, its label and the colour map."""
    if mode == "speed":
        return [np.linalg.norm(f[1], axis=1) for f in frames], "speed |v| (m/s)", "viridis"
    if mode == "jp":
        if any(f[2] is None for f in frames):
            raise InputError("--color=jp: the frames have no jp column (only snow and sand write it)")
        # Packed (jp < 1) dark blue, unchanged (jp = 1) a snow-like pale blue that still
        # shows on white, loosened (jp > 1) red.
        cmap = LinearSegmentedColormap.from_list("jp", [(0.0, "#08306b"), (0.5, "#9ecae1"), (0.53, "#fdae6b"),
                                                        (1.0, "#a50f15")])
        return [np.log2(np.maximum(f[2], 1e-30)) for f in frames], "jp (plastic volume ratio, log scale)", cmap
    if mode == "height":
        return [f[0][:, 1] for f in frames], "height y (m)", "viridis"
    return [layers for _ in frames], "height in the first frame (m)", "turbo"


def colour_norm(mode, values):
    """One colour scale for all frames. jp: log2 jp from the 0.5th to the 99.5th percentile
    over all frames, split at 0 (jp = 1) so that packing and loosening each get their half
    of the map; speed: 0 to the 99.5th percentile; the rest: min to max."""
    if mode == "jp":
        lo = min(min(float(np.percentile(v, 0.5)) for v in values), -0.05)
        hi = max(max(float(np.percentile(v, 99.5)) for v in values), 0.05)
        return TwoSlopeNorm(vcenter=0.0, vmin=lo, vmax=hi)
    if mode == "speed":
        return Normalize(0.0, max(max(float(np.percentile(v, 99.5)) for v in values), 1e-6))
    lo = min(float(v.min()) for v in values)
    hi = max(float(v.max()) for v in values)
    return Normalize(lo, hi if hi > lo else lo + 1e-6)


def auto_point_size(args, x, lo, hi):
    """A marker area (points^2) at which neighbouring particles about touch on screen, so a
    surface looks closed: the particle spacing (bounding box volume / count)^(1/3) of the
    first frame against the pixels per metre of the domain's longest side."""
    ext = np.maximum(x.max(axis=0) - x.min(axis=0), 1e-9)
    spacing = (float(np.prod(ext)) / max(len(x), 1)) ** (1 / 3)
    px_per_m = 0.6 * args.width * args.dpi / float(np.max(hi - lo))
    side_pt = spacing * px_per_m * 72 / args.dpi
    return float(np.clip(side_pt ** 2, 0.3, 20.0))


def render(args):
    every = frame_files(args.folder)
    frames = every[:: args.stride]
    if args.last and frames[-1] != every[-1]:
        frames.append(every[-1])
    scene = Scene(args.scene) if args.scene else None
    dt = args.dt if args.dt else (scene.dt if scene else None)
    data = []
    for step, path in frames:
        try:
            data.append(read_frame(path))
        except ValueError as e:
            raise InputError(f"{path}: {e}")
    mode = args.color
    if mode == "auto":
        model = scene.model if scene else None
        mode = "jp" if model == "snow" and data[0][2] is not None else "layers" if model == "sand" else "speed"
    # layers: the height in the folder's first frame, whatever the stride.
    layers = (data[0] if frames[0] == every[0] else read_frame(every[0][1]))[0][:, 1] if mode == "layers" else None
    values, label, cmap = colour_values(mode, data, layers)
    norm = colour_norm(mode, values)
    if scene:
        lo, hi = scene.box_corners()
    else:
        lo = np.min([d[0].min(axis=0) for d in data], axis=0)
        hi = np.max([d[0].max(axis=0) for d in data], axis=0)
    point_size = args.point_size or auto_point_size(args, data[0][0], lo, hi)
    out = args.out or os.path.join(args.folder, "png")
    os.makedirs(out, exist_ok=True)
    for old in glob.glob(os.path.join(out, "frame_*.png")):  # a stale frame would end up in the movie
        os.remove(old)
    title = args.title or (scene.name if scene else os.path.basename(os.path.normpath(args.folder)))
    # Enough decimals of t to tell frames apart (at least 3).
    gap = min((b[0] - a[0] for a, b in zip(frames, frames[1:])), default=frames[0][0]) * (dt or 0)
    decimals = max(3, -math.floor(math.log10(gap))) if gap > 0 else 3
    written = []
    for (step, _), (x, _, _), val in zip(frames, data, values):
        t = step * dt if dt else None
        fig = plt.figure(figsize=(args.width, args.height), dpi=args.dpi)
        if args.view == "3d":
            ax = fig.add_axes([-0.04, -0.02, 0.9, 0.98], projection="3d", computed_zorder=False)
            # y is up in the scene, z is up in matplotlib: plot (x, z, y).
            to_plot = lambda p: np.asarray(p)[..., [0, 2, 1]]  # noqa: E731
            q = to_plot(x)
            if scene:
                draw_colliders_3d(ax, scene, t, to_plot, planes=True)
            sc = ax.scatter(q[:, 0], q[:, 1], q[:, 2], c=val, cmap=cmap, norm=norm, s=point_size,
                            linewidths=0, depthshade=True)
            if scene:
                draw_colliders_3d(ax, scene, t, to_plot, planes=False)
            L, H = to_plot(lo), to_plot(hi)
            ax.set_xlim(L[0], H[0])
            ax.set_ylim(L[1], H[1])
            ax.set_zlim(L[2], H[2])
            ax.set_box_aspect(tuple(H - L), zoom=args.zoom)
            ax.set_xlabel("x")
            ax.set_ylabel("z")
            ax.set_zlabel("y")
            ax.view_init(elev=args.elev, azim=args.azim)
            ax.tick_params(labelsize=6)
        else:
            h, v, depth = VIEWS[args.view]
            ax = fig.add_axes([0.08, 0.1, 0.76, 0.8])
            order = np.argsort(x[:, depth] if args.view != "front" else -x[:, depth])  # far ones first
            if args.view == "top":
                order = np.argsort(x[:, 1])
            sc = ax.scatter(x[order, h], x[order, v], c=val[order], cmap=cmap, norm=norm,
                            s=point_size, linewidths=0, zorder=2)
            if scene:
                draw_colliders_2d(ax, scene, t, h, v)
            ax.set_xlim(lo[h], hi[h])
            ax.set_ylim(lo[v], hi[v])
            ax.set_aspect("equal")
            ax.set_xlabel(AXIS[h])
            ax.set_ylabel(AXIS[v])
            ax.tick_params(labelsize=7)
        cbar = fig.colorbar(sc, cax=fig.add_axes([0.88, 0.25, 0.02, 0.5]))
        if mode == "jp":  # ticks on both halves, labelled with jp itself
            ticks = [norm.vmin, norm.vmin / 2, 0.0, norm.vmax / 2, norm.vmax]
            cbar.set_ticks(ticks, labels=[f"{2 ** v:.3g}" for v in ticks])
        cbar.set_label(label, fontsize=8)
        cbar.ax.tick_params(labelsize=7)
        when = f"t = {t:.{decimals}f} s, " if t is not None else ""
        fig.suptitle(f"{title}: {when}step {step}, {len(x)} particles", fontsize=9)
        path = os.path.join(out, f"frame_{step:06d}.png")
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
        if not args.quiet:
            print(f"render_frames: {path}", file=sys.stderr)
    print(f"render_frames: {len(written)} PNG frames in {out} (colour: {mode}, {norm.vmin:.3g} .. {norm.vmax:.3g})")
    movie(args, out, written, title)
    return written


def movie(args, out, written, title):
    if args.no_movie:
        return
    name = os.path.join(out, f"{title}")
    if shutil.which("ffmpeg"):
        cmd = ["ffmpeg", "-y", "-loglevel", "error", "-framerate", str(args.fps), "-pattern_type", "glob",
               "-i", os.path.join(out, "frame_*.png"), "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
               "-c:v", "libx264", "-pix_fmt", "yuv420p", name + ".mp4"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            print(f"render_frames: ffmpeg failed, no MP4: {r.stderr.strip()}", file=sys.stderr)
        else:
            print(f"render_frames: {name}.mp4")
    else:
        print("render_frames: ffmpeg is not installed: no MP4 (the PNG frames are there; --gif makes an animated GIF)")
    if args.gif:
        try:
            from PIL import Image
        except ImportError:
            print("render_frames: Pillow is not installed: no GIF", file=sys.stderr)
            return
        images = [Image.open(p).convert("RGB").quantize(colors=128) for p in written]
        images[0].save(name + ".gif", save_all=True, append_images=images[1:], duration=int(1000 / args.fps), loop=0)
        print(f"render_frames: {name}.gif")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", help="the folder simulate --frames wrote")
    ap.add_argument("--scene", help="the scene file the frames come from (domain, dt, colliders)")
    ap.add_argument("--out", help="folder for the PNG files (default FOLDER/png)")
    ap.add_argument("--stride", type=int, default=1, help="render every N-th frame (default 1)")
    ap.add_argument("--last", action="store_true", help="with --stride, render the last frame too")
    ap.add_argument("--view", choices=["3d", *VIEWS], default="3d",
                    help="3d (a 3D scatter, y up), or an orthographic projection: side (x-y), front (z-y), top (x-z)")
    ap.add_argument("--color", choices=["auto", "speed", "jp", "height", "layers"], default="auto")
    ap.add_argument("--dt", type=float, help="the time step, if simulate ran with --dt (default: the scene's)")
    ap.add_argument("--title", help="title (default: the scene's name)")
    ap.add_argument("--point-size", type=float,
                    help="marker area in points^2 (default: about touching at the first frame's spacing)")
    ap.add_argument("--width", type=float, default=6.4, help="inches (default 6.4)")
    ap.add_argument("--height", type=float, default=4.8, help="inches (default 4.8)")
    ap.add_argument("--dpi", type=int, default=100)
    ap.add_argument("--elev", type=float, default=18.0, help="3d view: elevation in degrees")
    ap.add_argument("--azim", type=float, default=-60.0, help="3d view: azimuth in degrees")
    ap.add_argument("--zoom", type=float, default=1.0, help="3d view: zoom of the box (default 1)")
    ap.add_argument("--fps", type=int, default=20, help="movie frames per second")
    ap.add_argument("--gif", action="store_true", help="also write an animated GIF (needs Pillow)")
    ap.add_argument("--no-movie", action="store_true", help="PNG frames only")
    ap.add_argument("--quiet", "-q", action="store_true", help="no line per frame")
    args = ap.parse_args(argv)
    if args.stride < 1:
        ap.error("--stride must be >= 1")
    try:
        render(args)
    except InputError as e:
        print(f"render_frames: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
