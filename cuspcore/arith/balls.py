"""arb balls from exact rationals and back, and the working precision of each certified step.

Every interval computation of cuspcore runs in flint's arb ball arithmetic: a ball holds the
exact value, whatever the rounding.  The conversions here are the only ones: ``fmpq`` (a
Fraction as flint's exact rational), ``ball`` (an arb holding a closed rational interval, or a
point), ``bounds`` / ``to_fraction`` (an arb's ends as exact rationals, which they are: arb's
ends are dyadic).  ``arb_precision`` sets flint's process-global precision for a block.
"""
from __future__ import annotations

import threading
from contextlib import contextmanager
from fractions import Fraction

import flint

__all__ = ["PRECISION", "arb_precision", "fmpq", "ball", "bounds", "to_fraction"]

# Working precisions (bits), one per certified step.  Balls stay valid at any precision; these
# are high enough that the signs and inclusions they decide are decided (measured on the paper's
# robot and the record designs; a lower one leaves some undecided, never wrong).
PRECISION = {
    "crossing": 256,     # the sign of d2 rho1^2 along C at a DV point (analysis.crossing)
    "proof": 512,        # Krawczyk boxes of radius 2^-100 around a slice's cusps (checks.proof)
    "verify": 320,       # the direct-kinematics sextic at a cusp (checks.verify)
    "events": 512,       # Krawczyk boxes of radius 2^-90 of swaps and folds (family.events)
    "motion": 128,       # pieces of a motion, boxes ~1e-6 relative (motion.pose)
}

_PRECISION_LOCK = threading.RLock()


@contextmanager
def arb_precision(bits: int):
    """Run a block with flint's (process-global) arb precision at least ``bits``, restoring it
    after.  A lock keeps threads from changing the precision under each other's feet (balls
    stay valid either way, but a lowered precision could leave a sign undecided)."""
    with _PRECISION_LOCK:
        old = flint.ctx.prec
        flint.ctx.prec = max(old, bits)
        try:
            yield
        finally:
            flint.ctx.prec = old


def fmpq(q) -> flint.fmpq:
    """``q`` (a Fraction, an int, or a flint rational) as flint's exact rational."""
    if isinstance(q, flint.fmpq):
        return q
    q = Fraction(q)
    return flint.fmpq(q.numerator, q.denominator)


def ball(lo, hi=None) -> flint.arb:
    """An arb ball containing the closed rational interval [lo, hi] (``hi`` None: the point
    ``lo``).  Floats are taken as the exact binary value they hold."""
    def one(q):
        return flint.arb(q) if isinstance(q, float) else flint.arb(fmpq(q))
    if hi is None or hi == lo:
        return one(lo)
    return one(lo).union(one(hi))


def to_fraction(a: flint.arb) -> Fraction:
    """The exact value of an arb of radius 0 (as ``arb.lower()`` / ``arb.upper()`` return)."""
    man, exp = a.mid().man_exp()
    man, exp = int(man), int(exp)
    return Fraction(man * 2 ** exp) if exp >= 0 else Fraction(man, 2 ** -exp)


def bounds(a: flint.arb) -> tuple[Fraction, Fraction]:
    """Exact rational lower and upper bounds of the ball ``a``."""
    return to_fraction(a.lower()), to_fraction(a.upper())
