"""Figures of a certified assembly-mode changing motion (``cuspcore.motion.Motion``).

The conventions of ``cuspcore.display.plots``: each ``plot_*`` draws on the Axes it is given
and returns it, or creates a ``matplotlib.figure.Figure`` (never pyplot); artists carry gids:

* ``plot_motion_slice``: the slice (``singular-curve``, ``cusps`` as in ``plot_slice``), the
  loop (``motion-path``), its first vertex (``motion-start``), and a zoom on the loop (its own
  Axes, markers ``motion-path-zoom``, ``singular-curve-zoom``);
* ``plot_workspace``: the base (``base``: A1, A2, A3), the platform triangle at poses along the
  motion (``platform``, light), at the start and end (``platform-start``, ``platform-end``),
  the legs at the start and end (``legs-start``, ``legs-end``) and the path of B1
  (``B1-path``);
* ``animate_motion``: a GIF of the robot moving along the loop, with matplotlib's
  ``PillowWriter`` (Pillow ships with matplotlib; no display needed).

Floats are for display only: the poses drawn are the centres of the certified boxes.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..arith.exact import to_str

__all__ = ["plot_motion_slice", "plot_workspace", "animate_motion", "platform_points"]

PATH_COLOR = "#2a9d8f"
START_COLOR = "#e76f51"
END_COLOR = "#6a4c93"
BASE_COLOR = "0.2"


def _figure(figsize):
    from matplotlib.figure import Figure
    return Figure(figsize=figsize, layout="constrained")


def platform_points(g, X) -> np.ndarray:
    """B1, B2, B3 (shape (3, 2)) of the pose X = (x, y, c, s), floats."""
    x, y, c, s = (float(v) for v in X)
    d1, b3x = float(g.d1), float(g.b3x)
    b = g.sigma * math.sqrt(float(g.beta))
    return np.array([[x, y], [x + d1 * c, y + d1 * s], [x + b3x * c - b * s, y + b3x * s + b * c]])


def _base(g) -> np.ndarray:
    return np.array([[0.0, 0.0], [float(g.A2x), 0.0], [float(g.A3x), float(g.A3y)]])


def _loop_xy(motion) -> np.ndarray:
    return np.array([[float(a), float(b)] for a, b in motion.path])


def plot_motion_slice(motion, ax=None, points=None, *, zoom_ax=None, grid: int = 360):
    """The slice rho1 of the motion (singular curve and certified cusps, ``plot_slice``) with
    the loop around its cusp; a zoom on the loop on ``zoom_ax`` (by default a second panel when
    this function makes the Figure, else an inset).  Returns the main Axes."""
    from .plots import plot_slice
    from .curves import singular_curve
    if ax is None:
        fig = _figure((11, 5.6))
        ax, zoom_ax = fig.subplots(1, 2, width_ratios=[1.25, 1])
    plot_slice(motion.geometry, motion.rho1, ax=ax, points=points, zoom=False, grid=grid,
               title=False)
    xy = _loop_xy(motion)
    ax.plot(xy[:, 0], xy[:, 1], color=PATH_COLOR, lw=1.6, gid="motion-path",
            label="certified loop", zorder=5)
    ax.plot(xy[:1, 0], xy[:1, 1], "o", color=START_COLOR, ms=5, gid="motion-start", zorder=6)
    k = motion.cusp_index
    ax.set_title(f"slice rho1 = {to_str(motion.rho1)}: loop around cusp #{k}, mode "
                 f"{motion.start_mode} -> {motion.end_mode} ({len(motion.pieces)} certified "
                 "pieces)", fontsize=9)
    if zoom_ax is None:
        zoom_ax = ax.inset_axes([0.62, 0.62, 0.36, 0.36])
    # the zoom, in the loop's own frame: along the cusp's tangent (cusp -> start vertex) and
    # across it, stretched; the cusp region is a sector often 1e-3 rad wide, invisible at equal
    # scales, so the loop would look like a segment
    pts = [motion.cusp] if motion.cusp is not None else []
    curve = singular_curve(motion.geometry, motion.rho1, pts, grid=grid, refine=256)
    c = (np.array([motion.cusp.rho2, motion.cusp.rho3]) if motion.cusp is not None
         else xy[:-1].mean(axis=0))
    eu = xy[0] - c
    eu = eu / np.linalg.norm(eu)
    en = np.array([-eu[1], eu[0]])
    local = lambda q: np.stack([(q - c) @ eu, (q - c) @ en], axis=-1)  # noqa: E731
    lxy = local(xy)
    wu = 1.3 * float(np.abs(lxy[:, 0]).max())
    wn = 1.6 * max(float(np.abs(lxy[:, 1]).max()), 1e-300)
    for line in curve.joint:
        ll = local(line)
        keep = (np.abs(ll[:, 0]) < 2 * wu) & (np.abs(ll[:, 1]) < 2 * wn)
        if keep.any():
            seg = np.where(keep[:, None], ll, np.nan)
            zoom_ax.plot(seg[:, 0], seg[:, 1] / wn, color="#1f4e99", lw=1.0,
                         gid="singular-curve-zoom")
    zoom_ax.plot(lxy[:, 0], lxy[:, 1] / wn, "-o", color=PATH_COLOR, ms=3, lw=1.4,
                 gid="motion-path-zoom")
    zoom_ax.plot(lxy[:1, 0], lxy[:1, 1] / wn, "o", color=START_COLOR, ms=7,
                 gid="motion-start-zoom")
    if motion.cusp is not None:
        zoom_ax.plot([0], [0], "o", mfc="none", mec="#c0392b", ms=8, mew=1.5, gid="cusps-zoom")
    zoom_ax.set_xlim(-wu, wu)
    zoom_ax.set_ylim(-1, 1)
    zoom_ax.tick_params(labelsize=7)
    zoom_ax.set_xlabel("along the cusp's tangent (rho from the cusp)", fontsize=8)
    zoom_ax.set_ylabel(f"across it (units of {wn:.2g}: stretched x{wu / wn:.2g})", fontsize=8)
    zoom_ax.set_title(f"the loop (depth {motion.radius:.2g}); start vertex in the cusp region",
                      fontsize=8)
    zoom_ax.grid(True, lw=0.4, color="0.9")
    return ax


def _triangle(ax, P, **kw):
    from matplotlib.patches import Polygon
    patch = Polygon(P, closed=True, **kw)
    ax.add_patch(patch)
    return patch


def plot_workspace(motion, ax=None, *, frames: int = 12):
    """The robot in the plane: base A1 A2 A3, the platform at ``frames`` poses along the motion
    (light), at the start and the end (highlighted, with their legs), and the path of B1.
    Returns the Axes."""
    g = motion.geometry
    if ax is None:
        ax = _figure((6.4, 6.0)).add_subplot()
    A = _base(g)
    ax.plot(A[:, 0], A[:, 1], "s", color=BASE_COLOR, ms=7, gid="base", label="base A1, A2, A3")
    for i, (x, y) in enumerate(A):
        ax.annotate(f"A{i + 1}", (x, y), xytext=(-4, -12), textcoords="offset points", fontsize=8)
    poses = motion.poses()
    B1 = poses[:, :2]
    ax.plot(B1[:, 0], B1[:, 1], color="0.5", lw=0.8, gid="B1-path", label="path of B1")
    for X in motion.poses(frames)[1:-1]:
        _triangle(ax, platform_points(g, X), fill=False, ec=PATH_COLOR, lw=0.7, alpha=0.45,
                  gid="platform")
    for X, color, tag in ((poses[0], START_COLOR, "start"), (poses[-1], END_COLOR, "end")):
        B = platform_points(g, X)
        _triangle(ax, B, fc=color, alpha=0.35, ec=color, lw=1.6, gid=f"platform-{tag}",
                  label=f"{tag}: mode {motion.start_mode if tag == 'start' else motion.end_mode}")
        for i, line in enumerate(zip(A, B)):
            line = np.array(line)
            ax.plot(line[:, 0], line[:, 1], color=color, lw=1.2, gid=f"legs-{tag}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.4, color="0.9")
    ax.legend(fontsize=8, loc="best")
    title = (f"start and end at the same leg lengths rho = ({to_str(motion.rho1)}, "
             f"{float(motion.path[0][0]):.6g}, {float(motion.path[0][1]):.6g}):\n"
             f"assembly mode {motion.start_mode} -> {motion.end_mode}, no singularity met")
    ax.set_title(title, fontsize=8)
    return ax


def animate_motion(motion, path, *, frames: int = 60, fps: int = 12, dpi: int = 80) -> Path:
    """A GIF of the robot along the loop (PillowWriter, no display).  Left: the loop in the
    (rho2, rho3) plane with the current leg lengths; right: the robot.  Returns the path."""
    from matplotlib.animation import PillowWriter
    from matplotlib.patches import Polygon
    g = motion.geometry
    path = Path(path)
    fig = _figure((9, 4.4))
    axj, axw = fig.subplots(1, 2, width_ratios=[1, 1.3])
    xy = _loop_xy(motion)
    axj.plot(xy[:, 0], xy[:, 1], "-", color=PATH_COLOR, lw=1.4, gid="motion-path")
    axj.set_aspect("equal", adjustable="datalim")
    axj.set_xlabel("rho2")
    axj.set_ylabel("rho3")
    axj.tick_params(labelsize=7)
    where = f"rho1 = {float(motion.rho1):g}"
    if motion.cusp is not None:
        axj.plot([motion.cusp.rho2], [motion.cusp.rho3], "o", mfc="none", mec="#c0392b", ms=8)
        where = f"around cusp #{motion.cusp_index} (circled), {where}"
    axj.set_title(f"leg lengths along the loop, {where}", fontsize=8)
    dot, = axj.plot([], [], "o", color=START_COLOR, ms=6)
    poses = motion.poses(frames)
    joints = motion.joints()
    jidx = np.linspace(0, len(joints) - 1, len(poses)).round().astype(int)
    A = _base(g)
    axw.plot(A[:, 0], A[:, 1], "s", color=BASE_COLOR, ms=7)
    allB = np.concatenate([platform_points(g, X) for X in poses] + [A])
    lo, hi = allB.min(axis=0), allB.max(axis=0)
    pad = 0.08 * float(max(hi - lo))
    axw.set_xlim(lo[0] - pad, hi[0] + pad)
    axw.set_ylim(lo[1] - pad, hi[1] + pad)
    axw.set_aspect("equal", adjustable="box")
    axw.tick_params(labelsize=7)
    axw.set_xlabel("x", fontsize=8)
    axw.set_ylabel("y", fontsize=8)
    start = platform_points(g, poses[0])
    axw.add_patch(Polygon(start, closed=True, fill=False, ec=START_COLOR, ls="--", lw=1))
    tri = Polygon(start, closed=True, fc=PATH_COLOR, alpha=0.5, ec=PATH_COLOR, lw=1.5)
    axw.add_patch(tri)
    legs = [axw.plot([], [], color="0.3", lw=1.2)[0] for _ in range(3)]
    title = axw.set_title("", fontsize=8)
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi):
        for i, X in enumerate(poses):
            B = platform_points(g, X)
            tri.set_xy(B)
            for leg, a, b in zip(legs, A, B):
                leg.set_data([a[0], b[0]], [a[1], b[1]])
            j = joints[jidx[i]]
            dot.set_data([j[0]], [j[1]])
            title.set_text(f"mode {motion.start_mode} -> {motion.end_mode}: frame {i + 1}/"
                           f"{len(poses)} (no singularity met, certified)")
            writer.grab_frame()
    return path
