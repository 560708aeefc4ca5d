"""The ``climb`` strategy: steer the best design's near miss shut with the DV points' gradients.

A design's near miss (``explore.search.objective.near_miss``) is a pair of DV points: the lower
end ``lo`` of a max-count interval and the last death below it (or the upper end ``hi`` and the
first birth above it); if that death moved right past ``lo`` (or that birth left past ``hi``),
max + 2 cusps would appear.  ``cuspcore.family.sensitivities`` gives d rho1*/dp of every DV
point (implicit function theorem, floats), so the relative gap of that pair has a gradient in
the design parameters, and ``climb_step`` moves the range parameters along it:

* the full step is the shortest one whose linear prediction moves the moving DV point to the
  middle of the max-count interval (max + 2 on its side of the interval; at most as far past
  the interval's end as it is from it now);
* it keeps the ladder's structure (a Newton step on the gap alone breaks the maximum first,
  docs/design.md section 8): no other consecutive pair of DV points (the moving point taken out,
  its neighbour on the far side kept) may shrink by more than ``margin`` of its relative size
  in the linear prediction, the max-count interval included.  The moving point may cross the
  points between it and the interval (those crossings only raise counts).  A pair that would
  shrink too much is held fixed (its relative gap's gradient is added to the equations, up to
  one fewer than the parameters), whichever set of held pairs lets the longest step through;
  what is still too long is shortened;
* the step taken is ``fraction`` of that (1: as far as the guards allow).

Relative gaps (1 - v_a / v_b) throughout: they do not change when the design is scaled, so
their gradients are orthogonal to the design and so is the step when all six parameters vary.

``ClimbSampler`` proposes from the best completed trial (as ``LocalSampler`` ranks), rounding
the step to the grid; a step below one grid unit is stretched along its direction until its
largest coordinate is one unit, and taken only if the linear prediction still keeps the order
of every guarded pair (``predicted_swaps``); the rounded step must still close the gap.  The
gradient table of a design is computed once, when the trial that holds it is told
(``after_trial``: outside optuna's ask, which must stay short), and stored as its system
attribute ``climb:grad`` (with ``climb:grad_of``, the trial whose design it describes; a
resumed search whose best was told by another strategy gets it on the next trial told).  The
fraction starts at 0.5, doubles (up to 1) when the parent beat its own climb parent and halves
after each of its climb children that did not beat it (children still running count as
failures, so parallel workers try shorter steps instead of the same one); it is recomputed from
the trials' ``climb:parent`` and ``climb:fraction``.  When the best design has no near miss, no
gradient (yet, or a DV point whose local system is not regular), a fraction below
``MIN_FRACTION``, or a rounded step that fails those checks or was already tried, the trial is
``LocalSampler``'s proposal, with the reason in ``climb:fallback``.  Floats steer and nothing
else: every proposal is an ordinary trial, whose rows are certified by the normal evaluation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from optuna.distributions import IntDistribution
from optuna.trial import TrialState

from .gradients import TableSampler, gradient_table  # noqa: F401  (gradient_table: re-exported)
from .space import SearchSpace
from .spec import SearchSpec
from .storage import enqueued_params, set_system_attr

__all__ = ["ClimbSampler", "Step", "climb_step", "near_miss_pair", "predicted_swaps",
           "gradient_table", "FRACTION", "MIN_FRACTION", "MARGIN"]

FRACTION = 0.5          # the first fraction of the gap a step aims to close
MIN_FRACTION = 1 / 32   # below this, climb gives the parent up to the local strategy
MARGIN = 0.5            # a guarded pair of DV points may shrink by at most this much of its size


# -- the pure step -----------------------------------------------------------------------------

def near_miss_pair(points) -> tuple[int, int, int | None, float] | None:
    """The near miss of a DV table ``points`` (``[rho1, step, gradient]`` in increasing rho1,
    step the change of count there): ``(moving, end, other, gap)`` with ``moving`` the death
    below (or birth above) the max-count interval, ``end`` the interval's end it must pass,
    ``other`` its other end (None: +infinity) and ``gap`` the relative distance, as
    ``objective.near_miss`` defines it; None when there is no such pair."""
    v = [float(p[0]) for p in points]
    s = [int(p[1]) for p in points]
    counts = [sum(s[:k]) for k in range(len(s) + 1)]     # interval k lies in ]v[k-1], v[k][
    top, best = max(counts), None
    for k, c in enumerate(counts):
        if c != top:
            continue
        lo, hi = k - 1, (k if k < len(v) else None)
        options = []
        deaths = [j for j in range(lo) if s[j] < 0] if lo >= 0 else []
        if deaths:
            j = deaths[-1]
            options.append((j, lo, hi, (v[lo] - v[j]) / v[lo]))
        births = [j for j in range(k + 1, len(v)) if s[j] > 0] if hi is not None else []
        if births:
            j = births[0]
            options.append((j, hi, lo if lo >= 0 else None, (v[j] - v[hi]) / v[j]))
        for opt in options:
            if best is None or opt[3] < best[3]:
                best = opt
    return best


@dataclass(frozen=True)
class Step:
    """A climb step: ``delta`` (parameter -> change, in lengths) and what it predicts: the
    near-miss pair (indices in the table), its relative ``gap``, the ``aim`` (the decrease of the
    gap of the full step) and ``closure`` (the decrease predicted for ``delta``), ``held`` (the
    guarded pairs kept fixed) and ``shortened`` (the factor the guards imposed on the full step,
    1 when none; ``fraction`` is applied after it)."""
    delta: dict
    moving: int
    end: int
    gap: float
    aim: float
    closure: float
    held: tuple
    shortened: float
    gradient: dict          # d gap / dp of the relative gap, for the varying parameters


def _gap_gradient(v, G, moving: int, end: int) -> np.ndarray:
    """Gradient of the relative gap (1 - v_small / v_large) of the pair, rows of G the DV
    points' gradients.  Homogeneous of degree 0 in the design, so orthogonal to scaling."""
    small, large = (moving, end) if v[moving] < v[end] else (end, moving)
    return (v[small] * G[large] - v[large] * G[small]) / v[large] ** 2


