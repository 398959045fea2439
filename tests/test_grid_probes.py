"""Probe grids: points of a square or hex lattice inside the visible surface (issue 6)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.geometry import make_surface
from quadprobe.stimuli.probes import ProbeError, far_from_edges, grid_pixels
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.tracer import render_gbuffer

CAM = Camera(640, 480, 1000.0)


def _disc(radius: float) -> Scene:
    # a sphere seen head-on: its silhouette is a circle whose image radius is known exactly
    return Scene(
        "s", (SceneSurface(make_surface("sphere", semi_axes=[radius], translate=[0, 0, 4000])),)
    )


def _image_radius(r: float, z: float, zp: float) -> float:
    # tangent cone from the eye: half-angle asin(r / z), so the image radius is zp tan(asin(r/z))
    return zp * math.tan(math.asin(r / z))


def test_square_grid_is_a_lattice_anchored_at_the_optical_axis() -> None:
    g = render_gbuffer(_disc(600.0), CAM)
    pts = grid_pixels(g, CAM, spacing_px=40, margin_px=0, pattern="square")
    xs = np.array([p[0] for p in pts]) + 0.5 - CAM.axis_px[0]
    ys = np.array([p[1] for p in pts]) + 0.5 - CAM.axis_px[1]
    # every point sits on the lattice (to the pixel it rounds to)
    assert np.all(np.abs(xs / 40 - np.round(xs / 40)) * 40 <= 0.5 + 1e-9)
    assert np.all(np.abs(ys / 40 - np.round(ys / 40)) * 40 <= 0.5 + 1e-9)
    # and the lattice is filled inside the silhouette: count the lattice points in the disc
    rad = _image_radius(600.0, 4000.0, CAM.z_p)
    k = np.arange(-20, 21)
    gx, gy = np.meshgrid(k * 40.0, k * 40.0)
    inside = (gx**2 + gy**2 < (rad - 1.5) ** 2) & (np.abs(gx) < 320) & (np.abs(gy) < 240)
    border = np.abs(np.hypot(gx, gy) - rad) <= 1.5
    assert inside.sum() <= len(pts) <= inside.sum() + border.sum()
    # row-major order: top to bottom, then left to right
    assert pts == sorted(pts, key=lambda p: (p[1], p[0]))


def test_margin_keeps_points_away_from_the_silhouette() -> None:
    g = render_gbuffer(_disc(600.0), CAM)
    rad = _image_radius(600.0, 4000.0, CAM.z_p)
    for margin in (0, 25, 60):
        pts = grid_pixels(g, CAM, spacing_px=20, margin_px=margin, pattern="hex")
        cx, cy = CAM.axis_px
        dist_to_rim = rad - np.hypot(
            np.array([p[0] + 0.5 - cx for p in pts]), np.array([p[1] + 0.5 - cy for p in pts])
        )
        # one pixel of slack: the mask is pixel-sampled and points round to pixel centres
        assert dist_to_rim.min() >= margin - 1.0, margin


def test_hex_grid_rows_are_offset_by_half_a_spacing() -> None:
    g = render_gbuffer(_disc(900.0), CAM)
    pts = grid_pixels(g, CAM, spacing_px=30, margin_px=0, pattern="hex")
    rows: dict[int, list[int]] = {}
    for i, j in pts:
        rows.setdefault(j, []).append(i)
    ys = sorted(rows)
    steps = np.diff(ys)
    assert np.all(np.abs(steps - 30 * math.sqrt(3) / 2) <= 1.0)
    cx = CAM.axis_px[0]
    phase = [((rows[y][0] + 0.5 - cx) / 30) % 1.0 for y in ys]
    for a, b in itertools.pairwise(phase):
        d = (b - a) % 1.0
        assert abs(d - 0.5) <= 1 / 30, (a, b)  # half a spacing, to the pixel a point rounds to


def test_grid_avoids_an_occluding_edge_between_surfaces() -> None:
    back = make_surface("sphere", semi_axes=[900], translate=[0, 0, 6000])
    front = make_surface("sphere", semi_axes=[200], translate=[150, 0, 3000])
    scene = Scene("two", (SceneSurface(back), SceneSurface(front)))
    g = render_gbuffer(scene, CAM)
    pts = grid_pixels(g, CAM, spacing_px=10, margin_px=12, pattern="square", surface=0)
    surf = g.full("surface")
    fj, fi = np.nonzero(surf == 1)
    assert len(fi) > 0
    for i, j in pts:
        assert surf[j, i] == 0
        # no pixel of the front sphere within the margin (pixel centre to pixel centre, less
        # the half pixel to the edge between them)
        assert np.min(np.hypot(fi - i, fj - j)) - 0.5 >= 12


def test_empty_grid_is_an_error() -> None:
    g = render_gbuffer(_disc(50.0), CAM)
    with pytest.raises(ProbeError, match="no grid point"):
        grid_pixels(g, CAM, spacing_px=200, margin_px=30, pattern="square")
    with pytest.raises(ProbeError, match="spacing"):
        grid_pixels(g, CAM, spacing_px=0, margin_px=0, pattern="square")


def _edt_oracle(ok: np.ndarray, margin: float) -> np.ndarray:
    """Which pixels are usable, by scipy's exact Euclidean distance transform (the oracle)."""
    from scipy.ndimage import distance_transform_edt

    dist = distance_transform_edt(np.pad(ok, 1))[1:-1, 1:-1] - 0.5
    return ok & (dist >= margin)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(1, 40), st.integers(1, 40)),
    fill=st.floats(0.3, 1.0),
    margin=st.sampled_from([0.0, 0.4, 0.5, 1.0, 1.5, 2.0, math.sqrt(2) - 0.5, 3.2, 7.0, 25.0]),
)
def test_margin_test_agrees_with_the_euclidean_distance_transform(
    seed: int, shape: tuple[int, int], fill: float, margin: float
) -> None:
    """At every pixel, `far_from_edges` says what the distance transform says."""
    rng = np.random.default_rng(seed)
    ok = rng.random(shape) < fill
    jj, ii = np.nonzero(np.ones(shape, dtype=bool))
    got = far_from_edges(ok, ii, jj, margin)
    np.testing.assert_array_equal(got, _edt_oracle(ok, margin)[jj, ii])


def test_margin_test_on_a_rendered_surface_matches_the_transform() -> None:
    g = render_gbuffer(_disc(300.0), CAM)
    ok = g.full("hit").astype(bool)
    jj, ii = np.nonzero(np.ones(ok.shape, dtype=bool))
    for margin in (0.0, 5.0, 12.5, 40.0):
        got = far_from_edges(ok, ii, jj, margin).reshape(ok.shape)
        np.testing.assert_array_equal(got, _edt_oracle(ok, margin))
