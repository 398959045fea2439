"""The records of an experiment file: generated from `quadprobe.config.models` by
``python -m quadprobe.config.generate``; do not edit (`quadprobe.config.accept` says why they
exist and how they are used).
"""

from __future__ import annotations

from typing import Literal

from quadprobe.config import rules
from quadprobe.config.accept import (
    Record,
    boolean,
    chosen,
    either,
    finite,
    fixed,
    integer,
    listing,
    literal,
    mapping,
    optional,
    section,
    tagged,
    text,
)

__all__ = ["AnaglyphModel", "BT1886Calibration", "ChannelCalibrationModel", "Coefficients", "ContourMatchModel", "CylinderModel", "DesignModel", "DisplayModel", "ExperimentModel", "GammaCalibration", "GaugeModel", "GeneralModel", "GridProbeModel", "GridSpec", "LightModel", "LikeProbeModel", "LutCalibration", "MaterialModel", "MotionModel", "NormalProbeModel", "NormalSpec", "OutputModel", "PairsModel", "ParabolicCylinderModel", "ParaboloidModel", "PixelProbeModel", "ProbeMarkModel", "SRGBCalibration", "SceneModel", "Slant2afcModel", "SphereModel", "StereoModel", "TextureModel", "ThreeAxisModel", "TrialModel"]


class SRGBCalibration(Record):
    """The display follows the sRGB transfer function (IEC 61966-2-1)."""

    __slots__ = ('eotf',)
    eotf: Literal['sRGB']
    _fields = (
        ('eotf', literal('sRGB'), None),
    )


class BT1886Calibration(Record):
    """The display follows ITU-R BT.1886 (a 2.4 power law for a zero black level)."""

    __slots__ = ('eotf',)
    eotf: Literal['BT.1886']
    _fields = (
        ('eotf', literal('BT.1886'), None),
    )


class GammaCalibration(Record):
    """The display's luminance is code value ** gamma (normalised)."""

    __slots__ = ('eotf', 'gamma',)
    eotf: Literal['gamma']
    gamma: float
    _fields = (
        ('eotf', literal('gamma'), None),
        ('gamma', finite(ge=0.1, le=10.0), lambda: 2.2),
    )


class LutCalibration(Record):
    """A measured table: CSV of code value (0-255) and luminance in cd/m^2, monotonic."""

    __slots__ = ('eotf', 'lut_csv',)
    eotf: Literal['lut']
    lut_csv: str
    _fields = (
        ('eotf', literal('lut'), None),
        ('lut_csv', text(), None),
    )


class ChannelCalibrationModel(Record):
    """Per colour channel, how its code values map to luminance (default: the display's)."""

    __slots__ = ('red', 'green', 'blue',)
    red: SRGBCalibration | BT1886Calibration | GammaCalibration | LutCalibration | None
    green: SRGBCalibration | BT1886Calibration | GammaCalibration | LutCalibration | None
    blue: SRGBCalibration | BT1886Calibration | GammaCalibration | LutCalibration | None
    _fields = (
        ('red', optional(tagged('eotf', {'sRGB': SRGBCalibration, 'BT.1886': BT1886Calibration, 'gamma': GammaCalibration, 'lut': LutCalibration})), lambda: None),
        ('green', optional(tagged('eotf', {'sRGB': SRGBCalibration, 'BT.1886': BT1886Calibration, 'gamma': GammaCalibration, 'lut': LutCalibration})), lambda: None),
        ('blue', optional(tagged('eotf', {'sRGB': SRGBCalibration, 'BT.1886': BT1886Calibration, 'gamma': GammaCalibration, 'lut': LutCalibration})), lambda: None),
    )


class AnaglyphModel(Record):
    """A colour anaglyph: the left eye's image in red, the right eye's in the glasses' other
    colour; each channel's relative luminance scaled by its gain, then encoded through that
    channel's calibration."""

    __slots__ = ('glasses', 'gains', 'calibration',)
    glasses: Literal['red_cyan', 'red_green', 'red_blue']
    gains: tuple[float, float, float]
    calibration: ChannelCalibrationModel
    _fields = (
        ('glasses', literal('red_cyan', 'red_green', 'red_blue'), lambda: 'red_cyan'),
        ('gains', fixed(finite(ge=0.0, le=1.0), finite(ge=0.0, le=1.0), finite(ge=0.0, le=1.0)), lambda: (1.0, 1.0, 1.0)),
        ('calibration', section(ChannelCalibrationModel), lambda: ChannelCalibrationModel.from_raw({})),
    )


