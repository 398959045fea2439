"""Runs the quadprobe command line in the test process, capturing its output."""

from __future__ import annotations

import io
from pathlib import Path

from quadprobe.cli import main

DEMO = Path(__file__).resolve().parent.parent / "experiments" / "demo.yaml"


def run(*argv: str) -> tuple[int, str, str]:
    """Return (exit status, stdout, stderr) of `quadprobe argv...`."""
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), out=out, err=err)
    return code, out.getvalue(), err.getvalue()


def edited_demo(tmp_path: Path, old: str, new: str) -> Path:
    """Return the demo experiment with its first `old` replaced by `new`, as tmp_path/bad.yaml."""
    text = DEMO.read_text()
    assert old in text, old
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new, 1))
    return path
