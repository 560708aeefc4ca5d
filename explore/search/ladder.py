"""The ``ladder`` strategy's step: from max M to M + 2 by a linear program on the whole ladder.

A design's ladder is its DV points v_1 < ... < v_n with their steps s_i (+2 a birth, -2 a
death, 0; docs/design.md section 9): the count on ]v_k, v_{k+1}[ is sum_{i <= k} s_i.  Let
]v_a, v_b[ be an interval of the maximum M (b = a + 1).  M + 2 appears when

* the first birth m above it (m > b) moves below v_b but stays above every point at or below
  v_a: on ]v_m, v_b[ the points below are {1..a} and m, so the count is M + 2
  (``kind = "birth above"``); or
* the last death m below it (m < a) moves above v_a but stays below every point at or above
  v_b: on ]v_a, v_m[ the count is M - s_m = M + 2 (``kind = "death below"``).

Each such ``Target`` is a set of order relations v_lo < v_hi that must hold after the step, and
nothing else must (the order of the points below the region among themselves, or above it,
changes no count there).  To first order v_i(p + dp) = v_i + g_i . dp with the gradients g_i =
d v_i / dp of ``cuspcore.family.sensitivities``; a relation's *margin* is (v_hi - v_lo + (g_hi -
g_lo) . dp) / v_ref (v_ref: the end of the max interval the moving point must pass), so the
margins of a target are affine in dp.  ``ladder_step``:

1. *reaching*: the step in the trust region |dp_i| <= radius_i that maximises the smallest
   margin of all the target's relations (a linear program, HiGHS through scipy).  A positive
   optimum predicts M + 2;
2. *closing*, when it does not: the step that maximises the margin of the crossing relation
   (v_m against the end it must pass) while every other relation, and every relation that
   keeps the count M on the max interval, keeps at least ``1 - KEEP`` of its margin, in the
   same trust region: the gap closes without breaking the rest, and the maximum M stays;
3. ``obstruction``: whether the strict system "every margin > 0" has any solution dp at all,
   to first order.  When it has none, a Farkas (Motzkin) certificate exists: weights l_r >= 0,
   sum 1, with sum_r l_r (g_hi - g_lo) = 0 and sum_r l_r (v_hi - v_lo) <= 0: a combination of
   the relations that no step changes and that is not positive now.  It names the relations
   that cannot hold together near this design (a finding, first order only, not a proof).

Floats steer and nothing else: a step is evaluated as an ordinary certified row.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from optuna.distributions import IntDistribution
from optuna.trial import TrialState

from .gradients import TableSampler
from .space import SearchSpace
from .spec import SearchSpec
from .storage import enqueued_params, set_system_attr

__all__ = ["Relation", "Target", "LadderStep", "Obstruction", "targets", "ladder_step",
           "obstruction", "LadderSampler", "KEEP", "RADIUS", "FAMILIES"]

KEEP = 0.5        # a closing step keeps at least 1 - KEEP of every other relation's margin


@dataclass(frozen=True)
class Relation:
    """v_lo < v_hi must hold after the step (indices into the DV table)."""
    lo: int
    hi: int

    def name(self, v) -> str:
        return f"v{self.lo} < v{self.hi} ({v[self.lo]:.6g} < {v[self.hi]:.6g})"


@dataclass(frozen=True)
class Target:
    """One way to M + 2: the DV point ``moving`` passes ``end`` (an end of the max interval
    ]v_a, v_b[, ``interval`` = a), with the ``relations`` that must then hold; ``crossing`` is
    the relation between the moving point and the end, false now.  ``gap`` is its relative
    distance now (as ``objective.near_miss`` measures it).  ``keep``: what keeps the count M on
    the max interval (every point at or below v_a below every point at or above v_b), which a
    closing step must also keep: the maximum lives there until M + 2 is reached."""
    kind: str
    interval: int
    moving: int
    end: int
    relations: tuple[Relation, ...]
    crossing: Relation
    gap: float
    keep: tuple[Relation, ...] = ()


def targets(points) -> list[Target]:
    """The targets of a DV table ``points`` (``[rho1, step, gradient]`` in increasing rho1, step
    the change of count there), for every max-count interval: the first birth above it and
    the last death below it (when they exist)."""
    v = [float(p[0]) for p in points]
    s = [int(p[1]) for p in points]
    n = len(v)
    counts = [sum(s[:k]) for k in range(n + 1)]       # interval k: ]v[k-1], v[k][
    top = max(counts)
    out = []
    for k, c in enumerate(counts):
        if c != top:
            continue
        a, b = k - 1, k                                # DV points at its ends (-1 / n: none)
        # the count M on the max interval: every point at or below v_a below every point at or
        # above v_b (the pairs; their order among themselves changes no count there)
        keep = tuple(Relation(i, j) for i in range(a + 1) for j in range(b, n))
        births = [j for j in range(b + 1, n) if s[j] > 0] if b < n else []
        if births:
            m = births[0]
            rel = [Relation(i, m) for i in range(a + 1)] + [Relation(m, b)] + \
                [Relation(b, i) for i in range(b + 1, n) if i != m]
            out.append(Target("birth above", a, m, b, tuple(rel), Relation(m, b),
                              (v[m] - v[b]) / v[m], keep))
        deaths = [j for j in range(a) if s[j] < 0] if a >= 0 else []
        if deaths:
            m = deaths[-1]
            rel = [Relation(i, a) for i in range(a) if i != m] + [Relation(a, m)] + \
                [Relation(m, i) for i in range(b, n)]
            out.append(Target("death below", a, m, a, tuple(rel), Relation(a, m),
                              (v[a] - v[m]) / v[a], keep))
    return out


def _affine(points, target: Target, varying, relations=None):
    """(values (R,), gradients (R, k)) of the margins of ``relations`` (default: the target's),
    relative to v_ref."""
    relations = target.relations if relations is None else relations
    v = np.array([float(p[0]) for p in points])
    G = np.array([[float(p[2][name]) for name in varying] for p in points])
    ref = v[target.end]
    a = np.array([(v[r.hi] - v[r.lo]) / ref for r in relations])
    B = np.array([(G[r.hi] - G[r.lo]) / ref for r in relations]).reshape(len(relations), -1)
    return a, B


@dataclass(frozen=True)
class LadderStep:
    """A step ``delta`` (parameter -> change, in lengths) for ``target``: ``mode`` "reach" (the
    smallest margin, ``margin``, is predicted positive: M + 2) or "close" (the crossing's margin
    rises from ``before`` to ``after``, every other relation keeping 1 - KEEP of its margin);
    ``binding`` lists the relations at the optimum's bound (the LP's active constraints)."""
    target: Target
    delta: dict
    mode: str
    margin: float
    before: float
    after: float
    binding: tuple[Relation, ...]


def _linprog(c, A_ub, b_ub, bounds, A_eq=None, b_eq=None):
    from scipy.optimize import linprog
    return linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds,
                   method="highs")


def ladder_step(points, target: Target, varying, radius: dict) -> LadderStep | None:
    """The step of ``target`` in the trust region |dp_i| <= ``radius[i]`` (see the module
    docstring: "reach" when the LP predicts M + 2, else "close"); None when the gradients are
    unknown, no parameter varies, or no step improves the crossing's margin."""
    varying = list(varying)
    if not varying or any(points[i][2] is None for r in target.relations
                          for i in (r.lo, r.hi)):
        return None
    a, B = _affine(points, target, varying)
    k, R = len(varying), len(a)
    box = [(-float(radius[n]), float(radius[n])) for n in varying]
    cross = target.relations.index(target.crossing)
    # 1. reach: max mu, a + B dp >= mu
    res = _linprog(np.r_[np.zeros(k), -1.0], np.c_[-B, np.ones(R)], a, box + [(None, None)])
    if res.status == 0 and -res.fun > 1e-12:
        dp = res.x[:k]
        after = a + B @ dp
        binding = tuple(r for r, m in zip(target.relations, after) if m <= -res.fun + 1e-9)
        return LadderStep(target, dict(zip(varying, dp.tolist())), "reach", float(-res.fun),
                          float(a[cross]), float(after[cross]), binding)
    # 2. close: max margin of the crossing, the others (and the max interval) keep 1 - KEEP
    guarded = list(dict.fromkeys([r for r in target.relations if r != target.crossing]
                                 + list(target.keep)))
    ag, Bg = _affine(points, target, varying, guarded)
    floor = (1 - KEEP) * ag
    res = _linprog(-B[cross], -Bg, ag - floor, box)
    if res.status != 0:
        return None
    dp = res.x
    after = a + B @ dp
    if after[cross] <= a[cross] + 1e-15:
        return None
    kept = ag + Bg @ dp
    binding = tuple(r for r, m, f in zip(guarded, kept, floor) if m <= f + 1e-9)
    return LadderStep(target, dict(zip(varying, dp.tolist())), "close", float(after.min()),
                      float(a[cross]), float(after[cross]), binding)


