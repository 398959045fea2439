"""The experiment file's schema (schema_version 1): frozen pydantic models with strict bounds.

These models are the boundary: YAML is validated into them once, and `quadprobe.config.build` turns
them into plain domain objects that the rest of quadprobe uses. ``data_schema/
experiment.schema.json`` is generated from `ExperimentModel` (``python -m quadprobe.schemas``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal, cast

from pydantic import (
    Discriminator,
    Field,
    Tag,
    create_model,
    field_validator,
    model_validator,
)

from quadprobe.config import rules
from quadprobe.config.fields import (
    Angle,
    Count,
    Finite,
    Flag,
    Id,
    Length,
    MarkSize,
    OutlineWidth,
    Position,
    Real,
    Seconds,
    StrictModel,
    Unit,
)
from quadprobe.config.limits import (
    MAX_PROBES,
    MAX_SCENES,
    MAX_SIDE_PX,
    MAX_SURFACES,
    MAX_TRIALS,
)
from quadprobe.tasks import TASKS as _REGISTRY

# --- display ------------------------------------------------------------------------------


class SRGBCalibration(StrictModel):
    """The display follows the sRGB transfer function (IEC 61966-2-1)."""

    eotf: Literal["sRGB"]


class BT1886Calibration(StrictModel):
    """The display follows ITU-R BT.1886 (a 2.4 power law for a zero black level)."""

    eotf: Literal["BT.1886"]


class GammaCalibration(StrictModel):
    """The display's luminance is code value ** gamma (normalised)."""

    eotf: Literal["gamma"]
    gamma: Annotated[Finite, Field(ge=0.1, le=10.0)] = 2.2


class LutCalibration(StrictModel):
    """A measured table: CSV of code value (0-255) and luminance in cd/m^2, monotonic."""

    eotf: Literal["lut"]
    lut_csv: str = Field(description="path to the CSV, relative to the experiment file")
    record: str | None = Field(
        default=None, description="the calibration's record (calibration.json of `quadprobe "
        "calibrate`), relative to the experiment file: it must name this table; its date, "
        "meter and sha256 go in each session's sidecar",
    )  # fmt: skip
    max_age_days: Annotated[Count, Field(ge=1, le=36500)] | None = Field(
        default=None, description="validate warns when the record is older than this"
    )

    @model_validator(mode="after")
    def _age_needs_a_record(self) -> LutCalibration:
        rules.age_needs_a_record(self)
        return self


Calibration = Annotated[
    SRGBCalibration | BT1886Calibration | GammaCalibration | LutCalibration,
    Field(discriminator="eotf"),
]


class ChannelCalibrationModel(StrictModel):
    """Per colour channel, how its code values map to luminance (default: the display's)."""

    red: Calibration | None = None
    green: Calibration | None = None
    blue: Calibration | None = None


class AnaglyphModel(StrictModel):
    """A colour anaglyph: the left eye's image in red, the right eye's in the glasses' other
    colour; each channel's relative luminance scaled by its gain, then encoded through that
    channel's calibration."""

    glasses: Literal["red_cyan", "red_green", "red_blue"] = "red_cyan"
    gains: tuple[Unit, Unit, Unit] = Field(
        default=(1.0, 1.0, 1.0), description="red, green, blue: the eye image's luminance x gain"
    )
    calibration: ChannelCalibrationModel = ChannelCalibrationModel()


class StereoModel(StrictModel):
    """Binocular presentation: how the two eye images share the display, and the eyes' spacing."""

    mode: Literal[
        "side_by_side", "side_by_side_crossed", "top_bottom", "anaglyph", "interleaved_rows",
        "interleaved_columns", "frame_sequential", "two_windows",
    ]  # fmt: skip
    interocular_cm: Annotated[Finite, Field(ge=3.0, le=10.0)] = 6.3
    first: Literal["left", "right"] = Field(
        default="left",
        description="the eye shown first: top half, row or column 0, even frames, first window",
    )
    anaglyph: AnaglyphModel | None = None
    quad_buffer: Literal["auto", "never", "required"] = Field(
        default="auto",
        description="frame_sequential on the lab display: quad-buffered OpenGL stereo "
        "(GL_BACK_LEFT and GL_BACK_RIGHT, the driver alternating them for the glasses) where the "
        "GL offers it (auto), never, or required (the session refuses to start without it); "
        "otherwise alternate frames",
    )

    @model_validator(mode="after")
    def _quad_buffer_is_frame_sequential(self) -> StereoModel:
        rules.quad_buffer_is_frame_sequential(self)
        return self


