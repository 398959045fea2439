"""The NumPy reference kernel: per-pixel ray solve (Eq. 5-6), normals (Eq. 7-8), the G-buffer.

This is the float64 truth that the GLSL kernel is checked against and that the CSV truth
columns come from. The per-pixel functions (`ray_direction`, `ray_origin`,
`quadratic_coefficients`, `solve_quadratic`, `clip_coordinates`, `inside_clip`,
`intersect_surface`, `surface_normal`) are mirrored by the shader with the same names, in the
same order (tests/test_mirror.py), with the same step comments and order of operations. A
float32 mode runs the same algorithm in float32 for error studies.

The robust method (docs/design.md section 4):

1. On the CPU, in float64, each quadric is re-expressed in its local frame about a point x1 near
   it (the centre of its extent box, or the eye when the eye is close to or inside it):
   f(x1 + p) = f1 + 2 h1 . p + p^T A p, with f1 and h1 computed exactly, and scaled by a power
   of two so the largest entry of A is about 1.
2. For a surface away from the eye, each pixel's ray origin is moved next to it: with d0 the ray
   of the pixel centre nearest x1's image and t0 = x1_z / z_p, the origin relative to x1 is
   t0 (d - d0) + (t0 d0 - x1), where d - d0 is an exact pixel offset and the second term a
   float64 constant. The ray is then p(s) = o + s d, t = t0 + s.
3. Where b^2 - ac would cancel (by 4 bits or more) the origin is shifted to the closest point of the
   parabola, s_c = -b/a, before taking the discriminant; otherwise (including a = 0, rays along
   an asymptote) the coefficients are used as they are.
4. Stable roots: q = -(b' + sign(b') sqrt(disc)), u1 = q/a, u2 = c'/q; the near root of the
   original quadratic is recovered as (c / a) / s_far, never by cancellation; one division by a
   serves the shift, the far root and the recovery.

An orthographic camera (parallel rays X(t) = o + t (0, 0, z_p), o on the eye's plane) uses the
same steps with t0 replaced by 1 in step 2: the origin relative to x1 is (px - p0x, p0y - py, 0)
+ (o0 + t0 d - x1), the first term exact for pixel centres; every bounded surface is prepared
about the centre of its extent box, an unbounded one about the eye-frame origin.

The textbook method (a homogeneous eye-frame Q, t = (-b - sqrt(b^2 - ac)) / a) is kept only
for error studies.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.geometry import Quadric, exact_expansion
from quadprobe.stimuli.orientation import slant_tilt_axis, slant_tilt_view
from quadprobe.stimuli.scene import Scene
from quadprobe.stimuli.shading import light_towards, shade

FloatArray = NDArray[np.floating]
#: The arithmetic of a kernel: float32 or float64 (both kernels, every module).
Precision = Literal["fp32", "fp64"]
Method = Literal["robust", "textbook"]
Vec3 = tuple[FloatArray, FloatArray, FloatArray]

DTYPES: dict[str, type[np.floating]] = {"fp64": np.float64, "fp32": np.float32}

#: The eye counts as far from a bounded surface (so the ray origin is moved next to the surface)
#: when its distance from the centre of the surface's extent box exceeds this many half-diagonals.
FAR_FACTOR = 2.0

#: The closest-point shift is taken where a c > SHIFT_ABOVE b^2, i.e. where b^2 - ac would lose
#: 4 bits or more to cancellation (disc < b^2 / 16). Elsewhere the unshifted discriminant is
#: within 16 ulps, relative, and the shift would only cost time.
SHIFT_ABOVE = 15.0 / 16.0

#: Rows per block of the G-buffer: blocks of about 64k pixels keep every temporary array of the
#: kernel in the second-level cache.
BLOCK_PIXELS = 1 << 16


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


# --------------------------------------------------------------------------------------------
# Per-pixel kernel (mirrored by stimuli/shaders/quadric.frag)
# --------------------------------------------------------------------------------------------


def _matvec(M: NDArray[np.floating], v: Vec3) -> Vec3:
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


def _dot(a: Vec3, b: Vec3) -> FloatArray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _local(R: NDArray[np.floating], v: Vec3) -> Vec3:
    """Return v @ R, the local components of an eye-frame vector."""
    return _matvec(R.T, v)


@dataclass(frozen=True)
class KernelConstants:
    """The prepared surface and camera cast to the working precision."""

    dtype: type[np.floating]
    cx: np.floating
    cy: np.floating
    z_p: np.floating
    R: NDArray[np.floating]
    A: NDArray[np.floating]
    h1: NDArray[np.floating]
    f1: np.floating
    t0: np.floating
    p0x: np.floating
    p0y: np.floating
    e: NDArray[np.floating]
    u1: NDArray[np.floating]
    clip_matrix: NDArray[np.floating]
    clip_offset: NDArray[np.floating]
    clip_lo: NDArray[np.floating] | None
    clip_hi: NDArray[np.floating] | None
    orthographic: bool = False
    x1: NDArray[np.floating] | None = None

    @classmethod
    def of(cls, s: PreparedSurface, camera: Camera, precision: Precision) -> KernelConstants:
        """Return the constants of a prepared surface in the given precision."""
        dt = DTYPES[precision]
        cx, cy = camera.axis_px
        clip = s.quadric.clip
        return cls(
            dtype=dt,
            cx=dt(cx),
            cy=dt(cy),
            z_p=dt(camera.z_p),
            R=s.rotation.astype(dt),
            A=s.A.astype(dt),
            h1=s.h1.astype(dt),
            f1=dt(s.f1),
            t0=dt(s.t0),
            p0x=dt(s.pixel0[0]),
            p0y=dt(s.pixel0[1]),
            e=s.e_local.astype(dt),
            u1=s.u1.astype(dt),
            clip_matrix=s.clip_matrix.astype(dt),
            clip_offset=s.clip_offset.astype(dt),
            clip_lo=None if clip is None else clip.lo.astype(dt),
            clip_hi=None if clip is None else clip.hi.astype(dt),
            orthographic=s.orthographic,
            x1=s.x1.astype(dt),
        )


def ray_direction(px: FloatArray, py: FloatArray, k: KernelConstants) -> Vec3:
    """Return the eye-frame ray d through image points (px, py) (Eq. 5); orthographic: the
    optical axis (0, 0, z_p) for every ray."""
    if k.orthographic:
        zero = np.zeros_like(px)
        return (zero, zero, np.full_like(px, k.z_p))
    dx = px - k.cx
    dy = k.cy - py
    return (dx, dy, np.asarray(k.z_p))  # d_z is the same for every ray: a 0-d constant


def ray_origin(px: FloatArray, py: FloatArray, k: KernelConstants) -> Vec3:
    """Return the local ray origin relative to x1: t0 (d - d0) + e, d - d0 an exact offset;
    orthographic: (px - p0x, p0y - py, 0) + e."""
    if k.orthographic:
        # parallel rays: the origin moves with the pixel, by an exact offset
        ox = px - k.p0x
        oy = k.p0y - py
    elif k.t0 == 0:
        # the origin is x1 itself (the eye): constants, broadcast by the arithmetic below
        return (k.e[0], k.e[1], k.e[2])
    else:
        # d - d0 = (px - p0x, p0y - py, 0): exact for pixel centres
        ox = k.t0 * (px - k.p0x)
        oy = k.t0 * (k.p0y - py)
    return (
        ox * k.R[0, 0] + oy * k.R[1, 0] + k.e[0],
        ox * k.R[0, 1] + oy * k.R[1, 1] + k.e[1],
        ox * k.R[0, 2] + oy * k.R[1, 2] + k.e[2],
    )


def quadratic_coefficients(
    o: Vec3, d: Vec3, k: KernelConstants
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return (a, b, c) of f(x1 + o + s d) = a s^2 + 2 b s + c in the local frame (Eq. 6)."""
    Ad = _matvec(k.A, d)
    Ao = _matvec(k.A, o)
    a = _dot(d, Ad)
    # half-gradient at the origin: A o + h1
    go = (Ao[0] + k.h1[0], Ao[1] + k.h1[1], Ao[2] + k.h1[2])
    b = _dot(d, go)
    # f(x1 + o) = f1 + o . (A o + 2 h1)
    c = k.f1 + _dot(o, (go[0] + k.h1[0], go[1] + k.h1[1], go[2] + k.h1[2]))
    return a, b, np.broadcast_to(c, np.shape(a))


