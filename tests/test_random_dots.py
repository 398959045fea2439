"""The random-dot texture: one dot per cubic cell at a hashed position, fixed on the surface.

The oracle is the definition written out with Python integers and floats: the 32-bit PCG3D
hash of the cell index (Jarzynski & Olano 2020, "Hash Functions for GPU Rendering", JCGT 9(3)),
its top 24 bits as the dot's position in the cell, a point on a dot when within the dot radius
of the centre of its own cell or a neighbouring one. Both kernels must give the same verdict
as the oracle; density by area is uniform in expectation, which a rendered sphere shows at
every slant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadprobe.stimuli.scene import Texture
from quadprobe.stimuli.shading import DOT_CELL_PERIOD, random_dot_offsets, texture_albedo

M32 = 0xFFFFFFFF


def _pcg3d(x: int, y: int, z: int) -> tuple[int, int, int]:
    x, y, z = ((v * 1664525 + 1013904223) & M32 for v in (x, y, z))
    x = (x + y * z) & M32
    y = (y + z * x) & M32
    z = (z + x * y) & M32
    x, y, z = x ^ (x >> 16), y ^ (y >> 16), z ^ (z >> 16)
    x = (x + y * z) & M32
    y = (y + z * x) & M32
    z = (z + x * y) & M32
    return x, y, z


def _offset(cell: tuple[int, int, int], seed: int) -> tuple[float, float, float]:
    cx, cy, cz = (int(c) % int(DOT_CELL_PERIOD) for c in cell)
    h = _pcg3d(cx ^ seed, cy ^ ((seed * 747796405) & M32), cz)
    return tuple((v >> 8) * 2.0**-24 for v in h)  # type: ignore[return-value]


def _on_a_dot(p: tuple[float, float, float], size: float, radius: float, seed: int) -> bool:
    base = [math.floor(c / size) for c in p]
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                cell = (base[0] + dx, base[1] + dy, base[2] + dz)
                u = _offset(cell, seed)
                centre = [(cell[k] + u[k]) * size for k in range(3)]
                if sum((p[k] - centre[k]) ** 2 for k in range(3)) <= radius * radius:
                    return True
    return False


def test_the_hash_and_the_offsets_are_the_definitions() -> None:
    cells = np.array([[0, 0, 0], [1, 2, 3], [-5, 7, 123456], [16777215, -1, 42]], dtype=np.float64)
    for seed in (0, 1, 2**32 - 1):
        got = random_dot_offsets(cells, seed)
        for row, cell in zip(got, cells.astype(int).tolist(), strict=True):
            assert tuple(row) == _offset(tuple(cell), seed)
    # offsets lie in [0, 1) and differ between seeds
    assert not np.array_equal(random_dot_offsets(cells, 0), random_dot_offsets(cells, 1))


@pytest.mark.parametrize("seed", [0, 7, 4000000000])
def test_dots_are_where_the_definition_puts_them(seed: int) -> None:
    tex = Texture("random_dots", size_px=10.0, contrast=0.6, dot_radius_px=3.0, seed=seed)
    rng = np.random.default_rng(seed % 1000)
    pts = rng.uniform(-200.0, 200.0, (3000, 3))
    got = texture_albedo(tex, 0.8, pts)
    want = [0.8 * (1 - 0.6) if _on_a_dot(tuple(p), 10.0, 3.0, seed) else 0.8 for p in pts.tolist()]
    np.testing.assert_array_equal(got, want)
    assert 0.02 < np.mean(np.asarray(want) < 0.8) < 0.2  # some points are on dots, most not


def test_coverage_is_uniform_by_area_at_every_slant() -> None:
    """On a sphere the texture covers the same fraction of the surface facing the eye and at a
    60-70 degree slant (the image compresses the slanted part; the surface fraction is not)."""
    from quadprobe.stimuli.camera import Camera
    from quadprobe.stimuli.geometry import make_surface
    from quadprobe.stimuli.reference import render_gbuffer
    from quadprobe.stimuli.scene import Light, Scene, SceneSurface

    cam = Camera(1200, 1200, 2000.0)
    tex = Texture("random_dots", size_px=12.0, contrast=1.0, dot_radius_px=4.0, seed=3)
    surf = make_surface("sphere", semi_axes=[550.0], translate=[0, 0, 2400])
    scene = Scene(
        "s",
        (SceneSurface(surf, texture=tex),),
        light=Light(slant_deg=0.0, ambient=1.0, intensity=0.0),
    )
    g = render_gbuffer(scene, cam)
    on_dot = g.luminance < 0.5  # albedo 0.8 off a dot, 0 on one (contrast 1), ambient light only
    # a pixel subtends a solid angle z_p / |d|^3 and sees the surface at distance t |d| and at
    # view slant sigma: it stands for surface area z_p t^2 / (|d| cos sigma)
    d = np.where(g.hit[..., None], g.point / g.t[..., None], 1.0)
    norm = np.linalg.norm(d, axis=-1)
    cos = np.abs(np.sum(np.where(g.hit[..., None], g.normal, 0.0) * d, axis=-1)) / norm
    area = np.where(g.hit, np.nan_to_num(g.t) ** 2 / (norm * np.maximum(cos, 1e-12)), 0.0)
    front = g.hit & (g.slant_deg < 30)
    side = g.hit & (g.slant_deg > 60) & (g.slant_deg < 70)
    f_front = float(np.sum(area * on_dot * front) / np.sum(area * front))
    f_side = float(np.sum(area * on_dot * side) / np.sum(area * side))
    # a surface element lies on a dot when a centre lies within r of it: in expectation the
    # covered fraction is the spheres' volume fraction 4/3 pi r^3 / s^3 = 0.155, a little less
    # where neighbouring dots overlap; thousands of dots per band keep the sampling error to a
    # few per cent (measured here: 0.156 facing the eye, 0.150 at 60-70 degrees)
    volume_fraction = 4.0 / 3.0 * math.pi * 4.0**3 / 12.0**3
    assert abs(f_front / volume_fraction - 1) < 0.1, f_front
    assert abs(f_side / f_front - 1) < 0.1, (f_front, f_side)


def test_the_experiment_file_takes_random_dots_and_refuses_what_does_not_fit(tmp_path) -> None:
    from quadprobe.config import build_experiment
    from tests.cli_run import edited_demo, run

    path = edited_demo(tmp_path, "texture: {kind: checker, size_px: 40, contrast: 0.3}",
                       "texture: {kind: random_dots, size_px: 12, dot_radius_px: 4, seed: 9}")  # fmt: skip
    exp, _ = build_experiment(path)
    tex = exp.scenes["saddle"].surfaces[0].texture
    assert (tex.kind, tex.size_px, tex.dot_radius_px, tex.seed) == ("random_dots", 12.0, 4.0, 9)
    assert exp.fingerprint["scene saddle: surfaces[0].texture.seed"] == 9
    for old, new, message in [
        ("texture: {kind: checker, size_px: 40, contrast: 0.3}",
         "texture: {kind: random_dots, size_px: 12, dot_radius_px: 7}", "more than half of size_px 12"),
        ("texture: {kind: checker, size_px: 40, contrast: 0.3}",
         "texture: {kind: checker, size_px: 40, seed: 3}", "seed applies to random_dots"),
        ("texture: {kind: checker, size_px: 40, contrast: 0.3}",
         "texture: {kind: random_dots, seed: -1}", "seed"),
    ]:  # fmt: skip
        code, _, err = run("validate", str(edited_demo(tmp_path, old, new)))
        assert code == 2 and message in err, err


@pytest.mark.gl
@pytest.mark.parametrize("precision", ["fp64", "fp32"])
def test_the_glsl_kernel_draws_the_same_dots(precision: str) -> None:
    """Every pixel's luminance agrees with the reference's, except where a dot's edge passes
    within rounding of the pixel centre (the two kernels' local coordinates differ by their
    precision's rounding: 1e-12 px in float64, 1e-4 px in float32 at 2400 px)."""
    from quadprobe.stimuli.camera import Camera
    from quadprobe.stimuli.geometry import make_surface
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.renderer import GLRenderer
    from quadprobe.stimuli.reference import SceneTracer, render_gbuffer
    from quadprobe.stimuli.scene import Light, Scene, SceneSurface

    cam = Camera(640, 480, 1000.0)
    tex = Texture("random_dots", size_px=9.0, contrast=0.7, dot_radius_px=3.0, seed=11)
    surf = make_surface("hyperbolic_paraboloid", semi_axes=[120.0, 120.0], depth_scale=90.0,
                        rotate_deg=[("x", -50.0)], translate=[0, 0, 1400],
                        clip={"u": (-150.0, 150.0), "v": (-150.0, 150.0)})  # fmt: skip
    scene = Scene("s", (SceneSurface(surf, texture=tex),), light=Light(ambient=1.0, intensity=0.0))
    ref = render_gbuffer(scene, cam)
    context = headless_context()
    try:
        got = GLRenderer(context.ctx).gbuffer(scene, cam, precision=precision)  # type: ignore[arg-type]
    finally:
        context.release()
    both = ref.hit & got.hit
    differ = both & (np.abs(got.luminance - ref.luminance) > 1e-6)
    assert both.sum() > 25000 and (ref.luminance[both] < 0.5).mean() > 0.05  # many dots drawn
    # a pixel may differ only if its local point lies within rounding of a dot's edge
    tol = 1e-9 if precision == "fp64" else 2e-3
    tracer = SceneTracer(scene, cam)
    jj, ii = np.nonzero(differ)
    i_lo, _, j_lo, _ = ref.window
    hits = tracer.trace(ii + i_lo + 0.5, jj + j_lo + 0.5, shading=False)
    local = np.stack(hits.local, axis=-1)
    for p in local:
        cell = p / 9.0
        base = np.floor(cell - 0.5)
        gap = min(
            abs(np.linalg.norm((cell - (base + c + random_dot_offsets(base + c, 11))) * 9.0) - 3.0)
            for c in np.ndindex(2, 2, 2)
        )
        assert gap < tol, gap
    assert differ.sum() <= 0.002 * both.sum()
