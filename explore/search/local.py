"""``LocalSampler``: the ``local`` strategy, a refinement around the best designs found so far
(``explore.search.strategies`` makes every strategy's sampler)."""
from __future__ import annotations

import math

import numpy as np
from optuna.distributions import CategoricalDistribution
from optuna.samplers import BaseSampler, RandomSampler
from optuna.trial import TrialState

from .space import SearchSpace
from .spec import SearchSpec
from .storage import set_system_attr
from ..study.spec import FIELDS

__all__ = ["LocalSampler"]


class LocalSampler(BaseSampler):
    """Shrinking Gaussian steps around the best designs found so far, on the exact grid.

    A new trial perturbs a parent: the best design so far, or (one time in four, and when the
    best one has stalled at the finest step) another of the ``top`` best.  The step is a
    fraction of each range: ``step`` for children of a seed or of a random trial, else the step
    that found the parent, doubled when the parent beat its own parent; it halves after every
    ``patience`` children of the parent that did not beat it, down to one grid unit.  Each
    coordinate is rounded to a multiple of the step's own decade of grid units, so large steps propose short decimals
    (cheap to analyse) and the finest grid is used only where coarse steps stall.  When all six
    parameters vary, the step is taken orthogonal to the design itself: scaling every length
    changes no count, so no evaluation is spent along that direction.

    State: the parent and step of each trial are its system attributes ``local:parent``,
    ``local:scale`` (and ``local:step`` in grid units); the current step of a parent is
    recomputed from the stored trials, so the
    sampler resumes and cooperates across processes without state of its own.  Before
    ``startup`` trials (or while nothing is completed) it samples uniformly, unless the study
    was seeded (enqueued trials marked with the user attribute ``seed``)."""

    def __init__(self, space: SearchSpace, *, step: float = SearchSpec.step,
                 patience: int = SearchSpec.patience, startup: int = SearchSpec.startup,
                 top: int = 5, seed: int | None = None):
        self._space, self._step, self._patience = space, step, patience
        self._startup, self._top = startup, top
        self._rng = np.random.default_rng(seed)
        self._random = RandomSampler(seed=seed)

    def reseed_rng(self) -> None:
        self._rng = np.random.default_rng()
        self._random.reseed_rng()

    def infer_relative_search_space(self, study, trial):
        return self._space.distributions()

    def sample_independent(self, study, trial, param_name, param_distribution):
        return self._random.sample_independent(study, trial, param_name, param_distribution)

    def sample_relative(self, study, trial, search_space):
        if not search_space:
            return {}
        done = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                if t.value is not None and set(search_space) <= set(t.params)]
        seeded = any("seed" in t.user_attrs for t in done)
        if not done or (len(done) < self._startup and not seeded):
            return {}
        parent, stalled = self._parent(done)
        if stalled:
            # stuck at the finest step: climb from another of the best designs for a while
            others = self._ranked(done)[1:self._top]
            if others:
                parent = others[int(self._rng.integers(len(others)))]
        return self.sample_around(study, trial, search_space, parent, done)

    def sample_around(self, study, trial, search_space, parent, done=None) -> dict:
        """A perturbation of ``parent``'s design not tried before (50 attempts, widening),
        recorded as its child: the step the strategies that fall back on this one use, so a
        lineage's fallback stays in its lineage."""
        if done is None:
            done = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                    if t.value is not None and set(search_space) <= set(t.params)]
        scale = self._scale(parent, done)
        units = self._units(search_space, scale)
        tried = {self._key(t.params) for t in study.get_trials(deepcopy=False)
                 if set(search_space) <= set(t.params)}
        params = None
        for attempt in range(50):
            params = self._perturb(search_space, parent.params, units, 1 + attempt / 10)
            if self._key(params) not in tried:
                break
        set_system_attr(study, trial, "local:parent", parent.number)
        set_system_attr(study, trial, "local:scale", scale)
        set_system_attr(study, trial, "local:step", float(np.mean(list(units.values()) or [0])))
        return params

    # -- state, recomputed from the stored trials --------------------------------------
    @staticmethod
    def _key(params) -> tuple:
        return tuple(sorted((k, str(v)) for k, v in params.items()))

    def _ranked(self, done):
        """Distinct designs, best first (earliest trial of each design, ties by number)."""
        best = {}
        for t in sorted(done, key=lambda t: (-t.value, t.number)):
            best.setdefault(self._key(t.params), t)
        return list(best.values())

    def _fails(self, parent, done) -> int:
        """Children of ``parent`` that did not beat it (rejected proposals included)."""
        return sum(1 for t in done if t.system_attrs.get("local:parent") == parent.number
                   and t.value <= parent.value)

    def _base(self, parent, done) -> float:
        """The step (a fraction of each range) the children of ``parent`` start from: the step
        that found it, doubled when it beat its own parent (a success widens the search, as in
        the 1/5th rule of evolution strategies); ``step`` for seeds and random trials."""
        scale = parent.system_attrs.get("local:scale", self._step)
        grand = parent.system_attrs.get("local:parent")
        if grand is not None:
            by_number = {t.number: t for t in done}
            if grand in by_number and parent.value > by_number[grand].value:
                scale = min(2 * scale, 0.25)
        return scale

    def _scale(self, parent, done) -> float:
        """The current step of children of ``parent``: its base, halved every ``patience``
        children that did not beat it."""
        return self._base(parent, done) * 0.5 ** (self._fails(parent, done) // self._patience)

    def _parent(self, done):
        ranked = self._ranked(done)
        best = ranked[0]
        halvings = math.ceil(math.log2(max(self._base(best, done) * self._widest(), 1)))
        stalled = self._fails(best, done) >= self._patience * (halvings + 3)
        if not stalled and len(ranked) > 1 and self._rng.random() < 0.25:
            return ranked[int(self._rng.integers(1, min(self._top, len(ranked))))], False
        return best, stalled

    def _widest(self) -> int:
        return max((k1 - k0 for k0, k1 in (self._space.bounds(p.name)
                                           for p in self._space.spec.varying
                                           if p.kind == "range")), default=1)

    def _units(self, space, scale: float) -> dict[str, float]:
        """The step of each range parameter in grid units (at least one unit)."""
        out = {}
        for name in space:
            if self._space.spec.params[name].kind == "range":
                k0, k1 = self._space.bounds(name)
                out[name] = max(1.0, scale * (k1 - k0))
        return out

    # -- proposals ---------------------------------------------------------------------
    def _perturb(self, space, base: dict, units: dict[str, float], widen: float) -> dict:
        ranges = [n for n in space if n in units]
        delta = {n: self._rng.normal() * units[n] * widen for n in ranges}
        if len(ranges) == len(FIELDS):
            # remove the component along the design (a pure scaling changes no count)
            v = np.array([float(base[n]) for n in ranges])
            d = np.array([delta[n] for n in ranges])
            d -= (d @ v) / (v @ v) * v
            delta = dict(zip(ranges, d))
        out = dict(base)
        for n in ranges:
            k0, k1 = self._space.bounds(n)
            res = 10 ** int(math.floor(math.log10(max(units[n] * widen, 1.0))))
            out[n] = min(max(int(round((base[n] + delta[n]) / res)) * res, k0), k1)
        cats = [n for n in space if isinstance(space[n], CategoricalDistribution)]
        for n in cats:
            if self._rng.random() < 1 / (len(space) + 1):
                choices = space[n].choices
                out[n] = choices[int(self._rng.integers(len(choices)))]
        if out == base:                      # nothing moved: move one coordinate by one unit
            n = ranges[int(self._rng.integers(len(ranges)))] if ranges else None
            if n is not None:
                k0, k1 = self._space.bounds(n)
                out[n] = min(max(base[n] + int(self._rng.choice([-1, 1])), k0), k1)
        return out
