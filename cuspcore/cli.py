"""`cuspcore` command line: analyze, cusps, verify, family, motion, modes, plot.  Thin: parsing
and printing only.

Exit status (the same table as ``explore``'s; ``run_main`` maps what a command raises to it):

====  =======================================================================================
0     success
1     a check failed: ``cuspcore verify`` found a failing check
2     bad input, one line ``cuspcore: error: ...`` on stderr: a bad flag or geometry, or a
      file that cannot be written (an ``OSError``: missing permission, disk full, ...)
3     could not be certified, one line ``cuspcore: cannot certify: ...``: a
      ``CertificationError`` (incl. ``DegenerateGeometry``) or an ``MsolveError`` (incl.
      ``MsolveTimeout``); for ``verify``: the analysis of the geometry itself failed so
      (the report is printed; its other checks could not be compared with anything)
130   interrupted (Ctrl-C or SIGTERM), one line on stderr; msolve is stopped and no
      temporary file is left behind
====  =======================================================================================

A reader that closes the output early (``cuspcore ... | head``) ends the command quietly, with
exit status 0.  The argument types and ``run_main`` are shared with the ``explore`` command.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import select
import signal
import sys
import threading
from pathlib import Path

from . import msolve
from .analysis.counting import analyze, default_workers
from .analysis.cusp import cusps, parse_rho1
from .arith.exact import to_str
from .errors import CertificationError, GeometryError, MsolveError
from .model import PAPER_ROBOT, Geometry

ROBOTS = {"paper": PAPER_ROBOT}


class OneLineParser(argparse.ArgumentParser):
    """The argument parser of both CLIs (``cuspcore`` and ``explore``): a usage error is one
    line on stderr, ``PROG: error: MESSAGE (see PROG [SUB] --help)``, and exit status 2."""

    def error(self, message):
        prog = self.prog.split()[0]
        message = " ".join(str(message).split())
        self.exit(2, f"{prog}: error: {message} (see {self.prog} --help)\n")


def int_at_least(lo: int, at_most: int | None = None):
    """argparse type: an integer >= ``lo`` (and <= ``at_most`` when given)."""
    if at_most is not None:
        what = f"an integer from {lo} to {at_most}"
    else:
        what = "a positive integer" if lo == 1 else f"an integer >= {lo}"

    def parse(text: str) -> int:
        # ASCII digits only, as every number of both CLIs: int() also takes '٢', '1_0', ' 2'
        if not re.fullmatch(r"[+-]?[0-9]+", text):
            raise argparse.ArgumentTypeError(f"expected {what} (ASCII digits), got {text!r}")
        value = int(text)
        if value < lo or (at_most is not None and value > at_most):
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        return value
    return parse


positive_int = int_at_least(1)


MAX_WORKERS = 256      # msolve threads; measured: -t 4096 hangs, -t 100000 crashes


def workers_count(text: str) -> int:
    """argparse type of every ``--workers`` of both CLIs: how many CPUs work at once (msolve
    threads, or analyses run at once, each single-threaded), 1 to MAX_WORKERS."""
    value = positive_int(text)
    if value > MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"at most {MAX_WORKERS} (more workers than cores "
                                         f"only slow the work down), got {value}")
    return value


def workers_help(what: str, default: str = "the idle cores") -> str:
    """The help text of a ``--workers`` flag: ``what`` works at once, its bounds, its default."""
    return f"CPUs working at once: {what} (1 to {MAX_WORKERS}; default: {default})"


_SECONDS = re.compile(r"\+?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def positive_seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0 (an ASCII decimal)."""
    value = float(text) if _SECONDS.fullmatch(text) else None
    if value is None or not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def check_writable(path: Path, text: str) -> None:
    """Raise ``argparse.ArgumentTypeError`` unless ``path`` can be written now: not a directory,
    not a dangling symbolic link, in an existing directory, and a file this process can create
    (or open for writing) there.  The test creates the file and removes it again (an existing
    file is opened for appending and left as it was): permission bits are not enough (root,
    /proc, read-only mounts)."""
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a directory")
    if path.is_symlink() and not path.exists():
        raise argparse.ArgumentTypeError(f"{text}: is a dangling symbolic link (to "
                                         f"{os.readlink(path)!r})")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such directory {str(path.parent)!r}")
    try:
        if path.exists():
            with open(path, "ab"):
                pass
        else:
            os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
            os.unlink(path)
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"{text}: not writable ({exc.strerror})") from None


