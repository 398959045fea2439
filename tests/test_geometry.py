"""Quadric construction (Eq. 1-4), poses, classification of general quadrics, extents."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadprobe.benchmarks.cases import TYPE_CASES
from quadprobe.stimuli.geometry import (
    SURFACE_TYPES,
    GeometryError,
    axis_rotation,
    classify_general,
    make_general,
    make_surface,
    pose_rotation,
)


def coefficients_of(Q: np.ndarray) -> dict[str, float]:
    names = {"a11": (0, 0), "a22": (1, 1), "a33": (2, 2), "a12": (0, 1), "a13": (0, 2), "a23": (1, 2),
             "a14": (0, 3), "a24": (1, 3), "a34": (2, 3), "a44": (3, 3)}  # fmt: skip
    return {k: float(Q[i, j]) for k, (i, j) in names.items()}


def test_paper_ellipsoid_is_160_long_and_100_wide() -> None:
    """Mingolla & Todd: a11, a22, a33 = (1/80)^2, (1/60)^2, (1/50)^2 and a44 = -1."""
    coeffs = {"a11": (1 / 80) ** 2, "a22": (1 / 60) ** 2, "a33": (1 / 50) ** 2, "a12": 0.0, "a13": 0.0,
              "a23": 0.0, "a14": 0.0, "a24": 0.0, "a34": 0.0, "a44": -1.0}  # fmt: skip
    q = classify_general(coeffs)
    assert q.kind == "ellipsoid"
    semi = sorted(q.params["semi_axes_px"])  # type: ignore[arg-type]
    assert 2 * semi[-1] == pytest.approx(160.0, rel=1e-14)
    assert 2 * semi[0] == pytest.approx(100.0, rel=1e-14)
    width = q.extent_hi - q.extent_lo
    assert sorted(width) == pytest.approx([100.0, 120.0, 160.0], rel=1e-14)


@pytest.mark.parametrize("theta", [0.0, 17.0, 30.0, 90.0, 123.4, -45.0])
def test_eq4_rotation_about_z_is_rotate_deg_minus_theta(theta: float) -> None:
    b11, b22, b33 = (1 / 80) ** 2, (1 / 60) ** 2, (1 / 50) ** 2
    c, s = math.cos(math.radians(theta)), math.sin(math.radians(theta))
    eq4 = {"a11": c * c * b11 + s * s * b22, "a22": s * s * b11 + c * c * b22, "a33": b33,
           "a12": c * s * (b22 - b11)}  # fmt: skip
    q = make_surface("ellipsoid", semi_axes=[80, 60, 50], rotate_deg=[("z", -theta)])
    Q = q.homogeneous
    got = {"a11": Q[0, 0], "a22": Q[1, 1], "a33": Q[2, 2], "a12": Q[0, 1]}
    for k in eq4:
        assert got[k] == pytest.approx(eq4[k], rel=1e-13, abs=1e-19)
    assert Q[0, 2] == Q[1, 2] == 0.0


def test_rotations_follow_design_matrices() -> None:
    c, s = math.cos(math.radians(20)), math.sin(math.radians(20))
    np.testing.assert_allclose(
        axis_rotation("x", 20), [[1, 0, 0], [0, c, -s], [0, s, c]], rtol=0, atol=1e-16
    )
    np.testing.assert_allclose(
        axis_rotation("y", 20), [[c, 0, s], [0, 1, 0], [-s, 0, c]], rtol=0, atol=1e-16
    )
    np.testing.assert_allclose(
        axis_rotation("z", 20), [[c, -s, 0], [s, c, 0], [0, 0, 1]], rtol=0, atol=1e-16
    )
    # applied in the listed order: first about z, then about x
    R = pose_rotation([("z", 30), ("x", 10)])
    np.testing.assert_allclose(
        R, axis_rotation("x", 10) @ axis_rotation("z", 30), rtol=0, atol=1e-16
    )
    # [[z, 30]] turns the surface counter-clockwise as seen: the u axis goes up and to the right
    u = pose_rotation([("z", 30)])[:, 0]
    assert u[0] > 0 and u[1] > 0
    assert np.array_equal(axis_rotation("x", 90), [[1, 0, 0], [0, 0, -1], [0, 1, 0]])


def test_translation_moves_the_centre_and_q_matches_the_local_form() -> None:
    q = make_surface(
        "ellipsoid", semi_axes=[80, 60, 50], rotate_deg=[("y", 40)], translate=[10, 20, 2400]
    )
    rng = np.random.default_rng(0)
    x = rng.normal(size=(20, 3)) * 100 + [10, 20, 2400]
    X = np.column_stack([x, np.ones(20)])
    hom = np.einsum("ni,ij,nj->n", X, q.homogeneous, X)
    np.testing.assert_allclose(hom, q.value(x), rtol=1e-9, atol=1e-9)
    assert float(q.value(np.array([10.0, 20.0, 2400.0]))) == -1.0


@pytest.mark.parametrize("case", TYPE_CASES[:-1], ids=lambda c: c.name)
def test_general_classification_recovers_each_named_type(case) -> None:
    q = case.quadric()
    g = classify_general(coefficients_of(q.homogeneous))
    assert g.kind == q.kind
    # the same surface: points of the named surface lie on the classified one
    rng = np.random.default_rng(1)
    lo = np.where(np.isfinite(q.extent_lo), q.extent_lo, -100.0)
    hi = np.where(np.isfinite(q.extent_hi), q.extent_hi, 100.0)
    u = rng.uniform(lo, hi, size=(50, 3))
    # move each sample onto the named surface along the local w (or u) axis by solving f = 0
    x = q.to_eye(u)
    grad = q.gradient(x)
    scale = np.linalg.norm(grad, axis=1) * np.linalg.norm(x, axis=1) + 1.0
    assert np.all(np.abs(g.value(x) - q.value(x) * _ratio(g, q)) <= 1e-9 * scale)


def _ratio(g, q) -> float:
    """The classified equation may be a multiple of the named one; return that factor."""
    x0 = q.center + np.array([1.0, 2.0, 3.0])
    return float(g.value(x0) / q.value(x0))


@pytest.mark.parametrize(
    ("coeffs", "message"),
    [
        ({"a11": 0.0, "a22": 0.0, "a33": 0.0, "a44": 0.0}, "zero matrix"),
        ({"a11": 1.0, "a22": 1.0, "a33": 1.0, "a44": 1.0}, "no real points"),
        ({"a11": 1.0, "a22": 1.0, "a33": 1.0, "a44": 0.0}, "single real point"),
        ({"a11": 1.0, "a22": 1.0, "a44": 0.0}, "single real line"),
        ({"a11": 1.0, "a44": 0.0}, "double plane"),
        ({"a11": 1.0, "a22": 1.0, "a44": 1.0}, "no real points"),
        ({"a11": float("nan"), "a44": -1.0}, "finite"),
        ({"a11": float("inf"), "a44": -1.0}, "finite"),
    ],
)
def test_general_quadrics_without_a_surface_are_errors(coeffs, message) -> None:
    full = dict.fromkeys(
        ("a11", "a22", "a33", "a12", "a13", "a23", "a14", "a24", "a34", "a44"), 0.0
    )
    full.update(coeffs)
    with pytest.raises(GeometryError, match=message):
        classify_general(full)


def test_general_planar_kinds() -> None:
    full = dict.fromkeys(
        ("a11", "a22", "a33", "a12", "a13", "a23", "a14", "a24", "a34", "a44"), 0.0
    )
    assert classify_general({**full, "a34": 1.0, "a44": -2000.0}).kind == "plane"
    assert classify_general({**full, "a11": 1.0, "a22": -1.0}).kind == "intersecting_planes"
    assert classify_general({**full, "a11": 1.0, "a44": -100.0}).kind == "parallel_planes"


def test_general_paraboloid_vertex_and_clip() -> None:
    # z = 2400 + (x^2 + y^2) / 100 as a general quadric: x^2 + y^2 - 100 z + 240000 = 0
    full = dict.fromkeys(
        ("a11", "a22", "a33", "a12", "a13", "a23", "a14", "a24", "a34", "a44"), 0.0
    )
    q = make_general(
        {**full, "a11": 1.0, "a22": 1.0, "a34": -50.0, "a44": 240000.0}, {"z": (2400.0, 2600.0)}
    )
    assert q.kind == "elliptic_paraboloid"
    np.testing.assert_allclose(q.center, [0, 0, 2400], atol=1e-9)
    assert q.clip is not None and q.clip.frame == "eye"


@pytest.mark.parametrize(
    ("kind", "kwargs", "message"),
    [
        ("ellipsoid", {"semi_axes": [80, -60, 50]}, "positive"),
        ("ellipsoid", {"semi_axes": [80, 60]}, "needs 3"),
        ("sphere", {"semi_axes": [float("nan")]}, "positive and finite"),
        ("elliptic_paraboloid", {"semi_axes": [80, 60]}, "depth_scale_px"),
        ("ellipsoid", {"semi_axes": [80, 60, 50], "translate": [0, 0, float("inf")]}, "finite"),
        ("ellipsoid", {"semi_axes": [80, 60, 50], "clip": {"w": (10, 5)}}, "lo < hi"),
        (
            "ellipsoid",
            {"semi_axes": [80, 60, 50], "clip": {"w": (60, 70)}},
            "no point of the surface",
        ),
        ("cube", {"semi_axes": [1]}, "unknown surface type"),
    ],
)
def test_impossible_named_surfaces_are_errors(kind, kwargs, message) -> None:
    with pytest.raises(GeometryError, match=message):
        make_surface(kind, **kwargs)


def test_extent_boxes_of_clipped_unbounded_types() -> None:
    h = make_surface(
        "hyperboloid_one_sheet", semi_axes=[60, 60, 80], translate=[0, 0, 0], clip={"w": (-80, 80)}
    )
    # at |w| = c the radius is a sqrt(2)
    np.testing.assert_allclose(h.extent_hi, [60 * math.sqrt(2), 60 * math.sqrt(2), 80], rtol=1e-12)
    p = make_surface("elliptic_paraboloid", semi_axes=[80, 60], depth_scale=100.0, translate=[0, 0, 0],
                     clip={"w": (0, 100)})  # fmt: skip
    np.testing.assert_allclose(p.extent_hi, [80, 60, 100], rtol=1e-12)
    np.testing.assert_allclose(p.extent_lo, [-80, -60, 0], rtol=1e-12)
    c = make_surface("elliptic_cylinder", semi_axes=[80, 50], translate=[0, 0, 0])
    assert not c.is_bounded()
    assert set(SURFACE_TYPES) >= {"sphere", "parabolic_cylinder"}
