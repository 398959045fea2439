"""The viewing geometry (docs/design.md section 3) and slant/tilt in both conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadprobe.stimuli.camera import Camera, CameraError
from quadprobe.stimuli.orientation import (
    normal_from_slant_tilt_axis,
    normal_from_slant_tilt_view,
    slant_tilt_axis,
    slant_tilt_view,
    visible_normal,
)


def test_z_p_of_the_demo_display() -> None:
    cam = Camera.from_display((1920, 1080), (52.7, 29.6), 57.0)
    assert cam.z_p == pytest.approx(57.0 * 1920 / 52.7, rel=1e-15)


def test_pixel_rays_and_projection() -> None:
    cam = Camera(1920, 1080, 2000.0, (3.0, -2.0))
    d = cam.ray_directions(np.array(0), np.array(0))
    # pixel (0, 0) centre at (0.5, 0.5): x = 0.5 - 960 - 3, y = 540 + 2 - 0.5
    np.testing.assert_array_equal(d, [0.5 - 963.0, 541.5, 2000.0])
    x = 2.5 * d  # a point on that ray
    np.testing.assert_allclose(cam.project(x), [0.5, 0.5], atol=1e-12)
    assert cam.axis_px == (963.0, 542.0)
    assert np.all(np.isnan(cam.project(np.array([1.0, 1.0, -5.0]))))


def test_orthographic_rays_are_parallel_and_meet_the_screen_where_perspective_ones_do() -> None:
    persp = Camera(1920, 1080, 2000.0, (3.0, -2.0))
    cam = persp.with_projection("orthographic")
    assert (
        cam.orthographic
        and not persp.orthographic
        and persp.with_projection("perspective") is persp
    )
    ii, jj = np.array([0, 7, 1919]), np.array([0, 500, 1079])
    o, d = cam.ray_origins(ii, jj), cam.ray_directions(ii, jj)
    # every ray runs along the optical axis from the eye's plane z = 0
    np.testing.assert_array_equal(d, np.tile([0.0, 0.0, 2000.0], (3, 1)))
    np.testing.assert_array_equal(o[:, 2], 0.0)
    # at t = 1 both rays of a pixel are at the same screen point
    np.testing.assert_array_equal(o + d, persp.ray_directions(ii, jj))
    np.testing.assert_array_equal(persp.ray_origins(ii, jj), 0.0)
    # an image is one pixel per unit of x and y at any depth: pixel (7, 500) at depth 5 z_p
    x = cam.point_on_ray(np.array([7.5, 500.5]), np.array(5.0))
    np.testing.assert_array_equal(x, [7.5 - 963.0, 542.0 - 500.5, 10000.0])
    np.testing.assert_array_equal(cam.project(x), [7.5, 500.5])
    assert np.all(np.isnan(cam.project(np.array([1.0, 1.0, 0.0]))))
    # the line of sight is the axis everywhere, so the view convention is the axis one
    np.testing.assert_array_equal(cam.sight(x), [0.0, 0.0, 1.0])
    n = normal_from_slant_tilt_axis(40.0, 120.0)
    sv, tv = slant_tilt_view(n, cam.sight(x))
    assert sv == pytest.approx(40.0, abs=1e-12) and tv == pytest.approx(120.0, abs=1e-12)
    with pytest.raises(CameraError, match="projection must be one of"):
        Camera(10, 10, 100.0, projection="fisheye")  # type: ignore[arg-type]


def test_non_square_pixels_are_an_error() -> None:
    with pytest.raises(CameraError, match="not square"):
        Camera.from_display((1920, 1080), (52.7, 39.6), 57.0)


def test_slant_tilt_known_values() -> None:
    # on the optical axis, a normal towards the eye: slant 0 in both conventions, tilt undefined
    n = np.array([0.0, 0.0, -1.0])
    s, t = slant_tilt_view(n, np.array([0.0, 0.0, 100.0]))
    assert s == 0.0 and math.isnan(t)
    s, t = slant_tilt_axis(n)
    assert s == 0.0 and math.isnan(t)
    # tipped up by 30 degrees: tilt 90 (the normal's tip moves up on the screen)
    n = np.array([0.0, math.sin(math.radians(30)), -math.cos(math.radians(30))])
    s, t = slant_tilt_axis(n)
    assert s == pytest.approx(30.0, abs=1e-12) and t == pytest.approx(90.0, abs=1e-12)
    s, t = slant_tilt_view(n, np.array([0.0, 0.0, 100.0]))
    assert s == pytest.approx(30.0, abs=1e-12) and t == pytest.approx(90.0, abs=1e-12)
    # tilt runs counter-clockwise from screen-right, in [0, 360)
    s, t = slant_tilt_axis(np.array([0.0, -0.5, -math.sqrt(0.75)]))
    assert t == pytest.approx(270.0, abs=1e-12)


def test_view_slant_off_axis_differs_from_axis_slant() -> None:
    """A normal facing the optical axis direction at an off-axis point is slanted in view terms."""
    x = np.array([1000.0, 0.0, 1000.0])  # 45 degrees to the right
    n = np.array([0.0, 0.0, -1.0])
    s, t = slant_tilt_view(n, x)
    assert s == pytest.approx(45.0, abs=1e-12)
    # its tip moves to larger x/z: to the right on the screen, away from the centre
    assert t == pytest.approx(0.0, abs=1e-12)


def test_slant_is_accurate_near_zero() -> None:
    """atan2, not acos: slant 1e-7 degrees is recovered to full relative precision."""
    s_true = 1e-7
    n = normal_from_slant_tilt_axis(s_true, 30.0)
    s, _ = slant_tilt_axis(n)
    assert s == pytest.approx(s_true, rel=1e-12)


def test_visible_normal_faces_the_eye() -> None:
    x = np.array([10.0, 20.0, 500.0])
    n = visible_normal(np.array([0.0, 0.0, 4.0]), x)
    np.testing.assert_array_equal(n, [0.0, 0.0, -1.0])


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.0, 89.999),
    st.floats(0.0, 359.999),
    st.floats(-900.0, 900.0),
    st.floats(-500.0, 500.0),
    st.floats(100.0, 1e5),
)
def test_slant_tilt_round_trips(slant, tilt, x, y, z) -> None:
    """Both conventions invert: normal -> slant/tilt -> normal, within 1e-9 degrees."""
    n = normal_from_slant_tilt_axis(slant, tilt)
    s, t = slant_tilt_axis(n)
    assert abs(float(s) - slant) <= 1e-9
    if slant > 1e-6:
        assert (
            abs((float(t) - tilt + 180) % 360 - 180) <= 1e-9 / math.sin(math.radians(slant)) + 1e-9
        )
    p = np.array([x, y, z])
    nv = normal_from_slant_tilt_view(slant, tilt, p)
    sv, tv = slant_tilt_view(nv, p)
    assert abs(float(sv) - slant) <= 1e-9
    if slant > 1e-6:
        assert (
            abs((float(tv) - tilt + 180) % 360 - 180) <= 1e-9 / math.sin(math.radians(slant)) + 1e-9
        )
    assert float(nv @ (-p)) > 0  # a view slant below 90 faces the eye


def test_orientation_functions_broadcast_and_pass_nan() -> None:
    n = np.array([[0.0, 0.0, -1.0], [np.nan, np.nan, np.nan]])
    s, t = slant_tilt_axis(n)
    assert s.shape == (2,) and s[0] == 0.0 and math.isnan(s[1]) and math.isnan(t[1])
