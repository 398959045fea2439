"""Ground truth at 60 digits with mpmath, fed the exact float inputs.

Independent of the kernel: no re-expansion, no shifts; the plain quadratic of Eq. 6 in the
surface's local frame (named types, rotation from the exact angles) or in the eye frame
(general quadrics), solved with 60 significant digits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mpmath
import numpy as np

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.orientation import angle_between_deg

#: A private 60-digit context: importing the truth leaves mpmath's global precision alone.
mp = mpmath.MPContext()
mp.dps = 60


@dataclass(frozen=True)
class TruthSurface:
    """A surface as the truth sees it: local canonical equation plus exact pose, or Eq. 1."""

    lam: tuple[float, float, float] | None = None
    g: tuple[float, float, float] = (0.0, 0.0, 0.0)
    k: float = -1.0
    rotate_deg: tuple[tuple[str, float], ...] = ()
    translate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    clip_local: dict[str, tuple[float, float]] | None = None
    general: dict[str, float] | None = None
    clip_eye: dict[str, tuple[float, float]] | None = None


def _rot(axis: str, deg: float) -> Any:
    a = mp.radians(mp.mpf(deg))
    c, s = mp.cos(a), mp.sin(a)
    if axis == "x":
        return mp.matrix([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return mp.matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return mp.matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def truth_surface_from_spec(
    kind: str,
    semi_axes: Any,
    depth_scale: float | None = None,
    rotate_deg: Any = (),
    translate: Any = (0, 0, 0),
    clip: dict[str, tuple[float, float]] | None = None,
) -> TruthSurface:
    """Return the truth's form of a named surface: lam and g as exact rationals of the inputs."""
    mpf = mp.mpf
    ax = [mpf(float(v)) for v in semi_axes]
    inv = [1 / (v * v) for v in ax]
    g = (0, 0, 0)
    if kind == "sphere":
        lam, k = (inv[0], inv[0], inv[0]), -1
    elif kind == "ellipsoid":
        lam, k = tuple(inv), -1
    elif kind == "hyperboloid_one_sheet":
        lam, k = (inv[0], inv[1], -inv[2]), -1
    elif kind == "hyperboloid_two_sheets":
        lam, k = (-inv[0], -inv[1], inv[2]), -1
    elif kind == "elliptic_cone":
        lam, k = (inv[0], inv[1], -inv[2]), 0
    elif kind == "elliptic_cylinder":
        lam, k = (inv[0], inv[1], 0), -1
    elif kind == "hyperbolic_cylinder":
        lam, k = (inv[0], -inv[1], 0), -1
    elif kind in ("elliptic_paraboloid", "hyperbolic_paraboloid", "parabolic_cylinder"):
        assert depth_scale is not None, f"{kind} needs a depth_scale"
        c = mpf(float(depth_scale))
        g = (0, 0, -1 / (2 * c))
        k = 0
        if kind == "parabolic_cylinder":
            lam = (inv[0], 0, 0)
        else:
            lam = (inv[0], inv[1] if kind == "elliptic_paraboloid" else -inv[1], 0)
    else:
        raise ValueError(kind)
    return TruthSurface(
        lam=lam, g=g, k=k, rotate_deg=tuple(rotate_deg), translate=tuple(translate), clip_local=clip
    )


@dataclass(frozen=True)
class TruthHit:
    t: Any  # an mpf of the truth's context
    point: tuple[Any, Any, Any]
    normal: tuple[float, float, float]  # visible side, unit


def _roots(a: Any, b: Any, c: Any) -> list[Any]:
    """Real roots of a t^2 + 2 b t + c = 0 at 60 digits, ascending."""
    if a == 0:
        if b == 0:
            return []
        return [-c / (2 * b)]
    disc = b * b - a * c
    if disc < 0:
        return []
    r = mp.sqrt(disc)
    return sorted([(-b - r) / a, (-b + r) / a])


