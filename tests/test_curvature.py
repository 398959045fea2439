"""Principal curvatures, shape index and curvedness at a surface point, against hand-derived
values (docs/design.md section 3).

Convention: a curvature is positive where the surface bends away from the eye's side, as a cap
facing the eye does; the shape index is (2/pi) atan2(k1 + k2, k1 - k2) with k1 >= k2 (1 a cap,
0.5 a ridge, 0 a symmetric saddle, -0.5 a rut, -1 a cup) and the curvedness
sqrt((k1^2 + k2^2) / 2). The values are float64 eigenvalues of a 2 x 2 form computed from exact
inputs: 1e-12 relative covers their rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadprobe.stimuli.curvature import (
    CATEGORIES,
    category_of,
    principal_curvatures,
    shape_at,
    shape_index,
)
from quadprobe.stimuli.geometry import make_surface
from quadprobe.stimuli.orientation import visible_normal

REL = 1e-12


def at(q, local_point):
    """The eye-frame point of a local point, and the visible normal there (from the eye)."""
    x = q.to_eye(np.asarray(local_point, dtype=float))
    n = visible_normal(q.gradient(x), x)
    return x, n


def test_a_sphere_seen_from_outside_is_a_cap_of_curvature_one_over_r() -> None:
    q = make_surface("sphere", semi_axes=[200.0], translate=[30.0, -20.0, 2500.0])
    x, n = at(q, [0.0, 0.0, -200.0])  # the point facing the eye
    k1, k2 = principal_curvatures(q, x, n)
    assert k1 == pytest.approx(1 / 200, rel=REL) and k2 == pytest.approx(1 / 200, rel=REL)
    assert shape_index(k1, k2) == pytest.approx(1.0, abs=1e-15)
    assert category_of(shape_index(k1, k2)) == "cap"


def test_the_shape_at_a_point_of_a_cylinder_by_hand() -> None:
    """A cylinder of radius 120 facing the eye: k1 = 1/120, k2 = 0, so the shape index is
    (2/pi) atan2(1/120, 1/120) = 0.5 (a ridge) and the curvedness sqrt((1/120)^2 / 2)."""
    q = make_surface("elliptic_cylinder", semi_axes=[120.0, 120.0], rotate_deg=[("x", 90.0)],
                     translate=[0.0, 0.0, 2400.0], clip={"w": (-200.0, 200.0)})  # fmt: skip
    x, n = at(q, [0.0, -120.0, 0.0])
    shape = shape_at(q, x, n)
    assert shape.k1_per_px == pytest.approx(1 / 120, rel=REL) and abs(shape.k2_per_px) < 1e-15
    assert shape.shape_index == pytest.approx(0.5, abs=1e-12)
    assert shape.curvedness_per_px == pytest.approx(1 / (120 * math.sqrt(2)), rel=REL)
    assert shape.category == "ridge"


def test_a_sphere_seen_from_inside_is_a_cup() -> None:
    q = make_surface("sphere", semi_axes=[3000.0], translate=[0.0, 0.0, 500.0])
    x, n = at(q, [0.0, 0.0, 3000.0])  # the far wall, seen from the eye inside
    k1, k2 = principal_curvatures(q, x, n)
    assert k1 == pytest.approx(-1 / 3000, rel=REL) and k2 == pytest.approx(-1 / 3000, rel=REL)
    assert category_of(shape_index(k1, k2)) == "cup"


def test_an_ellipsoid_at_the_tip_of_an_axis() -> None:
    """At (a, 0, 0) of u^2/a^2 + v^2/b^2 + w^2/c^2 = 1 the curvatures are a / b^2, a / c^2."""
    a, b, c = 150.0, 100.0, 80.0
    q = make_surface("ellipsoid", semi_axes=[a, b, c], rotate_deg=[("y", 90.0), ("z", 20.0)],
                     translate=[0.0, 0.0, 3000.0])  # fmt: skip
    x, n = at(q, [a, 0.0, 0.0])
    k1, k2 = principal_curvatures(q, x, n)
    assert max(k1, k2) == pytest.approx(a / c**2, rel=REL)
    assert min(k1, k2) == pytest.approx(a / b**2, rel=REL)
    assert k1 >= k2


def test_a_cylinder_is_a_ridge_with_one_zero_curvature() -> None:
    q = make_surface("elliptic_cylinder", semi_axes=[120.0, 120.0], rotate_deg=[("x", 90.0)],
                     translate=[0.0, 0.0, 2400.0], clip={"w": (-200.0, 200.0)})  # fmt: skip
    x, n = at(q, [0.0, -120.0, 0.0])  # facing the eye
    k1, k2 = principal_curvatures(q, x, n)
    assert k1 == pytest.approx(1 / 120, rel=REL) and abs(k2) < 1e-15
    assert shape_index(k1, k2) == pytest.approx(0.5, abs=1e-12)
    assert category_of(0.5) == "ridge"


def test_a_saddle_at_its_vertex() -> None:
    """w = c (u^2/a^2 - v^2/b^2): curvatures 2c/a^2 and -2c/b^2 at the vertex, signed by the
    side the eye sees; equal magnitudes give shape index 0."""
    a, c = 150.0, 100.0
    q = make_surface("hyperbolic_paraboloid", semi_axes=[a, a], depth_scale=c,
                     translate=[0.0, 0.0, 2400.0], clip={"u": (-200, 200), "v": (-200, 200)})  # fmt: skip
    x, n = at(q, [0.0, 0.0, 0.0])
    k1, k2 = principal_curvatures(q, x, n)
    assert k1 == pytest.approx(2 * c / a**2, rel=REL) and k2 == pytest.approx(
        -2 * c / a**2, rel=REL
    )
    assert shape_index(k1, k2) == pytest.approx(0.0, abs=1e-15)
    assert category_of(0.0) == "saddle"


def test_categories_cover_the_index_and_flat_points_have_none() -> None:
    assert CATEGORIES == ("cup", "rut", "saddle", "ridge", "cap")
    cuts = {-1.0: "cup", -0.76: "cup", -0.74: "rut", -0.26: "rut", -0.24: "saddle",
            0.25: "saddle", 0.26: "ridge", 0.75: "ridge", 0.76: "cap", 1.0: "cap"}  # fmt: skip
    for s, want in cuts.items():
        assert category_of(s) == want, s
    assert math.isnan(shape_index(0.0, 0.0)) and category_of(math.nan) == "flat"


def test_the_probe_table_gives_the_shape_of_every_probe(tmp_path) -> None:
    """probes.csv: k1, k2, shape index, curvedness and category for every probe, as the
    engine computes them at the probe point."""
    import csv
    from pathlib import Path

    from tests.cli_run import DEMO, run

    out = tmp_path / "probes.csv"
    code, _, err = run("probes", str(DEMO), "--out", str(out))
    assert code == 0, err
    with out.open() as f:
        rows = list(csv.DictReader(f))
    egg = [r for r in rows if r["scene_id"] == "egg"]
    saddle = [r for r in rows if r["scene_id"] == "saddle"]
    assert egg and saddle
    for r in egg:  # an ellipsoid seen from outside: both curvatures positive, a cap or ridge
        assert float(r["k1_per_px"]) >= float(r["k2_per_px"]) > 0
        assert r["shape_category"] in ("cap", "ridge")
    for r in saddle:
        assert float(r["k1_per_px"]) > 0 > float(r["k2_per_px"])
        assert r["shape_category"] in ("saddle", "rut", "ridge")
    for r in rows:
        k1, k2 = float(r["k1_per_px"]), float(r["k2_per_px"])
        assert float(r["shape_index"]) == pytest.approx(shape_index(k1, k2), abs=1e-15)
        assert float(r["curvedness_per_px"]) == pytest.approx(math.hypot(k1, k2) / math.sqrt(2))
    assert (
        Path(out)
        .read_text()
        .splitlines()[0]
        .endswith("k1_per_px,k2_per_px,shape_index,curvedness_per_px,shape_category")
    )
