#!/usr/bin/env python3
"""The import structure of cusp-explorer, read from the code: rooms (packages and top-level
modules of ``cuspcore`` and ``explore``), the imports between them, and their floors.

    .venv/bin/python scripts/imports.py                 # the rooms, floors and arrows as text
    .venv/bin/python scripts/imports.py --draw docs/img/imports.svg

A room is a subpackage (``cuspcore/analysis``, ``explore/search``) or a top-level module
(``cuspcore/model.py``).  Floors: a room stands one floor above the highest room it imports,
so arrows point down; a cycle between rooms, or a name with a leading underscore imported from
another room, is printed as a problem (``tests/test_architecture.py`` requires none).
Imports are read with ``ast`` (what the code says, including imports inside functions).
"""
from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("cuspcore", "explore")


def room_of(module: str) -> str:
    """``cuspcore.analysis.counting`` -> ``cuspcore/analysis``; ``cuspcore.model`` ->
    ``cuspcore/model``; ``cuspcore`` -> ``cuspcore/__init__``."""
    parts = module.split(".")
    if len(parts) == 1:
        return f"{parts[0]}/__init__"
    return f"{parts[0]}/{parts[1]}"


def modules(root: Path = ROOT):
    """(dotted module name, path) of every module of the packages."""
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            yield ".".join(parts), path


