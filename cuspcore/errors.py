"""The errors cuspcore raises.  Each message says what failed and why."""
from .model import GeometryError
from .msolve import MsolveError, MsolveTimeout, PositiveDimensional

__all__ = ["GeometryError", "CertificationError", "DegenerateGeometry", "MsolveError",
           "MsolveTimeout", "PositiveDimensional"]


class CertificationError(ArithmeticError):
    """An exact step could not be certified (e.g. two DV points not separated); no result is
    given rather than an uncertified one."""


class DegenerateGeometry(CertificationError):
    """The design breaks an assumption of the method (the cusp set is not a curve with finitely
    many critical points, or cusps are not simple); counts would not be meaningful."""
