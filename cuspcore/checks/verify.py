"""Independent checks of one geometry: the invariants of docs/design.md section 4.

``verify(g)`` re-derives what ``analyze`` claims by routes that do not share its reduced systems:

(a) parity: every interval count is even, for the robot and for its mirror platform;
(b) full mirror (A3y -> -A3y, sigma -> -sigma): same DV (exact intervals overlap) and counts;
(c) scaling by rationals k: the DV scales by k (intervals overlap), counts unchanged;
(d) at random rationals rho1 inside random intervals, a certified solve of the paper's full
    9-equation cusp system {E1-rho1^2, E2-R2, E3-R3, E4, J, M1..M4} (with b^2 = beta, R2 and R3
    unknowns) gives the interval's count, and the boxes of ``cusps()`` match its solutions;
(e) at every cusp of ``cusps()`` at those rho1 the direct kinematics (a degree-6 polynomial in
    t = tan(a/2), built here by Cramer's rule, without the cusp system) has a root of
    multiplicity exactly 3, shown with arb ball arithmetic over the cusp's exact boxes;
(f) the last interval's count equals a direct solve at 10x the last DV point.

Each check is a ``Check`` whose ``detail`` says what was compared; ``VerifyReport.table()``
prints them.  Failures of the pipeline (``DegenerateGeometry``, msolve errors) become failed
checks, never exceptions, so that a sample of a study can be re-verified row by row.
"""
from __future__ import annotations

import math
import random
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import flint

from .. import msolve
from ..analysis import ladder
from ..analysis.counting import Analysis, analyze
from ..analysis.cusp import cusps
from ..arith.balls import PRECISION, arb_precision, ball, fmpq as _fmpq
from ..arith.exact import simplest_between, to_str
from ..errors import GeometryError, PositiveDimensional
from ..kinematics import dk_polynomial
from ..model import VARIABLES, Coefficients, Geometry, legs, lift

__all__ = ["Check", "VerifyReport", "verify", "full_cusp_system", "direct_solutions",
           "direct_count", "rational_b3y", "same_dv", "random_samples", "Multiplicity",
           "dk_multiplicity", "large_rho1"]

FULL_VARIABLES = (*VARIABLES, "R2", "R3")   # x, y, c, s, b, R2, R3
DEFAULT_SCALES = (Fraction(2), Fraction(3, 2))

# Tolerances of check (e), relative to the size of the polynomial near the cusp (see
# ``dk_multiplicity``).  R_i is known to ~1e-19 from the rho boxes and far better from the pose
# box (msolve's pose boxes are 1e-38 wide or narrower) by inverse kinematics; the intersection
# is used, so at a true triple root P, P', P'' come out below 1e-50 relative (measured), while a
# point that is not a cusp gives O(1).
# |P'''| can be small at a true cusp (1e-9 for cusps about to merge, inside a DV interval
# 1.7e-16 wide), so it is compared with the size of P, P', P'', not with a fixed threshold.
TOL_ZERO = 1e-12        # |P^(j)| / scale_j, j = 0, 1, 2, must stay below this (and contain 0)
GAP = 1e6               # |P'''| / scale_3 must exceed GAP * max_j |P^(j)| / scale_j (and exclude 0)
CLUSTER = 1e-4          # relative radius around t of the triple-root cluster of the mid DK
SEPARATION = 10         # ... and the 4th nearest root must be this many times farther away:
                        # close to a DV point another root approaches (4 roots at a swallowtail)


# --------------------------------------------------------------------------------------------
# report

@dataclass(frozen=True)
class Check:
    """One comparison: ``name``, whether it ``passed``, and ``detail`` (what was compared)."""
    name: str
    passed: bool
    detail: str

    def to_dict(self) -> dict:
        return {"name": self.name, "passed": self.passed, "detail": self.detail}


