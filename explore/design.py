"""From a study spec to its list of candidate geometries (exact values, ids, validity).

Guarantees: the same spec gives the same candidates in the same order; every candidate has a
distinct ``geometry_id``; sampled values are exact decimals with ``spec.decimals`` digits,
uniform over the decimals of their range; constraints are applied by rejection (rejected
designs are redrawn, never stored); a design that ``cuspcore.Geometry`` refuses stays a
candidate with its error message (it becomes an ``invalid`` row).
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from fractions import Fraction
from math import ceil, floor

from cuspcore import Geometry, GeometryError

from .samplers import grid_indices, grid_levels, unit_chunks
from .spec import FIELDS, ParamSpec, StudySpec, StudySpecError

__all__ = ["Candidate", "geometry_id", "exact_str", "candidates", "param_levels"]

MAX_DRAW_FACTOR = 200        # give up after this many draws per wanted design ...
MIN_DRAWS = 20_000           # ... but never before this many


def exact_str(q: Fraction) -> str:
    """Canonical exact text: an integer, a terminating decimal, else 'p/q' (as cuspcore prints)."""
    if q.denominator == 1:
        return str(q.numerator)
    den, k = q.denominator, 0
    while den % 2 == 0:
        den //= 2
        k += 1
    j = 0
    while den % 5 == 0:
        den //= 5
        j += 1
    if den != 1:
        return f"{q.numerator}/{q.denominator}"
    digits = max(k, j)
    scaled = q * 10 ** digits           # an integer
    sign = "-" if scaled < 0 else ""
    text = str(abs(scaled.numerator)).rjust(digits + 1, "0")
    return f"{sign}{text[:-digits]}.{text[-digits:]}"


def geometry_id(values: dict[str, Fraction], sigma: int) -> str:
    """Stable id of an exact geometry: the first 16 hex digits of sha256 over its canonical
    text.  Equal exact geometries (e.g. '15.9' and '15.90') get the same id."""
    text = ";".join(f"{f}={exact_str(Fraction(values[f]))}" for f in FIELDS) + f";sigma={sigma:+d}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Candidate:
    """One geometry of a study, in sampling order (``index`` 0, 1, ...)."""
    index: int
    geometry_id: str
    values: dict            # field -> exact string
    sigma: int
    invalid: str | None     # GeometryError message when cuspcore refuses the geometry

    def geometry(self) -> Geometry:
        return Geometry(*(self.values[f] for f in FIELDS), sigma=self.sigma)


def _decimal_grid(p: ParamSpec, decimals: int) -> tuple[int, int]:
    """The range's exact decimals as integers k in [k0, k1] (value = k / 10^decimals)."""
    scale = 10 ** decimals
    lo, hi = p.range
    k0, k1 = ceil(lo * scale), floor(hi * scale)
    if k0 > k1:
        raise StudySpecError(f"params.{p.name}.range: holds no number with {decimals} decimals "
                             f"(raise `decimals`)")
    return k0, k1


def param_levels(p: ParamSpec, decimals: int, steps: int | None) -> list[Fraction]:
    """The values a grid takes for one parameter (distinct, increasing)."""
    if p.kind == "fixed":
        return [p.value]
    if p.kind == "values":
        return list(p.values)
    scale = 10 ** decimals
    lo, hi = p.range
    out = []
    for i in range(steps):
        v = lo + (hi - lo) * Fraction(i, steps - 1)
        q = Fraction(round(v * scale), scale)     # round half to even, exactly
        q = min(max(q, Fraction(ceil(lo * scale), scale)), Fraction(floor(hi * scale), scale))
        if not out or q != out[-1]:
            out.append(q)
    return out


def _from_unit(p: ParamSpec, u: float, decimals: int, grid) -> Fraction:
    if p.kind == "values":
        return p.values[min(int(u * len(p.values)), len(p.values) - 1)]
    k0, k1 = grid
    return Fraction(k0 + min(int(u * (k1 - k0 + 1)), k1 - k0), 10 ** decimals)