class DisplayOutputModel(StrictModel):
    """How drive values reach the display's DAC beyond 8 bits (`quadprobe.stimuli.output`)."""

    mode: Literal[
        "rgb8", "rgb10", "pseudo_gray", "mono++", "m16", "color++", "c48", "bits++",
        "videoswitcher",
    ] = Field(
        description="rgb8: 8-bit grey (no formatting); rgb10: a 10-bit-per-channel framebuffer; "
        "pseudo_gray: 1786 levels by bit-stealing on 8-bit RGB; mono++/m16: 16-bit grey in red "
        "(high byte) and green (low byte), CRS Bits++/Bits# and VPixx; color++/c48: a pair of "
        "columns per pixel, high bytes then low; bits++: 8-bit indices of a 16-bit CLUT sent in "
        "the frame's top row; videoswitcher: blue and red mixed by the attenuator",
    )  # fmt: skip
    columns: Literal["subsample", "average"] = Field(
        default="subsample",
        description="color++/c48: a pair of columns shows its even column's drive value "
        "(subsample) or the mean of the two (average)",
    )
    blue_to_red: Annotated[Count, Field(ge=1, le=255)] | None = Field(
        default=None,
        description="videoswitcher: the box's blue-to-red ratio, as measured for it (required)",
    )

    @model_validator(mode="after")
    def _settings_of_the_mode(self) -> DisplayOutputModel:
        rules.output_settings(self)
        return self


class DisplayModel(StrictModel):
    """The lab display and where the observer's eye is."""

    resolution_px: tuple[
        Annotated[Count, Field(ge=1, le=MAX_SIDE_PX)], Annotated[Count, Field(ge=1, le=MAX_SIDE_PX)]
    ]
    size_cm: tuple[
        Annotated[Finite, Field(gt=0.0, le=1e4)], Annotated[Finite, Field(gt=0.0, le=1e4)]
    ]
    viewing_distance_cm: Annotated[Finite, Field(gt=0.0, le=1e5)]
    refresh_hz: Annotated[Finite, Field(ge=1.0, le=1000.0)] = 60.0
    eye_offset_px: tuple[
        Annotated[Finite, Field(ge=-1e6, le=1e6)], Annotated[Finite, Field(ge=-1e6, le=1e6)]
    ] = (0.0, 0.0)
    calibration: Calibration = SRGBCalibration(eotf="sRGB")
    max_luminance_cd_m2: Annotated[Finite, Field(gt=0.0, le=1e5)] = 100.0
    background_luminance: Unit = 0.05
    dither: Flag = Field(default=False, description="ordered dithering before 8-bit quantisation")
    stereo: StereoModel | None = None
    output: DisplayOutputModel | None = Field(
        default=None, description="luminance beyond 8 bits: the output encoding (default rgb8)"
    )

    @model_validator(mode="after")
    def _output_fits_the_display(self) -> DisplayModel:
        rules.output_fits_the_display(self)
        return self


# --- scenes -------------------------------------------------------------------------------


