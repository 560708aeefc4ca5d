"""Figures of the paper's robot, read back from the Figure's artists: the cusp markers of the
slices rho1 = 14.98 and 28.10 (the paper's Table 2 and Figure 6: 6 and 10 cusps), the slice's
curve through each cusp, the count ladder against Table 3, the cusp curve in joint space, and
the ``cuspcore plot`` command line."""
import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from decimal import ROUND_DOWN, Decimal
from fractions import Fraction

import numpy as np
import pytest

from cuspcore import PAPER_ROBOT, analyze, cusps
from cuspcore.cli import main
from cuspcore.display.curves import singular_curve
from cuspcore.display.plots import counts_figure, plot_counts, plot_curve, plot_slice

# docs/design.md section 6 (the paper's Tables 2 and 3)
TABLE2 = [(0.845, 3.777), (13.851, 6.260), (31.276, 16.178), (17.988, 26.446), (30.449, 26.619),
          (16.027, 29.566)]
TABLE3_DV = ["0.148", "1.655", "1.660", "2.261", "2.975", "9.186", "9.186", "9.257", "9.257",
             "10.905", "10.905", "14.579", "14.579", "20.555", "20.562", "26.786", "28.094",
             "28.107", "28.257", "30.740", "30.779", "30.946"]
TABLE3_COUNTS = [0, 2, 4, 2, 4, 6, 8, 6, 8, 6, 8, 6, 8, 6, 8, 6, 8, 10, 8, 6, 8, 6, 4]
SLICE_COUNTS = {"14.98": 6, "28.10": 10}     # Table 2 and the caption of the paper's Figure 6

# The drawn curve must pass within CURVE_TOL (in rho units) of every cusp marker.  Table 2
# gives 3 decimals; a plain 360 x 360 contour misses the cusp tips by up to ~2e-3 (measured:
# the image of a polyline cuts a cusp off), the refined one by ~1e-6.  1e-4 is far below the
# paper's precision and a marker's size (~0.3), and would fail without the refinement.
CURVE_TOL = 1e-4


def truncated(v: float, d: int = 3) -> str:
    return str(Decimal(repr(float(v))).quantize(Decimal(1).scaleb(-d), rounding=ROUND_DOWN))


def by_gid(ax, gid):
    return [a for a in ax.get_children() if a.get_gid() == gid]


def lines(ax, gid):
    return [ln for ln in ax.lines if ln.get_gid() == gid]


def segment_distance(p, line: np.ndarray) -> float:
    a, ab = line[:-1], np.diff(line, axis=0)
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-300), 0, 1)
    return float(np.min(np.hypot(*(a + t[:, None] * ab - p).T)))


@pytest.fixture(scope="module", params=sorted(SLICE_COUNTS))
def paper_slice(request):
    v = request.param
    return v, plot_slice(PAPER_ROBOT, v)


def test_slice_marks_every_certified_cusp(paper_slice):
    v, ax = paper_slice
    (markers,) = lines(ax, "cusps")
    xy = np.column_stack(markers.get_data())
    assert len(xy) == SLICE_COUNTS[v]
    assert f"rho1 = {v.rstrip('0')}: {SLICE_COUNTS[v]} cusps" in ax.get_title()
    assert "A2x=15.91" in ax.get_title()
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("rho2", "rho3")
    if v == "14.98":         # the markers are Table 2's cusps
        for r2, r3 in TABLE2:
            assert np.min(np.hypot(xy[:, 0] - r2, xy[:, 1] - r3)) < 2e-3


def test_slice_numbers_every_cusp_once(paper_slice):
    """Each cusp is numbered exactly once, in the main picture or in a zoom panel; a label
    'i-j (X)' in the main picture stands for a zoom panel X."""
    v, ax = paper_slice
    axes = ax.figure.axes
    numbered = []
    for a in axes:
        for t in by_gid(a, "cusp-number"):
            if re.fullmatch(r"\d+", t.get_text()):
                numbered.append(int(t.get_text()))
    assert sorted(numbered) == list(range(1, SLICE_COUNTS[v] + 1))
    zoom_markers = sum(len(ln.get_xdata()) for a in axes for ln in lines(a, "cusps-zoom"))
    assert (zoom_markers > 0) == (v == "28.10")   # at 28.10 cusps 1-2 and 7-9 nearly coincide


