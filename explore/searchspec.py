"""The ``[search]`` table of a study file: how ``explore search`` looks for many-cusp designs.

Everything else in the file keeps its study meaning (parameters and ranges, sigma, decimals,
constraints, timeout, workers, backend); ``n``, ``sampler`` and ``seed`` of the study are not
used by a search.  Example::

    [search]
    strategy = "local"        # tpe | cmaes | local | random
    budget = 300              # evaluations (designs) per run; `explore search --budget N`
    seed = 1
    tiebreak = "width+gap"    # width | gap | width+gap (see explore.objective)
    startup = 20              # random evaluations before the strategy's model takes over
    seed_from = ["results/many_cusps",                       # best rows of datasets ...
                 { A2x = "24.5", A3x = "17.4", A3y = "21.7", d1 = "10.4", d2 = "4", d3 = "8" }]
    seed_top = 5              # ... how many of each dataset's best designs
    step = 0.02               # local: first step, as a fraction of each range
    patience = 8              # local: evaluations without progress before the step halves
    storage = "sqlite:///results/NAME/_search.db"   # any SQLAlchemy URL (default shown)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .objective import TIEBREAKS

__all__ = ["SearchSpec", "STRATEGIES", "parse_search"]

STRATEGIES = ("tpe", "cmaes", "local", "random")
MAX_BUDGET = 1_000_000
_KEYS = {"strategy", "budget", "seed", "tiebreak", "startup", "seed_from", "seed_top", "step",
         "patience", "storage"}


@dataclass(frozen=True)
class SearchSpec:
    """A validated ``[search]`` table.  ``seeds`` holds the seed designs given inline (field ->
    exact Fraction); ``seed_paths`` the datasets whose best rows seed the search."""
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


def _int(raw, key, lo, hi, error):
    if isinstance(raw, bool) or not isinstance(raw, int) or not lo <= raw <= hi:
        raise error(f"search.{key}: an integer from {lo} to {hi}, got {raw!r}")
    return raw


def parse_search(raw, error, exact, fields) -> SearchSpec:
    """A ``SearchSpec`` from the TOML table; ``error`` is the spec's error class, ``exact``
    its exact-number parser (value, key) -> Fraction, ``fields`` the geometry fields."""
    if not isinstance(raw, dict):
        raise error("search: expected a table ([search])")
    extra = sorted(set(raw) - _KEYS)
    if extra:
        raise error(f"search.{extra[0]}: unknown key (allowed: {', '.join(sorted(_KEYS))})")
    strategy = raw.get("strategy", "local")
    if strategy not in STRATEGIES:
        raise error(f"search.strategy: one of {', '.join(STRATEGIES)}, got {strategy!r}")
    tiebreak = raw.get("tiebreak", "width+gap")
    if tiebreak not in TIEBREAKS:
        raise error(f"search.tiebreak: one of {', '.join(TIEBREAKS)}, got {tiebreak!r}")
    step = raw.get("step", 0.02)
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not 0 < step <= 1 \
            or not math.isfinite(step):
        raise error(f"search.step: a fraction of each range in ]0, 1], got {step!r}")
    storage = raw.get("storage")
    if storage is not None and (not isinstance(storage, str) or "://" not in storage):
        raise error(f"search.storage: an SQLAlchemy URL such as \"sqlite:///path.db\", "
                    f"got {storage!r}")
    seed_from = raw.get("seed_from", [])
    if isinstance(seed_from, (str, dict)):
        seed_from = [seed_from]
    if not isinstance(seed_from, list):
        raise error("search.seed_from: a dataset path, a geometry table, or a list of them")
    paths, seeds = [], []
    for i, item in enumerate(seed_from):
        key = f"search.seed_from[{i}]"
        if isinstance(item, str) and item:
            paths.append(item)
        elif isinstance(item, dict):
            missing = [f for f in fields if f not in item]
            unknown = sorted(set(item) - set(fields) - {"sigma"})
            if missing or unknown:
                raise error(f"{key}.{(missing or unknown)[0]}: "
                            + ("missing" if missing else "unknown key")
                            + f" (a seed geometry gives {', '.join(fields)})")
            seeds.append({f: exact(item[f], f"{key}.{f}") for f in fields})
        else:
            raise error(f"{key}: a dataset path or a geometry table, got {item!r}")
    return SearchSpec(strategy=strategy,
                      budget=_int(raw.get("budget", 300), "budget", 1, MAX_BUDGET, error),
                      seed=_int(raw.get("seed", 0), "seed", 0, 2 ** 32 - 1, error),
                      tiebreak=tiebreak,
                      startup=_int(raw.get("startup", 20), "startup", 0, MAX_BUDGET, error),
                      seed_paths=tuple(paths), seeds=tuple(seeds),
                      seed_top=_int(raw.get("seed_top", 5), "seed_top", 1, 1000, error),
                      step=float(step),
                      patience=_int(raw.get("patience", 8), "patience", 1, 10_000, error),
                      storage=storage)
