"""What the gradient-steered strategies (``climb``, ``ladder``) share: the DV table of a design
with d rho1 / dp of every DV point, stored in optuna's storage, and an optuna sampler base that
computes those tables outside ask and falls back to ``LocalSampler``.

A design's table (``gradient_table``) is ``{"sigma": s, "points": [[rho1, step, {param: d
rho1/dp} or None], ...]}`` in increasing rho1, ``step`` the change of count there (from the
certified intervals), the gradients from ``cuspcore.family.sensitivities`` (floats, the
implicit function theorem; steering only).  It is computed once per design, in ``after_trial``
(optuna calls it when a trial is told, outside ask, which must stay short), and stored as the
system attributes ``<strategy>:grad`` and ``<strategy>:grad_of`` (the trial whose design it
describes) of the trial being told; either strategy reads the tables of both, so a search that
changes strategy reuses them, and a resumed search or a second process reads them back.
"""
from __future__ import annotations

import math

from optuna.samplers import BaseSampler
from optuna.trial import TrialState

from cuspcore import Geometry, analyze
from cuspcore.family import sensitivities
from .local import LocalSampler
from .objective import FAILED_VALUE, tiebreak as tiebreak_of
from .space import SearchSpace
from .spec import SearchSpec
from .storage import set_system_attr
from ..study.design import exact_str
from ..study.spec import FIELDS

__all__ = ["gradient_table", "TableSampler", "PREFIXES", "FAILURES"]

PREFIXES = ("climb", "ladder")      # the strategies whose tables are shared
FAILURES = (ArithmeticError, RuntimeError, ValueError)   # cuspcore's and numpy's refusals


def gradient_table(values: dict, sigmas, *, value: float | None = None,
                   tiebreak: str = SearchSpec.tiebreak, timeout: float | None = None) -> dict:
    """The DV table of the design ``values`` (field -> exact): its best orientation among
    ``sigmas`` (by the search objective; the first whose objective is ``value``, the trial's, is
    taken without analysing the others) as ``{"sigma": s, "points": [[rho1, step, {param: d
    rho1/dp} or None], ...]}``.  A boundary holding several DV solutions has no gradient
    (None).  ``{"error": message}`` when no orientation could be analysed."""
    best, errors = None, []
    for sigma in sigmas:
        try:
            g = Geometry(*(exact_str(values[f]) for f in FIELDS), sigma=sigma)
            a = analyze(g, workers=1, timeout=timeout, keep_dv=True)
        except FAILURES as exc:
            errors.append(f"sigma {sigma:+d}: {type(exc).__name__}: {exc}")
            continue
        ivs = [{"lo": iv.lo_float, "hi": iv.hi_float, "cusps": iv.cusps} for iv in a.intervals]
        score = a.max_cusps + tiebreak_of(ivs, tiebreak)
        if best is None or score > best[0]:
            best = (score, g, a)
        if value is not None and math.isclose(score, value, rel_tol=0, abs_tol=1e-9):
            break
    if best is None:
        return {"error": "; ".join(errors)}
    _, g, a = best
    try:
        sens = sensitivities(g, a)
    except FAILURES as exc:
        return {"error": f"sensitivities: {type(exc).__name__}: {exc}"}
    per = {}
    for s in sens:
        per.setdefault(s.index, []).append(s.gradient)
    points = []
    for i, b in enumerate(a.dv_points):
        grads = per.get(i, [])
        grad = grads[0] if len(grads) == 1 and None not in grads[0].values() else None
        step = a.intervals[i + 1].cusps - a.intervals[i].cusps
        points.append([b.value, step, None if grad is None else
                       {f: float(grad[f]) for f in FIELDS}])
    return {"sigma": g.sigma, "points": points}


