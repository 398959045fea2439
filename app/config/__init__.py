"""The experiment file: YAML -> validated models (the boundary) -> plain domain objects.

Validation happens once, here; the engine in `stimuli/` and the runner after `build_experiment`
see only the domain objects (`quadprobe.config.domain`). Modules: `yaml_input` (reading
YAML safely), `models` (the schema: pydantic models, the one validator), `rules` (the models'
checks across fields), `limits` (the bounds), `locations` (file, line
and key path of a problem), `build` (the checks beyond the schema, grids, probes), `domain`
(the plain objects).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from quadprobe.config.domain import (
    DesignSpec,
    DisplaySettings,
    Experiment,
    GaugeSpec,
    ProbeMarkSpec,
    ProbeSpec,
    ResolvedProbe,
    TrialSpec,
)
from quadprobe.config.limits import (
    ANGLE_DEG,
    LENGTH_PX,
    MAX_DISPLAY_PX,
    MAX_PHASE_S,
    MAX_PROBES,
    MAX_SCENES,
    MAX_SESSION_S,
    MAX_SIDE_PX,
    MAX_SURFACES,
    MAX_TRIALS,
    POSITION_PX,
)
from quadprobe.errors import ConfigError

if TYPE_CHECKING:
    from quadprobe.config.build import (
        build_experiment,
        build_experiment_text,
        parse_experiment,
        read_experiment_text,
    )
    from quadprobe.config.probes import resolve_probe, resolve_probes

#: What `quadprobe.config.build` and `quadprobe.config.probes` give, loaded on first use: the
#: build assembles the schema from every task's section (`quadprobe.tasks`), which the session
#: core below it imports, so importing a part of the configuration must not load it.
_BUILD = {"build_experiment", "build_experiment_text", "parse_experiment", "read_experiment_text"}
_PROBES = {"resolve_probe", "resolve_probes"}


def __getattr__(name: str) -> Any:
    if name in _BUILD:
        from quadprobe.config import build

        return getattr(build, name)
    if name in _PROBES:
        from quadprobe.config import probes

        return getattr(probes, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ANGLE_DEG",
    "LENGTH_PX",
    "MAX_DISPLAY_PX",
    "MAX_PHASE_S",
    "MAX_PROBES",
    "MAX_SCENES",
    "MAX_SESSION_S",
    "MAX_SIDE_PX",
    "MAX_SURFACES",
    "MAX_TRIALS",
    "POSITION_PX",
    "ConfigError",
    "DesignSpec",
    "DisplaySettings",
    "Experiment",
    "GaugeSpec",
    "ProbeMarkSpec",
    "ProbeSpec",
    "ResolvedProbe",
    "TrialSpec",
    "build_experiment",
    "build_experiment_text",
    "parse_experiment",
    "read_experiment_text",
    "resolve_probe",
    "resolve_probes",
]
