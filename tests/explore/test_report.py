"""``explore report``: one self-contained HTML file for a small real study (and a copy of its
rows tagged as a search), checked as HTML, for external references, for what its figures draw,
and in headless Chromium when it is installed."""
import base64
import os
import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import explore
from cuspcore import Geometry, count_cusps
from cuspcore.display.plots import plot_counts, plot_slice
from explore.cli import main
from explore.reports.report import (best_so_far, is_search, max_cusps_figure, parallel_figure,
                            report_html, search_evaluations, search_figure, write_report)
from explore.study.spec import FIELDS
from explore.dataset.store import ResultStore, read_table

STRATEGIES = ("tpe", "cmaes", "local", "random")
VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source",
        "track", "wbr"}


@pytest.fixture(scope="module")
def study(small_study):
    """The results of the small study of conftest.py (20 rows: ok and invalid, both sigma)."""
    return small_study[1].path


@pytest.fixture(scope="module")
def search_dataset(study, tmp_path_factory):
    """A copy of the study's rows with the search columns ``trial`` (optuna trial number) and
    ``strategy`` set, written through the store (which keeps them when its schema has them)."""
    rows = read_table(study).to_pylist()
    for i, r in enumerate(rows):
        r.update(trial=i, strategy=STRATEGIES[i % 4])
    out = tmp_path_factory.mktemp("search") / "search"
    with ResultStore(out) as store:
        store.write(rows)
    return out


class Checker(HTMLParser):
    """Parses the document, checking that tags nest properly; collects references."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors, self.refs, self.tags, self.text = [], [], [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for k, v in attrs:
            if k in ("src", "href", "action", "srcset", "poster", "data") and v is not None:
                self.refs.append((tag, k, v))
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"unexpected </{tag}> (open: {self.stack[-3:]})")
        else:
            self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def check_html(text: str) -> Checker:
    assert text.startswith("<!DOCTYPE html>")
    c = Checker()
    c.feed(text)
    c.close()
    assert not c.errors and not c.stack, (c.errors, c.stack)
    assert not re.search(r"https?://|//[a-z0-9.-]+\.[a-z]{2,}/", text, re.I), "external URL"
    assert "script" not in c.tags and "link" not in c.tags and "iframe" not in c.tags
    for tag, attr, value in c.refs:   # only embedded PNG figures
        assert tag == "img" and attr == "src" and value.startswith("data:image/png;base64,")
        assert base64.b64decode(value.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    return c


@pytest.fixture(scope="module")
def report(study, tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    path = write_report(study, out, n_top=5, n_figures=2, workers=1)
    return path, path.read_text(encoding="utf-8")


def test_report_is_valid_self_contained_html(report, study):
    path, text = report
    assert path.name == f"{study.name}-report.html"
    c = check_html(text)
    df = explore.load(study)
    body = " ".join(c.text)
    for section in ("Status and timing", "max_cusps", "Parameters against max_cusps",
                    "Top 5 designs", f"Failures ({int((df['status'] != 'ok').sum())} rows)"):
        assert section in body
    assert "Search progress" not in body                    # not a search dataset
    # figures: max_cusps, parameters, and a ladder + a slice for each of the 2 drawn designs
    assert len(c.refs) == 2 + 2 * 2
    # the failures table lists every non-ok row with its error
    for r in df[df["status"] != "ok"].itertuples():
        assert r.geometry_id in body and r.error in body


def test_report_figures_draw_the_study(study):
    """What the report's figures draw, read back from their artists, against the rows."""
    df = explore.load(study)
    ok = df[df["status"] == "ok"]
    fig = max_cusps_figure(ok)
    (ax,) = fig.axes
    counts = sorted(ok["max_cusps"].unique())
    for sigma in (1, -1):
        bars = [p for p in ax.patches if p.get_gid() == f"sigma{sigma:+d}"]
        expected = ok[ok["sigma"] == sigma]["max_cusps"].value_counts()
        assert [round(b.get_height()) for b in bars] == [int(expected.get(c, 0)) for c in counts]
    (ax,) = parallel_figure(ok).axes
    (lc,) = [c for c in ax.collections if c.get_gid() == "parameters"]
    assert len(lc.get_segments()) == len(ok)
    assert [t.get_text() for t in ax.get_xticklabels()] == [*FIELDS, "max_cusps"]


def test_top_design_ladder_and_slice(study):
    """The best design's ladder drawn from its stored row, and its best slice: one marker per
    certified cusp, as many as the stored count of that interval."""
    df = explore.load(study)
    best = explore.top(df, 1).iloc[0]
    row = df[df["geometry_id"] == best["geometry_id"]].iloc[0]
    ax = plot_counts(row["intervals"])
    (steps,) = [a for a in ax.get_children() if a.get_gid() == "counts"]
    values, edges, _ = steps.get_data()
    assert list(values) == [iv["cusps"] for iv in row["intervals"]]
    assert np.allclose(edges[1:-1], row["boundaries"])
    widest = max((iv for iv in row["intervals"] if iv["cusps"] == row["max_cusps"]),
                 key=lambda iv: np.inf if iv["hi"] is None or pd.isna(iv["hi"]) else iv["hi"] - iv["lo"])
    g = Geometry(*(row[f] for f in FIELDS), sigma=int(row["sigma"]))
    v = f"{(widest['lo'] + widest['hi']) / 2:.6f}"
    ax = plot_slice(g, v)
    (markers,) = [ln for ln in ax.lines if ln.get_gid() == "cusps"]
    assert len(markers.get_xdata()) == widest["cusps"] == row["max_cusps"] == count_cusps(g, v)