class TableSampler(BaseSampler):
    """Base of the samplers that steer with DV tables: ``LocalSampler``'s proposal as the
    fallback (and for the parameters it does not set), the tables computed in ``after_trial``
    for the designs ``wants_table`` names, the helpers to read the stored state.  A subclass
    sets ``PREFIX`` and implements ``sample_relative``."""

    PREFIX = ""

    def __init__(self, space: SearchSpace, *, step: float = SearchSpec.step,
                 patience: int = SearchSpec.patience, startup: int = SearchSpec.startup,
                 tiebreak: str = SearchSpec.tiebreak, seed: int | None = None):
        self._space, self._tiebreak, self._startup = space, tiebreak, startup
        self._local = LocalSampler(space, step=step, patience=patience, startup=startup,
                                   seed=seed)

    def reseed_rng(self) -> None:
        self._local.reseed_rng()

    def infer_relative_search_space(self, study, trial):
        return self._space.distributions()

    def sample_independent(self, study, trial, param_name, param_distribution):
        return self._local.sample_independent(study, trial, param_name, param_distribution)

    # -- tell: the tables, computed outside ask ---------------------------------------------
    def wants_table(self, trials, done, trial, value: float):
        """The trial whose design needs a table now that ``trial`` (value ``value``) is told,
        or None: by default the best design so far (this trial when it beats it)."""
        ranked = self._local._ranked(done)
        best = ranked[0] if ranked else None
        if best is None or value > best.value:
            return trial
        return best

    def after_trial(self, study, trial, state, values):
        """Compute the table of the design ``wants_table`` names (when none is stored) and
        store it on this trial, still running.  Failures are stored as the table's ``error``;
        nothing here fails the trial."""
        self._local.after_trial(study, trial, state, values)
        if state != TrialState.COMPLETE or not values:
            return
        space = self._space.distributions()
        if not set(space) <= set(trial.params):
            return
        trials = study.get_trials(deepcopy=False)
        done = self._done(trials, space)
        target = self.wants_table(trials, done, trial, values[0])
        if target is None:
            return
        value = values[0] if target.number == trial.number else target.value
        if value is None or value <= FAILED_VALUE or \
                self._table(target, trials + [trial]) is not None:
            return                  # nothing to steer from a failed design; or already known
        params = trial.params if target.number == trial.number else target.params
        table = self.compute_table(self._space.canonical(self._space.values(params)),
                                   value=value)
        set_system_attr(study, trial, f"{self.PREFIX}:grad", table)
        set_system_attr(study, trial, f"{self.PREFIX}:grad_of", target.number)

    def compute_table(self, values: dict, *, value: float) -> dict:
        """The table of the design ``values`` (``gradient_table``; a seam for tests)."""
        return gradient_table(values, self._space.spec.sigmas, value=value,
                              tiebreak=self._tiebreak, timeout=self._space.spec.timeout)

    # -- state, recomputed from the stored trials --------------------------------------------
    def _design(self, params) -> tuple:
        """The design of trial parameters in canonical form (a robot and its mirror are one)."""
        values = self._space.canonical(self._space.values(params))
        return tuple(values[f] for f in FIELDS)

    def _tried(self, trials, trial, search_space, out: dict) -> bool:
        """Whether another trial already has the design ``out``."""
        key = self._design(out)
        return any(self._design(t.params) == key for t in trials
                   if t.number != trial.number and set(search_space) <= set(t.params))

    @staticmethod
    def _done(trials, space):
        return [t for t in trials if t.state == TrialState.COMPLETE and t.value is not None
                and set(space) <= set(t.params)]

    @staticmethod
    def _table(parent, trials) -> dict | None:
        """The stored table of ``parent``'s design (on itself, usually), of either strategy."""
        for t in [parent, *trials]:
            for prefix in PREFIXES:
                if t.system_attrs.get(f"{prefix}:grad_of") == parent.number and \
                        f"{prefix}:grad" in t.system_attrs:
                    return t.system_attrs[f"{prefix}:grad"]
        return None

    def _rounded(self, base: dict, delta: dict, varying) -> dict:
        """``base`` moved by ``delta`` (lengths) on the grid: rounded, clamped to the bounds."""
        out = dict(base)
        for n in varying:
            k0, k1 = self._space.bounds(n)
            out[n] = min(max(int(round(base[n] + delta[n] * self._space.scale)), k0), k1)
        return out

    def _base_params(self, parent) -> dict:
        """The parent's parameters in canonical form (the orientation its table describes)."""
        space = self._space
        return space.params(space.canonical(space.values(parent.params))) or dict(parent.params)
