"""The display image by the compute shader (`COMPUTE`: several pixels per invocation, stored in
an image, the surfaces' rectangle blitted into the target) against the fragment shader.

Both run the same per-pixel arithmetic on the same uniforms, so every code value must be equal:
the comparison is exact, on scenes that between them switch on every feature of the kernel.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import moderngl
import numpy as np
import pytest

from quadprobe.benchmarks.cases import LAB, TYPE_CASES
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.colour import DisplayEncoding
from quadprobe.stimuli.geometry import make_general, make_surface
from quadprobe.stimuli.gl.context import headless_context
from quadprobe.stimuli.gl.program import Features, ProgramCache
from quadprobe.stimuli.gl.renderer import COMPUTE_FROM_RAYS, DISPLAY_PIXELS, WORKGROUP, GLRenderer
from quadprobe.stimuli.prepare import prepare_surface
from quadprobe.stimuli.scene import Light, Material, Scene, SceneSurface, Texture

pytestmark = pytest.mark.gl

SHADER = (
    Path(__file__).resolve().parent.parent / "stimuli" / "shaders" / "quadric.frag"
).read_text()
SRGB = DisplayEncoding("sRGB")


@pytest.fixture(scope="module")
def paths():
    context = headless_context()
    yield GLRenderer(context.ctx, display="compute"), GLRenderer(context.ctx, display="fragment")
    context.release()


def _one(q, **kw) -> Scene:
    return Scene("s", (SceneSurface(q, **kw),))


def _egg():
    return make_surface("ellipsoid", semi_axes=[300, 200, 150], rotate_deg=[("y", 25), ("x", 10)],
                        translate=[40, -30, 2400])  # fmt: skip


def _two_surfaces() -> Scene:
    q1 = make_surface("sphere", semi_axes=[200], translate=[-220, 0, 2400])
    q2 = make_surface("ellipsoid", semi_axes=[160, 120, 100], rotate_deg=[("y", 30)],
                      translate=[220, 0, 2400])  # fmt: skip
    return Scene("two", (
        SceneSurface(q1, Material(albedo=0.7, specular=0.4, shininess=25),
                     Texture("checker", 30.0, 0.4)),
        SceneSurface(q2, Material(albedo=0.9), Texture("dots", 25.0, 0.6, 6.0)),
    ), antialias=2)  # fmt: skip


def _shadowed(light: Light, projection: str = "perspective") -> Scene:
    # the plane y = -180 of the eye frame (2 a24 y + a44 = 0), clipped in the eye frame
    coeffs = dict.fromkeys(("a11", "a22", "a33", "a12", "a13", "a23", "a14", "a34"), 0.0)
    floor = make_general({**coeffs, "a24": 0.5, "a44": 180.0},
                         {"x": (-700.0, 700.0), "z": (1800.0, 3600.0)})  # fmt: skip
    egg = make_surface("ellipsoid", semi_axes=[160, 90, 120], rotate_deg=[("y", 30)],
                       translate=[0, -40, 2600])  # fmt: skip
    return Scene("shadow", (SceneSurface(floor), SceneSurface(egg)), light,
                 projection=projection)  # type: ignore[arg-type]  # fmt: skip


DOTS = Texture("random_dots", size_px=9.0, contrast=0.7, dot_radius_px=3.0, seed=11,
               lifetime_s=0.2, clock_s=0.7)  # fmt: skip
SUN = Light(slant_deg=60.0, tilt_deg=100.0, cast_shadows=True)
LAMP = Light(position_px=(-300.0, 400.0, 2300.0), cast_shadows=True, falloff_reference_px=600.0)

#: name: (scene, how it is drawn: precision, dither, method)
SCENES = {
    "rotated ellipsoid": (_one(_egg()), {}),
    "clipped hyperboloid (a type case)": (_one(TYPE_CASES[3].quadric()), {}),
    "two textured surfaces, specular, 2 x 2 rays": (_two_surfaces(), {}),
    "random dots with a lifetime": (_one(_egg(), texture=DOTS), {}),
    "cast shadows, distant light": (_shadowed(SUN), {}),
    "cast shadows, point light": (_shadowed(LAMP), {}),
    "orthographic": (replace(_one(_egg()), projection="orthographic"), {}),
    "dithered": (_one(_egg()), {"dither": True}),
    "float64": (_one(_egg()), {"precision": "fp64"}),
    "textbook solve": (_one(_egg()), {"method": "textbook"}),
}


@pytest.mark.parametrize("name", SCENES)
def test_the_compute_shader_draws_the_fragment_shaders_codes(paths, name: str) -> None:
    compute, fragment = paths
    scene, how = SCENES[name]
    a = compute.image(scene, LAB, SRGB, **how)
    b = fragment.image(scene, LAB, SRGB, **how)
    assert a.features.COMPUTE == DISPLAY_PIXELS and b.features.COMPUTE == 0
    assert (a.codes != SRGB.shader_code(np.array([scene.background_luminance]))[0]).any()
    np.testing.assert_array_equal(a.codes, b.codes)


def test_a_small_scene_after_a_large_one_leaves_nothing_behind(paths) -> None:
    """The compute shader's image is kept between draws; only the rectangle of the scene
    drawn is blitted, so a smaller scene's frame is background everywhere else."""
    compute, fragment = paths
    large = _one(make_surface("ellipsoid", semi_axes=[900, 500, 400], translate=[0, 0, 2400]))
    small = _one(make_surface("sphere", semi_axes=[60], translate=[-500, 250, 2400]))
    compute.image(large, LAB, SRGB)
    got = compute.image(small, LAB, SRGB).codes
    np.testing.assert_array_equal(got, fragment.image(small, LAB, SRGB).codes)
    bg = SRGB.shader_code(np.array([small.background_luminance]))[0]
    assert np.count_nonzero(got != bg) < 0.02 * got.size  # the sphere alone


