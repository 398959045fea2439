"""The gauge figure: its setting, how the mouse and keys change it, and its projected outline.

The setting is a visible-side normal by slant and tilt in the *view* convention (slant from the
line of sight at the probe), kept as the gauge tip's direction q = sin(slant) (cos tilt, sin tilt)
in the unit disc. Mouse mapping: a drag of (dx, dy) pixels moves q by (dx, -dy) / DRAG_PX_PER_UNIT,
so dragging 200 px sweeps the slant from 0 to 90 degrees, and the tilt follows the drag's
direction as on the screen. Keys: left/right turn the tilt by 2 degrees (0.25 with Shift), up/down
change the slant by 1 degree (0.1 with Shift). The slant is limited to MAX_SLANT_DEG.

The figure is a circle of `radius_px` lying in the plane with the set normal at the probe's 3D
point, and a stick of the same length along the normal, projected with the stimulus camera: its
3D radius is radius_px * z / z_p, so a gauge facing the eye looks radius_px wide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.orientation import normal_from_slant_tilt_view, slant_tilt_view

DRAG_PX_PER_UNIT = 200.0
MAX_SLANT_DEG = 89.0
TILT_STEP_DEG = (2.0, 0.25)  # (normal, with Shift)
SLANT_STEP_DEG = (1.0, 0.1)


@dataclass(frozen=True)
class GaugeSetting:
    """A gauge orientation: view-convention slant (0..MAX_SLANT_DEG) and tilt (0..360)."""

    slant_deg: float
    tilt_deg: float

    def __post_init__(self) -> None:
        s = min(max(float(self.slant_deg), 0.0), MAX_SLANT_DEG)
        object.__setattr__(self, "slant_deg", s)
        object.__setattr__(self, "tilt_deg", float(self.tilt_deg) % 360.0)

    @classmethod
    def from_disc(cls, qx: float, qy: float) -> GaugeSetting:
        """Return the setting whose tip direction in the unit disc is (qx, qy), clamped."""
        r = math.hypot(qx, qy)
        limit = math.sin(math.radians(MAX_SLANT_DEG))
        if r > limit:
            qx, qy, r = qx * limit / r, qy * limit / r, limit
        tilt = math.degrees(math.atan2(qy, qx)) if r > 0 else 0.0
        return cls(math.degrees(math.asin(r)), tilt)

    @property
    def disc(self) -> tuple[float, float]:
        """Return q = sin(slant) (cos tilt, sin tilt)."""
        s = math.sin(math.radians(self.slant_deg))
        t = math.radians(self.tilt_deg)
        return s * math.cos(t), s * math.sin(t)

    def drag(self, dx: float, dy: float) -> GaugeSetting:
        """Return the setting after a mouse drag of (dx, dy) image pixels (y down)."""
        qx, qy = self.disc
        return GaugeSetting.from_disc(qx + dx / DRAG_PX_PER_UNIT, qy - dy / DRAG_PX_PER_UNIT)

    def key(self, name: str, *, fine: bool = False) -> GaugeSetting:
        """Return the setting after an arrow key: 'left', 'right', 'up' or 'down'."""
        k = 1 if fine else 0
        if name == "left":
            return replace(self, tilt_deg=self.tilt_deg + TILT_STEP_DEG[k])
        if name == "right":
            return replace(self, tilt_deg=self.tilt_deg - TILT_STEP_DEG[k])
        if name == "up":
            return replace(self, slant_deg=self.slant_deg + SLANT_STEP_DEG[k])
        if name == "down":
            return replace(self, slant_deg=self.slant_deg - SLANT_STEP_DEG[k])
        raise ValueError(f"not an arrow key: {name!r}")

    def normal(self, point: NDArray[np.float64]) -> NDArray[np.float64]:
        """Return the unit normal (eye frame) this setting means at an eye-frame point."""
        return normal_from_slant_tilt_view(self.slant_deg, self.tilt_deg, point)

    @classmethod
    def from_normal(cls, normal: NDArray[np.float64], point: NDArray[np.float64]) -> GaugeSetting:
        """Return the setting of a visible-side normal at a point (slant clamped to the limit)."""
        s, t = slant_tilt_view(normal, point)
        return cls(float(s), 0.0 if math.isnan(float(t)) else float(t))


def gauge_outline(
    setting: GaugeSetting,
    point: NDArray[np.float64],
    camera: Camera,
    radius_px: float,
    segments: int = 64,
    stick_length: float = 1.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the image coordinates of the gauge's circle (segments x 2) and stick (2 x 2)."""
    n = setting.normal(camera.sight(point))
    return normal_outline(n, point, camera, radius_px, segments, stick_length)


def normal_outline(
    n: NDArray[np.float64],
    point: NDArray[np.float64],
    camera: Camera,
    radius_px: float,
    segments: int = 64,
    stick_length: float = 1.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the projected circle and stick of a gauge with unit normal n at an eye point.

    The circle lies in the plane normal to n, `radius_px` in radius as seen on the screen at
    the point's depth (perspective-correct; orthographic: radius_px at every depth), and the
    stick along n, `stick_length` times the radius.
    """
    r3 = radius_px if camera.orthographic else radius_px * float(point[2]) / camera.z_p
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = np.cross(n, helper)
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    circle = point + r3 * (np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b)
    stick = np.stack([point, point + stick_length * r3 * n])
    return camera.project(circle), camera.project(stick)


@dataclass(frozen=True)
class Marks:
    """How the probe dot and the gauge figure look (the experiment file's `trial.probe` and
    `trial.gauge`): luminances go through the display's calibration like the stimulus's. Each
    mark has an outline of its own luminance (`outline_px` wide on each side, 0: none), by
    default black around white, so that it reads on a light surface as on a dark one."""

    gauge_luminance: float = 1.0
    gauge_width_px: float = 1.5
    gauge_outline_px: float = 1.0
    gauge_outline_luminance: float = 0.0
    stick_length: float = 1.0
    probe_outline_px: float = 1.0
    probe_outline_luminance: float = 0.0

    @classmethod
    def of(cls, trial: object) -> Marks:
        """Return the marks of an experiment's `TrialSpec`."""
        g, p = trial.gauge, trial.probe  # type: ignore[attr-defined]
        return cls(g.luminance, g.line_width_px, g.outline_px, g.outline_luminance,
                   g.stick_length, p.outline_px, p.outline_luminance)  # fmt: skip

    def record(self) -> dict[str, float]:
        """Return the settings as the sidecar records them."""
        return {k: float(v) for k, v in self.__dict__.items()}
