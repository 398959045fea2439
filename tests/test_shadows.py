"""Cast shadows: both kernels against an independent float64 shadow-ray test.

The independent test takes each hit point of the float64 reference's G-buffer and intersects
the ray x + u l towards the light with every surface's homogeneous 4 x 4 form in the eye frame
(no local frames, no shifts): a root with u > START (and below the light, for a point light)
that is inside the surface's clip blocks the light. Its own surface's root at the start is
excluded by START = 1e-6 px, far above the hit's position error (about 1e-13 relative, so
1e-9 px at these distances) and far below any real occluder's distance. Pixels where the test
changes within EDGE_PX of the pixel centre (a shadow's edge, the terminator, a silhouette) are
not compared: there the answer depends on the last bits of the geometry in any precision.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from quadprobe.benchmarks.cases import LAB
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.geometry import Quadric, make_general, make_surface
from quadprobe.stimuli.scene import Light, Scene, SceneSurface
from quadprobe.stimuli.shading import light_towards
from quadprobe.stimuli.tracer import SceneTracer, render_gbuffer

START = 1e-6
#: Image distance (px) within which a pixel counts as on a shadow's edge.
EDGE_PX = 0.05


def floor_plane(y: float, clip: dict[str, tuple[float, float]]) -> Quadric:
    """The plane y = const of the eye frame (2 a24 y + a44 = 0), clipped in the eye frame."""
    coeffs = dict.fromkeys(("a11", "a22", "a33", "a12", "a13", "a23", "a14", "a34"), 0.0)
    return make_general({**coeffs, "a24": 0.5, "a44": -y}, clip)


def independent_shadow(scene: Scene, x: np.ndarray) -> np.ndarray:
    """Return whether eye-frame points x (N, 3) are in cast shadow, by the homogeneous forms."""
    lv, _ = light_towards(scene.light, x)
    lv = np.array(lv, dtype=np.float64)
    out = np.zeros(len(x), dtype=bool)
    for s in scene.surfaces:
        Q = s.quadric.homogeneous
        A, q, c0 = Q[:3, :3], Q[:3, 3], Q[3, 3]
        a = np.einsum("ni,ij,nj->n", lv, A, lv)
        b = np.einsum("ni,ni->n", lv, x @ A.T + q)
        c = np.einsum("ni,ij,nj->n", x, A, x) + 2 * x @ q + c0
        with np.errstate(divide="ignore", invalid="ignore"):
            disc = b * b - a * c
            r = np.sqrt(np.where(disc >= 0, disc, np.nan))
            roots = [(-b - r) / a, (-b + r) / a]
            linear = a == 0
            roots.append(np.where(linear & (b != 0), -c / (2 * b), np.nan))
        for u in roots:
            ok = u > START
            if scene.light.is_point:
                ok &= u < 1
            u = np.where(np.isfinite(u), u, 0.0)
            pts = x + u[:, None] * lv
            out |= ok & s.quadric.inside_clip(pts)
    return out


def compare(scene: Scene, camera: Camera, g) -> tuple[int, int]:
    """Return (pixels compared, pixels that differ away from an edge) of a G-buffer's shadows."""
    hit = g.full("hit")
    jj, ii = np.nonzero(hit)
    tracer = SceneTracer(scene, camera)

    def at(dx: float, dy: float) -> tuple[np.ndarray, np.ndarray]:
        h = tracer.trace(ii + 0.5 + dx, jj + 0.5 + dy, shading=False)
        pts = np.stack([h.point(m) for m in range(len(ii))]) if len(ii) else np.zeros((0, 3))
        return h.surface, independent_shadow(scene, np.nan_to_num(pts))

    surf0, want = at(0.0, 0.0)
    edge = np.zeros(len(ii), dtype=bool)
    for dx, dy in ((EDGE_PX, 0), (-EDGE_PX, 0), (0, EDGE_PX), (0, -EDGE_PX)):
        surf, other = at(dx, dy)
        edge |= (other != want) | (surf != surf0)
    got = g.full("shadowed")[jj, ii]
    wrong = (got != want) & ~edge
    return int((~edge).sum()), int(wrong.sum())


def plane_and_ellipsoid(light: Light) -> Scene:
    floor = floor_plane(-200.0, {"x": (-700.0, 700.0), "z": (1800.0, 3600.0)})
    egg = make_surface("ellipsoid", semi_axes=[160.0, 90.0, 120.0], rotate_deg=[("z", 20.0)],
                       translate=[40.0, -60.0, 2600.0])  # fmt: skip
    return Scene("floor", (SceneSurface(floor), SceneSurface(egg)), light)