class LightModel(StrictModel):
    """A distant light (direction towards it by slant/tilt, axis convention) or a point light
    (position_px), ambient and intensity, and whether it casts shadows."""

    slant_deg: Annotated[Finite, Field(ge=0.0, le=180.0)] = 30.0
    tilt_deg: Angle = 135.0
    ambient: Unit = 0.1
    intensity: Annotated[Finite, Field(ge=0.0, le=100.0)] = 0.9
    cast_shadows: Flag = Field(
        default=False,
        description="a point is lit only by the ambient term where the ray from it towards "
        "the light meets a surface of the scene first",
    )
    position_px: tuple[Position, Position, Position] | None = Field(
        default=None, description="a point light at this eye-frame point (px), instead of a "
        "distant light's slant and tilt",
    )  # fmt: skip
    falloff_reference_px: Annotated[Finite, Field(gt=0.0)] | None = Field(
        default=None, description="a point light's inverse-square falloff: the distance (px) "
        "at which it gives `intensity`",
    )  # fmt: skip

    @model_validator(mode="after")
    def _point_or_distant(self) -> LightModel:
        rules.point_or_distant(self)
        return self


class MaterialModel(StrictModel):
    """Lambertian albedo plus an optional Blinn-Phong highlight."""

    albedo: Unit = 0.8
    specular: Annotated[Finite, Field(ge=0.0, le=100.0)] = 0.0
    shininess: Annotated[Finite, Field(gt=0.0, le=1e4)] = 20.0


class TextureModel(StrictModel):
    """A solid texture in the surface's local frame (none, checker, dots or random dots)."""

    kind: Literal["none", "checker", "dots", "random_dots"] = "none"
    size_px: Annotated[Finite, Field(ge=0.1, le=1e6)] = 20.0
    contrast: Unit = 0.5
    dot_radius_px: Annotated[Finite, Field(ge=0.01, le=1e6)] | None = Field(
        default=None, description="default: size_px / 4"
    )
    seed: Annotated[Count, Field(ge=0, le=2**32 - 1)] = Field(
        default=0, description="random_dots: which pattern (the same in both eyes)"
    )
    resample: Literal["never", "trial", "frame"] = Field(
        default="never",
        description="random_dots in a session: a new pattern every trial or every frame, its "
        "seed derived from seed, the session seed, the trial and the frame",
    )
    lifetime_s: Annotated[Finite, Field(ge=0.005, le=3600.0)] | None = Field(
        default=None,
        description="random_dots: each dot lives this long, then is reborn elsewhere in its "
        "cell, the cells' rebirths spread evenly (a surface drawn at every frame)",
    )

    @model_validator(mode="after")
    def _random_dots_fit_their_cells(self) -> TextureModel:
        rules.random_dots_fit_their_cells(self)
        return self


Slab = tuple[Position, Position]
Rotation = tuple[Literal["x", "y", "z"], Angle]


class MotionModel(StrictModel):
    """A surface (or a whole scene) turning over time: quadprobe.stimuli.motion defines it."""

    axis: Literal["x", "y", "z"] | tuple[Position, Position, Position] = Field(
        default="y", description="eye frame: x, y, z or a direction [x, y, z]"
    )
    about_px: tuple[Position, Position, Position] | None = Field(
        default=None,
        description="the point the axis runs through (eye frame); default: the surface's centre "
        "(for a scene's motion, the mean of its surfaces' centres)",
    )
    waveform: Literal["sine", "triangle", "constant"] = "sine"
    amplitude_deg: Annotated[Finite, Field(ge=0.0, le=180.0)] = Field(
        default=0.0, description="sine and triangle: the largest angle (constant ignores it)"
    )
    period_s: Annotated[Finite, Field(gt=0.0, le=3600.0)]
    phase_deg: Angle = 0.0
    frames_per_cycle: Annotated[Count, Field(ge=2, le=10000)] | None = Field(
        default=None, description="apparent motion: this many held poses a cycle"
    )

    @model_validator(mode="after")
    def _moves(self) -> MotionModel:
        rules.moves(self)
        return self


class _NamedSurface(StrictModel):
    rotate_deg: Annotated[list[Rotation], Field(max_length=64)] = Field(
        default_factory=list, description="applied in order"
    )
    translate_px: tuple[Position, Position, Position]
    material: MaterialModel = MaterialModel()
    texture: TextureModel = TextureModel()
    clip: dict[Literal["u", "v", "w"], Slab] | None = Field(
        default=None, description="local-frame slabs [lo, hi]"
    )
    motion: MotionModel | None = None


