"""quadprobe's runner: configuration, sessions, recording, analysis, previews, benchmark, CLI."""

from importlib import metadata

__version__ = "0.1.0"


def library_versions(names: tuple[str, ...]) -> dict[str, str]:
    """Return the installed version of each named distribution ("not installed" if absent)."""
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out
