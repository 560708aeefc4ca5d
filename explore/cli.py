"""The ``explore`` command: run | search | map | families | records | top | summary | verify |
report.

Exit status (the same table as ``cuspcore``'s; ``cuspcore.cli.run_main`` maps what a command
raises to it):

====  =======================================================================================
0     success
1     a check failed: ``explore verify`` or ``explore records`` found a failure
2     bad input, one line ``explore: error: ...`` on stderr: a bad flag, spec or results
      directory, a busy store, an unreachable dask scheduler, or a file that cannot be
      written (an ``OSError``: missing permission, disk full, ...)
3     could not be certified, one line ``explore: cannot certify: ...``: a
      ``CertificationError`` (incl. ``DegenerateGeometry``) or an ``MsolveError`` (incl.
      ``MsolveTimeout``) that escaped a command (study rows record theirs instead)
130   interrupted (Ctrl-C or SIGTERM, any command), one line on stderr; the rows
      already computed are stored: run again to resume
====  =======================================================================================

A reader that closes the output early (``explore top DIR | head -1``) ends the command
quietly, with exit status 0.  ``--format`` is ``table`` (the default) or ``json`` everywhere,
plus ``csv`` for ``top``.  ``--workers`` is always how many CPUs work at once (1 to 256).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
import warnings
from pathlib import Path

from cuspcore.cli import (OneLineParser, int_at_least, plot_file, positive_int, positive_seconds,
                          run_main, workers_count, workers_help)

from .search.spec import MAX_BUDGET

__all__ = ["main"]

MAX_SEED = 2**32 - 1        # numpy's random_state (the sample of ``verify``)


class BadInput(Exception):
    """Reported as one line with exit status 2."""


def _engine_options(r):
    """The options of every command that evaluates designs (run, search, map, families)."""
    r.add_argument("--workers", type=workers_count, metavar="N",
                   help=workers_help("designs analysed at once, each by one single-threaded "
                                     "msolve process; with --scheduler the cluster's own "
                                     "workers count instead", "the spec's workers, itself 2 "
                                     "by default"))
    r.add_argument("--backend", choices=["joblib", "dask"], help="default: the spec's (joblib)")
    r.add_argument("--scheduler", metavar="ADDRESS",
                   help="dask scheduler address (implies --backend dask; without it dask starts "
                        "a local cluster)")
    r.add_argument("--worker-wait", type=positive_seconds, default=None, metavar="SECONDS",
                   help="dask: stop (exit 2, unrun designs left for the next run) when no "
                        "worker has been connected for this long (default 120)")
    r.add_argument("--connect-timeout", type=positive_seconds, default=None, metavar="SECONDS",
                   help="dask: seconds to reach the scheduler (default 30)")
    r.add_argument("--results", default="results", metavar="DIR",
                   help="parent directory of the dataset (default: results -> results/NAME)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")


def _common_run_options(r):
    """The options that `run` and `search` share."""
    _engine_options(r)
    r.add_argument("--top", type=int_at_least(0), default=5, metavar="N",
                   help="print the N best geometries at the end (default 5; 0: none)")
    r.add_argument("--retry", nargs="?", const="all", choices=["all", "error", "timeout"],
                   help="recompute the stored failed rows (error and timeout, or one kind) with "
                        "the spec's current timeout, replacing them")


def _parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="explore", description="Design-space studies of 3-RPR manipulators "
                      "(certified cusp counts by cuspcore).",
                      epilog="exit status: 0 ok, 1 a check failed, 2 bad input, "
                             "3 could not be certified, 130 interrupted")
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    r = sub.add_parser("run", help="run or resume a study (TOML spec)")
    r.add_argument("spec", help="study file, e.g. studies/quickstart.toml")
    _common_run_options(r)
    se = sub.add_parser("search", help="search for many-cusp designs (a study file with a "
                        "[search] table)")
    se.add_argument("spec", help="study file with a [search] table, e.g. "
                    "studies/search_many_cusps.toml")
    se.add_argument("--budget", type=int_at_least(1, MAX_BUDGET), metavar="N",
                    help=f"designs this run evaluates (1 to {MAX_BUDGET}; default: the spec's "
                         "search.budget)")
    se.add_argument("--storage", metavar="URL", help="optuna storage, any SQLAlchemy URL "
                    "(default: sqlite in the results directory; share one to search together)")
    _common_run_options(se)
    mp = sub.add_parser("map", help="chart max_cusps over a plane of two design parameters (a "
                        "study file with a [map] table)")
    mp.add_argument("spec", help="study file with a [map] table, e.g. studies/map_record14.toml")
    mp.add_argument("--plot", type=plot_file, metavar="FILE",
                    help="also draw the chart (PNG or SVG, by the extension)")
    mp.add_argument("--query", metavar="X=V,Y=W",
                    help="what the stored map says at one point (its region, count and how it "
                         "is known, the nearest boundary vertex); computes nothing")
    mp.add_argument("--verify", action="store_true",
                    help="with --query: also an exact analysis at the point, and whether it agrees")
    mp.add_argument("--format", choices=["table", "json"], default="table",
                    help="with --query: text or JSON")
    _engine_options(mp)
    fa = sub.add_parser("families", help="follow the DV points along segments of designs and "
                        "certify where the count changes (a study file with a [families] table)")
    fa.add_argument("spec", help="study file with a [families] table, e.g. "
                    "studies/families_record14.toml")
    fa.add_argument("--format", choices=["table", "json"], default="table")
    _engine_options(fa)
    rec = sub.add_parser("records", help="the best certified witness of each max_cusps value, "
                         "re-verified with an independent proof")
    rec.add_argument("results", nargs="+", help="one or more datasets")
    rec.add_argument("--per-value", type=positive_int, default=1, metavar="K",
                     help="witnesses per max_cusps value (default 1)")
    rec.add_argument("--min-cusps", type=int_at_least(0), default=0, metavar="N",
                     help="only values of max_cusps >= N (an integer >= 0; default 0)")
    rec.add_argument("--no-verify", action="store_true",
                     help="skip cuspcore verify (the Krawczyk proof and the direct solve stay)")
    rec.add_argument("--format", choices=["table", "json"], default="table")
    t = sub.add_parser("top", help="the geometries with the most cusps")
    t.add_argument("results", help="a study's dataset, e.g. results/quickstart")
    t.add_argument("-n", type=positive_int, default=10, metavar="N", help="how many (default 10)")
    t.add_argument("--format", choices=["table", "csv", "json"], default="table")
    s = sub.add_parser("summary", help="counts by status, max_cusps distribution, timings")
    s.add_argument("results")
    s.add_argument("--format", choices=["table", "json"], default="table")
    v = sub.add_parser("verify", help="re-verify a random sample of ok rows with cuspcore.checks.verify")
    v.add_argument("results")
    which = v.add_mutually_exclusive_group()
    which.add_argument("--sample", type=positive_int, default=20, metavar="N",
                       help="ok rows to check, drawn at random (default 20)")
    which.add_argument("--all", action="store_true",
                       help="re-establish every row: each ok row by a fresh analysis and "
                            "cuspcore.checks.verify, each invalid row by cuspcore refusing it again")
    v.add_argument("--seed", type=int_at_least(0, MAX_SEED), default=0, metavar="S",
                   help=f"seed of the sample (0 to {MAX_SEED}; default 0)")
    v.add_argument("--workers", type=workers_count, default=2, metavar="N",
                   help=workers_help("rows checked at once, each single-threaded; 1 checks "
                                     "them in this process", "2"))
    v.add_argument("--no-compare", action="store_true",
                   help="skip comparing each stored row with a fresh cuspcore.analyze")
    rp = sub.add_parser("report", help="one self-contained HTML report of a study (figures "
                                       "embedded; opens from disk)")
    rp.add_argument("results", help="a study's dataset, e.g. results/quickstart")
    rp.add_argument("-o", "--output", metavar="DIR",
                    help="directory of NAME-report.html (default: the results directory)")
    rp.add_argument("--top", type=positive_int, default=10, metavar="N",
                    help="designs in the top table (default 10)")
    rp.add_argument("--figures", type=int_at_least(0), default=3, metavar="K",
                    help="top designs re-analysed (certified) and drawn (default 3)")
    rp.add_argument("--workers", type=workers_count, default=None, metavar="N",
                    help=workers_help("msolve threads of each re-analysis"))
    return p


@contextlib.contextmanager
def _warnings_as_lines():
    """DatasetWarnings raised inside the block printed as ``explore: warning: ...`` lines (the
    message names the file and what was left out), not as Python's two-line warnings."""
    from .dataset.store import DatasetWarning
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DatasetWarning)
        try:
            yield
        finally:
            for w in caught:
                if issubclass(w.category, DatasetWarning):
                    print(f"explore: warning: {w.message}", file=sys.stderr)
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _load(path: str):
    """The dataset's verified rows; what cannot be used is one warning line each on stderr."""
    from .dataset.frames import load
    from .dataset.store import DatasetWarning
    if not Path(path).is_dir():
        raise BadInput(f"{path}: no such results directory")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DatasetWarning)      # printed below, one line each
        df = load(path)
    for line in df.attrs["problems"]:
        print(f"explore: warning: {line}", file=sys.stderr)
    if df.empty:
        raise BadInput(f"{path}: no rows stored yet")
    return df


