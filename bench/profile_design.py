"""Where the time of one certified design goes (issue 7), in the ``many_cusps`` box.

Analyses the first N valid designs of ``studies/many_cusps.toml`` (sigma = +1, ``workers=1``)
with timers wrapped around the pipeline's steps, and prints per-design means of the exclusive
wall time of each step: the DV msolve call (wall, and msolve's CPU time from RUSAGE_CHILDREN),
writing its input, parsing its output, building the polynomials (E, J, M, D_k), the crossings
(majorant construction, enclosures), slice solves (same split), the rest of the Python, and the
cost of forking the study's sandbox child (explore.engine.sandbox.call_in_child on a trivial function).

Works on any tree with the same module names (wrappers are skipped when a name is missing), so
that an old commit can be profiled with ``PYTHONPATH=OLD_TREE python bench/profile_design.py``.
``--both`` profiles ``cuspcore.analyze_both`` instead (when the tree has it).
"""
from __future__ import annotations

import argparse
import importlib
import os
import resource
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

if "PYTHONPATH" not in os.environ:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cuspcore  # noqa: E402
import explore  # noqa: E402
from explore.engine.sandbox import call_in_child  # noqa: E402

SPEC = Path(__file__).resolve().parents[1] / "studies" / "many_cusps.toml"

_stack: list[list] = []          # [category, start, phase]
_totals: dict[str, float] = defaultdict(float)
_cpu: dict[str, float] = defaultdict(float)
_phase = ["other"]


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _wrap(fn, category: str, phase: str | None = None):
    """Exclusive timing: time spent in nested wrapped calls goes to their own category."""
    def wrapper(*args, **kwargs):
        now = time.perf_counter()
        if _stack:
            top = _stack[-1]
            _totals[top[0]] += now - top[1]
        old_phase = _phase[0]
        if phase is not None:
            _phase[0] = phase
        cat = category.format(phase=_phase[0])
        _stack.append([cat, now])
        cpu0 = _children_cpu() if cat.endswith("msolve") else None
        try:
            return fn(*args, **kwargs)
        finally:
            end = time.perf_counter()
            top = _stack.pop()
            _totals[top[0]] += end - top[1]
            if cpu0 is not None:
                _cpu[cat] += _children_cpu() - cpu0
            _phase[0] = old_phase
            if _stack:
                _stack[-1][1] = end
    wrapper.__wrapped__ = fn
    return wrapper


class _SubprocessShim:
    """Stands in for the ``subprocess`` module inside cuspcore.msolve."""

    def __init__(self, real):
        self._real = real
        self.run = _wrap(real.run, "{phase}.msolve")

    def __getattr__(self, name):
        return getattr(self._real, name)


def _patch(modname: str, owner: str | None, attr: str, category: str, phase: str | None = None):
    try:
        mod = importlib.import_module(modname)
    except ImportError:
        return False
    target = getattr(mod, owner) if owner else mod
    if target is None or not hasattr(target, attr):
        return False
    raw = target.__dict__.get(attr) if isinstance(target, type) else getattr(target, attr)
    if isinstance(raw, staticmethod):
        setattr(target, attr, staticmethod(_wrap(raw.__func__, category, phase)))
    elif type(raw).__name__ == "cached_property":
        raw.func = _wrap(raw.func, category, phase)
    else:
        setattr(target, attr, _wrap(raw, category, phase))
    return True


def install() -> list[str]:
    from cuspcore import msolve
    msolve.subprocess = _SubprocessShim(msolve.subprocess)
    points = [("cuspcore.msolve", None, "_integer_lines", "{phase}.write"),
              ("cuspcore.msolve", None, "_parse_real", "{phase}.parse"),
              ("cuspcore.model", "PoseEquations", "of", "polynomials (E, J, M)"),
              ("cuspcore.analysis.discriminant", None, "dv_polynomials", "polynomials (D_k)"),
              ("cuspcore.analysis.discriminant", None, "_dv_boxes", "dv.other", "dv"),
              ("cuspcore.analysis.cusp", None, "slice_boxes", "slice.other", "slice"),
              ("cuspcore.analysis.cusp", None, "slice_solutions", "slice.other", "slice"),
              ("cuspcore.analysis.crossing", "CrossingAnalyzer", "_polys", "crossing: majorants"),
              ("cuspcore.analysis.crossing", "CrossingAnalyzer", "change", "crossing: enclosures")]
    missing = []
    for modname, owner, attr, cat, *phase in points:
        if not _patch(modname, owner, attr, cat, *(phase or [None])):
            missing.append(f"{modname}.{owner + '.' if owner else ''}{attr}")
    # names imported by value into other modules
    import cuspcore.analysis.counting as counting
    import cuspcore.analysis.discriminant as discriminant
    from cuspcore import cusp
    for mod, name, src in ((discriminant, "dv_polynomials", discriminant),
                           (counting, "slice_boxes", cusp), (counting, "slice_solutions", cusp),
                           (counting, "CrossingAnalyzer", None)):
        if src is not None and hasattr(mod, name) and hasattr(src, name):
            setattr(mod, name, getattr(src, name))
    return missing


def designs(n: int, sigma: int = 1):
    cands = explore.candidates(explore.load_spec(SPEC))
    out = [c.geometry() for c in cands if c.sigma == sigma and c.invalid is None]
    return out[:n]


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-n", type=int, default=30)
    ap.add_argument("--both", action="store_true", help="profile analyze_both")
    ns = ap.parse_args()
    gs = designs(ns.n)
    fork = []
    for _ in range(50):
        t = time.perf_counter()
        call_in_child(int, 0)
        fork.append(time.perf_counter() - t)
    missing = install()
    run = (lambda g: cuspcore.analyze_both(g, workers=1)) if ns.both else \
        (lambda g: cuspcore.analyze(g, workers=1))
    load0 = os.getloadavg()
    walls, failures = [], 0
    cpu0 = _children_cpu()
    for g in gs:
        _stack.append(["python (rest)", time.perf_counter()])
        t = time.perf_counter()
        try:
            run(g)
        except (ArithmeticError, RuntimeError) as exc:
            failures += 1
            print(f"  {g}: {type(exc).__name__}: {exc}", file=sys.stderr)
        walls.append(time.perf_counter() - t)
        top = _stack.pop()
        _totals[top[0]] += time.perf_counter() - top[1]
    cpu = _children_cpu() - cpu0
    n = len(gs)
    print(f"cuspcore from {os.path.dirname(cuspcore.__file__)}; {n} designs of many_cusps, "
          f"sigma=+1, workers=1{', analyze_both' if ns.both else ''}; failures {failures}")
    if missing:
        print("not instrumented (absent in this tree): " + ", ".join(missing))
    print(f"load at start {load0[0]:.2f}, at end {os.getloadavg()[0]:.2f}")
    print(f"per design: wall median {statistics.median(walls):.3f} s, mean {sum(walls) / n:.3f} s;"
          f" msolve CPU (children) mean {cpu / n:.3f} s")
    print(f"{'step':28s} {'wall ms/design':>15s} {'share':>7s} {'msolve CPU ms':>14s}")
    total = sum(_totals.values())
    for cat, t in sorted(_totals.items(), key=lambda kv: -kv[1]):
        extra = f"{1000 * _cpu[cat] / n:14.1f}" if cat in _cpu else ""
        print(f"{cat:28s} {1000 * t / n:15.1f} {100 * t / total:6.1f}% {extra}")
    print(f"{'sandbox fork (trivial fn)':28s} {1000 * statistics.median(fork):15.1f}  (median of 50)")


if __name__ == "__main__":
    main()
