"""The experiment file (schema_version 1): YAML -> frozen pydantic models -> plain domain objects.

Validation happens once, here. Every problem a user can cause becomes one line naming the file,
the line where known, and the key path (``scenes[1].surfaces[0].semi_axes_px``); the engine in
`stimuli/` never sees pydantic. ``data_schema/experiment.schema.json`` is generated from
`ExperimentModel` (``python -m app.schemas``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Strict,
    Tag,
    ValidationError,
    field_validator,
)

from app.recording import SAFE_ID
from app.yaml_input import YamlInputError, load_document
from stimuli.camera import Camera, CameraError
from stimuli.colour import CalibrationError, DisplayEncoding, load_lut
from stimuli.geometry import SURFACE_TYPES, GeometryError, Quadric, make_general, make_surface
from stimuli.orientation import normal_from_slant_tilt_axis
from stimuli.probes import ProbeError, ProbePoint, grid_pixels, resolve_normal, resolve_pixel
from stimuli.reference import SceneTracer, render_gbuffer, screen_bounds, union_bounds
from stimuli.scene import Light, Material, Scene, SceneSurface, Texture

# --- numbers: finite, never a boolean, within bounds no real study reaches -------------------
#
# Every number is strict (`true` is not 1) and finite (no .nan or .inf). The bounds are far
# beyond any study and keep every computation finite: a length of 1e9 px is 300 km on a lab
# display, and 1e-3 px is a thousandth of a pixel.

#: Lengths of surfaces (radius, semi-axes, depth scale), px.
LENGTH_PX = (1e-3, 1e9)
#: Positions (translations, clip slabs, probe hints), px either side of the eye.
POSITION_PX = 1e9
#: Angles (rotations, tilts), degrees either way: ten turns.
ANGLE_DEG = 3600.0
#: The display: pixels per side, and pixels in all (a little over 8K UHD, 7680 x 4320).
MAX_SIDE_PX = 16384
MAX_DISPLAY_PX = 40_000_000
#: Counts: scenes, surfaces per scene (the shader holds each surface's uniforms), probes
#: (after grids expand), trials per session, and the stimulus time a session needs at least.
MAX_SCENES = 256
MAX_SURFACES = 16
MAX_PROBES = 10_000
MAX_TRIALS = 100_000
MAX_SESSION_S = 24 * 3600.0
#: Durations of a trial's phases, seconds.
MAX_PHASE_S = 60.0


#: A strict finite float (an int is accepted; a bool, a string, .nan or .inf are not).
Finite = Annotated[float, Strict(), Field(allow_inf_nan=False)]
#: A strict integer (not a bool, not 2.0).
Count = Annotated[int, Strict()]


Unit = Annotated[Finite, Field(ge=0.0, le=1.0)]
Real = Finite
Length = Annotated[Finite, Field(ge=LENGTH_PX[0], le=LENGTH_PX[1])]
Position = Annotated[Finite, Field(ge=-POSITION_PX, le=POSITION_PX)]
Angle = Annotated[Finite, Field(ge=-ANGLE_DEG, le=ANGLE_DEG)]
Seconds = Annotated[Finite, Field(ge=0.0, le=MAX_PHASE_S)]
MarkSize = Annotated[Finite, Field(gt=0.0, le=1e4)]
Flag = Annotated[bool, Strict()]
#: Ids reach file names and CSV cells: a letter or digit first, so none reads as a formula.
Id = Annotated[str, Field(pattern=SAFE_ID)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --- display ------------------------------------------------------------------------------


class SRGBCalibration(_Strict):
    """The display follows the sRGB transfer function (IEC 61966-2-1)."""

    eotf: Literal["sRGB"]


class BT1886Calibration(_Strict):
    """The display follows ITU-R BT.1886 (a 2.4 power law for a zero black level)."""

    eotf: Literal["BT.1886"]


class GammaCalibration(_Strict):
    """The display's luminance is code value ** gamma (normalised)."""

    eotf: Literal["gamma"]
    gamma: Annotated[Finite, Field(ge=0.1, le=10.0)] = 2.2


class LutCalibration(_Strict):
    """A measured table: CSV of code value (0-255) and luminance in cd/m^2, monotonic."""

    eotf: Literal["lut"]
    lut_csv: str = Field(description="path to the CSV, relative to the experiment file")