class SphereModel(_NamedSurface):
    type: Literal["sphere"]
    radius_px: Length


class ThreeAxisModel(_NamedSurface):
    type: Literal["ellipsoid", "hyperboloid_one_sheet", "hyperboloid_two_sheets", "elliptic_cone"]
    semi_axes_px: tuple[Length, Length, Length]


class CylinderModel(_NamedSurface):
    type: Literal["elliptic_cylinder", "hyperbolic_cylinder"]
    semi_axes_px: tuple[Length, Length]


class ParaboloidModel(_NamedSurface):
    type: Literal["elliptic_paraboloid", "hyperbolic_paraboloid"]
    semi_axes_px: tuple[Length, Length]
    depth_scale_px: Length


class ParabolicCylinderModel(_NamedSurface):
    type: Literal["parabolic_cylinder"]
    semi_axes_px: tuple[Length]
    depth_scale_px: Length


class Coefficients(StrictModel):
    """The ten coefficients of Eq. 1 in the eye frame (px units; any common scale)."""

    a11: Real
    a22: Real
    a33: Real
    a12: Real
    a13: Real
    a23: Real
    a14: Real
    a24: Real
    a34: Real
    a44: Real


class GeneralModel(StrictModel):
    type: Literal["general"]
    coefficients: Coefficients
    material: MaterialModel = MaterialModel()
    texture: TextureModel = TextureModel()
    clip: dict[Literal["x", "y", "z"], Slab] | None = Field(
        default=None, description="eye-frame slabs [lo, hi]"
    )


class ContourMatchModel(StrictModel):
    """A relative of another surface with exactly its outline from the eye (its occluding
    contour): that surface's relief scaled and sheared about its centre along the lines of
    sight (quadprobe.stimuli.contours), resolved into a general quadric."""

    type: Literal["contour_match"]
    of: (
        Annotated[Count, Field(ge=0, le=MAX_SURFACES)]
        | Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_-]*\.[0-9]+$")]
    ) = Field(
        description="the surface to match: its index in this scene, or <scene id>.<index>; "
        "an unclipped sphere or ellipsoid given by its type",
    )
    depth_scale: Annotated[Finite, Field(gt=0.0, le=100.0)] = Field(
        default=1.0, description="the relief along the line of sight through the centre, times"
    )
    shear_deg: tuple[
        Annotated[Finite, Field(gt=-90.0, lt=90.0)], Annotated[Finite, Field(gt=-90.0, lt=90.0)]
    ] = Field(
        default=(0.0, 0.0),
        description="depth added at tan(angle) px per px to the right and upwards, at the centre",
    )
    material: MaterialModel = MaterialModel()
    texture: TextureModel = TextureModel()


Surface = Annotated[
    SphereModel
    | ThreeAxisModel
    | CylinderModel
    | ParaboloidModel
    | ParabolicCylinderModel
    | GeneralModel
    | ContourMatchModel,
    Field(discriminator="type"),
]


class SceneModel(StrictModel):
    id: Id
    light: LightModel = LightModel()
    antialias: Annotated[Count, Field(ge=1, le=8)] = 1
    surfaces: Annotated[list[Surface], Field(min_length=1, max_length=MAX_SURFACES)]
    motion: MotionModel | None = Field(
        default=None, description="every surface turning together (none with its own motion)"
    )
    projection: Literal["perspective", "orthographic"] = Field(
        default="perspective",
        description="perspective: rays from the eye; orthographic: parallel rays along the "
        "line of sight, one screen pixel per pixel of x and y at every depth (no perspective "
        "cues; kinetic-depth studies); monocular displays only",
    )

    @field_validator("surfaces", mode="before")
    @classmethod
    def _contour_match_entries(cls, value: Any) -> Any:
        return rules.contour_match_entries(value)

    @model_validator(mode="after")
    def _one_motion_per_surface(self) -> SceneModel:
        rules.one_motion_per_surface(self)
        return self


