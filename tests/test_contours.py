"""Contour-matched surfaces: relatives of an ellipsoid with exactly its outline in the image.

Tolerances. The maps are checked on points of the original surface in float64: a mapped point
must satisfy the relative's equation to 1e-10 relative to the size of its terms (rounding of
4 x 4 products of coefficients spanning 1e-5 to 1e7), and keep its line of sight to 1e-12.
The hit masks are compared at pixel centres farther than EDGE_PX from the analytic outline:
the float64 kernel places a silhouette to about 1e-9 px, so 1e-3 px leaves a wide margin and
still compares all but a handful of pixels a frame.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from quadprobe.benchmarks.cases import LAB
from quadprobe.stimuli.contours import (
    Relief,
    conic_distance_px,
    contour_matched,
    map_points,
    outline_conic,
)
from quadprobe.stimuli.geometry import GeometryError, make_surface
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.tracer import render_gbuffer

EDGE_PX = 1e-3
ORTHO = LAB.with_projection("orthographic")


def egg():
    return make_surface("ellipsoid", semi_axes=[220.0, 160.0, 120.0],
                        rotate_deg=[("z", 25.0), ("x", 35.0)], translate=[60.0, -30.0, 2500.0])  # fmt: skip


def surface_points(q, n: int = 400) -> np.ndarray:
    """Points on an ellipsoid, from its local frame (exact up to rounding)."""
    rng = np.random.default_rng(3)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    semi = 1.0 / np.sqrt(np.diag(q.A) / -q.k)
    return q.to_eye(u * semi)


def relative_residual(q, pts: np.ndarray) -> np.ndarray:
    """|f(x)| over the size of f's terms at x, for a quadric's homogeneous form."""
    Q = q.homogeneous
    X = np.concatenate([pts, np.ones((len(pts), 1))], axis=1)
    terms = np.abs(np.einsum("ni,ij,nj->n", np.abs(X), np.abs(Q), np.abs(X)))
    return np.abs(np.einsum("ni,ij,nj->n", X, Q, X)) / terms


RELIEFS = [Relief(0.5), Relief(2.0), Relief(1.0, (20.0, -10.0)), Relief(1.5, (-15.0, 25.0))]


@pytest.mark.parametrize("relief", RELIEFS, ids=str)
def test_orthographic_family_is_the_affine_relief_map(relief: Relief) -> None:
    q = egg()
    H = relief.matrix(q.center, ORTHO)
    s = relief.depth_scale
    a, b = (math.tan(math.radians(t)) for t in relief.shear_deg)
    x0, y0, z0 = q.center
    pts = surface_points(q)
    mapped = map_points(H, pts)
    # exactly z' = s z + a x + b y + c, x and y unchanged, the centre fixed
    np.testing.assert_allclose(mapped[:, :2], pts[:, :2], rtol=0, atol=1e-12)
    c = (1 - s) * z0 - a * x0 - b * y0
    np.testing.assert_allclose(mapped[:, 2], s * pts[:, 2] + a * pts[:, 0] + b * pts[:, 1] + c,
                               rtol=1e-14)  # fmt: skip
    rel = contour_matched(q, ORTHO, relief)
    assert rel.kind == "ellipsoid"
    assert np.max(relative_residual(rel, mapped)) < 1e-10
    np.testing.assert_allclose(rel.center, q.center, atol=1e-6)


@pytest.mark.parametrize("relief", RELIEFS, ids=str)
def test_perspective_family_moves_points_along_their_lines_of_sight(relief: Relief) -> None:
    q = egg()
    H = relief.matrix(q.center, LAB)
    pts = surface_points(q)
    mapped = map_points(H, pts)
    # each point stays on its line of sight: x' = x / (v . x + w)
    ratio = mapped / pts
    np.testing.assert_allclose(ratio, ratio[:, :1].repeat(3, axis=1), rtol=1e-12)
    assert np.all(ratio[:, 0] > 0)
    rel = contour_matched(q, LAB, relief)
    assert np.max(relative_residual(rel, mapped)) < 1e-10
    # the centre stays, and to first order the map is the relief the parameters name
    np.testing.assert_allclose(map_points(H, q.center[None, :])[0], q.center, rtol=1e-14)
    x0 = q.center
    h = 1e-3
    along = x0 / x0[2] * h  # a step of h in depth along the centre's line of sight
    dz = map_points(H, (x0 + along)[None, :])[0] - map_points(H, (x0 - along)[None, :])[0]
    assert dz[2] / (2 * h) == pytest.approx(relief.depth_scale, rel=1e-6)
    # along the line of sight through an image point beside the centre, depth grows by tan(theta)
    # per px of lateral offset at the centre's depth
    for axis, theta in ((0, relief.shear_deg[0]), (1, relief.shear_deg[1])):
        step = np.zeros(3)
        step[axis] = 1.0
        side = map_points(H, (x0 + step)[None, :])[0]
        lateral = side[axis] - x0[axis] * side[2] / x0[2]  # offset from the centre's line
        slope = (side[2] - x0[2]) / lateral
        assert slope == pytest.approx(math.tan(math.radians(theta)), abs=2e-3)


@pytest.mark.parametrize("camera", [LAB, ORTHO], ids=["perspective", "orthographic"])
@pytest.mark.parametrize("relief", RELIEFS, ids=str)
def test_hit_masks_of_matched_surfaces_agree_away_from_the_outline(camera, relief) -> None:
    q = egg()
    rel = contour_matched(q, camera, relief)
    proj = camera.projection
    g0 = render_gbuffer(Scene("a", (SceneSurface(q),), projection=proj), LAB)
    g1 = render_gbuffer(Scene("b", (SceneSurface(rel),), projection=proj), LAB)
    C = outline_conic(q, camera)
    jj, ii = np.mgrid[0 : LAB.height, 0 : LAB.width]
    px, py = ii + 0.5, jj + 0.5
    far = conic_distance_px(C, px, py) > EDGE_PX
    h = np.stack([px, py, np.ones_like(px)], axis=-1)
    inside = np.einsum("...i,ij,...j->...", h, C, h) < 0
    m0, m1 = g0.full("hit"), g1.full("hit")
    assert inside.sum() > 50000 and (~far).sum() < 100
    np.testing.assert_array_equal(m0[far], inside[far])  # the conic is the rendered outline
    np.testing.assert_array_equal(m1[far], m0[far])  # and the relative's too
    # the relative differs in depth: it is not the same surface
    both = m0 & m1
    assert np.max(np.abs(g1.full("t")[both] - g0.full("t")[both])) * LAB.z_p > 5.0


def test_parameters_that_leave_the_family_are_refused() -> None:
    q = egg()
    with pytest.raises(GeometryError, match="positive"):
        contour_matched(q, LAB, Relief(0.0))
    with pytest.raises(GeometryError, match="other nappe"):
        contour_matched(q, LAB, Relief(30.0))  # the far side is carried through infinity
    with pytest.raises(GeometryError, match="other nappe"):
        contour_matched(q, LAB, Relief(1.0, (89.9, 0.0)))
    clipped = make_surface("ellipsoid", semi_axes=[100.0, 100.0, 100.0], translate=[0, 0, 2000],
                           clip={"w": (-100.0, 0.0)})  # fmt: skip
    with pytest.raises(GeometryError, match="unclipped sphere or ellipsoid"):
        contour_matched(clipped, LAB, Relief(0.5))
    saddle = make_surface("hyperbolic_paraboloid", semi_axes=[100.0, 100.0], depth_scale=50.0,
                          translate=[0, 0, 2000])  # fmt: skip
    with pytest.raises(GeometryError, match="hyperbolic paraboloid"):
        contour_matched(saddle, LAB, Relief(0.5))
    around = replace(egg(), center=np.array([0.0, 0.0, 50.0]))  # the eye inside
    with pytest.raises(GeometryError, match="eye is inside"):
        contour_matched(around, LAB, Relief(0.5))


def test_contours_yaml_grids_fall_on_the_same_pixels_and_are_simulated_and_analysed(
    tmp_path,
) -> None:
    """The bundled study: four reliefs with one outline, lit by a point light that casts
    shadows; the same lattice in each scene; a simulated session writes the shadow layout,
    and the analysis reconstructs every scene."""
    import csv
    from pathlib import Path

    from quadprobe.config import build_experiment
    from quadprobe.session.recording import read_on_disk
    from quadprobe.session.records import SHADOW
    from tests.cli_run import run
    from tests.session_schema import assert_valid_session

    path = Path(__file__).resolve().parent.parent / "experiments" / "contours.yaml"
    exp, resolved = build_experiment(path)
    by_scene: dict[str, list] = {}
    for r in resolved:
        by_scene.setdefault(r.spec.scene, []).append(r.spec.pixel)
    assert set(by_scene) == {"egg", "flatter", "deeper", "sheared"}
    pixels = list(by_scene.values())
    assert all(p == pixels[0] for p in pixels) and len(pixels[0]) >= 20
    assert all(r.point.surface == 0 for r in resolved)
    # the relatives are contour matches, each an ellipsoid with the egg's outline
    for sid in ("flatter", "deeper", "sheared"):
        q = exp.scenes[sid].surfaces[0].quadric
        assert q.kind == "ellipsoid" and "contour_match" in q.params
    code, _, err = run("simulate", str(path), "--participant", "SIM01", "--out-dir",
                       str(tmp_path), "--no-draw", "--noise-deg", "3")  # fmt: skip
    assert code == 0, err
    csv_path = tmp_path / "sub-SIM01_ses-1_task-contours.csv"
    assert_valid_session(csv_path, "shadow")
    on_disk = read_on_disk(csv_path)
    assert on_disk.layout is SHADOW
    truth = {r.spec.id: r.point for r in resolved}
    for _, row in on_disk.records:
        assert row.probe_in_shadow == truth[row.probe_id].in_shadow
        assert row.probe_light_angle_deg == pytest.approx(truth[row.probe_id].light_angle_deg)
    # a shadow column edited on disk: a resume refuses the row by name, and changes nothing
    text = csv_path.read_text().splitlines(keepends=True)
    for column, value in (("probe_light_angle_deg", "1.5"), ("probe_in_shadow", "true")):
        cells = text[3].split(",")
        i = SHADOW.columns.index(column)
        cells[i] = value if cells[i] != value else "false"
        csv_path.write_text("".join(text[:3]) + ",".join(cells) + "".join(text[4:]))
        edited = csv_path.read_bytes()
        code, _, err = run("simulate", str(path), "--participant", "SIM01", "--out-dir",
                           str(tmp_path), "--no-draw", "--resume")  # fmt: skip
        assert code == 2 and ":4: probe" in err and column in err, err
        assert csv_path.read_bytes() == edited
    csv_path.write_text("".join(text))
    code, _, err = run("analyze", str(csv_path), "--out", str(tmp_path / "analysis"))
    assert code == 0, err
    with (tmp_path / "analysis" / "reconstruction.csv").open() as f:
        recs = {r["scene_id"]: r for r in csv.DictReader(f)}
    assert set(recs) == {"egg", "flatter", "deeper", "sheared"}
    for r in recs.values():
        assert float(r["affine_r2"]) > 0.9


@pytest.mark.gl
def test_the_glsl_kernel_draws_the_relatives_as_the_reference_does() -> None:
    """A relative is a general quadric with off-diagonal terms of rounding size (FULL_A): the
    GLSL kernel at auto precision keeps 0.01 degrees and the reference's hit mask."""
    from quadprobe.stimuli.comparison import normal_errors_deg
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.precision import choose_precision
    from quadprobe.stimuli.gl.renderer import GLRenderer

    context = headless_context()
    try:
        gl = GLRenderer(context.ctx)
        for camera in (LAB, ORTHO):
            for relief in RELIEFS:
                rel = contour_matched(egg(), camera, relief)
                scene = Scene("r", (SceneSurface(rel),), projection=camera.projection)
                ref = render_gbuffer(scene, LAB)
                precision, _ = choose_precision(scene, LAB)
                got = gl.gbuffer(scene, LAB, precision=precision)
                assert normal_errors_deg(got, ref).max() <= 0.01
                C = outline_conic(egg(), camera)
                jj, ii = np.mgrid[0 : LAB.height, 0 : LAB.width]
                far = conic_distance_px(C, ii + 0.5, jj + 0.5) > EDGE_PX
                np.testing.assert_array_equal(got.full("hit")[far], ref.full("hit")[far])
    finally:
        context.release()


