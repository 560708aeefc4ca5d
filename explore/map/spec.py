"""The ``[map]`` table of a study file, parsed on top of its ``StudySpec``: which plane of two
design parameters ``explore map`` charts, and how finely.  Example::

    [params]                 # the two axes have a range, every other parameter a fixed value
    d1 = { range = [9.5, 11.5] }
    d2 = { range = [3, 5] }
    ...
    [map]
    x = "d1"                 # the parameter on the horizontal axis
    y = "d2"                 # the parameter on the vertical axis
    resolution = 32          # the starting grid: resolution x resolution cells
    finest = 256             # boundaries refined down to 1/finest of each range
    method = "boundaries"    # seed lines, traced curves and regions; "quadtree": nodes
    events = false           # (quadtree) true: the family on each bracket edge certifies
                             # its events
    tubes = false            # true: every family of the map (seed lines, handover checks,
                             # bracket edges) with certified tubes: their segments say
                             # order_certified (3x to 7x the families' time)

The grid nodes are ``lo + k (hi - lo) / finest`` (k = 0 .. finest) rounded to the study's
``decimals`` (short decimals analyse faster): the range bounds must be written with at most
``decimals`` decimals and the step ``(hi - lo) / finest`` be at least ``10^-decimals``, so that
the nodes are distinct and inside the range.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from ..study.design import exact_str
from ..study.identity import spec_identity
from ..study.spec import FIELDS, StudySpec, StudySpecError, load_extension, table_integer

__all__ = ["MapSpec", "parse_map", "load_map", "map_identity"]

_KEYS = {"x", "y", "resolution", "finest", "events", "method", "tubes"}
METHODS = ("boundaries", "quadtree")
MAX_FINEST = 4096


@dataclass(frozen=True)
class MapSpec:
    """A validated map: the study (its fixed parameters, the two ranges, sigma, decimals,
    constraints, timeout, workers, backend) and its ``[map]`` table."""
    study: StudySpec
    x: str
    y: str
    resolution: int
    finest: int
    events: bool = False
    method: str = "boundaries"
    tubes: bool = False

    @property
    def sigma(self) -> int:
        return self.study.sigmas[0]

    @property
    def coarse(self) -> int:
        """The step of the starting grid in finest units."""
        return self.finest // self.resolution

    def value(self, axis: str, k: int) -> Fraction:
        """The exact value of node ``k`` (0 .. finest) on ``axis``, rounded to ``decimals``."""
        lo, hi = self.study.params[axis].range
        scale = 10 ** self.study.decimals
        return Fraction(round((lo + (hi - lo) * Fraction(k, self.finest)) * scale), scale)

    def design(self, i: int, j: int) -> dict[str, Fraction]:
        """The exact design of node (i, j): x = value(x, i), y = value(y, j), the rest fixed."""
        out = {f: self.study.params[f].value for f in FIELDS if f not in (self.x, self.y)}
        out[self.x], out[self.y] = self.value(self.x, i), self.value(self.y, j)
        return out


def _int(raw, key: str, lo: int, hi: int) -> int:
    return table_integer(raw, f"map.{key}", lo, hi)


def parse_map(study: StudySpec) -> MapSpec:
    """The ``MapSpec`` of a study spec's ``[map]`` table (``StudySpecError`` naming the key)."""
    if "map" not in study.tables:
        raise StudySpecError(f"map: {study.source or study.name} has no [map] table "
                             "(see studies/map_record14.toml)")
    raw = study.tables["map"]
    if not isinstance(raw, dict):
        raise StudySpecError("map: expected a table ([map])")
    extra = sorted(set(raw) - _KEYS)
    if extra:
        raise StudySpecError(f"map.{extra[0]}: unknown key (allowed: {', '.join(sorted(_KEYS))})")
    axes = []
    for key in ("x", "y"):
        name = raw.get(key)
        if name not in FIELDS:
            raise StudySpecError(f"map.{key}: one of {', '.join(FIELDS)}, got {name!r}")
        if study.params[name].kind != "range":
            raise StudySpecError(f"map.{key}: params.{name} must have a range (the axis of the "
                                 "map), it is a fixed value or a list")
        axes.append(name)
    if axes[0] == axes[1]:
        raise StudySpecError(f"map.y: the two axes must differ, both are {axes[0]!r}")
    others = [f for f in FIELDS if f not in axes and study.params[f].kind != "fixed"]
    if others:
        raise StudySpecError(f"params.{others[0]}: a map varies only its two axes "
                             f"({axes[0]}, {axes[1]}); give {others[0]} a fixed value")
    if len(study.sigmas) != 1:
        raise StudySpecError("sigma: a map charts one robot, 1 or -1 (its mirror platform is "
                             "another map)")
    resolution = _int(raw.get("resolution", 32), "resolution", 1, 1024)
    finest = _int(raw.get("finest", 8 * resolution), "finest", resolution, MAX_FINEST)
    levels = finest // resolution
    if finest % resolution or levels & (levels - 1):
        raise StudySpecError(f"map.finest: resolution x a power of 2 (the quadtree halves the "
                             f"cells), got {finest} for resolution {resolution}")
    events = raw.get("events", False)
    if not isinstance(events, bool):
        raise StudySpecError(f"map.events: true or false, got {events!r}")
    method = raw.get("method", "boundaries")
    if method not in METHODS:
        raise StudySpecError(f"map.method: one of {', '.join(METHODS)}, got {method!r}")
    if events and method != "quadtree":
        raise StudySpecError("map.events: only with method = \"quadtree\" (a map drawn from "
                             "its boundaries certifies every vertex already)")
    tubes = raw.get("tubes", False)
    if not isinstance(tubes, bool):
        raise StudySpecError(f"map.tubes: true or false, got {tubes!r}")
    if tubes and method == "quadtree" and not events:
        raise StudySpecError("map.tubes: a quadtree map runs families only with events = true "
                             "(the tubes are the families')")
    spec = MapSpec(study, axes[0], axes[1], resolution, finest, events, method, tubes)
    unit = Fraction(1, 10 ** study.decimals)
    for axis in axes:
        lo, hi = study.params[axis].range
        for end, value in (("lo", lo), ("hi", hi)):
            # off the grid of decimals, the nodes near that end would round outside the range
            # or onto each other (two nodes, one design)
            if (value / unit).denominator != 1:
                raise StudySpecError(
                    f"params.{axis}.range: {exact_str(value)} has more decimals than decimals = "
                    f"{study.decimals} (the map's nodes are written with {study.decimals} "
                    "decimals: give range bounds on that grid, or raise decimals)")
        if (hi - lo) / finest < Fraction(1, 10 ** study.decimals):
            raise StudySpecError(f"decimals: 1/{finest} of params.{axis}.range is "
                                 f"{float((hi - lo) / finest):g}, finer than decimals = "
                                 f"{study.decimals} can write (raise decimals)")
    return spec


def load_map(source) -> MapSpec:
    """The ``MapSpec`` of a study file (a path), a ``StudySpec`` or a ``MapSpec``."""
    return load_extension(source, MapSpec, parse_map)


def map_identity(spec: MapSpec) -> dict[str, str]:
    """The identity of a map's dataset: its plane (the axes, the ranges, the fixed values,
    decimals, sigma, constraints).  Not the resolution: rows are keyed by their exact design,
    so a finer map of the same plane reuses every row it shares with a coarser one."""
    out = {k: v for k, v in spec_identity(spec.study).items() if k not in ("sampler", "seed", "n")}
    out.update({"kind": "map", "map.x": spec.x, "map.y": spec.y})
    return out