@dataclass(frozen=True)
class VerifyReport:
    """All checks of one geometry; ``ok`` is True only if there is at least one check and
    every check passed."""
    geometry: Geometry
    checks: tuple[Check, ...]
    elapsed_s: float

    @property
    def ok(self) -> bool:
        return bool(self.checks) and all(c.passed for c in self.checks)

    @property
    def failures(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if not c.passed)

    def table(self, width: int = 110) -> str:
        """A readable pass/fail table, one row per check, the detail wrapped under it."""
        verdict = "PASS" if self.ok else "FAIL"
        n_ok = sum(c.passed for c in self.checks)
        lines = [f"verify {self.geometry}: {verdict} ({n_ok}/{len(self.checks)} checks passed, "
                 f"{self.elapsed_s:.1f} s)"]
        name_w = max([len(c.name) for c in self.checks] + [5])
        lines.append(f"  {'check':<{name_w}}  result  compared")
        indent = " " * (2 + name_w + 2 + 8)
        for c in self.checks:
            body = textwrap.wrap(c.detail, max(30, width - len(indent))) or [""]
            lines.append(f"  {c.name:<{name_w}}  {'pass' if c.passed else 'FAIL':<6}  {body[0]}")
            lines.extend(indent + more for more in body[1:])
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"geometry": self.geometry.as_strings(), "ok": self.ok,
                "elapsed_s": self.elapsed_s, "checks": [c.to_dict() for c in self.checks]}


# --------------------------------------------------------------------------------------------
# small exact helpers

def _overlap(a, b) -> bool:
    """Closed intervals (lo, hi) intersect."""
    return a[0] <= b[1] and b[0] <= a[1]


def _counts(a: Analysis) -> list[int]:
    return [iv.cusps for iv in a.intervals]


def _fmt_counts(counts) -> str:
    return " ".join(map(str, counts))


def _error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


# --------------------------------------------------------------------------------------------
# (a)-(c): comparisons of analyses

def same_dv(a: Analysis, b: Analysis, k: Fraction = Fraction(1)) -> tuple[bool, str]:
    """Whether ``b``'s DV is ``k`` times ``a``'s (same number of points, each k*[lo, hi] of
    ``a`` overlapping the matching exact interval of ``b``) with the same counts, and a text
    saying what was compared."""
    pa, pb = a.dv_points, b.dv_points
    if len(pa) != len(pb):
        return False, f"{len(pa)} DV points vs {len(pb)}"
    bad = [i for i, (p, q) in enumerate(zip(pa, pb)) if not _overlap((k * p.lo, k * p.hi), (q.lo, q.hi))]
    if bad:
        i = bad[0]
        return False, (f"DV point #{i + 1}: {'k*' if k != 1 else ''}[{float(k * pa[i].lo):.12g}, "
                       f"{float(k * pa[i].hi):.12g}] does not overlap [{float(pb[i].lo):.12g}, "
                       f"{float(pb[i].hi):.12g}] ({len(bad)} such points)")
    ca, cb = _counts(a), _counts(b)
    if ca != cb:
        return False, f"same DV but counts differ: {_fmt_counts(ca)} vs {_fmt_counts(cb)}"
    widest = max((float(p.hi - p.lo) for p in (*pa, *pb)), default=0.0)
    return True, (f"{len(pa)} DV points, each exact interval{' times k' if k != 1 else ''} "
                  f"overlaps its counterpart (widths <= {widest:.1e}); "
                  f"{len(ca)} counts identical: {_fmt_counts(ca)}")


def _parity_check(name: str, a: Analysis | BaseException) -> Check:
    if isinstance(a, BaseException):
        return Check(name, False, f"analyze failed: {_error(a)}")
    counts = _counts(a)
    odd = [n for n in counts if n % 2]
    if odd:
        return Check(name, False, f"odd counts {odd} among {_fmt_counts(counts)}")
    return Check(name, True, f"all {len(counts)} interval counts even: {_fmt_counts(counts)}")


def _compare_check(name: str, a, b, k: Fraction = Fraction(1)) -> Check:
    for label, x in (("the geometry", a), ("the transformed geometry", b)):
        if isinstance(x, BaseException):
            return Check(name, False, f"analyze of {label} failed: {_error(x)}")
    ok, text = same_dv(a, b, k)
    return Check(name, ok, text)


# --------------------------------------------------------------------------------------------
# (d), (f): the paper's full 9-equation cusp system, solved directly

@lru_cache(maxsize=8)
def _full_ctx():
    return flint.fmpq_mpoly_ctx.get(FULL_VARIABLES, "degrevlex")


def rational_b3y(g: Geometry) -> Fraction | None:
    """b3y = sigma*sqrt(beta) when beta is the square of a rational, else None."""
    return g.b3y_rational