class StereoModel(Record):
    """Binocular presentation: how the two eye images share the display, and the eyes' spacing."""

    __slots__ = ('mode', 'interocular_cm', 'first', 'anaglyph', 'quad_buffer',)
    mode: Literal['side_by_side', 'side_by_side_crossed', 'top_bottom', 'anaglyph', 'interleaved_rows', 'interleaved_columns', 'frame_sequential', 'two_windows']
    interocular_cm: float
    first: Literal['left', 'right']
    anaglyph: AnaglyphModel | None
    quad_buffer: Literal['auto', 'never', 'required']
    _fields = (
        ('mode', literal('side_by_side', 'side_by_side_crossed', 'top_bottom', 'anaglyph', 'interleaved_rows', 'interleaved_columns', 'frame_sequential', 'two_windows'), None),
        ('interocular_cm', finite(ge=3.0, le=10.0), lambda: 6.3),
        ('first', literal('left', 'right'), lambda: 'left'),
        ('anaglyph', optional(section(AnaglyphModel)), lambda: None),
        ('quad_buffer', literal('auto', 'never', 'required'), lambda: 'auto'),
    )
    _after = (rules.quad_buffer_is_frame_sequential,)


class DisplayModel(Record):
    """The lab display and where the observer's eye is."""

    __slots__ = ('resolution_px', 'size_cm', 'viewing_distance_cm', 'refresh_hz', 'eye_offset_px', 'calibration', 'max_luminance_cd_m2', 'background_luminance', 'dither', 'stereo',)
    resolution_px: tuple[int, int]
    size_cm: tuple[float, float]
    viewing_distance_cm: float
    refresh_hz: float
    eye_offset_px: tuple[float, float]
    calibration: SRGBCalibration | BT1886Calibration | GammaCalibration | LutCalibration
    max_luminance_cd_m2: float
    background_luminance: float
    dither: bool
    stereo: StereoModel | None
    _fields = (
        ('resolution_px', fixed(integer(ge=1, le=16384), integer(ge=1, le=16384)), None),
        ('size_cm', fixed(finite(gt=0.0, le=10000.0), finite(gt=0.0, le=10000.0)), None),
        ('viewing_distance_cm', finite(gt=0.0, le=100000.0), None),
        ('refresh_hz', finite(ge=1.0, le=1000.0), lambda: 60.0),
        ('eye_offset_px', fixed(finite(ge=-1000000.0, le=1000000.0), finite(ge=-1000000.0, le=1000000.0)), lambda: (0.0, 0.0)),
        ('calibration', tagged('eotf', {'sRGB': SRGBCalibration, 'BT.1886': BT1886Calibration, 'gamma': GammaCalibration, 'lut': LutCalibration}), lambda: SRGBCalibration.from_raw({'eotf': 'sRGB'})),
        ('max_luminance_cd_m2', finite(gt=0.0, le=100000.0), lambda: 100.0),
        ('background_luminance', finite(ge=0.0, le=1.0), lambda: 0.05),
        ('dither', boolean(), lambda: False),
        ('stereo', optional(section(StereoModel)), lambda: None),
    )


