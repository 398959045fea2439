"""The shape of a surface at a point: principal curvatures, shape index and curvedness.

For f(x) = 0 with gradient g and Hessian H (both exact for a quadric: H = 2 R A R^T), the
curvatures at a point are the eigenvalues of T^T H T / (g . n), for an orthonormal basis T of
the tangent plane and n the visible-side unit normal (facing the eye). Dividing by g . n, not
|g|, signs them by the side the eye sees: a curvature is positive where the surface bends away
from the eye's side, as a cap facing the eye does, negative in a cup. With k1 >= k2:

    shape index  S = (2 / pi) atan2(k1 + k2, k1 - k2)     (Koenderink & van Doorn 1992)
    curvedness   C = sqrt((k1^2 + k2^2) / 2)              (1 / px)

S is 1 at a cap, 0.5 on a ridge, 0 at a symmetric saddle, -0.5 in a rut, -1 in a cup, and
undefined (NaN) where the surface is flat (k1 = k2 = 0). The five categories take the nearest
of those values: cup below -0.75, rut to -0.25, saddle to 0.25, ridge to 0.75, cap above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.geometry import Quadric

FloatArray = NDArray[np.float64]

#: The shape categories, from cup to cap (their shape indices -1, -0.5, 0, 0.5, 1).
CATEGORIES = ("cup", "rut", "saddle", "ridge", "cap")


def principal_curvatures(q: Quadric, point: FloatArray, normal: FloatArray) -> tuple[float, float]:
    """Return (k1, k2), k1 >= k2 (1 / px), of quadric q at an eye-frame point of it, signed by
    the visible-side unit normal `normal` (module docstring)."""
    x = np.asarray(point, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    g = q.gradient(x)
    H = 2.0 * q.rotation @ q.A @ q.rotation.T
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    T = np.stack([t1, t2], axis=1)
    M = T.T @ H @ T / float(g @ n)
    k2, k1 = np.linalg.eigvalsh(0.5 * (M + M.T))
    return float(k1), float(k2)


def shape_index(k1: float, k2: float) -> float:
    """Return Koenderink's shape index of curvatures k1 >= k2; NaN where both are 0."""
    if k1 == 0.0 and k2 == 0.0:
        return math.nan
    return (2.0 / math.pi) * math.atan2(k1 + k2, k1 - k2)


def curvedness(k1: float, k2: float) -> float:
    """Return Koenderink's curvedness sqrt((k1^2 + k2^2) / 2) (1 / px)."""
    return math.sqrt(0.5 * (k1 * k1 + k2 * k2))


def category_of(s: float) -> str:
    """Return the shape category of a shape index (`CATEGORIES`; "flat" where it is NaN)."""
    if math.isnan(s):
        return "flat"
    if abs(s) <= 0.25:
        return "saddle"
    if abs(s) <= 0.75:
        return "ridge" if s > 0 else "rut"
    return "cap" if s > 0 else "cup"


@dataclass(frozen=True)
class ShapeAt:
    """The shape of a surface at a point: its principal curvatures (k1 >= k2, 1/px), shape
    index, curvedness (1/px) and category."""

    k1_per_px: float
    k2_per_px: float
    shape_index: float
    curvedness_per_px: float
    category: str


def shape_at(q: Quadric, point: FloatArray, normal: FloatArray) -> ShapeAt:
    """Return the shape of quadric q at a point with its visible-side unit normal."""
    k1, k2 = principal_curvatures(q, point, normal)
    s = shape_index(k1, k2)
    return ShapeAt(k1, k2, s, curvedness(k1, k2), category_of(s))
