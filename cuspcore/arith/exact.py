"""Exact rationals: parsing and the input size limit, rational interval arithmetic on closed
``Bounds`` [lo, hi], square roots with outward rounding, and the shortest rational in an open
interval.  Nothing here ever goes through a float."""
from __future__ import annotations

import math
import re
from decimal import Decimal, InvalidOperation
from fractions import Fraction
from math import floor, isqrt, lcm

from ..errors import GeometryError

Bounds = tuple[Fraction, Fraction]     # a closed rational interval [lo, hi]
# an ASCII decimal (optionally with an exponent) or p/q with ASCII integers
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
                     r"|[+-]?[0-9]+\s*/\s*[+-]?[0-9]+")


# The input size of the certified pipeline (issue 9, item 7; the measurements are in the README,
# "Input size", from bench/bench_input_size.py).  msolve's time grows with the digits of the
# design written as integers over one common denominator (scaling does not change the robot):
# the paper's robot ~2 s single-threaded, 28-digit values (at the limit) ~24 s, 50 digits
# 72-81 s, six unrelated 15-digit denominators 55-131 s.  At the limit msolve's input has
# integers of ~12 x 30 digits, far below Python's 4300-digit str(int) limit, and no float of a
# value or of a DV point can overflow.
MAX_DIGITS = 30
LIMIT = 10 ** MAX_DIGITS
MAX_TEXT = 1000          # characters; longer text is refused before it is read
_LOG10_2 = 0.30102999566398120


def digits(n: int) -> int:
    """Number of decimal digits of |n| (1 for 0), without str() (which refuses > 4300 digits)."""
    n = abs(n)
    if n < 10:
        return 1
    d = max(1, int(n.bit_length() * _LOG10_2))
    while 10 ** d > n:
        d -= 1
    while 10 ** (d + 1) <= n:
        d += 1
    return d + 1


def _shown(value) -> str:
    """The value as the message shows it: the text given (cut when long), never a huge int."""
    if isinstance(value, Decimal):
        value = str(value)
    if isinstance(value, Fraction) and max(abs(value.numerator), value.denominator) < 10 ** 40:
        value = to_str(value)
    if isinstance(value, str):
        text = value.strip()
        return repr(text) if len(text) <= 40 else f"{text[:24]!r}... ({len(text)} characters)"
    if isinstance(value, int) and abs(value) < 10 ** 40:
        return str(value)
    return f"the {type(value).__name__} given"


def _too_large(field: str, value, why: str, error):
    return error(f"{field}: {_shown(value)} exceeds the input size of the certified pipeline: "
                 f"{why}, the limit is 10^{MAX_DIGITS} for the numerator and the denominator "
                 f"(any decimal of up to {MAX_DIGITS} digits is accepted; the computing time "
                 "grows with the digits)")


def check_size(q: Fraction, field: str, value=None, error=ValueError) -> Fraction:
    """``q`` itself if its numerator and denominator are at most ``LIMIT`` in absolute value,
    else ``error`` naming ``field``."""
    for part, n in (("numerator", q.numerator), ("denominator", q.denominator)):
        if abs(n) > LIMIT:
            raise _too_large(field, q if value is None else value,
                             f"its {part} has {digits(n)} digits", error)
    return q


def common_heights(values):
    """For (field, Fraction) pairs in order, yield (field, height) after each: the height is the
    largest of the values' least common denominator L and of the integers |v| L so far.

    A design is a robot up to scale, and its cost is that of these integers.  Decimals share
    their denominators (powers of ten), so values that each pass ``check_size`` usually pass
    together too; unrelated denominators multiply (six 15-digit ones make a design of up to 90
    digits), and so do extreme ratios (a value 10^30 times another)."""
    den, big = 1, 0
    for field, q in values:
        new = lcm(den, q.denominator)
        big = max(big * (new // den), abs(q.numerator) * (new // q.denominator))
        den = new
        yield field, max(den, big)


def check_common_size(values, error=ValueError) -> None:
    """Refuse (field, Fraction) pairs whose common height (``common_heights``) exceeds ``LIMIT``;
    the error names the first field at which it does."""
    values = list(values)
    for i, (field, height) in enumerate(common_heights(values)):
        if height > LIMIT:
            names = ", ".join(f for f, _ in values[:i + 1])
            raise error(f"{field}: {_shown(to_str(values[i][1]))} takes the design beyond the "
                        f"input size of the certified pipeline: {names} written as integers over "
                        f"their common denominator need {digits(height)} digits, the limit is "
                        f"10^{MAX_DIGITS} (the computing time grows with these digits; a robot "
                        "does not change when all its lengths are scaled: give values with "
                        "fewer decimals or a common denominator)")


def _decimal(d: Decimal, field: str, value, error) -> Fraction:
    """A finite Decimal as a Fraction, refused by its digits and exponent before any big
    integer is built (Decimal('1e5000') is cheap, its Fraction is not)."""
    _, digs, exp = d.as_tuple()
    while len(digs) > 1 and digs[-1] == 0:          # trailing zeros belong to the exponent
        digs, exp = digs[:-1], exp + 1
    if digs == (0,):
        return Fraction(0)
    n = len(digs)
    if exp >= 0 and n + exp - 1 > MAX_DIGITS:        # the integer is at least 10^(n+exp-1)
        raise _too_large(field, value, f"its numerator has {n + exp} digits", error)
    # m / 10^k (m not divisible by 10) in lowest terms is (m/g) / (10^k/g), g = 2^a or 5^b;
    # the denominator is >= 5^a or 2^b, so both parts <= 10^D need a, b <= D / log10(2), hence
    # n, k <= D + b log10(5) < 3.4 D: beyond 4 D the value is refused without being built
    if exp < 0 and max(n, -exp) > 4 * MAX_DIGITS:
        why = f"it has {n} significant digits" if n >= -exp else f"it has {-exp} decimal places"
        raise _too_large(field, value, why, error)
    return check_size(Fraction(d), field, value, error)


def check_timeout(timeout, field: str = "timeout") -> float | None:
    """``timeout`` as seconds: None (no limit) or a finite number > 0, else ``GeometryError``
    naming ``field`` (a NaN would silently disable the limit of ``subprocess.run``)."""
    if timeout is None:
        return None
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float, Fraction)) \
            or not math.isfinite(timeout) or timeout <= 0:
        raise GeometryError(f"{field}: seconds, a finite number > 0 (or None: no limit), "
                            f"got {timeout!r}")
    return float(timeout)