class LightModel(Record):
    """A distant light (direction towards it by slant/tilt, axis convention) or a point light
    (position_px), ambient and intensity, and whether it casts shadows."""

    __slots__ = ('slant_deg', 'tilt_deg', 'ambient', 'intensity', 'cast_shadows', 'position_px', 'falloff_reference_px',)
    slant_deg: float
    tilt_deg: float
    ambient: float
    intensity: float
    cast_shadows: bool
    position_px: tuple[float, float, float] | None
    falloff_reference_px: float | None
    _fields = (
        ('slant_deg', finite(ge=0.0, le=180.0), lambda: 30.0),
        ('tilt_deg', finite(ge=-3600.0, le=3600.0), lambda: 135.0),
        ('ambient', finite(ge=0.0, le=1.0), lambda: 0.1),
        ('intensity', finite(ge=0.0, le=100.0), lambda: 0.9),
        ('cast_shadows', boolean(), lambda: False),
        ('position_px', optional(fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0))), lambda: None),
        ('falloff_reference_px', optional(finite(gt=0.0)), lambda: None),
    )
    _after = (rules.point_or_distant,)


class MaterialModel(Record):
    """Lambertian albedo plus an optional Blinn-Phong highlight."""

    __slots__ = ('albedo', 'specular', 'shininess',)
    albedo: float
    specular: float
    shininess: float
    _fields = (
        ('albedo', finite(ge=0.0, le=1.0), lambda: 0.8),
        ('specular', finite(ge=0.0, le=100.0), lambda: 0.0),
        ('shininess', finite(gt=0.0, le=10000.0), lambda: 20.0),
    )


class TextureModel(Record):
    """A solid texture in the surface's local frame (none, checker, dots or random dots)."""

    __slots__ = ('kind', 'size_px', 'contrast', 'dot_radius_px', 'seed', 'resample', 'lifetime_s',)
    kind: Literal['none', 'checker', 'dots', 'random_dots']
    size_px: float
    contrast: float
    dot_radius_px: float | None
    seed: int
    resample: Literal['never', 'trial', 'frame']
    lifetime_s: float | None
    _fields = (
        ('kind', literal('none', 'checker', 'dots', 'random_dots'), lambda: 'none'),
        ('size_px', finite(ge=0.1, le=1000000.0), lambda: 20.0),
        ('contrast', finite(ge=0.0, le=1.0), lambda: 0.5),
        ('dot_radius_px', optional(finite(ge=0.01, le=1000000.0)), lambda: None),
        ('seed', integer(ge=0, le=4294967295), lambda: 0),
        ('resample', literal('never', 'trial', 'frame'), lambda: 'never'),
        ('lifetime_s', optional(finite(ge=0.005, le=3600.0)), lambda: None),
    )
    _after = (rules.random_dots_fit_their_cells,)


class MotionModel(Record):
    """A surface (or a whole scene) turning over time: quadprobe.stimuli.motion defines it."""

    __slots__ = ('axis', 'about_px', 'waveform', 'amplitude_deg', 'period_s', 'phase_deg', 'frames_per_cycle',)
    axis: Literal['x', 'y', 'z'] | tuple[float, float, float]
    about_px: tuple[float, float, float] | None
    waveform: Literal['sine', 'triangle', 'constant']
    amplitude_deg: float
    period_s: float
    phase_deg: float
    frames_per_cycle: int | None
    _fields = (
        ('axis', either(literal('x', 'y', 'z'), fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0))), lambda: 'y'),
        ('about_px', optional(fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0))), lambda: None),
        ('waveform', literal('sine', 'triangle', 'constant'), lambda: 'sine'),
        ('amplitude_deg', finite(ge=0.0, le=180.0), lambda: 0.0),
        ('period_s', finite(gt=0.0, le=3600.0), None),
        ('phase_deg', finite(ge=-3600.0, le=3600.0), lambda: 0.0),
        ('frames_per_cycle', optional(integer(ge=2, le=10000)), lambda: None),
    )
    _after = (rules.moves,)


class SphereModel(Record):
    __slots__ = ('rotate_deg', 'translate_px', 'material', 'texture', 'clip', 'motion', 'type', 'radius_px',)
    rotate_deg: list[tuple[Literal['x', 'y', 'z'], float]]
    translate_px: tuple[float, float, float]
    material: MaterialModel
    texture: TextureModel
    clip: dict[Literal['u', 'v', 'w'], tuple[float, float]] | None
    motion: MotionModel | None
    type: Literal['sphere']
    radius_px: float
    _fields = (
        ('rotate_deg', listing(fixed(literal('x', 'y', 'z'), finite(ge=-3600.0, le=3600.0)), max_length=64), list),
        ('translate_px', fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)), None),
        ('material', section(MaterialModel), lambda: MaterialModel.from_raw({})),
        ('texture', section(TextureModel), lambda: TextureModel.from_raw({})),
        ('clip', optional(mapping(literal('u', 'v', 'w'), fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)))), lambda: None),
        ('motion', optional(section(MotionModel)), lambda: None),
        ('type', literal('sphere'), None),
        ('radius_px', finite(ge=0.001, le=1000000000.0), None),
    )


