"""`cuspcore` command line: analyze, cusps, verify, plot.  Thin: parsing and printing only."""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from .counting import analyze
from .cusp import cusps, parse_rho1
from .errors import CertificationError, GeometryError, MsolveError
from .exact import to_str
from .model import PAPER_ROBOT, Geometry

ROBOTS = {"paper": PAPER_ROBOT}


class OneLineParser(argparse.ArgumentParser):
    """The argument parser of both CLIs (``cuspcore`` and ``explore``): a usage error is one
    line on stderr, ``PROG: error: MESSAGE (see PROG [SUB] --help)``, and exit status 2."""

    def error(self, message):
        prog = self.prog.split()[0]
        message = " ".join(str(message).split())
        self.exit(2, f"{prog}: error: {message} (see {self.prog} --help)\n")


def int_at_least(lo: int):
    """argparse type: an integer >= ``lo``."""
    what = "a positive integer" if lo == 1 else f"an integer >= {lo}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value < lo:
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        return value
    return parse


positive_int = int_at_least(1)


MAX_WORKERS = 256      # msolve threads; measured: -t 4096 hangs, -t 100000 crashes


def workers_count(text: str) -> int:
    """argparse type: a number of msolve processes/threads, 1 to MAX_WORKERS."""
    value = positive_int(text)
    if value > MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"at most {MAX_WORKERS} (msolve threads beyond the "
                                         f"cores only slow it down), got {value}")
    return value