def saddle(light: Light) -> Scene:
    q = make_surface("hyperbolic_paraboloid", semi_axes=[150.0, 150.0], depth_scale=100.0,
                     rotate_deg=[("x", -50.0)], translate=[0.0, 0.0, 2400.0],
                     clip={"u": (-260.0, 260.0), "v": (-260.0, 260.0)})  # fmt: skip
    return Scene("saddle", (SceneSurface(q),), light)


def throat(light: Light) -> Scene:
    """A hyperboloid of one sheet, its axis vertical, open at both ends, lit from inside."""
    q = make_surface("hyperboloid_one_sheet", semi_axes=[120.0, 120.0, 150.0],
                     rotate_deg=[("x", 90.0), ("x", 25.0)], translate=[0.0, 0.0, 2600.0],
                     clip={"w": (-220.0, 220.0)})  # fmt: skip
    return Scene("throat", (SceneSurface(q),), light)


def half_egg_over_floor(light: Light) -> Scene:
    """The cut-away half of a clipped ellipsoid casts nothing: its shadow is the half's."""
    floor = floor_plane(-200.0, {"x": (-700.0, 700.0), "z": (1800.0, 3600.0)})
    egg = make_surface("ellipsoid", semi_axes=[160.0, 90.0, 120.0], rotate_deg=[("y", 30.0)],
                       translate=[0.0, -40.0, 2600.0], clip={"u": (-160.0, 20.0)})  # fmt: skip
    return Scene("half", (SceneSurface(floor), SceneSurface(egg)), light)


SCENES = {
    "plane and ellipsoid, distant light": lambda: plane_and_ellipsoid(
        Light(slant_deg=60.0, tilt_deg=100.0, cast_shadows=True)
    ),
    "plane and ellipsoid, point light": lambda: plane_and_ellipsoid(
        Light(position_px=(-300.0, 400.0, 2300.0), cast_shadows=True, falloff_reference_px=600.0)
    ),
    "saddle shadowing itself": lambda: saddle(
        Light(slant_deg=75.0, tilt_deg=10.0, cast_shadows=True)
    ),
    # off the axis, inside the waist (f < 0 there): the inner wall seen through the lower
    # opening is lit, except where the waist itself stands between it and the light
    "point light in a hyperboloid's throat": lambda: throat(
        Light(position_px=(90.0, 60.0, 2600.0), cast_shadows=True)
    ),
    "clipped ellipsoid over a plane": lambda: half_egg_over_floor(
        Light(slant_deg=50.0, tilt_deg=80.0, cast_shadows=True)
    ),
    "plane and ellipsoid, orthographic": lambda: replace(
        plane_and_ellipsoid(Light(slant_deg=60.0, tilt_deg=100.0, cast_shadows=True)),
        projection="orthographic",
    ),
}


@pytest.mark.parametrize("name", list(SCENES))
def test_reference_shadows_match_an_independent_shadow_ray_test(name: str) -> None:
    scene = SCENES[name]()
    g = render_gbuffer(scene, LAB)
    compared, wrong = compare(scene, LAB, g)
    shadowed = int(g.full("shadowed").sum())
    assert compared > 10000 and shadowed > 1000, (compared, shadowed)
    assert wrong == 0, f"{wrong} of {compared} pixels differ away from a shadow's edge"


def test_a_closed_convex_surface_shadows_only_its_side_away_from_the_light() -> None:
    """Alone, an ellipsoid casts no shadow on its lit side: its shadow is exactly where its
    visible normal faces away from the light (n . l < 0), away from the terminator."""
    egg = make_surface("ellipsoid", semi_axes=[160.0, 90.0, 120.0], rotate_deg=[("z", 20.0)],
                       translate=[40.0, -60.0, 2600.0])  # fmt: skip
    light = Light(slant_deg=80.0, tilt_deg=30.0, cast_shadows=True)
    g = render_gbuffer(Scene("egg", (SceneSurface(egg),), light), LAB)
    hit = g.full("hit")
    lv, _ = light_towards(light, g.full("point")[hit])
    n_dot_l = np.sum(g.full("normal")[hit] * lv, axis=-1)
    clear = np.abs(n_dot_l) > 1e-6
    np.testing.assert_array_equal(g.full("shadowed")[hit][clear], (n_dot_l < 0)[clear])
    assert (n_dot_l < 0).sum() > 1000 and (n_dot_l > 0).sum() > 1000