def parse_rational(value, field: str, error=ValueError) -> Fraction:
    """``value`` (str like '15.91', '-3/7', '1e-2'; int; Fraction; Decimal) as an exact Fraction.

    Guarantees: never goes through a float (floats are refused: their binary value is almost
    never the decimal the user meant); the result's numerator and denominator are at most
    ``LIMIT`` = 10^30 in absolute value (larger inputs are refused by their size before being
    converted, so that '1e5000' never becomes a 5000-digit integer).  Errors are ``error``
    with a message starting with ``field``."""
    if isinstance(value, bool):
        raise error(f"{field}: expected a number, got {value!r}")
    if isinstance(value, float):
        raise error(f"{field}: give an exact number (a string such as '15.91' or an int), "
                    f"not a float {value!r}")
    if isinstance(value, (int, Fraction)):
        return check_size(Fraction(value), field, value, error)
    if isinstance(value, Decimal):
        if not value.is_finite():
            raise error(f"{field}: {value} is not a finite number")
        return _decimal(value, field, value, error)
    if isinstance(value, str):
        text = value.strip()
        if len(text) > MAX_TEXT:
            raise _too_large(field, value, f"it is written with {len(text)} characters", error)
        if not _NUMBER.fullmatch(text):     # int() and Decimal() also take '١٤' and '1_000'
            raise error(f"{field}: {_shown(value)} is not a number (expected ASCII digits, e.g. "
                        "15.91, 1e-2 or 3/7)")
        try:
            if "/" in text:
                num, den = text.split("/")
                # at most MAX_TEXT digits: far below int()'s 4300-digit limit
                exact = Fraction(int(num), int(den))
            else:
                exact = Decimal(text)
                if not exact.is_finite():
                    raise InvalidOperation
        except (ValueError, ZeroDivisionError, InvalidOperation):
            raise error(f"{field}: {_shown(value)} is not a number (expected e.g. 15.91 or 3/7)") from None
        if isinstance(exact, Decimal):
            return _decimal(exact, field, value, error)
        return check_size(exact, field, value, error)
    raise error(f"{field}: expected a number, got {type(value).__name__}")


def to_str(q: Fraction, places: int | None = 40) -> str:
    """Exact text for q: an integer, a terminating decimal with at most ``places`` digits after
    the point (``None``: any number), else 'p/q'.  Geometry ids hash the text with
    ``places=None``; the 40-place default keeps displayed dyadic DV bounds short."""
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
    digits = max(twos, fives)
    if den == 1 and (places is None or digits <= places):
        # integers only: Decimal division would round to its 28-digit context
        text = str(abs(q.numerator) * 10 ** digits // q.denominator).rjust(digits + 1, "0")
        return f"{'-' if q < 0 else ''}{text[:-digits]}.{text[-digits:]}"
    return f"{q.numerator}/{q.denominator}"


def to_ratio(q: Fraction) -> str:
    """'p/q' (or an integer): the format of exact DV bounds in JSON and in datasets (dyadic
    bounds have long decimal expansions; this stays compact)."""
    return str(q.numerator) if q.denominator == 1 else f"{q.numerator}/{q.denominator}"


def i_add(a: Bounds, b: Bounds) -> Bounds:
    return a[0] + b[0], a[1] + b[1]


def i_mul(a: Bounds, b: Bounds) -> Bounds:
    p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    return min(p), max(p)


def i_scale(k: Fraction, a: Bounds) -> Bounds:
    return (k * a[0], k * a[1]) if k >= 0 else (k * a[1], k * a[0])


def i_sq(a: Bounds) -> Bounds:
    lo, hi = a
    if lo >= 0:
        return lo * lo, hi * hi
    if hi <= 0:
        return hi * hi, lo * lo
    return Fraction(0), max(lo * lo, hi * hi)


def sqrt_interval(a: Bounds, bits: int = 192) -> Bounds:
    """Rational bounds lo <= sqrt(a[0]) and sqrt(a[1]) <= hi, rounded outward at 2^-bits."""
    lo, hi = a
    if lo < 0:
        raise ValueError("square root of an interval with a negative end")
    scale = 1 << (2 * bits)
    low = Fraction(isqrt(floor(lo * scale)), 1 << bits)
    if low == 0 < lo:
        low = min(lo, Fraction(1))      # sqrt(l) >= l for 0 < l <= 1: a positive bound stays positive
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