class ThreeAxisModel(Record):
    __slots__ = ('rotate_deg', 'translate_px', 'material', 'texture', 'clip', 'motion', 'type', 'semi_axes_px',)
    rotate_deg: list[tuple[Literal['x', 'y', 'z'], float]]
    translate_px: tuple[float, float, float]
    material: MaterialModel
    texture: TextureModel
    clip: dict[Literal['u', 'v', 'w'], tuple[float, float]] | None
    motion: MotionModel | None
    type: Literal['ellipsoid', 'hyperboloid_one_sheet', 'hyperboloid_two_sheets', 'elliptic_cone']
    semi_axes_px: tuple[float, float, float]
    _fields = (
        ('rotate_deg', listing(fixed(literal('x', 'y', 'z'), finite(ge=-3600.0, le=3600.0)), max_length=64), list),
        ('translate_px', fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)), None),
        ('material', section(MaterialModel), lambda: MaterialModel.from_raw({})),
        ('texture', section(TextureModel), lambda: TextureModel.from_raw({})),
        ('clip', optional(mapping(literal('u', 'v', 'w'), fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)))), lambda: None),
        ('motion', optional(section(MotionModel)), lambda: None),
        ('type', literal('ellipsoid', 'hyperboloid_one_sheet', 'hyperboloid_two_sheets', 'elliptic_cone'), None),
        ('semi_axes_px', fixed(finite(ge=0.001, le=1000000000.0), finite(ge=0.001, le=1000000000.0), finite(ge=0.001, le=1000000000.0)), None),
    )


class CylinderModel(Record):
    __slots__ = ('rotate_deg', 'translate_px', 'material', 'texture', 'clip', 'motion', 'type', 'semi_axes_px',)
    rotate_deg: list[tuple[Literal['x', 'y', 'z'], float]]
    translate_px: tuple[float, float, float]
    material: MaterialModel
    texture: TextureModel
    clip: dict[Literal['u', 'v', 'w'], tuple[float, float]] | None
    motion: MotionModel | None
    type: Literal['elliptic_cylinder', 'hyperbolic_cylinder']
    semi_axes_px: tuple[float, float]
    _fields = (
        ('rotate_deg', listing(fixed(literal('x', 'y', 'z'), finite(ge=-3600.0, le=3600.0)), max_length=64), list),
        ('translate_px', fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)), None),
        ('material', section(MaterialModel), lambda: MaterialModel.from_raw({})),
        ('texture', section(TextureModel), lambda: TextureModel.from_raw({})),
        ('clip', optional(mapping(literal('u', 'v', 'w'), fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)))), lambda: None),
        ('motion', optional(section(MotionModel)), lambda: None),
        ('type', literal('elliptic_cylinder', 'hyperbolic_cylinder'), None),
        ('semi_axes_px', fixed(finite(ge=0.001, le=1000000000.0), finite(ge=0.001, le=1000000000.0)), None),
    )