def test_both_spellings_of_a_relative_in_the_experiment_file(tmp_path) -> None:
    """`{contour_match: {of, depth_scale, shear_deg}, material}` is the same surface as
    `{type: contour_match, of, ...}`; a bad parameter is reported at its line and key."""
    from quadprobe.config import build_experiment
    from tests.cli_run import run

    head = """schema_version: 1
name: cm
display: {resolution_px: [1920, 1080], size_cm: [52.7, 29.6], viewing_distance_cm: 57.0,
          calibration: {eotf: sRGB}}
scenes:
  - id: egg
    surfaces:
      - {type: ellipsoid, semi_axes_px: [220, 160, 120], translate_px: [60, -30, 2500]}
  - id: rel
    surfaces:
"""
    tail = "probes:\n  - {id: c, scene: egg, pixel: [1000, 520]}\n"
    nested = tmp_path / "nested.yaml"
    nested.write_text(head + "      - contour_match: {of: egg.0, depth_scale: 0.5, shear_deg: "
                      "[10, 0]}\n        material: {albedo: 0.6}\n" + tail)  # fmt: skip
    flat = tmp_path / "flat.yaml"
    flat.write_text(head + "      - {type: contour_match, of: egg.0, depth_scale: 0.5, "
                    "shear_deg: [10, 0], material: {albedo: 0.6}}\n" + tail)  # fmt: skip
    a, _ = build_experiment(nested, resolve=False)
    b, _ = build_experiment(flat, resolve=False)
    qa, qb = a.scenes["rel"].surfaces[0], b.scenes["rel"].surfaces[0]
    np.testing.assert_array_equal(qa.quadric.homogeneous, qb.quadric.homogeneous)
    assert qa.material.albedo == qb.material.albedo == 0.6
    bad = tmp_path / "bad.yaml"
    bad.write_text(head + "      - contour_match: {of: egg.0, depth_scale: -2}\n" + tail)
    code, _, err = run("validate", str(bad))
    assert code == 2 and "bad.yaml:11:" in err and "depth_scale" in err, err
    missing = tmp_path / "missing.yaml"
    missing.write_text(head + "      - contour_match: {of: nowhere.0}\n" + tail)
    code, _, err = run("validate", str(missing))
    assert code == 2 and "no scene 'nowhere'" in err, err