def _violation(v: dict[str, Fraction], spec: StudySpec) -> str | None:
    """The name of the first constraint the design breaks, or None."""
    c = spec.constraints
    d1, d2, d3 = v["d1"], v["d2"], v["d3"]
    triangle = d1 < d2 + d3 and d2 < d1 + d3 and d3 < d1 + d2
    if c.platform_triangle and not triangle:
        return "platform_triangle"
    if c.min_base_area > 0 and abs(v["A2x"] * v["A3y"]) / 2 < c.min_base_area:
        return "min_base_area"
    if c.min_platform_area > 0:
        s = (d1 + d2 + d3) / 2
        h = s * (s - d1) * (s - d2) * (s - d3)
        if h <= 0 or math.sqrt(h) < c.min_platform_area:
            return "min_platform_area"
    return None


def _candidate(index: int, values: dict[str, Fraction], sigma: int) -> Candidate:
    strings = {f: exact_str(values[f]) for f in FIELDS}
    try:
        Geometry(*(strings[f] for f in FIELDS), sigma=sigma)
        invalid = None
    except GeometryError as exc:
        invalid = str(exc)
    return Candidate(index, geometry_id(values, sigma), strings, sigma, invalid)


def _grid_designs(spec: StudySpec) -> list[dict]:
    varying = spec.varying
    steps = [p.steps if p.kind == "range" else None for p in varying]
    budget = None if spec.n is None else spec.n // len(spec.sigmas)
    for p, s in zip(varying, steps):
        if p.kind == "range":
            _decimal_grid(p, spec.decimals)
    # lists have a fixed number of levels; only ranges without steps get a derived count
    given = [len(p.values) if p.kind == "values" else s for p, s in zip(varying, steps)]
    counts = grid_levels(given, budget)
    levels = [param_levels(p, spec.decimals, c) for p, c in zip(varying, counts)]
    total = math.prod(len(lv) for lv in levels) * len(spec.sigmas)
    if total > 1_000_000:
        raise StudySpecError(f"n: the grid has {total} geometries (more than 1000000); "
                             "lower the steps")
    fixed = {f: spec.params[f].value for f in FIELDS if not spec.params[f].varies}
    designs = []
    for idx in grid_indices([len(lv) for lv in levels]):
        v = dict(fixed)
        v.update({p.name: lv[i] for p, lv, i in zip(varying, levels, idx)})
        designs.append(v)
    return designs


def _sampled_designs(spec: StudySpec) -> list[dict]:
    varying = spec.varying
    grids = [(_decimal_grid(p, spec.decimals) if p.kind == "range" else None) for p in varying]
    want = spec.n // len(spec.sigmas)
    room = math.prod((g[1] - g[0] + 1) if g else len(p.values) for p, g in zip(varying, grids))
    if room < want:
        raise StudySpecError(f"n: asks for {want} distinct designs but the parameters allow only "
                             f"{room} at {spec.decimals} decimals")
    fixed = {f: spec.params[f].value for f in FIELDS if not spec.params[f].varies}
    seen, designs, rejected = set(), [], {}
    draws, limit = 0, max(MIN_DRAWS, MAX_DRAW_FACTOR * want)
    for block in unit_chunks(spec.sampler, len(varying), want, spec.seed):
        for row in block:
            draws += 1
            v = dict(fixed)
            v.update({p.name: _from_unit(p, u, spec.decimals, g)
                      for p, u, g in zip(varying, row, grids)})
            key = tuple(v[f] for f in FIELDS)
            if key in seen:
                continue
            why = _violation(v, spec)
            if why:
                rejected[why] = rejected.get(why, 0) + 1
                continue
            seen.add(key)
            designs.append(v)
            if len(designs) == want:
                return designs
        if draws >= limit:
            break
    if not designs:
        worst = max(rejected, key=rejected.get) if rejected else "platform_triangle"
        raise StudySpecError(f"constraints.{worst}: no design satisfies the constraints in "
                             f"{draws} draws (impossible for these parameter ranges?)")
    raise StudySpecError(f"n: only {len(designs)} distinct designs satisfying the constraints "
                         f"were found in {draws} draws, {want} are needed")


def candidates(spec: StudySpec) -> list[Candidate]:
    """The study's geometries in order: each sampled design once per orientation (sigma)."""
    if spec.sampler == "grid":
        designs = [v for v in _grid_designs(spec) if _violation(v, spec) is None]
        if not designs:
            raise StudySpecError("constraints: no point of the grid satisfies the constraints "
                                 "(zero geometries)")
    else:
        designs = _sampled_designs(spec)
    out = []
    for v in designs:
        for sigma in spec.sigmas:
            out.append(_candidate(len(out), v, sigma))
    return out