# --- probes, design, trial, output --------------------------------------------------------


class NormalSpec(StrictModel):
    """A visible-side normal by slant and tilt in the axis convention (degrees)."""

    slant_deg: Annotated[Finite, Field(ge=0.0, lt=90.0)]
    tilt_deg: Angle


class PixelProbeModel(StrictModel):
    id: Id
    scene: Id
    pixel: tuple[
        Annotated[Count, Field(ge=0, le=MAX_SIDE_PX)], Annotated[Count, Field(ge=0, le=MAX_SIDE_PX)]
    ]
    allow_shadow: Flag = Field(
        default=False,
        description="accept a point in cast shadow (lit by the ambient term only); otherwise "
        "such a point is refused",
    )


class NormalProbeModel(StrictModel):
    id: Id
    scene: Id
    normal: NormalSpec
    surface: Annotated[Count, Field(ge=0, le=MAX_SURFACES)] = 0
    near_px: tuple[Position, Position] | None = Field(
        default=None, description="required on cylinders and cones: pick the point nearest this"
    )
    allow_shadow: Flag = Field(
        default=False,
        description="accept a point in cast shadow (lit by the ambient term only); otherwise "
        "such a point is refused",
    )


class GridSpec(StrictModel):
    """A lattice of pixel probes over the visible surface."""

    spacing_px: Annotated[
        Finite, Field(ge=1.0, le=1e5, description="distance between lattice points")
    ]
    margin_px: Annotated[Finite, Field(ge=0.0, le=1e5)] = Field(
        default=0.0, description="least distance from a silhouette, clip or occluding edge"
    )
    pattern: Literal["square", "hex"] = "hex"


class GridProbeModel(StrictModel):
    id: Id
    scene: Id
    grid: GridSpec
    surface: Annotated[Count, Field(ge=0, le=MAX_SURFACES)] | None = Field(
        default=None, description="only points on this surface (default: any surface)"
    )
    allow_shadow: Flag = Field(
        default=False,
        description="keep lattice points in cast shadow; otherwise they are left out, and the "
        "margin is kept from the shadow's edge too",
    )


class LikeProbeModel(StrictModel):
    """The point of this scene on the line of sight of another probe's point: two stimuli
    probed at the same image position (a contour-matched relative, another shading)."""

    id: Id
    scene: Id
    like: Id = Field(description="the id of a pixel or normal probe of another scene")
    allow_shadow: Flag = Field(
        default=False,
        description="accept a point in cast shadow (lit by the ambient term only); otherwise "
        "such a point is refused",
    )


Probe = Annotated[
    Annotated[PixelProbeModel, Tag("pixel")]
    | Annotated[NormalProbeModel, Tag("normal")]
    | Annotated[GridProbeModel, Tag("grid")]
    | Annotated[LikeProbeModel, Tag("like")],
    Discriminator(
        rules.probe_kind,
        custom_error_type="probe_kind",
        custom_error_message=(
            "a probe needs pixel: [i, j], normal: {slant_deg, tilt_deg}, grid: {spacing_px}, "
            "or like: <probe id>"
        ),
    ),
]


class _Design(StrictModel):
    # How trials are scheduled: the fields every task's design holds (`DesignModel` puts the
    # task and each task's section before them). No docstring: the schema's design has none.

    repetitions: Annotated[Count, Field(ge=1, le=10_000)] = 1
    order: Literal["random", "sequential", "blocked_by_scene"] = "random"
    practice_trials: Annotated[Count, Field(ge=0, le=10_000)] = 0
    break_every: Annotated[Count, Field(ge=0, le=MAX_TRIALS)] = Field(
        default=0, description="0: no breaks"
    )


#: The tasks a session can ask of the observer, by `design.task` (`quadprobe.tasks`).
TASKS = tuple(_REGISTRY)