Calibration = Annotated[
    SRGBCalibration | BT1886Calibration | GammaCalibration | LutCalibration,
    Field(discriminator="eotf"),
]


class DisplayModel(_Strict):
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


# --- scenes -------------------------------------------------------------------------------


class LightModel(_Strict):
    """Direction towards the light by slant/tilt (axis convention), ambient and intensity."""

    slant_deg: Annotated[Finite, Field(ge=0.0, le=180.0)] = 30.0
    tilt_deg: Angle = 135.0
    ambient: Unit = 0.1
    intensity: Annotated[Finite, Field(ge=0.0, le=100.0)] = 0.9


class MaterialModel(_Strict):
    """Lambertian albedo plus an optional Blinn-Phong highlight."""

    albedo: Unit = 0.8
    specular: Annotated[Finite, Field(ge=0.0, le=100.0)] = 0.0
    shininess: Annotated[Finite, Field(gt=0.0, le=1e4)] = 20.0


class TextureModel(_Strict):
    """A solid texture in the surface's local frame (none, checker or dots)."""

    kind: Literal["none", "checker", "dots"] = "none"
    size_px: Annotated[Finite, Field(ge=0.1, le=1e6)] = 20.0
    contrast: Unit = 0.5
    dot_radius_px: Annotated[Finite, Field(ge=0.01, le=1e6)] | None = Field(
        default=None, description="default: size_px / 4"
    )


Slab = tuple[Position, Position]
Rotation = tuple[Literal["x", "y", "z"], Angle]


class _NamedSurface(_Strict):
    rotate_deg: Annotated[list[Rotation], Field(max_length=64)] = Field(
        default_factory=list, description="applied in order"
    )
    translate_px: tuple[Position, Position, Position]
    material: MaterialModel = MaterialModel()
    texture: TextureModel = TextureModel()
    clip: dict[Literal["u", "v", "w"], Slab] | None = Field(
        default=None, description="local-frame slabs [lo, hi]"
    )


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


class Coefficients(_Strict):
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


class GeneralModel(_Strict):
    type: Literal["general"]
    coefficients: Coefficients
    material: MaterialModel = MaterialModel()
    texture: TextureModel = TextureModel()
    clip: dict[Literal["x", "y", "z"], Slab] | None = Field(
        default=None, description="eye-frame slabs [lo, hi]"
    )


Surface = Annotated[
    SphereModel
    | ThreeAxisModel
    | CylinderModel
    | ParaboloidModel
    | ParabolicCylinderModel
    | GeneralModel,
    Field(discriminator="type"),
]


class SceneModel(_Strict):
    id: Id
    light: LightModel = LightModel()
    antialias: Annotated[Count, Field(ge=1, le=8)] = 1
    surfaces: Annotated[list[Surface], Field(min_length=1, max_length=MAX_SURFACES)]


# --- probes, design, trial, output --------------------------------------------------------


class NormalSpec(_Strict):
    """A visible-side normal by slant and tilt in the axis convention (degrees)."""

    slant_deg: Annotated[Finite, Field(ge=0.0, lt=90.0)]
    tilt_deg: Angle


class PixelProbeModel(_Strict):
    id: Id
    scene: Id
    pixel: tuple[
        Annotated[Count, Field(ge=0, le=MAX_SIDE_PX)], Annotated[Count, Field(ge=0, le=MAX_SIDE_PX)]
    ]


class NormalProbeModel(_Strict):
    id: Id
    scene: Id
    normal: NormalSpec
    surface: Annotated[Count, Field(ge=0, le=MAX_SURFACES)] = 0
    near_px: tuple[Position, Position] | None = Field(
        default=None, description="required on cylinders and cones: pick the point nearest this"
    )


class GridSpec(_Strict):
    """A lattice of pixel probes over the visible surface."""

    spacing_px: Annotated[
        Finite, Field(ge=1.0, le=1e5, description="distance between lattice points")
    ]
    margin_px: Annotated[Finite, Field(ge=0.0, le=1e5)] = Field(
        default=0.0, description="least distance from a silhouette, clip or occluding edge"
    )
    pattern: Literal["square", "hex"] = "hex"


class GridProbeModel(_Strict):
    id: Id
    scene: Id
    grid: GridSpec
    surface: Annotated[Count, Field(ge=0, le=MAX_SURFACES)] | None = Field(
        default=None, description="only points on this surface (default: any surface)"
    )