def full_cusp_system(g: Geometry, rho1: Fraction) -> list:
    """The paper's cusp system at rho1 in (x, y, c, s, b, R2, R3): E1 - rho1^2, E2 - R2,
    E3 - R3, E4, J, M1..M4 and b^2 - beta (R2, R3 unknowns; both platform orientations).
    When b3y is rational the last equation is b - b3y instead: this robot only, so that a
    positive-dimensional component of the other orientation (a platform directly similar to
    the base) cannot hide this one's finitely many cusps."""
    ctx = _full_ctx()
    eq = g.equations
    R2, R3 = ctx.gens()[5:]
    E1, E2, E3, E4 = (lift(e, ctx) for e in eq.E)
    # eq.beta_eq is b^2 - beta, or b - b3y when b3y is rational (see cuspcore.model)
    return [E1 - _fmpq(rho1 * rho1), E2 - R2, E3 - R3, E4, lift(eq.J, ctx),
            *(lift(m, ctx) for m in eq.M), lift(eq.beta_eq, ctx)]


def _sign_split(g: Geometry, boxes):
    own, other = [], []
    for box in boxes:
        blo, bhi = box.interval(4)
        if blo <= 0 <= bhi:
            raise ArithmeticError("a box of the full system does not fix the sign of b")
        (own if (blo > 0) == (g.sigma > 0) else other).append(box)
    return own, other


def direct_solutions(g: Geometry, rho1: Fraction, *, timeout: float | None = None):
    """Certified boxes of the real solutions of ``full_cusp_system``, split by the sign of b:
    (this robot's, the mirror platform's); with a rational b3y the two are solved separately.
    Raises ``PositiveDimensional`` when the robot's own cusp set is not finite."""
    solve = lambda h: msolve.real_solutions(FULL_VARIABLES, full_cusp_system(h, rho1), timeout=timeout)
    if rational_b3y(g) is None:
        return _sign_split(g, solve(g))
    own = _sign_split(g, solve(g))[0]
    try:
        other = _sign_split(g, solve(g.platform_mirror()))[1]
    except PositiveDimensional:
        other = None    # the mirror platform is degenerate: nothing to compare with
    return own, other


def direct_count(g: Geometry, rho1: Fraction, *, timeout: float | None = None) -> int:
    """The number of real cusps at rho1 by the direct solve of the full system."""
    return len(direct_solutions(g, rho1, timeout=timeout)[0])


def random_samples(a: Analysis, n: int, rng: random.Random, parts: int = 8) -> list[tuple[int, Fraction]]:
    """``n`` pairs (interval index, rho1): distinct random intervals (all if fewer), and in each
    a short rational strictly inside a random one of ``parts`` equal sub-intervals of its
    certified interior (the unbounded last interval is cut at twice its left end).  Prefers a
    value different from analyze's own sample so that the check is not a replay."""
    ivs = a.intervals
    chosen = rng.sample(range(len(ivs)), min(n, len(ivs)))
    out = []
    for i in sorted(chosen):
        iv = ivs[i]
        lo = Fraction(0) if iv.lo is None else iv.lo.hi
        hi = iv.hi.lo if iv.hi is not None else 2 * lo + 1
        order = list(range(parts))
        rng.shuffle(order)
        v = None
        for j in order:
            v = simplest_between(lo + (hi - lo) * j / parts, lo + (hi - lo) * (j + 1) / parts)
            if v != iv.sample:
                break
        out.append((i, v))
    return out


def large_rho1(a: Analysis) -> Fraction:
    """A short rational rho1 at least 10x the last DV point (10x the robot's size if none)."""
    if a.dv_points:
        return Fraction(math.ceil(10 * a.dv_points[-1].hi))
    g = a.geometry
    size = abs(g.A2x) + abs(g.A3x) + abs(g.A3y) + g.d1 + g.d2 + g.d3
    return Fraction(math.ceil(10 * size))


def _match_cusps(points, boxes) -> int:
    """How many cusp points have a direct-solve box overlapping in x, y, c, s and with R2, R3
    overlapping rho2^2, rho3^2 (each one matched to a distinct box)."""
    free = list(boxes)
    matched = 0
    for p in points:
        r2 = (p.rho2_box[0] ** 2, p.rho2_box[1] ** 2)
        r3 = (p.rho3_box[0] ** 2, p.rho3_box[1] ** 2)
        for box in free:
            if (all(_overlap(pb, box.interval(i)) for i, pb in
                    enumerate((p.B1x_box, p.B1y_box, p.alpha_x_box, p.alpha_y_box)))
                    and _overlap(r2, box.interval(5)) and _overlap(r3, box.interval(6))):
                free.remove(box)
                matched += 1
                break
    return matched


