"""The viewing geometry: pixels of the display and rays of the eye frame.

Eye frame (Mingolla & Todd, Figure 1): origin at the eye, x to the right, y up, z along the line
of sight into the screen; units are screen pixels. The screen is the plane z = z_p. Pixel (i, j)
is column i from the left and row j from the top, with its centre at image coordinates
(i + 0.5, j + 0.5); its ray is X(t) = t d with d = (i + 0.5 - W/2 - ox, H/2 - (j + 0.5) - oy, z_p)
(Eq. 5), so t = 1 on the screen.

An orthographic camera (`projection="orthographic"`, a scene option for kinetic-depth studies)
has parallel rays along the optical axis: the ray of image point (X, Y) starts on the eye's
plane z = 0 at o = (X - cx, cy - Y, 0) and runs along d = (0, 0, z_p), so X(t) = o + t d meets
the screen at t = 1 exactly where the perspective ray of the same pixel does, and depth is
z = t z_p in both. A point (x, y, z) then has the image (cx + x, cy - y): one screen pixel per
pixel of x and y at every depth, the size a perspective image has on the screen plane.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
#: How a camera maps the eye frame to the screen.
Projection = Literal["perspective", "orthographic"]
PROJECTIONS: tuple[str, ...] = Projection.__args__  # type: ignore[attr-defined]

#: Largest relative difference between the horizontal and vertical pixel pitch that still counts
#: as square pixels. Display sizes are measured to about a millimetre on a 30-50 cm screen, so
#: the ratio of two such measurements is uncertain by roughly 0.5 %; 1 % leaves room for that.
SQUARE_PIXEL_TOLERANCE = 0.01
#: The least viewing distance in pixels: nearer, the eye would sit inside the screen's pixels
#: (and a distance of rounding size, 5e-324 cm, overflowed the surfaces' preparation).
MIN_Z_P = 1.0


class CameraError(ValueError):
    """The display description cannot define a perspective camera."""


@dataclass(frozen=True)
class Camera:
    """A pinhole camera at the eye looking at the display (or, orthographic, parallel rays
    along the optical axis); all lengths in pixels.

    Parameters
    ----------
    width, height
        The display resolution in pixels.
    z_p
        The viewing distance in pixels: the screen is the plane z = z_p.
    eye_offset
        Where the optical axis meets the screen, relative to the screen's centre, in pixels
        (x to the right, y up).
    projection
        ``"perspective"`` (rays from the eye, Eq. 5) or ``"orthographic"`` (module docstring).
    """

    width: int
    height: int
    z_p: float
    eye_offset: tuple[float, float] = (0.0, 0.0)
    projection: Projection = "perspective"

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise CameraError(f"resolution must be positive, got {self.width} x {self.height}")
        if not (np.isfinite(self.z_p) and self.z_p >= MIN_Z_P):
            raise CameraError(
                f"viewing distance in pixels must be finite and at least {MIN_Z_P:g} "
                f"(the eye at least a pixel from the screen), got {self.z_p:g}"
            )
        if not all(np.isfinite(v) for v in self.eye_offset):
            raise CameraError(f"eye offset must be finite, got {self.eye_offset}")
        if self.projection not in PROJECTIONS:
            raise CameraError(
                f"projection must be one of {', '.join(PROJECTIONS)}, got {self.projection!r}"
            )

    @property
    def orthographic(self) -> bool:
        """Whether the rays are parallel (orthographic projection)."""
        return self.projection == "orthographic"

    def with_projection(self, projection: str) -> Camera:
        """Return this display's camera with the given projection (itself if it has it)."""
        if projection == self.projection:
            return self
        return replace(self, projection=projection)  # type: ignore[arg-type]

    @classmethod
    def from_display(
        cls,
        resolution_px: tuple[int, int],
        size_cm: tuple[float, float],
        viewing_distance_cm: float,
        eye_offset_px: tuple[float, float] = (0.0, 0.0),
    ) -> Camera:
        """Return the camera of a display: z_p = viewing distance * horizontal pixels per cm.

        Raises
        ------
        CameraError
            If the pixels are not square within `SQUARE_PIXEL_TOLERANCE`, or a size is not
            positive.
        """
        w, h = resolution_px
        sx, sy = size_cm
        if sx <= 0 or sy <= 0 or viewing_distance_cm <= 0:
            raise CameraError("display size and viewing distance must be positive")
        pitch_x, pitch_y = w / sx, h / sy
        if abs(pitch_x / pitch_y - 1.0) > SQUARE_PIXEL_TOLERANCE:
            raise CameraError(
                f"pixels are not square: {pitch_x:.3f} px/cm across but {pitch_y:.3f} px/cm down "
                f"(differ by {100 * abs(pitch_x / pitch_y - 1):.2f} %, more than "
                f"{100 * SQUARE_PIXEL_TOLERANCE:.0f} %); check size_cm against resolution_px"
            )
        z_p = viewing_distance_cm * pitch_x
        if not z_p >= MIN_Z_P:
            raise CameraError(
                f"viewing distance {viewing_distance_cm:g} cm is {z_p:g} px at "
                f"{pitch_x:g} px/cm: the eye must be at least {MIN_Z_P:g} px from the screen"
            )
        return cls(int(w), int(h), z_p, eye_offset_px)

    @property
    def axis_px(self) -> tuple[float, float]:
        """Return the image point (x right, y down) where the optical axis meets the screen."""
        return (self.width / 2 + self.eye_offset[0], self.height / 2 - self.eye_offset[1])

    def ray_directions(
        self,
        i: NDArray[np.integer] | NDArray[np.floating],
        j: NDArray[np.integer] | NDArray[np.floating],
    ) -> FloatArray:
        """Return the rays d (..., 3) through the centres of pixels (i, j) (Eq. 5), float64;
        orthographic: (0, 0, z_p) for every pixel."""
        i = np.asarray(i, dtype=np.float64)
        j = np.asarray(j, dtype=np.float64)
        return self.ray_through_image_point(np.stack(np.broadcast_arrays(i + 0.5, j + 0.5), -1))

    def ray_origins(
        self,
        i: NDArray[np.integer] | NDArray[np.floating],
        j: NDArray[np.integer] | NDArray[np.floating],
    ) -> FloatArray:
        """Return where the rays of pixels (i, j) start (..., 3): the eye (zeros), or for an
        orthographic camera the point (X - cx, cy - Y, 0) of the eye's plane."""
        i = np.asarray(i, dtype=np.float64)
        j = np.asarray(j, dtype=np.float64)
        return self.ray_origin_at_image_point(np.stack(np.broadcast_arrays(i + 0.5, j + 0.5), -1))

    def ray_through_image_point(self, px: FloatArray) -> FloatArray:
        """Return the ray direction d (..., 3) through image coordinates px (..., 2) (x right,
        y down); t = 1 on the screen."""
        px = np.asarray(px, dtype=np.float64)
        cx, cy = self.axis_px
        x = px[..., 0] - cx
        y = cy - px[..., 1]
        if self.orthographic:
            x, y = np.zeros_like(x), np.zeros_like(y)
        return np.stack([x, y, np.full_like(x, self.z_p)], axis=-1)

    def ray_origin_at_image_point(self, px: FloatArray) -> FloatArray:
        """Return where the ray through image coordinates px (..., 2) starts (..., 3)."""
        px = np.asarray(px, dtype=np.float64)
        if not self.orthographic:
            return np.zeros((*px.shape[:-1], 3))
        cx, cy = self.axis_px
        x = px[..., 0] - cx
        return np.stack([x, cy - px[..., 1], np.zeros_like(x)], axis=-1)

    def point_on_ray(self, px: FloatArray, t: FloatArray) -> FloatArray:
        """Return the eye-frame point (..., 3) at parameter t of the ray through image
        coordinates px (..., 2): o + t d (depth z = t z_p)."""
        t = np.asarray(t, dtype=np.float64)[..., None]
        return self.ray_origin_at_image_point(px) + t * self.ray_through_image_point(px)

    def sight(self, points: FloatArray) -> FloatArray:
        """Return the direction (..., 3) of the line of sight through eye-frame points, from
        the eye's side towards them: the points themselves (perspective) or the optical axis
        (orthographic). The view convention's slant is measured from minus this direction,
        and the visible side of a surface faces against it."""
        p = np.asarray(points, dtype=np.float64)
        if not self.orthographic:
            return p
        out = np.zeros(p.shape)
        out[..., 2] = 1.0
        return out

    def project(self, points: FloatArray) -> FloatArray:
        """Return the sub-pixel image coordinates (..., 2) of eye-frame points (..., 3).

        The screen's top-left corner is (0, 0), so pixel (i, j) has its centre at
        (i + 0.5, j + 0.5). Points with z <= 0 (at or behind the eye, or its plane when
        orthographic) project to NaN.
        """
        p = np.asarray(points, dtype=np.float64)
        z = p[..., 2]
        cx, cy = self.axis_px
        if self.orthographic:
            scale = np.where(z > 0, 1.0, np.nan)
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                scale = np.where(z > 0, self.z_p / np.where(z > 0, z, 1.0), np.nan)
        return np.stack([cx + p[..., 0] * scale, cy - p[..., 1] * scale], axis=-1)

    def on_screen(self, image_xy: FloatArray) -> NDArray[np.bool_]:
        """Return whether image coordinates lie on the screen, [0, W) x [0, H)."""
        xy = np.asarray(image_xy, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            return (
                (xy[..., 0] >= 0)
                & (xy[..., 0] < self.width)
                & (xy[..., 1] >= 0)
                & (xy[..., 1] < self.height)
            )
