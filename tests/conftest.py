"""Test configuration and the fixtures shared by several test files.

Slow cases are marked ``slow`` and deselected by default (pyproject's addopts); run them with
``scripts/test -m slow``, or everything with ``scripts/test -m ''``.

Shared here:

* the study specs the tests run, by name (``SPECS``): ``study_text(name, **overrides)`` gives a
  spec's TOML, ``study_file(directory, name, **overrides)`` writes it (a test whose subject is
  a spec's text keeps that text inline);
* ``cli(module, *args)`` runs ``python -m cuspcore`` or ``python -m explore``, and
  ``one_line_error(proc, prefix)`` checks the single line of a refused command;
* two complete studies, computed once per session and only read by the tests (they copy them
  to change them): ``small_study`` and ``tiny_study``; ``copy_of``, ``values_of`` and
  ``quiet_load`` to copy and compare them;
* ``paper_fields``: the six lengths of the paper's robot as typed in.
* ``require``: skip a test whose real component is missing (a failure in CI).
"""
import hypothesis_profiles  # noqa: F401  (registers the ci / thorough profiles before hypothesis loads one)

import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# -- study specs -------------------------------------------------------------------------------

# ~20 small designs (fast to analyse); d3 = 9 never closes a triangle: those rows are invalid
SMALL = """
name = "small"
sampler = "random"
seed = 5
n = 20
decimals = 1
sigma = "both"
timeout = 60
batch_size = 2
[params]
A2x = { range = [5, 8] }
A3x = { values = [0, 1] }
A3y = { values = [4, 5, 6] }
d1 = { values = [3, 4, 5] }
d2 = { values = [3, 4] }
d3 = { values = [3, 4, 9] }
[constraints]
platform_triangle = false
"""

# 8 designs x 2 orientations of small, fast robots (no invalid one)
TINY = """
name = "tiny"
sampler = "random"
seed = 3
n = 16
decimals = 1
sigma = "both"
timeout = 60
batch_size = 4
[params]
A2x = { range = [5, 8] }
A3x = { values = [0, 1] }
A3y = { values = [4, 5, 6] }
d1 = { values = [3, 4] }
d2 = { values = [3, 4] }
d3 = { values = [3, 4] }
"""

# 6 designs on a line of A2x, one orientation (rows for the store, never analysed)
SIX = ('name = "s"\nn = 6\ndecimals = 1\nseed = 1\n[params]\nA2x = { range = [5, 8] }\n'
       'A3x = 0\nA3y = 5\nd1 = 4\nd2 = 4\nd3 = 4\n')

# a search over small robots: a design's two orientations, budget 8, local strategy
HUNT = """
name = "hunt"
decimals = 1
sigma = "both"
timeout = 60
batch_size = 2
[params]
A2x = { range = [5, 8] }
A3x = { values = [0, 1] }
A3y = { range = [4, 6] }
d1 = { range = [3, 4] }
d2 = { range = [3, 4] }
d3 = { range = [3, 4] }
[search]
strategy = "local"
budget = 8
startup = 3
seed = 1
"""


def spec_text(text: str, **overrides) -> str:
    """``text`` with keys set: each ``key = value`` line of a key in ``overrides`` (in any
    table) gets the new value; a key the text does not have is added at the top (top level).
    Values are written as TOML (strings quoted)."""
    def toml(v):
        return f"{v!r}".replace("'", '"')
    lines, missing = [], dict(overrides)
    for ln in text.splitlines():
        key = ln.split("=")[0].strip()
        if "=" in ln and key in overrides:
            ln = f"{key} = {toml(overrides[key])}"
            missing.pop(key, None)
        lines.append(ln)
    head = [f"{k} = {toml(v)}" for k, v in missing.items()]
    return "\n".join(head + lines) + "\n"


# the tiny study at a million designs, 6 decimals, one design per batch
MILLION = spec_text(TINY, n=1000000, decimals=6, batch_size=1)

SPECS = {"small": SMALL, "tiny": TINY, "million": MILLION, "six": SIX, "hunt": HUNT}
FILENAMES = {"small": "study.toml", "tiny": "tiny.toml", "million": "million.toml",
             "six": "s.toml", "hunt": "hunt.toml"}


@pytest.fixture(scope="session")
def study_text():
    """``study_text(name="small", **overrides)``: the TOML of the named spec of ``SPECS``."""
    def text(name: str = "small", **overrides) -> str:
        return spec_text(SPECS[name], **overrides)
    return text


