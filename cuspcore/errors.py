"""Every error cuspcore raises, defined here.  Each message says what failed and why.

* ``GeometryError`` (a ``ValueError``): bad input; the message names the field and the reason.
* ``CertificationError`` (an ``ArithmeticError``): an exact step could not be certified, so no
  result is given; ``DegenerateGeometry`` is the case where the design itself breaks an
  assumption of the method, ``TimeLimit`` the case where the time given ran out.
* ``MsolveError`` (a ``RuntimeError``): msolve is missing, crashed or printed something that
  cannot be parsed; ``MsolveTimeout`` and ``PositiveDimensional`` are its two expected kinds.
"""

__all__ = ["GeometryError", "CertificationError", "DegenerateGeometry", "TimeLimit",
           "MsolveError", "MsolveTimeout", "PositiveDimensional"]


class GeometryError(ValueError):
    """Invalid input; the message names the field and the reason."""


class CertificationError(ArithmeticError):
    """An exact step could not be certified (e.g. two DV points not separated); no result is
    given rather than an uncertified one."""


class DegenerateGeometry(CertificationError):
    """The design breaks an assumption of the method (the cusp set is not a curve with finitely
    many critical points, or cusps are not simple); counts would not be meaningful."""


class TimeLimit(CertificationError):
    """A computation with a time limit of its own (a family's ``timeout``) did not finish
    within it; nothing uncertified is returned instead."""


class MsolveError(RuntimeError):
    """msolve is missing, crashed, or printed something we cannot parse."""


class MsolveTimeout(MsolveError):
    """msolve did not finish within the allowed time."""


class PositiveDimensional(MsolveError):
    """The system has infinitely many complex solutions (msolve answered ``[1, n, -1, []]``)."""