def _design_model() -> type[_Design]:
    """Return the design section's model: `task`, one of the registry's, then each task's own
    section (`design.<key>`, None where absent), then the fields every task shares (`_Design`,
    which the type checker sees)."""
    fields: dict[str, Any] = {
        "task": (Literal[TASKS], Field(default="gauge", description="; ".join(
            f"{t.name}: {t.summary}" for t in _REGISTRY.values()))),
    }  # fmt: skip
    for t in _REGISTRY.values():
        if t.section is not None:
            fields[t.section.key] = (
                t.section.model | None,
                Field(default=None, description=t.section.description),
            )
    for name, info in _Design.model_fields.items():
        fields[name] = (info.annotation, info)
    design = create_model("DesignModel", __base__=StrictModel, __module__=__name__, **fields)
    return cast(type[_Design], design)


if TYPE_CHECKING:

    class DesignModel(_Design):
        task: str = "gauge"  # and each task's section, read by name (`Task.section_of`)

else:
    DesignModel = _design_model()


class ProbeMarkModel(StrictModel):
    """The blinking probe that marks the point to judge."""

    blink_hz: Annotated[Finite, Field(gt=0.0, le=500.0)] = 2.0
    radius_px: MarkSize = 3.0
    luminance: Unit = Field(default=1.0, description="relative luminance of the probe dot")
    duration_s: Seconds = Field(
        default=1.0, description="how long the probe blinks before the gauge appears"
    )
    outline_px: OutlineWidth = Field(
        default=1.0, description="a ring of outline_luminance around the dot (0: none), so that "
        "it reads on a light surface as on a dark one",
    )  # fmt: skip
    outline_luminance: Unit = Field(default=0.0, description="relative luminance of the ring")


class GaugeModel(StrictModel):
    """The gauge figure the observer sets: a circle with a stick along its normal."""

    radius_px: MarkSize = 30.0
    luminance: Unit = Field(
        default=1.0, description="relative luminance of the circle and stick (the calibration "
        "makes it a code value)",
    )  # fmt: skip
    line_width_px: Annotated[Finite, Field(ge=0.5, le=20.0)] = 1.5
    stick_length: Annotated[Finite, Field(gt=0.0, le=5.0)] = Field(
        default=1.0, description="the stick's length over the circle's radius"
    )
    outline_px: OutlineWidth = Field(
        default=1.0, description="an outline of outline_luminance on each side of the lines (0: "
        "none), so that the gauge reads on a light surface as on a dark one",
    )  # fmt: skip
    outline_luminance: Unit = Field(default=0.0, description="relative luminance of the outline")
    initial: Literal["random", "fixed"] = Field(
        default="random", description="random: slant 10-70 deg, any tilt (recorded); fixed: below"
    )
    initial_slant_deg: Annotated[Finite, Field(ge=0.0, lt=90.0)] = 30.0
    initial_tilt_deg: Angle = 90.0


class TrialModel(StrictModel):
    """What happens in each trial: a blank, the stimulus with the blinking probe, the gauge."""

    blank_s: Seconds = Field(default=0.5, description="blank screen first")
    probe: ProbeMarkModel = ProbeMarkModel()
    gauge: GaugeModel = GaugeModel()


class OutputModel(StrictModel):
    dir: Annotated[str, Field(min_length=1, max_length=4096, pattern=r"^[^\x00]*$")] = "data"


class ExperimentModel(StrictModel):
    """A quadprobe experiment: display, scenes, probes and design (schema_version 1)."""

    schema_version: Literal[1]
    name: Id
    seed: Annotated[Count, Field(ge=-(2**63), le=2**63 - 1)] = 0
    display: DisplayModel
    scenes: Annotated[list[SceneModel], Field(min_length=1, max_length=MAX_SCENES)]
    probes: Annotated[list[Probe], Field(max_length=MAX_PROBES)] = Field(default_factory=list)
    design: DesignModel = DesignModel()
    trial: TrialModel = TrialModel()
    output: OutputModel = OutputModel()

    @field_validator("schema_version", mode="before")
    @classmethod
    def _version_is_a_number(cls, value: Any) -> Any:
        return rules.version_is_a_number(value)