def test_slice_curve_passes_through_each_cusp(paper_slice):
    v, ax = paper_slice
    curve = [np.column_stack(ln.get_data()) for ln in lines(ax, "singular-curve")]
    assert curve and sum(len(c) for c in curve) > 1000
    (markers,) = lines(ax, "cusps")
    for p in np.column_stack(markers.get_data()):
        assert min(segment_distance(p, c) for c in curve) < CURVE_TOL


def _legs_squared(theta, alpha, v):
    """(rho2^2, rho3^2) of the pose B1 = v (cos theta, sin theta), orientation alpha, written
    from the geometry directly (not from cuspcore's polynomials)."""
    g = PAPER_ROBOT
    d1, d2, d3 = float(g.d1), float(g.d2), float(g.d3)
    b3x = (d1 ** 2 + d3 ** 2 - d2 ** 2) / (2 * d1)
    b3y = math.sqrt(d3 ** 2 - b3x ** 2)
    x, y = v * np.cos(theta), v * np.sin(theta)
    c, s = np.cos(alpha), np.sin(alpha)
    r2 = (x + d1 * c - float(g.A2x)) ** 2 + (y + d1 * s) ** 2
    r3 = (x + b3x * c - b3y * s - float(g.A3x)) ** 2 + (y + b3x * s + b3y * c - float(g.A3y)) ** 2
    return np.stack([r2, r3])


def test_slice_curve_is_the_singular_curve():
    """The torus points behind the drawn curve are singular: the 2x2 Jacobian of
    (theta, alpha) -> (rho2^2, rho3^2), by central differences of the inverse kinematics,
    vanishes there (relative to its size over the torus)."""
    v = 14.98
    curve = singular_curve(PAPER_ROBOT, "14.98", cusps(PAPER_ROBOT, "14.98"))
    pts = np.concatenate(curve.torus)[::7]
    h = 1e-6

    def det(th, al):
        dt = (_legs_squared(th + h, al, v) - _legs_squared(th - h, al, v)) / (2 * h)
        da = (_legs_squared(th, al + h, v) - _legs_squared(th, al - h, v)) / (2 * h)
        return dt[0] * da[1] - dt[1] * da[0]
    rng = np.random.default_rng(1)
    typical = np.median(np.abs(det(*rng.uniform(0, 2 * np.pi, (2, 2000)))))
    assert np.max(np.abs(det(pts[:, 0], pts[:, 1]))) < 1e-5 * typical
    # and the drawn points are these points' images
    r = np.sqrt(_legs_squared(pts[:, 0], pts[:, 1], v)).T
    assert np.allclose(r, np.concatenate(curve.joint)[::7], atol=1e-9)


def test_count_ladder_is_table3(paper_analysis):
    fig = counts_figure(paper_analysis)
    true_scale, equal = fig.axes
    for ax in (true_scale, equal):
        (steps,) = by_gid(ax, "counts")
        values, edges, _ = steps.get_data()
        assert list(values) == TABLE3_COUNTS
    _, edges, _ = by_gid(true_scale, "counts")[0].get_data()
    assert edges[0] == 0 and [truncated(e) for e in edges[1:-1]] == TABLE3_DV
    (dv,) = lines(true_scale, "dv-points")
    assert [truncated(x) for x in dv.get_xdata()] == TABLE3_DV
    # equal widths: every interval one unit wide, ticks labelled with the real bounds
    _, edges, _ = by_gid(equal, "counts")[0].get_data()
    assert list(edges) == list(range(len(TABLE3_COUNTS) + 1))
    labels = [t.get_text() for t in equal.get_xticklabels()]
    assert labels[0] == "0" and [t.get_text() for t in by_gid(equal, "infinity")] == ["\u221e"]
    assert [lab[:lab.index(".") + 4] for lab in labels[1:-1]] == TABLE3_DV
    assert len(set(labels)) == len(labels)           # the starred points are told apart
    assert [int(t.get_text()) for t in by_gid(equal, "count-label")] == TABLE3_COUNTS
    assert "at most 10 cusps" in true_scale.get_title()


