"""Search strategies: optuna samplers over the exact decimal grid of a study.

``tpe``, ``cmaes`` and ``random`` are optuna's own samplers (CMA-ES through the ``cmaes``
package); ``local`` is ``explore.search.local.LocalSampler``, a refinement around the best
designs found so far; ``climb`` is ``explore.search.climb.ClimbSampler``, which steers the best design's near miss
shut with the DV points' gradients and falls back to ``LocalSampler`` when it cannot;
``ladder`` is ``explore.search.ladder.LadderSampler``, which steers several lineages towards
max + 2 by a linear program on the whole ladder.
Every strategy keeps its state in the storage (optuna's trials and their system attributes),
so a killed search resumes where it was, and several processes can share one search.
"""
from __future__ import annotations

import optuna
from optuna.samplers import BaseSampler, RandomSampler

from .climb import ClimbSampler
from .ladder import LadderSampler
from .local import LocalSampler
from .space import SearchSpace
from .spec import SearchSpec

__all__ = ["LocalSampler", "ClimbSampler", "LadderSampler", "make_sampler"]


def make_sampler(search: SearchSpec, space: SearchSpace, seed: int) -> BaseSampler:
    """The optuna sampler of the search's strategy (see the module docstring), seeded."""
    s = search
    if s.strategy == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=s.startup,
                                          multivariate=True, constant_liar=True)
    if s.strategy == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=s.startup)
    if s.strategy == "random":
        return RandomSampler(seed=seed)
    if s.strategy == "local":
        return LocalSampler(space, step=s.step, patience=s.patience, startup=s.startup, seed=seed)
    if s.strategy == "climb":
        return ClimbSampler(space, step=s.step, patience=s.patience, startup=s.startup,
                            tiebreak=s.tiebreak, seed=seed)
    if s.strategy == "ladder":
        return LadderSampler(space, step=s.step, patience=s.patience, startup=s.startup,
                             tiebreak=s.tiebreak, seed=seed)
    raise ValueError(f"strategy: unknown {s.strategy!r}")
