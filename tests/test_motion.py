"""Moving surfaces: the waveforms as defined, held poses, and each pose equal to the static engine.

The oracles: the definitions of angle(t) evaluated by hand at chosen times; a surface turned
about a point built independently, through `make_surface` with the turn appended to its own
rotations and its centre moved by hand, and through the homogeneous form Q' = M^-T Q M^-1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.geometry import GeometryError, axis_rotation, make_surface
from quadprobe.stimuli.motion import Motion, moved, rotation_about, unit_axis
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.tracer import render_gbuffer


def test_angles_follow_the_written_definitions() -> None:
    sine = Motion((0.0, 1.0, 0.0), (0.0, 0.0, 2000.0), "sine", 10.0, 2.0, phase_deg=30.0)
    for t in (0.0, 0.25, 0.5, 1.3):
        assert sine.angle_deg(t) == pytest.approx(10.0 * math.sin(2 * math.pi * t / 2.0 + math.pi / 6),
                                                  abs=1e-12)  # fmt: skip
    tri = Motion((0.0, 1.0, 0.0), (0.0, 0.0, 2000.0), "triangle", 2.5, 0.8)
    # in step with the sine: 0, A, 0, -A at the quarters, linear between
    for t, want in [(0.0, 0.0), (0.2, 2.5), (0.4, 0.0), (0.6, -2.5), (0.8, 0.0), (0.1, 1.25),
                    (0.3, 1.25), (0.5, -1.25), (0.7, -1.25), (1.0, 2.5)]:  # fmt: skip
        assert tri.angle_deg(t) == pytest.approx(want, abs=1e-12), t
    turn = Motion((1.0, 0.0, 0.0), (0.0, 0.0, 2000.0), "constant", 99.0, 4.0, phase_deg=15.0)
    for t in (0.0, 1.0, 3.0, 5.5):
        assert turn.angle_deg(t) == pytest.approx(15.0 + 90.0 * t, abs=1e-12)


@pytest.mark.parametrize("waveform", ["sine", "triangle", "constant"])
@pytest.mark.parametrize("n", [2, 4, 8, 16])
def test_frames_per_cycle_holds_n_poses_per_cycle(waveform: str, n: int) -> None:
    """N intervals a cycle, each the pose of its start: the pose changes exactly N times a cycle;
    a turning surface shows N distinct poses."""
    phase = 0.0 if waveform == "constant" else 90.0  # a rocking surface starts at an extreme
    m = Motion((0.0, 1.0, 0.0), (0.0, 0.0, 2000.0), waveform, 2.5, 0.8, phase_deg=phase,  # type: ignore[arg-type]
               frames_per_cycle=n)  # fmt: skip
    ts = np.arange(0, 3 * 1920) / 2400.0  # 3 cycles (0.8 s each) at 2400 samples a second
    angles = np.array([m.angle_deg(float(t)) for t in ts])
    changes = int(np.count_nonzero(np.diff(angles)))
    assert changes == 3 * n - 1  # the first pose is not a change
    for t, a in zip(ts[::97], angles[::97], strict=True):
        k = math.floor(t * n / 0.8)  # the interval holding t
        assert a == pytest.approx(m.angle_deg(k * 0.8 / n + 1e-9), abs=1e-12)
    if waveform == "constant":
        one_cycle = {round(a % 360.0, 9) for a in angles[ts < 0.8]}
        assert len(one_cycle) == n
    if waveform == "triangle" and n == 4:  # two new poses per sweep: A, 0, -A, 0
        assert [m.angle_deg(k * 0.2) for k in range(4)] == pytest.approx([2.5, 0.0, -2.5, 0.0])
    if waveform != "constant" and n == 2:  # two-frame apparent motion
        assert [m.angle_deg(k * 0.4) for k in range(2)] == pytest.approx([2.5, -2.5])


def test_a_phase_that_stands_still_is_refused() -> None:
    for waveform in ("sine", "triangle"):
        with pytest.raises(GeometryError, match="held poses 0 and 1 are both at 0 deg"):
            Motion((0.0, 1.0, 0.0), (0.0, 0.0, 2000.0), waveform, 2.5, 0.8,  # type: ignore[arg-type]
                   frames_per_cycle=2)  # fmt: skip
    with pytest.raises(GeometryError, match="2 or more"):
        Motion((0.0, 1.0, 0.0), (0.0, 0.0, 2000.0), "constant", 0.0, 1.0, frames_per_cycle=1)


def test_rotation_about_an_axis() -> None:
    for k, name in enumerate("xyz"):
        axis = np.eye(3)[k]
        np.testing.assert_array_equal(rotation_about(axis, 37.0), axis_rotation(name, 37.0))
    axis = np.array(unit_axis((1.0, 2.0, -2.0)))
    assert axis == pytest.approx([1 / 3, 2 / 3, -2 / 3])
    R = rotation_about(axis, 73.0)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R @ axis, axis, atol=1e-15)  # the axis stays
    v = np.cross(axis, [1.0, 0.0, 0.0])
    v /= np.linalg.norm(v)
    assert math.degrees(math.acos(np.clip(v @ R @ v, -1, 1))) == pytest.approx(73.0)
    for bad in ("w", (0.0, 0.0, 0.0), (1.0, math.nan, 0.0)):
        with pytest.raises(GeometryError):
            unit_axis(bad)  # type: ignore[arg-type]


def test_a_moved_quadric_is_the_homogeneous_transform_of_the_static_one() -> None:
    q = make_surface("ellipsoid", semi_axes=[150, 100, 80], rotate_deg=[("x", 20), ("z", 35)],
                     translate=[40, -30, 2200])  # fmt: skip
    R = rotation_about(np.array(unit_axis((0.3, 1.0, 0.2))), 28.0)
    c = np.array([10.0, 20.0, 2100.0])
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = c - R @ c
    Minv = np.linalg.inv(M)
    want = Minv.T @ q.homogeneous @ Minv
    got = moved(q, R, c).homogeneous
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    # a point of the surface lands on the moved surface
    u = np.array([150.0 * math.cos(0.4), 100.0 * math.sin(0.4), 0.0])
    x = q.to_eye(u)
    assert abs(float(moved(q, R, c).value(R @ (x - c) + c))) < 1e-12


def _egg_scene(quadric, motion=None) -> Scene:
    return Scene("egg", (SceneSurface(quadric, motion=motion),))


CAM = Camera(320, 240, 600.0)


@pytest.mark.parametrize("about_centre", [True, False])
def test_the_gbuffer_at_a_time_is_the_static_engine_at_that_pose(about_centre: bool) -> None:
    """Every pixel: the pose at time T through the motion equals the surface built static with
    the turn appended to its rotations (and its centre carried by hand), in float64."""
    semi, own, centre = [90, 60, 50], [("x", 10.0)], np.array([15.0, -10.0, 900.0])
    q = make_surface("ellipsoid", semi_axes=semi, rotate_deg=own, translate=list(centre))
    about = centre if about_centre else centre + np.array([0.0, 30.0, 40.0])
    m = Motion((0.0, 1.0, 0.0), tuple(about), "sine", 20.0, 1.5, phase_deg=10.0)  # type: ignore[arg-type]
    for T in (0.0, 0.3, 1.1):
        a = m.angle_deg(T)
        R = axis_rotation("y", a)
        static = make_surface("ellipsoid", semi_axes=semi, rotate_deg=[*own, ("y", a)],
                              translate=list(R @ (centre - about) + about))  # fmt: skip
        got = render_gbuffer(_egg_scene(q, m).at(T), CAM)
        want = render_gbuffer(_egg_scene(static), CAM)
        np.testing.assert_array_equal(got.full("hit"), want.full("hit"))
        hit = want.full("hit")
        assert hit.sum() > 5000
        np.testing.assert_allclose(got.full("t")[hit], want.full("t")[hit], rtol=1e-12)
        np.testing.assert_allclose(got.full("normal")[hit], want.full("normal")[hit], atol=1e-12)
    assert _egg_scene(q, m).at(0.7).moving is False
    assert _egg_scene(q).at(0.7) == _egg_scene(q)


def test_an_eye_frame_clipped_general_quadric_cannot_move() -> None:
    from quadprobe.stimuli.geometry import classify_general

    coefficients = dict.fromkeys(("a12", "a13", "a23", "a14", "a24"), 0.0)
    coefficients.update(a11=1.0, a22=1.0, a33=1.0, a34=-1000.0, a44=1e6 - 1e4)
    q = classify_general(coefficients)
    from dataclasses import replace

    from quadprobe.stimuli.geometry import Clip

    clipped = replace(q, clip=Clip("eye", np.array([-np.inf, -np.inf, 990.0]),
                                   np.array([np.inf, np.inf, np.inf])))  # fmt: skip
    with pytest.raises(GeometryError, match="cannot move"):
        moved(clipped, np.eye(3), np.zeros(3))


MOVING_EGG = "        texture: {kind: none}\n"
EGG_MOTION = ("        texture: {kind: none}\n"
              "        motion: {axis: y, waveform: sine, amplitude_deg: 20, period_s: 2.0}\n")  # fmt: skip


def test_the_experiment_file_takes_motion_and_refuses_what_cannot_move(tmp_path) -> None:
    from quadprobe.config import build_experiment
    from tests.cli_run import DEMO, edited_demo, run

    exp, _ = build_experiment(edited_demo(tmp_path, MOVING_EGG, EGG_MOTION))
    m = exp.scenes["egg"].surfaces[0].motion
    assert m is not None and m.axis == (0.0, 1.0, 0.0) and m.about == (0.0, 0.0, 2400.0)
    assert (m.waveform, m.amplitude_deg, m.period_s, m.phase_deg) == ("sine", 20.0, 2.0, 0.0)
    assert exp.fingerprint["scene egg: surfaces[0].motion.period_s"] == 2.0
    # a static experiment's fingerprint is what it was before motion existed
    static, _ = build_experiment(DEMO)
    assert not any("motion" in k for k in static.fingerprint)
    scene_level = DEMO.read_text().replace(
        "  - id: saddle\n",
        "  - id: saddle\n    motion: {axis: [0, 1, 1], waveform: constant, period_s: 4}\n",
        1,
    )
    path = tmp_path / "scene.yaml"
    path.write_text(scene_level)
    exp, _ = build_experiment(path)
    m = exp.scenes["saddle"].surfaces[0].motion
    assert m is not None and m.axis == pytest.approx((0.0, 2**-0.5, 2**-0.5))
    for new, message in [
        ("        texture: {kind: none}\n        motion: {period_s: 2}\n",
         "a sine motion needs amplitude_deg above 0"),
        ("        texture: {kind: none}\n        motion: {axis: [0, 0, 0], amplitude_deg: 5, period_s: 1}\n",
         "axis [0, 0, 0] has no direction"),
        ("        texture: {kind: none}\n        motion: {amplitude_deg: 5, period_s: 1, frames_per_cycle: 2}\n",
         "held poses 0 and 1 are both at 0 deg"),
        ("        texture: {kind: none}\n        motion: {amplitude_deg: 5, period_s: 0}\n", "period_s"),
    ]:  # fmt: skip
        code, _, err = run("validate", str(edited_demo(tmp_path, MOVING_EGG, new)))
        assert code == 2 and message in err, err


def test_render_at_a_time_gives_the_pose_of_that_time(tmp_path) -> None:
    from quadprobe.config import build_experiment
    from tests.cli_run import DEMO, edited_demo, run

    path = edited_demo(tmp_path, MOVING_EGG, EGG_MOTION)
    exp, _ = build_experiment(path, resolve=False)
    out = tmp_path / "g.npz"
    code, text, err = run("render", str(path), "--scene", "egg", "--time-s", "0.5",
                          "--gbuffer", str(out))  # fmt: skip
    assert code == 0, err
    assert "pose at 0.5 s" in text
    got = np.load(out)
    want = render_gbuffer(exp.scenes["egg"].at(0.5), exp.camera)
    np.testing.assert_array_equal(got["hit"], want.full("hit"))
    np.testing.assert_array_equal(got["t"], want.full("t"))
    # the reference pose differs (the egg has turned by 20 sin(pi / 2) = 20 degrees)
    still = render_gbuffer(exp.scenes["egg"], exp.camera).full("hit")
    assert (still != want.full("hit")).sum() > 1000
    code, _, err = run(
        "render", str(DEMO), "--scene", "egg", "--time-s", "1", "--gbuffer", str(out)
    )
    assert code == 2 and "does not change over time" in err


def test_an_eyes_view_of_a_moving_scene_turns_about_the_same_point() -> None:
    """Taking an eye's view (the scene moved by -E) and then the pose at t gives the pose at t
    seen by that eye: the motion's point moves with the surfaces."""
    from quadprobe.stimuli.stereo import eye_view

    q = make_surface("ellipsoid", semi_axes=[90, 60, 50], translate=[15, -10, 900])
    m = Motion((0.0, 1.0, 0.0), (15.0, -10.0, 900.0), "sine", 30.0, 1.0)
    scene = _egg_scene(q, m)
    for t in (0.2, 0.7):
        first_view = eye_view(scene, CAM, "left", 40.0).scene.at(t).surfaces[0].quadric
        first_pose = eye_view(scene.at(t), CAM, "left", 40.0).scene.surfaces[0].quadric
        np.testing.assert_allclose(first_view.center, first_pose.center, rtol=0, atol=1e-9)
        np.testing.assert_allclose(first_view.rotation, first_pose.rotation, atol=1e-15)