@pytest.fixture(scope="module")
def gl():
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.renderer import GLRenderer

    context = headless_context()
    yield GLRenderer(context.ctx)
    context.release()


@pytest.mark.gl
@pytest.mark.parametrize("precision", ["fp64", "fp32"])
@pytest.mark.parametrize("name", list(SCENES))
def test_glsl_shadows_match_the_independent_test_and_the_reference(gl, name, precision) -> None:
    """Both precisions of the GLSL kernel: `shadowed` as the independent test away from edges;
    the luminance as the reference's within float32 rounding where both agree on the shadow
    (float64) or within 1e-4 (float32, whose normals differ by up to 0.01 degrees)."""
    scene = SCENES[name]()
    ref = render_gbuffer(scene, LAB)
    got = gl.gbuffer(scene, LAB, precision=precision)
    compared, wrong = compare(scene, LAB, got)
    assert compared > 10000 and wrong == 0, (compared, wrong)
    same = (got.full("shadowed") == ref.full("shadowed")) & got.full("hit") & ref.full("hit")
    lum_err = np.abs(got.full("luminance") - ref.full("luminance"))[same]
    assert lum_err.max() <= (1e-6 if precision == "fp64" else 1e-4)


@pytest.mark.gl
def test_a_scene_without_shadows_draws_as_before(gl) -> None:
    """cast_shadows: false leaves the kernel and its image exactly as without the option."""
    from quadprobe.stimuli.colour import DisplayEncoding

    lit = SCENES["plane and ellipsoid, distant light"]()
    plain = replace(lit, light=replace(lit.light, cast_shadows=False))
    enc = DisplayEncoding("sRGB")
    a = gl.image(plain, LAB, enc).codes
    b = gl.image(lit, LAB, enc).codes
    assert (a != b).sum() > 500  # the shadow darkens the floor
    g = gl.gbuffer(plain, LAB, precision="fp32")
    assert g.shadowed is None and not g.full("shadowed").any()


def test_each_eye_sees_the_same_light_and_shadow_on_a_surface_point() -> None:
    """A stereo eye's view moves the point light with the surfaces: a point of the scene has
    one luminance and one shadow for both eyes (Lambertian shading does not depend on the eye)."""
    from quadprobe.stimuli.stereo import eye_view

    scene = SCENES["plane and ellipsoid, point light"]()
    screen = LAB
    half = 60.0
    seen = {}
    for eye in ("left", "right"):
        view = eye_view(scene, screen, eye, half)
        tracer = SceneTracer(view.scene, view.camera)
        # cyclopean points on the floor and on the ellipsoid, seen through this eye
        pts = np.array([[40.0, -200.0, 2450.0], [300.0, -200.0, 2900.0], [40.0, -60.0, 2480.0]])
        xy = view.camera.project(pts - view.position)
        hits = tracer.trace(xy[:, 0], xy[:, 1])
        seen[eye] = (hits.luminance, hits.shadowed)
    np.testing.assert_allclose(seen["left"][0], seen["right"][0], rtol=1e-9)
    np.testing.assert_array_equal(seen["left"][1], seen["right"][1])


def test_bad_lights_and_projections_are_refused_with_one_line_each(tmp_path) -> None:
    """A point light with a direction, a falloff without a point light, an orthographic
    scene on a stereo display: each refused at its line and key."""
    from tests.cli_run import DEMO, run

    ROOT = DEMO.parent.parent

    text = DEMO.read_text()
    cases = {
        "light: {position_px: [0, 500, 2000], slant_deg: 30}": "has no direction: remove slant_deg",
        "light: {falloff_reference_px: 500}": "falloff_reference_px is for a point light",
    }
    for light, message in cases.items():
        bad = tmp_path / "bad.yaml"
        bad.write_text(text.replace("    light: {slant_deg: 30, tilt_deg: 135, ambient: 0.1, "
                                    "intensity: 0.9}", f"    {light}", 1))  # fmt: skip
        assert bad.read_text() != text
        code, _, err = run("validate", str(bad))
        assert code == 2 and message in err and "bad.yaml:" in err, err
    stereo = (ROOT / "experiments" / "stereo.yaml").read_text()
    ortho = tmp_path / "ortho.yaml"
    ortho.write_text(
        stereo.replace("  - id: egg\n", "  - id: egg\n    projection: orthographic\n", 1)
    )
    assert ortho.read_text() != stereo
    code, _, err = run("validate", str(ortho))
    assert code == 2 and "stereo needs perspective" in err and "projection" in err, err