def _probe_kind(value: Any) -> str | None:
    if isinstance(value, dict):
        for kind in ("pixel", "normal", "grid"):
            if kind in value:
                return kind
        return None
    if isinstance(value, GridProbeModel):
        return "grid"
    return "pixel" if isinstance(value, PixelProbeModel) else "normal"


Probe = Annotated[
    Annotated[PixelProbeModel, Tag("pixel")]
    | Annotated[NormalProbeModel, Tag("normal")]
    | Annotated[GridProbeModel, Tag("grid")],
    Discriminator(
        _probe_kind,
        custom_error_type="probe_kind",
        custom_error_message=(
            "a probe needs pixel: [i, j], normal: {slant_deg, tilt_deg}, or grid: {spacing_px}"
        ),
    ),
]


class DesignModel(_Strict):
    repetitions: Annotated[Count, Field(ge=1, le=10_000)] = 1
    order: Literal["random", "sequential", "blocked_by_scene"] = "random"
    practice_trials: Annotated[Count, Field(ge=0, le=10_000)] = 0
    break_every: Annotated[Count, Field(ge=0, le=MAX_TRIALS)] = Field(
        default=0, description="0: no breaks"
    )


class ProbeMarkModel(_Strict):
    """The blinking probe that marks the point to judge."""

    blink_hz: Annotated[Finite, Field(gt=0.0, le=500.0)] = 2.0
    radius_px: MarkSize = 3.0
    luminance: Unit = Field(default=1.0, description="relative luminance of the probe dot")
    duration_s: Seconds = Field(
        default=1.0, description="how long the probe blinks before the gauge appears"
    )


class GaugeModel(_Strict):
    """The gauge figure the observer sets: a circle with a stick along its normal."""

    radius_px: MarkSize = 30.0
    initial: Literal["random", "fixed"] = Field(
        default="random", description="random: slant 10-70 deg, any tilt (recorded); fixed: below"
    )
    initial_slant_deg: Annotated[Finite, Field(ge=0.0, lt=90.0)] = 30.0
    initial_tilt_deg: Angle = 90.0


class TrialModel(_Strict):
    """What happens in each trial: a blank, the stimulus with the blinking probe, the gauge."""

    blank_s: Seconds = Field(default=0.5, description="blank screen first")
    probe: ProbeMarkModel = ProbeMarkModel()
    gauge: GaugeModel = GaugeModel()


class OutputModel(_Strict):
    dir: Annotated[str, Field(min_length=1, max_length=4096, pattern=r"^[^\x00]*$")] = "data"


class ExperimentModel(_Strict):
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
        if isinstance(value, bool):
            raise ValueError("schema_version is the number 1, not a boolean")
        return value


# --- errors with file, key path and line ----------------------------------------------------