def test_search_section(study):
    df = explore.load(study)
    assert not is_search(df)
    df["trial"] = np.arange(len(df), dtype="int64")
    df["strategy"] = [STRATEGIES[i % 4] for i in range(len(df))]
    assert is_search(df)
    fig = search_figure(df)
    (ax,) = fig.axes
    drawn = {ln.get_label().split()[0]: ln for ln in ax.lines if ln.get_gid() == "search-best"}
    assert sorted(drawn) == sorted(STRATEGIES)
    for name, ln in drawn.items():
        rows = df[df["strategy"] == name].sort_values("sample_index")
        ok = rows[rows["status"] == "ok"]["max_cusps"]
        y = ln.get_ydata()
        assert len(y) == len(rows)
        assert np.nanmax(y) == ok.max()
        assert np.all(np.diff(y[~np.isnan(y)]) >= 0)          # best so far never drops
    assert list(best_so_far(pd.DataFrame({"max_cusps": [None, 6, 4, 8], "status":
                                          ["error", "ok", "ok", "ok"]}))[1:]) == [6, 6, 8]
    # one evaluation = one trial (a design's two orientations share it): worth its better row
    paired = df.sort_values("sample_index").reset_index(drop=True)
    paired["trial"] = paired.index // 2
    paired["strategy"] = "local"
    (evals,) = search_evaluations(paired).values()
    assert len(evals) == (len(paired) + 1) // 2 and evals["rows"].sum() == len(paired)
    for t, ev in evals.iterrows():
        mine = paired[paired["trial"] == t]
        ok = mine[mine["status"] == "ok"]["max_cusps"]
        assert ev["ok"] == len(ok)
        assert (np.isnan(ev["max_cusps"]) and ok.empty) or ev["max_cusps"] == ok.max()
    text = report_html(df, n_top=3, n_figures=0)
    check_html(text)
    assert "Search progress" in text and text.count("<img") == 3


def test_search_dataset_through_load(search_dataset, tmp_path):
    """The report reads a dataset with the search columns through explore.load: the section
    appears exactly when load returns them (the schema is extended separately)."""
    path = write_report(search_dataset, tmp_path, n_top=3, n_figures=0)
    text = path.read_text()
    check_html(text)
    assert ("Search progress" in text) == is_search(explore.load(search_dataset))


def test_cli_report(study, tmp_path, capsys):
    assert main(["report", str(study), "-o", str(tmp_path / "out"), "--figures", "0"]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed == str(tmp_path / "out" / f"{study.name}-report.html")
    check_html(Path(printed).read_text())


@pytest.mark.parametrize("args, message", [
    (["{tmp}/nothing"], "no such results directory"),
    (["{study}", "-o", "{tmp}/file"], "is not a directory"),
    (["{study}", "--figures", "-1"], "integer >= 0"),
    (["{study}", "--top", "0"], "positive integer"),
])
def test_cli_report_bad_input(study, tmp_path, capsys, args, message):
    (tmp_path / "file").write_text("x")
    argv = ["report", *(a.format(tmp=tmp_path, study=study) for a in args)]
    try:
        status = main(argv)
    except SystemExit as exc:
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1 and message in err
    assert not list(Path(study).glob("*.html"))


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def chromium(page: Path, shot: Path, size="1280,2400") -> tuple[int, str]:
    """Headless Chromium on a local page, offline, with a fresh profile: (status, log)."""
    with tempfile.TemporaryDirectory() as profile:
        out = subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--hide-scrollbars", f"--user-data-dir={profile}",
             "--enable-logging=stderr", "--v=0", f"--screenshot={shot}",
             f"--window-size={size}", page.resolve().as_uri()],
            capture_output=True, text=True, timeout=180, env={**os.environ, "HOME": profile})
    return out.returncode, out.stderr


def console_errors(log: str) -> list[str]:
    return [ln for ln in log.splitlines() if "Uncaught" in ln or "ERROR:CONSOLE" in ln
            or (":CONSOLE" in ln and "error" in ln.lower())]


def test_report_opens_in_headless_chromium(report, tmp_path, require):
    require(CHROMIUM, "Chromium (Debian: apt-get install -y chromium)")
    # the detector sees a console error on a page that has one
    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><html><body><script>noSuchFunction();</script></body></html>")
    _, log = chromium(bad, tmp_path / "bad.png", "400,300")
    assert console_errors(log), "console error detection does not work"
    path, _ = report
    shot = tmp_path / "report.png"
    status, log = chromium(path, shot)
    assert status == 0, log[-2000:]
    assert not console_errors(log)
    from PIL import Image
    with Image.open(shot) as im:
        assert im.size == (1280, 2400)
        colours = im.convert("RGB").resize((64, 120)).getcolors(64 * 120)
    assert colours is not None and len(colours) > 20          # not a blank page
