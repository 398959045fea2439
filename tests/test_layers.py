"""The layers hold: no import circle, no module imports from a layer above its own, and no
private name is imported across modules (tools/architecture.py states the layers and counts every import
statement, lazy ones included)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("architecture", ROOT / "tools" / "architecture.py")
assert _spec is not None and _spec.loader is not None
architecture = importlib.util.module_from_spec(_spec)
sys.modules["architecture"] = architecture  # its dataclasses look their module up
_spec.loader.exec_module(architecture)


def test_every_part_of_the_package_has_a_layer() -> None:
    g = architecture.graph()
    for name in g.files:
        architecture.layer_of(name)  # a KeyError names a part the layers do not place


def test_no_import_circle() -> None:
    assert architecture.circles(architecture.graph()) == []


def test_no_module_imports_from_a_layer_above_its_own() -> None:
    assert architecture.upward(architecture.graph()) == []


def test_no_private_name_is_imported_across_modules() -> None:
    assert architecture.graph().private == []


def test_the_checks_find_what_they_look_for(tmp_path: Path) -> None:
    """A tree with an upward import, a private import and a circle: each is found."""
    (tmp_path / "app" / "config").mkdir(parents=True)
    (tmp_path / "app" / "session").mkdir()
    (tmp_path / "stimuli").mkdir()
    (tmp_path / "app" / "__init__.py").write_text("")
    (tmp_path / "app" / "config" / "__init__.py").write_text("")
    (tmp_path / "app" / "session" / "__init__.py").write_text("")
    (tmp_path / "stimuli" / "__init__.py").write_text("")
    (tmp_path / "app" / "config" / "a.py").write_text(
        "def f():\n    from quadprobe.session.b import _hidden\n")  # fmt: skip
    (tmp_path / "app" / "session" / "b.py").write_text(
        "from quadprobe.session import c\n_hidden = 1\n"
    )
    (tmp_path / "app" / "session" / "c.py").write_text("import quadprobe.session.b\n")
    g = architecture.graph(tmp_path)
    assert architecture.upward(g) == [("quadprobe.config.a", "quadprobe.session.b")]
    assert g.private == [("quadprobe.config.a", "quadprobe.session.b", "_hidden")]
    assert architecture.circles(g) == [["quadprobe.session.b", "quadprobe.session.c"]]
