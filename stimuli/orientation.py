"""Surface orientation: visible-side normals, slant and tilt in both conventions.

Conventions: docs/design.md section 3.

*view* convention (names without suffix): slant is the angle between the normal n and the
direction e = -x/|x| towards the eye, in [0, 90]; tilt is the screen direction in which the
normal's tip moves away from the point's image, degrees counter-clockwise from screen-right.

*axis* convention (suffix ``_axis``): slant from the optical axis, atan2(hypot(n_x, n_y), -n_z);
tilt atan2(n_y, n_x). The unit normal is n = (sin s cos t, sin s sin t, -cos s): Mingolla &
Todd's footnote 2 with z pointing at the eye.

Slant always comes from atan2 (acos loses all precision near 0); tilt is NaN where the slant is
below `TILT_UNDEFINED_BELOW_DEG`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Below this slant the tilt is undefined and reported as NaN (docs/design.md section 3).
TILT_UNDEFINED_BELOW_DEG = 1e-9


def visible_normal(gradient: ArrayLike, point: ArrayLike) -> FloatArray:
    """Return the unit normal (..., 3) along the gradient, signed so that n . (0 - x) > 0.

    The sign test uses the point x only through its direction, so the ray direction d of a hit
    x = t d (t > 0) may be passed instead of x.
    """
    g = np.asarray(gradient, dtype=np.float64)
    x = np.asarray(point, dtype=np.float64)
    norm = np.linalg.norm(g, axis=-1, keepdims=True)
    n = g / norm
    facing = np.sum(n * x, axis=-1, keepdims=True)
    out: FloatArray = np.where(facing > 0, -n, n)
    return out


def _tilt_deg(y: FloatArray, x: FloatArray, slant_deg: FloatArray) -> FloatArray:
    shape = np.shape(slant_deg)
    tilt = np.atleast_1d(np.degrees(np.arctan2(y, x)))
    tilt[tilt < 0] += 360.0
    tilt[tilt >= 360.0] = 0.0  # tiny negative angles round up to 360
    tilt[np.atleast_1d(slant_deg) < TILT_UNDEFINED_BELOW_DEG] = np.nan
    return tilt.reshape(shape)


def slant_tilt_axis(normal: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Return (slant, tilt) in degrees in the axis convention for unit normals (..., 3)."""
    n = np.asarray(normal, dtype=np.float64)
    nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
    slant = np.degrees(np.arctan2(np.sqrt(nx * nx + ny * ny), -nz))
    return slant, _tilt_deg(ny, nx, slant)


def slant_tilt_view(normal: ArrayLike, point: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Return (slant, tilt) in degrees in the view convention for normals at points (..., 3).

    Slant = atan2(|n x e|, n . e) with e = -x/|x|; tilt = atan2(n_y z - y n_z, n_x z - x n_z),
    the direction of the normal tip's image motion (x may be any positive multiple of the
    point, such as its ray direction).
    """
    n = np.asarray(normal, dtype=np.float64)
    x = np.asarray(point, dtype=np.float64)
    nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
    px, py, pz = x[..., 0], x[..., 1], x[..., 2]
    # n x (-x), and n . (-x): the common factor 1/|x| does not change the angle
    cx = pz * ny - py * nz
    cy = px * nz - pz * nx
    cz = py * nx - px * ny
    slant = np.degrees(
        np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), -(nx * px + ny * py + nz * pz))
    )
    ty = ny * pz - py * nz
    tx = nx * pz - px * nz
    return slant, _tilt_deg(ty, tx, slant)


def angle_between_deg(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Return the angles between unit vectors (..., 3) in degrees.

    atan2(|a x b|, a . b) rather than acos(a . b): exact for tiny angles, where acos loses half
    the digits.
    """
    a_ = np.asarray(a, dtype=np.float64)
    b_ = np.asarray(b, dtype=np.float64)
    cross = np.linalg.norm(np.cross(a_, b_), axis=-1)
    out: FloatArray = np.degrees(np.arctan2(cross, np.sum(a_ * b_, axis=-1)))
    return out


def normal_from_slant_tilt_axis(slant_deg: ArrayLike, tilt_deg: ArrayLike) -> FloatArray:
    """Return the unit normal (..., 3) with the given axis-convention slant and tilt (degrees).

    n = (sin s cos t, sin s sin t, -cos s); a NaN tilt is allowed where the slant is 0.
    """
    s = np.radians(np.asarray(slant_deg, dtype=np.float64))
    t = np.radians(np.nan_to_num(np.asarray(tilt_deg, dtype=np.float64), nan=0.0))
    return np.stack(
        np.broadcast_arrays(np.sin(s) * np.cos(t), np.sin(s) * np.sin(t), -np.cos(s)), axis=-1
    )


def normal_from_slant_tilt_view(
    slant_deg: ArrayLike, tilt_deg: ArrayLike, point: ArrayLike
) -> FloatArray:
    """Return the unit normal (..., 3) with the given view-convention slant and tilt at points.

    The inverse of `slant_tilt_view`: in the frame with e = -x/|x| as its third axis, and its
    first two axes chosen so that image tilt is preserved, n = cos s e + sin s (cos t' a + sin
    t' b) where t' is found so that the image direction of the tip's motion is the tilt.
    """
    x = np.asarray(point, dtype=np.float64)
    s = np.radians(np.asarray(slant_deg, dtype=np.float64))
    t = np.radians(np.nan_to_num(np.asarray(tilt_deg, dtype=np.float64), nan=0.0))
    e = -x / np.linalg.norm(x, axis=-1, keepdims=True)
    # A tip displacement m (perpendicular to e) moves the image in the direction of
    # (m_x z - x m_z, m_y z - y m_z); solve for the m perpendicular to e whose image direction
    # is (cos t, sin t): m = M^-1 [cos t, sin t] on the plane basis below.
    ex, ey, ez = e[..., 0], e[..., 1], e[..., 2]
    # basis of the plane perpendicular to e: a = normalise((1,0,0) - ex e), b = e x a
    a = np.stack([1 - ex * ex, -ex * ey, -ex * ez], axis=-1)
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    b = np.cross(e, a)

    def image_dir(m: FloatArray) -> tuple[FloatArray, FloatArray]:
        return (
            m[..., 0] * x[..., 2] - x[..., 0] * m[..., 2],
            m[..., 1] * x[..., 2] - x[..., 1] * m[..., 2],
        )

    ax, ay = image_dir(a)
    bx, by = image_dir(b)
    ct, st = np.cos(t), np.sin(t)
    det = ax * by - ay * bx
    alpha = (ct * by - st * bx) / det
    beta = (ax * st - ay * ct) / det
    m = alpha[..., None] * a + beta[..., None] * b
    m /= np.linalg.norm(m, axis=-1, keepdims=True)
    out: FloatArray = np.cos(s)[..., None] * e + np.sin(s)[..., None] * m
    return out
