"""Binocular viewing: each eye's exact rays, its screen, and the disparities of a point.

The eyes sit at E = (-e, 0, 0) (left) and (+e, 0, 0) (right) of the eye frame, whose origin
becomes the cyclopean point midway between them; e is half the interocular distance in pixels
of the screen. Every surface, probe and truth stays in that cyclopean frame.

An eye's ray through pixel (i, j) runs from E through the pixel's centre on its screen z = z_p:
X(t) = E + t (P - E), t = 1 on the screen. Seen from the eye this is the monocular ray of a
camera whose optical axis meets the screen at the cyclopean axis's point less E's x, looking at
the scene moved by -E. So each eye is drawn by the unchanged engine (both kernels, both
precisions, the same robust method) on that camera and that moved scene (`EyeView`), and its
points are moved back by +E. Moving a surface changes its centre (one float64 rounding) and, for
clip slabs given in the eye frame, their bounds; nothing else.

In the modes that give each eye half the display (side by side, top and bottom) each eye's image
is its own virtual screen of that size, at the same distance and centred on the same axis as
the display: a mirror stereoscope or haploscope makes the two halves coincide in space.

Disparities of a point are those of its two images: horizontal `x_right - x_left` and vertical
`y_right - y_left` in screen pixels (image coordinates: x right, y down), so a point behind the
screen has a positive (uncrossed) horizontal disparity and one in front a negative (crossed)
one. On a fronto-parallel screen the two images always share their row (each eye's ray to the
point meets the screen at the same fraction z_p / Z of its length), so the vertical disparity
in pixels is zero. In arcmin: the directions in which the two eyes see their images, right
minus left, less the same for the screen point C where the cyclopean ray to the point meets the
screen (which both eyes see in one place: zero disparity); direction = azimuth
atan2(x - x_E, z_p) and elevation atan2(y, hypot(x - x_E, z_p)) for a screen point at eye-frame
(x, y, z_p). Straight ahead at depth Z this is 2 (atan(e / z_p) - atan(e / Z)), the change of
vergence from the screen to the point; the vertical one is the difference of the elevations at
which the two eyes, at different distances from an off-axis image, see it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.gbuffer import GBuffer, ViewGeometry
from quadprobe.stimuli.geometry import Clip, Quadric
from quadprobe.stimuli.scene import Scene

FloatArray = NDArray[np.float64]

Eye = Literal["left", "right"]
EYES: tuple[Eye, Eye] = ("left", "right")

#: How the two eye images share the display (docs/design.md, "Binocular stereo").
StereoMode = Literal[
    "side_by_side", "side_by_side_crossed", "top_bottom", "anaglyph", "interleaved_rows",
    "interleaved_columns", "frame_sequential", "two_windows",
]  # fmt: skip
STEREO_MODES: tuple[str, ...] = StereoMode.__args__  # type: ignore[attr-defined]
#: Modes whose eye images are each half the display.
HALF_WIDTH_MODES = ("side_by_side", "side_by_side_crossed")
HALF_HEIGHT_MODES = ("top_bottom",)


def half_interocular_px(
    interocular_cm: float, camera: Camera, size_cm: tuple[float, float]
) -> float:
    """Return e, half the interocular distance in screen pixels: cm x W_px / (2 W_cm)."""
    return interocular_cm * camera.width / (2.0 * size_cm[0])


def eye_x(eye: Eye, half_px: float) -> float:
    """Return the eye's x in the cyclopean eye frame: -e (left) or +e (right)."""
    if eye not in EYES:
        raise ValueError(f"eye must be 'left' or 'right', not {eye!r}")
    return -half_px if eye == "left" else half_px