def _guards(n: int, moving: int, end: int) -> list[tuple[int, int]]:
    """The pairs whose order the step keeps: consecutive pairs once the moving point is taken
    out, and the moving point with its neighbour on the far side from the interval."""
    rest = [i for i in range(n) if i != moving]
    pairs = list(zip(rest, rest[1:]))
    outer = moving - 1 if moving < end else moving + 1
    if 0 <= outer < n:
        pairs.append((min(moving, outer), max(moving, outer)))
    return sorted(pairs)


def climb_step(points, varying, fraction: float, *, margin: float = MARGIN) -> Step | None:
    """The climb step of a DV table (see the module docstring); a pure function.

    ``points``: ``[rho1, step, gradient]`` per DV point in increasing rho1, ``gradient`` a dict
    parameter -> d rho1/dp (None when unknown).  ``varying``: the parameters that may move.
    None when there is no near miss, a gradient is unknown, or the gap does not depend on the
    varying parameters."""
    pair = near_miss_pair(points)
    varying = list(varying)
    if pair is None or not varying or any(p[2] is None for p in points):
        return None
    moving, end, other, gap = pair
    v = np.array([float(p[0]) for p in points])
    G = np.array([[float(p[2][name]) for name in varying] for p in points])
    a0 = _gap_gradient(v, G, moving, end)
    if not np.any(a0):
        return None
    # aim: the moving point to the middle of the max-count interval (at most as far past its
    # end as it is from it now)
    half = gap if other is None else min(float(abs(v[other] - v[end]) / (2 * v[end])), gap)
    aim = gap + half
    guards = _guards(len(v), moving, end)
    # relative gaps 1 - v_a / v_b, like the near miss: scaling the design changes none of them
    normals = {(a, b): _gap_gradient(v, G, a, b) for a, b in guards}
    room = {(a, b): margin * (v[b] - v[a]) / v[b] for a, b in guards}

    def solve(held):
        A = np.array([a0] + [normals[h] for h in held])
        rhs = np.array([-aim] + [0.0] * len(held))
        d = np.linalg.lstsq(A, rhs, rcond=None)[0]
        if abs(a0 @ d + aim) > 1e-6 * aim:        # cannot both close the gap and hold the pairs
            return None
        t, worst = 1.0, None
        for h in guards:
            change = normals[h] @ d
            if change < 0 and -change * t > room[h]:
                t, worst = room[h] / -change, h
        return d, t, worst

    best, held = None, []
    while True:
        found = solve(held)
        if found is None:
            break
        d, t, worst = found
        if best is None or t > best[1] * (1 + 1e-12):
            best = (d, t, tuple(held))
        if worst is None or len(held) + 2 > len(varying):
            break
        held.append(worst)
    d, t, kept = best
    d = fraction * t * d
    return Step(dict(zip(varying, d.tolist())), moving, end, float(gap), float(aim),
                float(-(a0 @ d)), kept, float(t), dict(zip(varying, a0.tolist())))


def predicted_swaps(points, delta: dict, moving: int, end: int) -> list[tuple[int, int]]:
    """The guarded pairs of ``climb_step`` (for this near-miss pair) whose linear prediction
    after the step ``delta`` (parameter -> change) is out of order: what a rounded step must
    not do."""
    v = [float(p[0]) + sum(float(p[2][n]) * d for n, d in delta.items()) for p in points]
    return [(a, b) for a, b in _guards(len(v), moving, end) if v[a] >= v[b]]


# -- the sampler -------------------------------------------------------------------------------

