"""The float64 reference kernel against mpmath (60 digits) on every type and stiff case.

Tolerances (issue 2): normals within 1e-6 degrees, t within 1e-9 relative, slant/tilt within
1e-6 degrees, hit/miss identical except within 1e-3 px of a silhouette or clip edge. Float64
carries 16 digits; the robust kernel's error on these cases is a few ulps of the geometry, so
these bounds leave a margin of 1e3 or more while still failing the textbook formula where it
breaks.
"""

from __future__ import annotations

import zlib
from dataclasses import replace

import numpy as np
import pytest

from quadprobe.benchmarks.cases import (
    ALL_CASES,
    FAR,
    LAB,
    Case,
    sample_gbuffer_pixels,
    sample_pixels,
)
from quadprobe.stimuli import truth
from quadprobe.stimuli.orientation import slant_tilt_axis, slant_tilt_view
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.tracer import SceneTracer, render_gbuffer

NORMAL_TOL_DEG = 1e-6
T_REL_TOL = 1e-9
ANGLE_TOL_DEG = 1e-6


#: Seen orthographically, two cases show nothing: the sphere translated 2e5 px sideways is off
#: screen, and the cylinder along the line of sight is met by no ray parallel to its axis.
ORTHO_CASES = [c for c in ALL_CASES if c.name not in ("huge_translation", "cylinder_axial")]


@pytest.mark.parametrize("case", ALL_CASES, ids=lambda c: c.name)
def test_reference_matches_mpmath(case: Case) -> None:
    _check_against_mpmath(case, "perspective")


@pytest.mark.parametrize("case", ORTHO_CASES, ids=lambda c: c.name)
def test_reference_matches_mpmath_orthographic(case: Case) -> None:
    """The same tolerances hold for parallel rays: the origin shift carries over with t0 -> 1."""
    _check_against_mpmath(case, "orthographic")


def test_orthographic_sphere_by_hand() -> None:
    """A sphere of radius r at depth Z seen along parallel rays: z = Z - sqrt(r^2 - x^2 - y^2)
    at (x, y) = (X - cx, cy - Y), t = z / z_p, normal (x, y, z - Z) / r; slant in both
    conventions is asin(hypot(x, y) / r) (the line of sight is the axis everywhere)."""
    r, Z = 200.0, 3000.0
    q = Case("s", LAB, "sphere", {"semi_axes": [r], "translate": [0, 0, Z]}).quadric()
    scene = Scene("s", (SceneSurface(q),), projection="orthographic")
    g = render_gbuffer(scene, LAB)
    cx, cy = LAB.axis_px
    jj, ii = np.nonzero(g.full("hit"))
    x, y = ii + 0.5 - cx, cy - (jj + 0.5)
    # the disc of radius r about the axis, and nothing else
    assert np.all(x * x + y * y <= r * r)
    assert len(ii) == pytest.approx(np.pi * r * r, rel=0.01)
    z = Z - np.sqrt(r * r - x * x - y * y)
    np.testing.assert_allclose(g.full("t")[jj, ii], z / LAB.z_p, rtol=1e-12)
    np.testing.assert_allclose(
        g.full("point")[jj, ii], np.stack([x, y, z], -1), rtol=1e-12, atol=1e-9
    )
    n = np.stack([x, y, z - Z], -1) / r
    np.testing.assert_allclose(g.full("normal")[jj, ii], n, atol=1e-12)
    slant = np.degrees(np.arcsin(np.hypot(x, y) / r))
    inner = slant < 80  # arcsin loses digits near 90 degrees; the atan2 of the kernel does not
    np.testing.assert_allclose(g.full("slant_deg")[jj, ii][inner], slant[inner], atol=1e-9)
    # the two conventions' formulas differ, so they agree to rounding (1e-12 deg), not bits
    np.testing.assert_allclose(
        g.full("slant_deg")[jj, ii], g.full("slant_axis_deg")[jj, ii], rtol=0, atol=1e-12
    )


