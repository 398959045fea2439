"""The G-buffer: per-pixel geometry and luminance over the traced window (docs/design.md
section 5), and the view geometry that follows from its t and normals."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.orientation import slant_tilt_axis, slant_tilt_view

# --------------------------------------------------------------------------------------------
# Scenes: nearest hit over surfaces, and the G-buffer
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ViewGeometry:
    """What follows from a G-buffer's t and normal and the pixels' rays: the hit points and
    the slant and tilt of the normals in both conventions (over the traced window)."""

    point: NDArray[np.float64]
    slant_deg: NDArray[np.float64]
    tilt_deg: NDArray[np.float64]
    slant_axis_deg: NDArray[np.float64]
    tilt_axis_deg: NDArray[np.float64]

    @staticmethod
    def of(
        t: NDArray[np.float64],
        normal: NDArray[np.float64],
        directions: NDArray[np.float64],
        origins: NDArray[np.float64] | None = None,
    ) -> ViewGeometry:
        """Return the geometry of hits at t along rays o + t d (`origins` None: the eye)."""
        sv, tv = slant_tilt_view(normal, directions)
        sa, ta = slant_tilt_axis(normal)
        point = t[..., None] * directions
        if origins is not None:
            point = point + origins
        return ViewGeometry(point, sv, tv, sa, ta)


@dataclass(frozen=True)
class GBuffer:
    """Per-pixel geometry and luminance (docs/design.md section 5), held over the traced window.

    Only the rectangle ``window = (i_lo, i_hi, j_lo, j_hi)`` that the scene's surfaces can cover
    is traced and stored; every pixel outside it is a miss with the background luminance.
    `arrays()` returns the full H x W arrays of the .npz contract (row 0 = top).

    `geometry` gives the points and angles (`point`, `slant_deg`, ... read through it): computed
    with the hits (the reference, whose threads do it block by block) or, given as a function,
    on first use (the GLSL kernel's decoding, so a comparison of t and normals never pays it).
    """

    width: int
    height: int
    window: tuple[int, int, int, int]
    hit: NDArray[np.bool_]
    surface: NDArray[np.int64]
    t: NDArray[np.float64]
    normal: NDArray[np.float64]
    luminance: NDArray[np.float64]
    background_luminance: float
    render_ms: float
    derive: ViewGeometry | Callable[[], ViewGeometry] = field(repr=False, compare=False)
    #: of `render_ms`, the GPU's draw alone (the GLSL kernel; None for the NumPy reference)
    draw_ms: float | None = None
    #: whether each pixel's hit is in cast shadow (None: the scene casts no shadows)
    shadowed: NDArray[np.bool_] | None = None

    @cached_property
    def geometry(self) -> ViewGeometry:
        """Return the hit points and angles (computed once, on first use, if not given)."""
        return self.derive if isinstance(self.derive, ViewGeometry) else self.derive()

    @property
    def point(self) -> NDArray[np.float64]:
        """Return the hit points in the eye frame (NaN at misses)."""
        return self.geometry.point

    @property
    def slant_deg(self) -> NDArray[np.float64]:
        """Return the slant of the normal in the view convention, degrees."""
        return self.geometry.slant_deg

    @property
    def tilt_deg(self) -> NDArray[np.float64]:
        """Return the tilt of the normal in the view convention, degrees."""
        return self.geometry.tilt_deg

    @property
    def slant_axis_deg(self) -> NDArray[np.float64]:
        """Return the slant of the normal in the axis convention, degrees."""
        return self.geometry.slant_axis_deg

    @property
    def tilt_axis_deg(self) -> NDArray[np.float64]:
        """Return the tilt of the normal in the axis convention, degrees."""
        return self.geometry.tilt_axis_deg

    def held_arrays(self) -> list[NDArray[Any]]:
        """Return the arrays this G-buffer holds now (the geometry's once computed)."""
        out: list[NDArray[Any]] = [self.hit, self.surface, self.t, self.normal, self.luminance]
        if self.shadowed is not None:
            out.append(self.shadowed)
        if "geometry" in self.__dict__ or isinstance(self.derive, ViewGeometry):
            g = self.geometry
            out += [g.point, g.slant_deg, g.tilt_deg, g.slant_axis_deg, g.tilt_axis_deg]
        return out

    def full(self, name: str) -> NDArray[np.generic]:
        """Return one named array over the whole screen, filled outside the window."""
        return self.over(name, (0, self.width, 0, self.height))

    def over(self, name: str, rect: tuple[int, int, int, int]) -> NDArray[np.generic]:
        """Return one named array over the pixel rectangle (i_lo, i_hi, j_lo, j_hi) of the
        screen, filled as a miss where the traced window does not reach."""
        win: NDArray[np.generic] = getattr(self, name)
        if name == "shadowed" and win is None:  # nothing casts a shadow
            win = np.zeros_like(self.hit)
        fill: object = {
            "hit": False,
            "surface": -1,
            "luminance": self.background_luminance,
            "shadowed": False,
        }.get(name, np.nan)
        r_lo, r_hi, s_lo, s_hi = rect
        out = filled_array((s_hi - s_lo, r_hi - r_lo, *win.shape[2:]), fill, win.dtype.type)  # type: ignore[arg-type]
        i_lo, i_hi, j_lo, j_hi = self.window
        a_lo, a_hi = max(i_lo, r_lo), min(i_hi, r_hi)
        b_lo, b_hi = max(j_lo, s_lo), min(j_hi, s_hi)
        if a_lo < a_hi and b_lo < b_hi:
            out[b_lo - s_lo : b_hi - s_lo, a_lo - r_lo : a_hi - r_lo] = win[
                b_lo - j_lo : b_hi - j_lo, a_lo - i_lo : a_hi - i_lo
            ]
        return out

    def arrays(self) -> dict[str, NDArray[np.generic]]:
        """Return the G-buffer as the named full-screen arrays of the .npz contract (and
        `shadowed`, bool, for a scene that casts shadows)."""
        names: tuple[str, ...] = (
            "hit",
            "surface",
            "t",
            "point",
            "normal",
            "slant_deg",
            "tilt_deg",
            "slant_axis_deg",
            "tilt_axis_deg",
            "luminance",
        )
        if self.shadowed is not None:  # a scene that casts shadows: which hits are in them
            names += ("shadowed",)
        out = {n: self.full(n) for n in names}
        out["render_ms"] = np.array(self.render_ms)
        return out


def filled_array(
    shape: tuple[int, ...], fill: float, dtype: type[np.generic] = np.float64
) -> NDArray[Any]:
    # np.empty + fill is several times faster than np.full for NaN on large arrays
    out = np.empty(shape, dtype=dtype)
    out.fill(fill)
    return out