def test_count_ladder_from_study_rows():
    """A study row's intervals (lo, hi floats, hi None at infinity) draw the same ladder."""
    rows = [{"lo": 0.0, "hi": 1.5, "cusps": 0}, {"lo": 1.5, "hi": 1.5 + 1e-8, "cusps": 2},
            {"lo": 1.5 + 1e-8, "hi": None, "cusps": 0}]
    ax = plot_counts(rows, scale="equal")
    values, edges, _ = by_gid(ax, "counts")[0].get_data()
    assert list(values) == [0, 2, 0] and list(edges) == [0, 1, 2, 3]
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels[1] != labels[2] and float(labels[2]) > float(labels[1])
    with pytest.raises(ValueError, match="scale"):
        plot_counts(rows, scale="log")


def test_plot_on_caller_axes_returns_them(paper_analysis):
    from matplotlib.figure import Figure
    fig = Figure()
    ax1, ax2 = fig.subplots(1, 2)
    assert plot_counts(paper_analysis, ax1) is ax1
    assert plot_slice(PAPER_ROBOT, "14.98", ax2) is ax2
    assert ax1.figure is fig and len(fig.axes) == 2


def test_library_never_uses_pyplot(tmp_path):
    """Drawing and saving touch neither pyplot nor the backend selection."""
    code = f"""
import sys, matplotlib
backend = matplotlib.rcParams._get("backend")
from cuspcore import PAPER_ROBOT
from cuspcore.display.plots import plot_counts, plot_slice
rows = [{{"lo": 0.0, "hi": 2.0, "cusps": 0}}, {{"lo": 2.0, "hi": None, "cusps": 2}}]
plot_counts(rows).figure.savefig({str(tmp_path / "c.png")!r})
plot_slice(PAPER_ROBOT, "14.98").figure.savefig({str(tmp_path / "s.svg")!r})
assert "matplotlib.pyplot" not in sys.modules, "pyplot imported"
assert matplotlib.rcParams._get("backend") == backend, "backend changed"
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


@pytest.fixture(scope="module")
def paper_curve(paper_analysis):
    return plot_curve(paper_analysis)


def crossings(ax, v: float) -> np.ndarray:
    """(rho2, rho3) where the drawn cusp curve crosses rho1 = v."""
    out = []
    for ln in lines(ax, "cusp-curve"):
        x, y, z = ln.get_data_3d()
        r = x - v
        for i in np.nonzero((r[:-1] < 0) != (r[1:] < 0))[0]:
            w = r[i] / (r[i] - r[i + 1])
            out.append((y[i] + w * (y[i + 1] - y[i]), z[i] + w * (z[i + 1] - z[i])))
    return np.array(out).reshape(-1, 2)


@pytest.mark.parametrize("v, expected", [("14.98", 6), ("28.097", 10)])
def test_cusp_curve_meets_certified_slices(paper_curve, v, expected):
    """At rho1 values that are not sample slices (the curve is seeded at the samples), the
    drawn curve crosses the slice exactly at its certified cusps (Table 2 / Table 3: 6 on
    ]14.579*, 20.555[, 10 on ]28.094, 28.107[)."""
    cut = crossings(paper_curve, float(v))
    assert len(cut) == expected
    for p in cusps(PAPER_ROBOT, v):
        assert np.min(np.hypot(cut[:, 0] - p.rho2, cut[:, 1] - p.rho3)) < 1e-2


def test_cusp_curve_figure(paper_curve):
    ax = paper_curve
    (dv,) = lines(ax, "dv-points")
    x, _, _ = dv.get_data_3d()
    assert [truncated(v) for v in sorted(x)] == TABLE3_DV     # the 22 DV points of Table 3
    (seeds,) = lines(ax, "slice-cusps")
    assert len(seeds.get_data_3d()[0]) == sum(TABLE3_COUNTS)   # one slice per interval
    assert "traced numerically" in ax.get_title()
    assert "crosses every sample slice in exactly its certified number" in ax.get_title()
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("rho1", "rho2", "rho3")


@pytest.mark.slow
@pytest.mark.parametrize("g", [PAPER_ROBOT, PAPER_ROBOT.platform_mirror()],
                         ids=["paper", "mirror-platform"])
def test_cusp_curve_dense(g):
    """Dense check: three rationals inside every DV interval (below the plot's right end),
    the drawn curve crosses each slice in exactly its certified number of cusps."""
    a = analyze(g)
    ax = plot_curve(a)
    right = ax.get_xlim()[1]
    for iv in a.intervals:
        lo = Fraction(0) if iv.lo is None else iv.lo.hi
        hi = Fraction(math.floor(right)) if iv.hi is None else iv.hi.lo
        for k in (1, 2, 3):
            v = lo + (hi - lo) * k / 4
            v = Fraction(round(v * 10 ** 12), 10 ** 12) if hi - lo > Fraction(1, 10 ** 9) else v
            if not iv.contains(v) or float(v) >= right:
                continue
            assert len(crossings(ax, float(v))) == len(cusps(g, v)) == iv.cusps, float(v)


# -- command line ---------------------------------------------------------------------------------

def test_cli_plot_slice_png_and_svg(tmp_path, capsys):
    png, svg = tmp_path / "slice.png", tmp_path / "slice.SVG"
    assert main(["plot", "slice", "--robot", "paper", "--rho1", "14.98", "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", "slice", "--A2x", "15.91", "--A3x", "0", "--A3y", "10", "--d1", "17.04",
                 "--d2", "16.54", "--d3", "20.84", "--rho1", "28.10", "-o", str(svg)]) == 0
    root = ET.parse(svg).getroot()
    assert root.tag.endswith("svg")
    assert capsys.readouterr().out.split() == [str(png), str(svg)]


def test_cli_plot_counts(tmp_path):
    out = tmp_path / "counts.png"        # a small design (fast); the paper's ladder is above
    assert main(["plot", "counts", "--A2x", "7.1", "--A3x", "1", "--A3y", "4", "--d1", "5",
                 "--d2", "4", "--d3", "3", "--mirror", "-o", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_cli_plot_curve(tmp_path):
    out = tmp_path / "curve.svg"
    assert main(["plot", "curve", "--robot", "paper", "-o", str(out)]) == 0
    assert ET.parse(out).getroot().tag.endswith("svg")


def test_cli_plot_existing_options(tmp_path):
    """``cusps --plot`` now draws the slice with its curve; ``analyze --plot`` the ladder
    (covered in test_paper)."""
    out = tmp_path / "c.png"
    assert main(["cusps", "--robot", "paper", "--rho1", "14.98", "--plot", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, message", [
    (["slice", "--robot", "paper", "--rho1", "14.98", "-o", "{tmp}/missing/x.png"],
     "no such directory"),
    (["slice", "--robot", "paper", "--rho1", "14.98", "-o", "{tmp}/x.docx"],
     "the extension must name an image format"),
    (["counts", "--robot", "paper", "-o", "{tmp}/x"], "the extension must name an image format"),
    (["slice", "--robot", "paper", "--rho1", "0", "-o", "{tmp}/x.png"], "rho1: must be positive"),
    (["slice", "--robot", "paper", "--rho1", "1.2.3", "-o", "{tmp}/x.png"], "rho1:"),
    (["slice", "--robot", "paper", "--d1", "3", "--rho1", "2", "-o", "{tmp}/x.png"],
     "d1: give either --robot"),
    (["slice", "--robot", "paper", "-o", "{tmp}/x.png"], "--rho1"),
    (["curve", "--A2x", "1", "-o", "{tmp}/x.png"], "A3x: missing"),
    (["counts", "--robot", "paper"], "-o"),
])
def test_cli_plot_bad_input(tmp_path, capsys, monkeypatch, args, message):
    """One line on stderr, exit status 2, nothing computed."""
    import cuspcore.cli
    import cuspcore.display.plots

    def forbidden(*a, **k):
        raise AssertionError("computed despite bad input")
    for name in ("plot_slice", "plot_curve", "counts_figure"):
        monkeypatch.setattr(cuspcore.display.plots, name, forbidden)
    monkeypatch.setattr(cuspcore.cli, "analyze", forbidden)
    argv = ["plot", *(a.replace("{tmp}", str(tmp_path)) for a in args)]
    try:
        status = main(argv)
    except SystemExit as exc:
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not list(tmp_path.iterdir())