def plot_file(text: str) -> Path:
    """argparse type: a file matplotlib can write, checked before anything is computed
    (``check_writable``, and an extension that names a format matplotlib knows)."""
    path = Path(text)
    try:
        from matplotlib.backend_bases import FigureCanvasBase
    except ImportError:
        raise argparse.ArgumentTypeError("plots need matplotlib, a dependency of "
                                         "cusp-explorer missing here "
                                         "(pip install matplotlib)") from None
    formats = FigureCanvasBase.get_supported_filetypes()
    ext = path.suffix.lower().lstrip(".")
    if ext not in formats:
        raise argparse.ArgumentTypeError(f"{text}: the extension must name an image format "
                                         f"({', '.join('.' + f for f in sorted(formats))})")
    check_writable(path, text)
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
             f"Discriminant variety w.r.t. rho1: {len(a.dv_points)} points rho1 > 0 "
             "(isolating interval width in brackets)", ""]
    lines.append(f"  {'rho1 interval':>39}  {'sample':>16}  cusps")
    for iv in a.intervals:
        span = f"]{_fmt(iv.lo_float)}, {_fmt(iv.hi_float)}["
        lines.append(f"  {span:>39}  {to_str(iv.sample):>16}  {iv.cusps:5d}")
    lines += ["", "  DV points:"]
    for i, p in enumerate(a.dv_points, 1):
        note = (f"  ({p.solutions} DV solutions with rho1 equal to 2^-512)"
                if p.solutions > 1 else "")
        lines.append(f"  {i:3d}. {p.value:.12f}   [width {float(p.hi - p.lo):.1e}]{note}")
    lines += ["", f"max cusps: {a.max_cusps}"]
    if details:
        ps, q = details
        lines += ["", "Structural facts (elimination modulo primes " +
                  ", ".join(map(str, ps.primes)) + "; Monte-Carlo, see cuspcore.checks.facts):",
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
        from .checks.facts import cusp_eliminant, singular_surface
        workers = ns.workers or default_workers()
        details = (singular_surface(g, workers=workers), cusp_eliminant(g, workers=workers))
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
        from .display.plots import counts_figure
        counts_figure(a).savefig(ns.plot, dpi=150)
    return 0


def _cmd_cusps(ns) -> int:
    g = geometry_from_args(ns)
    if ns.rho1 is None:
        raise GeometryError("rho1: missing (give --rho1 VALUE)")
    points = cusps(g, ns.rho1, workers=ns.workers or 1, timeout=ns.timeout)
    if ns.format == "json":
        out = {"rho1": ns.rho1, "cusps": [p.to_dict() for p in points]}
        if len(points) % 2:
            out["warning"] = ODD_WARNING
        print(json.dumps(out))
    else:
        print(cusps_table(g, ns.rho1, points))
    if ns.plot:
        from .display.plots import plot_slice
        plot_slice(g, ns.rho1, points=points).figure.savefig(ns.plot, dpi=150)
    return 0


def animation_file(text: str) -> Path:
    """argparse type of ``--animate``: a .gif in a writable directory (checked first)."""
    path = Path(text)
    if path.suffix.lower() != ".gif":
        raise argparse.ArgumentTypeError(f"{text}: the extension must be .gif (the animation is a GIF)")
    check_writable(path, text)
    try:
        import PIL  # noqa: F401  (matplotlib's PillowWriter; Pillow is a matplotlib dependency)
    except ImportError:
        raise argparse.ArgumentTypeError("--animate needs Pillow (pip install pillow)") from None
    return path


def design_arg(text: str, mirror: bool) -> Geometry:
    """A design given as ``A2x=Q,A3x=Q,A3y=Q,d1=Q,d2=Q,d3=Q`` (exact values) or a robot's name."""
    if text.strip() in ROBOTS:
        g = ROBOTS[text.strip()]
        return g.platform_mirror() if mirror else g
    fields = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in Geometry.FIELDS or name in fields:
            raise GeometryError(f"{item.strip()!r}: expected each of "
                                + ", ".join(f"{f}=Q" for f in Geometry.FIELDS) + " once, or "
                                + " | ".join(sorted(ROBOTS)))
        fields[name] = value.strip()
    missing = [f for f in Geometry.FIELDS if f not in fields]
    if missing:
        raise GeometryError(f"{missing[0]}: missing (give all of {', '.join(Geometry.FIELDS)})")
    return Geometry(**fields, sigma=-1 if mirror else 1)


def _cmd_family(ns) -> int:
    from .family import family, family_table
    g0, g1 = (design_arg(ns.from_, ns.mirror), design_arg(ns.to_, ns.mirror))
    fam = family(g0, g1, workers=ns.workers or 1, timeout=ns.timeout,
                 exact_segments=ns.exact_segments, tubes=ns.tubes)
    print(json.dumps(fam.to_dict(), indent=2) if ns.format == "json" else family_table(fam))
    if ns.plot:
        from .display.family_plots import plot_family
        plot_family(fam).figure.savefig(ns.plot, dpi=150)
    return 0


def _cmd_motion(ns) -> int:
    from .motion import motion, motions, motions_table
    if ns.all and (ns.plot or ns.animate):
        raise GeometryError("--plot and --animate draw one motion: give --cusp K, not --all")
    g = geometry_from_args(ns)
    points = cusps(g, ns.rho1, workers=ns.workers or 1, timeout=ns.timeout)
    if ns.all:
        if not points:
            # as with --cusp K and `cuspcore modes`: nothing to move around is bad input
            raise GeometryError(f"rho1: the slice rho1={ns.rho1} has no cusps (a motion goes "
                                "around one of the slice's cusps)")
        found = motions(g, ns.rho1, points=points, timeout=ns.timeout)
        if ns.format == "json":
            print(json.dumps([m.to_dict() for m in found]))
        else:
            print(motions_table(found))
        refused = [m.cusp_index for m in found if not m.certified]
        if refused:
            # every cusp was tried and is in the output; the status says not all are certified
            raise CertificationError(f"no certified motion around cusp(s) "
                                     f"{', '.join(f'#{k}' for k in refused)} (reasons above)")
        return 0
    m = motion(g, ns.rho1, ns.cusp, points=points, timeout=ns.timeout)   # CertificationError: 3
    if ns.format == "json":
        print(json.dumps(m.to_dict()))
    else:
        print(m.table())
    if ns.plot:
        from matplotlib.figure import Figure

        from .display.motion_plots import plot_motion_slice, plot_workspace
        fig = Figure(figsize=(15, 5.4), layout="constrained")
        a, z, w = fig.subplots(1, 3, width_ratios=[1.25, 1, 1.1])
        plot_motion_slice(m, ax=a, points=points, zoom_ax=z)
        plot_workspace(m, ax=w)
        fig.savefig(ns.plot, dpi=150)
    if ns.animate:
        from .display.motion_plots import animate_motion
        animate_motion(m, ns.animate)
    return 0


def _cmd_modes(ns) -> int:
    from .motion import mode_graph
    g = geometry_from_args(ns)
    points = cusps(g, ns.rho1, workers=ns.workers or 1, timeout=ns.timeout)
    graph = mode_graph(g, ns.rho1, at=ns.at, points=points, cusps=ns.cusp, timeout=ns.timeout)
    print(json.dumps(graph.to_dict()) if ns.format == "json" else graph.table())
    return 0


def _slice_args(p, command: str) -> None:
    """The options of the commands on one slice of joint space (motion, modes)."""
    p.add_argument("--rho1", required=True, type=_rho1_arg, metavar="Q",
                   help="leg length rho1 > 0 (exact)")
    p.add_argument("--workers", type=workers_count, default=None, metavar="N",
                   help=WORKERS_HELP[command])
    p.add_argument("--timeout", type=positive_seconds, default=None, metavar="SECONDS",
                   help="seconds per msolve call")
    p.add_argument("--format", choices=("table", "json"), default="table")


def _leg_lengths_arg(text: str) -> tuple[str, str]:
    parts = text.split(",")
    if len(parts) != 2 or not all(p.strip() for p in parts):
        raise argparse.ArgumentTypeError(f"expected RHO2,RHO3 (two exact values), got {text!r}")
    return parts[0].strip(), parts[1].strip()


_ANALYZE_FAILED = "analyze failed: "


def _uncertified_kinds() -> set[str]:
    """Names of the exceptions that mean "could not be certified" (exit status 3)."""
    kinds, todo = set(), [CertificationError, MsolveError]
    while todo:
        cls = todo.pop()
        kinds.add(cls.__name__)
        todo.extend(cls.__subclasses__())
    return kinds


def uncertified(report) -> str | None:
    """Why the analysis of the verified geometry itself could not be certified, or None.

    ``cuspcore.checks.verify`` turns every failure into a failed check: the analysis of the geometry
    is the first parity check, ``parity sigma=S`` (the platform mirror's says so in its name),
    whose detail is then ``analyze failed: TYPE: message``.  A TYPE among CertificationError,
    MsolveError and their subclasses means that nothing could be checked: exit status 3."""
    kinds = _uncertified_kinds()
    for c in report.checks:
        if c.passed or not c.name.startswith("parity sigma=") or "mirror" in c.name:
            continue
        if c.detail.startswith(_ANALYZE_FAILED):
            failure = c.detail[len(_ANALYZE_FAILED):]
            if failure.split(":", 1)[0].strip() in kinds:
                return failure
    return None


def _cmd_verify(ns) -> int:
    from .checks.verify import verify
    report = verify(geometry_from_args(ns), workers=ns.workers or 1, timeout=ns.timeout)
    print(report.table())
    if report.ok:
        return 0
    failure = uncertified(report)
    if failure is not None:
        _say("cuspcore", "cannot certify", f"the analysis of the geometry failed: {failure}")
        return 3
    return 1


def _rho1_arg(text: str) -> str:
    try:
        parse_rho1(text)
    except GeometryError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _cmd_plot(ns) -> int:
    from .display import plots
    g = geometry_from_args(ns)
    if ns.figure == "slice":
        points = cusps(g, ns.rho1, workers=ns.workers or 1, timeout=ns.timeout)
        fig = plots.plot_slice(g, ns.rho1, points=points).figure
    elif ns.figure == "counts":
        fig = plots.counts_figure(analyze(g, workers=ns.workers, timeout=ns.timeout))
    else:
        fig = plots.plot_curve(g, workers=ns.workers or 1, timeout=ns.timeout).figure
    fig.savefig(ns.output, dpi=150)
    print(ns.output)
    return 0


WORKERS_HELP = {
    "analyze": workers_help("msolve threads, also the slices solved at once"),
    "cusps": workers_help("msolve threads of the slice solve", "1"),
    "verify": workers_help("analyses of the geometry and its transforms run at once, "
                           "each with one msolve thread", "1"),
    "slice": workers_help("msolve threads of the slice solve", "1"),
    "counts": workers_help("msolve threads, also the slices solved at once"),
    "curve": workers_help("msolve threads of the DV solve", "1"),
    "motion": workers_help("msolve threads of the slice solve", "1"),
    "modes": workers_help("msolve threads of the slice solve", "1"),
    "family": workers_help("msolve threads of each exact analysis", "1"),
}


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
        f.add_argument("--workers", type=workers_count, default=None, metavar="N",
                       help=WORKERS_HELP[name])
        f.add_argument("--timeout", type=positive_seconds, default=None,
                       metavar="SECONDS", help="seconds per msolve call")
        if name == "slice":
            f.add_argument("--rho1", required=True, type=_rho1_arg, metavar="Q",
                           help="leg length rho1 > 0 (exact)")
        f.set_defaults(func=_cmd_plot)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="cuspcore", description="Certified cusp points of 3-RPR manipulators",
                           epilog="exit status: 0 ok, 1 a check failed, 2 bad input, "
                                  "3 could not be certified, 130 interrupted")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    for name, fn, help_ in (("analyze", _cmd_analyze, "DV points and cusp count per interval"),
                            ("cusps", _cmd_cusps, "cusp configurations of one slice rho1"),
                            ("verify", _cmd_verify, "independent checks of the pipeline")):
        p = sub.add_parser(name, help=help_)
        _geometry_args(p)
        p.add_argument("--workers", type=workers_count, default=None, metavar="N",
                       help=WORKERS_HELP[name])
        p.add_argument("--timeout", type=positive_seconds, default=None,
                       metavar="SECONDS", help="seconds per msolve call")
        if name != "verify":
            p.add_argument("--format", choices=("table", "json"), default="table")
            p.add_argument("--plot", metavar="FILE.png", type=plot_file,
                           help="also save a plot")
        if name == "analyze":
            p.add_argument("--details", action="store_true",
                           help="also P_sing's total degree and Q(rho1,t1)'s degree/irreducibility")
        if name == "cusps":
            p.add_argument("--rho1", metavar="Q", help="leg length rho1 > 0 (exact)")
        p.set_defaults(func=fn)
    p = sub.add_parser("family", help="where the count ladder changes along the segment "
                                      "between two designs: certified events, exact segments")
    for end, t in (("from", 0), ("to", 1)):
        p.add_argument(f"--{end}", dest=f"{end}_", required=True,
                       metavar="A2x=Q,...,d3=Q|paper",
                       help=f"the design at t = {t} (exact values), or a named robot")
    p.add_argument("--mirror", action="store_true", help="both ends with sigma = -1")
    p.add_argument("--workers", type=workers_count, default=None, metavar="N",
                   help=WORKERS_HELP["family"])
    p.add_argument("--timeout", type=positive_seconds, default=None, metavar="SECONDS",
                   help="seconds for the whole family (exit 3 when they run out; default: no "
                        "limit)")
    p.add_argument("--exact-segments", action="store_true",
                   help="an exact analysis inside every segment instead of the ladders by "
                        "arithmetic (slower; the way before the arithmetic, for comparison)")
    p.add_argument("--tubes", action="store_true",
                   help="also certify a tube of boxes along every DV point, to prove the order "
                        "of the DV points on each segment (order_certified; 2.5 to 7 times "
                        "slower)")
    p.add_argument("--format", choices=("table", "json"), default="table")
    p.add_argument("--plot", metavar="FILE.png", type=plot_file,
                   help="also save the DV points against t, events numbered")
    p.set_defaults(func=_cmd_family)
    p = sub.add_parser("motion", help="a certified assembly-mode changing motion: a loop "
                                      "around one cusp of the slice rho1, free of singularities")
    _geometry_args(p)
    _slice_args(p, "motion")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--cusp", type=positive_int, metavar="K",
                       help="the K-th cusp of the slice, numbered as `cuspcore cusps` lists them")
    which.add_argument("--all", action="store_true",
                       help="a motion around every cusp of the slice: one table (or JSON list), "
                            "each cusp certified or refused with the reason (exit 3 if any is "
                            "refused)")
    p.add_argument("--plot", metavar="FILE.png", type=plot_file,
                   help="also save the slice with the loop and the robot at poses along it "
                        "(with --cusp)")
    p.add_argument("--animate", metavar="FILE.gif", type=animation_file,
                   help="also save an animation of the robot along the loop (GIF; with --cusp)")
    p.set_defaults(func=_cmd_motion)
    p = sub.add_parser("modes", help="the assembly modes at one leg-length point of the slice "
                                     "rho1 and which of them the loops around its cusps join "
                                     "(certified motions)")
    _geometry_args(p)
    _slice_args(p, "modes")
    p.add_argument("--at", type=_leg_lengths_arg, metavar="RHO2,RHO3",
                   help="the leg lengths (exact) where the modes are compared (default: a "
                        "point with the most modes near the cusps, chosen in floats)")
    p.add_argument("--cusp", type=positive_int, action="append", metavar="K",
                   help="use only the loop around cusp K (repeatable; default: every cusp)")
    p.set_defaults(func=_cmd_modes)
    _add_plot_command(sub)
    return parser


