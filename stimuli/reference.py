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
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.geometry import Quadric
from quadprobe.stimuli.prepare import (
    DTYPES,
    FloatArray,
    Precision,
    PreparedSurface,
    Vec3,
    local_components,
    matvec,
    take,
    vdot,
)

#: The closest-point shift is taken where a c > SHIFT_ABOVE b^2, i.e. where b^2 - ac would lose
#: 4 bits or more to cancellation (disc < b^2 / 16). Elsewhere the unshifted discriminant is
#: within 16 ulps, relative, and the shift would only cost time.
SHIFT_ABOVE = 15.0 / 16.0


# --------------------------------------------------------------------------------------------
# Per-pixel kernel (mirrored by stimuli/shaders/quadric.frag)
# --------------------------------------------------------------------------------------------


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
    Ad = matvec(k.A, d)
    Ao = matvec(k.A, o)
    a = vdot(d, Ad)
    # half-gradient at the origin: A o + h1
    go = (Ao[0] + k.h1[0], Ao[1] + k.h1[1], Ao[2] + k.h1[2])
    b = vdot(d, go)
    # f(x1 + o) = f1 + o . (A o + 2 h1)
    c = k.f1 + vdot(o, (go[0] + k.h1[0], go[1] + k.h1[1], go[2] + k.h1[2]))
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
            o_k, d_k = take(o, shift), take(d, shift)
            p = (o_k[0] + s_c * d_k[0], o_k[1] + s_c * d_k[1], o_k[2] + s_c * d_k[2])
            Ap = matvec(k.A, p)
            gp = (Ap[0] + k.h1[0], Ap[1] + k.h1[1], Ap[2] + k.h1[2])
            b_s[shift] = vdot(d_k, gp)
            c_s[shift] = k.f1 + vdot(p, (gp[0] + k.h1[0], gp[1] + k.h1[1], gp[2] + k.h1[2]))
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
    m = matvec(k.clip_matrix, p)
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
    d_local = local_components(k.R, d)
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
    Ap = matvec(k.A, p)
    g_local = (Ap[0] + k.h1[0], Ap[1] + k.h1[1], Ap[2] + k.h1[2])
    # facing test in the local frame, where d is given (rotations keep the dot product)
    sign_local = vdot(g_local, d) > 0
    g = matvec(k.R, g_local)
    # the gradient vanishes only at a cone's apex: 1/0 = inf there, and 0 * inf gives NaN
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1 / np.sqrt(vdot(g, g))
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
    Ap = matvec(k.A, p)
    g = (Ap[0] + k.h1[0], Ap[1] + k.h1[1], Ap[2] + k.h1[2])
    la = vdot(lv, matvec(k.A, lv))
    with np.errstate(divide="ignore", invalid="ignore"):
        u2 = -2 * vdot(g, lv) / la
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
    Ad = matvec(Q[:3, :3], d)
    Ao = matvec(Q[:3, :3], o)
    qv = (Q[0, 3], Q[1, 3], Q[2, 3])
    a = vdot(d, Ad)
    b = vdot(d, (Ao[0] + qv[0], Ao[1] + qv[1], Ao[2] + qv[2]))
    c = vdot(o, (Ao[0] + 2 * qv[0], Ao[1] + 2 * qv[1], Ao[2] + 2 * qv[2])) + Q[3, 3]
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
    Ax = matvec(Q[:3, :3], x)
    g = (Ax[0] + Q[0, 3], Ax[1] + Q[1, 3], Ax[2] + Q[2, 3])
    return t, g
