"""The experiment as plain objects: what every part of quadprobe uses after validation."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from quadprobe.session.schedule import Order
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.colour import DisplayEncoding
from quadprobe.stimuli.probes import ProbePoint
from quadprobe.stimuli.reference import SceneTracer
from quadprobe.stimuli.scene import Scene


@dataclass(frozen=True)
class ProbeSpec:
    """A probe as the engine uses it: by pixel, or by visible normal (axis convention)."""

    id: str
    scene: str
    pixel: tuple[int, int] | None = None
    slant_axis_deg: float | None = None
    tilt_axis_deg: float | None = None
    surface: int = 0
    near_px: tuple[float, float] | None = None
    grid: str | None = None  # the id of the grid probe this point was expanded from


@dataclass(frozen=True)
class ResolvedProbe:
    """A probe with its point found in its scene."""

    spec: ProbeSpec
    point: ProbePoint


@dataclass(frozen=True)
class DisplaySettings:
    """What the session needs of the display beyond its geometry (`camera`) and `encoding`."""

    refresh_hz: float
    background_luminance: float
    dither: bool
    #: the display section as validated, defaults included (recorded in each session's sidecar)
    record: dict[str, Any] = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class DesignSpec:
    """How trials are scheduled (`quadprobe.session.schedule`)."""

    repetitions: int
    order: Order
    practice_trials: int
    break_every: int


@dataclass(frozen=True)
class ProbeMarkSpec:
    """The blinking dot that marks the point to judge."""

    blink_hz: float
    radius_px: float
    luminance: float
    duration_s: float


@dataclass(frozen=True)
class GaugeSpec:
    """The gauge figure and its initial setting."""

    radius_px: float
    initial: Literal["random", "fixed"]
    initial_slant_deg: float
    initial_tilt_deg: float


@dataclass(frozen=True)
class TrialSpec:
    """What happens in each trial: a blank, the stimulus with the probe, the gauge."""

    blank_s: float
    probe: ProbeMarkSpec
    gauge: GaugeSpec


@dataclass(frozen=True)
class Experiment:
    """A validated experiment as plain objects.

    `fingerprint` is what the experiment's trials depend on, as flat key paths
    (`quadprobe.session.identity`): a resumed session must find it unchanged.
    """

    name: str
    seed: int
    source: Path
    camera: Camera
    encoding: DisplayEncoding
    display: DisplaySettings
    scenes: dict[str, Scene]
    probes: tuple[ProbeSpec, ...]
    design: DesignSpec
    trial: TrialSpec
    output_dir: str
    fingerprint: dict[str, Any] = field(default_factory=dict, compare=False)

    def tracer(self, scene_id: str) -> SceneTracer:
        """Return the float64 reference tracer of one scene."""
        return SceneTracer(self.scenes[scene_id], self.camera)