def _consistency_check(g: Geometry, a: Analysis, i: int, v: Fraction, points,
                       mirror: Analysis | BaseException | None, timeout) -> Check:
    iv = a.intervals[i]
    name = f"direct solve rho1={to_str(v)}"
    try:
        own, other = direct_solutions(g, v, timeout=timeout)
    except Exception as exc:   # msolve failure or positive-dimensional: a failed check
        return Check(name, False, f"full 9-equation system: {_error(exc)}")
    where = f"interval #{i + 1} ]{iv.lo_float:.6g}, {ladder.upper(iv.hi_float):.6g}["
    parts = [f"full 9-equation system in (x,y,c,s,b,R2,R3): {len(own)} real solutions with "
             f"sign(b)=sigma vs the count {iv.cusps} of {where}"]
    ok = len(own) == iv.cusps
    if isinstance(points, BaseException):
        ok = False
        parts.append(f"cusps() failed: {_error(points)}")
    else:
        matched = _match_cusps(points, own)
        ok = ok and len(points) == len(own) == matched
        parts.append(f"cusps() gave {len(points)} points, {matched} matching a direct box "
                     f"(pose and R2=rho2^2, R3=rho3^2 overlap)")
    if isinstance(mirror, Analysis) and other is not None:
        m = _safe(mirror.count_at, v, timeout=timeout)
        ok = ok and m == len(other)
        parts.append(f"mirror platform: {len(other)} solutions with sign(b)=-sigma vs its "
                     f"analysis {m if isinstance(m, int) else _error(m)}")
    return Check(name, ok, "; ".join(parts))


def _large_check(g: Geometry, a: Analysis, timeout) -> Check:
    v = large_rho1(a)
    name = "last interval vs large rho1"
    try:
        n = direct_count(g, v, timeout=timeout)
    except Exception as exc:
        return Check(name, False, f"direct solve at rho1={to_str(v)}: {_error(exc)}")
    last = a.intervals[-1]
    return Check(name, n == last.cusps,
                 f"full system at rho1={to_str(v)} (>= 10x the last DV point "
                 f"{last.lo_float if last.lo is not None else 0:.6g}): {n} cusps vs the last "
                 f"interval's count {last.cusps}")


# --------------------------------------------------------------------------------------------
# (e): multiplicity 3 in the direct kinematics, without the cusp system

def _leg_squares(g: Geometry, rho1: Fraction, point, b):
    """Balls for (R1, R2, R3) at a cusp: R1 = rho1^2 exactly; R2, R3 the intersection of
    rho_i^2 from the rho boxes with the inverse kinematics of the pose box.  Both enclose the
    true value, so disjoint enclosures (None) mean that the cusp's data are inconsistent."""
    X = [ball(*iv) for iv in (point.B1x_box, point.B1y_box, point.alpha_x_box,
                              point.alpha_y_box)]
    _, ik2, ik3, _ = legs(X, Coefficients.of(g, ball, b))
    out = [ball(rho1 * rho1)]
    for ik, box in ((ik2, point.rho2_box), (ik3, point.rho3_box)):
        rho = ball(*box) ** 2
        if not rho.overlaps(ik):
            return None
        out.append(rho.intersection(ik))
    return tuple(out)


def _univariate(poly, degree: int, values) -> list:
    """Coefficients in t (arb balls) of a polynomial in (t, b, R1, R2, R3) at ball values."""
    co = [flint.arb(0) for _ in range(degree + 1)]
    for (et, *rest), cf in poly.to_dict().items():
        term = flint.arb(cf)
        for val, e in zip(values, rest):
            if e:
                term *= val ** e
        co[et] += term
    return co


def _scale(co, j: int, t_abs: float) -> float:
    """sum_i |c_i| i!/(i-j)! max(1,|t|)^(i-j): the natural size of P^(j) near t."""
    m = max(1.0, t_abs)
    return sum(float(c.abs_upper()) * math.perm(i, j) * m ** (i - j) for i, c in enumerate(co) if i >= j)


@dataclass(frozen=True)
class Multiplicity:
    """Evidence that the DK at one cusp has a root of multiplicity exactly 3 (see
    ``dk_multiplicity``); ``passed`` combines all conditions."""
    passed: bool
    rotated: bool
    t: float
    small: tuple[float, float, float]   # upper bounds of |P^(j)| / scale_j, j = 0, 1, 2
    third: float                        # lower bound of |P'''| / scale_3
    degree: int
    n_roots: int
    n_cluster: int
    n_real_other: int
    reason: str


