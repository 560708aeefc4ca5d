"""The study spec: a TOML file describing which geometries to sample and how to run them.

Validation is strict and happens before any computation: an unknown key, an empty range, a
parameter that cannot be sampled, impossible constraints or a study with zero geometries raise
``StudySpecError`` whose message starts with the offending key (e.g. ``params.d1.range: ...``).
Numbers follow cuspcore's rules (``cuspcore.arith.exact.parse_rational``: exact, within its input size
limit), and every design the spec can sample must pass ``cuspcore.Geometry``'s limit too.

Example::

    name = "quickstart"
    sampler = "latin"          # random | sobol | latin | grid
    seed = 1
    n = 40                     # number of geometries (rows); even when sigma = "both"
    decimals = 2               # sampled values are exact decimals with this many digits
    sigma = 1                  # 1, -1 or "both" (each design in both orientations)
    timeout = 120              # seconds per geometry (hard limit)
    workers = 2
    backend = "joblib"         # joblib | dask (then `scheduler` = "tcp://host:8786", optional)

    [params]                   # all six are required
    A2x = { range = [14.5, 17.5] }
    A3x = 0
    A3y = { values = [9, 10, 11] }
    d1 = "17.04"               # fixed values: numbers or exact strings such as "1/3"
    d2 = { range = [16, 17], steps = 3 }   # steps: levels of the grid sampler
    d3 = 20.84

    [constraints]
    platform_triangle = true   # keep only platforms satisfying the strict triangle inequality
    min_base_area = 10         # |A2x * A3y| / 2 >= this
    min_platform_area = 0      # Heron's area of (d1, d2, d3) >= this
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from cuspcore import Geometry
from cuspcore.arith.exact import LIMIT, MAX_DIGITS, common_heights, digits, parse_rational, to_str


__all__ = ["StudySpecError", "ParamSpec", "Constraints", "StudySpec", "load_spec", "parse_spec",
           "exact", "integer", "table_integer", "load_extension", "EXTENSIONS", "FIELDS",
           "SAMPLERS", "BACKENDS"]

FIELDS = Geometry.FIELDS
LENGTHS = ("A2x", "d1", "d2", "d3")          # must be positive
SAMPLERS = ("random", "sobol", "latin", "grid")
BACKENDS = ("joblib", "dask")      # explore.engine.backends implements them
MAX_DECIMALS = 12
MAX_GEOMETRIES = 1_000_000
MAX_NAME = 100
MAX_SPEC_BYTES = 1 << 20      # a study file is a page of TOML, never megabytes

_TOP_KEYS = {"name", "description", "sampler", "seed", "n", "decimals", "sigma", "timeout",
             "workers", "backend", "scheduler", "batch_size", "params", "constraints"}
# tables of the commands built on a study (``explore search``, ``explore map``, ``explore
# families``): kept raw in ``StudySpec.tables`` and parsed by their command, so that this module
# knows nothing of them
EXTENSIONS = ("search", "map", "families")
_PARAM_KEYS = {"value", "range", "values", "steps"}
_CONSTRAINT_KEYS = {"platform_triangle", "min_base_area", "min_platform_area"}
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]*$")


class StudySpecError(ValueError):
    """The study spec is invalid; the message starts with the key at fault."""


@dataclass(frozen=True)
class ParamSpec:
    """One geometry parameter: exactly one of a fixed value, a range [lo, hi] (lo < hi) or a
    list of distinct values.  All numbers are exact Fractions."""
    name: str
    value: Fraction | None = None
    range: tuple[Fraction, Fraction] | None = None
    values: tuple[Fraction, ...] | None = None
    steps: int | None = None

    @property
    def kind(self) -> str:
        return "fixed" if self.value is not None else "range" if self.range else "values"

    @property
    def varies(self) -> bool:
        return self.kind != "fixed"


@dataclass(frozen=True)
class Constraints:
    """Filters applied to sampled designs (rejected designs are redrawn, never stored)."""
    platform_triangle: bool = True
    min_base_area: Fraction = Fraction(0)
    min_platform_area: Fraction = Fraction(0)


@dataclass(frozen=True)
class StudySpec:
    """A validated study.  ``n`` is the number of geometries (rows) for random/sobol/latin; for
    grid it only sets the default number of levels (the grid's size is what it is)."""
    name: str
    params: dict[str, ParamSpec]
    sampler: str = "random"
    seed: int = 0
    n: int | None = None
    decimals: int = 2
    sigmas: tuple[int, ...] = (1,)
    timeout: float = 300.0
    workers: int = 2
    backend: str = "joblib"
    scheduler: str | None = None
    batch_size: int = 8
    constraints: Constraints = field(default_factory=Constraints)
    description: str = ""
    source: str = ""          # the path it came from, for messages
    tables: dict = field(default_factory=dict)   # raw extension tables, e.g. "search"

    @property
    def varying(self) -> list[ParamSpec]:
        """The parameters that are sampled, in FIELDS order (one sampler dimension each)."""
        return [self.params[f] for f in FIELDS if self.params[f].varies]


def exact(value, key: str) -> Fraction:
    """A TOML number or string as an exact Fraction, by cuspcore's rule (and its input size
    limit).  TOML floats are read through their shortest repr, which is the decimal the user
    typed (15.91 -> '15.91')."""
    if isinstance(value, float):
        if not math.isfinite(value):
            raise StudySpecError(f"{key}: {value!r} is not a finite number")
        value = repr(value)
    return parse_rational(value, key, StudySpecError)


def integer(value, key: str, lo: int, hi: int | None = None) -> int:
    """A TOML integer in [lo, hi] (``hi`` None: no upper bound), else ``StudySpecError``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise StudySpecError(f"{key}: expected an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        bound = f">= {lo}" if hi is None else f"between {lo} and {hi}"
        raise StudySpecError(f"{key}: must be {bound}, got {value}")
    return value


def table_integer(raw, key: str, lo: int, hi: int) -> int:
    """An integer of an extension table (``[search]``, ``[map]``) in [lo, hi], else
    ``StudySpecError`` naming ``key``."""
    if isinstance(raw, bool) or not isinstance(raw, int) or not lo <= raw <= hi:
        raise StudySpecError(f"{key}: an integer from {lo} to {hi}, got {raw!r}")
    return raw


def load_extension(source, kind: type, parse, *, named=lambda message: False):
    """The spec of an extension table (``parse(study)``) for a study file (a path) or a
    ``StudySpec``; ``source`` itself when it is already a ``kind``.  A ``StudySpecError`` says
    the file it comes from, unless ``named(message)`` says the message already does."""
    if isinstance(source, kind):
        return source
    study = source if isinstance(source, StudySpec) else load_spec(source)
    try:
        return parse(study)
    except StudySpecError as exc:
        where = f" [in {study.source}]" if study.source and not named(str(exc)) else ""
        raise StudySpecError(f"{exc}{where}") from None


def _unknown(table: dict, allowed: set, where: str):
    extra = sorted(set(table) - allowed)
    if extra:
        key = f"{where}.{extra[0]}" if where else extra[0]
        raise StudySpecError(f"{key}: unknown key (allowed here: {', '.join(sorted(allowed))})")


def _param(name: str, raw) -> ParamSpec:
    key = f"params.{name}"
    if not isinstance(raw, dict):
        if isinstance(raw, list):
            raise StudySpecError(f"{key}: a bare list is ambiguous; write {{ range = [lo, hi] }} "
                                 "or { values = [...] }")
        p = ParamSpec(name, value=exact(raw, key))
    else:
        _unknown(raw, _PARAM_KEYS, key)
        given = [k for k in ("value", "range", "values") if k in raw]
        if len(given) != 1:
            raise StudySpecError(f"{key}: give exactly one of value, range, values "
                                 f"(got {', '.join(given) or 'none'})")
        kind = given[0]
        steps = None
        if "steps" in raw:
            if kind != "range":
                raise StudySpecError(f"{key}.steps: only applies to a range")
            steps = integer(raw["steps"], f"{key}.steps", 2)
        if kind == "value":
            p = ParamSpec(name, value=exact(raw["value"], f"{key}.value"))
        elif kind == "range":
            r = raw["range"]
            if not isinstance(r, list) or len(r) != 2:
                raise StudySpecError(f"{key}.range: expected [lo, hi]")
            lo, hi = (exact(v, f"{key}.range") for v in r)
            if not lo < hi:
                raise StudySpecError(f"{key}.range: empty range [{r[0]}, {r[1]}] (need lo < hi; "
                                     "for a single value write the number)")
            p = ParamSpec(name, range=(lo, hi), steps=steps)
        else:
            vs = raw["values"]
            if not isinstance(vs, list) or not vs:
                raise StudySpecError(f"{key}.values: expected a non-empty list")
            vals = tuple(exact(v, f"{key}.values") for v in vs)
            if len(set(vals)) != len(vals):
                raise StudySpecError(f"{key}.values: values must be distinct")
            p = ParamSpec(name, values=vals)
    if name in LENGTHS:
        smallest = (p.value if p.kind == "fixed" else p.range[0] if p.kind == "range"
                    else min(p.values))
        if smallest <= 0:
            raise StudySpecError(f"{key}: {name} is a length and must be > 0 "
                                 f"(got {to_str(smallest)})")
    return p


def _check_size(params: dict[str, ParamSpec], decimals: int) -> None:
    """Every design the study can sample passes cuspcore's input size limit (its six values as
    integers over their common denominator at most 10^30): checked before sampling, on the
    largest values and denominators each parameter can take."""
    scale = 10 ** decimals
    worst = []                      # (field, key, value)
    for f in FIELDS:
        p = params[f]
        if p.kind == "fixed":
            worst.append((f, f"params.{f}", p.value))
        elif p.kind == "values":
            worst += [(f, f"params.{f}.values", v) for v in p.values]
        else:
            top = max(abs(math.ceil(p.range[0] * scale)), abs(math.floor(p.range[1] * scale)))
            worst += [(f, f"params.{f}.range", Fraction(1, scale)),
                      (f, f"params.{f}.range", Fraction(top, scale))]
    for i, (key, height) in enumerate(common_heights([(k, v) for _, k, v in worst])):
        if height > LIMIT:
            names = ", ".join(dict.fromkeys(f for f, _, _ in worst[:i + 1]))
            why = f" sampled with decimals = {decimals}" if key.endswith(".range") else ""
            raise StudySpecError(f"{key}: designs{why} would exceed the input size of the "
                                 f"certified pipeline: {names} written as integers over a common "
                                 f"denominator need up to {digits(height)} digits, the limit is "
                                 f"10^{MAX_DIGITS} (the computing time grows with these digits)")


def _sigmas(raw) -> tuple[int, ...]:
    if raw == "both":
        return (1, -1)
    if raw in (1, -1, "1", "+1", "-1") and not isinstance(raw, bool):
        return (int(raw),)
    raise StudySpecError(f"sigma: must be 1, -1 or \"both\", got {raw!r}")


def _constraints(raw) -> Constraints:
    if not isinstance(raw, dict):
        raise StudySpecError("constraints: expected a table")
    _unknown(raw, _CONSTRAINT_KEYS, "constraints")
    tri = raw.get("platform_triangle", True)
    if not isinstance(tri, bool):
        raise StudySpecError(f"constraints.platform_triangle: expected true or false, got {tri!r}")
    areas = {}
    for k in ("min_base_area", "min_platform_area"):
        v = exact(raw.get(k, 0), f"constraints.{k}")
        if v < 0:
            raise StudySpecError(f"constraints.{k}: must be >= 0")
        areas[k] = v
    return Constraints(tri, **areas)


def _bounds(p: ParamSpec) -> tuple[Fraction, Fraction]:
    if p.kind == "fixed":
        return p.value, p.value
    if p.kind == "range":
        return p.range
    return min(p.values), max(p.values)


def _check_feasible(spec: StudySpec):
    """Constraints that no design in the parameter box can meet fail here, by interval bounds
    (exact, no sampling).  Constraints that are possible but rare are caught by the sampler."""
    b = {f: _bounds(spec.params[f]) for f in FIELDS}
    c = spec.constraints
    a2 = max(abs(b["A2x"][0]), abs(b["A2x"][1]))
    a3 = max(abs(b["A3y"][0]), abs(b["A3y"][1]))
    if c.min_base_area > 0 and a2 * a3 / 2 < c.min_base_area:
        raise StudySpecError(f"constraints.min_base_area: impossible, the largest base triangle "
                             f"area in these ranges is {float(a2 * a3 / 2):g}")
    if c.platform_triangle or c.min_platform_area > 0:
        for i, name in enumerate(("d1", "d2", "d3")):
            others = [x for x in ("d1", "d2", "d3") if x != name]
            if b[name][0] >= b[others[0]][1] + b[others[1]][1]:
                key = "constraints.platform_triangle" if c.platform_triangle else \
                    "constraints.min_platform_area"
                raise StudySpecError(f"{key}: impossible, {name} >= {float(b[name][0]):g} is "
                                     f"never shorter than {others[0]} + {others[1]}")
    if c.min_platform_area > 0:
        # Heron's area is at most that of the equilateral triangle of the same perimeter
        perim = sum(b[x][1] for x in ("d1", "d2", "d3"))
        best = math.sqrt(3) / 36 * float(perim) ** 2
        if best < float(c.min_platform_area):
            raise StudySpecError(f"constraints.min_platform_area: impossible, no platform in "
                                 f"these ranges has an area above {best:g}")


def parse_spec(data: dict, source: str = "<spec>") -> StudySpec:
    """A validated ``StudySpec`` from the parsed TOML table (raises ``StudySpecError``)."""
    _unknown(data, _TOP_KEYS | set(EXTENSIONS), "")
    name = data.get("name")
    if not isinstance(name, str) or not _NAME.match(name):
        raise StudySpecError(f"name: required, a letter then letters, digits, '_', '-' or '.' "
                             f"(got {name!r})")
    if len(name) > MAX_NAME:
        raise StudySpecError(f"name: at most {MAX_NAME} characters (it names the results "
                             f"directory and the report's file), got {len(name)}")
    raw_params = data.get("params")
    if not isinstance(raw_params, dict):
        raise StudySpecError("params: required table with A2x, A3x, A3y, d1, d2, d3")
    _unknown(raw_params, set(FIELDS), "params")
    missing = [f for f in FIELDS if f not in raw_params]
    if missing:
        raise StudySpecError(f"params.{missing[0]}: missing (every one of {', '.join(FIELDS)} "
                             "needs a value, range or values)")
    params = {f: _param(f, raw_params[f]) for f in FIELDS}
    sampler = data.get("sampler", "random")
    if sampler not in SAMPLERS:
        raise StudySpecError(f"sampler: must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
    seed = integer(data.get("seed", 0), "seed", 0)
    n = data.get("n")
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, int):
            raise StudySpecError(f"n: expected an integer, got {n!r}")
        if n < 1:
            raise StudySpecError(f"n: a study needs at least one geometry, got n = {n}")
        if n > MAX_GEOMETRIES:
            raise StudySpecError(f"n: at most {MAX_GEOMETRIES} geometries, got {n}")
    elif sampler != "grid" and not any(k in data for k in EXTENSIONS):
        raise StudySpecError(f"n: required for the {sampler} sampler (number of geometries)")
    sigmas = _sigmas(data.get("sigma", 1))
    if n is not None and sampler != "grid" and n % len(sigmas):
        raise StudySpecError(f"n: with sigma = \"both\" each design is run in both orientations, "
                             f"so n must be even (got {n})")
    decimals = integer(data.get("decimals", 2), "decimals", 0, MAX_DECIMALS)
    _check_size(params, decimals)
    timeout = data.get("timeout", 300)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0 \
            or not math.isfinite(timeout):
        raise StudySpecError(f"timeout: seconds per geometry, a positive number (got {timeout!r})")
    workers = integer(data.get("workers", 2), "workers", 1, 256)
    backend = data.get("backend", "joblib")
    if backend not in BACKENDS:
        raise StudySpecError(f"backend: must be one of {', '.join(BACKENDS)}, got {backend!r}")
    scheduler = data.get("scheduler")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler):
        raise StudySpecError("scheduler: expected an address such as \"tcp://host:8786\"")
    if scheduler is not None and backend != "dask":
        raise StudySpecError("scheduler: only used with backend = \"dask\"")
    batch_size = integer(data.get("batch_size", 8), "batch_size", 1)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise StudySpecError("description: expected a string")
    constraints = _constraints(data.get("constraints", {}))
    tables = {k: data[k] for k in EXTENSIONS if k in data}
    spec = StudySpec(name=name, params=params, sampler=sampler, seed=seed, n=n,
                     decimals=decimals, sigmas=sigmas, timeout=float(timeout), workers=workers,
                     backend=backend, scheduler=scheduler, batch_size=batch_size,
                     constraints=constraints, description=description, source=source,
                     tables=tables)
    if sampler == "grid" and n is None and any(p.kind == "range" and p.steps is None
                                               for p in spec.varying):
        p = next(p for p in spec.varying if p.kind == "range" and p.steps is None)
        raise StudySpecError(f"params.{p.name}.steps: the grid sampler needs steps for each "
                             "range (or n, to derive them)")
    _check_feasible(spec)
    return spec


def load_spec(path) -> StudySpec:
    """Read and validate a study TOML file (raises ``StudySpecError``, also for I/O and syntax)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:        # at most the limit: /dev/zero is a "file" too
            data = fh.read(MAX_SPEC_BYTES + 1)
        if len(data) > MAX_SPEC_BYTES:
            raise StudySpecError(f"{path}: more than {MAX_SPEC_BYTES} bytes; a study file is at "
                                 f"most {MAX_SPEC_BYTES} bytes")
        text = data.decode("utf-8")
    except OSError as exc:
        raise StudySpecError(f"{path}: cannot read the study file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise StudySpecError(f"{path}: not a UTF-8 text file (byte {exc.start} is "
                             f"{exc.object[exc.start]:#04x}); a study is a TOML file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudySpecError(f"{path}: not valid TOML ({exc})") from None
    try:
        return parse_spec(data, str(path))
    except StudySpecError as exc:
        raise StudySpecError(f"{exc} [in {path}]") from None