def hit(
    surface: TruthSurface, camera: Camera, px: float, py: float, eye_x: float = 0.0
) -> TruthHit | None:
    """Return the truth's first visible hit of the ray through image point (px, py).

    The ray starts at the eye (eye_x, 0, 0) of the eye frame (0 for the monocular eye; a
    stereo eye sits at -e or +e) and passes through the image point on the screen z = z_p, so
    X(t) = E + t (P - E) with t = 1 on the screen; the point is returned in the eye frame. An
    orthographic camera's ray starts at E = (P_x, P_y, 0) on the eye's plane and runs along
    (0, 0, z_p).
    """
    mpf = mp.mpf
    cx, cy = camera.axis_px
    P = mp.matrix([mpf(float(px)) - mpf(cx), mpf(cy) - mpf(float(py)), mpf(camera.z_p)])
    if camera.orthographic:
        if eye_x:
            raise ValueError("an orthographic camera has no stereo eyes")
        E = mp.matrix([P[0], P[1], 0])
    else:
        E = mp.matrix([mpf(float(eye_x)), 0, 0])
    d = P - E
    if surface.general is not None:
        c = {k: mpf(float(v)) for k, v in surface.general.items()}
        A = mp.matrix(
            [
                [c["a11"], c["a12"], c["a13"]],
                [c["a12"], c["a22"], c["a23"]],
                [c["a13"], c["a23"], c["a33"]],
            ]
        )
        bv = mp.matrix([c["a14"], c["a24"], c["a34"]])
        a = (d.T * A * d)[0]
        b = (d.T * (A * E + bv))[0]
        cc = (E.T * A * E)[0] + 2 * (bv.T * E)[0] + c["a44"]
        for t in _roots(a, b, cc):
            if t <= 0:
                continue
            x = E + t * d
            if surface.clip_eye and not _inside(surface.clip_eye, x, ("x", "y", "z")):
                continue
            grad = A * x + bv
            return _hit(t, x, grad, d)
        return None
    R = mp.eye(3)
    for axis, deg in surface.rotate_deg:
        R = _rot(axis, deg) * R
    T = mp.matrix([mpf(float(v)) for v in surface.translate])
    dl = R.T * d
    ol = R.T * (E - T)  # the eye in local coordinates
    assert surface.lam is not None
    lam = [mpf(v) for v in surface.lam]
    g = [mpf(v) for v in surface.g]
    k = mpf(surface.k)
    a = sum(lam[i] * dl[i] ** 2 for i in range(3))
    b = sum(dl[i] * (lam[i] * ol[i] + g[i]) for i in range(3))
    c = sum(lam[i] * ol[i] ** 2 + 2 * g[i] * ol[i] for i in range(3)) + k
    for t in _roots(a, b, c):
        if t <= 0:
            continue
        u = ol + t * dl
        if surface.clip_local and not _inside(surface.clip_local, u, ("u", "v", "w")):
            continue
        grad_l = mp.matrix([lam[i] * u[i] + g[i] for i in range(3)])
        return _hit(t, E + t * d, R * grad_l, d)
    return None


def _inside(clip: dict[str, tuple[float, float]], p: Any, names: tuple[str, ...]) -> bool:
    for key, (lo, hi) in clip.items():
        v = p[names.index(key)]
        if v < mp.mpf(float(lo)) or v > mp.mpf(float(hi)):
            return False
    return True


def _hit(t: Any, x: Any, grad: Any, d: Any) -> TruthHit:
    norm = mp.sqrt(sum(grad[i] ** 2 for i in range(3)))
    if norm == 0:
        return TruthHit(t=t, point=(x[0], x[1], x[2]), normal=(np.nan, np.nan, np.nan))
    n = [grad[i] / norm for i in range(3)]
    if sum(n[i] * d[i] for i in range(3)) > 0:
        n = [-v for v in n]
    return TruthHit(t=t, point=(x[0], x[1], x[2]), normal=(float(n[0]), float(n[1]), float(n[2])))


def near_edge(
    surface: TruthSurface,
    camera: Camera,
    px: float,
    py: float,
    radius: float = 1e-3,
    eye_x: float = 0.0,
) -> bool:
    """Return whether the truth's hit/miss changes within `radius` px of the image point."""
    base = hit(surface, camera, px, py, eye_x) is not None
    for dx, dy in ((radius, 0), (-radius, 0), (0, radius), (0, -radius)):
        if (hit(surface, camera, px + dx, py + dy, eye_x) is not None) != base:
            return True
    return False


def relative_error(value: float, exact: Any) -> float:
    """Return |value - exact| / |exact| for a float against a truth value, at 60 digits."""
    return float(abs((mp.mpf(float(value)) - exact) / exact))


def angle_deg(n1: Any, n2: Any) -> float:
    """Return the angle between two unit vectors in degrees, accurate for tiny angles."""
    return float(angle_between_deg(n1, n2))
