"""Preparing a quadric for the per-pixel kernels, on the CPU in float64, once per surface.

Step 1 of the robust method (`quadprobe.stimuli.reference`, docs/design.md section 4): each
quadric is re-expressed in its local frame about a point x1 near it (the centre of its extent
box, or the eye when the eye is close to or inside it), f(x1 + p) = f1 + 2 h1 . p + p^T A p with
f1 and h1 computed exactly, and scaled by a power of two so that the largest entry of A is
about 1; and the screen rectangle the surface can cover is found, so that only it is traced.
The kernels' shared types (`Precision`, `Vec3`) are here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.geometry import Quadric, exact_expansion

FloatArray = NDArray[np.floating]
#: The arithmetic of a kernel: float32 or float64 (both kernels, every module).
Precision = Literal["fp32", "fp64"]
Method = Literal["robust", "textbook"]
Vec3 = tuple[FloatArray, FloatArray, FloatArray]

DTYPES: dict[str, type[np.floating]] = {"fp64": np.float64, "fp32": np.float32}

#: The eye counts as far from a bounded surface (so the ray origin is moved next to the surface)
#: when its distance from the centre of the surface's extent box exceeds this many half-diagonals.
FAR_FACTOR = 2.0


# --------------------------------------------------------------------------------------------
# CPU preparation (float64, once per surface)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PreparedSurface:
    """What the CPU computes per surface, in float64, for the per-pixel kernel.

    Attributes
    ----------
    mode
        ``"centre"`` (ray origins moved next to the surface) or ``"eye"`` (origin at the eye;
        orthographic: on the eye's plane, at the pixel's own point).
    rotation
        Columns: the local axes in the eye frame; a local vector is ``v @ rotation``.
    A, h1, f1
        The local equation about x1, divided by `scale`: f(x1 + p) / scale.
    t0, pixel0, e_local
        The ray origin: t = t0 + s, origin relative to x1 = t0 (d - d0) + e with d0 the ray
        through image point `pixel0` (orthographic: (d - d0) replaced by the pixel offset
        (px - p0x, p0y - py, 0)); `e_local` is e in local coordinates.
    orthographic
        Whether the camera's rays are parallel.
    x1
        The point the surface is expanded about, in the eye frame (a shadow ray's origin on
        another surface is taken relative to it).
    u1
        x1 in local coordinates about the quadric's centre (for texture and local clipping).
    clip_matrix, clip_offset
        Clip-frame coordinates of the hit: clip_matrix @ p + clip_offset (p local, about x1).
    bounds
        Pixel rectangle (i_lo, i_hi, j_lo, j_hi), half-open, that the surface can cover.
    """

    quadric: Quadric
    mode: Literal["centre", "eye"]
    rotation: NDArray[np.float64]
    A: NDArray[np.float64]
    h1: NDArray[np.float64]
    f1: float
    scale: float
    t0: float
    pixel0: tuple[float, float]
    e_local: NDArray[np.float64]
    u1: NDArray[np.float64]
    clip_matrix: NDArray[np.float64]
    clip_offset: NDArray[np.float64]
    bounds: tuple[int, int, int, int]
    orthographic: bool = False
    x1: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))


_UNIT_CUBE = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)


def _extent_corners(q: Quadric) -> NDArray[np.float64]:
    """Return the eight corners of the surface's extent box, in the eye frame."""
    return q.to_eye(q.extent_lo + _UNIT_CUBE * (q.extent_hi - q.extent_lo))


def screen_bounds(q: Quadric, camera: Camera) -> tuple[int, int, int, int]:
    """Return the half-open pixel rectangle (i_lo, i_hi, j_lo, j_hi) the surface can cover.

    An ellipsoid seen from outside has exact bounds (`_ellipsoid_image_bounds`). Otherwise the
    projected corners of the surface's extent box (and, for an eye-frame clip, of the clip box)
    bound its image, as long as every corner lies in front of the eye; failing that, or for an
    unbounded surface, the whole screen.
    """
    full = (0, camera.width, 0, camera.height)
    boxes: list[NDArray[np.float64]] = []
    if q.is_bounded():
        boxes.append(_extent_corners(q))
    if q.clip is not None and q.clip.frame == "eye":
        lo, hi = q.clip.lo, q.clip.hi
        if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
            boxes.append(lo + _UNIT_CUBE * (hi - lo))
    rect = [0.0, float(camera.width), 0.0, float(camera.height)]
    found = False
    exact = _ellipsoid_image_bounds(q, camera)
    if exact is not None:
        rect, found = exact, True
    for pts in boxes:
        if np.any(pts[:, 2] <= 0):
            continue
        xy = camera.project(pts)
        rect = [
            max(rect[0], float(xy[:, 0].min())),
            min(rect[1], float(xy[:, 0].max())),
            max(rect[2], float(xy[:, 1].min())),
            min(rect[3], float(xy[:, 1].max())),
        ]
        found = True
    if not found:
        return full
    # one pixel of margin: a pixel is drawn when its centre (or a supersample) is inside
    i_lo = max(0, math.floor(rect[0]) - 1)
    i_hi = min(camera.width, math.ceil(rect[1]) + 1)
    j_lo = max(0, math.floor(rect[2]) - 1)
    j_hi = min(camera.height, math.ceil(rect[3]) + 1)
    if i_lo >= i_hi or j_lo >= j_hi:
        return (0, 0, 0, 0)
    return (i_lo, i_hi, j_lo, j_hi)


