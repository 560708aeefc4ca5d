"""Families of designs: how the DV points move with the design, and where the ladder changes.

Three layers (docs/design.md section 9; the polynomials are in ``cuspcore.events``):

* ``sensitivities(g)``: d rho1*/dp for every DV point of ``analyze(g)`` and each design
  parameter (or one direction), by the implicit function theorem on the local DV system
  G_k = (E4, J, M_k, D_k, BX, B) at the DV point's certified msolve box (no msolve call beyond
  the analysis).  Floats: the value is the derivative of the smooth function rho1*(p) at the
  float-polished point (measured against finite differences of exact analyses: ~1e-11
  relative), not an enclosure.
* ``track(...)``: predictor-corrector continuation in t of every real DV point along a segment
  of designs, with step control, recording candidate events (swaps: two tracked rho1 cross;
  folds: a tracked point cannot be continued / det G_Z changes sign).  Floats, steering only.
* ``family(g0, g1)``: the ordered events, each certified by a Krawczyk test of its augmented
  square system (``cuspcore.events``), with exact analyses at rationals just outside its
  enclosure, and the sub-segments between them, each with the exact ``analyze`` at a short
  rational sample inside it.

What is proven and what is not (also in ``Family.to_dict()['guarantee']``): every count and
every ladder is an exact analysis of an exact design; every event with ``certified=True`` is
proven (a solution of its event system lies in its box, so t* lies in [t_lo, t_hi]); that the
counts hold on the whole of a sub-segment, i.e. that no other event lies between the samples,
rests on the float tracking and on the numbers of DV points of the exact analyses, and is not
a proof (no segment is ``complete``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from .counting import Analysis, _Family
from .discriminant import DVSolutions
from .events import PARAMS, EventCertificate, SegmentSystem, certify_fold, certify_swap
from .errors import DegenerateGeometry, MsolveTimeout, TimeLimit
from .exact import check_timeout, simplest_between, to_str
from .model import Geometry

__all__ = ["analysis_with_dv", "Sensitivity", "sensitivities", "TrackedPoint", "Tracking",
           "track", "Event", "Segment", "Family", "family", "family_table"]


def analysis_with_dv(g: Geometry, *, workers: int = 1, timeout: float | None = None
                     ) -> tuple[Analysis, DVSolutions]:
    """``analyze(g)`` and the DV solutions (msolve boxes) it was built on, from one DV call."""
    fam = _Family(g, (g.sigma,), max(1, int(workers)), timeout, "auto")
    a = fam.analyze(g)
    return a, fam.dv.solutions(g.sigma)


# -- local systems in floats ----------------------------------------------------------------

def _converged(dz, z, prev, it, tol) -> bool:
    """|dz| below tol (relative), or stalled at the float noise floor (the residuals of these
    large polynomials are ~1e-16 of their terms' sum): |dz| < 1e-7 and not halving."""
    step = float(np.max(np.abs(dz) / (1 + np.abs(z))))
    return step < tol or (it >= 3 and step < 1e-7 and prev is not None and step > 0.5 * prev)


def _newton(fs, z, t, iters: int = 8, tol: float = 1e-9):
    """Newton on G_k(Z; t) = 0 in Z (6 floats) at fixed t: (Z, iterations, G_Z) or None."""
    return _iterate(fs, z, t, None, iters, tol)


def _chord(fs, A, z, t, iters: int = 8, tol: float = 1e-9):
    """Chord Newton (the fixed matrix A ~ G_Z) on G_k(Z; t) = 0: (Z, iterations) or None."""
    out = _iterate(fs, z, t, A, iters, tol)
    return None if out is None else out[:2]


def _iterate(fs, z, t, A, iters: int, tol: float):
    """Newton (``A`` None: G_Z at every step) or chord (the fixed ``A``) iterations:
    (Z, iterations, G_Z at Z or None) or None."""
    z = np.array(z, dtype=float)
    prev = None
    for it in range(1, iters + 1):
        if A is None:
            f, J = fs([*z, t])
            M = J[:, :6]
        else:
            f, M = fs.values([*z, t]), A
        try:
            dz = np.linalg.solve(M, f)
        except np.linalg.LinAlgError:
            return None
        z = z - dz
        if not np.all(np.isfinite(z)):
            return None
        if _converged(dz, z, prev, it, tol):
            return z, it, (fs([*z, t])[1] if A is None else None)
        prev = float(np.max(np.abs(dz) / (1 + np.abs(z))))
    return None


def _scaled_det_sign(A) -> float:
    """det of A with its rows normalised (a sign and a size, for fold detection)."""
    n = np.linalg.norm(A, axis=1)
    return float(np.linalg.det(A / n[:, None]))


def _rows_independent(seg: SegmentSystem, z, t, k: int, tol: float = 1e-8) -> bool:
    vals, _ = seg.rows_float([*z, t])
    R = vals.reshape(4, 4)[[i for i in range(4) if i != k]]
    R = R / np.linalg.norm(R, axis=1)[:, None]
    best = max(abs(np.linalg.det(np.delete(R, j, axis=1))) for j in range(4))
    return best > tol


def _choose_minor(seg: SegmentSystem, z0, t, order=(0, 1, 2, 3)):
    """(k, polished Z) for a DV point near z0: the first k (in ``order``: the DV system's
    vanishing minors first, as the crossings choose) whose rows {dE_i : i != k} are independent
    and whose G_k is regular (row-scaled condition number < 1e13) at a Newton limit within
    1e-6 of z0.  None when no k works."""
    z0 = np.asarray(z0, dtype=float)
    for k in dict.fromkeys((*order, 0, 1, 2, 3)):
        res = _newton(seg.floats(k), z0, t)
        if res is None:
            continue
        z, _, J = res
        if np.max(np.abs(z - z0)) > 1e-6 * (1 + np.max(np.abs(z0))):
            continue
        A = J[:, :6]
        A = A / np.linalg.norm(A, axis=1)[:, None]
        if np.linalg.cond(A) > 1e13 or not _rows_independent(seg, z, t, k):
            continue
        return k, z
    return None


def _box_points(g: Geometry, dv: DVSolutions):
    """(index of the DV point, float Z = (x, y, c, s, b, b3x)) of every DV solution box."""
    out = []
    for n, boxes in enumerate(dv.boxes):
        for box in boxes:
            mid = [float((lo + hi) / 2) for lo, hi in zip(box.lo, box.hi)]
            out.append((n, np.array(mid[:5] + [float(g.b3x)])))
    return out


# -- sensitivities ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Sensitivity:
    """One DV point of ``analyze(g)``: ``index`` in ``analysis.boundaries``, its rho1 (float),
    the minor k (0-based) of its local system, and d rho1*/dp for each parameter of
    ``gradient`` (float, from the implicit function theorem at the polished point; None when
    the local system is not regular there)."""
    index: int
    rho1: float
    minor: int | None
    gradient: dict

    def to_dict(self) -> dict:
        return {"index": self.index, "rho1": self.rho1,
                "minor": None if self.minor is None else self.minor + 1,
                "gradient": dict(self.gradient)}


def _tangent(fs, z, t) -> np.ndarray:
    """dZ/dt = -G_Z^-1 G_t at (z, t)."""
    _, J = fs([*z, t])
    return -np.linalg.solve(J[:, :6], J[:, 6])


def _drho(z, dz) -> float:
    return float((z[0] * dz[0] + z[1] * dz[1]) / np.hypot(z[0], z[1]))


def sensitivities(g: Geometry, analysis: Analysis | None = None, dv: DVSolutions | None = None,
                  *, direction=None, workers: int = 1) -> list[Sensitivity]:
    """d rho1*/dp for every DV point of ``analyze(g)`` (the boxes of ``dv``; both are computed
    by ``analysis_with_dv`` when not given, one DV msolve call).

    ``direction``: None for the six parameters (A2x, A3x, A3y, d1, d2, d3) one by one, else a
    dict {param: value} or a 6-vector, whose directional derivative is reported under the key
    ``"direction"``.  dX/dp = -F_X^-1 F_p with b and b3x unknowns of the system (so F_p holds
    their dependence on d1, d2, d3), d rho1*/dp = (x dx/dp + y dy/dp) / rho1*.  Floats: a
    steering value (no enclosure).  A boundary holding several DV solutions gives one entry per
    solution."""
    if analysis is None or dv is None:
        analysis, dv = analysis_with_dv(g, workers=workers)
    if direction is None:
        dirs = {f: {f: 1} for f in PARAMS}
    else:
        dirs = {"direction": direction}
    systems = {name: SegmentSystem.along(g, d) for name, d in dirs.items()}
    base = next(iter(systems.values()))
    out = []
    for n, z0 in _box_points(g, dv):
        chosen = _choose_minor(base, z0, 0.0, dv.vanishing or (0, 1))
        if chosen is None:
            out.append(Sensitivity(n, analysis.boundaries[n].value, None,
                                   {name: None for name in dirs}))
            continue
        k, z = chosen
        grad = {name: _drho(z, _tangent(seg.floats(k), z, 0.0)) for name, seg in systems.items()}
        out.append(Sensitivity(n, float(np.hypot(z[0], z[1])), k, grad))
    return out


# -- tracking ---------------------------------------------------------------------------------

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
class Candidate:
    """A candidate event from the tracking (floats): kind, the labels of the points, t ~ t0."""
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


def _pairwise_min_distance(Z) -> float:
    X = np.array([z[:4] for z in Z])
    if len(X) < 2:
        return np.inf
    d = np.linalg.norm(X[:, None, :] - X[None, :, :], axis=2)
    d[np.diag_indices(len(X))] = np.inf
    return float(d.min())


def _time_left(deadline: float | None) -> float | None:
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
    corrector's residuals in long double).  A point whose step falls below ``hmin`` stops there (a fold candidate); after ``max_steps`` attempted steps
    every point stops ("max_steps").  Swap candidates: pairs whose rho1 order
    changes over an accepted step.  Floats: steering only, no guarantee."""
    t_start = time.perf_counter()
    pts = []
    for n, (k, z) in enumerate(starts):
        _, J = seg.floats(k)([*z, t0])
        pts.append(TrackedPoint(n, k, [t0], [np.array(z)], [_scaled_det_sign(J[:, :6])], J))
    cands = []
    direction = 1.0 if t1 >= t0 else -1.0
    t, h, steps = t0, hmax / 4, 0
    attempts = 0
    while direction * (t1 - t) > 1e-15:
        _time_left(deadline)
        attempts += 1
        if attempts > max_steps:
            for p in pts:
                if p.stopped is None:
                    p.stopped = "max_steps"
            break
        h = min(h, abs(t1 - t))
        tn = t + direction * h
        alive = [p for p in pts if p.stopped is None]
        if not alive:
            break
        gap = _pairwise_min_distance([p.zs[-1] for p in alive])
        new, worst, failed = {}, 0, []
        for p in alive:
            fs = seg.floats(p.k)
            z, A = p.zs[-1], p.jac[:, :6]
            try:
                zp = z + (tn - t) * -np.linalg.solve(A, p.jac[:, 6])
            except np.linalg.LinAlgError:
                failed.append(p)
                continue
            res = _chord(fs, A, zp, tn)
            if res is None or np.linalg.norm(res[0][:4] - zp[:4]) > 0.2 * gap:
                failed.append(p)
                continue
            zn, its = res
            _, Jn = fs([*zn, tn])
            det = _scaled_det_sign(Jn[:, :6])
            if np.sign(det) != np.sign(p.dets[-1]):
                failed.append(p)
                continue
            new[p.label] = (zn, det, Jn)
            worst = max(worst, its)
        if failed:
            if h / 2 < hmin:
                for p in failed:
                    p.stopped = "fold"
                    cands.append(Candidate("fold", (p.label,), t, np.array([*p.zs[-1], t]), (p.k,)))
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
                    cands.append(Candidate("swap", (i, j), ts, None,
                                           (pts[i].k, pts[j].k)))
        t = tn
        steps += 1
        if worst <= 4:
            h = min(hmax, 1.6 * h)
    return Tracking(pts, cands, steps, time.perf_counter() - t_start)


def _pair_folds(tr: Tracking) -> list:
    """The candidates, with the fold candidates of two points that stopped together (within
    1e-6 in t, and nearer to each other than to any other point) merged into one, guessed at
    the midpoint of the two (a pair of DV points merging)."""
    folds = [c for c in tr.candidates if c.kind == "fold"]
    out = [c for c in tr.candidates if c.kind != "fold"]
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
        out.append(Candidate("fold", (*a.labels, *b.labels), t, np.array([*z, t]), a.minors))
        used.update((a.labels, b.labels))
    return out


def _swap_guess(seg: SegmentSystem, pi: TrackedPoint, pj: TrackedPoint, t: float):
    zi = _newton(seg.floats(pi.k), pi.state_at(t), t)
    zj = _newton(seg.floats(pj.k), pj.state_at(t), t)
    if zi is None or zj is None:
        return None
    zi, zj = zi[0], zj[0]
    return np.array([*zi[:4], *zj[:4], zi[4], zi[5], t])


# -- events and segments ----------------------------------------------------------------------

@dataclass(frozen=True)
class Event:
    """One event of a family: ``kind`` ("swap", "fold" or "degenerate"), the tracked points
    involved (labels, and their rho1 at t*, floats), the exact enclosure [t_lo, t_hi] of t*
    (proven when ``certified``; else a float bracket from the tracking), the exact analyses at
    ``t_before`` < t_lo and ``t_after`` > t_hi (rationals just outside), and the certificate."""
    kind: str
    labels: tuple
    rho1: tuple
    t_lo: Fraction
    t_hi: Fraction
    certified: bool
    t_before: Fraction | None = None
    t_after: Fraction | None = None
    max_cusps_before: int | None = None
    max_cusps_after: int | None = None
    counts_before: tuple | None = None
    counts_after: tuple | None = None
    certificate: EventCertificate | None = None

    def to_dict(self) -> dict:
        return {"kind": self.kind, "points": list(self.labels), "rho1": list(self.rho1),
                "t_lo": to_str(self.t_lo), "t_hi": to_str(self.t_hi),
                "t": float((self.t_lo + self.t_hi) / 2),
                "t_before": None if self.t_before is None else to_str(self.t_before),
                "t_after": None if self.t_after is None else to_str(self.t_after),
                "max_cusps_before": self.max_cusps_before,
                "max_cusps_after": self.max_cusps_after,
                "counts_before": None if self.counts_before is None else list(self.counts_before),
                "counts_after": None if self.counts_after is None else list(self.counts_after),
                "certified": self.certified,
                "certificate": None if self.certificate is None else self.certificate.to_dict()}


@dataclass(frozen=True)
class Segment:
    """A sub-segment ]t_lo, t_hi[ between events, with the exact analysis at ``sample``
    (its ladder ``counts``, ``max_cusps`` and number of DV points).  ``complete`` is False:
    the absence of events inside is not proven."""
    t_lo: Fraction
    t_hi: Fraction
    sample: Fraction
    max_cusps: int
    counts: tuple
    dv_points: int
    complete: bool = False

    def to_dict(self) -> dict:
        return {"t_lo": to_str(self.t_lo), "t_hi": to_str(self.t_hi),
                "sample": to_str(self.sample), "max_cusps": self.max_cusps,
                "counts": list(self.counts), "dv_points": self.dv_points,
                "complete": self.complete}


GUARANTEE = ("counts and ladders: exact analyses at the rational t shown; events with "
             "certified=true: a Krawczyk proof that the event system has exactly one solution "
             "in the box, so t* lies in [t_lo, t_hi] (swap: two distinct DV points of p(t*) "
             "with equal rho1; fold: a degenerate critical point of rho1 on the cusp curve); "
             "that these are the tracked DV points, and that no other event lies in a "
             "segment, rests on float tracking and on the numbers of DV points of the exact "
             "analyses, and is not proven (complete=false)")


@dataclass
class Family:
    """The result of ``family``: the two ends, the ordered events, the sub-segments, the
    tracking (floats, for display) and the exact analyses made (t -> Analysis)."""
    g0: Geometry
    g1: Geometry
    events: list
    segments: list
    tracking: Tracking
    analyses: dict
    seconds: dict

    def to_dict(self) -> dict:
        """The JSON object of issue 14's contract."""
        return {"from": self.g0.as_strings(), "to": self.g1.as_strings(),
                "sigma": self.g0.sigma,
                "events": [e.to_dict() for e in self.events],
                "segments": [s.to_dict() for s in self.segments],
                "guarantee": GUARANTEE,
                "seconds": dict(self.seconds)}


def _counts(a: Analysis) -> tuple:
    return tuple(iv.cusps for iv in a.intervals)


def _short(lo: Fraction, hi: Fraction) -> Fraction:
    return simplest_between(lo, hi)


def family(g0: Geometry, g1: Geometry, *, workers: int = 1, hmax: float = 1 / 32,
           outside: str = "changes", window: Fraction = Fraction(1, 2 ** 30),
           certify: bool = True, timeout: float | None = None) -> Family:
    """The family p(t) = (1 - t) g0 + t g1, t in [0, 1] (exact, same sigma).

    1. exact analyses (with DV boxes) at t = 0 and t = 1;
    2. float tracking of every DV point of t = 0 (``track``), giving candidate events;
    3. each candidate certified (``certify_swap`` / ``certify_fold``); a candidate that is not
       certified is still reported (``certified=False``, its t bracket from the tracking);
    4. an exact analysis at a short rational inside each sub-segment between events (t = 0
       and t = 1 for the first and last), giving its ladder and max_cusps; an event's counts
       before / after are exact analyses at rationals just outside its enclosure (within
       ``window`` of it, at most halfway to the neighbouring events) when ``outside`` is
       "all", or "changes" (the default) and the max_cusps of the two segments around it
       differ; otherwise those of the two segments' samples (``t_before`` / ``t_after`` say
       which t was analysed).

    Births (DV points that appear between t = 0 and 1) are detected by the number of DV points
    of the exact analyses (t = 1 and the samples): when it differs from the number of tracked
    points, an event of kind "fold" is reported uncertified on the sub-segment where it does.

    Both ends are analysed first: a degenerate end (or a degenerate design at a sample) raises
    ``DegenerateGeometry`` naming its t at once.  ``timeout`` (seconds) bounds the whole family:
    every msolve call gets the time left, the tracking stops at the deadline, and
    ``TimeLimit`` is raised when it passes.
    """
    seconds = {}
    clock = time.perf_counter()
    deadline = None if timeout is None else time.monotonic() + check_timeout(timeout)
    seg = SegmentSystem.between(g0, g1)
    analyses = {}

    def analysis(t: Fraction):
        if t not in analyses:
            g = g0 if t == 0 else g1 if t == 1 else seg.geometry(t)
            left = _time_left(deadline)
            try:
                analyses[t] = analysis_with_dv(g, workers=workers, timeout=left)
            except MsolveTimeout:
                if deadline is None:
                    raise
                raise TimeLimit(f"the family exceeded its time limit of {timeout:g} s (in the "
                                f"exact analysis at t = {to_str(t)})") from None
            except DegenerateGeometry as exc:
                where = {0: "the start design (t = 0)", 1: "the end design (t = 1)"}.get(
                    t, f"the design at t = {to_str(t)} of the segment")
                raise DegenerateGeometry(f"{where} is degenerate: {exc}") from None
        return analyses[t][0]

    analysis(Fraction(0))
    analysis(Fraction(1))
    dv0 = analyses[Fraction(0)][1]
    starts = []
    for n, z0 in _box_points(g0, dv0):
        chosen = _choose_minor(seg, z0, 0.0, dv0.vanishing or (0, 1))
        if chosen is not None:
            starts.append(chosen)
    seconds["analyses_ends"] = time.perf_counter() - clock
    clock = time.perf_counter()
    tr = track(seg, starts, 0.0, 1.0, hmax=hmax, deadline=deadline)
    seconds["tracking"] = tr.seconds
    clock = time.perf_counter()
    events = []
    for c in sorted(_pair_folds(tr), key=lambda c: c.t):
        cert = None
        if c.kind == "swap":
            pi, pj = tr.points[c.labels[0]], tr.points[c.labels[1]]
            u0 = _swap_guess(seg, pi, pj, c.t)
            if certify and u0 is not None:
                cert = certify_swap(seg, pi.k, pj.k, u0)
        elif c.kind == "fold" and certify:
            cert = certify_fold(seg, c.minors[0], c.u0)
        if cert is not None:
            t_lo, t_hi = cert.t
            z = [float((lo + hi) / 2) for lo, hi in cert.box]
            rho = (float(np.hypot(z[0], z[1])),) if c.kind == "fold" else \
                (float(np.hypot(z[0], z[1])), float(np.hypot(z[4], z[5])))
        else:
            # a float bracket from the tracking (not proven)
            t_lo = Fraction(max(0.0, c.t - 1e-6)).limit_denominator(10 ** 9)
            t_hi = Fraction(min(1.0, c.t + 1e-6)).limit_denominator(10 ** 9)
            rho = tuple(float(np.hypot(*tr.points[l].state_at(c.t)[:2])) for l in c.labels)
        events.append(dict(kind=c.kind, labels=c.labels, rho1=rho, t_lo=t_lo, t_hi=t_hi,
                           certified=cert is not None, certificate=cert))
    seconds["certification"] = time.perf_counter() - clock
    clock = time.perf_counter()
    # exact analyses inside each segment, then just outside the events where they matter
    cuts = [Fraction(0)] + [x for e in events for x in (e["t_lo"], e["t_hi"])] + [Fraction(1)]
    segments = []
    for lo, hi in zip(cuts[::2], cuts[1::2]):
        if lo == 0 or hi == 1:
            s = Fraction(0) if lo == 0 else Fraction(1)
        else:   # overlapping brackets (uncertified events): the common end is analysed
            s = _short(lo, hi) if lo < hi else lo
        a = analysis(s)
        segments.append(Segment(lo, hi, s, a.max_cusps, _counts(a), len(a.boundaries)))
    out_events = []
    for n, e in enumerate(events):
        before, after = segments[n], segments[n + 1]
        tb, ta = before.sample, after.sample
        tight = outside == "all" or (outside == "changes" and before.max_cusps != after.max_cusps)
        if tight:
            left, right = cuts[2 * n], cuts[2 * n + 3]
            lo_gap = min(window, (e["t_lo"] - left) / 2)
            hi_gap = min(window, (right - e["t_hi"]) / 2)
            if lo_gap > 0:
                tb = _short(e["t_lo"] - lo_gap, e["t_lo"])
            if hi_gap > 0:
                ta = _short(e["t_hi"], e["t_hi"] + hi_gap)
        ab, aa = analysis(tb), analysis(ta)
        out_events.append(Event(**e, t_before=tb, t_after=ta,
                                max_cusps_before=ab.max_cusps, max_cusps_after=aa.max_cusps,
                                counts_before=_counts(ab), counts_after=_counts(aa)))
    # births and deaths not seen by the tracking: DV numbers that differ from the tracked ones
    # (a change of dv_points - tracked points between two samples: a birth or death that the
    # tracking did not follow, or a lost track; reported uncertified, bracketed by the samples)
    alive = lambda t: sum(1 for p in tr.points if p.stopped is None or p.ts[-1] >= t)  # noqa: E731
    delta = [s.dv_points - alive(float(s.sample)) for s in segments]
    for i in range(1, len(segments)):
        if delta[i] != delta[i - 1]:
            a, b = segments[i - 1], segments[i]
            out_events.append(Event("fold", (), (), a.sample, b.sample, False, a.sample,
                                    b.sample, a.max_cusps, b.max_cusps, a.counts, b.counts))
    out_events.sort(key=lambda e: e.t_lo)
    seconds["analyses_events"] = time.perf_counter() - clock
    return Family(g0, g1, out_events, segments, tr, {t: a for t, (a, _) in analyses.items()},
                  seconds)


# -- views ------------------------------------------------------------------------------------

def _kinds(a: Analysis) -> list[int]:
    """The change of the count across each DV point of ``a`` (+2 birth at a minimum of rho1,
    -2 death at a maximum, 0), from its exact ladder."""
    c = _counts(a)
    return [c[i + 1] - c[i] for i in range(len(c) - 1)]


def family_table(fam: Family) -> str:
    """A text table of the events and segments (exact t as fractions, floats for reading)."""
    lines = [f"Family from {fam.g0}", f"         to {fam.g1}", "",
             f"{len(fam.events)} events ({sum(e.certified for e in fam.events)} certified), "
             f"{len(fam.segments)} segments", "",
             "  #  kind   t*                   width     points     max before -> after  certified"]
    for n, e in enumerate(fam.events, 1):
        lines.append(f"{n:3d}  {e.kind:5s}  {float((e.t_lo + e.t_hi) / 2):.15f}  "
                     f"{float(e.t_hi - e.t_lo):.1e}  {str(e.labels):10s} "
                     f"{e.max_cusps_before!s:>6} -> {e.max_cusps_after!s:<6}      {e.certified}")
    lines += ["", "  segment t                          sample        DV  max  ladder"]
    for s in fam.segments:
        lines.append(f"  [{float(s.t_lo):.10f}, {float(s.t_hi):.10f}]  {to_str(s.sample):>12}  "
                     f"{s.dv_points:3d}  {s.max_cusps:3d}  {' '.join(map(str, s.counts))}")
    lines += ["", "guarantee: " + GUARANTEE]
    return "\n".join(lines)
