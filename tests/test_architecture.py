"""The import structure the architecture page describes (docs/architecture.md), read from the
code by scripts/imports.py: no cycle between rooms or between modules, no private name taken
from another room, cuspcore never importing explore; and the checks can fail."""
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("imports", ROOT / "scripts" / "imports.py")
imports = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(imports)


def test_the_tree_has_no_cycle_no_private_name_across_rooms_and_no_upward_arrow():
    text, problems = imports.report()
    assert problems == []
    rooms, arrows, _ = imports.structure()
    floor, _ = imports.floors(rooms, arrows)
    # the rooms the architecture page names, on the floors it draws
    for room in ("cuspcore/arith", "cuspcore/analysis", "cuspcore/checks", "cuspcore/family",
                 "cuspcore/motion", "cuspcore/display", "explore/engine", "explore/search"):
        assert room in rooms, room
    assert floor["cuspcore/errors"] < floor["cuspcore/arith"] < floor["cuspcore/model"] \
        < floor["cuspcore/analysis"] < floor["cuspcore/family"] < floor["cuspcore/display"]
    assert all(floor[a] > floor[b] for a, b in arrows if not b.endswith("/__init__"))


def test_a_cycle_a_private_import_and_an_upward_import_are_found(tmp_path):
    for pkg in ("cuspcore", "explore"):
        (tmp_path / pkg / "room").mkdir(parents=True)
        (tmp_path / pkg / "__init__.py").write_text("")
        (tmp_path / pkg / "room" / "__init__.py").write_text("")
    (tmp_path / "cuspcore" / "room" / "a.py").write_text("from .b import f\n_hidden = 1\n")
    (tmp_path / "cuspcore" / "room" / "b.py").write_text(
        "def f():\n    from .a import _hidden\n    from explore.room import x\n")
    (tmp_path / "explore" / "room" / "x.py").write_text("from cuspcore.room.a import _hidden\n")
    _, problems = imports.report(tmp_path)
    assert any(p.startswith("module cycle: cuspcore.room.a -> cuspcore.room.b") for p in problems)
    assert any("takes private names _hidden" in p and p.startswith("explore.room.x")
               for p in problems)
    assert any("cuspcore never imports explore" in p for p in problems)
    assert any(p.startswith("cycle: ") for p in problems)      # cuspcore/room <-> explore/room
