"""What starting the command line costs: `quadprobe --help` loads none of the heavy libraries."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

DEMO = Path(__file__).resolve().parent.parent / "experiments" / "demo.yaml"
#: Libraries that take tens to thousands of milliseconds to import, none needed by --help.
HEAVY = (
    "matplotlib",
    "pandas",
    "colour",
    "scipy",
    "moderngl",
    "pyglet",
    "numpy",
    "pydantic",
    "yaml",
)


def _modules_after(*argv: str) -> list[str]:
    code = (
        "import io, json, sys\n"
        "from quadprobe.cli import main\n"
        f"main({list(argv)!r}, out=io.StringIO(), err=io.StringIO())\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    return list(json.loads(done.stdout.strip().splitlines()[-1]))


def test_help_imports_no_heavy_library() -> None:
    loaded = _modules_after("--help")
    heavy = sorted({m.split(".")[0] for m in loaded} & set(HEAVY))
    assert heavy == [], f"quadprobe --help imports {heavy}"
    assert "quadprobe.cli" in loaded  # the check ran the command line


def test_validate_imports_no_plotting_table_or_gl_library() -> None:
    """The pydantic models validate; plotting, tables, colour science and GL stay unloaded."""
    loaded = {m.split(".")[0] for m in _modules_after("validate", str(DEMO))}
    assert {"numpy", "yaml", "pydantic", "quadprobe"} <= loaded  # what validation uses
    assert not loaded & {"matplotlib", "pandas", "colour", "moderngl", "pyglet"}


def test_a_closed_pipe_ends_the_command_quietly() -> None:
    """`quadprobe validate grid.yaml | head -1`: no traceback when the reader goes away."""
    grid = DEMO.parent / "grid.yaml"
    proc = subprocess.Popen(
        [sys.executable, "-m", "quadprobe", "validate", str(grid)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader has gone before the first line
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=120) == 141 and err == ""
