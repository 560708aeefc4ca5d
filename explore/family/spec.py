"""The ``[families]`` table of a study file: the segments ``explore families`` follows, from the
design of ``[params]`` (every parameter a fixed value) to each end.  Example::

    [params]                 # the design every family starts from
    A2x = "24.47"
    ...
    [families]
    step = 0.01              # to each design with one parameter moved by +-1% of its value
    to = [{ d1 = "10.4", d2 = "4" }]   # and/or explicit ends (parameters not given: unchanged)
    tubes = true             # certified tubes: each segment's order_certified (2.5-7x slower)

``step`` gives the 12 axis neighbours (6 parameters, both ways; a parameter at 0 moves by
``step``), rounded to the study's ``decimals``.  Every end is a valid design of the same sigma
(``sigma`` = 1 or -1: the families of one robot), distinct from the start; a repeated end is
kept once.  ``tubes`` (default false) runs every family with certified tubes
(``cuspcore.family.family(..., tubes=True)``): its segments say ``order_certified``.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from cuspcore import Geometry, GeometryError

from ..study.identity import spec_identity
from ..study.spec import FIELDS, StudySpec, StudySpecError, exact, load_extension

__all__ = ["FamiliesSpec", "parse_families", "load_families_spec", "families_identity"]

_KEYS = {"step", "to", "tubes"}
MAX_ENDS = 10_000


@dataclass(frozen=True)
class FamiliesSpec:
    """A validated families study: the study (start design, sigma, decimals, timeout, workers,
    backend), the ends of its families, in order, and whether they run with certified tubes."""
    study: StudySpec
    start: dict[str, Fraction]
    ends: tuple[dict[str, Fraction], ...]
    tubes: bool = False

    @property
    def sigma(self) -> int:
        return self.study.sigmas[0]


def _round(v: Fraction, decimals: int) -> Fraction:
    scale = 10 ** decimals
    return Fraction(round(v * scale), scale)


def _valid(values: dict, sigma: int, where: str) -> None:
    try:
        Geometry(*(values[f] for f in FIELDS), sigma=sigma)
    except GeometryError as exc:
        raise StudySpecError(f"{where}: not a valid design ({exc})") from None


def parse_families(study: StudySpec) -> FamiliesSpec:
    """The ``FamiliesSpec`` of a study spec's ``[families]`` table (``StudySpecError`` naming
    the key)."""
    raw = study.tables.get("families")
    if not isinstance(raw, dict):
        raise StudySpecError(f"families: {study.source or study.name} has no [families] table "
                             "(see studies/families_record14.toml)")
    extra = sorted(set(raw) - _KEYS)
    if extra:
        raise StudySpecError(f"families.{extra[0]}: unknown key (allowed: step, to, tubes)")
    moving = [f for f in FIELDS if study.params[f].kind != "fixed"]
    if moving:
        raise StudySpecError(f"params.{moving[0]}: the families start from one design: give "
                             "every parameter a fixed value")
    if len(study.sigmas) != 1:
        raise StudySpecError("sigma: the families of one robot, 1 or -1 (the mirror platform "
                             "is another robot)")
    sigma = study.sigmas[0]
    start = {f: study.params[f].value for f in FIELDS}
    _valid(start, sigma, "params")
    ends: list[dict[str, Fraction]] = []
    if "step" in raw:
        step = raw["step"]
        if isinstance(step, bool) or not isinstance(step, (int, float, str)):
            raise StudySpecError(f"families.step: a relative step such as 0.01, got {step!r}")
        step = exact(step, "families.step")
        if not 0 < step < 1:
            raise StudySpecError(f"families.step: between 0 and 1 (a fraction of each value), "
                                 f"got {float(step):g}")
        for f in FIELDS:
            for sign in (1, -1):
                delta = step * (abs(start[f]) or 1)
                ends.append({**start, f: _round(start[f] + sign * delta, study.decimals)})
    to = raw.get("to", [])
    if not isinstance(to, list):
        raise StudySpecError("families.to: a list of tables, e.g. [{ d1 = \"10.4\" }]")
    for i, item in enumerate(to):
        where = f"families.to[{i}]"
        if not isinstance(item, dict):
            raise StudySpecError(f"{where}: a table of parameter values, got {item!r}")
        unknown = sorted(set(item) - set(FIELDS))
        if unknown:
            raise StudySpecError(f"{where}.{unknown[0]}: not a parameter ({', '.join(FIELDS)})")
        ends.append({**start, **{f: exact(v, f"{where}.{f}") for f, v in item.items()}})
    if not ends:
        raise StudySpecError("families: give step or to (the ends of the families)")
    if len(ends) > MAX_ENDS:
        raise StudySpecError(f"families: at most {MAX_ENDS} families, got {len(ends)}")
    tubes = raw.get("tubes", False)
    if not isinstance(tubes, bool):
        raise StudySpecError(f"families.tubes: true or false, got {tubes!r}")
    unique, seen = [], set()
    for i, end in enumerate(ends):
        key = tuple(end[f] for f in FIELDS)
        if key in seen:
            continue
        seen.add(key)
        if end == start:
            raise StudySpecError(f"families: end {i + 1} is the start design itself")
        _valid(end, sigma, f"families: end {i + 1}")
        unique.append(end)
    return FamiliesSpec(study, start, tuple(unique), tubes)


def load_families_spec(source) -> FamiliesSpec:
    """The ``FamiliesSpec`` of a study file (a path), a ``StudySpec`` or a ``FamiliesSpec``."""
    return load_extension(source, FamiliesSpec, parse_families)


def families_identity(spec: FamiliesSpec) -> dict[str, str]:
    """The identity of a families dataset: its start design and sigma (rows are keyed by their
    two ends, so adding ends to the table extends the same dataset), and ``tubes`` when true
    (rows with and without tubes are not one dataset; a dataset without keeps its identity)."""
    out = {k: v for k, v in spec_identity(spec.study).items()
           if k not in ("sampler", "seed", "n", "decimals")}
    out["kind"] = "families"
    if spec.tubes:
        out["tubes"] = "true"
    return out