# --------------------------------------------------------------------------------------------
# exit statuses, shared with ``explore``

def _say(prog: str, what: str, message) -> None:
    """One line on stderr: ``PROG: WHAT: MESSAGE`` (whitespace of the message collapsed)."""
    print(f"{prog}: {what}: {' '.join(str(message).split())}", file=sys.stderr)


def _stdout_gone() -> bool:
    """Whether stdout's reader has gone (poll reports an error on the pipe); True when this
    cannot be told (no file descriptor, no poll)."""
    try:
        fd = sys.stdout.fileno()
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (AttributeError, ValueError, OSError):
        return True


def _silence_stdout() -> None:
    """The Python docs' recipe for SIGPIPE: point stdout at devnull so that the interpreter's
    last flush does not fail again."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, ValueError, OSError):
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def _sigterm_as_interrupt() -> None:
    """SIGTERM raises KeyboardInterrupt in the main thread, after killing msolve (threads
    waiting for it then stop at once): ``finally`` blocks and ``with`` blocks run, rows already
    computed are written, temporary directories are removed.  Only from the main thread (where
    Python allows signal handlers)."""
    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum, frame):
        msolve.kill_running()
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, handler)


def run_main(prog: str, command, *, bad_input: tuple = (), interrupted="interrupted") -> int:
    """``command()`` (parses the arguments and runs; returns 0 or 1) with what it raises mapped
    to the exit status of both CLIs: ``bad_input`` exceptions and OSError -> 2 (one line
    ``PROG: error: ...``), CertificationError and MsolveError -> 3 (one line
    ``PROG: cannot certify: ...``), KeyboardInterrupt -> 130 (one line ``PROG: INTERRUPTED``;
    ``interrupted`` is a text or a function returning it).  A closed stdout (``| head``) ends
    quietly with 0, as the Python docs advise for SIGPIPE: the reader chose to stop.  SIGTERM
    (a batch system, ``timeout``) is an interrupt too: the running msolve processes are killed
    and every temporary directory is removed on the way out."""
    _sigterm_as_interrupt()
    try:
        try:
            return command()
        except BrokenPipeError as exc:
            if not _stdout_gone():          # another pipe (a subprocess, a socket) broke
                _say(prog, "error", exc)
                return 2
            raise
        except bad_input as exc:
            _say(prog, "error", exc)
            return 2
        except (CertificationError, MsolveError) as exc:
            _say(prog, "cannot certify", exc)
            return 3
        except OSError as exc:              # cannot write a file, disk full, permissions, ...
            _say(prog, "error", exc)
            return 2
        except KeyboardInterrupt:
            note = interrupted() if callable(interrupted) else interrupted
            print(f"{prog}: {note}", file=sys.stderr)
            return 130
        finally:
            if sys.stdout is not None:
                sys.stdout.flush()          # a closed pipe shows here when the output is short
    except BrokenPipeError:
        _silence_stdout()
        return 0


def main(argv=None) -> int:
    """Entry point of the ``cuspcore`` console script; returns the exit status (module
    docstring)."""
    def command() -> int:
        ns = build_parser().parse_args(argv)
        return ns.func(ns)
    return run_main("cuspcore", command, bad_input=(GeometryError,))


if __name__ == "__main__":
    raise SystemExit(main())