def eye_screen(display: Camera, mode: str) -> Camera:
    """Return the screen an eye's image is drawn on: the display, or its half (same pitch, same
    distance, centred on the display's optical axis) in the half-screen modes."""
    if mode in HALF_WIDTH_MODES:
        return Camera(display.width // 2, display.height, display.z_p, display.eye_offset)
    if mode in HALF_HEIGHT_MODES:
        return Camera(display.width, display.height // 2, display.z_p, display.eye_offset)
    return display


def translated(q: Quadric, v: FloatArray) -> Quadric:
    """Return the quadric moved by v (eye frame): its centre, and eye-frame clip slabs."""
    v = np.asarray(v, dtype=np.float64)
    clip = q.clip
    if clip is not None and clip.frame == "eye":
        clip = Clip("eye", clip.lo + v, clip.hi + v)  # infinite bounds stay infinite
    return replace(q, center=q.center + v, clip=clip)


@dataclass(frozen=True)
class EyeView:
    """One eye's view: the monocular camera and scene that draw it, and where the eye is."""

    eye: Eye
    position: FloatArray  # E, in the cyclopean frame (px)
    camera: Camera  # the eye's screen seen from the eye, as a monocular camera
    scene: Scene  # the scene moved by -E

    def to_cyclopean(self, points: FloatArray) -> FloatArray:
        """Return eye-centred points (..., 3) in the cyclopean frame."""
        return np.asarray(points, dtype=np.float64) + self.position

    def gbuffer_in_cyclopean_frame(self, g: GBuffer) -> GBuffer:
        """Return this eye's G-buffer with its points in the cyclopean frame (t is along this
        eye's ray, normals and angles unchanged: the slant in the view convention is relative
        to this eye's ray)."""

        def derive() -> ViewGeometry:
            geo = g.geometry
            return replace(geo, point=geo.point + self.position)

        return replace(g, derive=derive)


def eye_camera(screen: Camera, eye: Eye, half_px: float) -> Camera:
    """Return the monocular camera of an eye's view: its screen, seen from the eye (the optical
    axis meets the screen at the cyclopean axis's point less the eye's x)."""
    ox, oy = screen.eye_offset
    return Camera(screen.width, screen.height, screen.z_p, (ox + eye_x(eye, half_px), oy))


def eye_view(scene: Scene, screen: Camera, eye: Eye, half_px: float) -> EyeView:
    """Return an eye's view of a scene on its screen (see the module docstring)."""
    x = eye_x(eye, half_px)
    camera = eye_camera(screen, eye, half_px)
    shift = np.array([-x, 0.0, 0.0])
    surfaces = []
    for s in scene.surfaces:
        moved = replace(s, quadric=translated(s.quadric, shift))
        if s.motion is not None:  # a moving surface turns about its point, moved with it
            ax, ay, az = s.motion.about
            moved = replace(moved, motion=replace(s.motion, about=(ax - x, ay, az)))
        surfaces.append(moved)
    light = scene.light
    if light.position_px is not None:  # a point light stays where it is among the surfaces
        lx, ly, lz = light.position_px
        light = replace(light, position_px=(lx - x, ly, lz))
    view = replace(scene, surfaces=tuple(surfaces), light=light)
    return EyeView(eye, np.array([x, 0.0, 0.0]), camera, view)


def eye_image_xy(points: FloatArray, screen: Camera, eye: Eye, half_px: float) -> FloatArray:
    """Return where an eye sees cyclopean points (..., 3) on its screen (image x right, y down)."""
    x = eye_x(eye, half_px)
    camera = eye_camera(screen, eye, half_px)
    return camera.project(np.asarray(points, dtype=np.float64) - np.array([x, 0.0, 0.0]))


@dataclass(frozen=True)
class Disparity:
    """A point's two images and their disparities (see the module docstring for the signs)."""

    left_xy: tuple[float, float]
    right_xy: tuple[float, float]
    x_px: float
    y_px: float
    x_arcmin: float
    y_arcmin: float


def _directions(xy: FloatArray, screen: Camera, ex: float) -> tuple[FloatArray, FloatArray]:
    """Return the azimuth and elevation (radians) of image points (..., 2) seen from the eye
    at ex."""
    cx, cy = screen.axis_px
    dx = xy[..., 0] - cx - ex
    dy = cy - xy[..., 1]
    return np.arctan2(dx, screen.z_p), np.arctan2(dy, np.hypot(dx, screen.z_p))


def horizontal_disparity_arcmin(points: FloatArray, screen: Camera, half_px: float) -> FloatArray:
    """Return the horizontal disparity in arcmin of cyclopean points (..., 3) (see `disparity`)."""
    return _angular(np.asarray(points, dtype=np.float64), screen, half_px)[0]


def _angular(p: FloatArray, screen: Camera, half_px: float) -> tuple[FloatArray, FloatArray]:
    left = eye_image_xy(p, screen, "left", half_px)
    right = eye_image_xy(p, screen, "right", half_px)
    c = screen.project(p)  # the cyclopean image: both eyes see this screen point in one place
    az_l, el_l = _directions(left, screen, -half_px)
    az_r, el_r = _directions(right, screen, half_px)
    caz_l, cel_l = _directions(c, screen, -half_px)
    caz_r, cel_r = _directions(c, screen, half_px)
    arcmin = 60.0 * 180.0 / math.pi
    return ((az_r - az_l) - (caz_r - caz_l)) * arcmin, ((el_r - el_l) - (cel_r - cel_l)) * arcmin


def disparity(point: FloatArray, screen: Camera, half_px: float) -> Disparity:
    """Return the two images of a cyclopean point and its disparities (module docstring)."""
    p = np.asarray(point, dtype=np.float64)
    left = eye_image_xy(p, screen, "left", half_px)
    right = eye_image_xy(p, screen, "right", half_px)
    x_arcmin, y_arcmin = _angular(p, screen, half_px)
    return Disparity(
        left_xy=(float(left[0]), float(left[1])), right_xy=(float(right[0]), float(right[1])),
        x_px=float(right[0] - left[0]), y_px=float(right[1] - left[1]),
        x_arcmin=float(x_arcmin), y_arcmin=float(y_arcmin),
    )  # fmt: skip


# --------------------------------------------------------------------------------------------
# Composition: the display frame from the two eye images
# --------------------------------------------------------------------------------------------

#: Modes that show one eye per frame or per window: there is no single composed frame.
ONE_EYE_AT_A_TIME = ("frame_sequential", "two_windows")
#: Modes whose display frame `compose` builds from the two eyes' code images (an anaglyph is
#: built from luminance, `anaglyph`).
CODE_MODES = (
    "side_by_side", "side_by_side_crossed", "top_bottom", "interleaved_rows",
    "interleaved_columns",
)  # fmt: skip
#: The modes drawn as one composed display frame a refresh (the session window composes them with
#: stereo_compose.frag).
COMPOSED_MODES = (*CODE_MODES, "anaglyph")
#: The modes a session runs in: every mode (composed frames; one eye per refresh, alternating,
#: for shutter glasses; one eye per window on two screens).
SESSION_MODES = (*COMPOSED_MODES, *ONE_EYE_AT_A_TIME)
#: The channels (red, green, blue) that carry each eye's image, per kind of glasses.
GLASSES: dict[str, tuple[tuple[int, ...], tuple[int, ...]]] = {
    "red_cyan": ((0,), (1, 2)),
    "red_green": ((0,), (1,)),
    "red_blue": ((0,), (2,)),
}


def _ordered(
    left: NDArray[Any], right: NDArray[Any], first: Eye
) -> tuple[NDArray[Any], NDArray[Any]]:
    if first not in EYES:
        raise ValueError(f"first must be 'left' or 'right', not {first!r}")
    return (left, right) if first == "left" else (right, left)


def compose(
    left: NDArray[np.uint8],
    right: NDArray[np.uint8],
    mode: str,
    display: tuple[int, int],
    *,
    first: Eye = "left",
    fill: int = 0,
) -> NDArray[np.uint8]:
    """Return the display frame (H x W code values) of two eye images (codes, row 0 = top).

    Each eye image has its eye screen's size (`eye_screen`). Side by side: the left eye's image
    in the left half (crossed: in the right half); top and bottom: `first` on top; interleaved
    rows (columns): row (column) 0, 2, 4, ... from `first`, the others from the other eye, both
    images drawn at the display's size. Pixels no eye image covers (the last column or row of
    an odd display split in halves) get `fill`. Anaglyphs combine luminance, not codes: see
    `anaglyph`.

    Raises
    ------
    ValueError
        For frame-sequential and two-window modes (one eye per frame or window: no single
        frame), an anaglyph, an unknown mode, or eye images of the wrong size.
    """
    w, h = display
    if mode in ONE_EYE_AT_A_TIME:
        raise ValueError(f"{mode} shows one eye at a time: there is no single composed frame")
    if mode == "anaglyph":
        raise ValueError("an anaglyph is composed from the eyes' luminance: use anaglyph()")
    if mode not in STEREO_MODES:
        raise ValueError(f"unknown stereo mode {mode!r} (modes: {', '.join(STEREO_MODES)})")
    want = eye_screen(Camera(w, h, 1.0), mode)
    for name, img in (("left", left), ("right", right)):
        if img.shape != (want.height, want.width):
            raise ValueError(
                f"the {name} eye image is {img.shape[1]} x {img.shape[0]}, not the "
                f"{want.width} x {want.height} of a {mode} eye screen"
            )
    out = np.full((h, w), fill, dtype=np.uint8)
    if mode in HALF_WIDTH_MODES:
        a, b = (left, right) if mode == "side_by_side" else (right, left)
        half = want.width
        out[:, :half] = a
        out[:, half : 2 * half] = b
    elif mode in HALF_HEIGHT_MODES:
        a, b = _ordered(left, right, first)
        half = want.height
        out[:half] = a
        out[half : 2 * half] = b
    elif mode == "interleaved_rows":
        a, b = _ordered(left, right, first)
        out[0::2] = a[0::2]
        out[1::2] = b[1::2]
    else:  # interleaved_columns
        a, b = _ordered(left, right, first)
        out[:, 0::2] = a[:, 0::2]
        out[:, 1::2] = b[:, 1::2]
    return out


def anaglyph(
    left: FloatArray,
    right: FloatArray,
    glasses: str,
    gains: tuple[float, float, float],
    encodings: tuple[Any, Any, Any],
) -> NDArray[np.uint8]:
    """Return the anaglyph frame (H x W x 3 codes) of the eyes' relative luminance images.

    The left eye's luminance, times the channel's gain, goes in the red channel; the right
    eye's in green and blue (red/cyan glasses), green (red/green) or blue (red/blue); a channel
    that carries neither eye is black. Each channel's luminance is encoded through that
    channel's calibration (`encodings`: red, green, blue, each a `DisplayEncoding`) with the
    gain built into its LUT (`channel_encodings`), sampled as the GLSL kernel samples it
    (`DisplayEncoding.shader_code`): the session window draws the same codes.
    """
    if glasses not in GLASSES:
        raise ValueError(f"unknown glasses {glasses!r} (glasses: {', '.join(GLASSES)})")
    if left.shape != right.shape or left.ndim != 2:
        raise ValueError(f"eye images of shapes {left.shape} and {right.shape}: need equal H x W")
    out = np.zeros((*left.shape, 3), dtype=np.uint8)
    channel = channel_encodings(gains, encodings)
    for eye_channels, lum in zip(GLASSES[glasses], (left, right), strict=True):
        for c in eye_channels:
            flat = np.asarray(lum, dtype=np.float64).ravel()
            out[..., c] = channel[c].shader_code(flat).reshape(lum.shape)
    return out


def channel_encodings(
    gains: tuple[float, float, float], encodings: tuple[Any, Any, Any]
) -> list[Any]:
    """Return each anaglyph channel's encoding with its gain (red, green, blue)."""
    return [replace(e, gain=float(g)) for e, g in zip(encodings, gains, strict=True)]


# --------------------------------------------------------------------------------------------
# What each eye sees of a point, and how comfortable the disparities are
# --------------------------------------------------------------------------------------------

#: Horizontal disparities (relative to the screen) beyond this many arcmin strain fusion: the
#: "one degree" limit of comfortable viewing in Lambooij, IJsselsteijn, Fortuin & Heynderickx
#: (2009), Visual discomfort and visual fatigue of stereoscopic displays: a review, Journal of
#: Imaging Science and Technology 53(3), 030201.
COMFORT_LIMIT_ARCMIN = 60.0


def unseen_by_an_eye(
    scene: Scene, screen: Camera, half_px: float, point: FloatArray, normal: FloatArray
) -> list[str]:
    """Return why each eye cannot see a surface point (empty if both see it).

    An eye cannot see it when its image lies off that eye's screen, when the surface there
    faces away from that eye (`normal` is the side the cyclopean eye sees), or when another
    surface, or another part of the same one, is nearer along that eye's ray.
    """
    from quadprobe.stimuli.tracer import SceneTracer

    p = np.asarray(point, dtype=np.float64)
    out = []
    for eye in EYES:
        view = eye_view(scene, screen, eye, half_px)
        xy = eye_image_xy(p, screen, eye, half_px)
        if not (0.0 <= xy[0] < screen.width and 0.0 <= xy[1] < screen.height):
            out.append(
                f"the {eye} eye's image of it, ({xy[0]:.1f}, {xy[1]:.1f}), is off that eye's "
                f"{screen.width} x {screen.height} screen"
            )
            continue
        if float(np.dot(normal, p - view.position)) >= 0.0:
            out.append(f"the {eye} eye sees the other side of the surface there")
            continue
        hits = SceneTracer(view.scene, view.camera).trace(
            np.array([xy[0]]), np.array([xy[1]]), shading=False
        )
        d = np.array([hits.direction[c][0] for c in range(3)])
        seen = view.to_cyclopean(hits.t[0] * d) if hits.surface[0] >= 0 else None
        if seen is None or np.linalg.norm(seen - p) > 1e-6 * max(1.0, float(np.linalg.norm(p))):
            out.append(f"it is hidden from the {eye} eye by a nearer part of the scene")
    return out
