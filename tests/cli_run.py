"""Runs the quadprobe command line in the test process, capturing its output."""

from __future__ import annotations

import io

from app.cli import main


def run(*argv: str) -> tuple[int, str, str]:
    """Return (exit status, stdout, stderr) of `quadprobe argv...`."""
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), out=out, err=err)
    return code, out.getvalue(), err.getvalue()
