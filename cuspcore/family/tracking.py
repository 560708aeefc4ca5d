"""Float tracking of the DV points along a segment of designs: a predictor-corrector
continuation in t of every real DV point, with step control, recording the guesses of events
(swaps: two tracked rho1 cross; folds: a tracked point cannot be continued).  Floats, steering
only: ``cuspcore.family.events`` certifies what is claimed."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import TimeLimit
from .local import chord, polish, scaled_det_sign
from .system import SegmentSystem

__all__ = ["TrackedPoint", "EventGuess", "Tracking", "track", "pair_folds", "swap_guess",
           "time_left"]

STALL_T, STALL_ATTEMPTS = 1e-6, 300
COLLAPSE = 1e-7         # two tracked points closer than this (relative) have collapsed


@dataclass
class TrackedPoint:
    """One DV point followed in t: its minor k, the accepted (t, Z) states, and why it stopped
    (None: reached the end)."""
    label: int
    k: int
    ts: list = field(default_factory=list)
    zs: list = field(default_factory=list)
    dets: list = field(default_factory=list)
    jac: object = None          # the float Jacobian (6 x 7) at the last state
    stopped: str | None = None

    @property
    def rho(self) -> np.ndarray:
        return np.array([np.hypot(z[0], z[1]) for z in self.zs])

    def state_at(self, t: float):
        """Linear interpolation of Z between the two accepted states around t."""
        ts = self.ts
        i = int(np.searchsorted(ts, t))
        if i <= 0:
            return self.zs[0]
        if i >= len(ts):
            return self.zs[-1]
        a = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
        return (1 - a) * self.zs[i - 1] + a * self.zs[i]


@dataclass
class EventGuess:
    """An event guessed by the tracking (floats): kind, the labels of the points, t ~ t0, a
    starting point u0 for the certificate's Newton, the minors."""
    kind: str
    labels: tuple
    t: float
    u0: object
    minors: tuple


@dataclass
class Tracking:
    points: list
    candidates: list
    steps: int
    seconds: float


def _closest_pair(points) -> list:
    X = np.array([p.zs[-1][:4] for p in points])
    d = np.linalg.norm(X[:, None, :] - X[None, :, :], axis=2)
    d[np.diag_indices(len(X))] = np.inf
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    return [points[i], points[j]]


def _pairwise_min_distance(Z) -> float:
    X = np.array([z[:4] for z in Z])
    if len(X) < 2:
        return np.inf
    d = np.linalg.norm(X[:, None, :] - X[None, :, :], axis=2)
    d[np.diag_indices(len(X))] = np.inf
    return float(d.min())


def time_left(deadline: float | None) -> float | None:
    """Seconds until ``deadline`` (``time.monotonic``), None without one; ``TimeLimit`` when it
    has passed."""
    if deadline is None:
        return None
    left = deadline - time.monotonic()
    if left <= 0:
        raise TimeLimit("the family exceeded its time limit (in the tracking)")
    return left


