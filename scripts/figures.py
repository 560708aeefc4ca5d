#!/usr/bin/env python3
"""The figures the README and the architecture page show, made from the code and kept in
docs/img/ (run again after a change that moves them):

    .venv/bin/python scripts/figures.py

* docs/img/paper.png: the paper's robot, its certified count ladder (Table 3) and the slice
  rho1 = 28.10 with its 10 certified cusps (the paper's figures 5 and 7 re-made);
* docs/img/imports.svg: the rooms of the code and their imports (scripts/imports.py).
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def paper_figure(path: Path) -> Path:
    from matplotlib.figure import Figure

    from cuspcore import PAPER_ROBOT, analyze
    from cuspcore.display.plots import plot_counts, plot_slice
    a = analyze(PAPER_ROBOT, workers=2)
    fig = Figure(figsize=(12, 4.6), layout="constrained")
    left, right = fig.subplots(1, 2, width_ratios=[1.15, 1])
    plot_counts(a, left, scale="equal")
    left.set_title("The robot of Moroz et al.: cusps on every interval of rho1 between the\n"
                   "22 points of the discriminant variety (certified)", fontsize=10)
    plot_slice(PAPER_ROBOT, "28.10", right)
    right.set_title("The slice rho1 = 28.10: the singular curve in the (rho2, rho3) plane and\n"
                    "its 10 certified cusps", fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def main() -> int:
    import importlib.util
    spec = importlib.util.spec_from_file_location("imports", ROOT / "scripts" / "imports.py")
    imports = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(imports)
    print(paper_figure(ROOT / "docs" / "img" / "paper.png"))
    print(imports.draw(ROOT / "docs" / "img" / "imports.svg"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