def _resolve(module: str, is_package: bool, level: int, target: str | None) -> str:
    if level == 0:
        return target or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[:len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def imports(root: Path = ROOT):
    """(importer, imported module, names) for every import of a package module by a module of
    the packages (``names``: what ``from X import a, b`` takes, else ())."""
    for module, path in modules(root):
        tree = ast.parse(path.read_text(), str(path))
        is_package = path.name == "__init__.py"
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.split(".")[0] in PACKAGES:
                        yield module, alias.name, ()
            elif isinstance(node, ast.ImportFrom):
                target = _resolve(module, is_package, node.level, node.module)
                if target.split(".")[0] not in PACKAGES:
                    continue
                names = tuple(a.name for a in node.names)
                # `from . import msolve`: the names may be modules themselves
                for name in names:
                    sub = f"{target}.{name}"
                    if (root.joinpath(*sub.split(".")).with_suffix(".py").is_file()
                            or root.joinpath(*sub.split(".")).is_dir()):
                        yield module, sub, ()
                        break
                else:
                    yield module, target, names


def structure(root: Path = ROOT):
    """(rooms: room -> lines of code, arrows: (from room, to room) -> names, problems)."""
    rooms: dict[str, int] = defaultdict(int)
    for module, path in modules(root):
        rooms[room_of(module)] += sum(1 for line in path.read_text().splitlines()
                                      if line.strip() and not line.lstrip().startswith("#"))
    arrows: dict[tuple[str, str], set] = defaultdict(set)
    problems = []
    for importer, imported, names in imports(root):
        a, b = room_of(importer), room_of(imported)
        if a == b or b.endswith("/__init__") and a.split("/")[0] == b.split("/")[0]:
            if a != b and b.endswith("/__init__"):
                arrows[(a, b)].update(names)
            continue
        arrows[(a, b)].update(names)
        private = [n for n in names if n.startswith("_")]
        if private:
            problems.append(f"{importer} takes private names {', '.join(private)} from "
                            f"{imported} (another room)")
    return dict(rooms), {k: sorted(v) for k, v in arrows.items()}, problems


def floors(rooms, arrows) -> tuple[dict[str, int], list[str]]:
    """A floor per room (1 + the highest floor below it; package faces are read as the rooms
    they import), and the cycles found (as room lists)."""
    below = defaultdict(set)
    for a, b in arrows:
        if not b.endswith("/__init__"):
            below[a].add(b)
    floor: dict[str, int] = {}
    cycles, state = [], {}

    def visit(r, stack):
        if state.get(r) == "done":
            return floor[r]
        if state.get(r) == "open":
            cycles.append(" -> ".join(stack[stack.index(r):] + [r]))
            return 0
        state[r] = "open"
        floor[r] = 1 + max((visit(b, stack + [r]) for b in below[r]), default=0)
        state[r] = "done"
        return floor[r]
    for r in sorted(rooms):
        visit(r, [])
    return floor, cycles


def module_cycles(root: Path = ROOT) -> list[str]:
    """Cycles of imports between modules (inside a room too), as module lists."""
    names = {m for m, _ in modules(root)}
    edges = defaultdict(set)
    for a, b, _ in imports(root):
        while b and b not in names:            # `from pkg.mod import f`: the module pkg.mod
            b = b.rpartition(".")[0]
        if b and b != a and not (a.startswith(b + ".") and b.count(".") == 0):
            edges[a].add(b)
    found, state = [], {}

    def visit(m, stack):
        if state.get(m) == "done":
            return
        if state.get(m) == "open":
            found.append(" -> ".join(stack[stack.index(m):] + [m]))
            return
        state[m] = "open"
        for n in sorted(edges[m]):
            if not (m.startswith(n + ".") or n.startswith(m + ".")):   # a package and its own
                visit(n, stack + [m])
        state[m] = "done"
    for m in sorted(names):
        visit(m, [])
    return found


def report(root: Path = ROOT) -> tuple[str, list[str]]:
    rooms, arrows, problems = structure(root)
    floor, cycles = floors(rooms, arrows)
    problems += [f"cycle: {c}" for c in cycles]
    problems += [f"module cycle: {c}" for c in module_cycles(root)]
    problems += [f"{a} imports {b}: cuspcore never imports explore" for (a, b) in arrows
                 if a.startswith("cuspcore") and b.startswith("explore")]
    lines = []
    for f in sorted(set(floor.values()), reverse=True):
        names = sorted(r for r in rooms if floor[r] == f)
        lines.append(f"floor {f}: " + ", ".join(f"{r} ({rooms[r]})" for r in names))
    lines.append("")
    for (a, b), names in sorted(arrows.items()):
        lines.append(f"{a} -> {b}" + (f": {', '.join(names[:8])}" if names else ""))
    return "\n".join(lines), problems


def draw(path: Path, root: Path = ROOT) -> Path:
    """The rooms on their floors (boxes sized by lines of code) and the arrows between them,
    one panel per package, written to ``path`` (SVG or PNG)."""
    from matplotlib.figure import Figure
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch
    rooms, arrows, _ = structure(root)
    floor, _ = floors(rooms, arrows)
    fig = Figure(figsize=(13, 7.2), layout="constrained")
    axes = fig.subplots(1, 2, width_ratios=[1, 1.15])
    colors = {"cuspcore": "#dbe8f6", "explore": "#e6f2dc"}
    pos = {}
    for ax, pkg in zip(axes, PACKAGES):
        mine = [r for r in rooms if r.startswith(pkg + "/") and not r.endswith("/__init__")]
        # floors within the package (explore stands on cuspcore: its own floors from 1)
        base = min(floor[r] for r in mine) - 1
        top = max(floor[r] for r in mine) - base
        for f in range(1, top + 1):
            row = sorted((r for r in mine if floor[r] - base == f), key=lambda r: -rooms[r])
            for i, r in enumerate(row):
                x = (i + 0.5) / len(row)
                pos[r] = (x, f)
                w = min(0.9 / len(row), 0.3)
                ax.add_patch(FancyBboxPatch((x - w / 2, f - 0.28), w, 0.56,
                                            boxstyle="round,pad=0.01", fc=colors[pkg], ec="0.35",
                                            lw=0.8, gid="room"))
                ax.text(x, f + 0.06, r.split("/", 1)[1], ha="center", va="center", fontsize=9,
                        weight="bold")
                ax.text(x, f - 0.14, f"{rooms[r]} lines", ha="center", va="center",
                        fontsize=7, color="0.3")
        for (a, b) in arrows:
            if a in pos and b in pos and a.startswith(pkg) and b.startswith(pkg):
                (x0, y0), (x1, y1) = pos[a], pos[b]
                ax.add_patch(FancyArrowPatch((x0, y0 - 0.28), (x1, y1 + 0.28),
                                             arrowstyle="-|>", mutation_scale=8, lw=0.6,
                                             color="0.45", alpha=0.7, gid="import",
                                             connectionstyle="arc3,rad=0.08"))
        ax.set_xlim(0, 1)
        ax.set_ylim(0.4, top + 0.6)
        ax.set_yticks(range(1, top + 1), [f"floor {f}" for f in range(1, top + 1)], fontsize=8)
        ax.set_xticks([])
        for side in ("top", "right", "bottom"):
            ax.spines[side].set_visible(False)
        ax.set_title(f"{pkg}/ (arrows: imports, always downward)", fontsize=10)
    outside = sorted({b.split("/")[1].replace("__init__", "public API") for (a, b) in arrows
                      if a.startswith("explore") and b.startswith("cuspcore")})
    fig.suptitle("The rooms of cusp-explorer and their imports, read from the code by "
                 f"scripts/imports.py (explore stands on cuspcore: {', '.join(outside)})",
                 fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--draw", type=Path, metavar="FILE.svg", help="also draw the rooms")
    a = ap.parse_args(argv)
    text, problems = report()
    print(text)
    for p in problems:
        print("problem:", p)
    if a.draw:
        print(draw(a.draw))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