class ConfigError(Exception):
    """The experiment file has problems; `problems` holds one line per problem."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = problems


Loc = tuple[str | int, ...]


def _format_path(loc: Loc) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


class _Lines:
    """Line numbers of the YAML nodes, by key path."""

    def __init__(self, root: yaml.Node | None) -> None:
        self.root = root

    def resolve(self, loc: Loc) -> tuple[Loc, int | None]:
        """Return the path with pydantic's union tags dropped, and the line of its deepest node.

        A tag is a name in the error's location that is not a key of the mapping it sits in,
        while the next name is (or is a known tag with more path after it).
        """
        node = self.root
        line = node.start_mark.line + 1 if node is not None else None
        clean: list[str | int] = []
        for pos, part in enumerate(loc):
            nxt = loc[pos + 1] if pos + 1 < len(loc) else None
            if isinstance(node, yaml.MappingNode) and isinstance(part, str):
                keys = {getattr(k, "value", None): v for k, v in node.value}
                tag = nxt is not None and (
                    (part not in keys and (nxt in keys or part in _TAGS))
                    or (part in _TAGS and nxt in keys)  # a tag that is also a key ('pixel')
                )
                if tag:
                    continue  # a discriminated-union tag
                clean.append(part)
                child = keys.get(part)
                if child is None:
                    node = None
                    continue
                node = child
                line = node.start_mark.line + 1
            elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
                clean.append(part)
                if part < len(node.value):
                    node = node.value[part]
                    line = node.start_mark.line + 1
                else:
                    node = None
            elif isinstance(part, str) and part in _TAGS and nxt is not None:
                continue
            else:
                clean.append(part)
                node = None
        return tuple(clean), line


# names pydantic puts in error locations for discriminated unions: surface types, calibration
# kinds and probe kinds
_TAGS = {*SURFACE_TYPES, "general", "sRGB", "BT.1886", "gamma", "lut", "pixel", "normal"}


def read_yaml(path: Path) -> tuple[Any, _Lines]:
    """Return the parsed YAML and its line map, or raise ConfigError for unreadable input."""
    try:
        data, node = load_document(path)
    except YamlInputError as exc:
        raise ConfigError(exc.problems) from None
    if not isinstance(data, dict):
        raise ConfigError(
            [
                f"{path}: an experiment file must be a YAML mapping (key: value), "
                f"not {type(data).__name__}"
            ]
        )
    return data, _Lines(node)


def _describe(err: dict[str, Any]) -> str:
    msg = str(err["msg"])
    if err["type"] == "extra_forbidden":
        return "unknown key"
    if err["type"] == "missing":
        return "required key is missing"
    if err["type"] == "union_tag_invalid":
        ctx = err.get("ctx", {})
        key = str(ctx.get("discriminator", "type")).strip("'")
        return f"unknown {key} {ctx.get('tag')!r}; expected one of {ctx.get('expected_tags')}"
    return msg


def parse_experiment(path: Path) -> tuple[ExperimentModel, _Lines]:
    """Return the validated model of an experiment file, or raise ConfigError."""
    data, lines = read_yaml(path)
    try:
        return ExperimentModel.model_validate(data), lines
    except ValidationError as exc:
        problems = []
        for err in exc.errors():
            clean, line = lines.resolve(tuple(err["loc"]))
            where = f"{path}:{line}" if line is not None else str(path)
            problems.append(f"{where}: {_format_path(clean)}: {_describe(dict(err))}")
        raise ConfigError(problems) from None


# --- domain objects ---------------------------------------------------------------------------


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
class Experiment:
    """A validated experiment as plain objects."""

    name: str
    seed: int
    source: Path
    model: ExperimentModel
    camera: Camera
    encoding: DisplayEncoding
    scenes: dict[str, Scene]
    probes: tuple[ProbeSpec, ...]

    def tracer(self, scene_id: str) -> SceneTracer:
        """Return the float64 reference tracer of one scene."""
        return SceneTracer(self.scenes[scene_id], self.camera)


def _quadric(model: Any) -> Quadric:
    if isinstance(model, GeneralModel):
        clip: dict[str, tuple[float, float]] = {
            str(k): (float(v[0]), float(v[1])) for k, v in (model.clip or {}).items()
        }
        return make_general(model.coefficients.model_dump(), clip or None)
    semi = [model.radius_px] if isinstance(model, SphereModel) else list(model.semi_axes_px)
    clip = {str(k): (float(v[0]), float(v[1])) for k, v in (model.clip or {}).items()}
    return make_surface(
        model.type,
        semi_axes=semi,
        depth_scale=getattr(model, "depth_scale_px", None),
        rotate_deg=[(a, float(d)) for a, d in model.rotate_deg],
        translate=model.translate_px,
        clip=clip or None,
    )


def _texture(m: TextureModel) -> Texture:
    radius = m.dot_radius_px if m.dot_radius_px is not None else m.size_px / 4
    return Texture(kind=m.kind, size_px=m.size_px, contrast=m.contrast, dot_radius_px=radius)


def build_experiment(path: Path, *, resolve: bool = True) -> tuple[Experiment, list[ResolvedProbe]]:
    """Return the experiment of a file and its resolved probes, or raise ConfigError.

    Checks beyond the schema: unique scene and probe ids, probes naming existing scenes and
    surfaces, square pixels, surfaces that exist (real points, clip slabs keeping some of it),
    a calibration table that exists, and (with `resolve`) every probe having a visible point.
    """
    model, lines = parse_experiment(path)
    problems: list[str] = []

    def add(loc: Loc, msg: str) -> None:
        clean, line = lines.resolve(loc)
        where = f"{path}:{line}" if line is not None else str(path)
        problems.append(f"{where}: {_format_path(clean)}: {msg}")

    d = model.display
    area = d.resolution_px[0] * d.resolution_px[1]
    if area > MAX_DISPLAY_PX:
        add(("display", "resolution_px"),
            f"{d.resolution_px[0]} x {d.resolution_px[1]} = {area} pixels; at most "
            f"{MAX_DISPLAY_PX} (a float64 G-buffer holds about 105 bytes a pixel)")  # fmt: skip
    camera: Camera | None = None
    try:
        camera = Camera.from_display(
            d.resolution_px, d.size_cm, d.viewing_distance_cm, d.eye_offset_px
        )
    except CameraError as exc:
        add(("display", "size_cm"), str(exc))
    encoding: DisplayEncoding | None = None
    cal = d.calibration
    if isinstance(cal, LutCalibration):
        lut = (path.parent / cal.lut_csv).resolve()
        if not lut.is_file():
            add(("display", "calibration", "lut_csv"), f"calibration table {lut} does not exist")
        else:
            try:
                encoding = load_lut(lut, d.max_luminance_cd_m2)
            except CalibrationError as exc:
                add(("display", "calibration", "lut_csv"), str(exc))
    elif isinstance(cal, GammaCalibration):
        encoding = DisplayEncoding("gamma", gamma=cal.gamma)
    else:
        encoding = DisplayEncoding(cal.eotf)

    scenes: dict[str, Scene] = {}
    for si, sm in enumerate(model.scenes):
        if sm.id in scenes:
            add(("scenes", si, "id"), f"duplicate scene id {sm.id!r}")
            continue
        surfaces = []
        for qi, surf in enumerate(sm.surfaces):
            try:
                q = _quadric(surf)
            except GeometryError as exc:
                add(("scenes", si, "surfaces", qi), str(exc))
                continue
            mat = Material(
                albedo=surf.material.albedo,
                specular=surf.material.specular,
                shininess=surf.material.shininess,
            )
            surfaces.append(SceneSurface(q, mat, _texture(surf.texture)))
        light = Light(sm.light.slant_deg, sm.light.tilt_deg, sm.light.ambient, sm.light.intensity)
        scenes[sm.id] = Scene(sm.id, tuple(surfaces), light, sm.antialias, d.background_luminance)

    specs: list[ProbeSpec] = []
    seen: set[str] = set()
    for pi, pm in enumerate(model.probes):
        if pm.id in seen:
            add(("probes", pi, "id"), f"duplicate probe id {pm.id!r}")
        seen.add(pm.id)
        if pm.scene not in scenes:
            known = ", ".join(repr(s) for s in scenes) or "none"
            add(("probes", pi, "scene"), f"no scene {pm.scene!r} (scenes: {known})")
            continue
        if isinstance(pm, PixelProbeModel):
            w, h = d.resolution_px
            if not (pm.pixel[0] < w and pm.pixel[1] < h):
                add(
                    ("probes", pi, "pixel"),
                    f"pixel {list(pm.pixel)} is outside the {w} x {h} screen",
                )
                continue
            specs.append(ProbeSpec(pm.id, pm.scene, pixel=(pm.pixel[0], pm.pixel[1])))
        elif isinstance(pm, GridProbeModel):
            grid_specs, grid_problems = _expand_grid(pm, scenes[pm.scene], camera)
            for msg in grid_problems:
                add(("probes", pi), msg)
            for spec in grid_specs:
                if spec.id in seen:
                    add(
                        ("probes", pi, "id"),
                        f"grid point id {spec.id!r} is also another probe's id",
                    )
                seen.add(spec.id)
            specs.extend(grid_specs)
        else:
            n_surf = len(next(s for s in model.scenes if s.id == pm.scene).surfaces)
            if pm.surface >= n_surf:
                add(
                    ("probes", pi, "surface"),
                    f"scene {pm.scene!r} has {n_surf} surface(s); "
                    f"index {pm.surface} is out of range",
                )
                continue
            specs.append(
                ProbeSpec(
                    pm.id,
                    pm.scene,
                    slant_axis_deg=pm.normal.slant_deg,
                    tilt_axis_deg=pm.normal.tilt_deg,
                    surface=pm.surface,
                    near_px=pm.near_px,
                )
            )
    if not problems:
        _check_session_size(model, len(specs), add)
    if problems or camera is None or encoding is None:
        raise ConfigError(problems)
    exp = Experiment(model.name, model.seed, path, model, camera, encoding, scenes, tuple(specs))
    resolved: list[ResolvedProbe] = []
    if resolve:
        index = {p.id: i for i, p in enumerate(model.probes)}
        tracers: dict[str, SceneTracer] = {}
        for spec in specs:
            tracer = tracers.setdefault(spec.scene, exp.tracer(spec.scene))
            try:
                resolved.append(ResolvedProbe(spec, resolve_probe(tracer, spec)))
            except ProbeError as exc:
                add(("probes", index[spec.grid or spec.id]), f"probe {spec.id!r}: {exc}")
        if problems:
            raise ConfigError(problems)
    return exp, resolved


def _check_session_size(model: ExperimentModel, n_probes: int, add: Any) -> None:
    """Refuse probe and trial counts, and session lengths, that no real study reaches."""
    if n_probes > MAX_PROBES:
        add(("probes",), f"{n_probes} probes (grids expanded); at most {MAX_PROBES}")
        return
    d, t = model.design, model.trial
    trials = d.practice_trials + d.repetitions * n_probes
    if trials > MAX_TRIALS:
        add(("design", "repetitions"),
            f"{d.repetitions} repetitions of {n_probes} probes and {d.practice_trials} practice "
            f"trials make {trials} trials; a session has at most {MAX_TRIALS}")  # fmt: skip
        return
    least = trials * (t.blank_s + t.probe.duration_s)
    if least > MAX_SESSION_S:
        add(("design",),
            f"{trials} trials of at least {t.blank_s + t.probe.duration_s:g} s each need "
            f"{least / 3600:.1f} h before any response; a session lasts at most "
            f"{MAX_SESSION_S / 3600:g} h")  # fmt: skip


def _grid_points_at_most(pm: GridProbeModel, scene: Scene, camera: Camera) -> int:
    """Return an upper bound of a grid's points: its lattice over the area the scene covers."""
    i_lo, i_hi, j_lo, j_hi = union_bounds(
        [screen_bounds(s.quadric, camera) for s in scene.surfaces]
    )
    step_y = pm.grid.spacing_px * (math.sqrt(3.0) / 2.0 if pm.grid.pattern == "hex" else 1.0)
    columns = math.floor(max(0, i_hi - i_lo) / pm.grid.spacing_px) + 2
    rows = math.floor(max(0, j_hi - j_lo) / step_y) + 2
    return columns * rows


