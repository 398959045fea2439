"""Quadric surfaces built from lengths, rotations and translations (Mingolla & Todd, Eq. 1-4).

Every surface is kept in its principal (local) frame: a centre x0 in the eye frame, a rotation
whose columns are the local axes (u, v, w), and the local equation

    f(u) = u^T A u + 2 g . u + k = 0,      u = R^T (x - x0),

with A diagonal for the named types. The homogeneous 4x4 Q of Eq. 1 (in the eye frame) follows
from it; it is never what the kernel evaluates, because a translated Q loses the geometry to
rounding (docs/design.md section 4). A `general` quadric, given by the coefficients of Eq. 1, is
classified and reduced to the same form.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Eigenvalues of A below this fraction of the largest are treated as zero when a general quadric
#: is classified. Coefficients given to 16 digits and rotated in float64 leave eigenvalues of
#: order 1e-16 * max where the exact value is 0; 1e-10 keeps a margin of a million over that
#: while still telling a genuinely thin ellipsoid (axis ratio up to 1e5) from a cylinder.
RANK_TOLERANCE = 1e-10

#: A general ellipsoid whose eigenvalues agree to this relative tolerance is reported as a sphere
#: (a sphere's coefficients, given to 16 digits, agree to about 1e-16).
SPHERE_TOLERANCE = 1e-12

SURFACE_TYPES = (
    "sphere",
    "ellipsoid",
    "hyperboloid_one_sheet",
    "hyperboloid_two_sheets",
    "elliptic_cone",
    "elliptic_cylinder",
    "hyperbolic_cylinder",
    "elliptic_paraboloid",
    "hyperbolic_paraboloid",
    "parabolic_cylinder",
)

#: Kinds a general quadric may classify as beyond the named types: real but degenerate surfaces.
PLANAR_KINDS = ("plane", "intersecting_planes", "parallel_planes")


class GeometryError(ValueError):
    """A surface cannot be built: impossible parameters, no real points, or a degenerate form."""


@dataclass(frozen=True)
class Clip:
    """Slabs lo[i] <= coordinate i <= hi[i]; +-inf where an axis is not clipped.

    For the named types the coordinates are the local (u, v, w) about the centre; for a
    `general` quadric, whose coefficients are given in the eye frame, they are eye-frame x, y, z.
    """

    frame: Literal["local", "eye"]
    lo: FloatArray
    hi: FloatArray

    def inside(self, coords: FloatArray) -> NDArray[np.bool_]:
        """Return whether clip-frame coordinates (..., 3) lie inside every slab."""
        inside: NDArray[np.bool_] = np.all((coords >= self.lo) & (coords <= self.hi), axis=-1)
        return inside


@dataclass(frozen=True)
class Quadric:
    """A quadric surface in its principal frame; see the module docstring for the equation.

    Attributes
    ----------
    kind
        The surface type (one of `SURFACE_TYPES`, or a planar kind for a classified general).
    center
        x0, the origin of the local frame in the eye frame (px).
    rotation
        3x3 matrix whose columns are the local axes u, v, w in the eye frame (det +1).
    A, g, k
        The local equation's coefficients: A symmetric 3x3, g a 3-vector, k a scalar.
    clip
        Optional slab clipping; for named types it is in the local frame.
    extent_lo, extent_hi
        A local-frame box known to contain every (unclipped-away) point of the surface; +-inf
        where the surface is unbounded.
    params
        The defining parameters, for reports (semi-axes, depth scale, the classification).
    """

    kind: str
    center: FloatArray
    rotation: FloatArray
    A: FloatArray
    g: FloatArray
    k: float
    clip: Clip | None = None
    extent_lo: FloatArray = field(default_factory=lambda: np.full(3, -np.inf))
    extent_hi: FloatArray = field(default_factory=lambda: np.full(3, np.inf))
    params: dict[str, object] = field(default_factory=dict)

    @property
    def eigenvalues(self) -> FloatArray:
        """Return the diagonal of the local A (its eigenvalues for the named types)."""
        return np.diag(self.A).copy()

    def canonical_form(self) -> tuple[FloatArray, FloatArray, float]:
        """Return the idealised canonical (lam, g, k): eigenvalues below `RANK_TOLERANCE` of the
        largest set to zero, g kept only along those null axes (exact for the named types)."""
        lam = np.diag(self.A).copy()
        scale = float(np.max(np.abs(lam)))
        lam[np.abs(lam) <= RANK_TOLERANCE * scale] = 0.0
        g = np.where(lam == 0.0, self.g, 0.0)
        return lam, g, self.k

    def min_curvature_radius(self) -> float:
        """Return a lower bound of the surface's radii of curvature (px); 0 for a cone's apex.

        Central types and cylinders: min over axis pairs of s_i^2 / s_j for the semi-axes s
        (c^2 / a for an ellipsoid, attained at the tip of its longest axis). Paraboloids:
        |g_w / lam_i|, the radius at the vertex. Planes: infinity.
        """
        lam, g, k = self.canonical_form()
        nz = lam != 0.0
        if not nz.any():
            return math.inf
        if np.any(g != 0.0):
            gw = float(np.max(np.abs(g)))
            return float(np.min(gw / np.abs(lam[nz])))
        if k == 0.0:
            return 0.0
        semi = 1.0 / np.sqrt(np.abs(lam[nz] / k))
        if semi.size == 1:
            return math.inf
        return float(np.min(semi) ** 2 / np.max(semi))

    @property
    def homogeneous(self) -> FloatArray:
        """Return the symmetric 4x4 Q of Eq. 1 in the eye frame: f(x) = [x 1] Q [x 1]^T."""
        R, x0 = self.rotation, self.center
        A_eye = R @ self.A @ R.T
        g_eye = R @ self.g
        b = g_eye - A_eye @ x0
        c = float(x0 @ A_eye @ x0 - 2.0 * g_eye @ x0 + self.k)
        Q = np.empty((4, 4))
        Q[:3, :3] = A_eye
        Q[:3, 3] = b
        Q[3, :3] = b
        Q[3, 3] = c
        return Q

    def to_local(self, points: FloatArray) -> FloatArray:
        """Return local coordinates u = R^T (x - x0) of eye-frame points (..., 3)."""
        return (np.asarray(points, dtype=np.float64) - self.center) @ self.rotation

    def to_eye(self, local: FloatArray) -> FloatArray:
        """Return eye-frame points x = x0 + R u of local coordinates (..., 3)."""
        return np.asarray(local, dtype=np.float64) @ self.rotation.T + self.center

    def value(self, points: FloatArray) -> FloatArray:
        """Return f at eye-frame points (..., 3), in the local form (zero on the surface)."""
        u = self.to_local(points)
        f: FloatArray = np.einsum("...i,ij,...j->...", u, self.A, u) + 2.0 * u @ self.g + self.k
        return f

    def gradient(self, points: FloatArray) -> FloatArray:
        """Return the gradient of f (Eq. 7) at eye-frame points (..., 3), in the eye frame."""
        u = self.to_local(points)
        return 2.0 * (u @ self.A.T + self.g) @ self.rotation.T

    def clip_coordinates(self, points: FloatArray) -> FloatArray:
        """Return the coordinates of eye-frame points in the clip frame (see `Clip`)."""
        if self.clip is not None and self.clip.frame == "eye":
            return np.asarray(points, dtype=np.float64)
        return self.to_local(points)

    def inside_clip(self, points: FloatArray) -> NDArray[np.bool_]:
        """Return whether eye-frame points (..., 3) survive the clip slabs (True if none)."""
        p = np.asarray(points, dtype=np.float64)
        if self.clip is None:
            return np.ones(p.shape[:-1], dtype=bool)
        return self.clip.inside(self.clip_coordinates(p))

    def is_bounded(self) -> bool:
        """Return whether the extent box is finite (the surface, after clipping, is bounded)."""
        return bool(np.all(np.isfinite(self.extent_lo)) and np.all(np.isfinite(self.extent_hi)))


# --------------------------------------------------------------------------------------------
# Poses
# --------------------------------------------------------------------------------------------


def cos_sin_deg(angle: float) -> tuple[float, float]:
    """Return cos and sin of an angle in degrees, exact at multiples of 30 and 45 degrees.

    Rotating a cylinder by 90 degrees should give an axis with exact zero components, not
    6e-17; the exact values keep such symmetric poses exactly symmetric.
    """
    a = math.fmod(angle, 360.0)
    if a < 0:
        a += 360.0
    exact = {
        0.0: (1.0, 0.0),
        90.0: (0.0, 1.0),
        180.0: (-1.0, 0.0),
        270.0: (0.0, -1.0),
        30.0: (math.sqrt(3.0) / 2, 0.5),
        150.0: (-math.sqrt(3.0) / 2, 0.5),
        210.0: (-math.sqrt(3.0) / 2, -0.5),
        330.0: (math.sqrt(3.0) / 2, -0.5),
        60.0: (0.5, math.sqrt(3.0) / 2),
        120.0: (-0.5, math.sqrt(3.0) / 2),
        240.0: (-0.5, -math.sqrt(3.0) / 2),
        300.0: (0.5, -math.sqrt(3.0) / 2),
    }
    if a in exact:
        return exact[a]
    r = math.radians(a)
    return math.cos(r), math.sin(r)


def axis_rotation(axis: str, angle_deg: float) -> FloatArray:
    """Return the 3x3 rotation about an eye-frame axis (docs/design.md section 3's Rx, Ry, Rz)."""
    c, s = cos_sin_deg(angle_deg)
    if axis == "x":
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == "y":
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    if axis == "z":
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    raise GeometryError(f"rotation axis must be x, y or z, got {axis!r}")


def pose_rotation(rotate_deg: Sequence[tuple[str, float]]) -> FloatArray:
    """Return R = R_n ... R_1 for rotations listed in the order they are applied."""
    R = np.eye(3)
    for axis, angle in rotate_deg:
        R = axis_rotation(axis, angle) @ R
    return R


# --------------------------------------------------------------------------------------------
# Extent boxes (interval arithmetic on the canonical equation)
# --------------------------------------------------------------------------------------------


def _square_interval(lo: float, hi: float) -> tuple[float, float]:
    if lo <= 0.0 <= hi:
        return 0.0, max(lo * lo, hi * hi)
    return min(lo * lo, hi * hi), max(lo * lo, hi * hi)


def _scaled_interval(s: float, lo: float, hi: float) -> tuple[float, float]:
    a, b = s * lo, s * hi
    return (a, b) if a <= b else (b, a)


def tighten_extent(
    lam: FloatArray, gam: FloatArray, k: float, lo: FloatArray, hi: FloatArray, sweeps: int = 4
) -> tuple[FloatArray, FloatArray]:
    """Return a local box containing the points of sum(lam u^2 + 2 gam u) + k = 0 in [lo, hi].

    Interval arithmetic on the canonical equation (gam non-zero only where lam is zero): each
    coordinate is bounded by solving the equation for it over the others' intervals.

    Raises
    ------
    GeometryError
        If no point of the surface lies in the box (clipping removed all of it).
    """
    lo = np.array(lo, dtype=np.float64)
    hi = np.array(hi, dtype=np.float64)
    for _ in range(sweeps):
        for i in range(3):
            s_lo, s_hi = float(k), float(k)
            for j in range(3):
                if j == i:
                    continue
                if lam[j] != 0.0:
                    q_lo, q_hi = _square_interval(lo[j], hi[j])
                    t_lo, t_hi = _scaled_interval(lam[j], q_lo, q_hi)
                elif gam[j] != 0.0:
                    t_lo, t_hi = _scaled_interval(2.0 * gam[j], lo[j], hi[j])
                else:
                    continue
                s_lo += t_lo
                s_hi += t_hi
            # lam_i u_i^2 + 2 gam_i u_i = -(sum of the others) in [-s_hi, -s_lo]
            r_lo, r_hi = -s_hi, -s_lo
            if lam[i] != 0.0:
                q_lo, q_hi = _scaled_interval(1.0 / lam[i], r_lo, r_hi)
                if q_hi < 0.0:
                    raise GeometryError("no point of the surface lies inside its clip slabs")
                bound = math.sqrt(q_hi)
                lo[i], hi[i] = max(lo[i], -bound), min(hi[i], bound)
            elif gam[i] != 0.0:
                v_lo, v_hi = _scaled_interval(0.5 / gam[i], r_lo, r_hi)
                lo[i], hi[i] = max(lo[i], v_lo), min(hi[i], v_hi)
            if lo[i] > hi[i]:
                raise GeometryError("no point of the surface lies inside its clip slabs")
    return lo, hi


# --------------------------------------------------------------------------------------------
# Named surface types
# --------------------------------------------------------------------------------------------


def _positive_lengths(name: str, values: Sequence[float], count: int) -> tuple[float, ...]:
    vals = tuple(float(v) for v in values)
    if len(vals) != count:
        raise GeometryError(f"{name} needs {count} values, got {len(vals)}")
    for v in vals:
        if not math.isfinite(v) or v <= 0.0:
            raise GeometryError(f"{name} must be positive and finite, got {list(vals)}")
    return vals


def canonical_coefficients(
    kind: str, semi_axes: Sequence[float], depth_scale: float | None = None
) -> tuple[FloatArray, FloatArray, float]:
    """Return (lam, g, k): the diagonal of A, the linear half-coefficients and the constant.

    The canonical equations are those of docs/design.md section 3, in pixel units, with the constant
    -1 of the paper (a44 = -1) for the central types and 0 for cones and paraboloids.
    """
    g = np.zeros(3)
    if kind == "sphere":
        (r,) = _positive_lengths("radius_px", semi_axes, 1)
        return np.full(3, 1.0 / (r * r)), g, -1.0
    if kind in ("ellipsoid", "hyperboloid_one_sheet", "hyperboloid_two_sheets", "elliptic_cone"):
        a, b, c = _positive_lengths("semi_axes_px", semi_axes, 3)
        inv = np.array([1 / (a * a), 1 / (b * b), 1 / (c * c)])
        signs = {
            "ellipsoid": (1.0, 1.0, 1.0, -1.0),
            "hyperboloid_one_sheet": (1.0, 1.0, -1.0, -1.0),
            "hyperboloid_two_sheets": (-1.0, -1.0, 1.0, -1.0),
            "elliptic_cone": (1.0, 1.0, -1.0, 0.0),
        }[kind]
        return inv * np.array(signs[:3]), g, signs[3]
    if kind in ("elliptic_cylinder", "hyperbolic_cylinder"):
        a, b = _positive_lengths("semi_axes_px", semi_axes, 2)
        sv = 1.0 if kind == "elliptic_cylinder" else -1.0
        return np.array([1 / (a * a), sv / (b * b), 0.0]), g, -1.0
    if kind in ("elliptic_paraboloid", "hyperbolic_paraboloid", "parabolic_cylinder"):
        if depth_scale is None:
            raise GeometryError(f"{kind} needs depth_scale_px")
        (c,) = _positive_lengths("depth_scale_px", [depth_scale], 1)
        g = np.array([0.0, 0.0, -0.5 / c])
        if kind == "parabolic_cylinder":
            (a,) = _positive_lengths("semi_axes_px", semi_axes, 1)
            return np.array([1 / (a * a), 0.0, 0.0]), g, 0.0
        a, b = _positive_lengths("semi_axes_px", semi_axes, 2)
        sv = 1.0 if kind == "elliptic_paraboloid" else -1.0
        return np.array([1 / (a * a), sv / (b * b), 0.0]), g, 0.0
    raise GeometryError(
        f"unknown surface type {kind!r}; expected one of {', '.join(SURFACE_TYPES)}"
    )


def _clip_bounds(
    clip: dict[str, tuple[float, float]] | None, names: tuple[str, str, str]
) -> tuple[FloatArray, FloatArray]:
    lo = np.full(3, -np.inf)
    hi = np.full(3, np.inf)
    for key, (a, b) in (clip or {}).items():
        if key not in names:
            raise GeometryError(f"clip axis must be one of {', '.join(names)}, got {key!r}")
        if not (math.isfinite(a) and math.isfinite(b)) or a >= b:
            raise GeometryError(f"clip {key} must be [lo, hi] with lo < hi, got [{a}, {b}]")
        i = names.index(key)
        lo[i], hi[i] = a, b
    return lo, hi


def make_surface(
    kind: str,
    *,
    semi_axes: Sequence[float],
    depth_scale: float | None = None,
    rotate_deg: Sequence[tuple[str, float]] = (),
    translate: Sequence[float] = (0.0, 0.0, 0.0),
    clip: dict[str, tuple[float, float]] | None = None,
) -> Quadric:
    """Return a named quadric: canonical shape, rotated about its centre, then translated.

    A canonical point u goes to x = R_n ... R_1 u + T, so Q = M^-T Q_local M^-1 with
    M = [[R, T], [0, 1]] (docs/design.md section 3); the paper's Eq. 3-4 rotation by theta
    about z is ``rotate_deg=[("z", -theta)]``.
    """
    lam, g, k = canonical_coefficients(kind, semi_axes, depth_scale)
    T = np.array(translate, dtype=np.float64)
    if T.shape != (3,) or not np.all(np.isfinite(T)):
        raise GeometryError(f"translate_px must be three finite numbers, got {list(translate)}")
    R = pose_rotation(rotate_deg)
    lo, hi = _clip_bounds(clip, ("u", "v", "w"))
    ext_lo, ext_hi = tighten_extent(lam, g, k, lo, hi)
    clip_obj = None
    if clip:
        clip_obj = Clip(frame="local", lo=lo, hi=hi)
    params: dict[str, object] = {"semi_axes_px": [float(v) for v in semi_axes]}
    if depth_scale is not None:
        params["depth_scale_px"] = float(depth_scale)
    return Quadric(
        kind=kind,
        center=T,
        rotation=R,
        A=np.diag(lam),
        g=g,
        k=float(k),
        clip=clip_obj,
        extent_lo=ext_lo,
        extent_hi=ext_hi,
        params=params,
    )


# --------------------------------------------------------------------------------------------
# General quadrics (Eq. 1): classification and reduction to the principal frame
# --------------------------------------------------------------------------------------------

COEFFICIENT_NAMES = ("a11", "a22", "a33", "a12", "a13", "a23", "a14", "a24", "a34", "a44")


def homogeneous_from_coefficients(coefficients: dict[str, float]) -> FloatArray:
    """Return the symmetric 4x4 matrix of Eq. 1 from its ten coefficients."""
    missing = [n for n in COEFFICIENT_NAMES if n not in coefficients]
    if missing:
        raise GeometryError(f"general quadric is missing coefficients {', '.join(missing)}")
    c = {n: float(coefficients[n]) for n in COEFFICIENT_NAMES}
    bad = [n for n, v in c.items() if not math.isfinite(v)]
    if bad:
        raise GeometryError(f"general quadric coefficients must be finite: {', '.join(bad)}")
    return np.array(
        [
            [c["a11"], c["a12"], c["a13"], c["a14"]],
            [c["a12"], c["a22"], c["a23"], c["a24"]],
            [c["a13"], c["a23"], c["a33"], c["a34"]],
            [c["a14"], c["a24"], c["a34"], c["a44"]],
        ]
    )


def exact_expansion(
    A: FloatArray, b: FloatArray, c: float, x: FloatArray
) -> tuple[FloatArray, float]:
    """Return (A x + b, f(x)) of f(x) = x^T A x + 2 b . x + c, computed exactly and rounded once.

    The float64 inputs are taken as exact rationals, so the results carry one rounding each
    however much the terms cancel (the value at a point near a surface, its gradient near a
    centre).
    """
    Af = [[Fraction(float(v)) for v in row] for row in A]
    bf = [Fraction(float(v)) for v in b]
    xf = [Fraction(float(v)) for v in x]
    h = [sum((Af[i][j] * xf[j] for j in range(3)), Fraction(0)) + bf[i] for i in range(3)]
    value = sum((xf[i] * (h[i] + bf[i]) for i in range(3)), Fraction(0)) + Fraction(float(c))
    return np.array([float(v) for v in h]), float(value)


def _exact_expansion(Q: FloatArray, x: FloatArray) -> tuple[FloatArray, float]:
    """Return (A x + b, f(x)) for the 4x4 form Q (see `exact_expansion`)."""
    return exact_expansion(Q[:3, :3], Q[:3, 3], float(Q[3, 3]), x)


def _right_handed(V: FloatArray) -> FloatArray:
    if np.linalg.det(V) < 0:
        V = V.copy()
        V[:, 0] = -V[:, 0]
    return V


def classify_general(coefficients: dict[str, float]) -> Quadric:
    """Return a general quadric (Eq. 1, eye frame) reduced to its principal frame, classified.

    The type follows from the rank and signature of A and of Q (Dresden 1930, ch. 10). The
    local A is V^T A V for the eigenvectors V (diagonal up to rounding, which is kept), and
    the centre's gradient and value are computed exactly from the given coefficients.

    Raises
    ------
    GeometryError
        For a zero matrix, non-finite coefficients, a quadric with no real points, or one whose
        real points do not form a surface with normals (a point, a line, a double plane).
    """
    Q = homogeneous_from_coefficients(coefficients)
    if not np.any(Q):
        raise GeometryError("general quadric is the zero matrix")
    # Q and c Q are one surface: scale by a power of two (exact) so the largest entry is in
    # [0.5, 1), and every tolerance below means the same for coefficients of any magnitude
    Q = np.ldexp(Q, -math.frexp(float(np.max(np.abs(Q))))[1])
    A, b = Q[:3, :3], Q[:3, 3]
    lam, V = np.linalg.eigh(A)
    scale = float(np.max(np.abs(lam)))
    if scale == 0.0:
        if not np.any(b):
            raise GeometryError("general quadric has no quadratic or linear terms: no surface")
        return _plane(Q)
    nonzero = np.abs(lam) > RANK_TOLERANCE * scale
    rank = int(np.count_nonzero(nonzero))
    inv = np.where(nonzero, 1.0 / np.where(nonzero, lam, 1.0), 0.0)
    x0 = -(V @ (inv * (V.T @ b)))
    h, k = _exact_expansion(Q, x0)
    h_null = V[:, ~nonzero].T @ h if rank < 3 else np.zeros(0)
    magnitude = float(abs(x0 @ A @ x0) + 2 * abs(b @ x0) + abs(Q[3, 3]))
    linear_scale = float(np.linalg.norm(b)) + scale * float(np.linalg.norm(x0))
    has_linear = rank < 3 and float(np.linalg.norm(h_null)) > RANK_TOLERANCE * max(
        linear_scale, 1e-300
    )

    if has_linear:
        # paraboloid or parabolic cylinder: w along the null-space part of the gradient
        w = V[:, ~nonzero] @ h_null
        w /= np.linalg.norm(w)
        x0 = x0 - w * (k / (2.0 * float(w @ h)))
        h, k = _exact_expansion(Q, x0)
        nz_idx = np.flatnonzero(nonzero)
        lam_nz = lam[nz_idx]
        if rank == 2:
            kind = "elliptic_paraboloid" if lam_nz[0] * lam_nz[1] > 0 else "hyperbolic_paraboloid"
            i0, i1 = int(nz_idx[0]), int(nz_idx[1])
            if kind == "hyperbolic_paraboloid" and lam[i0] * float(w @ h) > 0:
                i0, i1 = i1, i0  # u is the axis along which the saddle rises towards +w
            cols = [V[:, i0], V[:, i1]]
        else:
            kind = "parabolic_cylinder"
            u = V[:, nz_idx[0]]
            cols = [u, np.cross(w, u)]
        Vl = _right_handed(np.column_stack([*cols, w]))
        return _reduced(kind, Q, Vl, x0, magnitude)

    zero_k = abs(k) <= RANK_TOLERANCE * max(magnitude, 1e-300)
    if rank == 3:
        pos = int(np.count_nonzero(lam > 0))
        if zero_k:
            if pos in (0, 3):
                raise GeometryError("general quadric has a single real point (a point cone)")
            return _reduced(
                "elliptic_cone", Q, _order_axes(V, lam, "odd_last"), x0, magnitude, zero_k=True
            )
        npos = int(np.count_nonzero(-lam / k > 0))
        central = {3: "ellipsoid", 2: "hyperboloid_one_sheet", 1: "hyperboloid_two_sheets"}
        if npos not in central:
            raise GeometryError("general quadric has no real points (an imaginary ellipsoid)")
        kind = central[npos]
        if kind == "ellipsoid" and float(np.ptp(lam)) <= SPHERE_TOLERANCE * scale:
            kind = "sphere"
        if kind in ("ellipsoid", "sphere"):
            order = "as_is"
        elif kind == "hyperboloid_one_sheet":
            order = "negative_last"
        else:
            order = "positive_last"
        return _reduced(kind, Q, _order_axes(V, -lam / k, order), x0, magnitude)
    if rank == 2:
        nz = np.flatnonzero(nonzero)
        null = np.flatnonzero(~nonzero)
        if zero_k:
            if lam[nz[0]] * lam[nz[1]] > 0:
                raise GeometryError("general quadric is a single real line, not a surface")
            Vl = _right_handed(np.column_stack([V[:, nz[0]], V[:, nz[1]], V[:, null[0]]]))
            return _reduced("intersecting_planes", Q, Vl, x0, magnitude, zero_k=True)
        s = -lam[nz] / k
        if np.all(s < 0):
            raise GeometryError("general quadric has no real points (an imaginary cylinder)")
        kind = "elliptic_cylinder" if np.all(s > 0) else "hyperbolic_cylinder"
        cols = [V[:, i] for i in nz]
        if s[0] < 0:
            cols = cols[::-1]
        Vl = _right_handed(np.column_stack([*cols, V[:, null[0]]]))
        return _reduced(kind, Q, Vl, x0, magnitude)
    # rank 1: planes parallel to the null space
    i = int(np.flatnonzero(nonzero)[0])
    if zero_k:
        raise GeometryError("general quadric is a double plane: its gradient vanishes on it")
    if -lam[i] / k < 0:
        raise GeometryError("general quadric has no real points (imaginary parallel planes)")
    null = np.flatnonzero(~nonzero)
    Vl = _right_handed(np.column_stack([V[:, i], V[:, null[0]], V[:, null[1]]]))
    return _reduced("parallel_planes", Q, Vl, x0, magnitude)


def _order_axes(V: FloatArray, s: FloatArray, order: str) -> FloatArray:
    """Return eigenvectors ordered so the odd-signed one (the axis) is w."""
    idx = [0, 1, 2]
    if order == "negative_last":
        odd = int(np.flatnonzero(s < 0)[0])
    elif order == "positive_last":
        odd = int(np.flatnonzero(s > 0)[0])
    elif order == "odd_last":
        pos = np.flatnonzero(s > 0)
        neg = np.flatnonzero(s < 0)
        odd = int(pos[0] if len(pos) == 1 else neg[0])
    else:
        return _right_handed(V.copy())
    idx.remove(odd)
    return _right_handed(V[:, [*idx, odd]])


def _reduced(
    kind: str, Q: FloatArray, Vl: FloatArray, x0: FloatArray, magnitude: float, zero_k: bool = False
) -> Quadric:
    """Return the quadric with local frame (x0, Vl), its local coefficients exact about x0."""
    h, k = _exact_expansion(Q, x0)
    A_loc = Vl.T @ Q[:3, :3] @ Vl
    A_loc = 0.5 * (A_loc + A_loc.T)
    g_loc = Vl.T @ h
    lam = np.diag(A_loc)
    # the idealised canonical form, for extents and reports
    lam_c = np.where(np.abs(lam) > RANK_TOLERANCE * np.max(np.abs(lam)), lam, 0.0)
    g_c = np.where(lam_c == 0.0, g_loc, 0.0)
    k_c = 0.0 if zero_k or kind.endswith("paraboloid") or kind == "parabolic_cylinder" else k
    ext_lo, ext_hi = tighten_extent(lam_c, g_c, k_c, np.full(3, -np.inf), np.full(3, np.inf))
    params: dict[str, object] = {"classified_as": kind}
    if k_c != 0.0:
        with np.errstate(divide="ignore"):
            semi = np.where(lam_c != 0.0, 1.0 / np.sqrt(np.abs(lam_c / k_c)), np.inf)
        params["semi_axes_px"] = [float(v) for v in semi if math.isfinite(v)]
    params["center_px"] = [float(v) for v in x0]
    return Quadric(
        kind=kind,
        center=np.array(x0, dtype=np.float64),
        rotation=Vl,
        A=A_loc,
        g=g_loc,
        k=float(k),
        extent_lo=ext_lo,
        extent_hi=ext_hi,
        params=params,
    )


def _plane(Q: FloatArray) -> Quadric:
    b = Q[:3, 3]
    n = b / np.linalg.norm(b)
    x0 = -n * (Q[3, 3] / (2.0 * float(np.linalg.norm(b))))
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    Vl = _right_handed(np.column_stack([u, np.cross(n, u), n]))
    return _reduced("plane", Q, Vl, x0, float(abs(Q[3, 3])))


def make_general(
    coefficients: dict[str, float], clip: dict[str, tuple[float, float]] | None = None
) -> Quadric:
    """Return a classified general quadric; its clip slabs are eye-frame x, y, z (px)."""
    q = classify_general(coefficients)
    if not clip:
        return q
    lo, hi = _clip_bounds(clip, ("x", "y", "z"))
    clip_obj = Clip(frame="eye", lo=lo, hi=hi)
    return Quadric(
        kind=q.kind,
        center=q.center,
        rotation=q.rotation,
        A=q.A,
        g=q.g,
        k=q.k,
        clip=clip_obj,
        extent_lo=q.extent_lo,
        extent_hi=q.extent_hi,
        params=q.params,
    )