def solve_quadratic(
    a: FloatArray, b: FloatArray, c: FloatArray, o: Vec3, d: Vec3, k: KernelConstants
) -> tuple[FloatArray, FloatArray]:
    """Return both roots s (ascending; NaN where there is none) of a s^2 + 2 b s + c = 0.

    Steps 3-4 of the module docstring: closest-point shift where b^2 - ac would cancel, stable
    roots, and the near root recovered from the product of the roots. The shift and the
    recovery run only on the rays that need them (a band near silhouettes).
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # closest-point shift where the discriminant would cancel by 4 bits or more
        shift = np.flatnonzero(a * c > SHIFT_ABOVE * (b * b))
        # one division by a, shared by the shift, the far root and the recovery
        inv_a = 1 / a
        b_s, c_s = b, c
        if shift.size:
            b_s = np.array(b, copy=True)
            c_s = np.array(c, copy=True)
            inv_a_k = inv_a[shift]  # a != 0 here: a c > 15/16 b^2 >= 0
            s_c = -b[shift] * inv_a_k
            o_k, d_k = _take(o, shift), _take(d, shift)
            p = (o_k[0] + s_c * d_k[0], o_k[1] + s_c * d_k[1], o_k[2] + s_c * d_k[2])
            Ap = _matvec(k.A, p)
            gp = (Ap[0] + k.h1[0], Ap[1] + k.h1[1], Ap[2] + k.h1[2])
            b_s[shift] = _dot(d_k, gp)
            c_s[shift] = k.f1 + _dot(p, (gp[0] + k.h1[0], gp[1] + k.h1[1], gp[2] + k.h1[2]))
        disc = b_s * b_s - a * c_s
        root = np.sqrt(np.maximum(disc, 0))
        # stable roots: never divide by a for the finite root
        q = -(b_s + np.copysign(root, b_s))
        s1 = q * inv_a  # +-inf where a = 0: a ray along an asymptote has no far root
        s2 = c_s / q
        zero_q = np.flatnonzero(q == 0)  # b' = disc = 0: a double root at the vertex
        if zero_q.size:
            s2[zero_q] = np.where(a[zero_q] != 0, 0, np.nan)
        if shift.size:
            # back to the unshifted parameter: the root of larger magnitude has no cancellation,
            # the other comes from the product of the roots, s1 s2 = c / a
            t1, t2 = s_c + s1[shift], s_c + s2[shift]
            one_is_far = np.abs(t1) >= np.abs(t2)
            far = np.where(one_is_far, t1, t2)
            near = np.where(far != 0, (c[shift] * inv_a_k) / far, np.where(one_is_far, t2, t1))
            s1[shift], s2[shift] = far, near
        lo = np.fmin(s1, s2)
        hi = np.fmax(s1, s2)
        none = ~(disc >= 0)
        lo[none] = np.nan
        hi[none | np.isinf(hi)] = np.nan
    return lo, hi


def clip_coordinates(o: Vec3, d: Vec3, s: FloatArray, k: KernelConstants) -> Vec3:
    """Return the clip-frame coordinates of the point o + s d (local, about x1)."""
    p = (o[0] + s * d[0], o[1] + s * d[1], o[2] + s * d[2])
    m = _matvec(k.clip_matrix, p)
    return (m[0] + k.clip_offset[0], m[1] + k.clip_offset[1], m[2] + k.clip_offset[2])


def inside_clip(o: Vec3, d: Vec3, s: FloatArray, k: KernelConstants) -> NDArray[np.bool_]:
    if k.clip_lo is None or k.clip_hi is None:
        return np.ones(s.shape, dtype=bool)
    cc = clip_coordinates(o, d, s, k)
    ok = np.ones(s.shape, dtype=bool)
    for i in range(3):
        if np.isfinite(k.clip_lo[i]):
            ok &= cc[i] >= k.clip_lo[i]
        if np.isfinite(k.clip_hi[i]):
            ok &= cc[i] <= k.clip_hi[i]
    return ok


def intersect_surface(px: FloatArray, py: FloatArray, k: KernelConstants) -> SurfaceHits:
    """Return the first unclipped hit in front of the eye; a clipped near root yields the far."""
    d = ray_direction(px, py, k)
    d_local = _local(k.R, d)
    o = ray_origin(px, py, k)
    a, b, c = quadratic_coefficients(o, d_local, k)
    s_lo, s_hi = solve_quadratic(a, b, c, o, d_local, k)
    with np.errstate(invalid="ignore"):
        ok_lo = (s_lo > -k.t0) & inside_clip(o, d_local, s_lo, k)
        ok_hi = (s_hi > -k.t0) & inside_clip(o, d_local, s_hi, k)
    s = np.where(ok_lo, s_lo, np.where(ok_hi, s_hi, np.nan)).astype(k.dtype)
    return SurfaceHits(t=(k.t0 + s).astype(k.dtype), s=s, o=o, d=d_local)


def surface_normal(o: Vec3, d: Vec3, s: FloatArray, k: KernelConstants) -> Vec3:
    """Return the visible-side unit normal (eye frame) at o + s d (Eq. 7-8): n . d < 0.

    NaN where the gradient is exactly zero (a ray through a cone's apex).
    """
    p = (o[0] + s * d[0], o[1] + s * d[1], o[2] + s * d[2])
    Ap = _matvec(k.A, p)
    g_local = (Ap[0] + k.h1[0], Ap[1] + k.h1[1], Ap[2] + k.h1[2])
    # facing test in the local frame, where d is given (rotations keep the dot product)
    sign_local = _dot(g_local, d) > 0
    g = _matvec(k.R, g_local)
    # the gradient vanishes only at a cone's apex: 1/0 = inf there, and 0 * inf gives NaN
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1 / np.sqrt(_dot(g, g))
        sign = np.where(sign_local, -inv, inv)
        return (g[0] * sign, g[1] * sign, g[2] * sign)


def self_shadow(p: Vec3, lv: Vec3, point_light: bool, k: KernelConstants) -> NDArray[np.bool_]:
    """Return whether the ray p + u lv from hits p of surface k (local, about x1) meets the
    surface again before the light (u > 0; below 1 for a point light, lv = P - p): its own
    cast shadow.

    Along the ray f(p + u l) = f(p) + 2 u g . l + u^2 l^T A l with g = A p + h1, and f(p) = 0 at
    a hit, so one root is u = 0 and the other u2 = -2 g . l / (l^T A l): no tolerance decides
    which root is the start. Where l^T A l = 0 (the ray along an asymptote) there is no other.
    """
    Ap = _matvec(k.A, p)
    g = (Ap[0] + k.h1[0], Ap[1] + k.h1[1], Ap[2] + k.h1[2])
    la = _dot(lv, _matvec(k.A, lv))
    with np.errstate(divide="ignore", invalid="ignore"):
        u2 = -2 * _dot(g, lv) / la
        ahead = (u2 > 0) & (u2 < 1) if point_light else u2 > 0
        out: NDArray[np.bool_] = (la != 0) & ahead & inside_clip(p, lv, u2, k)
        return out


def shadow_hits(o: Vec3, lv: Vec3, point_light: bool, k: KernelConstants) -> NDArray[np.bool_]:
    """Return whether rays o + u lv (local to surface k, about its x1; u > 0, and below 1 for
    a point light) meet surface k where it is not clipped away: a cast shadow from another
    surface."""
    a, b, c = quadratic_coefficients(o, lv, k)
    lo, hi = solve_quadratic(a, b, c, o, lv, k)
    with np.errstate(invalid="ignore"):
        if point_light:
            near = (lo > 0) & (lo < 1) & inside_clip(o, lv, lo, k)
            far = (hi > 0) & (hi < 1) & inside_clip(o, lv, hi, k)
        else:
            near = (lo > 0) & inside_clip(o, lv, lo, k)
            far = (hi > 0) & inside_clip(o, lv, hi, k)
    return near | far


@dataclass(frozen=True)
class SurfaceHits:
    """The first visible hit of one surface for a set of rays (NaN t where none)."""

    t: FloatArray
    s: FloatArray
    o: Vec3
    d: Vec3


# --------------------------------------------------------------------------------------------
# Textbook method (error studies only)
# --------------------------------------------------------------------------------------------


def textbook_matrix(q: Quadric) -> NDArray[np.float64]:
    """Return the eye-frame homogeneous Q scaled by the power of two nearest max |A|."""
    Q = q.homogeneous
    scaled: NDArray[np.float64] = Q / 2.0 ** round(
        math.log2(float(np.max(np.abs(Q[:3, :3]))) or 1.0)
    )
    return scaled


def intersect_textbook(
    px: FloatArray, py: FloatArray, q: Quadric, camera: Camera, precision: Precision
) -> tuple[FloatArray, Vec3]:
    """Return (t, eye-frame gradient) by Eq. 6 on the homogeneous Q in the given precision."""
    dt = DTYPES[precision]
    Q = textbook_matrix(q).astype(dt)
    cx, cy = camera.axis_px
    zero = np.zeros_like(px)
    if camera.orthographic:
        d = (zero, zero, np.full_like(px, dt(camera.z_p)))
        o = (px - dt(cx), dt(cy) - py, zero)  # the rays start on the eye plane
    else:
        d = (px - dt(cx), dt(cy) - py, np.full_like(px, dt(camera.z_p)))
        o = (zero, zero, zero)
    Ad = _matvec(Q[:3, :3], d)
    Ao = _matvec(Q[:3, :3], o)
    qv = (Q[0, 3], Q[1, 3], Q[2, 3])
    a = _dot(d, Ad)
    b = _dot(d, (Ao[0] + qv[0], Ao[1] + qv[1], Ao[2] + qv[2]))
    c = _dot(o, (Ao[0] + 2 * qv[0], Ao[1] + 2 * qv[1], Ao[2] + 2 * qv[2])) + Q[3, 3]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        disc = b * b - a * c
        root = np.sqrt(np.where(disc >= 0, disc, np.nan))
        t1 = (-b - root) / a
        t2 = (-b + root) / a
        lo, hi = np.fmin(t1, t2), np.fmax(t1, t2)
        pts_lo = np.stack([o[i] + lo * d[i] for i in range(3)], axis=-1).astype(np.float64)
        pts_hi = np.stack([o[i] + hi * d[i] for i in range(3)], axis=-1).astype(np.float64)
        ok_lo = (lo > 0) & q.inside_clip(np.nan_to_num(pts_lo))
        ok_hi = (hi > 0) & q.inside_clip(np.nan_to_num(pts_hi))
    t = np.where(ok_lo, lo, np.where(ok_hi, hi, np.nan)).astype(dt)
    x = (o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2])
    Ax = _matvec(Q[:3, :3], x)
    g = (Ax[0] + Q[0, 3], Ax[1] + Q[1, 3], Ax[2] + Q[2, 3])
    return t, g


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
        out = _empty((s_hi - s_lo, r_hi - r_lo, *win.shape[2:]), fill, win.dtype.type)  # type: ignore[arg-type]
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


@dataclass(frozen=True)
class RayHits:
    """Nearest hits of a scene for a flat set of rays given by image points (NaN where none)."""

    surface: NDArray[np.int64]
    t: NDArray[np.float64]
    normal: Vec3
    direction: Vec3
    local: Vec3
    luminance: NDArray[np.float64]
    #: where the rays start: the eye (zeros) or, orthographic, the eye's plane
    origin: Vec3 | None = None
    #: whether each hit is in cast shadow (False where none is cast, or no surface is hit)
    shadowed: NDArray[np.bool_] | None = None

    def point(self, m: int) -> NDArray[np.float64]:
        """Return the eye-frame hit point of ray m (float64; NaN where it missed)."""
        d = np.array([float(self.direction[c][m]) for c in range(3)])
        o = np.zeros(3) if self.origin is None else np.array([float(c[m]) for c in self.origin])
        out: NDArray[np.float64] = o + float(self.t[m]) * d
        return out


def _take(v: Vec3, idx: NDArray[np.intp] | NDArray[np.bool_] | slice) -> Vec3:
    """Return the components of v at idx; constant components (an origin at x1) stay constants."""
    return tuple(c[idx] if np.ndim(c) else c for c in v)  # type: ignore[return-value]


class SceneTracer:
    """Casts rays through image points into a scene with the reference kernel."""

    def __init__(
        self,
        scene: Scene,
        camera: Camera,
        *,
        precision: Precision = "fp64",
        method: Method = "robust",
    ) -> None:
        self.scene = scene
        camera = scene.camera_of(camera)
        self.camera = camera
        self.precision: Precision = precision
        self.method: Method = method
        if method == "textbook" and (scene.light.cast_shadows or scene.light.is_point):
            raise ValueError(
                "the textbook method is kept for error studies of a distant light without "
                "shadows; use the robust method for shadows and point lights"
            )
        self.dtype = DTYPES[precision]
        self.prepared = [prepare_surface(s.quadric, camera) for s in scene.surfaces]
        self.constants = [KernelConstants.of(p, camera, precision) for p in self.prepared]

    def _hits(
        self, idx: int, px: FloatArray, py: FloatArray
    ) -> tuple[FloatArray, SurfaceHits | tuple[FloatArray, Vec3]]:
        if self.method == "robust":
            hits = intersect_surface(px, py, self.constants[idx])
            return hits.t, hits
        tb = intersect_textbook(px, py, self.prepared[idx].quadric, self.camera, self.precision)
        return tb[0], tb

    def trace(
        self,
        px: FloatArray,
        py: FloatArray,
        *,
        shading: bool = True,
        rect: tuple[float, float, float, float] | None = None,
    ) -> RayHits:
        """Return the nearest hits of rays through image points (px, py), and their luminance.

        Geometry is computed for every surface whose screen bounds contain the ray; normals,
        local coordinates and shading only for the surface that is nearest. `rect` (x_lo, x_hi,
        y_lo, y_hi), when given, bounds the points and spares the per-ray bounds test.
        """
        dt = self.dtype
        px = np.asarray(px, dtype=dt)
        py = np.asarray(py, dtype=dt)
        n = px.shape[0]
        best_t = np.empty(n, dtype=dt)
        best_t.fill(np.inf)
        best = np.empty(n, dtype=np.int64)
        best.fill(-1)
        per_surface: list[
            tuple[int, NDArray[np.intp] | slice, SurfaceHits | tuple[FloatArray, Vec3]]
        ] = []
        for idx, prep in enumerate(self.prepared):
            i_lo, i_hi, j_lo, j_hi = prep.bounds
            sel: NDArray[np.intp] | slice
            if (
                rect is not None
                and rect[0] >= i_lo
                and rect[1] < i_hi
                and rect[2] >= j_lo
                and rect[3] < j_hi
            ):
                sel = slice(None)
            elif rect is not None and (
                rect[1] < i_lo or rect[0] >= i_hi or rect[3] < j_lo or rect[2] >= j_hi
            ):
                continue
            else:
                inside = (px >= i_lo) & (px < i_hi) & (py >= j_lo) & (py < j_hi)
                if inside.all():
                    sel = slice(None)
                else:
                    sel = np.flatnonzero(inside)
                    if sel.size == 0:
                        continue
            t, hits = self._hits(idx, px[sel], py[sel])
            with np.errstate(invalid="ignore"):
                nearer = t < best_t[sel]
            if isinstance(sel, slice):
                best_t[nearer] = t[nearer]
                best[nearer] = idx
            else:
                best_t[sel[nearer]] = t[nearer]
                best[sel[nearer]] = idx
            per_surface.append((idx, sel, hits))

        cx, cy = self.camera.axis_px
        origin: Vec3 | None = None
        if self.camera.orthographic:
            zero = np.zeros(n, dtype=dt)
            direction = (zero, zero, np.broadcast_to(dt(self.camera.z_p), (n,)))
            origin = (px - dt(cx), dt(cy) - py, zero)
        else:
            direction = (px - dt(cx), dt(cy) - py, np.broadcast_to(dt(self.camera.z_p), (n,)))
        normal = tuple(_empty((n,), np.nan, dt) for _ in range(3))
        local = tuple(_empty((n,), np.nan, dt) for _ in range(3))
        lum = np.empty(n, dtype=np.float64)
        lum.fill(self.scene.background_luminance)
        light = self.scene.light
        shadowed = np.zeros(n, dtype=bool)
        for idx, sel, hits in per_surface:
            won = best[sel] == idx
            if not won.any():
                continue
            won_local: NDArray[np.bool_] | slice
            if won.all():
                won_local, rows = slice(None), sel
            else:
                won_local = won
                rows = np.flatnonzero(won) if isinstance(sel, slice) else sel[won]
            if isinstance(hits, SurfaceHits):
                k = self.constants[idx]
                o = _take(hits.o, won_local)
                d = _take(hits.d, won_local)
                s = hits.s[won_local]
                nv = surface_normal(o, d, s, k)
                lp = tuple(o[i] + s * d[i] + k.u1[i] for i in range(3))
            else:
                g = _take(hits[1], won_local)
                dd = _take(direction, rows)
                with np.errstate(divide="ignore", invalid="ignore"):
                    inv = 1 / np.sqrt(_dot(g, g))
                inv = np.where(_dot(g, dd) > 0, -inv, inv)
                with np.errstate(invalid="ignore"):
                    nv = (g[0] * inv, g[1] * inv, g[2] * inv)
                q = self.prepared[idx].quadric
                tt = best_t[rows].astype(np.float64)
                pts = np.stack([tt * dd[i] for i in range(3)], axis=-1)
                if origin is not None:
                    pts = pts + np.stack(_take(origin, rows), axis=-1)
                loc = q.to_local(pts).astype(dt)
                lp = (loc[:, 0], loc[:, 1], loc[:, 2])
            for i in range(3):
                normal[i][rows] = nv[i]
                local[i][rows] = lp[i]
            towards: FloatArray | None = None
            direct: FloatArray | None = None
            if light.is_point or light.cast_shadows:
                dd = _take(direction, rows)
                tt = best_t[rows]
                x_eye = np.stack([tt * dd[i] for i in range(3)], axis=-1)
                if origin is not None:
                    x_eye = x_eye + np.stack(_take(origin, rows), axis=-1)
                towards, direct = light_towards(light, x_eye)
                if light.cast_shadows and isinstance(hits, SurfaceHits):
                    sh = self._in_shadow(idx, hits, won_local, x_eye, towards)
                    shadowed[rows] = sh
                    direct = direct * ~sh
            if shading:
                surf = self.scene.surfaces[idx]
                view = -np.stack(_take(direction, rows), axis=-1)
                lum[rows] = shade(
                    np.stack(nv, axis=-1),
                    view.astype(np.float64),
                    np.stack(lp, axis=-1),
                    light,
                    surf.material,
                    surf.texture,
                    towards=towards,
                    direct=direct,
                )
        with np.errstate(invalid="ignore"):
            t_out = np.where(best >= 0, best_t, np.nan).astype(np.float64)
        return RayHits(
            surface=best,
            t=t_out,
            normal=(normal[0], normal[1], normal[2]),
            direction=direction,
            local=(local[0], local[1], local[2]),
            luminance=lum,
            origin=origin,
            shadowed=shadowed,
        )

    def _in_shadow(
        self,
        idx: int,
        hits: SurfaceHits,
        won: NDArray[np.bool_] | slice,
        x_eye: FloatArray,
        towards: FloatArray,
    ) -> NDArray[np.bool_]:
        """Return whether the hits of surface idx that won (eye frame x_eye, light vectors
        `towards`) are in cast shadow: of their own surface (the other root of their shadow
        ray, `self_shadow`) or of any other surface of the scene, on screen or not."""
        k = self.constants[idx]
        point = self.scene.light.is_point
        o, d, s = _take(hits.o, won), _take(hits.d, won), hits.s[won]
        p = (o[0] + s * d[0], o[1] + s * d[1], o[2] + s * d[2])
        lv = (towards[:, 0], towards[:, 1], towards[:, 2])
        out = self_shadow(p, _local(k.R, lv), point, k)
        for j, kj in enumerate(self.constants):
            if j == idx:
                continue
            assert kj.x1 is not None
            rel = (x_eye[:, 0] - kj.x1[0], x_eye[:, 1] - kj.x1[1], x_eye[:, 2] - kj.x1[2])
            out |= shadow_hits(_local(kj.R, rel), _local(kj.R, lv), point, kj)
        return out


def union_bounds(rects: list[tuple[int, int, int, int]]) -> tuple[int, int, int, int]:
    """Return the smallest rectangle holding every non-empty one of `rects` (pixel bounds)."""
    live = [r for r in rects if r[0] < r[1] and r[2] < r[3]]
    if not live:
        return (0, 0, 0, 0)
    return (
        min(r[0] for r in live),
        max(r[1] for r in live),
        min(r[2] for r in live),
        max(r[3] for r in live),
    )


def _empty(
    shape: tuple[int, ...], fill: float, dtype: type[np.generic] = np.float64
) -> NDArray[Any]:
    # np.empty + fill is several times faster than np.full for NaN on large arrays
    out = np.empty(shape, dtype=dtype)
    out.fill(fill)
    return out


def render_gbuffer(
    scene: Scene,
    camera: Camera,
    *,
    precision: Precision = "fp64",
    method: Method = "robust",
    workers: int | None = None,
) -> GBuffer:
    """Return the G-buffer of a scene: the nearest visible hit of each pixel centre's ray.

    Only pixels inside the screen bounds of some surface are traced; the rest are misses.
    With ``antialias: n`` the luminance averages n x n rays per pixel; the geometry is that of
    the pixel centre. Blocks of rows are traced on `workers` threads (default: one per CPU);
    NumPy releases the interpreter lock inside its array operations.
    """
    start = time.perf_counter()
    tracer = SceneTracer(scene, camera, precision=precision, method=method)
    window = union_bounds([p.bounds for p in tracer.prepared])
    i_lo, i_hi, j_lo, j_hi = window
    h, w = j_hi - j_lo, i_hi - i_lo
    hit = np.zeros((h, w), dtype=bool)
    surface = np.empty((h, w), dtype=np.int64)
    t = np.empty((h, w))
    point = np.empty((h, w, 3))
    normal = np.empty((h, w, 3))
    angles = np.empty((4, h, w))
    lum = np.empty((h, w))
    shadowed = np.zeros((h, w), dtype=bool) if scene.light.cast_shadows else None
    n_aa = scene.antialias
    offsets = (np.arange(n_aa) + 0.5) / n_aa
    rows_per_block = max(1, BLOCK_PIXELS // max(1, w))

    def block(j0: int) -> None:
        j1 = min(j_hi, j0 + rows_per_block)
        bh = j1 - j0
        ii = np.tile(np.arange(i_lo, i_hi, dtype=np.float64), bh)
        jj = np.repeat(np.arange(j0, j1, dtype=np.float64), w)
        rect = (i_lo + 0.5, i_hi - 0.5, j0 + 0.5, j1 - 0.5)
        hits = tracer.trace(ii + 0.5, jj + 0.5, rect=rect)
        r = slice(j0 - j_lo, j1 - j_lo)
        hit[r] = (hits.surface >= 0).reshape(bh, w)
        surface[r] = hits.surface.reshape(bh, w)
        if shadowed is not None and hits.shadowed is not None:
            shadowed[r] = hits.shadowed.reshape(bh, w)
        t[r] = hits.t.reshape(bh, w)
        nrm = np.stack(hits.normal, axis=-1).astype(np.float64, copy=False)
        dirs = np.stack(hits.direction, axis=-1).astype(np.float64, copy=False)
        normal[r] = nrm.reshape(bh, w, 3)
        pts = hits.t[:, None] * dirs
        if hits.origin is not None:
            pts = pts + np.stack(hits.origin, axis=-1).astype(np.float64, copy=False)
        point[r] = pts.reshape(bh, w, 3)
        sv, tv = slant_tilt_view(nrm, dirs)
        sa, ta = slant_tilt_axis(nrm)
        for a_i, arr in enumerate((sv, tv, sa, ta)):
            angles[a_i, r] = arr.reshape(bh, w)
        if n_aa == 1:
            lum[r] = hits.luminance.reshape(bh, w)
        else:
            acc = np.zeros(ii.shape[0])
            for oy in offsets:
                for ox in offsets:
                    sub_rect = (i_lo + ox, i_hi - 1 + ox, j0 + oy, j1 - 1 + oy)
                    acc += tracer.trace(ii + ox, jj + oy, rect=sub_rect).luminance
            lum[r] = (acc / n_aa**2).reshape(bh, w)

    starts = list(range(j_lo, j_hi, rows_per_block))
    n_workers = workers if workers is not None else (os.cpu_count() or 1)
    if n_workers > 1 and len(starts) > 1:
        from concurrent.futures import ThreadPoolExecutor  # imported only where it is used

        with ThreadPoolExecutor(max_workers=n_workers) as pool:
            list(pool.map(block, starts))
    else:
        for j0 in starts:
            block(j0)
    elapsed = (time.perf_counter() - start) * 1000.0
    return GBuffer(
        width=camera.width,
        height=camera.height,
        window=window,
        hit=hit,
        surface=surface,
        t=t,
        normal=normal,
        luminance=lum,
        background_luminance=scene.background_luminance,
        render_ms=elapsed,
        derive=ViewGeometry(point, angles[0], angles[1], angles[2], angles[3]),
        shadowed=shadowed,
    )