class ParaboloidModel(Record):
    __slots__ = ('rotate_deg', 'translate_px', 'material', 'texture', 'clip', 'motion', 'type', 'semi_axes_px', 'depth_scale_px',)
    rotate_deg: list[tuple[Literal['x', 'y', 'z'], float]]
    translate_px: tuple[float, float, float]
    material: MaterialModel
    texture: TextureModel
    clip: dict[Literal['u', 'v', 'w'], tuple[float, float]] | None
    motion: MotionModel | None
    type: Literal['elliptic_paraboloid', 'hyperbolic_paraboloid']
    semi_axes_px: tuple[float, float]
    depth_scale_px: float
    _fields = (
        ('rotate_deg', listing(fixed(literal('x', 'y', 'z'), finite(ge=-3600.0, le=3600.0)), max_length=64), list),
        ('translate_px', fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)), None),
        ('material', section(MaterialModel), lambda: MaterialModel.from_raw({})),
        ('texture', section(TextureModel), lambda: TextureModel.from_raw({})),
        ('clip', optional(mapping(literal('u', 'v', 'w'), fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)))), lambda: None),
        ('motion', optional(section(MotionModel)), lambda: None),
        ('type', literal('elliptic_paraboloid', 'hyperbolic_paraboloid'), None),
        ('semi_axes_px', fixed(finite(ge=0.001, le=1000000000.0), finite(ge=0.001, le=1000000000.0)), None),
        ('depth_scale_px', finite(ge=0.001, le=1000000000.0), None),
    )


class ParabolicCylinderModel(Record):
    __slots__ = ('rotate_deg', 'translate_px', 'material', 'texture', 'clip', 'motion', 'type', 'semi_axes_px', 'depth_scale_px',)
    rotate_deg: list[tuple[Literal['x', 'y', 'z'], float]]
    translate_px: tuple[float, float, float]
    material: MaterialModel
    texture: TextureModel
    clip: dict[Literal['u', 'v', 'w'], tuple[float, float]] | None
    motion: MotionModel | None
    type: Literal['parabolic_cylinder']
    semi_axes_px: tuple[float]
    depth_scale_px: float
    _fields = (
        ('rotate_deg', listing(fixed(literal('x', 'y', 'z'), finite(ge=-3600.0, le=3600.0)), max_length=64), list),
        ('translate_px', fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)), None),
        ('material', section(MaterialModel), lambda: MaterialModel.from_raw({})),
        ('texture', section(TextureModel), lambda: TextureModel.from_raw({})),
        ('clip', optional(mapping(literal('u', 'v', 'w'), fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)))), lambda: None),
        ('motion', optional(section(MotionModel)), lambda: None),
        ('type', literal('parabolic_cylinder'), None),
        ('semi_axes_px', fixed(finite(ge=0.001, le=1000000000.0)), None),
        ('depth_scale_px', finite(ge=0.001, le=1000000000.0), None),
    )


class Coefficients(Record):
    """The ten coefficients of Eq. 1 in the eye frame (px units; any common scale)."""

    __slots__ = ('a11', 'a22', 'a33', 'a12', 'a13', 'a23', 'a14', 'a24', 'a34', 'a44',)
    a11: float
    a22: float
    a33: float
    a12: float
    a13: float
    a23: float
    a14: float
    a24: float
    a34: float
    a44: float
    _fields = (
        ('a11', finite(), None),
        ('a22', finite(), None),
        ('a33', finite(), None),
        ('a12', finite(), None),
        ('a13', finite(), None),
        ('a23', finite(), None),
        ('a14', finite(), None),
        ('a24', finite(), None),
        ('a34', finite(), None),
        ('a44', finite(), None),
    )


class GeneralModel(Record):
    __slots__ = ('type', 'coefficients', 'material', 'texture', 'clip',)
    type: Literal['general']
    coefficients: Coefficients
    material: MaterialModel
    texture: TextureModel
    clip: dict[Literal['x', 'y', 'z'], tuple[float, float]] | None
    _fields = (
        ('type', literal('general'), None),
        ('coefficients', section(Coefficients), None),
        ('material', section(MaterialModel), lambda: MaterialModel.from_raw({})),
        ('texture', section(TextureModel), lambda: TextureModel.from_raw({})),
        ('clip', optional(mapping(literal('x', 'y', 'z'), fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0)))), lambda: None),
    )


