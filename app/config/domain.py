"""The experiment as plain objects: what every part of quadprobe uses after validation."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.colour import DisplayEncoding
from quadprobe.stimuli.output import OutputFormat
from quadprobe.stimuli.probes import ProbePoint
from quadprobe.stimuli.scene import Scene
from quadprobe.stimuli.stereo import Eye, StereoMode, anaglyph, compose, eye_screen
from quadprobe.stimuli.tracer import SceneTracer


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
    allow_shadow: bool = False  # a point in cast shadow is accepted
    like: str | None = None  # on the line of sight of this other probe's point


@dataclass(frozen=True)
class ResolvedProbe:
    """A probe with its point found in its scene."""

    spec: ProbeSpec
    point: ProbePoint


@dataclass(frozen=True)
class AnaglyphSpec:
    """Which channels carry each eye, each channel's gain and its encoding (red, green, blue)."""

    glasses: Literal["red_cyan", "red_green", "red_blue"]
    gains: tuple[float, float, float]
    encodings: tuple[DisplayEncoding, DisplayEncoding, DisplayEncoding]


@dataclass(frozen=True)
class StereoSpec:
    """Binocular presentation (`quadprobe.stimuli.stereo`): the mode, half the interocular
    distance in screen pixels, the eye shown first, and the anaglyph's channels."""

    mode: StereoMode
    interocular_cm: float
    half_px: float
    first: Eye
    anaglyph: AnaglyphSpec | None = None
    #: frame-sequential on the lab window: "auto", "never" or "required" quad buffering
    quad_buffer: str = "auto"

    def screen(self, display: Camera) -> Camera:
        """Return the screen each eye's image is drawn on."""
        return eye_screen(display, self.mode)

    def display_frame(
        self,
        display: Camera,
        encoding: DisplayEncoding,
        background_luminance: float,
        codes: list[NDArray[np.uint8]],
        luminance: list[NDArray[np.float64]],
    ) -> NDArray[np.uint8]:
        """Return the display frame of the two eyes' images (left, right): their code images
        composed (H x W), or for an anaglyph their luminance images (H x W x 3).

        Raises
        ------
        ValueError
            For the modes that show one eye at a time (`ONE_EYE_AT_A_TIME`).
        """
        if self.anaglyph is not None:
            a = self.anaglyph
            return anaglyph(luminance[0], luminance[1], a.glasses, a.gains, a.encodings)
        fill = int(encoding.shader_code(np.array([background_luminance]))[0])
        size = (display.width, display.height)
        return compose(codes[0], codes[1], self.mode, size, first=self.first, fill=fill)


@dataclass(frozen=True)
class DisplaySettings:
    """What the session needs of the display beyond its geometry (`camera`) and `encoding`."""

    refresh_hz: float
    background_luminance: float
    dither: bool
    stereo: StereoSpec | None = None
    #: how drive values reach the DAC (`quadprobe.stimuli.output`): rgb8 unless set
    output: OutputFormat = field(default_factory=OutputFormat)
    #: the display section as validated, defaults included (recorded in each session's sidecar)
    record: dict[str, Any] = field(default_factory=dict, compare=False)
    #: the calibration records the display's tables name, by key path: each record's file,
    #: sha256, date and meter (recorded in each session's sidecar)
    calibration_records: dict[str, Any] = field(default_factory=dict, compare=False)


#: The orders a schedule can give its trials (`quadprobe.session.schedule`).
Order = Literal["random", "sequential", "blocked_by_scene"]


def pair_count(n_probes: int, sample: int | None) -> int:
    """Return the number of pairs of a scene with `n_probes` probes (each shown in both orders)."""
    pairs = n_probes * (n_probes - 1) // 2
    return pairs if sample is None else min(sample, pairs)


@dataclass(frozen=True)
class DesignSpec:
    """How trials are scheduled (`quadprobe.session.schedule`)."""

    repetitions: int
    order: Order
    practice_trials: int
    break_every: int
    #: what the observer does (`quadprobe.tasks`)
    task: str = "gauge"
    #: the settings the task built from its section (`quadprobe.tasks`: depth_pairs, the
    #: pairs drawn per scene; slant_2afc, its procedures and comparison scenes); None: none
    task_spec: Any = None


@dataclass(frozen=True)
class ProbeMarkSpec:
    """The blinking dot that marks the point to judge."""

    blink_hz: float
    radius_px: float
    luminance: float
    duration_s: float
    outline_px: float = 1.0
    outline_luminance: float = 0.0


@dataclass(frozen=True)
class GaugeSpec:
    """The gauge figure and its initial setting."""

    radius_px: float
    initial: Literal["random", "fixed"]
    initial_slant_deg: float
    initial_tilt_deg: float
    luminance: float = 1.0
    line_width_px: float = 1.5
    stick_length: float = 1.0
    outline_px: float = 1.0
    outline_luminance: float = 0.0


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
    (`quadprobe.config.identity`): a resumed session must find it unchanged.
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
    #: what validation found worth saying that does not stop the experiment
    warnings: tuple[str, ...] = field(default=(), compare=False)

    @property
    def view_camera(self) -> Camera:
        """Return the camera of the view probes are given in: the display's, or for a stereo
        display the cyclopean eye on an eye's screen (half the display in the side-by-side
        and top-and-bottom modes)."""
        st = self.display.stereo
        return self.camera if st is None else st.screen(self.camera)

    def tracer(self, scene_id: str) -> SceneTracer:
        """Return the float64 reference tracer of one scene, in the view probes are given in."""
        return SceneTracer(self.scenes[scene_id], self.view_camera)