def _check_against_mpmath(case: Case, projection: str) -> None:
    rng = np.random.default_rng(zlib.crc32(case.name.encode()))  # hash() is salted per process
    scene = Scene(case.name, (SceneSurface(case.quadric()),), projection=projection)  # type: ignore[arg-type]
    camera = scene.camera_of(case.camera)
    case = replace(case, camera=camera)
    px, py = sample_gbuffer_pixels(render_gbuffer(scene, camera), rng)
    tracer = SceneTracer(scene, camera)
    hits = tracer.trace(px, py, shading=False)
    ts = case.truth()
    worst_n = worst_t = worst_a = 0.0
    compared = 0
    for m in range(len(px)):
        th = truth.hit(ts, case.camera, px[m], py[m])
        got = hits.surface[m] >= 0
        if (th is not None) != got:
            assert truth.near_edge(ts, case.camera, px[m], py[m]), (
                f"{case.name}: hit/miss differs at ({px[m]}, {py[m]}) away from any edge "
                f"(truth {'hit' if th else 'miss'})"
            )
            continue
        if th is None:
            continue
        n = np.array([hits.normal[i][m] for i in range(3)])
        if np.isnan(th.normal[0]):  # the ray passes through a cone's apex: no normal exists
            assert np.all(np.isnan(n)), f"{case.name}: a normal where none exists"
            continue
        compared += 1
        worst_n = max(worst_n, truth.angle_deg(n, th.normal))
        worst_t = max(worst_t, truth.relative_error(hits.t[m], th.t))
        d = np.array([hits.direction[i][m] for i in range(3)])
        np.testing.assert_allclose(hits.point(m), np.array(th.point, dtype=float), rtol=T_REL_TOL)
        sv, tv = slant_tilt_view(n, d)
        st, tt = slant_tilt_view(np.array(th.normal), d)
        sa, ta = slant_tilt_axis(n)
        sat, tat = slant_tilt_axis(np.array(th.normal))
        worst_a = max(worst_a, abs(float(sv - st)), abs(float(sa - sat)))
        for a, b in ((tv, tt), (ta, tat)):
            if np.isfinite(b) and np.isfinite(a):
                worst_a = max(worst_a, abs((float(a - b) + 180) % 360 - 180))
    assert compared >= 10, f"{case.name}: only {compared} hits compared"
    assert worst_n <= NORMAL_TOL_DEG, f"{case.name}: normal error {worst_n:.3g} deg"
    assert worst_t <= T_REL_TOL, f"{case.name}: t relative error {worst_t:.3g}"
    assert worst_a <= ANGLE_TOL_DEG, f"{case.name}: slant/tilt error {worst_a:.3g} deg"


def test_asymptote_ray_has_exact_zero_a() -> None:
    """The asymptote case really exercises a = 0: the ray through (1585, 539) is exactly parallel."""
    case = next(c for c in ALL_CASES if c.name == "asymptote_a0")
    q = case.quadric()
    d = FAR.ray_directions(np.array(1585), np.array(539))
    dl = d @ q.rotation
    assert float(dl @ q.A @ dl) == 0.0
    hits = SceneTracer(Scene("a", (SceneSurface(q),)), FAR).trace(
        np.array([1585.5]), np.array([539.5])
    )
    th = truth.hit(case.truth(), FAR, 1585.5, 539.5)
    assert th is not None and hits.surface[0] == 0
    assert truth.relative_error(hits.t[0], th.t) <= T_REL_TOL


@pytest.mark.parametrize("name", ["far_sphere_1e4", "pancake_1e3", "huge_translation"])
def test_textbook_float64_fails_the_stiff_cases(name: str) -> None:
    """The stiff cases are stiff: Eq. 6 on the homogeneous Q misses the normal tolerance by 10x."""
    case = next(c for c in ALL_CASES if c.name == name)
    px, py = sample_pixels(case, np.random.default_rng(7))
    scene = Scene(name, (SceneSurface(case.quadric()),))
    hits = SceneTracer(scene, case.camera, method="textbook").trace(px, py, shading=False)
    ts = case.truth()
    worst = 0.0
    for m in range(len(px)):
        th = truth.hit(ts, case.camera, px[m], py[m])
        if th is None or hits.surface[m] < 0:
            continue
        worst = max(worst, truth.angle_deg([hits.normal[i][m] for i in range(3)], th.normal))
    assert worst > 10 * NORMAL_TOL_DEG


