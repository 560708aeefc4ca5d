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
from functools import cached_property
from fractions import Fraction
from math import ceil, floor
from typing import Iterator

from cuspcore import Geometry, GeometryError
from cuspcore.arith.exact import to_str

from .samplers import grid_indices, grid_levels, unit_chunks
from .spec import FIELDS, MAX_GEOMETRIES, ParamSpec, StudySpec, StudySpecError

__all__ = ["Candidate", "geometry_id", "exact_str", "candidates", "iter_candidates",
           "iter_designs", "study_size", "param_levels", "violation"]

MAX_DRAW_FACTOR = 200        # give up after this many draws per wanted design ...
MIN_DRAWS = 20_000           # ... but never before this many
PROBE_DESIGNS = 500          # designs drawn up front to find infeasible constraints early


def exact_str(q) -> str:
    """The canonical exact text of a design value (an integer, a terminating decimal of any
    length, else 'p/q'): what rows store and geometry ids hash."""
    return to_str(Fraction(q), places=None)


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

    @cached_property
    def invalid(self) -> str | None:
        """The GeometryError message when cuspcore refuses the geometry, else None (checked
        on first use: a resumed study does not validate the designs it skips)."""
        try:
            self.geometry()
        except GeometryError as exc:
            return str(exc)
        return None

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


def violation(v: dict[str, Fraction], spec: StudySpec) -> str | None:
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
    return Candidate(index, geometry_id(values, sigma), strings, sigma)


def _grid_levels(spec: StudySpec) -> list[list[Fraction]]:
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
    if total > MAX_GEOMETRIES:
        raise StudySpecError(f"n: the grid has {total} geometries (more than "
                             f"{MAX_GEOMETRIES}); lower the steps")
    return levels


def _grid_designs(spec: StudySpec) -> Iterator[dict]:
    varying = spec.varying
    levels = _grid_levels(spec)
    fixed = {f: spec.params[f].value for f in FIELDS if not spec.params[f].varies}
    for idx in grid_indices([len(lv) for lv in levels]):
        v = dict(fixed)
        v.update({p.name: lv[i] for p, lv, i in zip(varying, levels, idx)})
        if violation(v, spec) is None:
            yield v


def _sampled_designs(spec: StudySpec) -> Iterator[dict]:
    varying = spec.varying
    grids = [(_decimal_grid(p, spec.decimals) if p.kind == "range" else None) for p in varying]
    want = spec.n // len(spec.sigmas)
    room = math.prod((g[1] - g[0] + 1) if g else len(p.values) for p, g in zip(varying, grids))
    if room < want:
        raise StudySpecError(f"n: asks for {want} distinct designs but the parameters allow only "
                             f"{room} at {spec.decimals} decimals")
    fixed = {f: spec.params[f].value for f in FIELDS if not spec.params[f].varies}
    # hashes, not designs: memory stays ~60 bytes per design (a collision, ~1e-7 at 10^6
    # designs, would only skip one design, the same one in every run)
    seen, rejected, found = set(), {}, 0
    draws, limit = 0, max(MIN_DRAWS, MAX_DRAW_FACTOR * want)
    for block in unit_chunks(spec.sampler, len(varying), want, spec.seed):
        for row in block:
            draws += 1
            v = dict(fixed)
            v.update({p.name: _from_unit(p, u, spec.decimals, g)
                      for p, u, g in zip(varying, row, grids)})
            key = hash(tuple(v[f] for f in FIELDS))
            if key in seen:
                continue
            why = violation(v, spec)
            if why:
                rejected[why] = rejected.get(why, 0) + 1
                continue
            seen.add(key)
            found += 1
            yield v
            if found == want:
                return
        if draws >= limit:
            break
    if not found:
        worst = max(rejected, key=rejected.get) if rejected else "platform_triangle"
        raise StudySpecError(f"constraints.{worst}: no design satisfies the constraints in "
                             f"{draws} draws (impossible for these parameter ranges?)")
    raise StudySpecError(f"n: only {found} distinct designs satisfying the constraints "
                         f"were found in {draws} draws, {want} are needed")


def iter_designs(spec: StudySpec) -> Iterator[dict]:
    """The study's designs (field -> exact Fraction) in order, generated lazily (constant
    memory in n but for ~60 bytes per design of duplicate detection)."""
    return _grid_designs(spec) if spec.sampler == "grid" else _sampled_designs(spec)


def iter_candidates(spec: StudySpec) -> Iterator[Candidate]:
    """The study's geometries in order, lazily: each design once per orientation (sigma)."""
    index = 0
    for v in iter_designs(spec):
        for sigma in spec.sigmas:
            yield _candidate(index, v, sigma)
            index += 1


def study_size(spec: StudySpec) -> int:
    """The number of geometries of the study, checked before anything runs: raises
    ``StudySpecError`` for a grid that no design of which meets the constraints, or when the
    first draws show that the constraints reject too many designs to reach n."""
    if spec.sampler == "grid":
        count = sum(1 for _ in _grid_designs(spec))
        if not count:
            raise StudySpecError("constraints: no point of the grid satisfies the constraints "
                                 "(zero geometries)")
        return count * len(spec.sigmas)
    probe = min(spec.n // len(spec.sigmas), PROBE_DESIGNS)
    for _ in zip(range(probe), _sampled_designs(spec)):
        pass
    return spec.n


def candidates(spec: StudySpec) -> list[Candidate]:
    """The study's geometries in order, as a list (see ``iter_candidates``)."""
    return list(iter_candidates(spec))
