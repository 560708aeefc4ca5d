"""Plots (matplotlib, optional extra ``plot``): for display only, never for decisions."""
from __future__ import annotations


def _pyplot():
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError("plots need matplotlib: pip install 'cusp-explorer[plot]'") from exc
    return plt


def plot_counts(analysis, ax=None, rho1_max: float | None = None):
    """Step plot of the number of cusps against rho1, with the DV points as vertical lines.
    Returns the matplotlib Axes."""
    plt = _pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(9, 3.5))
    last = analysis.boundaries[-1].value if analysis.boundaries else 1.0
    top = rho1_max or 1.1 * last
    xs, ys = [], []
    for iv in analysis.intervals:
        lo, hi = iv.lo_float, iv.hi_float if iv.hi_float is not None else top
        xs += [lo, hi]
        ys += [iv.cusps, iv.cusps]
    ax.plot(xs, ys, lw=1.5)
    for p in analysis.boundaries:
        ax.axvline(p.value, color="0.8", lw=0.6, zorder=0)
    ax.set_xlim(0, top)
    ax.set_xlabel("rho1")
    ax.set_ylabel("number of cusps")
    ax.set_title(f"{analysis.geometry}: max {analysis.max_cusps} cusps", fontsize=8)
    return ax


def plot_cusps(points, ax=None, rho1=None):
    """The cusp configurations of one slice in the (rho2, rho3) plane.  Returns the Axes."""
    plt = _pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.scatter([p.rho2 for p in points], [p.rho3 for p in points], marker="x")
    ax.set_xlabel("rho2")
    ax.set_ylabel("rho3")
    if rho1 is not None:
        ax.set_title(f"{len(points)} cusps at rho1 = {rho1}")
    return ax
