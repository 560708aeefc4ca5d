"""Benchmark: how the cost of ``analyze`` grows with the size of the exact inputs (issue 9, item 7).

Cases, each analysed single-threaded (``workers=1``, as in a study) with a timeout per msolve
call:
  * ``decimal N``: the paper's robot with each of its six values perturbed to N significant
    digits (deterministic digits appended; A3x = 0 becomes 0.1...);
  * ``p/q N``: each value replaced by the nearest fraction with an unrelated N-digit denominator;
  * ``shared p/q N``: the same with one N-digit denominator shared by the six values;
  * ``big platform`` / ``tiny base``: the paper's platform 10^25 times larger than an integer
    base / its base 10^-26 times smaller (extreme ratios at the limit);
  * ``cusps N``: the slice solve ``cusps(PAPER_ROBOT, rho1)`` with rho1 = 14.98 perturbed.
"height" is the digits of the design written as integers over one common denominator
(``cuspcore.arith.exact.common_heights``), which ``cuspcore.arith.exact.LIMIT`` bounds.  Cases beyond the
limit are refused unless ``--beyond`` (which raises the limit for this process only).
Prints seconds, the ratio against the paper's robot (the baseline, measured in the same run)
and ``os.getloadavg()`` at start and end.  These figures chose ``cuspcore.arith.exact.MAX_DIGITS``.

    .venv/bin/python bench/bench_input_size.py [--beyond] [--timeout 300] [CASE ...]
"""
from __future__ import annotations

import argparse
import os
import random
import sys
import time
from fractions import Fraction
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cuspcore.arith.exact  # noqa: E402
from cuspcore import Geometry, PAPER_ROBOT, analyze, cusps  # noqa: E402
from cuspcore.errors import CertificationError, MsolveError  # noqa: E402
from cuspcore.arith.exact import common_heights, digits  # noqa: E402
from cuspcore.errors import GeometryError  # noqa: E402

PAPER = dict(A2x="15.91", A3x="0.1", A3y="10", d1="17.04", d2="16.54", d3="20.84")


def perturbed(text: str, n: int, rng: random.Random) -> str:
    """``text`` with random digits appended until it has ``n`` significant digits."""
    if "." not in text:
        text += "."
    have = len(text.replace(".", "").lstrip("0"))
    extra = "".join(rng.choice("0123456789") for _ in range(max(0, n - have - 1)))
    return text + extra + (rng.choice("123456789") if n > have else "")


def with_denominators(n: int, shared: bool) -> dict:
    rng = random.Random(n)
    q = rng.randrange(10 ** (n - 1), 10 ** n)
    out = {}
    for f, v in PAPER.items():
        if not shared:
            q = rng.randrange(10 ** (n - 1), 10 ** n)
        out[f] = Fraction(round(Fraction(v) * q), q)
    return out


def design(case: str) -> dict:
    kind, _, n = case.rpartition(" ")
    if case == "big platform":
        return dict(A2x="16", A3x="0", A3y="10", d1="1704e25", d2="1654e25", d3="2084e25")
    if case == "tiny base":
        return dict(A2x="15.91e-26", A3x="0", A3y="10e-26", d1="17.04", d2="16.54", d3="20.84")
    if kind == "decimal":
        rng = random.Random(int(n))
        return {f: perturbed(v, int(n), rng) for f, v in PAPER.items()}
    if kind in ("p/q", "shared p/q"):
        return with_denominators(int(n), kind == "shared p/q")
    raise SystemExit(f"unknown case {case!r}")


def timed(fn):
    t = time.perf_counter()
    try:
        out, status = fn(), "ok"
    except (CertificationError, MsolveError, GeometryError) as exc:
        out, status = None, f"{type(exc).__name__}: {str(exc)[:70]}"
    return time.perf_counter() - t, out, status


DEFAULT = ["decimal 2", "decimal 6", "decimal 10", "decimal 20", "decimal 28", "p/q 5",
           "shared p/q 15", "big platform", "tiny base", "cusps 30"]


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cases", nargs="*", default=DEFAULT,
                    help="e.g. 'decimal 30' 'p/q 10' 'shared p/q 15' 'big platform' 'cusps 50'")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per msolve call")
    ap.add_argument("--beyond", action="store_true", help="raise the input size limit to 10^200")
    ns = ap.parse_args()
    if ns.beyond:
        cuspcore.arith.exact.LIMIT = 10 ** 200
    print(f"loadavg at start: {os.getloadavg()}", flush=True)
    base, _, _ = timed(lambda: analyze(PAPER_ROBOT, workers=1, timeout=ns.timeout))
    print(f"baseline: analyze(PAPER_ROBOT, workers=1): {base:.2f} s\n", flush=True)
    print(f"{'case':>16} {'height':>7} {'seconds':>9} {'ratio':>6}  status", flush=True)
    for case in ns.cases:
        if case.startswith("cusps "):
            v = perturbed("14.98", int(case.split()[1]), random.Random(0))
            t, pts, status = timed(lambda: cusps(PAPER_ROBOT, v, timeout=ns.timeout))
            size = digits(max(abs(Fraction(v).numerator), Fraction(v).denominator))
            extra = f", {len(pts)} cusps" if pts is not None else ""
        else:
            values = design(case)
            fractions = [(f, Fraction(values[f])) for f in Geometry.FIELDS]
            size = digits(list(common_heights(fractions))[-1][1])
            try:
                g = Geometry(**values)
            except GeometryError as exc:
                print(f"{case:>16} {size:>7} {'-':>9} {'-':>6}  refused: {str(exc)[:60]}...",
                      flush=True)
                continue
            t, a, status = timed(lambda: analyze(g, workers=1, timeout=ns.timeout))
            extra = f", max_cusps {a.max_cusps}, {len(a.dv_points)} DV points" if a else ""
        print(f"{case:>16} {size:>7} {t:9.2f} {t / base:6.1f}  {status}{extra}  "
              f"(load {os.getloadavg()[0]:.1f})", flush=True)
    print(f"\nloadavg at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