def _mid_roots(co, t0: float):
    """Complex roots (acb) of the polynomial with the midpoints of the ball coefficients."""
    mid = flint.acb_poly([c.mid() for c in co])
    for _ in range(3):
        try:
            return mid.roots()
        except ValueError:   # not converged: more precision
            flint.ctx.prec *= 2
    return None


def dk_multiplicity(g: Geometry, rho1: Fraction, point) -> Multiplicity:
    """Check that the direct kinematics at (rho1, rho2, rho3) of the cusp ``point`` has a root
    of multiplicity exactly 3 at the cusp's angle, with ball arithmetic over its exact boxes.

    Certified: P'''(t; R) != 0 over the whole box (so multiplicity <= 3 at the true cusp, which
    lies in the box), D != 0 (so the root t is the pose), and 0 lies in P, P', P'' over the box
    (necessary for a triple root).  Multiplicity >= 3 is shown numerically: the enclosures of
    P, P', P'' are below TOL_ZERO relative to their scale and |P'''| is GAP times above, the
    DK has degree 6 with non-zero leading coefficient, and the 3 roots of the midpoint
    polynomial nearest t (the triple root split by the rounding of the boxes) lie within
    CLUSTER of t and SEPARATION times closer than the other 3."""
    with arb_precision(PRECISION["verify"]):
        rotated = point.alpha_x_box[1] < 0      # cos a < 0: rotate so that |t| <= 1
        dk = dk_polynomial(g, rotated)
        c, s = ball(*point.alpha_x_box), ball(*point.alpha_y_box)
        t = -s / (1 - c) if rotated else s / (1 + c)
        b = g.sigma * flint.arb(_fmpq(g.beta)).sqrt()
        R = _leg_squares(g, rho1, point, b)
        if R is None:
            return Multiplicity(False, rotated, float(t.mid()), (math.inf,) * 3, 0.0, dk.degree,
                                0, 0, 0, "the rho boxes and the pose box give disjoint R2 or R3")
        values = (b, *R)
        co = _univariate(dk.P, dk.degree, values)
        D = flint.arb_poly(_univariate(dk.D, dk.D.degrees()[0], values))(t)
        t_abs = float(abs(t.mid()))
        derivs = [flint.arb_poly(co)]
        for _ in range(3):
            derivs.append(derivs[-1].derivative())
        vals = [p(t) for p in derivs]
        small = tuple(float(vals[j].abs_upper()) / _scale(co, j, t_abs) for j in range(3))
        third = float(vals[3].abs_lower()) / _scale(co, 3, t_abs)
        reasons = []
        if not all(vals[j].contains(0) for j in range(3)):
            reasons.append("an enclosure of P, P' or P'' excludes 0 (no triple root in the box)")
        if max(small) > TOL_ZERO:
            reasons.append(f"P, P', P'' not small ({max(small):.1e} > {TOL_ZERO:.0e})")
        if vals[3].contains(0) or third < GAP * max(small):
            reasons.append(f"P''' not bounded away from 0 ({third:.1e}, P..P'' {max(small):.1e})")
        if D.contains(0):
            reasons.append("the Cramer determinant may vanish")
        if dk.degree != 6 or co[-1].contains(0):
            reasons.append(f"DK degree {dk.degree} (leading coefficient "
                           f"{'may vanish' if co[-1].contains(0) else 'non-zero'}), expected 6")
        roots = _mid_roots(co, t_abs)
        n_cluster = n_real = 0
        if roots is None:
            reasons.append("roots of the midpoint DK did not converge")
        else:
            radius = CLUSTER * (1 + t_abs)
            dist = [abs(complex(r.mid()) - complex(t.mid())) for r in roots]
            order = sorted(range(len(roots)), key=dist.__getitem__)
            cluster = set(order[:3]) if len(roots) >= 3 and dist[order[2]] <= radius else set()
            n_cluster = len(cluster)
            n_real = sum(1 for k, r in enumerate(roots) if k not in cluster and r.imag.contains(0))
            if len(roots) != 6 or n_cluster != 3:
                reasons.append(f"{sum(d <= radius for d in dist)} of the {len(roots)} DK roots "
                               f"within {radius:.0e} of t, expected 3 of 6")
            elif dist[order[3]] < SEPARATION * dist[order[2]]:
                reasons.append(f"the 4th nearest DK root ({dist[order[3]]:.1e}) is not "
                               f"{SEPARATION:g}x farther than the triple cluster ({dist[order[2]]:.1e})")
        return Multiplicity(not reasons, rotated, float(t.mid()), small, third, dk.degree,
                            0 if roots is None else len(roots), n_cluster, n_real,
                            "; ".join(reasons))


