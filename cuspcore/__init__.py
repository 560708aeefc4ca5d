"""cuspcore: certified cusp points of 3-RPR planar parallel manipulators.

Exact over Q (the platform coordinate b3y is an algebraic unknown b with b^2 = beta), with
certified real root isolation by msolve.  Public API::

    from cuspcore import Geometry, PAPER_ROBOT, analyze, analyze_both, cusps
    a = analyze(PAPER_ROBOT)       # DV points and the count on every interval
    a.max_cusps, a.count_at("14.98"), cusps(PAPER_ROBOT, "14.98")
    a, m = analyze_both(PAPER_ROBOT)   # the robot and its mirror platform from one DV call
"""
from .analysis.counting import (Analysis, Interval, analyze, analyze_both,
                                analyze_orientations, count_cusps)
from .analysis.cusp import CuspPoint, cusps
from .analysis.discriminant import DVPoint, discriminant_variety, dv_solutions
from .errors import (CertificationError, DegenerateGeometry, GeometryError, MsolveError,
                     MsolveTimeout, TimeLimit)
from .model import PAPER_ROBOT, Geometry
from .analysis import ladder

__version__ = "0.1.0"

__all__ = ["Geometry", "PAPER_ROBOT", "analyze", "analyze_both", "analyze_orientations",
           "Analysis", "Interval", "DVPoint", "cusps", "CuspPoint", "count_cusps",
           "discriminant_variety", "dv_solutions", "ladder", "GeometryError",
           "CertificationError", "DegenerateGeometry", "TimeLimit", "MsolveError",
           "MsolveTimeout", "__version__"]
