"""Probes by orientation (Eq. 9-11) and by pixel, on every surface type and stiff case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadprobe.benchmarks.cases import ALL_CASES, LAB, Case
from quadprobe.stimuli.geometry import make_surface
from quadprobe.stimuli.orientation import normal_from_slant_tilt_axis, visible_normal
from quadprobe.stimuli.probes import (
    ProbeError,
    resolve_normal,
    resolve_pixel,
    tangent_scale_squared,
)
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.tracer import SceneTracer, render_gbuffer
from quadprobe.stimuli.truth import angle_deg

#: Issue 2: every orientation probe's point has the requested visible normal within 1e-8 deg.
PROBE_NORMAL_TOL_DEG = 1e-8


def _tracer(*quadrics):
    return SceneTracer(Scene("s", tuple(SceneSurface(q) for q in quadrics)), LAB)


@pytest.mark.parametrize("case", ALL_CASES, ids=lambda c: c.name)
def test_orientation_probe_round_trip(case: Case) -> None:
    """Take the normal the G-buffer shows at a pixel; the probe for it returns that point."""
    q = case.quadric()
    scene = Scene(case.name, (SceneSurface(q),))
    tracer = SceneTracer(scene, case.camera)
    g = render_gbuffer(scene, case.camera)
    ys, xs = np.nonzero(g.hit & np.isfinite(g.normal[..., 0]))
    rng = np.random.default_rng(3)
    for m in rng.choice(len(xs), size=min(6, len(xs)), replace=False):
        n = g.normal[ys[m], xs[m]]
        pixel = (xs[m] + g.window[0] + 0.5, ys[m] + g.window[2] + 0.5)
        p = resolve_normal(tracer, 0, n, near_px=pixel)
        got = visible_normal(q.gradient(p.point), p.point)
        assert angle_deg(got, n) <= PROBE_NORMAL_TOL_DEG
        # the probe point lies on the surface: |f| relative to |grad f| |x| at rounding level
        assert abs(float(q.value(p.point))) <= 1e-9 * float(
            np.linalg.norm(q.gradient(p.point))
        ) * np.linalg.norm(p.point)
        # the same point as the pixel's (unique for closed surfaces, nearest the hint on lines)
        assert math.dist(p.image_xy, pixel) <= 1e-6


def test_eq9_equals_eq10_for_ellipsoids() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        axes = rng.uniform(10, 500, 3)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        Q = np.diag([*(1 / axes**2), -1.0])
        r2_eq9 = tangent_scale_squared(Q, n)
        r2_eq10 = 1.0 / float(np.sum(n**2 * axes**2))  # Eq. 10 with a_ii = 1 / axis^2
        assert r2_eq9 == pytest.approx(r2_eq10, rel=1e-12)


def test_eq9_holds_on_the_translated_rotated_matrix() -> None:
    """D1 = R^2 D2 with the full (rotated, translated) Q gives the R of the centred form."""
    q = make_surface(
        "ellipsoid",
        semi_axes=[80, 60, 50],
        rotate_deg=[("z", 30), ("x", 10)],
        translate=[20, -10, 600],
    )
    n = normal_from_slant_tilt_axis(35.0, 120.0)
    Qc = np.zeros((4, 4))
    Qc[:3, :3] = q.rotation @ q.A @ q.rotation.T
    Qc[3, 3] = -1.0
    # the full Q's R^2 is (b^T A^-1 b - c) / n^T A^-1 n; with x0 = centre it equals the centred one
    assert tangent_scale_squared(q.homogeneous, n) == pytest.approx(
        tangent_scale_squared(Qc, n), rel=1e-9
    )


def test_probe_on_the_visible_front_of_an_ellipsoid() -> None:
    """Slant 0 on a centred sphere on the axis is the point nearest the eye."""
    q = make_surface("sphere", semi_axes=[100], translate=[0, 0, 2400])
    p = resolve_normal(_tracer(q), 0, normal_from_slant_tilt_axis(0.0, 0.0))
    np.testing.assert_allclose(p.point, [0, 0, 2300], atol=1e-9)
    assert p.image_xy == pytest.approx((960.0, 540.0), abs=1e-9)


def test_cylinder_needs_a_hint() -> None:
    q = make_surface("elliptic_cylinder", semi_axes=[80, 50], rotate_deg=[("x", 90)], translate=[0, 0, 2400],
                     clip={"w": (-200, 200)})  # fmt: skip
    n = normal_from_slant_tilt_axis(30.0, 0.0)
    with pytest.raises(ProbeError, match="near_px"):
        resolve_normal(_tracer(q), 0, n)
    p = resolve_normal(_tracer(q), 0, n, near_px=(1000.0, 500.0))
    assert angle_deg(visible_normal(q.gradient(p.point), p.point), n) <= PROBE_NORMAL_TOL_DEG


@pytest.mark.parametrize(
    ("normal", "message"),
    [
        (normal_from_slant_tilt_axis(120.0, 0.0), "facing away"),  # tips away from the eye
    ],
)
def test_invisible_orientation_says_why(normal, message) -> None:
    q = make_surface("sphere", semi_axes=[100], translate=[0, 0, 2400])
    with pytest.raises(ProbeError, match=message):
        resolve_normal(_tracer(q), 0, normal)


def test_occluded_probe_names_the_occluder() -> None:
    back = make_surface("sphere", semi_axes=[100], translate=[0, 0, 2400])
    front = make_surface("sphere", semi_axes=[150], translate=[0, 0, 1500])
    with pytest.raises(ProbeError, match="occluded by surface 1"):
        resolve_normal(_tracer(back, front), 0, normal_from_slant_tilt_axis(0.0, 0.0))


def test_clipped_probe_says_clipped() -> None:
    q = make_surface("hyperboloid_one_sheet", semi_axes=[60, 60, 80], rotate_deg=[("x", 90)], translate=[0, 0, 2400],
                     clip={"w": (-50, 50)})  # fmt: skip
    # normals tipped 30 deg up occur at |w| = 96 (w/c = 1.2 where (a/c) tanh-like ratio = tan 30), beyond 50
    with pytest.raises(ProbeError, match="clipped"):
        resolve_normal(_tracer(q), 0, normal_from_slant_tilt_axis(30.0, 90.0))


def test_no_such_orientation() -> None:
    q = make_surface(
        "elliptic_cylinder", semi_axes=[80, 50], translate=[0, 0, 2400], clip={"w": (-200, 200)}
    )
    # axis along z: normals must be perpendicular to z, slant 0 (along z) is impossible
    with pytest.raises(ProbeError, match="perpendicular to its axis"):
        resolve_normal(_tracer(q), 0, normal_from_slant_tilt_axis(0.0, 0.0), near_px=(960, 540))


def test_pixel_probe_and_miss() -> None:
    q = make_surface("sphere", semi_axes=[100], translate=[0, 0, 2400])
    p = resolve_pixel(_tracer(q), 960, 540)
    assert p.image_xy == (960.5, 540.5)
    assert abs(float(q.value(p.point))) < 1e-12
    with pytest.raises(ProbeError, match="background"):
        resolve_pixel(_tracer(q), 10, 10)
    with pytest.raises(ProbeError, match="outside"):
        resolve_pixel(_tracer(q), 5000, 10)


@pytest.mark.parametrize("factor", [1e-100, 1e-30, 1e30, 1e300])
def test_general_quadric_coefficients_are_scale_free(factor: float) -> None:
    """A sphere's coefficients times any factor describe the same sphere: the same class, the
    same points for the same probes (to rounding of the decimal inputs, 1e-15 relative, times
    the conditioning of the probe solve: 1e-9 relative is a wide margin)."""
    from quadprobe.stimuli.geometry import make_general

    base = {"a11": 1.0, "a22": 1.0, "a33": 1.0, "a12": 0.0, "a13": 0.0, "a23": 0.0,
            "a14": 10.0, "a24": -20.0, "a34": -2400.0, "a44": 10.0**2 + 20.0**2 + 2400.0**2 - 150.0**2}  # fmt: skip
    ref = make_general(base)
    scaled = make_general({k: v * factor for k, v in base.items()})
    assert scaled.kind == ref.kind == "sphere"
    for n in ([0.0, 0.0, -1.0], normal_from_slant_tilt_axis(40.0, 200.0)):
        a = resolve_normal(_tracer(ref), 0, np.asarray(n))
        b = resolve_normal(_tracer(scaled), 0, np.asarray(n))
        assert np.allclose(a.point, b.point, rtol=1e-9, atol=1e-9 * 2400)
    pa, pb = resolve_pixel(_tracer(ref), 960, 540), resolve_pixel(_tracer(scaled), 960, 540)
    assert np.allclose(pa.point, pb.point, rtol=1e-9) and np.allclose(
        pa.normal, pb.normal, atol=1e-12
    )
