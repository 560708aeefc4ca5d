"""Exact rationals: parsing, rational interval arithmetic, square roots with outward rounding,
and the shortest rational in an open interval.  Nothing here ever goes through a float."""
from __future__ import annotations

import threading
from contextlib import contextmanager
from decimal import Decimal, InvalidOperation
from fractions import Fraction
from math import floor, isqrt

import flint

Interval = tuple[Fraction, Fraction]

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


def parse_rational(value, field: str, error=ValueError) -> Fraction:
    """``value`` (str like '15.91', '-3/7', '1e-2'; int; Fraction; Decimal) as an exact Fraction.

    Floats are refused: their binary value is almost never the decimal the user meant."""
    if isinstance(value, bool) or isinstance(value, float):
        raise error(f"{field}: give an exact number (a string such as '15.91' or an int), "
                    f"not a float {value!r}")
    if isinstance(value, (int, Fraction)):
        return Fraction(value)
    if isinstance(value, Decimal):
        if not value.is_finite():
            raise error(f"{field}: {value} is not a finite number")
        return Fraction(value)
    if isinstance(value, str):
        text = value.strip()
        try:
            if "/" in text:
                num, den = text.split("/")
                result = Fraction(int(num), int(den))
            else:
                d = Decimal(text)
                if not d.is_finite():
                    raise InvalidOperation
                result = Fraction(d)
        except (ValueError, ZeroDivisionError, InvalidOperation):
            raise error(f"{field}: {value!r} is not a number (expected e.g. 15.91 or 3/7)") from None
        return result
    raise error(f"{field}: unsupported type {type(value).__name__}")


def to_str(q: Fraction) -> str:
    """Shortest exact text for q: a terminating decimal when there is one, else 'p/q'."""
    if q.denominator == 1:
        return str(q.numerator)
    den = q.denominator
    twos = fives = 0
    while den % 2 == 0:
        den //= 2
        twos += 1
    while den % 5 == 0:
        den //= 5
        fives += 1
    if den == 1 and max(twos, fives) <= 40:
        return format(Decimal(q.numerator) / Decimal(q.denominator), "f")
    return f"{q.numerator}/{q.denominator}"


def i_add(a: Interval, b: Interval) -> Interval:
    return a[0] + b[0], a[1] + b[1]


def i_mul(a: Interval, b: Interval) -> Interval:
    p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    return min(p), max(p)


def i_scale(k: Fraction, a: Interval) -> Interval:
    return (k * a[0], k * a[1]) if k >= 0 else (k * a[1], k * a[0])


def i_sq(a: Interval) -> Interval:
    lo, hi = a
    if lo >= 0:
        return lo * lo, hi * hi
    if hi <= 0:
        return hi * hi, lo * lo
    return Fraction(0), max(lo * lo, hi * hi)


def sqrt_interval(a: Interval, bits: int = 192) -> Interval:
    """Rational bounds lo <= sqrt(a[0]) and sqrt(a[1]) <= hi, rounded outward at 2^-bits."""
    lo, hi = a
    if lo < 0:
        raise ValueError("square root of an interval with a negative end")
    scale = 1 << (2 * bits)
    low = Fraction(isqrt(floor(lo * scale)), 1 << bits)
    top = Fraction(isqrt(-(-hi * scale // 1)) + 1, 1 << bits)
    return low, top


def simplest_between(lo: Fraction, hi: Fraction) -> Fraction:
    """The rational with the smallest denominator (then numerator) strictly inside ]lo, hi[."""
    if not lo < hi:
        raise ValueError("empty interval")
    if lo < 0 < hi:
        return Fraction(0)
    if hi <= 0:
        return -simplest_between(-hi, -lo)
    # continued-fraction descent (Stern-Brocot) for 0 <= lo < hi
    fl = floor(lo)
    if fl + 1 < hi:
        return Fraction(fl + 1)
    if lo == fl:
        # ]n, hi[ with hi <= n+1: n + 1/m with the smallest m such that 1/m < hi - n
        frac_hi = hi - fl
        return fl + Fraction(1, floor(1 / frac_hi) + 1)
    # ]lo, hi[ inside ]fl, fl+1]: x = fl + 1/y with y in ]1/(hi-fl), 1/(lo-fl)[
    return fl + 1 / simplest_between(1 / (hi - fl), 1 / (lo - fl))