def _format_top(df) -> str:
    import pandas as pd
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        # widths go down to 1e-11: significant digits, not a fixed number of decimals
        width = {"width": lambda x: f"{x:.3g}"} if "width" in df else {}
        # stored values, checked for corruption only: `explore verify --all` re-establishes them
        shown = df.rename(columns={"max_cusps": "max_cusps(stored)"})
        return shown.to_string(index=False, float_format=lambda x: f"{x:.3f}", formatters=width)


def _dask_options(a) -> dict:
    """--worker-wait and --connect-timeout (checked by their type, positive_seconds)."""
    out = {"quiet": True}
    for key, value in (("wait", a.worker_wait), ("connect_timeout", a.connect_timeout)):
        if value is not None:
            out[key] = value
    return out


def _print_run(report, a) -> int:
    """The run's summary line, then its best designs."""
    from .dataset.frames import top
    print(report.line())
    if a.top > 0:
        best = top(_load(str(report.path)), a.top)
        if len(best):
            print(_format_top(best))
    return 0


def cmd_run(a) -> int:
    from .engine.run import run_study
    return _print_run(run_study(a.spec, results=a.results, workers=a.workers,
                                backend=a.backend, scheduler=a.scheduler,
                                progress=not a.no_progress, retry=a.retry,
                                dask_options=_dask_options(a)), a)


