"""Tessellated meshes (the benchmark's toolkit comparison) and the textbook shader variant."""

from __future__ import annotations

import numpy as np
import pytest

from quadprobe.benchmarks.cases import LAB, TYPE_CASES
from quadprobe.benchmarks.mesh import (
    MeshDrawing,
    MeshError,
    grid_mesh,
    ico_mesh,
    tessellate,
    uv_mesh,
)
from quadprobe.stimuli.geometry import make_surface
from quadprobe.stimuli.gl.context import headless_context
from quadprobe.stimuli.gl.renderer import GLRenderer
from quadprobe.stimuli.scene import Material, Scene, SceneSurface, Texture
from quadprobe.stimuli.tracer import render_gbuffer

EGG = make_surface(
    "ellipsoid",
    semi_axes=[240, 180, 150],
    rotate_deg=[("z", 30), ("x", 10)],
    translate=[0, 0, 2400],
)
SADDLE = make_surface(
    "hyperbolic_paraboloid", semi_axes=[200, 200], depth_scale=150, rotate_deg=[("x", -60)],
    translate=[0, 0, 2400], clip={"u": (-260, 260), "v": (-260, 260)},
)  # fmt: skip


def _f(q, eye_points: np.ndarray) -> np.ndarray:
    """The quadric's homogeneous form at eye-frame points."""
    x = np.hstack([eye_points, np.ones((len(eye_points), 1))])
    return np.einsum("ni,ij,nj->n", x, q.homogeneous, x)


@pytest.mark.parametrize(
    ("mesh", "triangles"),
    [(lambda: uv_mesh(EGG, 8), 4 * 8 * 7), (lambda: ico_mesh(EGG, 3), 20 * 4**3),
     (lambda: grid_mesh(SADDLE, 10), 2 * 10 * 10)],
    ids=["uv", "ico", "grid"],
)  # fmt: skip
def test_vertices_lie_on_the_surface_with_unit_gradient_normals(mesh, triangles: int) -> None:
    m = mesh()
    q = EGG if m.style != "grid" else SADDLE
    assert m.n_triangles == triangles
    assert np.array_equal(np.unique(m.triangles), np.arange(len(m.positions)))  # every vertex used
    pos = m.positions.astype(np.float64)
    # float32 positions ~2400 px: f changes by |grad f| * 2400 * 2^-24 per ulp
    grad = np.einsum("ij,nj->ni", q.homogeneous[:3, :3], pos) + q.homogeneous[:3, 3]
    residual = np.abs(_f(q, pos)) / np.linalg.norm(grad, axis=1)  # distance in px, to first order
    assert residual.max() < 2400 * 2.0**-24 * 8
    unit = grad / np.linalg.norm(grad, axis=1, keepdims=True)
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-6)
    assert np.allclose(np.abs(np.sum(unit * m.normals, axis=1)), 1.0, atol=1e-6)


def test_triangles_are_wound_along_the_gradient() -> None:
    m = uv_mesh(EGG, 16)
    p = m.positions.astype(np.float64)[m.triangles]
    face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (np.sum(face * m.normals[m.triangles].sum(axis=1), axis=1) > 0).all()


def test_tessellations_refuse_surfaces_they_cannot_represent() -> None:
    with pytest.raises(MeshError, match="unclipped sphere or ellipsoid"):
        uv_mesh(SADDLE, 8)
    with pytest.raises(MeshError, match="paraboloid clipped in u and v"):
        grid_mesh(EGG, 8)
    with pytest.raises(MeshError, match="unknown tessellation"):
        tessellate(EGG, "hex", 4)  # type: ignore[arg-type]
    with pytest.raises(MeshError, match="at least 2"):
        uv_mesh(EGG, 1)


@pytest.mark.gl
def test_mesh_geometry_converges_to_the_surface() -> None:
    context = headless_context()
    scene = Scene("egg", (SceneSurface(EGG),))
    ref = render_gbuffer(scene, LAB)
    r_hit, r_t, r_n = ref.full("hit"), ref.full("t"), ref.full("normal")
    p99s, terr, misses = [], [], []
    for n in (16, 32, 64):
        drawing = MeshDrawing(context.ctx, uv_mesh(EGG, n), scene, LAB)
        g = drawing.gbuffer()
        drawing.release()
        both = g.hit & r_hit
        a, b = g.normal[both], r_n[both]
        ang = np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, axis=1)))
        p99s.append(np.percentile(ang, 99))
        terr.append(np.median(np.abs(g.t[both] / r_t[both] - 1)))
        # vertices on a convex surface: the mesh lies inside it and covers no pixel that the
        # surface leaves empty (measured: none at n = 8 .. 128)
        assert np.count_nonzero(g.hit & ~r_hit) == 0
        misses.append(np.count_nonzero(r_hit & ~g.hit))
    context.release()
    # second-order convergence of chords: halving the cell size quarters the depth error
    assert terr[1] < terr[0] / 3 and terr[2] < terr[1] / 3, terr
    assert p99s[0] > p99s[1] > p99s[2], p99s
    # the silhouette band the chords cut off narrows as 1/n^2 in depth, so in pixels as 1/n^2
    assert misses[1] < misses[0] / 3 and misses[2] < misses[1] / 3, misses


@pytest.mark.gl
def test_mesh_drawings_refuse_textures() -> None:
    context = headless_context()
    scene = Scene("e", (SceneSurface(EGG, Material(0.7), Texture("checker", 40, 0.3)),))
    with pytest.raises(MeshError, match="Lambert"):
        MeshDrawing(context.ctx, uv_mesh(EGG, 8), scene, LAB)
    context.release()


@pytest.mark.gl
@pytest.mark.parametrize("case", TYPE_CASES, ids=lambda c: c.name)
def test_glsl_textbook_float64_mirrors_the_numpy_textbook(case) -> None:
    """The textbook shader computes the NumPy textbook method's formula.

    Both evaluate the same float64 expressions; they differ by operation order (GPU dot products,
    no fused multiply-add), which the textbook's cancellation amplifies: measured at most
    1.1e-8 deg on these cases, hence 1e-6.
    """
    context = headless_context()
    gl = GLRenderer(context.ctx)
    scene = Scene(case.name, (SceneSurface(case.quadric()),))
    want = render_gbuffer(scene, case.camera, method="textbook")
    got = gl.gbuffer(scene, case.camera, precision="fp64", method="textbook")
    context.release()
    h = want.full("hit")
    assert np.array_equal(h, got.full("hit"))
    a, b = want.full("normal")[h], got.full("normal")[h]
    ok = np.isfinite(a[:, 0]) & np.isfinite(b[:, 0])
    ang = np.degrees(
        np.arctan2(np.linalg.norm(np.cross(a[ok], b[ok]), axis=1), np.sum(a[ok] * b[ok], axis=1))
    )
    assert ang.max() < 1e-6
    assert np.allclose(got.full("t")[h], want.full("t")[h], rtol=1e-12)


@pytest.mark.gl
def test_unculled_draw_gives_the_same_image() -> None:
    from quadprobe.stimuli.colour import DisplayEncoding

    context = headless_context()
    gl = GLRenderer(context.ctx)
    scene = Scene("egg", (SceneSurface(EGG),))
    enc = DisplayEncoding("sRGB")
    culled = gl.image(scene, LAB, enc).codes
    full = gl.image(scene, LAB, enc, cull=False).codes
    context.release()
    assert np.array_equal(culled, full)
