"""Sensitivities of the DV points to the design: d rho1* / dp by the implicit function theorem
on the local DV system G_k at each DV point's certified msolve box (floats: a steering value,
measured against finite differences of exact analyses to ~1e-11 relative, not an enclosure)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..analysis.counting import Analysis, analyze
from ..analysis.discriminant import DVSolutions
from ..model import Geometry
from .local import box_points, choose_minor
from .system import PARAMS, SegmentSystem

__all__ = ["Sensitivity", "sensitivities"]


@dataclass(frozen=True)
class Sensitivity:
    """One DV point of ``analyze(g)``: ``index`` in ``analysis.dv_points``, its rho1 (float),
    the minor k (0-based) of its local system, and d rho1*/dp for each parameter of
    ``gradient`` (float, from the implicit function theorem at the polished point; None when
    the local system is not regular there)."""
    index: int
    rho1: float
    minor: int | None
    gradient: dict

    def to_dict(self) -> dict:
        return {"index": self.index, "rho1": self.rho1,
                "minor": None if self.minor is None else self.minor + 1,
                "gradient": dict(self.gradient)}


def _tangent(fs, z, t) -> np.ndarray:
    """dZ/dt = -G_Z^-1 G_t at (z, t)."""
    _, J = fs([*z, t])
    return -np.linalg.solve(J[:, :6], J[:, 6])


def _drho(z, dz) -> float:
    return float((z[0] * dz[0] + z[1] * dz[1]) / np.hypot(z[0], z[1]))


def sensitivities(g: Geometry, analysis: Analysis | None = None, dv: DVSolutions | None = None,
                  *, direction=None, workers: int = 1) -> list[Sensitivity]:
    """d rho1*/dp for every DV point of ``analyze(g)`` (the boxes of ``dv``, by default
    ``analysis.dv``; the analysis is made, keeping its DV boxes, when not given: one DV msolve
    call).

    ``direction``: None for the six parameters (A2x, A3x, A3y, d1, d2, d3) one by one, else a
    dict {param: value} or a 6-vector, whose directional derivative is reported under the key
    ``"direction"``.  dX/dp = -F_X^-1 F_p with b and b3x unknowns of the system (so F_p holds
    their dependence on d1, d2, d3), d rho1*/dp = (x dx/dp + y dy/dp) / rho1*.  Floats: a
    steering value (no enclosure).  A boundary holding several DV solutions gives one entry per
    solution."""
    if dv is None and analysis is not None:
        dv = analysis.dv
    if analysis is None or dv is None:
        analysis = analyze(g, workers=workers, keep_dv=True)
        dv = analysis.dv
    if direction is None:
        dirs = {f: {f: 1} for f in PARAMS}
    else:
        dirs = {"direction": direction}
    systems = {name: SegmentSystem.along(g, d) for name, d in dirs.items()}
    base = next(iter(systems.values()))
    out = []
    for n, z0 in box_points(g, dv):
        chosen = choose_minor(base, z0, 0.0, dv.vanishing or (0, 1))
        if chosen is None:
            out.append(Sensitivity(n, analysis.dv_points[n].value, None,
                                   {name: None for name in dirs}))
            continue
        k, z = chosen
        grad = {name: _drho(z, _tangent(seg.floats(k), z, 0.0)) for name, seg in systems.items()}
        out.append(Sensitivity(n, float(np.hypot(z[0], z[1])), k, grad))
    return out