@dataclass(frozen=True)
class Obstruction:
    """A first-order Farkas certificate for ``target``: weights (relation, l_r > 0) summing to 1
    whose combination of the margins no step changes (sum_r l_r grad = 0) and is ``value`` <= 0
    now."""
    target: Target
    weights: tuple[tuple[Relation, float], ...]
    value: float

    def to_dict(self, points) -> dict:
        v = [float(p[0]) for p in points]
        return {"kind": self.target.kind, "moving": self.target.moving, "end": self.target.end,
                "value": self.value,
                "relations": [{"lo": r.lo, "hi": r.hi, "weight": w, "what": r.name(v)}
                              for r, w in self.weights]}


def obstruction(points, target: Target, varying, *, tol: float = 1e-12) -> Obstruction | None:
    """The Farkas certificate that no step makes every margin of ``target`` positive, to first
    order (module docstring, 3.), or None when some step does (or gradients are unknown)."""
    varying = list(varying)
    if not varying or any(points[i][2] is None for r in target.relations
                          for i in (r.lo, r.hi)):
        return None
    a, B = _affine(points, target, varying)
    R = len(a)
    # min a.l  s.t.  B^T l = 0, sum l = 1, l >= 0: optimum <= 0 iff a + B dp > 0 has no solution
    scale = np.maximum(np.abs(B).max(axis=0), 1e-300)          # columns to comparable sizes
    res = _linprog(a, None, None, [(0, None)] * R,
                   A_eq=np.vstack([(B / scale).T, np.ones(R)]), b_eq=np.r_[np.zeros(B.shape[1]), 1])
    if res.status != 0 or res.fun > tol:
        return None
    weights = tuple((r, float(w)) for r, w in zip(target.relations, res.x) if w > 1e-9)
    return Obstruction(target, weights, float(res.fun))


