"""The gauge setting, its mapping from mouse and keys, its outline, and the simulated observer."""

from __future__ import annotations

import math
from collections import defaultdict
from types import SimpleNamespace

import numpy as np
import pytest

from quadprobe.session.gauge import MAX_SLANT_DEG, GaugeSetting, gauge_outline
from quadprobe.session.observer import (
    SimulatedObserver,
    expected_mean_angle_deg,
    kappa_for_spread,
    sample_vmf,
)
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.orientation import normal_from_slant_tilt_view
from quadprobe.stimuli.truth import angle_deg

CAM = Camera(1920, 1080, 2000.0)
P_AXIS = np.array([0.0, 0.0, 2400.0])
P_OFF = np.array([300.0, -200.0, 2400.0])


def test_drag_mapping_200_px_per_unit() -> None:
    g = GaugeSetting(0.0, 0.0)
    assert g.drag(100.0, 0.0).slant_deg == pytest.approx(30.0, abs=1e-12)  # asin(0.5)
    assert g.drag(100.0, 0.0).tilt_deg == pytest.approx(0.0, abs=1e-12)
    up = g.drag(0.0, -100.0)  # the mouse moves up the screen (image y decreases)
    assert up.tilt_deg == pytest.approx(90.0, abs=1e-12)
    assert g.drag(500.0, 0.0).slant_deg == pytest.approx(MAX_SLANT_DEG, abs=1e-9)  # clamped
    # a drag and its reverse return to the start
    h = GaugeSetting(40.0, 200.0)
    back = h.drag(37.0, -12.5).drag(-37.0, 12.5)
    assert back.slant_deg == pytest.approx(40.0, abs=1e-9) and back.tilt_deg == pytest.approx(
        200.0, abs=1e-9
    )


def test_arrow_keys_and_limits() -> None:
    g = GaugeSetting(30.0, 359.0)
    assert g.key("up").slant_deg == 31.0 and g.key("up", fine=True).slant_deg == pytest.approx(30.1)
    assert g.key("down").slant_deg == 29.0
    assert g.key("left").tilt_deg == pytest.approx(1.0)  # wraps past 360
    assert g.key("right", fine=True).tilt_deg == pytest.approx(358.75)
    assert GaugeSetting(0.0, 0.0).key("down").slant_deg == 0.0
    assert GaugeSetting(MAX_SLANT_DEG, 0.0).key("up").slant_deg == MAX_SLANT_DEG
    with pytest.raises(ValueError):
        g.key("space")


@pytest.mark.parametrize(("slant", "tilt"), [(0.0, 0.0), (30.0, 90.0), (60.0, 200.0), (85.0, 10.0)])
def test_setting_and_normal_round_trip(slant: float, tilt: float) -> None:
    for p in (P_AXIS, P_OFF):
        g = GaugeSetting(slant, tilt)
        back = GaugeSetting.from_normal(g.normal(p), p)
        assert back.slant_deg == pytest.approx(slant, abs=1e-9)
        if slant > 0:
            assert back.tilt_deg == pytest.approx(tilt, abs=1e-9)


def test_outline_facing_the_eye_is_a_circle_of_radius_px() -> None:
    circle, stick = gauge_outline(GaugeSetting(0.0, 0.0), P_AXIS, CAM, 30.0)
    centre = CAM.project(P_AXIS)
    np.testing.assert_allclose(np.linalg.norm(circle - centre, axis=1), 30.0, rtol=1e-12)
    np.testing.assert_allclose(stick[1], stick[0], atol=1e-9)  # the stick points at the eye


def test_orthographic_outline_is_radius_px_at_any_depth_and_read_along_the_axis() -> None:
    ortho = CAM.with_projection("orthographic")
    for depth in (500.0, 5000.0):
        p = np.array([120.0, -80.0, depth])
        circle, _ = gauge_outline(GaugeSetting(0.0, 0.0), p, ortho, 30.0)
        centre = ortho.project(p)
        np.testing.assert_allclose(np.linalg.norm(circle - centre, axis=1), 30.0, rtol=1e-12)
    # a setting of slant 0 faces along the axis there, not towards the eye at the origin
    _, stick = gauge_outline(GaugeSetting(0.0, 0.0), np.array([400.0, 0.0, 2000.0]), ortho, 30.0)
    np.testing.assert_allclose(stick[1], stick[0], atol=1e-9)


def test_outline_stick_points_along_the_tilt() -> None:
    _, stick = gauge_outline(GaugeSetting(60.0, 90.0), P_AXIS, CAM, 30.0)
    d = stick[1] - stick[0]
    assert d[1] < -5 and abs(d[0]) < 1e-9  # up on the screen: image y decreases
    circle, _ = gauge_outline(GaugeSetting(60.0, 90.0), P_AXIS, CAM, 30.0)
    spread = circle.max(axis=0) - circle.min(axis=0)
    assert spread[1] < spread[0]  # foreshortened along the tilt direction


