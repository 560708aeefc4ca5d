"""Sensitivities of the DV points to the design: d rho1* / dp by the implicit function theorem
on the local DV system G_k at each DV point's certified msolve box: floats (a steering value,
measured against finite differences of exact analyses to ~1e-11 relative), or, with
``certified=True``, an enclosure: the same linear system G_Z dZ = -G_p solved in interval
arithmetic (arb, preconditioned) over the msolve box, where the checks of an event certificate
(sign of b, rows {dE_i : i != k} independent, tangent of Gamma_k non-zero) hold, so that the DV
point is the regular solution of G_k the implicit function theorem speaks of.""" 
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import flint
import numpy as np

from ..arith.balls import PRECISION, arb_precision, ball, bounds
from ..arith.exact import to_ratio
from ..analysis.counting import Analysis, analyze
from ..analysis.discriminant import DVSolutions
from ..model import Geometry
from .local import box_points, choose_minor
from .events import on_curve
from .system import PARAMS, SegmentSystem

__all__ = ["Sensitivity", "sensitivities"]


@dataclass(frozen=True)
class Sensitivity:
    """One DV point of ``analyze(g)``: ``index`` in ``analysis.dv_points``, its rho1 (float),
    the minor k (0-based) of its local system, and d rho1*/dp for each parameter of
    ``gradient`` (float, from the implicit function theorem at the polished point; None when
    the local system is not regular there); ``enclosure`` (with ``certified=True``): for each
    parameter exact bounds (lo, hi) of d rho1*/dp, or None where the interval solve failed."""
    index: int
    rho1: float
    minor: int | None
    gradient: dict
    enclosure: dict | None = None

    def to_dict(self) -> dict:
        out = {"index": self.index, "rho1": self.rho1,
               "minor": None if self.minor is None else self.minor + 1,
               "gradient": dict(self.gradient)}
        if self.enclosure is not None:
            out["enclosure"] = {k: None if v is None else [to_ratio(v[0]), to_ratio(v[1])]
                                for k, v in self.enclosure.items()}
        return out


def _tangent(fs, z, t) -> np.ndarray:
    """dZ/dt = -G_Z^-1 G_t at (z, t)."""
    _, J = fs([*z, t])
    return -np.linalg.solve(J[:, :6], J[:, 6])


def _drho(z, dz) -> float:
    return float((z[0] * dz[0] + z[1] * dz[1]) / np.hypot(z[0], z[1]))


def _enclosure(seg: SegmentSystem, k: int, box, b3x, sigma: int):
    """Exact bounds of d rho1*/dt at t = 0 over the msolve box (x, y, c, s, b) of one DV point
    (b3x exact), by an interval solve of G_Z dZ = -G_t; None when the checks or the solve
    fail."""
    E = seg.exact(k)
    centre = [(lo + hi) / 2 for lo, hi in zip(box.lo, box.hi)] + [b3x, Fraction(0)]
    radii = [(hi - lo) / 2 for lo, hi in zip(box.lo, box.hi)] + [Fraction(0), Fraction(0)]
    with arb_precision(PRECISION["events"]):
        pt = E.point(centre, radii)
        if not on_curve(E, pt, (box.lo[4], box.hi[4]), sigma):
            return None
        rows = [[m.enclose(pt) for m in row] for row in E.dG]
        A = flint.arb_mat([row[:6] for row in rows])
        g_t = flint.arb_mat([[row[6]] for row in rows])
        try:
            dz = A.solve(-g_t, algorithm="precond")
        except ZeroDivisionError:
            return None
        x, y = ball(box.lo[0], box.hi[0]), ball(box.lo[1], box.hi[1])
        d = (x * dz[0, 0] + y * dz[1, 0]) / (x * x + y * y).sqrt()
        return bounds(d) if d.is_finite() else None


def sensitivities(g: Geometry, analysis: Analysis | None = None, dv: DVSolutions | None = None,
                  *, direction=None, workers: int = 1,
                  certified: bool = False) -> list[Sensitivity]:
    """d rho1*/dp for every DV point of ``analyze(g)`` (the boxes of ``dv``, by default
    ``analysis.dv``; the analysis is made, keeping its DV boxes, when not given: one DV msolve
    call).

    ``direction``: None for the six parameters (A2x, A3x, A3y, d1, d2, d3) one by one, else a
    dict {param: value} or a 6-vector, whose directional derivative is reported under the key
    ``"direction"``.  dX/dp = -F_X^-1 F_p with b and b3x unknowns of the system (so F_p holds
    their dependence on d1, d2, d3), d rho1*/dp = (x dx/dp + y dy/dp) / rho1*.  Floats: a
    steering value; with ``certified``, also the enclosure of each derivative (module
    docstring).  A DV point holding several DV solutions gives one entry per solution."""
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
    boxes = [box for group in dv.boxes for box in group]
    for (n, z0), box in zip(box_points(g, dv), boxes):
        chosen = choose_minor(base, z0, 0.0, dv.vanishing or (0, 1))
        if chosen is None:
            out.append(Sensitivity(n, analysis.dv_points[n].value, None,
                                   {name: None for name in dirs},
                                   {name: None for name in dirs} if certified else None))
            continue
        k, z = chosen
        grad = {name: _drho(z, _tangent(seg.floats(k), z, 0.0)) for name, seg in systems.items()}
        enclosure = None
        if certified:
            enclosure = {name: _enclosure(seg, k, box, g.b3x, g.sigma)
                         for name, seg in systems.items()}
        out.append(Sensitivity(n, float(np.hypot(z[0], z[1])), k, grad, enclosure))
    return out