def positive_seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0."""
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def plot_file(text: str) -> Path:
    """argparse type: a file matplotlib can write, checked before anything is computed (its
    directory exists and is writable, its extension is a format matplotlib knows)."""
    path = Path(text)
    try:
        from matplotlib.backend_bases import FigureCanvasBase
    except ImportError:
        raise argparse.ArgumentTypeError("plots need matplotlib "
                                         "(pip install 'cusp-explorer[plot]')") from None
    formats = FigureCanvasBase.get_supported_filetypes()
    ext = path.suffix.lower().lstrip(".")
    if ext not in formats:
        raise argparse.ArgumentTypeError(f"{text}: the extension must name an image format "
                                         f"({', '.join('.' + f for f in sorted(formats))})")
    folder = path.parent
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such directory {str(folder)!r}")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a directory")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise argparse.ArgumentTypeError(f"{text}: not writable")
    return path


def _geometry_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", choices=sorted(ROBOTS), help="a named robot (paper: Moroz et al.)")
    for f in Geometry.FIELDS:
        p.add_argument(f"--{f}", metavar="Q", help=f"{f} as an exact decimal or p/q")
    p.add_argument("--mirror", action="store_true", help="mirror platform (sigma = -1)")


def geometry_from_args(ns) -> Geometry:
    """The Geometry named by --robot or given field by field (exact parsing)."""
    given = {f: getattr(ns, f) for f in Geometry.FIELDS if getattr(ns, f) is not None}
    if ns.robot:
        if given:
            raise GeometryError(f"{next(iter(given))}: give either --robot or the geometry fields")
        g = ROBOTS[ns.robot]
        return g.platform_mirror() if ns.mirror else g
    missing = [f for f in Geometry.FIELDS if f not in given]
    if missing:
        raise GeometryError(f"{missing[0]}: missing (give --robot paper or all of "
                            + ", ".join("--" + f for f in Geometry.FIELDS) + ")")
    return Geometry(**given, sigma=-1 if ns.mirror else 1)


def _fmt(v: float | None) -> str:
    return "infinity" if v is None else f"{v:.10f}"


def analysis_table(a, details=None) -> str:
    g = a.geometry
    lines = [f"Robot {g}", "",
             f"Discriminant variety w.r.t. rho1: {len(a.boundaries)} points rho1 > 0 "
             "(isolating interval width in brackets)", ""]
    lines.append(f"  {'rho1 interval':>39}  {'sample':>16}  cusps")
    for iv in a.intervals:
        span = f"]{_fmt(iv.lo_float)}, {_fmt(iv.hi_float)}["
        lines.append(f"  {span:>39}  {to_str(iv.sample):>16}  {iv.cusps:5d}")
    lines += ["", "  DV points:"]
    for i, p in enumerate(a.boundaries, 1):
        note = (f"  ({p.solutions} DV solutions with rho1 equal to 2^-512)"
                if p.solutions > 1 else "")
        lines.append(f"  {i:3d}. {p.value:.12f}   [width {float(p.hi - p.lo):.1e}]{note}")
    lines += ["", f"max cusps: {a.max_cusps}"]
    if details:
        ps, q = details
        lines += ["", "Structural facts (elimination modulo primes " +
                  ", ".join(map(str, ps.primes)) + "; Monte-Carlo, see cuspcore.facts):",
                  f"  singular surface P_sing(rho1,rho2,rho3): total degree {ps.degree_rho} "
                  f"(degree {ps.degree_R} in R_i = rho_i^2, {ps.terms} terms)",
                  f"  cusp eliminant Q(rho1,t1): degree {q.degree_t1} in t1, {q.degree_rho1} in "
                  f"rho1, {'irreducible' if q.irreducible else 'REDUCIBLE'} over Q(b3y)"]
    return "\n".join(lines)


def cusps_table(g, rho1, points) -> str:
    lines = [f"Robot {g}", f"{len(points)} cusp configurations at rho1 = {rho1}", "",
             "  " + "".join(f"{h:>10}" for h in ("rho2", "rho3", "B1x", "B1y", "alpha_x", "alpha_y"))
             + "   isolating box widths (pose, rho)"]
    for c in points:
        wpose = max(float(b[1] - b[0]) for b in (c.B1x_box, c.B1y_box, c.alpha_x_box, c.alpha_y_box))
        wrho = max(float(b[1] - b[0]) for b in (c.rho2_box, c.rho3_box))
        lines.append("  " + "".join(f"{getattr(c, f):10.3f}" for f in c.FIELDS)
                     + f"   {wpose:.1e}, {wrho:.1e}")
    if len(points) % 2:
        lines += ["", "warning: " + ODD_WARNING]
    return "\n".join(lines)


ODD_WARNING = ("an odd number of cusps: rho1 is a DV point, or the design is degenerate "
               "(cusps not simple, e.g. platform similar to base)")


def _cmd_analyze(ns) -> int:
    g = geometry_from_args(ns)
    a = analyze(g, workers=ns.workers, timeout=ns.timeout)
    details = None
    if ns.details:
        from .facts import cusp_eliminant, singular_surface
        details = (singular_surface(g, threads=ns.workers or 2),
                   cusp_eliminant(g, threads=ns.workers or 2))
    if ns.format == "json":
        out = a.to_dict()
        if details:
            ps, q = details
            out["details"] = {"P_sing": {"total_degree": ps.degree_rho, "degree_in_R": ps.degree_R,
                                         "terms": ps.terms, "primes": list(ps.primes)},
                              "Q": {"degree_t1": q.degree_t1, "degree_rho1": q.degree_rho1,
                                    "irreducible": q.irreducible, "primes": list(q.primes)}}
        print(json.dumps(out))
    else:
        print(analysis_table(a, details))
    if ns.plot:
        from .plots import counts_figure
        counts_figure(a).savefig(ns.plot, dpi=150)
    return 0


def _cmd_cusps(ns) -> int:
    g = geometry_from_args(ns)
    if ns.rho1 is None:
        raise GeometryError("rho1: missing (give --rho1 VALUE)")
    points = cusps(g, ns.rho1, threads=ns.workers or 1, timeout=ns.timeout)
    if ns.format == "json":
        out = {"rho1": ns.rho1, "cusps": [p.to_dict() for p in points]}
        if len(points) % 2:
            out["warning"] = ODD_WARNING
        print(json.dumps(out))
    else:
        print(cusps_table(g, ns.rho1, points))
    if ns.plot:
        from .plots import plot_slice
        plot_slice(g, ns.rho1, points=points).figure.savefig(ns.plot, dpi=150)
    return 0


def _cmd_verify(ns) -> int:
    from .verify import verify
    report = verify(geometry_from_args(ns), workers=ns.workers or 1, timeout=ns.timeout)
    print(report.table())
    return 0 if report.ok else 1


def _rho1_arg(text: str) -> str:
    try:
        parse_rho1(text)
    except GeometryError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _cmd_plot(ns) -> int:
    from . import plots
    g = geometry_from_args(ns)
    if ns.figure == "slice":
        fig = plots.plot_slice(g, ns.rho1).figure
    elif ns.figure == "counts":
        fig = plots.counts_figure(analyze(g, workers=ns.workers, timeout=ns.timeout))
    else:
        fig = plots.plot_curve(g, workers=ns.workers or 1, timeout=ns.timeout).figure
    fig.savefig(ns.output, dpi=150)
    print(ns.output)
    return 0


def _add_plot_command(sub) -> None:
    """``cuspcore plot slice|counts|curve GEOMETRY -o FILE.png|svg``."""
    p = sub.add_parser("plot", help="figures: a slice's singular curve and cusps, the count "
                                    "ladder, the cusp curve (PNG or SVG)")
    figures = p.add_subparsers(dest="figure", required=True, parser_class=OneLineParser)
    for name, help_ in (("slice", "singular curve of the slice rho1 in the (rho2, rho3) plane "
                                  "with its certified cusps"),
                        ("counts", "the number of cusps against rho1 (Table 3, drawn)"),
                        ("curve", "the cusp curve in joint space (3-D), traced from certified "
                                  "slices")):
        f = figures.add_parser(name, help=help_)
        _geometry_args(f)
        f.add_argument("-o", "--output", required=True, type=plot_file, metavar="FILE",
                       help="output file, e.g. .png or .svg")
        f.add_argument("--workers", type=workers_count, default=None,
                       help=f"msolve processes/threads (1 to {MAX_WORKERS})")
        f.add_argument("--timeout", type=positive_seconds, default=None,
                       help="seconds per msolve call")
        if name == "slice":
            f.add_argument("--rho1", required=True, type=_rho1_arg, metavar="Q",
                           help="leg length rho1 > 0 (exact)")
        f.set_defaults(func=_cmd_plot)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="cuspcore", description="Certified cusp points of 3-RPR manipulators")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    for name, fn, help_ in (("analyze", _cmd_analyze, "DV points and cusp count per interval"),
                            ("cusps", _cmd_cusps, "cusp configurations of one slice rho1"),
                            ("verify", _cmd_verify, "independent checks of the pipeline")):
        p = sub.add_parser(name, help=help_)
        _geometry_args(p)
        p.add_argument("--workers", type=workers_count, default=None,
                       help=f"msolve processes/threads (1 to {MAX_WORKERS})")
        p.add_argument("--timeout", type=positive_seconds, default=None,
                       help="seconds per msolve call")
        if name != "verify":
            p.add_argument("--format", choices=("table", "json"), default="table")
            p.add_argument("--plot", metavar="FILE.png", type=plot_file,
                           help="also save a plot (needs matplotlib)")
        if name == "analyze":
            p.add_argument("--details", action="store_true",
                           help="also P_sing's total degree and Q(rho1,t1)'s degree/irreducibility")
        if name == "cusps":
            p.add_argument("--rho1", metavar="Q", help="leg length rho1 > 0 (exact)")
        p.set_defaults(func=fn)
    _add_plot_command(sub)
    return parser


def main(argv=None) -> int:
    ns = build_parser().parse_args(argv)
    try:
        return ns.func(ns)
    except GeometryError as exc:
        print(f"cuspcore: error: {exc}", file=sys.stderr)
        return 2
    except (CertificationError, MsolveError) as exc:
        print(f"cuspcore: cannot certify: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    raise SystemExit(main())
