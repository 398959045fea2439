"""The viewing geometry: pixels of the display and rays of the eye frame.

Eye frame (Mingolla & Todd, Figure 1): origin at the eye, x to the right, y up, z along the line
of sight into the screen; units are screen pixels. The screen is the plane z = z_p. Pixel (i, j)
is column i from the left and row j from the top, with its centre at image coordinates
(i + 0.5, j + 0.5); its ray is X(t) = t d with d = (i + 0.5 - W/2 - ox, H/2 - (j + 0.5) - oy, z_p)
(Eq. 5), so t = 1 on the screen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Largest relative difference between the horizontal and vertical pixel pitch that still counts
#: as square pixels. Display sizes are measured to about a millimetre on a 30-50 cm screen, so
#: the ratio of two such measurements is uncertain by roughly 0.5 %; 1 % leaves room for that.
SQUARE_PIXEL_TOLERANCE = 0.01


class CameraError(ValueError):
    """The display description cannot define a perspective camera."""


@dataclass(frozen=True)
class Camera:
    """A pinhole camera at the eye looking at the display; all lengths in pixels.

    Parameters
    ----------
    width, height
        The display resolution in pixels.
    z_p
        The viewing distance in pixels: the screen is the plane z = z_p.
    eye_offset
        Where the optical axis meets the screen, relative to the screen's centre, in pixels
        (x to the right, y up).
    """

    width: int
    height: int
    z_p: float
    eye_offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise CameraError(f"resolution must be positive, got {self.width} x {self.height}")
        if not (np.isfinite(self.z_p) and self.z_p > 0):
            raise CameraError(f"viewing distance in pixels must be positive, got {self.z_p}")
        if not all(np.isfinite(v) for v in self.eye_offset):
            raise CameraError(f"eye offset must be finite, got {self.eye_offset}")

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
        return cls(int(w), int(h), viewing_distance_cm * pitch_x, eye_offset_px)

    @property
    def axis_px(self) -> tuple[float, float]:
        """Return the image point (x right, y down) where the optical axis meets the screen."""
        return (self.width / 2 + self.eye_offset[0], self.height / 2 - self.eye_offset[1])

    def ray_directions(
        self,
        i: NDArray[np.integer] | NDArray[np.floating],
        j: NDArray[np.integer] | NDArray[np.floating],
    ) -> FloatArray:
        """Return the rays d (..., 3) through the centres of pixels (i, j) (Eq. 5), float64."""
        cx, cy = self.axis_px
        i = np.asarray(i, dtype=np.float64)
        j = np.asarray(j, dtype=np.float64)
        x = i + 0.5 - cx
        y = cy - (j + 0.5)
        z = np.broadcast_to(self.z_p, x.shape)
        return np.stack(np.broadcast_arrays(x, y, z), axis=-1)

    def ray_through_image_point(self, px: FloatArray) -> FloatArray:
        """Return the ray d (..., 3) through image coordinates px (..., 2) (x right, y down)."""
        px = np.asarray(px, dtype=np.float64)
        cx, cy = self.axis_px
        x = px[..., 0] - cx
        y = cy - px[..., 1]
        return np.stack([x, y, np.full_like(x, self.z_p)], axis=-1)

    def project(self, points: FloatArray) -> FloatArray:
        """Return the sub-pixel image coordinates (..., 2) of eye-frame points (..., 3).

        The screen's top-left corner is (0, 0), so pixel (i, j) has its centre at
        (i + 0.5, j + 0.5). Points with z <= 0 (at or behind the eye) project to NaN.
        """
        p = np.asarray(points, dtype=np.float64)
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(z > 0, self.z_p / np.where(z > 0, z, 1.0), np.nan)
        cx, cy = self.axis_px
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
