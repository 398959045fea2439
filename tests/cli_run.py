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


def with_stereo(text: str, stereo: str) -> str:
    """Return the demo's text (or an edit of it) on a stereo display (`stereo`: the section, as
    YAML), its pixel probes moved onto the eye screen's half where the mode halves it."""
    text = text.replace(
        "  background_luminance: 0.05\n", f"  background_luminance: 0.05\n  stereo: {stereo}\n", 1
    )
    if "side_by_side" in stereo:  # pixel probes on the 960 px wide eye screen
        text = text.replace("pixel: [960, 540]", "pixel: [480, 540]").replace(
            "pixel: [880, 460]", "pixel: [440, 500]"
        )
    if "top_bottom" in stereo:  # pixel probes on the 540 px high eye screen
        text = text.replace("pixel: [960, 540]", "pixel: [960, 270]").replace(
            "pixel: [880, 460]", "pixel: [900, 230]"
        )
    return text
