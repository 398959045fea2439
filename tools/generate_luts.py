"""Write the display LUTs that ship with quadprobe, computed by the installed colour-science.

Run from a source checkout after upgrading colour-science if tests/test_colour.py reports that
the packaged tables differ from what colour-science computes now:

    .venv/bin/python tools/generate_luts.py
"""

from __future__ import annotations

import json
from pathlib import Path

from quadprobe.stimuli.colour import write_packaged_luts

FOLDER = Path(__file__).resolve().parent.parent / "stimuli" / "luts"

if __name__ == "__main__":
    manifest = write_packaged_luts(FOLDER)
    print(f"wrote {FOLDER}:")
    print(json.dumps(manifest, indent=2))
