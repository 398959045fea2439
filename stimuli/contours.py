"""Surfaces that share one occluding contour: the relief family of a quadric seen from the eye.

Seen from the eye E, a quadric Q (4 x 4, eye frame, X^T Q X = 0 for X = (x, 1)) is outlined
where the cone of its tangent lines through E touches it: K = (E^T Q E) Q - (Q E)(Q E)^T. Every
quadric inscribed in that cone has the same outline in the image. Such quadrics come from
projective maps that keep every line of sight: with E at the origin,

    x -> x / (v . x + w),    H = [[I, 0], [v^T, w]],    Q' = H^-T Q H^-1,

moves each point along its own line of sight (x' is a multiple of x), so tangent lines through
E stay tangent and Q' is inscribed in the same cone; v and w are its four parameters, as many
as the family K + mu p p^T has (a plane p up to scale, and mu). Along a line of sight the map
is affine in inverse depth: 1/z' = w / z + (v_1 X + v_2 Y) / z_p + v_3, for image point (X, Y).

Along parallel lines of sight (an orthographic scene) the maps that keep every line of sight
are the affine relief maps z' = s z + a x + b y + c: the depth scaling and shearing ambiguity
of pictorial relief.

`RELIEF` parametrises both by what an observer would call them, about the surface's centre
x0 = (x0, y0, z0), which stays fixed: a depth scale s > 0 (the relief along the line of sight
through x0 stretched by s there) and a shear (theta_x, theta_y) (depth added at tan theta_x px
per px of x to the right and tan theta_y per px of y upwards, at x0). Orthographically this is
exactly a = tan theta_x, b = tan theta_y, c = (1 - s) z0 - a x0 - b y0. In perspective it is the
map whose first-order effect at x0 is the same: w = s, v_1 = -tan theta_x / z0,
v_2 = -tan theta_y / z0, and v_3 = (1 - s - v_1 x0 - v_2 y0) / z0, so that v . x0 + w = 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.geometry import GeometryError, Quadric, make_general

FloatArray = NDArray[np.float64]

#: Surfaces a relative can be made of: bounded and unclipped (a clip's slabs would not stay
#: axis-aligned under the map, and an unbounded surface always reaches the eye's plane).
MATCHABLE = ("sphere", "ellipsoid")


@dataclass(frozen=True)
class Relief:
    """A relief map about a surface's centre: depth scale and shear (degrees, x and y)."""

    depth_scale: float = 1.0
    shear_deg: tuple[float, float] = (0.0, 0.0)

    def matrix(self, centre: FloatArray, camera: Camera) -> FloatArray:
        """Return the 4 x 4 map H of homogeneous eye-frame points (module docstring)."""
        s = float(self.depth_scale)
        if not (math.isfinite(s) and s > 0):
            raise GeometryError(f"depth_scale must be a positive number, not {s}")
        tx, ty = (math.tan(math.radians(float(a))) for a in self.shear_deg)
        x0, y0, z0 = (float(c) for c in centre)
        H = np.eye(4)
        if camera.orthographic:
            H[2, :] = [tx, ty, s, (1.0 - s) * z0 - tx * x0 - ty * y0]
            return H
        if not z0 > 0:
            raise GeometryError("the surface's centre must be in front of the eye")
        v1, v2 = -tx / z0, -ty / z0
        H[3, :] = [v1, v2, (1.0 - s - v1 * x0 - v2 * y0) / z0, s]
        return H


def map_points(H: FloatArray, points: FloatArray) -> FloatArray:
    """Return eye-frame points (..., 3) mapped by H (homogeneous division)."""
    p = np.asarray(points, dtype=np.float64)
    X = np.concatenate([p, np.ones((*p.shape[:-1], 1))], axis=-1) @ H.T
    out: FloatArray = X[..., :3] / X[..., 3:]
    return out


def transformed_form(Q: FloatArray, H: FloatArray) -> FloatArray:
    """Return Q' = H^-T Q H^-1: the quadric whose points are H's images of Q's."""
    Hi = np.linalg.inv(H)
    out: FloatArray = Hi.T @ Q @ Hi
    return 0.5 * (out + out.T)


def _denominator_range(q: Quadric, H: FloatArray) -> tuple[float, float]:
    """Return the least and largest of v . x + w over the ellipsoid q (exact: the extremes of
    a linear function over an ellipsoid are v . x0 -+ |S R^T v|, S its semi-axes)."""
    v, w = H[3, :3], float(H[3, 3])
    semi = 1.0 / np.sqrt(np.diag(q.A) / -q.k)
    centre = float(v @ q.center) + w
    reach = float(np.linalg.norm(semi * (q.rotation.T @ v)))
    return centre - reach, centre + reach


