"""Which precision a scene needs: the predicted float32 normal error, and `auto`'s choice.

Model: float32 places a hit with a position error of about eps32 times the length scale of
the computation, where the length scale is the surface's size L (the half-diagonal of its
extent box) plus its distance D from the eye (float32 rounds the ray direction itself, which
moves a hit by eps32 D). A position error e turns the normal by e / rho at a radius of
curvature rho. So the normal error is about eps32 (L + D) / rho_min, times a factor for the
amplification towards grazing rays.

`GRAZING_FACTOR` = 8 is twice the largest ratio of measured to modelled error over the ordinary
scenes of app/benchmarks/cases.py on llvmpipe (3.8, for a sphere of radius 100 px at 2400 px);
the stiff cases measured below their model. The prediction holds for pixels up to a view slant
of 85 degrees (tested, with a margin of 2 to 12 on the test and demo scenes). Towards a
silhouette the ray solve itself is ill-conditioned and the error of any precision grows without
bound; there the measured worst pixel of the test and demo scenes reaches 1.2e-3 degrees, still
well inside `auto`'s 0.01 degrees.

Orthographic scenes use the same bound. It is conservative there: their ray direction (0, 0, z_p)
and pixel offsets are exact in float32, so the distance term overstates the error.
"""

from __future__ import annotations

import math

import numpy as np

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.prepare import Precision, prepare_surface
from quadprobe.stimuli.scene import Scene

FP32_UNIT_ROUNDOFF = 2.0**-24
GRAZING_FACTOR = 8.0
#: `auto` picks float32 where its predicted normal error is below this (issue target, degrees).
AUTO_FP32_BELOW_DEG = 0.01


def fp32_normal_error_bound_deg(scene: Scene, camera: Camera) -> float:
    """Return the predicted worst float32 normal error of a scene, in degrees (inf: unbounded)."""
    camera = scene.camera_of(camera)
    worst = 0.0
    for s in scene.surfaces:
        q = s.quadric
        rho = q.min_curvature_radius()
        if math.isinf(rho):
            continue  # planes: the normal does not depend on the position
        if rho == 0.0 or not q.is_bounded():
            return math.inf  # a cone's apex, or no length scale at all
        half = 0.5 * (q.extent_hi - q.extent_lo)
        size = float(np.linalg.norm(half))
        prep = prepare_surface(q, camera)
        mid_eye = q.to_eye(0.5 * (q.extent_lo + q.extent_hi))
        distance = float(np.linalg.norm(mid_eye)) if prep.mode == "centre" else 0.0
        length = size + distance if prep.mode == "centre" else float(np.linalg.norm(mid_eye)) + size
        worst = max(worst, GRAZING_FACTOR * FP32_UNIT_ROUNDOFF * length / rho)
    return math.degrees(worst)


def choose_precision(scene: Scene, camera: Camera) -> tuple[Precision, float]:
    """Return float32 where its predicted normal error is below 0.01 degrees, else float64.

    Also returns the predicted float32 bound (degrees) that decided it.
    """
    bound = fp32_normal_error_bound_deg(scene, camera)
    return ("fp32" if bound < AUTO_FP32_BELOW_DEG else "fp64"), bound


#: Poses a cycle at which a moving scene's precision is decided (or its held poses).
MOTION_POSES = 16


def choose_precision_moving(scene: Scene, camera: Camera) -> tuple[Precision, float]:
    """Return `choose_precision` for every pose a moving scene takes: float32 only if every
    pose allows it, with the largest bound. The poses: the held ones of each surface's
    apparent motion, or `MOTION_POSES` a cycle, over the slowest surface's cycle."""
    motions = [s.motion for s in scene.surfaces if s.motion is not None]
    if not motions:
        return choose_precision(scene, camera)
    period = max(m.period_s for m in motions)
    counts = [m.frames_per_cycle or MOTION_POSES for m in motions]
    n = max(MOTION_POSES, *counts)
    worst = max(fp32_normal_error_bound_deg(scene.at(k * period / n), camera) for k in range(n))
    return ("fp32" if worst < AUTO_FP32_BELOW_DEG else "fp64"), worst