def track(seg: SegmentSystem, starts, t0: float = 0.0, t1: float = 1.0, *,
          hmax: float = 1 / 32, hmin: float = 1e-9, max_steps: int = 5000,
          deadline: float | None = None) -> Tracking:
    """Continue every start (k, Z at t0) from t0 to t1 (either direction) with one common step:
    Euler predictor along the tangent, Newton corrector, the step halved when a corrector fails,
    corrects the predictor by more than a fifth of the distance between two tracked points
    (a jump to another path) or det G_Z changes sign, and lengthened after easy steps (the
    corrector's residuals in long double).  A point whose step falls below ``hmin`` stops
    there (a fold candidate); after ``max_steps`` attempted steps every point stops
    ("max_steps"), and so it does when t has advanced by less than ``STALL_T`` in
    ``STALL_ATTEMPTS`` attempts ("stalled": points collapsing, as towards a degenerate design).
    Swap candidates: pairs whose rho1 order changes over an accepted step.  Floats: steering
    only, no guarantee."""
    t_start = time.perf_counter()
    pts = []
    for n, (k, z) in enumerate(starts):
        _, J = seg.floats(k)([*z, t0])
        pts.append(TrackedPoint(n, k, [t0], [np.array(z)], [scaled_det_sign(J[:, :6])], J))
    cands = []
    direction = 1.0 if t1 >= t0 else -1.0
    t, h, steps = t0, hmax / 4, 0
    attempts = 0
    mark = (t0, 0)          # (t, attempts) when t last advanced by STALL_T
    while direction * (t1 - t) > 1e-15:
        time_left(deadline)
        attempts += 1
        if abs(t - mark[0]) > STALL_T:
            mark = (t, attempts)
        stalled = attempts - mark[1] > STALL_ATTEMPTS
        if attempts > max_steps or stalled:
            # crawling (e.g. towards a degenerate design, where DV points collapse): stop
            for p in pts:
                if p.stopped is None:
                    p.stopped = "stalled" if stalled else "max_steps"
            break
        h = min(h, abs(t1 - t))
        tn = t + direction * h
        alive = [p for p in pts if p.stopped is None]
        if not alive:
            break
        gap = _pairwise_min_distance([p.zs[-1] for p in alive])
        scale = 1 + max(float(np.max(np.abs(p.zs[-1][:4]))) for p in alive)
        if gap < COLLAPSE * scale:
            # two points on top of each other (a fold is reached by the step control first;
            # this is DV points collapsing, e.g. towards a degenerate design): both stop
            for p in _closest_pair(alive):
                p.stopped = "collapse"
                cands.append(EventGuess("fold", (p.label,), t, np.array([*p.zs[-1], t]),
                                        (p.k,)))
            continue
        new, worst, failed = {}, 0, []
        for p in alive:
            fs = seg.floats(p.k)
            z, A = p.zs[-1], p.jac[:, :6]
            try:
                zp = z + (tn - t) * -np.linalg.solve(A, p.jac[:, 6])
            except np.linalg.LinAlgError:
                failed.append(p)
                continue
            res = chord(fs, A, zp, tn)
            if res is None or np.linalg.norm(res[0][:4] - zp[:4]) > 0.2 * gap:
                failed.append(p)
                continue
            zn, its = res
            _, Jn = fs([*zn, tn])
            det = scaled_det_sign(Jn[:, :6])
            if np.sign(det) != np.sign(p.dets[-1]):
                failed.append(p)
                continue
            new[p.label] = (zn, det, Jn)
            worst = max(worst, its)
        if failed:
            if h / 2 < hmin:
                for p in failed:
                    p.stopped = "fold"
                    cands.append(EventGuess("fold", (p.label,), t, np.array([*p.zs[-1], t]),
                                            (p.k,)))
                continue
            h /= 2
            continue
        if _pairwise_min_distance([v[0] for v in new.values()]) < 1e-3 * gap:
            h /= 2       # two tracked points are collapsing onto each other: a jump
            if h < hmin:
                break
            continue
        old_rho = {p.label: float(np.hypot(*p.zs[-1][:2])) for p in alive}
        for p in alive:
            z, det, p.jac = new[p.label]
            p.ts.append(tn)
            p.zs.append(z)
            p.dets.append(det)
        new_rho = {p.label: float(np.hypot(*p.zs[-1][:2])) for p in alive}
        labels = sorted(old_rho)
        for a in range(len(labels)):
            for b in range(a + 1, len(labels)):
                i, j = labels[a], labels[b]
                if (old_rho[i] - old_rho[j]) * (new_rho[i] - new_rho[j]) < 0:
                    da, db = old_rho[i] - old_rho[j], new_rho[i] - new_rho[j]
                    ts = t + (tn - t) * da / (da - db)
                    cands.append(EventGuess("swap", (i, j), ts, None,
                                           (pts[i].k, pts[j].k)))
        t = tn
        steps += 1
        if worst <= 4:
            h = min(hmax, 1.6 * h)
    return Tracking(pts, cands, steps, time.perf_counter() - t_start)


def pair_folds(tr: Tracking) -> list:
    """The candidates, with the fold candidates of two points that stopped together (within
    1e-6 in t, and nearer to each other than to any other point) merged into one, guessed at
    the midpoint of the two (a pair of DV points merging); fold candidates that already name
    their pair are kept as they are."""
    folds = [c for c in tr.candidates if c.kind == "fold" and len(c.labels) == 1]
    out = [c for c in tr.candidates if c.kind != "fold" or len(c.labels) != 1]
    used = set()
    for a in folds:
        if a.labels in used:
            continue
        best = None
        for b in folds:
            if b is a or b.labels in used or abs(a.t - b.t) > 1e-6:
                continue
            d = np.linalg.norm(a.u0[:4] - b.u0[:4])
            if best is None or d < best[0]:
                best = (d, b)
        if best is None:
            out.append(a)
            used.add(a.labels)
            continue
        b = best[1]
        pa, pb = tr.points[a.labels[0]], tr.points[b.labels[0]]
        t = min(a.t, b.t)
        z = (pa.state_at(t) + pb.state_at(t)) / 2
        out.append(EventGuess("fold", (*a.labels, *b.labels), t, np.array([*z, t]), a.minors))
        used.update((a.labels, b.labels))
    return out


def swap_guess(seg: SegmentSystem, pi: TrackedPoint, pj: TrackedPoint, t: float):
    zi = polish(seg.floats(pi.k), pi.state_at(t), t)
    zj = polish(seg.floats(pj.k), pj.state_at(t), t)
    if zi is None or zj is None:
        return None
    zi, zj = zi[0], zj[0]
    return np.array([*zi[:4], *zj[:4], zi[4], zi[5], t])
