"""quadprobe: experiments on the perception of curved surfaces.

The Python interface (`quadprobe.api`, imported on first use so that ``import quadprobe`` stays
cheap): `load_experiment`, `render`, `find_probes`, `example`, and `ConfigError`.
The engine is `quadprobe.stimuli`; the command line is `quadprobe.cli`.
"""

from typing import Any

__version__ = "0.1.0"

_API = ("load_experiment", "render", "find_probes", "example")
__all__ = ["ConfigError", "__version__", "library_versions", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        from quadprobe import api

        return getattr(api, name)
    if name == "ConfigError":
        from quadprobe.errors import ConfigError

        return ConfigError
    raise AttributeError(f"module 'quadprobe' has no attribute {name!r}")


def library_versions(names: tuple[str, ...]) -> dict[str, str]:
    """Return the installed version of each named distribution ("not installed" if absent)."""
    from importlib import metadata

    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out
