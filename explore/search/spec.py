"""The ``[search]`` table of a study file, parsed on top of its ``StudySpec``: how
``explore search`` looks for many-cusp designs.

Everything else in the file keeps its study meaning (parameters and ranges, sigma, decimals,
constraints, timeout, workers, backend); ``n``, ``sampler`` and ``seed`` of the study are not
used by a search.  Example::

    [search]
    strategy = "local"        # tpe | cmaes | local | climb | ladder | random
    budget = 300              # evaluations (designs) per run; `explore search --budget N`
    seed = 1
    tiebreak = "width+gap"    # width | gap | width+gap (explore.search.objective; ladder: gap)
    startup = 20              # random evaluations before the strategy's model takes over
    seed_from = ["results/many_cusps",                       # best rows of datasets ...
                 { A2x = "24.5", A3x = "17.4", A3y = "21.7", d1 = "10.4", d2 = "4", d3 = "8" }]
    seed_top = 5              # ... how many of each dataset's best designs
    step = 0.02               # local (and climb's fallback): first step, a fraction of each range
    patience = 8              # local: evaluations without progress before the step halves
    storage = "sqlite:///results/NAME/_search.db"   # any SQLAlchemy URL (default shown)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..study.identity import spec_identity
from ..study.spec import (FIELDS, StudySpec, StudySpecError, exact, load_extension,
                          table_integer)
from .objective import TIEBREAKS

__all__ = ["SearchSpec", "STRATEGIES", "parse_search", "load_search", "search_identity"]

STRATEGIES = ("tpe", "cmaes", "local", "climb", "ladder", "random")
MAX_BUDGET = 1_000_000
_KEYS = {"strategy", "budget", "seed", "tiebreak", "startup", "seed_from", "seed_top", "step",
         "patience", "storage"}


@dataclass(frozen=True)
class SearchSpec:
    """A validated search: the study it searches (its space: parameters, decimals, sigma,
    constraints; and timeout, workers, backend) and its ``[search]`` table.  ``seeds`` holds the
    seed designs given inline (field -> exact Fraction); ``seed_paths`` the datasets whose best
    rows seed the search."""
    study: StudySpec
    strategy: str = "local"
    budget: int = 300
    seed: int = 0
    tiebreak: str = "width+gap"
    startup: int = 20
    seed_paths: tuple[str, ...] = ()
    seeds: tuple[dict, ...] = ()
    seed_top: int = 5
    step: float = 0.02
    patience: int = 8
    storage: str | None = None


def _int(raw, key: str, lo: int, hi: int) -> int:
    return table_integer(raw, f"search.{key}", lo, hi)


def parse_search(study: StudySpec) -> SearchSpec:
    """The ``SearchSpec`` of a study spec's ``[search]`` table (``StudySpecError`` when it has
    none or the table is invalid; the message starts with the key at fault)."""
    if "search" not in study.tables:
        raise StudySpecError(f"search: {study.source or study.name} has no [search] table "
                             "(see studies/search_many_cusps.toml)")
    raw = study.tables["search"]
    if not isinstance(raw, dict):
        raise StudySpecError("search: expected a table ([search])")
    extra = sorted(set(raw) - _KEYS)
    if extra:
        raise StudySpecError(f"search.{extra[0]}: unknown key (allowed: {', '.join(sorted(_KEYS))})")
    strategy = raw.get("strategy", "local")
    if strategy not in STRATEGIES:
        raise StudySpecError(f"search.strategy: one of {', '.join(STRATEGIES)}, got {strategy!r}")
    # ladder aims at the next count: its default tie-break rewards closing the near miss
    tiebreak = raw.get("tiebreak", "gap" if strategy == "ladder" else "width+gap")
    if tiebreak not in TIEBREAKS:
        raise StudySpecError(f"search.tiebreak: one of {', '.join(TIEBREAKS)}, got {tiebreak!r}")
    step = raw.get("step", 0.02)
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not 0 < step <= 1 \
            or not math.isfinite(step):
        raise StudySpecError(f"search.step: a fraction of each range in ]0, 1], got {step!r}")
    storage = raw.get("storage")
    if storage is not None and (not isinstance(storage, str) or "://" not in storage):
        raise StudySpecError(f"search.storage: an SQLAlchemy URL such as \"sqlite:///path.db\", "
                             f"got {storage!r}")
    seed_from = raw.get("seed_from", [])
    if isinstance(seed_from, (str, dict)):
        seed_from = [seed_from]
    if not isinstance(seed_from, list):
        raise StudySpecError("search.seed_from: a dataset path, a geometry table, or a list of them")
    paths, seeds = [], []
    for i, item in enumerate(seed_from):
        key = f"search.seed_from[{i}]"
        if isinstance(item, str) and item:
            paths.append(item)
        elif isinstance(item, dict):
            missing = [f for f in FIELDS if f not in item]
            unknown = sorted(set(item) - set(FIELDS) - {"sigma"})
            if missing or unknown:
                raise StudySpecError(f"{key}.{(missing or unknown)[0]}: "
                                     + ("missing" if missing else "unknown key")
                                     + f" (a seed geometry gives {', '.join(FIELDS)})")
            if "sigma" in item and (isinstance(item["sigma"], bool)
                                    or item["sigma"] not in study.sigmas):
                searched = " and ".join(f"{s:+d}" for s in study.sigmas)
                raise StudySpecError(f"{key}.sigma: the search evaluates sigma {searched}, got "
                                     f"{item['sigma']!r}")
            seeds.append({f: exact(item[f], f"{key}.{f}") for f in FIELDS})
        else:
            raise StudySpecError(f"{key}: a dataset path or a geometry table, got {item!r}")
    return SearchSpec(study=study, strategy=strategy,
                      budget=_int(raw.get("budget", 300), "budget", 1, MAX_BUDGET),
                      seed=_int(raw.get("seed", 0), "seed", 0, 2 ** 32 - 1),
                      tiebreak=tiebreak,
                      startup=_int(raw.get("startup", 20), "startup", 0, MAX_BUDGET),
                      seed_paths=tuple(paths), seeds=tuple(seeds),
                      seed_top=_int(raw.get("seed_top", 5), "seed_top", 1, 1000),
                      step=float(step),
                      patience=_int(raw.get("patience", 8), "patience", 1, 10_000),
                      storage=storage)


def load_search(source) -> SearchSpec:
    """The ``SearchSpec`` of a study file (a path), a ``StudySpec`` or a ``SearchSpec``."""
    return load_extension(source, SearchSpec, parse_search,
                          named=lambda message: message.startswith("search: "))


def search_identity(spec: StudySpec) -> dict[str, str]:
    """The identity of a search's dataset: its space (parameters, decimals, sigma,
    constraints), not the study's sampler, seed or n, nor the strategy (a search may change
    strategy between runs; each row records its own)."""
    out = {k: v for k, v in spec_identity(spec).items() if k not in ("sampler", "seed", "n")}
    out["kind"] = "search"
    return out