def _multiplicity_check(g: Geometry, v: Fraction, points) -> Check:
    name = f"DK multiplicity 3 rho1={to_str(v)}"
    if isinstance(points, BaseException):
        return Check(name, False, f"cusps() failed: {_error(points)}")
    if not points:
        return Check(name, True, "no cusp at this rho1 (nothing to check)")
    results = [dk_multiplicity(g, v, p) for p in points]
    bad = [(k, r) for k, r in enumerate(results) if not r.passed]
    summary = (f"{len(points)} cusps; DK sextic in t=tan(a/2) ({sum(r.rotated for r in results)} "
               f"rotated by pi) over the exact boxes: P, P', P'' contain 0 with relative size "
               f"<= {max(max(r.small) for r in results):.1e} (tol {TOL_ZERO:.0e}), P''' "
               f"excludes 0 with relative size >= {min(r.third for r in results):.1e} (>= "
               f"{GAP:.0e}x the former), Cramer determinant != 0, degree 6 (6 complex assembly modes), "
               f"3 of them clustered at t (radius {CLUSTER:.0e}, others >= {SEPARATION}x "
               f"farther) in the midpoint DK; real assembly modes besides the cusp: "
               f"{', '.join(str(r.n_real_other) for r in results)}")
    if bad:
        k, r = bad[0]
        p = points[k]
        return Check(name, False, f"cusp #{k + 1} (rho2={p.rho2:.6g}, rho3={p.rho3:.6g}): "
                                  f"{r.reason}; {len(bad)} failing; {summary}")
    return Check(name, True, summary)


# --------------------------------------------------------------------------------------------
# the driver

def _safe(fn, *args, **kwargs):
    """fn(*args, **kwargs), or the exception it raised (recorded as a failed check later)."""
    try:
        return fn(*args, **kwargs)
    except Exception as exc:
        return exc


def verify(geometry: Geometry, *, analysis: Analysis | None = None, n_random: int = 3,
           seed: int = 0, workers: int = 1, scales=DEFAULT_SCALES,
           timeout: float | None = None) -> VerifyReport:
    """Run checks (a)-(f) on one geometry and return the report (never raises for a failing
    pipeline: failures are failed checks).  ``analysis`` reuses an existing ``analyze(g)``;
    ``n_random`` rho1 values are drawn with ``random.Random(seed)``; ``workers`` analyses of
    the transformed robots run at once (1 msolve process each)."""
    start = time.perf_counter()
    g = geometry
    if analysis is not None and analysis.geometry != g:
        raise ValueError(f"the analysis given is of {analysis.geometry}, not of {g}")
    scales = tuple(Fraction(k) for k in scales)
    jobs = {"platform": g.platform_mirror(), "mirror": g.mirror()}
    refused = {}
    for k in scales:
        try:
            jobs[f"k={to_str(k)}"] = g.scaled(k)
        except GeometryError as exc:      # a design at the input size limit cannot grow
            refused[k] = str(exc)
    if analysis is None:
        jobs["self"] = g
    run = lambda h: _safe(analyze, h, workers=1, timeout=timeout)
    if workers > 1:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            futures = {key: pool.submit(run, h) for key, h in jobs.items()}
            results = {key: f.result() for key, f in futures.items()}
    else:
        results = {key: run(h) for key, h in jobs.items()}
    a = analysis if analysis is not None else results["self"]

    checks = [_parity_check(f"parity sigma={g.sigma:+d}", a),
              _parity_check(f"parity sigma={-g.sigma:+d} (platform mirror)", results["platform"]),
              _compare_check("full mirror (A3y,sigma negated)", a, results["mirror"])]
    checks += [Check(f"scaling k={to_str(k)}", True, f"skipped: the scaled design is refused "
                                                     f"({refused[k]})") if k in refused else
               _compare_check(f"scaling k={to_str(k)}", a, results[f"k={to_str(k)}"], k)
               for k in scales]
    if isinstance(a, BaseException):
        checks.append(Check("direct solves", False, f"not run: analyze failed: {_error(a)}"))
    else:
        for i, v in random_samples(a, n_random, random.Random(seed)):
            points = _safe(cusps, g, v, timeout=timeout)
            checks.append(_consistency_check(g, a, i, v, points, results["platform"], timeout))
            checks.append(_multiplicity_check(g, v, points))
        checks.append(_large_check(g, a, timeout))
    return VerifyReport(g, tuple(checks), time.perf_counter() - start)