def test_rectangles_of_odd_size_and_at_the_frames_edges(paths) -> None:
    """A rectangle whose width is no multiple of a workgroup's pixels, and surfaces cut by the
    frame's right and top edges: the dispatch's overhang changes nothing."""
    compute, fragment = paths
    camera = Camera(333, 211, 500.0)
    for q in (make_surface("sphere", semi_axes=[37], translate=[11, -7, 800]),
              make_surface("sphere", semi_axes=[120], translate=[170, 100, 700]),
              make_surface("ellipsoid", semi_axes=[400, 90, 60], rotate_deg=[("z", 20)],
                           translate=[-150, 60, 900])):  # fmt: skip
        scene = _one(q)
        np.testing.assert_array_equal(compute.image(scene, camera, SRGB).codes,
                                      fragment.image(scene, camera, SRGB).codes)  # fmt: skip


def test_a_target_larger_than_the_image(paths) -> None:
    """Drawn into a larger target (as a window larger than the image), the image sits at the
    target's bottom left in both paths, and the rest is the background."""
    compute, fragment = paths
    ctx = compute.ctx
    scene = _one(_egg())
    camera = Camera(640, 480, 1200.0)
    frames = []
    for renderer in (compute, fragment):
        with ctx:
            fbo = ctx.simple_framebuffer((640 + 37, 480 + 23), components=4)
            fbo.use()
            fbo.clear(1.0, 0.0, 0.0, 1.0)
        renderer.draw_image(scene, camera, SRGB, fbo)
        with ctx:
            frames.append(np.frombuffer(fbo.read(components=4), np.uint8).copy())
            fbo.release()
    np.testing.assert_array_equal(frames[0], frames[1])


def test_auto_draws_large_images_by_the_compute_shader_and_small_ones_by_fragments(
    paths,
) -> None:
    """`display="auto"` (the default) picks the compute shader from `COMPUTE_FROM_RAYS` rays
    of the surfaces' rectangle up, counting every ray of a supersampled pixel."""
    auto = GLRenderer(paths[0].ctx)
    assert auto.display == "auto"
    large = _one(make_surface("ellipsoid", semi_axes=[900, 500, 400], translate=[0, 0, 2400]))
    small = _one(make_surface("sphere", semi_axes=[120], translate=[0, 0, 2400]))
    i_lo, i_hi, j_lo, j_hi = prepare_surface(small.surfaces[0].quadric, LAB).bounds
    rays = (i_hi - i_lo) * (j_hi - j_lo)
    assert rays < COMPUTE_FROM_RAYS <= 16 * rays  # small alone, large at 4 x 4 rays a pixel
    assert auto.image(large, LAB, SRGB).features.COMPUTE == DISPLAY_PIXELS
    assert auto.image(small, LAB, SRGB).features.COMPUTE == 0
    assert auto.image(replace(small, antialias=4), LAB, SRGB).features.COMPUTE == DISPLAY_PIXELS


def test_the_workgroup_is_the_shaders_and_at_most_four_pixels_an_invocation() -> None:
    local = re.search(r"layout\(local_size_x = (\d+), local_size_y = (\d+)\) in;", SHADER)
    assert local is not None and (int(local[1]), int(local[2])) == WORKGROUP
    assert 1 <= DISPLAY_PIXELS <= 4
    context = headless_context()
    try:
        with pytest.raises(moderngl.Error, match="at most 4 pixels"), context.ctx:
            ProgramCache(context.ctx).get(Features(NSURF=1, COMPUTE=5))
    finally:
        context.release()


def test_an_unknown_display_path_is_refused() -> None:
    context = headless_context()
    try:
        with pytest.raises(ValueError, match="display path 'vertex': use 'auto'"):
            GLRenderer(context.ctx, display="vertex")  # type: ignore[arg-type]
    finally:
        context.release()