def cmd_search(a) -> int:
    from .search.run import run_search
    return _print_run(run_search(a.spec, results=a.results, storage=a.storage,
                                 budget=a.budget, workers=a.workers, backend=a.backend,
                                 scheduler=a.scheduler, progress=not a.no_progress,
                                 retry=a.retry, dask_options=_dask_options(a)), a)


def cmd_map(a) -> int:
    if a.query is not None:
        return _map_query(a)
    if a.verify:
        raise SystemExit("explore map: --verify goes with --query")
    from .map.run import run_map
    report = run_map(a.spec, results=a.results, workers=a.workers, backend=a.backend,
                     scheduler=a.scheduler, progress=not a.no_progress,
                     dask_options=_dask_options(a))
    print(report.line())
    for note in report.drawn.notes if report.drawn is not None else ():
        print(f"  {note}")       # what the map leaves out or does not prove, line by line
    if a.plot:
        from .reports.map_chart import map_figure, regions_figure
        from .map.boundaries import load_boundaries
        from .map.regions import load_regions
        from .map.spec import load_map
        spec = load_map(a.spec)
        with _warnings_as_lines():
            boundaries, regions = load_boundaries(report.path), load_regions(report.path)
        fig = (regions_figure(spec, regions, boundaries) if spec.method == "boundaries"
               else map_figure(spec, _load(str(report.path)), boundaries))
        fig.savefig(a.plot, dpi=200)
        print(a.plot)
    return 0


