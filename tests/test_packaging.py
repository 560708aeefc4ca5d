"""The built wheel holds every package of the tree, and each of its modules imports from the
wheel alone (outside the repository), so an installed ``explore`` or ``cuspcore`` works."""
from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    # from a copy of the sources: setuptools would also pack a stale build/ of the checkout
    src = tmp_path_factory.mktemp("src") / "tree"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "*.egg-info", "results", "__pycache__", ".hypothesis"))
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out),
                    str(src)], check=True, capture_output=True, timeout=600)
    (found,) = out.glob("cusp_explorer-*.whl")
    return found


def _packages_on_disk() -> set[str]:
    return {".".join(p.parent.relative_to(ROOT).parts)
            for top in ("cuspcore", "explore") for p in (ROOT / top).rglob("__init__.py")}


def test_the_wheel_holds_every_package(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    in_wheel = {n[:-len("/__init__.py")].replace("/", ".") for n in names
                if n.endswith("/__init__.py")}
    assert _packages_on_disk() <= in_wheel, sorted(_packages_on_disk() - in_wheel)
    modules = {str(p.relative_to(ROOT)) for top in ("cuspcore", "explore")
               for p in (ROOT / top).rglob("*.py")}
    assert modules <= set(names), sorted(modules - set(names))


def test_every_module_imports_from_the_wheel_outside_the_repository(wheel, tmp_path):
    # the wheel is a zip of pure Python: on sys.path before the editable install, it is what
    # `import` finds; each module's __file__ must lie inside it
    script = (
        "import importlib, pkgutil, sys\n"
        "wheel = sys.argv[1]\n"
        "bad = []\n"
        "for top in ('cuspcore', 'explore'):\n"
        "    pkg = importlib.import_module(top)\n"
        "    for info in pkgutil.walk_packages(pkg.__path__, top + '.'):\n"
        "        if info.name.endswith('.__main__'):\n"
        "            continue\n"
        "        mod = importlib.import_module(info.name)\n"
        "        if not (mod.__file__ or '').startswith(wheel):\n"
        "            bad.append(info.name)\n"
        "print('ok' if not bad else 'outside the wheel: ' + ', '.join(bad))\n")
    done = subprocess.run([sys.executable, "-c", script, str(wheel)], cwd=tmp_path,
                          env={"PYTHONPATH": str(wheel), "PATH": "/usr/bin:/bin",
                               "MPLBACKEND": "Agg"},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "ok", done.stdout


def test_every_benchmark_describes_itself_in_full():
    """``--help`` of a benchmark shows its whole docstring (the first line alone used to cut a
    sentence in the middle)."""
    for path in sorted((ROOT / "bench").glob("*.py")):
        text = path.read_text()
        assert "description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter" \
            in text, path.name
    done = subprocess.run([sys.executable, str(ROOT / "bench" / "kill_loop.py"), "--help"],
                          capture_output=True, text=True, timeout=120)
    assert "check that nothing was\nlost, repeated or left behind." in done.stdout