class ClimbSampler(TableSampler):
    """Steps from the best design that close its near miss (see the module docstring), on the
    exact grid; ``LocalSampler``'s proposal when there is no such step."""

    PREFIX = "climb"

    def __init__(self, space: SearchSpace, *, step: float = SearchSpec.step,
                 patience: int = SearchSpec.patience, startup: int = SearchSpec.startup,
                 tiebreak: str = SearchSpec.tiebreak, margin: float = MARGIN,
                 seed: int | None = None):
        super().__init__(space, step=step, patience=patience, startup=startup,
                         tiebreak=tiebreak, seed=seed)
        self._margin = margin

    # -- ask -----------------------------------------------------------------------------
    def sample_relative(self, study, trial, search_space):
        if not search_space or enqueued_params(trial) is not None:
            return {}                          # a seed or a re-enqueued trial: not ours
        trials = study.get_trials(deepcopy=False)
        done = self._done(trials, search_space)
        seeded = any("seed" in t.user_attrs for t in done)
        if not done or (len(done) < self._startup and not seeded):
            return self._local.sample_relative(study, trial, search_space)   # uniform
        parent = self._local._ranked(done)[0]
        proposal, why = self._climb(study, trial, search_space, parent, trials)
        if proposal is None:
            set_system_attr(study, trial, "climb:parent", parent.number)
            set_system_attr(study, trial, "climb:fallback", why)
            return self._local.sample_relative(study, trial, search_space)
        return proposal

    def _climb(self, study, trial, search_space, parent, trials):
        """The climb proposal from ``parent`` (recording its system attributes), or None and
        why not."""
        table = self._table(parent, trials)
        if table is None:
            return None, "no gradient table yet"
        if "error" in table:
            return None, f"no gradient table: {table['error']}"
        fraction = self._fraction(parent, trials)
        if fraction < MIN_FRACTION:
            return None, f"fraction {fraction:g} below {MIN_FRACTION:g}: the climb stalled"
        varying = [n for n in search_space if isinstance(search_space[n], IntDistribution)]
        step = climb_step(table["points"], varying, fraction, margin=self._margin)
        if step is None:
            return None, ("no near miss" if near_miss_pair(table["points"]) is None
                          else "no gradient for the near miss and its guards")
        space = self._space
        base = self._base_params(parent)
        stretch = 1.0
        out = self._rounded(base, step.delta, varying)
        if out == base:
            # below one grid unit: the same direction, its largest coordinate one unit long
            stretch = 1 / (max(abs(step.delta[n]) for n in varying) * space.scale)
            out = self._rounded(base, {n: stretch * step.delta[n] for n in varying}, varying)
            if out == base:
                return None, "the step rounds to zero grid units"
        moved = {n: (out[n] - base[n]) / space.scale for n in varying}
        closure = -sum(step.gradient[n] * moved[n] for n in varying)
        if closure <= 0:
            return None, "the rounded step does not close the gap"
        swapped = predicted_swaps(table["points"], moved, step.moving, step.end) \
            if stretch > 1 else []        # the guard never saw a step that long
        if swapped:
            return None, (f"the step rounds to zero grid units, and one unit would swap the DV "
                          f"points {swapped[0][0]} and {swapped[0][1]}")
        if self._tried(trials, trial, search_space, out):
            return None, "the step was already tried"
        v = table["points"]
        for name, value in (("climb:parent", parent.number), ("climb:fraction", fraction),
                            ("climb:sigma", table["sigma"]),
                            ("climb:target", [v[step.moving][0], v[step.end][0]]),
                            ("climb:gap", step.gap), ("climb:predicted", step.gap - closure),
                            ("climb:shortened", step.shortened),
                            ("climb:stretched", float(stretch)),
                            ("climb:held", [[int(a), int(b)] for a, b in step.held])):
            set_system_attr(study, trial, name, value)
        return out, ""

    # -- state, recomputed from the stored trials --------------------------------------------
    @staticmethod
    def _fraction(parent, trials) -> float:
        """The fraction of the gap the next child of ``parent`` aims to close: ``FRACTION``,
        or the one that found ``parent``, doubled (up to 1) when it beat its own climb parent;
        halved for each climb child of ``parent`` that did not beat it (or still runs)."""
        attrs = parent.system_attrs
        fraction = attrs.get("climb:fraction", FRACTION)
        grand = attrs.get("climb:parent")
        if "climb:fraction" in attrs and grand is not None:
            by_number = {t.number: t for t in trials}
            g = by_number.get(grand)
            if g is not None and g.value is not None and parent.value > g.value:
                fraction = min(2 * fraction, 1.0)
        fails = sum(1 for t in trials
                    if t.system_attrs.get("climb:parent") == parent.number
                    and "climb:fallback" not in t.system_attrs
                    and "climb:fraction" in t.system_attrs
                    and (t.state == TrialState.RUNNING
                         or (t.state == TrialState.COMPLETE and t.value is not None
                             and t.value <= parent.value)))
        return fraction * 0.5 ** fails