class ContourMatchModel(Record):
    """A relative of another surface with exactly its outline from the eye (its occluding
    contour): that surface's relief scaled and sheared about its centre along the lines of
    sight (quadprobe.stimuli.contours), resolved into a general quadric."""

    __slots__ = ('type', 'of', 'depth_scale', 'shear_deg', 'material', 'texture',)
    type: Literal['contour_match']
    of: int | str
    depth_scale: float
    shear_deg: tuple[float, float]
    material: MaterialModel
    texture: TextureModel
    _fields = (
        ('type', literal('contour_match'), None),
        ('of', either(integer(ge=0, le=16), text(pattern='^[A-Za-z0-9][A-Za-z0-9_-]*\\.[0-9]+$')), None),
        ('depth_scale', finite(gt=0.0, le=100.0), lambda: 1.0),
        ('shear_deg', fixed(finite(gt=-90.0, lt=90.0), finite(gt=-90.0, lt=90.0)), lambda: (0.0, 0.0)),
        ('material', section(MaterialModel), lambda: MaterialModel.from_raw({})),
        ('texture', section(TextureModel), lambda: TextureModel.from_raw({})),
    )


class SceneModel(Record):
    __slots__ = ('id', 'light', 'antialias', 'surfaces', 'motion', 'projection',)
    id: str
    light: LightModel
    antialias: int
    surfaces: list[SphereModel | ThreeAxisModel | CylinderModel | ParaboloidModel | ParabolicCylinderModel | GeneralModel | ContourMatchModel]
    motion: MotionModel | None
    projection: Literal['perspective', 'orthographic']
    _fields = (
        ('id', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('light', section(LightModel), lambda: LightModel.from_raw({})),
        ('antialias', integer(ge=1, le=8), lambda: 1),
        ('surfaces', listing(tagged('type', {'sphere': SphereModel, 'ellipsoid': ThreeAxisModel, 'hyperboloid_one_sheet': ThreeAxisModel, 'hyperboloid_two_sheets': ThreeAxisModel, 'elliptic_cone': ThreeAxisModel, 'elliptic_cylinder': CylinderModel, 'hyperbolic_cylinder': CylinderModel, 'elliptic_paraboloid': ParaboloidModel, 'hyperbolic_paraboloid': ParaboloidModel, 'parabolic_cylinder': ParabolicCylinderModel, 'general': GeneralModel, 'contour_match': ContourMatchModel}), min_length=1, max_length=16), None),
        ('motion', optional(section(MotionModel)), lambda: None),
        ('projection', literal('perspective', 'orthographic'), lambda: 'perspective'),
    )
    _before = {'surfaces': rules.contour_match_entries}
    _after = (rules.one_motion_per_surface,)


class PixelProbeModel(Record):
    __slots__ = ('id', 'scene', 'pixel', 'allow_shadow',)
    id: str
    scene: str
    pixel: tuple[int, int]
    allow_shadow: bool
    _fields = (
        ('id', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('scene', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('pixel', fixed(integer(ge=0, le=16384), integer(ge=0, le=16384)), None),
        ('allow_shadow', boolean(), lambda: False),
    )


class NormalSpec(Record):
    """A visible-side normal by slant and tilt in the axis convention (degrees)."""

    __slots__ = ('slant_deg', 'tilt_deg',)
    slant_deg: float
    tilt_deg: float
    _fields = (
        ('slant_deg', finite(ge=0.0, lt=90.0), None),
        ('tilt_deg', finite(ge=-3600.0, le=3600.0), None),
    )


class NormalProbeModel(Record):
    __slots__ = ('id', 'scene', 'normal', 'surface', 'near_px', 'allow_shadow',)
    id: str
    scene: str
    normal: NormalSpec
    surface: int
    near_px: tuple[float, float] | None
    allow_shadow: bool
    _fields = (
        ('id', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('scene', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('normal', section(NormalSpec), None),
        ('surface', integer(ge=0, le=16), lambda: 0),
        ('near_px', optional(fixed(finite(ge=-1000000000.0, le=1000000000.0), finite(ge=-1000000000.0, le=1000000000.0))), lambda: None),
        ('allow_shadow', boolean(), lambda: False),
    )


class GridSpec(Record):
    """A lattice of pixel probes over the visible surface."""

    __slots__ = ('spacing_px', 'margin_px', 'pattern',)
    spacing_px: float
    margin_px: float
    pattern: Literal['square', 'hex']
    _fields = (
        ('spacing_px', finite(ge=1.0, le=100000.0), None),
        ('margin_px', finite(ge=0.0, le=100000.0), lambda: 0.0),
        ('pattern', literal('square', 'hex'), lambda: 'hex'),
    )


class GridProbeModel(Record):
    __slots__ = ('id', 'scene', 'grid', 'surface', 'allow_shadow',)
    id: str
    scene: str
    grid: GridSpec
    surface: int | None
    allow_shadow: bool
    _fields = (
        ('id', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('scene', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('grid', section(GridSpec), None),
        ('surface', optional(integer(ge=0, le=16)), lambda: None),
        ('allow_shadow', boolean(), lambda: False),
    )


class LikeProbeModel(Record):
    """The point of this scene on the line of sight of another probe's point: two stimuli
    probed at the same image position (a contour-matched relative, another shading)."""

    __slots__ = ('id', 'scene', 'like', 'allow_shadow',)
    id: str
    scene: str
    like: str
    allow_shadow: bool
    _fields = (
        ('id', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('scene', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('like', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('allow_shadow', boolean(), lambda: False),
    )


class Slant2afcModel(Record):
    """Adaptive slant discrimination: each scene is a standard, its planar patch turned by the
    differences that interleaved QUEST+ procedures choose (`quadprobe.tasks.slant_2afc`)."""

    __slots__ = ('surface', 'min_deg', 'max_deg', 'step_deg', 'procedures', 'trials_per_procedure', 'catch_trials', 'interval_s', 'gap_s',)
    surface: int
    min_deg: float
    max_deg: float
    step_deg: float
    procedures: int
    trials_per_procedure: int
    catch_trials: int
    interval_s: float
    gap_s: float
    _fields = (
        ('surface', integer(ge=0, le=16), lambda: 0),
        ('min_deg', finite(ge=-45.0, le=0.0), lambda: -12.0),
        ('max_deg', finite(ge=0.0, le=45.0), lambda: 12.0),
        ('step_deg', finite(ge=0.05, le=45.0), lambda: 1.5),
        ('procedures', integer(ge=1, le=16), lambda: 2),
        ('trials_per_procedure', integer(ge=1, le=100000), lambda: 40),
        ('catch_trials', integer(ge=0, le=100000), lambda: 4),
        ('interval_s', finite(ge=0.0, le=60.0), lambda: 1.0),
        ('gap_s', finite(ge=0.0, le=60.0), lambda: 0.5),
    )


class PairsModel(Record):
    """Which pairs of a scene's probes a depth_pairs session shows, each in both orders."""

    __slots__ = ('sample',)
    sample: int | None
    _fields = (
        ('sample', optional(integer(ge=1, le=100000)), lambda: None),
    )


class DesignModel(Record):
    __slots__ = ('task', 'slant_2afc', 'pairs', 'repetitions', 'order', 'practice_trials', 'break_every',)
    task: Literal['gauge', 'depth_pairs', 'shape_index', 'slant_2afc']
    slant_2afc: Slant2afcModel | None
    pairs: PairsModel | None
    repetitions: int
    order: Literal['random', 'sequential', 'blocked_by_scene']
    practice_trials: int
    break_every: int
    _fields = (
        ('task', literal('gauge', 'depth_pairs', 'shape_index', 'slant_2afc'), lambda: 'gauge'),
        ('slant_2afc', optional(section(Slant2afcModel)), lambda: None),
        ('pairs', optional(section(PairsModel)), lambda: None),
        ('repetitions', integer(ge=1, le=10000), lambda: 1),
        ('order', literal('random', 'sequential', 'blocked_by_scene'), lambda: 'random'),
        ('practice_trials', integer(ge=0, le=10000), lambda: 0),
        ('break_every', integer(ge=0, le=100000), lambda: 0),
    )


class ProbeMarkModel(Record):
    """The blinking probe that marks the point to judge."""

    __slots__ = ('blink_hz', 'radius_px', 'luminance', 'duration_s', 'outline_px', 'outline_luminance',)
    blink_hz: float
    radius_px: float
    luminance: float
    duration_s: float
    outline_px: float
    outline_luminance: float
    _fields = (
        ('blink_hz', finite(gt=0.0, le=500.0), lambda: 2.0),
        ('radius_px', finite(gt=0.0, le=10000.0), lambda: 3.0),
        ('luminance', finite(ge=0.0, le=1.0), lambda: 1.0),
        ('duration_s', finite(ge=0.0, le=60.0), lambda: 1.0),
        ('outline_px', finite(ge=0.0, le=20.0), lambda: 1.0),
        ('outline_luminance', finite(ge=0.0, le=1.0), lambda: 0.0),
    )


class GaugeModel(Record):
    """The gauge figure the observer sets: a circle with a stick along its normal."""

    __slots__ = ('radius_px', 'luminance', 'line_width_px', 'stick_length', 'outline_px', 'outline_luminance', 'initial', 'initial_slant_deg', 'initial_tilt_deg',)
    radius_px: float
    luminance: float
    line_width_px: float
    stick_length: float
    outline_px: float
    outline_luminance: float
    initial: Literal['random', 'fixed']
    initial_slant_deg: float
    initial_tilt_deg: float
    _fields = (
        ('radius_px', finite(gt=0.0, le=10000.0), lambda: 30.0),
        ('luminance', finite(ge=0.0, le=1.0), lambda: 1.0),
        ('line_width_px', finite(ge=0.5, le=20.0), lambda: 1.5),
        ('stick_length', finite(gt=0.0, le=5.0), lambda: 1.0),
        ('outline_px', finite(ge=0.0, le=20.0), lambda: 1.0),
        ('outline_luminance', finite(ge=0.0, le=1.0), lambda: 0.0),
        ('initial', literal('random', 'fixed'), lambda: 'random'),
        ('initial_slant_deg', finite(ge=0.0, lt=90.0), lambda: 30.0),
        ('initial_tilt_deg', finite(ge=-3600.0, le=3600.0), lambda: 90.0),
    )


class TrialModel(Record):
    """What happens in each trial: a blank, the stimulus with the blinking probe, the gauge."""

    __slots__ = ('blank_s', 'probe', 'gauge',)
    blank_s: float
    probe: ProbeMarkModel
    gauge: GaugeModel
    _fields = (
        ('blank_s', finite(ge=0.0, le=60.0), lambda: 0.5),
        ('probe', section(ProbeMarkModel), lambda: ProbeMarkModel.from_raw({})),
        ('gauge', section(GaugeModel), lambda: GaugeModel.from_raw({})),
    )


class OutputModel(Record):
    __slots__ = ('dir',)
    dir: str
    _fields = (
        ('dir', text(pattern='^[^\\x00]*$', min_length=1, max_length=4096), lambda: 'data'),
    )


class ExperimentModel(Record):
    """A quadprobe experiment: display, scenes, probes and design (schema_version 1)."""

    __slots__ = ('schema_version', 'name', 'seed', 'display', 'scenes', 'probes', 'design', 'trial', 'output',)
    schema_version: Literal[1]
    name: str
    seed: int
    display: DisplayModel
    scenes: list[SceneModel]
    probes: list[PixelProbeModel | NormalProbeModel | GridProbeModel | LikeProbeModel]
    design: DesignModel
    trial: TrialModel
    output: OutputModel
    _fields = (
        ('schema_version', literal(1), None),
        ('name', text(pattern='^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$'), None),
        ('seed', integer(ge=-9223372036854775808, le=9223372036854775807), lambda: 0),
        ('display', section(DisplayModel), None),
        ('scenes', listing(section(SceneModel), min_length=1, max_length=256), None),
        ('probes', listing(chosen(rules.probe_kind, {'pixel': PixelProbeModel, 'normal': NormalProbeModel, 'grid': GridProbeModel, 'like': LikeProbeModel}), max_length=10000), list),
        ('design', section(DesignModel), lambda: DesignModel.from_raw({})),
        ('trial', section(TrialModel), lambda: TrialModel.from_raw({})),
        ('output', section(OutputModel), lambda: OutputModel.from_raw({})),
    )
    _before = {'schema_version': rules.version_is_a_number}
