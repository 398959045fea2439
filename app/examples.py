"""The example experiments bundled with quadprobe (package data), and copies of them to edit."""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from quadprobe.nofollow import copy_file

#: Where the installed examples are (experiments/ of the source).
EXAMPLES_DIR = Path(str(resources.files("quadprobe.experiments")))


class ExamplesError(RuntimeError):
    """The examples cannot be copied; the message says why (nothing was overwritten)."""


def example_files() -> list[Path]:
    """Return the bundled experiment files (and any tables they read), sorted by name."""
    return sorted(p for p in EXAMPLES_DIR.iterdir() if p.suffix in (".yaml", ".csv"))


def example_path(name: str) -> Path:
    """Return the installed path of one bundled example, by file name (`grid.yaml`)."""
    path = EXAMPLES_DIR / name
    if not path.is_file() or path.suffix != ".yaml":
        known = ", ".join(p.name for p in example_files())
        raise ExamplesError(f"no bundled example {name!r} (examples: {known})")
    return path


def copy_examples(dest: Path) -> list[Path]:
    """Copy every bundled example into `dest` (created); refuse to overwrite any file there."""
    sources = example_files()
    clash = [dest / p.name for p in sources if os.path.lexists(dest / p.name)]  # links too
    if clash:
        names = ", ".join(str(p) for p in clash)
        raise ExamplesError(f"{names} already exist(s); nothing was copied (choose another folder)")
    try:
        dest.mkdir(parents=True, exist_ok=True)
        return [copy_file(p, dest / p.name, new=True) for p in sources]
    except OSError as exc:
        raise ExamplesError(
            f"cannot copy the examples into {dest}: {exc.strerror or exc}"
        ) from None
