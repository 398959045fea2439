"""Planar patches and their turned copies: the stimuli of slant discrimination (slant_2afc).

A patch is a plane clipped by x and y slabs (eye frame); its centre is the plane's point at the
middle of the slabs, and its slant and tilt (view convention) are those of its visible-side
normal there. A comparison is the patch turned about its centre, about the axis that keeps its
tilt, so that its view slant grows by the difference (`comparison_scene`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.geometry import Quadric, make_general
from quadprobe.stimuli.orientation import slant_tilt_view

if TYPE_CHECKING:
    from quadprobe.stimuli.scene import Scene

FloatArray = NDArray[np.float64]


class PatchError(ValueError):
    """A surface cannot be a patch (a clipped plane facing the eye); the message says why."""


@dataclass(frozen=True)
class Patch:
    """A planar patch: its centre (eye frame, px), visible-side unit normal, view slant, tilt."""

    centre: FloatArray
    normal: FloatArray
    slant_deg: float
    tilt_deg: float


def patch_of(q: Quadric) -> Patch:
    """Return the patch of a clipped plane: its centre is the plane's point at the middle of
    the clip's x and y slabs (eye frame). Raises PatchError for any other surface."""
    if q.kind != "plane":
        raise PatchError(f"it is a {q.kind}, not a plane: slant_2afc turns planar patches")
    clip = q.clip
    if (
        clip is None
        or clip.frame != "eye"
        or not (np.all(np.isfinite(clip.lo[:2])) and np.all(np.isfinite(clip.hi[:2])))
    ):
        raise PatchError("a patch needs clip slabs x and y (eye frame) to bound it")
    x, y = (clip.lo[:2] + clip.hi[:2]) / 2.0
    # the plane g . p + k = 0 (its quadratic part is 0): solve for z at (x, y)
    g = np.asarray(q.gradient(np.zeros(3)), dtype=np.float64)  # constant over a plane
    if abs(g[2]) < 1e-12 * np.linalg.norm(g):
        raise PatchError("the plane is seen edge on")
    k = float(q.value(np.zeros(3)))
    z = -(k + g[0] * x + g[1] * y) / g[2]
    centre = np.array([x, y, z])
    if z <= 0:
        raise PatchError("the patch's centre is behind the eye")
    n = g / np.linalg.norm(g)
    if float(n @ centre) > 0:  # face the eye
        n = -n
    s, t = slant_tilt_view(n, centre)
    return Patch(centre, n, float(s), float(t))


def turned_normal(patch: Patch, delta_deg: float) -> FloatArray:
    """Return the patch's normal turned about the axis (sight x normal) by delta: its view
    slant grows by delta, its tilt stays (for slant + delta in [0, 90))."""
    sight = -patch.centre / np.linalg.norm(patch.centre)
    n = patch.normal
    axis = np.cross(sight, n)
    norm = np.linalg.norm(axis)
    if norm < 1e-12:
        raise PatchError("a frontal patch (slant 0) has no tilt to keep")
    axis /= norm
    a = math.radians(delta_deg)
    out: FloatArray = n * math.cos(a) + np.cross(axis, n) * math.sin(a)  # axis is normal to n
    return out


def comparison_quadric(q: Quadric, delta_deg: float) -> Quadric:
    """Return the plane of a comparison: q's patch turned about its centre by delta."""
    patch = patch_of(q)
    n = turned_normal(patch, delta_deg)
    c = patch.centre
    assert q.clip is not None
    coefficients = {
        "a11": 0.0,
        "a22": 0.0,
        "a33": 0.0,
        "a12": 0.0,
        "a13": 0.0,
        "a23": 0.0,
        "a14": n[0] / 2,
        "a24": n[1] / 2,
        "a34": n[2] / 2,
        "a44": -float(n @ c),
    }
    slabs = {name: (float(q.clip.lo[i]), float(q.clip.hi[i]))
             for i, name in enumerate("xyz") if np.isfinite(q.clip.lo[i]) or
             np.isfinite(q.clip.hi[i])}  # fmt: skip
    return make_general(coefficients, slabs)


def variant_id(scene_id: str, delta_deg: float) -> str:
    """Return the id of a standard's comparison scene: `<standard>.dp1.50` for +1.5 deg,
    `<standard>.dm3.00` for -3 (rows name the standard and the difference instead)."""
    return f"{scene_id}.d{'p' if delta_deg >= 0 else 'm'}{abs(delta_deg):.2f}"


def comparison_scene(scene: Scene, surface: int, delta_deg: float) -> Scene:
    """Return a standard scene with its patch turned by delta (`variant_id`)."""
    surfaces = list(scene.surfaces)
    s = surfaces[surface]
    surfaces[surface] = replace(s, quadric=comparison_quadric(s.quadric, delta_deg))
    return replace(scene, id=variant_id(scene.id, delta_deg), surfaces=tuple(surfaces))