def _ellipsoid_image_bounds(q: Quadric, camera: Camera) -> list[float] | None:
    """Return the exact image rectangle [x_lo, x_hi, y_lo, y_hi] of an ellipsoid seen from outside.

    A plane through the eye with normal n touches the ellipsoid (x - x0)^T A (x - x0) + k = 0
    where n^T M n = 0 with M = x0 x0^T + k A^-1. The planes of image columns x = X have normals
    (z_p, 0, -(X - cx)) and those of rows y = Y have (0, z_p, -(cy - Y)): each gives a quadratic
    whose two roots are the ellipsoid's left and right (top and bottom) image bounds.
    """
    if q.kind not in ("sphere", "ellipsoid") or q.clip is not None or np.any(q.g != 0.0):
        return None
    if camera.orthographic:
        return None  # the extent box's projection bounds the image exactly enough
    if float(q.value(np.zeros(3))) <= 0.0:
        return None  # the eye is on or inside the surface
    if np.any(_extent_corners(q)[:, 2] <= 0):
        return None  # part of it is behind the eye: its image is unbounded
    A_inv = q.rotation @ np.linalg.inv(q.A) @ q.rotation.T
    M = np.outer(q.center, q.center) + q.k * A_inv
    zp = camera.z_p
    cx, cy = camera.axis_px
    out = []
    for axis in (0, 1):
        m11, m13, m33 = M[axis, axis], M[axis, 2], M[2, 2]
        disc = m13 * m13 - m11 * m33
        if m33 <= 0.0 or disc < 0.0:
            return None
        roots = sorted(zp * (m13 + sgn * math.sqrt(disc)) / m33 for sgn in (-1.0, 1.0))
        if axis == 0:
            out += [cx + roots[0], cx + roots[1]]
        else:
            out += [cy - roots[1], cy - roots[0]]
    return out


def prepare_surface(q: Quadric, camera: Camera) -> PreparedSurface:
    """Return the per-surface uniforms of the kernel (step 1 of the module docstring)."""
    mode: Literal["centre", "eye"] = "eye"
    u1 = q.to_local(np.zeros(3))  # the eye, in local coordinates
    x1 = np.zeros(3)
    ortho = camera.orthographic
    if q.is_bounded():
        mid = 0.5 * (q.extent_lo + q.extent_hi)
        half_diag = float(np.linalg.norm(0.5 * (q.extent_hi - q.extent_lo)))
        centre = q.to_eye(mid)
        # parallel rays pass every point of the box at the same spacing: always worth it
        if ortho or (centre[2] > 0 and float(np.linalg.norm(centre)) > FAR_FACTOR * half_diag):
            mode, u1, x1 = "centre", mid, centre
    h1, f1 = exact_expansion(q.A, q.g, q.k, u1)
    # power-of-two scale: exact, so the float64 results do not depend on it
    amax = float(np.max(np.abs(q.A)))
    ref = amax if amax > 0 else float(np.max(np.abs(h1)))
    scale = 2.0 ** round(math.log2(ref)) if ref > 0 else 1.0
    R = q.rotation
    cx, cy = camera.axis_px
    if mode == "centre":
        t0 = float(x1[2] / camera.z_p)
        # orthographic: the image of x1 is defined at any depth
        img = (cx + x1[0], cy - x1[1]) if ortho else camera.project(x1)
        pixel0 = (math.floor(float(img[0])) + 0.5, math.floor(float(img[1])) + 0.5)
        e = camera.point_on_ray(np.array(pixel0), np.array(t0)) - x1
    elif ortho:
        # about the eye-frame origin: each ray's own origin (px - cx, cy - py, 0)
        t0, pixel0, e = 0.0, (cx, cy), np.zeros(3)
    else:
        t0, pixel0, e = 0.0, (0.5, 0.5), np.zeros(3)
    if q.clip is not None and q.clip.frame == "eye":
        clip_matrix, clip_offset = R.copy(), x1.copy()
    else:
        clip_matrix, clip_offset = np.eye(3), np.array(u1, dtype=np.float64)
    return PreparedSurface(
        quadric=q,
        mode=mode,
        rotation=R,
        A=q.A / scale,
        h1=h1 / scale,
        f1=f1 / scale,
        scale=scale,
        t0=t0,
        pixel0=pixel0,
        e_local=e @ R,
        u1=np.array(u1, dtype=np.float64),
        clip_matrix=clip_matrix,
        clip_offset=clip_offset,
        bounds=screen_bounds(q, camera),
        orthographic=ortho,
        x1=np.array(x1, dtype=np.float64),
    )


# Vector helpers the kernel and the tracer share (tuples of component arrays)


def matvec(M: NDArray[np.floating], v: Vec3) -> Vec3:
    """Return M v for a 3x3 matrix of scalars.

    Entries that are exactly 0 or 1 cost no operation: skipping them changes no rounding, and it
    removes most of the work for unrotated surfaces (the GLSL kernel specialises the same way).
    """
    out = []
    for i in range(3):
        acc: FloatArray | None = None
        for j in range(3):
            m = M[i, j]
            if m == 0:
                continue
            term = v[j] if m == 1 else m * v[j]
            acc = term if acc is None else acc + term
        out.append(acc if acc is not None else np.zeros_like(v[0]))
    return (out[0], out[1], out[2])


def vdot(a: Vec3, b: Vec3) -> FloatArray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def local_components(R: NDArray[np.floating], v: Vec3) -> Vec3:
    """Return v @ R, the local components of an eye-frame vector."""
    return matvec(R.T, v)


def take(v: Vec3, idx: NDArray[np.intp] | NDArray[np.bool_] | slice) -> Vec3:
    """Return the components of v at idx; constant components (an origin at x1) stay constants."""
    return tuple(c[idx] if np.ndim(c) else c for c in v)  # type: ignore[return-value]