def _map_query(a) -> int:
    """``explore map FILE --query``: the stored answer (exit 2 when there is no stored map)."""
    import json
    from pathlib import Path
    from .map.query import MapNotDrawn, format_query, parse_point, query
    from .map.spec import load_map
    m = load_map(a.spec)
    try:
        point = parse_point(a.query, m)
    except ValueError as exc:
        raise BadInput(str(exc)) from None          # bad input: one line, exit 2
    try:
        answer = query(Path(a.results) / m.study.name, m, point, verify=a.verify,
                       timeout=m.study.timeout)
    except MapNotDrawn as exc:
        print(f"explore map: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(answer, indent=2) if a.format == "json" else format_query(answer))
    return 0 if answer.get("verified", True) is not False else 1


def families_table(rows, start: dict) -> str:
    """One line per family: the end (what differs from the start), its status, its events
    (certified / found) and max_cusps at both ends and along it."""
    from .study.spec import FIELDS
    lines = [f"{'#':>3}  {'to':34s}  {'status':7s}  events  max_cusps from -> to  (min..max)"]
    for n, r in enumerate(rows, 1):
        moved = ", ".join(f"{f}={r['to_' + f]}" for f in FIELDS
                          if r["to_" + f] != start[f]) or "(same)"
        if r["status"] == "ok":
            what = (f"{r['n_certified']:>2}/{r['n_events']:<3}  {r['max_cusps_from']:>4} -> "
                    f"{r['max_cusps_to']:<4}  ({r['max_cusps_min']}..{r['max_cusps_max']})")
        else:
            what = (r["error"] or "")[:60]
        lines.append(f"{n:3d}  {moved[:34]:34s}  {r['status']:7s}  {what}")
    return "\n".join(lines)


def cmd_families(a) -> int:
    import json

    from .family.run import run_families
    from .family.spec import load_families_spec
    from .study.design import exact_str
    spec = load_families_spec(a.spec)
    report = run_families(spec, results=a.results, workers=a.workers, backend=a.backend,
                          scheduler=a.scheduler, progress=not a.no_progress,
                          dask_options=_dask_options(a))
    rows = report.rows
    if a.format == "json":
        print(json.dumps([{**r, "events": json.loads(r["events"] or "null"),
                           "segments": json.loads(r["segments"] or "null")} for r in rows]))
    else:
        print(families_table(rows, {f: exact_str(v) for f, v in spec.start.items()}))
        print(report.line())
    return 0


def cmd_records(a) -> int:
    from .reports.records import find_records, format_records
    for path in a.results:
        if not Path(path).is_dir():
            raise BadInput(f"{path}: no such results directory")
    frames = [_load(path) for path in a.results]
    records = find_records(frames, per_value=a.per_value, min_cusps=a.min_cusps,
                           verify=not a.no_verify)
    if not records:
        at_least = f" with max_cusps >= {a.min_cusps}" if a.min_cusps else ""
        raise BadInput(f"{', '.join(a.results)}: no ok rows{at_least}: no record to check")
    if a.format == "json":
        print(json.dumps([r.to_dict() for r in records], indent=2))
    else:
        print(format_records(records))
    return 0 if all(r.ok for r in records) else 1


def cmd_top(a) -> int:
    from .dataset.frames import top
    best = top(_load(a.results), a.n)
    if a.format == "csv":
        print(best.to_csv(index=False), end="")
    elif a.format == "json":
        print(best.to_json(orient="records"))
    else:
        print(_format_top(best))
    return 0


def cmd_summary(a) -> int:
    from .dataset.frames import format_summary, summary
    s = summary(_load(a.results))
    print(json.dumps(s, indent=2) if a.format == "json" else format_summary(s))
    return 0


def cmd_verify(a) -> int:
    from .reports.reverify import refused_again, verify_rows
    df = _load(a.results)
    ok = df[df["status"] == "ok"]
    if ok.empty and not a.all:
        raise BadInput(f"{a.results}: no ok rows to verify")
    sample = ok if a.all else ok.sample(n=min(a.sample, len(ok)), random_state=a.seed)
    sample = sample.sort_values("sample_index")
    failures = 0
    for gid, good, text in verify_rows(sample, workers=a.workers, compare=not a.no_compare):
        print(f"== {gid}: {'ok' if good else 'FAILED'}")
        print(text, flush=True)
        failures += not good
    summary = (f"verified {len(sample)} of {len(ok)} ok rows: {len(sample) - failures} ok, "
               f"{failures} failed")
    if a.all:
        invalid = df[df["status"] == "invalid"]
        wrong = [gid for gid, why in refused_again(invalid) if why is not None]
        for gid in wrong:
            print(f"== {gid}: FAILED\nstored as invalid, but cuspcore accepts this geometry")
        failures += len(wrong)
        unproven = int(df["status"].isin(["error", "timeout"]).sum())
        summary += (f"; {len(invalid) - len(wrong)} of {len(invalid)} invalid rows refused "
                    f"again; {unproven} error/timeout rows claim no result (not re-run)")
    print(summary)
    failures += _verify_boundaries(a.results, df, a.sample, a.seed)
    return 1 if failures else 0


def _verify_boundaries(results: str, df, sample: int, seed) -> int:
    """A map's boundaries checked (printed; the number of failures): a map drawn from its
    boundaries against fresh analyses (its regions, ``sample`` of its vertices); a quadtree
    map's boundary points against its verified rows and families.  Nothing for a dataset
    without boundaries."""
    from .family.store import load_families
    from .map.boundaries import DIRECTORY, load_boundaries
    from .map.regions import load_regions
    from .reports.reverify import check_boundaries, check_drawn
    if not (Path(results) / DIRECTORY).is_dir():
        return 0
    meta = json.loads((Path(results) / "_study.json").read_text())
    axes = (meta["identity"]["map.x"], meta["identity"]["map.y"])
    with _warnings_as_lines():
        regions = load_regions(results)
    if len(regions):
        import tomllib
        from .map.spec import parse_map
        from .study.spec import parse_spec
        m = parse_map(parse_spec(tomllib.loads(meta["spec"]), meta.get("source", "")))
        with _warnings_as_lines():
            vertices = load_boundaries(results)
        wrong, n = check_drawn(m, df, regions, vertices, sample=sample,
                               seed=0 if seed is None else seed)
        for line in wrong:
            print(f"== map: FAILED\n{line}")
        print(f"map: {len(regions)} regions and up to {sample} vertices checked by {n} fresh "
              f"analyses: {len(wrong)} failed")
        return len(wrong)
    with _warnings_as_lines():
        points, fams = load_boundaries(results), load_families(results)
    wrong = check_boundaries(df, points, fams, axes)
    for line in wrong:
        print(f"== boundaries: FAILED\n{line}")
    print(f"boundaries: {len(points)} points checked against the rows and families: "
          f"{len(points) - len(wrong)} ok, {len(wrong)} failed")
    return len(wrong)


def cmd_report(a) -> int:
    from .family.store import scan_families
    from .reports.report import write_report
    try:                             # bad input is reported before any figure is drawn
        _load(a.results)
    except BadInput:
        if not scan_families(a.results)[0]:        # a families dataset has no study rows
            raise
    if a.output is not None and Path(a.output).exists() and not Path(a.output).is_dir():
        raise BadInput(f"-o: {a.output} exists and is not a directory")
    with _warnings_as_lines():
        path = write_report(a.results, a.output, n_top=a.top, n_figures=a.figures,
                            workers=a.workers)
    print(path)
    return 0


# their rows are stored as they come: an interrupted run resumes
RESUMABLE = ("run", "search", "map", "families")


def main(argv=None) -> int:
    """Entry point of the ``explore`` console script; returns the exit status (module
    docstring)."""
    command_name = None

    def command() -> int:
        nonlocal command_name
        args = _parser().parse_args(argv)
        command_name = args.command
        from .dataset.meta import ResultsMismatch
        from .dataset.store import StoreBusy
        from .engine.backends import BackendError
        from .study.spec import StudySpecError
        commands = {"run": cmd_run, "search": cmd_search, "map": cmd_map,
                    "families": cmd_families, "records": cmd_records,
                    "top": cmd_top, "summary": cmd_summary, "verify": cmd_verify,
                    "report": cmd_report}
        try:
            return commands[args.command](args)
        except (StudySpecError, ResultsMismatch, StoreBusy, BackendError) as exc:
            raise BadInput(str(exc)) from exc

    return run_main("explore", command, bad_input=(BadInput,),
                    interrupted=lambda: "interrupted; the rows computed so far are stored (run "
                                        "again to resume)" if command_name in RESUMABLE
                                        else "interrupted")
