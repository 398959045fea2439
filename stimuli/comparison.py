"""How one G-buffer differs from another: normal angles, relative depth, hit/miss disagreement.

The one comparison the preview's QA, the benchmark and the tests use. Errors are taken over the
pixels both G-buffers hit with finite normals; hit/miss disagreements are counted over the
whole screen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.gbuffer import GBuffer
from quadprobe.stimuli.orientation import angle_between_deg
from quadprobe.stimuli.tracer import union_bounds

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GBufferErrors:
    """Summary of a G-buffer's errors against a reference (0 where no pixel is compared)."""

    normal_max_deg: float
    normal_p99_deg: float
    t_rel_max: float
    hit_mismatch: int


def summarise_errors(angles_deg: FloatArray, t_rel: FloatArray, hit_mismatch: int) -> GBufferErrors:
    """Return the maximum and 99th percentile of the angles, the largest t error, the count."""
    ang = angles_deg[np.isfinite(angles_deg)]
    trel = t_rel[np.isfinite(t_rel)]
    return GBufferErrors(
        normal_max_deg=float(ang.max()) if ang.size else 0.0,
        normal_p99_deg=float(np.percentile(ang, 99)) if ang.size else 0.0,
        t_rel_max=float(trel.max()) if trel.size else 0.0,
        hit_mismatch=hit_mismatch,
    )


def compared_pixels(
    hit: NDArray[np.bool_], normal: FloatArray, ref_hit: NDArray[np.bool_], ref_normal: FloatArray
) -> NDArray[np.bool_]:
    """Return the pixels both hit, with finite normals in both."""
    out: NDArray[np.bool_] = (
        hit & ref_hit & np.isfinite(normal[..., 0]) & np.isfinite(ref_normal[..., 0])
    )
    return out


def array_errors(
    hit: NDArray[np.bool_], t: FloatArray, normal: FloatArray,
    ref_hit: NDArray[np.bool_], ref_t: FloatArray, ref_normal: FloatArray,
) -> GBufferErrors:  # fmt: skip
    """Return the errors of full-screen arrays (hit, t, normal) against the reference's."""
    both = compared_pixels(hit, normal, ref_hit, ref_normal)
    angles = angle_between_deg(normal[both], ref_normal[both])
    t_rel = np.abs(t[both] / ref_t[both] - 1.0)
    return summarise_errors(angles, t_rel, int(np.count_nonzero(hit != ref_hit)))


def _shared_window(got: GBuffer, ref: GBuffer) -> tuple[int, int, int, int]:
    """Return the rectangle holding both traced windows: outside it both G-buffers miss."""
    if (got.width, got.height) != (ref.width, ref.height):
        raise ValueError(
            f"G-buffers of different screens: {got.width} x {got.height} and "
            f"{ref.width} x {ref.height}"
        )
    rect = union_bounds([got.window, ref.window])
    return rect if rect[0] < rect[1] else (0, 1, 0, 1)


def gbuffer_errors(got: GBuffer, ref: GBuffer) -> GBufferErrors:
    """Return the errors of a G-buffer against a reference G-buffer, over the whole screen.

    Compared over the rectangle holding both traced windows: every pixel outside it is a miss
    in both, so it adds no error and no hit/miss disagreement.
    """
    r = _shared_window(got, ref)
    return array_errors(
        got.over("hit", r), got.over("t", r), got.over("normal", r),  # type: ignore[arg-type]
        ref.over("hit", r), ref.over("t", r), ref.over("normal", r),  # type: ignore[arg-type]
    )  # fmt: skip


def normal_errors_deg(got: GBuffer, ref: GBuffer) -> FloatArray:
    """Return the angle between the normals at every pixel both hit (degrees, flat)."""
    r = _shared_window(got, ref)
    g_hit, r_hit = got.over("hit", r), ref.over("hit", r)
    g_n, r_n = got.over("normal", r), ref.over("normal", r)
    both = compared_pixels(g_hit, g_n, r_hit, r_n)  # type: ignore[arg-type]
    out: FloatArray = angle_between_deg(g_n[both], r_n[both])
    return out