# -- the sampler -------------------------------------------------------------------------------

RADIUS = 0.002          # the first trust region: each parameter moves at most this share of the
                        # design's size (its largest length)
MAX_RADIUS = 0.05
FAMILIES = 4            # lineages kept alive: the best design of each is a parent in turn
STRETCHES = (1, 2, 3)   # a step that rounds to no move, or to a design already tried, is also
                        # tried stretched to this many grid units along its direction


class LadderSampler(TableSampler):
    """Steps from the best designs towards max + 2 (``ladder_step``), on the exact grid;
    ``LocalSampler``'s proposal when there is none.

    Lineages: a trial belongs to the lineage of its ladder (or local) parent; seeds, random
    and startup trials start their own.  The best design of each of the ``families`` best
    lineages is a parent in turn (the lineage with the fewest ladder trials first), so several
    families stay alive, not only the global best.  Trust region: a parent's children move at
    most ``radius`` x the design's size in each parameter; the radius is the one that found the
    parent (``RADIUS`` for others), doubled (up to ``MAX_RADIUS``) when the parent beat its own
    ladder parent, halved after each ladder child that did not beat it (children still running
    count, so parallel workers try shorter steps); below one grid unit the lineage has stalled.
    State, in the trials' system attributes (recomputed from the storage on every ask):
    ``ladder:parent``, ``ladder:lineage``, ``ladder:radius``, ``ladder:mode`` ("reach" or
    "close"), ``ladder:target`` (the moving DV point, the end it passes, their rho1),
    ``ladder:gap``, ``ladder:predicted`` (the crossing's margin after the step, predicted),
    ``ladder:obstructions`` (the Farkas certificates of the parent's targets, ``Obstruction``),
    or ``ladder:fallback`` (why the trial is local's)."""

    PREFIX = "ladder"

    def __init__(self, space: SearchSpace, *, step: float = SearchSpec.step,
                 patience: int = SearchSpec.patience, startup: int = SearchSpec.startup,
                 tiebreak: str = "gap", families: int = FAMILIES, radius: float = RADIUS,
                 seed: int | None = None):
        super().__init__(space, step=step, patience=patience, startup=startup,
                         tiebreak=tiebreak, seed=seed)
        self._families, self._radius0 = families, radius

    # -- lineages ----------------------------------------------------------------------------
    @staticmethod
    def _lineages(trials) -> dict[int, int]:
        """Trial number -> the number of its lineage's first trial."""
        by_number = {t.number: t for t in trials}
        out: dict[int, int] = {}

        def root(t):
            chain = []
            while t.number not in out:
                chain.append(t)
                a = t.system_attrs
                up = a.get("ladder:parent", a.get("local:parent", a.get("climb:parent")))
                if up is None or up not in by_number or up in (c.number for c in chain):
                    out[t.number] = t.number
                    break
                t = by_number[up]
            top = out[t.number]
            for c in chain:
                out[c.number] = top
            return top
        for t in trials:
            root(t)
        return out

    def alive(self, trials, done) -> list:
        """The best trial of each of the ``families`` best lineages, best first."""
        lineage = self._lineages(trials)
        best: dict[int, object] = {}
        for t in self._local._ranked(done):          # best first: the first seen is the best
            best.setdefault(lineage[t.number], t)
        ranked = sorted(best.values(), key=lambda t: (-t.value, t.number))
        seen, out = set(), []
        for t in ranked:
            key = self._design(t.params)
            if key not in seen:
                seen.add(key)
                out.append(t)
        return out[:self._families]

    def wants_table(self, trials, done, trial, value: float):
        """The told trial when it is now the best of a lineage kept alive."""
        lineage = self._lineages(trials)
        me = lineage.get(trial.number, trial.number)
        mates = [t for t in done if lineage.get(t.number) == me and t.number != trial.number]
        if any(t.value >= value for t in mates):
            return None
        return trial

    def _children(self, parent, trials) -> list:
        return [t for t in trials if t.system_attrs.get("ladder:parent") == parent.number]

    def _parent(self, trials, done):
        """The best of the alive lineage with the fewest ladder trials so far (ties: the better
        one): the lineages are served in turn; a lineage whose trust region has fallen below
        one grid unit (stalled) is served only when every lineage has."""
        alive = self.alive(trials, done)
        if not alive:
            return None
        moving = [t for t in alive if not self._stalled(t, trials)]
        alive = moving or alive
        lineage = self._lineages(trials)
        served: dict[int, int] = {}
        for t in trials:
            if "ladder:parent" in t.system_attrs:
                served[lineage[t.number]] = served.get(lineage[t.number], 0) + 1
        return min(alive, key=lambda t: (served.get(lineage[t.number], 0), -t.value, t.number))

    def _stalled(self, parent, trials) -> bool:
        base = self._base_params(parent)
        size = max(abs(float(v)) for v in self._space.values(base).values())
        return self._radius(parent, trials) * size < 1 / self._space.scale

    def _radius(self, parent, trials) -> float:
        attrs = parent.system_attrs
        radius = attrs.get("ladder:radius", self._radius0)
        grand = attrs.get("ladder:parent")
        if "ladder:radius" in attrs and grand is not None:
            g = {t.number: t for t in trials}.get(grand)
            if g is not None and g.value is not None and parent.value > g.value:
                radius = min(2 * radius, MAX_RADIUS)
        fails = sum(1 for t in self._children(parent, trials)
                    if "ladder:fallback" not in t.system_attrs and "ladder:radius" in t.system_attrs
                    and (t.state == TrialState.RUNNING
                         or (t.state == TrialState.COMPLETE and t.value is not None
                             and t.value <= parent.value)))
        return radius * 0.5 ** fails

    def _candidates(self, base: dict, delta: dict, varying, limit: float):
        """The designs a step ``delta`` proposes, in order: its rounding on the grid, then the
        same direction stretched until its largest coordinate is 1, 2 or 3 grid units (longer
        than the rounding, within ``limit`` units but at least one), so a sub-grid step, or one
        whose rounding was already tried, still moves along its direction; never ``base``
        itself, never twice the same design."""
        seen = {self._design(base)}
        first = self._rounded(base, delta, varying)
        largest = max(abs(delta[n]) for n in varying) * self._space.scale
        reach = max(abs(first[n] - base[n]) for n in varying)
        stretched = [self._rounded(base, {n: k * delta[n] / largest for n in varying}, varying)
                     for k in STRETCHES if largest > 0 and reach < k <= max(1, limit)]
        for out in [first] + stretched:
            key = self._design(out)
            if key not in seen:
                seen.add(key)
                yield out

    # -- ask -----------------------------------------------------------------------------------
    def sample_relative(self, study, trial, search_space):
        if not search_space or enqueued_params(trial) is not None:
            return {}                          # a seed or a re-enqueued trial: not ours
        trials = study.get_trials(deepcopy=False)
        done = self._done(trials, search_space)
        seeded = any("seed" in t.user_attrs for t in done)
        if not done or (len(done) < self._startup and not seeded):
            return self._local.sample_relative(study, trial, search_space)   # uniform
        parent = self._parent(trials, done)
        proposal, why = self._step(study, trial, search_space, parent, trials)
        if proposal is None:
            set_system_attr(study, trial, "ladder:parent", parent.number)
            set_system_attr(study, trial, "ladder:fallback", why)
            return self._local.sample_around(study, trial, search_space, parent)
        return proposal

    def _step(self, study, trial, search_space, parent, trials):
        """The ladder proposal from ``parent`` (recording its system attributes), or None and
        why not."""
        table = self._table(parent, trials)
        if table is None:
            return None, "no gradient table yet"
        if "error" in table:
            return None, f"no gradient table: {table['error']}"
        points = table["points"]
        varying = [n for n in search_space if isinstance(search_space[n], IntDistribution)]
        base = self._base_params(parent)
        size = max(abs(float(v)) for v in self._space.values(base).values())
        radius = self._radius(parent, trials)
        unit = 1 / self._space.scale
        if radius * size < unit:
            return None, (f"trust region {radius:g} below one grid unit: the lineage of trial "
                          f"{parent.number} stalled")
        found = targets(points)
        if not found:
            return None, "no target: no birth above or death below a max-count interval"
        obstructions = [o.to_dict(points) for o in (obstruction(points, t, varying)
                                                   for t in found) if o is not None]
        set_system_attr(study, trial, "ladder:obstructions", obstructions)
        steps = [s for s in (ladder_step(points, t, varying, {n: radius * size for n in varying})
                             for t in found) if s is not None]
        if not steps:
            return None, ("every target is obstructed at first order" if len(obstructions)
                          == len(found) else "no step improves any target")
        refused = {"undoes its progress": 0, "would swap a guarded pair": 0,
                   "already tried": 0}
        for step, out in ((s, o) for s in sorted(steps, key=_preference)
                          for o in self._candidates(base, s.delta, varying,
                                                    radius * size / unit)):
            moved = {n: (out[n] - base[n]) / self._space.scale for n in varying}
            predicted = _margins(points, step.target, moved)
            if predicted[step.target.relations.index(step.target.crossing)] <= step.before:
                refused["undoes its progress"] += 1     # rounding undid the crossing's gain
                continue
            if step.mode == "close" and _broken(points, step.target, moved):
                refused["would swap a guarded pair"] += 1
                continue
            if self._tried(trials, trial, search_space, out):
                refused["already tried"] += 1
                continue
            v = [float(p[0]) for p in points]
            lineage = self._lineages(trials).get(parent.number, parent.number)
            for name, value in (
                    ("ladder:parent", parent.number), ("ladder:lineage", lineage),
                    ("ladder:radius", radius), ("ladder:sigma", table["sigma"]),
                    ("ladder:mode", step.mode),
                    ("ladder:target", {"kind": step.target.kind, "moving": step.target.moving,
                                       "end": step.target.end,
                                       "rho1": [v[step.target.moving], v[step.target.end]]}),
                    ("ladder:gap", step.target.gap),
                    ("ladder:predicted", float(predicted[
                        step.target.relations.index(step.target.crossing)]))):
                set_system_attr(study, trial, name, value)
            return out, ""
        said = ", ".join(f"{n} {why}" for why, n in refused.items() if n)
        return None, "every step rounds to no move" + (f" or is refused ({said})" if said else "")


def _preference(step: LadderStep):
    """Reaching steps first (largest margin), then closing ones (largest rise of the crossing
    relative to its gap)."""
    if step.mode == "reach":
        return (0, -step.margin)
    return (1, -(step.after - step.before) / max(abs(step.before), 1e-300))


def _broken(points, target: Target, delta: dict) -> bool:
    """Whether the step ``delta`` puts a relation that holds now, or one that keeps the max
    interval, out of order (to first order)."""
    guarded = list(dict.fromkeys([r for r in target.relations if r != target.crossing]
                                 + list(target.keep)))
    names = list(delta)
    a, B = _affine(points, target, names, guarded)
    after = a + B @ np.array([delta[n] for n in names])
    return bool(np.any((a > 0) & (after <= 0)))


def _margins(points, target: Target, delta: dict) -> np.ndarray:
    """The target's margins after the step ``delta`` (parameter -> change), to first order."""
    names = list(delta)
    a, B = _affine(points, target, names)
    return a + B @ np.array([delta[n] for n in names])