def contour_matched(q: Quadric, camera: Camera, relief: Relief) -> Quadric:
    """Return the relative of q under `relief` that has q's outline, as a classified general
    quadric (eye frame).

    Raises
    ------
    GeometryError
        For a surface that cannot have relatives here (unbounded or clipped), a map that takes
        part of it through the eye's plane (the cone's other nappe, or a point at infinity),
        or a relative that would reach behind the eye's plane (orthographic).
    """
    if q.kind not in MATCHABLE or q.clip is not None or np.any(q.g != 0.0):
        raise GeometryError(
            f"a contour-matched relative needs an unclipped sphere or ellipsoid to start from, "
            f"not a {'clipped ' if q.clip is not None else ''}{q.kind.replace('_', ' ')}"
        )
    if float(q.value(np.zeros(3))) <= 0.0 and not camera.orthographic:
        raise GeometryError("the eye is inside the surface: it has no outline")
    H = relief.matrix(q.center, camera)
    if not camera.orthographic:
        lo, _ = _denominator_range(q, H)
        if not lo > 0:
            raise GeometryError(
                f"depth_scale {relief.depth_scale:g} with shear {list(relief.shear_deg)} takes "
                "part of the surface through the eye's plane (the tangent cone's other nappe): "
                "use a depth scale nearer 1 or less shear"
            )
    Q2 = transformed_form(q.homogeneous, H)
    scale = float(np.max(np.abs(Q2[:3, :3])))
    Q2 = Q2 / scale
    coeffs = {
        "a11": Q2[0, 0], "a22": Q2[1, 1], "a33": Q2[2, 2], "a12": Q2[0, 1], "a13": Q2[0, 2],
        "a23": Q2[1, 2], "a14": Q2[0, 3], "a24": Q2[1, 3], "a34": Q2[2, 3], "a44": Q2[3, 3],
    }  # fmt: skip
    out = make_general({k: float(v) for k, v in coeffs.items()})
    if out.kind not in MATCHABLE:
        raise GeometryError(f"the relative is a {out.kind.replace('_', ' ')}, not an ellipsoid")
    corners = out.extent_lo + np.array(
        [[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float
    ) * (out.extent_hi - out.extent_lo)
    if np.any(out.to_eye(corners)[:, 2] <= 0):
        raise GeometryError(
            "the relative reaches behind the eye's plane: use a smaller depth_scale"
        )
    return out


def outline_conic(q: Quadric, camera: Camera) -> FloatArray:
    """Return the 3 x 3 conic C of q's outline in image coordinates: (px, py, 1) C (px, py, 1)^T
    is 0 on the outline and negative inside it.

    Perspective: the ray d = (px - cx, cy - py, z_p) touches q where d^T (Q44 A - q q^T) d = 0
    (the upper 3 x 3 block of K, with A, q and Q44 the blocks of Q); orthographic: the vertical
    line through (x, y) touches q where the quadratic in z has a double root.
    """
    Q = q.homogeneous / float(np.max(np.abs(q.homogeneous[:3, :3])))
    cx, cy = camera.axis_px
    # image (px, py, 1) -> eye-frame (x, y, 1) on the screen (perspective: d = (x, y, z_p))
    M = np.array([[1.0, 0.0, -cx], [0.0, -1.0, cy], [0.0, 0.0, 1.0]])
    if camera.orthographic:
        # f = A33 z^2 + 2 z (A31 x + A32 y + q3) + rest(x, y): tangent where
        # (A31 x + A32 y + q3)^2 - A33 rest = 0; in (x, y, 1): m m^T - A33 R
        m = np.array([Q[2, 0], Q[2, 1], Q[2, 3]])
        idx = [0, 1, 3]
        R = Q[np.ix_(idx, idx)]
        C = Q[2, 2] * R - np.outer(m, m)
    else:
        A, qv, q44 = Q[:3, :3], Q[:3, 3], Q[3, 3]
        K3 = q44 * A - np.outer(qv, qv)
        D = np.diag([1.0, 1.0, camera.z_p])  # (x, y, 1) -> d = (x, y, z_p)
        C = D @ K3 @ D
    out: FloatArray = M.T @ C @ M
    # sign: negative at the image of the centre (inside the outline)
    centre = (
        camera.project(q.center)
        if not camera.orthographic
        else np.array([cx + q.center[0], cy - q.center[1]])
    )
    h = np.array([centre[0], centre[1], 1.0])
    if float(h @ out @ h) > 0:
        out = -out
    return out


def conic_distance_px(C: FloatArray, px: FloatArray, py: FloatArray) -> FloatArray:
    """Return the first-order distance (px) of image points from the conic: |c| / |grad c|."""
    h = np.stack([px, py, np.ones_like(px)], axis=-1)
    val = np.einsum("...i,ij,...j->...", h, C, h)
    grad = 2.0 * (h @ C.T)[..., :2]
    out: FloatArray = np.abs(val) / np.linalg.norm(grad, axis=-1)
    return out