@pytest.fixture(scope="session")
def study_file():
    """``study_file(directory, name="small", filename=None, extra="", **overrides)``: writes the
    named spec (its keys set by ``overrides``, ``extra`` appended) and returns its path."""
    def write(directory, name: str = "small", filename: str | None = None, extra: str = "",
              **overrides) -> Path:
        path = Path(directory) / (filename or FILENAMES[name])
        path.write_text(spec_text(SPECS[name], **overrides) + extra)
        return path
    return write


# -- command lines -----------------------------------------------------------------------------

@pytest.fixture(scope="session")
def cli():
    """``cli(module, *args)``: ``python -m module args`` in the repository, output captured."""
    def run(module: str, *args, timeout=600, **kw) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", module, *map(str, args)], cwd=ROOT,
                              capture_output=True, text=True, timeout=timeout, **kw)
    return run


@pytest.fixture(scope="session")
def one_line_error():
    """``one_line_error(proc, prefix)``: the single stderr line of a refused command (exit 2,
    nothing on stdout, no traceback), which starts with ``prefix``."""
    def check(proc, prefix: str) -> str:
        assert "Traceback" not in proc.stderr, proc.stderr
        assert proc.returncode == 2, (proc.returncode, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1, proc.stderr
        assert lines[0].startswith(prefix), lines[0]
        assert proc.stdout == ""          # refused before anything was computed or printed
        return lines[0]
    return check


# -- geometries --------------------------------------------------------------------------------

@pytest.fixture(scope="session")
def paper_analysis():
    """The paper's robot analysed once for the whole session (its DV boxes kept): the tests of
    Table 3, the plots, verify and the families read it, none changes it (frozen)."""
    from cuspcore import PAPER_ROBOT, analyze
    return analyze(PAPER_ROBOT, workers=1, keep_dv=True)


@pytest.fixture
def paper_fields():
    """The paper's robot as typed in (six exact decimals)."""
    return dict(A2x="15.91", A3x="0", A3y="10", d1="17.04", d2="16.54", d3="20.84")


# -- complete studies, and reading them --------------------------------------------------------

@pytest.fixture(scope="session")
def small_study(tmp_path_factory, study_file):
    """An uninterrupted run of the small study (joblib, 2 workers): (spec, report, rows)."""
    import explore
    tmp = tmp_path_factory.mktemp("ref")
    spec = study_file(tmp)
    report = explore.run_study(spec, results=tmp / "results", progress=False)
    return spec, report, explore.load(report.path)


@pytest.fixture(scope="session")
def tiny_study(tmp_path_factory, study_file):
    """A complete tiny study (16 rows): its spec and results directory."""
    import explore
    tmp = tmp_path_factory.mktemp("tiny")
    spec = study_file(tmp, "tiny")
    report = explore.run_study(spec, results=tmp / "results", progress=False)
    assert report.total == 16 and report.by_status == {"ok": 16}
    return spec, report.path


@pytest.fixture(scope="session")
def copy_of():
    """``copy_of(study, tmp_path)``: a copy of a (spec, results) study's results directory in
    ``tmp_path/results`` (without its lock)."""
    def copy(study, tmp_path) -> Path:
        _, path = study
        target = tmp_path / "results" / path.name
        shutil.copytree(path, target, ignore=shutil.ignore_patterns("_lock"))
        return target
    return copy


@pytest.fixture(scope="session")
def values_of():
    """``values_of(df)``: every column but timing and digest, per geometry (what a reader
    relies on)."""
    def values(df) -> dict:
        keep = [c for c in df.columns if c not in ("elapsed_s", "row_digest")]
        return {r["geometry_id"]: repr([r[c] for c in keep]) for r in df.to_dict("records")}
    return values


@pytest.fixture(scope="session")
def quiet_load():
    """``quiet_load(path)``: explore.load's rows and the messages of its DatasetWarnings."""
    import explore
    from explore.dataset.store import DatasetWarning

    def load(path):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            df = explore.load(path)
        return df, [str(w.message) for w in caught if issubclass(w.category, DatasetWarning)]
    return load


@pytest.fixture(scope="session")
def require():
    """``require(available, what)``: skip a test whose real component (Chromium, PostgreSQL) is
    missing, except where ``CUSP_EXPLORER_REAL=1`` (CI, whose ``.ci/run`` installs them): there
    a missing component fails the test, so every submission tests the real thing."""
    def check(available, what: str):
        if available:
            return
        if os.environ.get("CUSP_EXPLORER_REAL") == "1":
            pytest.fail(f"{what} is missing, and CUSP_EXPLORER_REAL=1 requires it")
        pytest.skip(f"{what} is missing")
    return check