def _expand_grid(
    pm: GridProbeModel, scene: Scene, camera: Camera | None
) -> tuple[list[ProbeSpec], list[str]]:
    """Return the pixel probes of a grid probe (`<id>_<k>`, row-major), or the problems."""
    if camera is None:  # the display is already reported as wrong
        return [], []
    n_surf = len(scene.surfaces)
    if pm.surface is not None and pm.surface >= n_surf:
        return [], [
            f"scene {pm.scene!r} has {n_surf} surface(s); index {pm.surface} is out of range"
        ]
    most = _grid_points_at_most(pm, scene, camera)
    if most > MAX_PROBES:
        return [], [
            f"probe {pm.id!r}: the grid has up to {most} points over the area its scene covers; "
            f"an experiment has at most {MAX_PROBES} probes: use a larger grid.spacing_px"
        ]
    g = render_gbuffer(scene, camera)
    try:
        pixels = grid_pixels(
            g, camera, spacing_px=pm.grid.spacing_px, margin_px=pm.grid.margin_px,
            pattern=pm.grid.pattern, surface=pm.surface,
        )  # fmt: skip
    except ProbeError as exc:
        return [], [f"probe {pm.id!r}: {exc}"]
    specs = [ProbeSpec(f"{pm.id}_{k}", pm.scene, pixel=p, grid=pm.id) for k, p in enumerate(pixels)]
    return specs, []


def resolve_probe(tracer: SceneTracer, spec: ProbeSpec) -> ProbePoint:
    """Return the point of one probe in its scene (raises ProbeError)."""
    if spec.pixel is not None:
        return resolve_pixel(tracer, *spec.pixel)
    assert spec.slant_axis_deg is not None and spec.tilt_axis_deg is not None
    n = normal_from_slant_tilt_axis(spec.slant_axis_deg, spec.tilt_axis_deg)
    return resolve_normal(tracer, spec.surface, np.asarray(n), spec.near_px)