@pytest.mark.parametrize(
    "case", [c for c in ALL_CASES if c.kind in ("sphere", "ellipsoid")], ids=lambda c: c.name
)
def test_screen_bounds_contain_every_hit_and_are_tight_for_ellipsoids(case: Case) -> None:
    """Culling never loses a pixel; for an ellipsoid seen from outside the bounds are exact.

    Exact up to the one-pixel margin: each side lies within 2 px of the outermost hit pixel,
    for surfaces at least a pixel thick (a 0.4 px needle's tip falls between pixel centres).
    """
    from quadprobe.stimuli.prepare import screen_bounds

    q = case.quadric()
    bounds = screen_bounds(q, case.camera)
    scene = Scene(case.name, (SceneSurface(q),))
    # trace a margin of 40 px around the bounds (or the whole screen) with culling disabled
    i_lo, i_hi, j_lo, j_hi = bounds
    pad = 40
    ii, jj = np.meshgrid(
        np.arange(max(0, i_lo - pad), min(case.camera.width, i_hi + pad)),
        np.arange(max(0, j_lo - pad), min(case.camera.height, j_hi + pad)),
    )
    tracer = SceneTracer(scene, case.camera)
    object.__setattr__(tracer.prepared[0], "bounds", (0, case.camera.width, 0, case.camera.height))
    hits = tracer.trace(ii.ravel() + 0.5, jj.ravel() + 0.5, shading=False)
    hit = hits.surface >= 0
    hx, hy = ii.ravel()[hit], jj.ravel()[hit]
    assert hx.min() >= i_lo and hx.max() < i_hi and hy.min() >= j_lo and hy.max() < j_hi
    eye_outside = float(q.value(np.zeros(3))) > 0
    thick = min(case.spec["semi_axes"]) >= 1.0  # type: ignore[type-var]
    if eye_outside and thick and bounds != (0, case.camera.width, 0, case.camera.height):
        assert hx.min() - i_lo <= 2 and i_hi - 1 - hx.max() <= 2
        assert hy.min() - j_lo <= 2 and j_hi - 1 - hy.max() <= 2


def test_gbuffer_keeps_the_nearest_of_several_surfaces() -> None:
    """Two overlapping spheres and a clipped hyperboloid: each pixel shows the nearest hit."""
    from quadprobe.benchmarks.cases import LAB, _c

    cases = [
        _c("a", "sphere", semi_axes=[150], translate=[-60, 0, 2400]),
        _c("b", "sphere", semi_axes=[120], translate=[80, 30, 2200]),
        _c("c", "hyperboloid_one_sheet", semi_axes=[60, 60, 80], rotate_deg=[("x", 90)],
           translate=[0, -40, 2000], clip={"w": (-100, 100)}),
    ]  # fmt: skip
    scene = Scene("three", tuple(SceneSurface(c.quadric()) for c in cases))
    g = render_gbuffer(scene, LAB)
    surf, t = g.full("surface"), g.full("t")
    rng = np.random.default_rng(5)
    ys, xs = np.nonzero(g.full("hit"))
    assert set(np.unique(surf[ys, xs])) == {0, 1, 2}
    for m in rng.choice(len(xs), size=60, replace=False):
        px, py = xs[m] + 0.5, ys[m] + 0.5
        hits = [truth.hit(c.truth(), LAB, px, py) for c in cases]
        ts = [float(h.t) if h is not None else np.inf for h in hits]
        nearest = int(np.argmin(ts))
        if (
            sorted(ts)[1] - ts[nearest] > 1e-9 * ts[nearest]
        ):  # not a tie along an intersection curve
            assert surf[ys[m], xs[m]] == nearest
            assert abs(t[ys[m], xs[m]] - ts[nearest]) <= T_REL_TOL * ts[nearest]
