"""Rigid motion of surfaces: the angle of a rocking or turning surface at a time, and its pose.

A motion turns a surface about an axis (a unit vector of the eye frame) through a point `about`
(eye frame, px), after the surface's own `rotate_deg` and `translate_px`: a point x of the
surface as defined goes to

    x(t) = R(angle(t)) (x - about) + about,

R(a) the rotation by a degrees about the axis (Rodrigues' formula; about the eye frame's x, y
or z it is the Rx, Ry, Rz of docs/design.md section 3). The surface stays a quadric: its local
equation is unchanged, its centre moves to R (x0 - about) + about and its axes turn by R.

angle(t), with amplitude A, period P and phase phi (degrees; theta = 2 pi t / P + phi):

- sine: A sin(theta);
- triangle: A tri(theta), tri the triangle wave in step with the sine (0 at theta = 0, 1 at
  pi / 2, 0 at pi, -1 at 3 pi / 2, linear between): tri = 1 - 4 |u - 1/2|, u = frac(theta /
  (2 pi) + 1/4);
- constant: the angle grows at 360 / P degrees a second from phi: phi + 360 t / P (A unused).

With `frames_per_cycle` N the motion is apparent: the cycle is cut into N equal intervals and
each shows the pose at its start, t_k = floor(t N / P) P / N, so every pose is held P / N
seconds. A turning surface then shows N distinct poses per cycle; a rocking one (sine or
triangle) changes pose N times per cycle, its two sweeps passing the same angles in opposite
order (N = 4 with phase 90: A, 0, -A, 0, two new poses per sweep; N = 2 with phase 90: A, -A,
two-frame apparent motion). A phase that holds one angle in two neighbouring intervals (N = 2
with phase 0: both at 0) is refused.

The pose at angle 0 is the surface as defined: the reference pose, to which a moving trial's
truth and setting refer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.geometry import GeometryError, Quadric, axis_rotation, cos_sin_deg

FloatArray = NDArray[np.float64]

Waveform = Literal["sine", "triangle", "constant"]
WAVEFORMS: tuple[str, ...] = Waveform.__args__  # type: ignore[attr-defined]


def rotation_about(axis: FloatArray, angle_deg: float) -> FloatArray:
    """Return the 3x3 rotation by `angle_deg` about a unit axis of the eye frame (Rodrigues),
    exactly `axis_rotation` for the frame's own axes."""
    a = np.asarray(axis, dtype=np.float64)
    for k, name in enumerate("xyz"):
        if a[k] == 1.0 and a[(k + 1) % 3] == 0.0 and a[(k + 2) % 3] == 0.0:
            return axis_rotation(name, angle_deg)
    c, s = cos_sin_deg(angle_deg)
    x, y, z = (float(v) for v in a)
    cross = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    out: FloatArray = c * np.eye(3) + s * cross + (1.0 - c) * np.outer(a, a)
    return out


def unit_axis(axis: str | tuple[float, float, float]) -> tuple[float, float, float]:
    """Return a motion axis as a unit vector: x, y or z, or three numbers (not all zero)."""
    if isinstance(axis, str):
        if axis not in ("x", "y", "z"):
            raise GeometryError(f"a motion axis is x, y, z or three numbers, not {axis!r}")
        return tuple(1.0 if c == axis else 0.0 for c in "xyz")  # type: ignore[return-value]
    v = np.asarray(axis, dtype=np.float64)
    n = float(np.linalg.norm(v))
    if v.shape != (3,) or not np.all(np.isfinite(v)) or n == 0.0:
        raise GeometryError(f"a motion axis must be three finite numbers, not all 0: {axis}")
    u = v / n
    return (float(u[0]), float(u[1]), float(u[2]))


@dataclass(frozen=True)
class Motion:
    """How a surface turns over time (module docstring)."""

    axis: tuple[float, float, float]  # unit, eye frame
    about: tuple[float, float, float]  # eye frame, px
    waveform: Waveform
    amplitude_deg: float
    period_s: float
    phase_deg: float = 0.0
    frames_per_cycle: int | None = None

    def __post_init__(self) -> None:
        if self.waveform not in WAVEFORMS:
            raise GeometryError(f"waveform must be one of {', '.join(WAVEFORMS)}")
        if not (self.period_s > 0.0 and math.isfinite(self.period_s)):
            raise GeometryError(f"period_s must be positive and finite, not {self.period_s}")
        n = self.frames_per_cycle
        if n is not None:
            if n < 2:
                raise GeometryError("frames_per_cycle must be 2 or more")
            held = [self.angle_deg(k * self.period_s / n) for k in range(n + 1)]
            for k in range(n):
                a, b = held[k], held[k + 1]
                if abs(a - b) <= 1e-9 * max(1.0, abs(self.amplitude_deg)):
                    raise GeometryError(
                        f"frames_per_cycle {n} with phase_deg {self.phase_deg:g}: held poses "
                        f"{k} and {k + 1} are both at {a:.6g} deg, so the surface stands still "
                        "between them; choose another phase (90 starts at an extreme) or count"
                    )

    def _cycles(self, t: float) -> float:
        """Return the cycles elapsed at the time whose pose is shown at t (t / P, or k / N for
        t in interval k: an exact ratio, so held poses repeat exactly from cycle to cycle)."""
        n = self.frames_per_cycle
        if n is None:
            return float(t) / self.period_s
        return math.floor(t * n / self.period_s) / n

    def pose_time(self, t: float) -> float:
        """Return the time whose pose is shown at t: t itself, or the start of t's interval."""
        return self._cycles(t) * self.period_s

    def angle_deg(self, t: float) -> float:
        """Return the motion's angle at time t (degrees), held poses included."""
        elapsed = self._cycles(t)
        if self.waveform == "constant":
            return self.phase_deg + 360.0 * elapsed
        cycles = elapsed + self.phase_deg / 360.0  # theta / (2 pi)
        if self.waveform == "sine":
            return self.amplitude_deg * math.sin(2.0 * math.pi * cycles)
        u = (cycles + 0.25) % 1.0
        return self.amplitude_deg * (1.0 - 4.0 * abs(u - 0.5))

    def rotation(self, t: float) -> FloatArray:
        """Return R(angle(t))."""
        return rotation_about(np.array(self.axis), self.angle_deg(t))

    def move_points(self, points: FloatArray, t: float) -> FloatArray:
        """Return eye-frame points (..., 3) of the reference pose carried to their place at t."""
        c = np.array(self.about)
        out: FloatArray = (np.asarray(points, dtype=np.float64) - c) @ self.rotation(t).T + c
        return out

    def move_vectors(self, vectors: FloatArray, t: float) -> FloatArray:
        """Return directions (..., 3), such as normals, of the reference pose turned to t."""
        return np.asarray(vectors, dtype=np.float64) @ self.rotation(t).T


def moved(q: Quadric, rotation: FloatArray, about: FloatArray) -> Quadric:
    """Return the quadric turned by `rotation` about the point `about` (eye frame).

    Raises GeometryError for clip slabs given in the eye frame (a general quadric's): turned,
    they would no longer be slabs along the frame's axes.
    """
    if q.clip is not None and q.clip.frame == "eye":
        raise GeometryError(
            "a general quadric clipped in the eye frame cannot move: its slabs would turn "
            "with it and stop being slabs along x, y and z (give it as a named type)"
        )
    R = np.asarray(rotation, dtype=np.float64)
    c = np.asarray(about, dtype=np.float64)
    return replace(q, center=R @ (q.center - c) + c, rotation=R @ q.rotation)