def test_noise_free_observer_reproduces_the_true_normal() -> None:
    obs = SimulatedObserver(noise_deg=0.0, slant_gain=1.0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        p = np.array([rng.uniform(-500, 500), rng.uniform(-300, 300), rng.uniform(1000, 5000)])
        n = normal_from_slant_tilt_view(rng.uniform(1, 85), rng.uniform(0, 360), p)
        setting = obs.perceive(n, p)
        assert angle_deg(setting.normal(p), n) <= 1e-6


def test_slant_gain_scales_the_view_slant_and_keeps_the_tilt() -> None:
    obs = SimulatedObserver(slant_gain=0.7)
    n = normal_from_slant_tilt_view(50.0, 120.0, P_OFF)
    s = obs.perceive(n, P_OFF)
    assert s.slant_deg == pytest.approx(35.0, abs=1e-9) and s.tilt_deg == pytest.approx(
        120.0, abs=1e-9
    )


def test_vmf_mean_cosine_matches_the_closed_form() -> None:
    """E[cos angle] = coth(kappa) - 1/kappa for the 3D von Mises-Fisher distribution."""
    rng = np.random.default_rng(1)
    mu = np.array([0.0, 0.6, -0.8])
    for kappa in (2.0, 10.0, 400.0):
        c = np.array([sample_vmf(mu, kappa, rng) @ mu for _ in range(20000)])
        expected = 1.0 / math.tanh(kappa) - 1.0 / kappa
        assert abs(c.mean() - expected) <= 5 * c.std() / math.sqrt(c.size)
        assert np.allclose(
            np.linalg.norm([sample_vmf(mu, kappa, rng) for _ in range(10)], axis=1), 1.0
        )


@pytest.mark.parametrize("spread", [1.0, 5.0, 15.0])
def test_noisy_observer_mean_error_matches_the_spread(spread: float) -> None:
    obs = SimulatedObserver(noise_deg=spread, seed=3)
    n = normal_from_slant_tilt_view(30.0, 45.0, P_AXIS)
    errs = np.array([angle_deg(obs.perceive(n, P_AXIS).normal(P_AXIS), n) for _ in range(4000)])
    expected = expected_mean_angle_deg(spread)
    assert abs(errs.mean() - expected) <= 4 * errs.std() / math.sqrt(errs.size)
    # small spreads: the angle is Rayleigh-distributed, mean spread * sqrt(pi / 2)
    if spread <= 5:
        assert expected == pytest.approx(spread * math.sqrt(math.pi / 2), rel=0.01)


def test_bad_observer_parameters() -> None:
    with pytest.raises(ValueError):
        SimulatedObserver(slant_gain=0.0)
    with pytest.raises(ValueError):
        kappa_for_spread(-1.0)


def test_each_overlay_shape_is_two_triangles_over_its_padded_box() -> None:
    """The vertex data of the marks, worked by hand: a segment from (10, 20) to (30, 5) of
    half width 1.5 covers its box padded by 1.5 + 1 px, as two triangles whose six vertices
    each carry the segment and its style; the gauge sends its outline first, then its lines."""
    from quadprobe.session.gauge import Marks
    from quadprobe.session.overlay import Overlay

    sent: list[np.ndarray] = []

    class Recorder:  # stands in for the GL context: keeps the vertex buffers it is given
        blend_func = None

        def buffer(self, data: bytes):
            sent.append(np.frombuffer(data, dtype="f4").reshape(-1, 8).copy())
            return self

        def vertex_array(self, *args):
            return self

        def render(self, *args) -> None: ...
        def release(self) -> None: ...
        def enable(self, *args) -> None: ...
        def disable(self, *args) -> None: ...

    overlay = object.__new__(Overlay)
    uniforms: dict[str, SimpleNamespace] = defaultdict(SimpleNamespace)  # the program's
    overlay.ctx, overlay.prog, overlay._codes = Recorder(), uniforms, {}
    overlay._shapes([(10.0, 20.0, 30.0, 5.0, 1.5, 0.25)])
    box = [(7.5, 2.5), (32.5, 2.5), (7.5, 22.5), (32.5, 2.5), (32.5, 22.5), (7.5, 22.5)]
    expected = np.array([(x, y, 10.0, 20.0, 30.0, 5.0, 1.5, 0.25) for x, y in box], dtype="f4")
    np.testing.assert_array_equal(sent[0], expected)
    # what it drew lies in that box (a stereo frame recomposes only it); drawn in place
    assert overlay.touched == (7.5, 2.5, 32.5, 22.5)
    assert uniforms["u_origin"].value == (0.0, 0.0) and uniforms["u_interleave"].value == (0, 0)
    # a gauge of 4 circle points and its stick: 5 segments, outline (wider, code 0) first
    overlay._codes = {1.0: 1.0, 0.0: 0.0}  # code values by luminance, as the LUT gives them
    square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    overlay.touched = None
    overlay.gauge(square, np.array([[5.0, 5.0], [5.0, -5.0]]), Marks())
    rows = sent[1][::6]  # one row per shape
    assert len(rows) == 10
    # the square's box grows by the outline's half width and a pixel: 0.75 + 1 + 1 px
    assert overlay.touched == (-2.75, -5.0 - 2.75, 12.75, 12.75)
    np.testing.assert_array_equal(rows[:5, 6:], [[0.75 + 1.0, 0.0]] * 5)  # the outline
    np.testing.assert_array_equal(rows[5:, 6:], [[0.75, 1.0]] * 5)  # the lines over it
    np.testing.assert_array_equal(
        rows[5:, 2:6],
        [[0, 0, 10, 0], [10, 0, 10, 10], [10, 10, 0, 10], [0, 10, 0, 0], [5, 5, 5, -5]],
    )
