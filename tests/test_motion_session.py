"""Sessions with moving scenes: every frame at its own pose, the probe carried by the surface,
the gauge turned with it, and the frames of each trial recorded."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tests.cli_run import DEMO, run, with_stereo

EGG_STATIC = "        texture: {kind: none}\n"
EGG_ROCKING = ("        texture: {kind: none}\n"
               "        motion: {axis: y, waveform: sine, amplitude_deg: 25, period_s: 1.0}\n")  # fmt: skip


def _moving_demo(
    tmp_path: Path, motion: str = EGG_ROCKING, projection: str = "perspective"
) -> Path:
    text = DEMO.read_text().replace(EGG_STATIC, motion, 1)
    if projection != "perspective":
        text = text.replace("  - id: egg\n", f"  - id: egg\n    projection: {projection}\n", 1)
    path = tmp_path / "moving.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_each_frame_is_the_pose_of_its_flip_with_the_probe_carried_along(
    tmp_path, projection: str
) -> None:
    """On the headless clock the motion time of stimulus frame k is k / refresh; the probe is at
    its reference point carried by the motion, drawn where the view projects it; the gauge's
    normal is the setting's (at the reference point) turned by the same rotation. Seen
    orthographically, the probe's image is (cx + x, cy - y), the gauge's setting is read along
    the optical axis, and the records' two slant conventions agree."""
    from quadprobe.session.machine import Session
    from quadprobe.session.observer import ObserverDriver, SimulatedObserver, truths_of
    from quadprobe.session.recording import TrialWriter, read_session
    from quadprobe.session.records import MOTION
    from quadprobe.session.runner import plan_session
    from quadprobe.session.windows import HeadlessWindow

    plan = plan_session(_moving_demo(tmp_path, projection=projection), participant="M01",
                        session=1, out_dir=str(tmp_path))  # fmt: skip
    truths = truths_of(plan.probes)
    window = HeadlessWindow(60.0, source=ObserverDriver(SimulatedObserver(), truths))
    window.keep_frames = True
    with TrialWriter(plan.csv_path, layout=MOTION) as writer:
        Session(plan.exp, plan.probes, plan.trials, window, writer, participant="M01", session=1,
                config_sha256=plan.config_sha256, seed=plan.seed, task=plan.task).run()  # fmt: skip
    probes = {r.spec.id: r for r in plan.probes}
    egg = plan.exp.scenes["egg"]
    motion = egg.surfaces[0].motion
    cam = egg.camera_of(plan.exp.view_camera)
    assert cam.orthographic == (projection == "orthographic")
    seen_egg = 0
    frames = [f for f in window.frames if f.scene_id is not None]
    by_probe: dict[str, list] = {}
    previous = None
    for f in frames:
        if f.phase == "stimulus" and previous != "stimulus":  # a trial's first stimulus frame
            by_probe.setdefault(f.probe_id, []).append([])
        by_probe[f.probe_id][-1].append(f)
        previous = f.phase
    for pid, trials in by_probe.items():
        p0 = probes[pid].point.point
        for trial in trials:
            if probes[pid].spec.scene != "egg":
                assert all(f.time_s is None for f in trial)
                continue
            seen_egg += 1
            for k, f in enumerate(trial):
                assert f.time_s == pytest.approx(k / 60.0, abs=1e-9)
                want = motion.move_points(p0, f.time_s)
                np.testing.assert_allclose(f.probe_point, want, rtol=0, atol=1e-9)
                if f.phase == "stimulus" and f.probe_xy is not None:
                    np.testing.assert_allclose(f.probe_xy, cam.project(want), atol=1e-9)
                if f.phase == "gauge":
                    n = motion.move_vectors(f.gauge_setting.normal(cam.sight(p0)), f.time_s)
                    np.testing.assert_allclose(f.gauge_normal, n, atol=1e-12)
    assert seen_egg == sum(t.scene_id == "egg" for t in plan.trials)
    if projection == "orthographic":
        cx, cy = cam.axis_px
        p0 = probes["A"].point
        assert p0.image_xy == pytest.approx((cx + p0.point[0], cy - p0.point[1]), abs=1e-9)
        assert p0.slant_deg == pytest.approx(p0.slant_axis_deg, abs=1e-9)
        assert p0.slant_axis_deg == pytest.approx(30.0, abs=1e-9)  # as the probe asks
        for r in read_session(plan.csv_path):
            if r.scene_id == "egg":
                assert r.true_slant_deg == pytest.approx(r.true_slant_axis_deg, abs=1e-9)
                assert r.response_slant_deg == pytest.approx(r.response_slant_axis_deg, abs=1e-6)
                assert r.angular_error_deg < 0.05  # a noiseless observer, through the gauge's steps


@pytest.mark.gl
@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_a_moving_scene_is_drawn_at_each_pose_as_the_kernel_draws_it(
    tmp_path, projection: str
) -> None:
    from quadprobe.config import build_experiment
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.gl.context import headless_context
    from tests.gl_frames import headless_window, kernel_image, shown

    exp, _ = build_experiment(_moving_demo(tmp_path, projection=projection))
    context = headless_context()
    try:
        composer, window = headless_window(context.ctx, exp)
        window.prepare("egg", None, 0.0)
        images = []
        for tau in (0.0, 0.25, 0.6):
            window.draw(FrameSpec(scene_id="egg", phase="stimulus", time_s=tau))
            assert window.last_render_ms is not None and window.last_render_ms > 0
            got = shown(window, exp)
            np.testing.assert_array_equal(
                got, kernel_image(context.ctx, exp.scenes["egg"].at(tau), exp)
            )
            images.append(got)
            if projection == "orthographic":  # not the perspective image of the same pose
                persp = replace(exp.scenes["egg"].at(tau), projection="perspective")
                assert (got != kernel_image(context.ctx, persp, exp)).mean() > 0.01
        assert (images[0] != images[1]).mean() > 0.01
        assert composer.source["egg"] == "rendered, moving"
    finally:
        context.release()


def test_settling_the_clear_before_the_timed_draw_leaves_the_image_as_it_is(tmp_path) -> None:
    """`draw_image(settle=True)` (the bench's kernel alone, its frame's clear finished first)
    draws the same frame as a session's draw, which queues the clear with the kernel."""
    from quadprobe.config import build_experiment
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.renderer import GLRenderer

    exp, _ = build_experiment(_moving_demo(tmp_path))
    scene = exp.scenes["egg"].at(0.3)
    context = headless_context()
    try:
        ctx = context.ctx
        renderer = GLRenderer(ctx)
        frames = []
        for settle in (False, True):
            with ctx:
                fbo = ctx.simple_framebuffer((exp.camera.width, exp.camera.height), components=4)
                fbo.use()
                fbo.clear(1.0, 0.0, 0.0, 1.0)  # what a back buffer held before: overwritten
            ms = renderer.draw_image(scene, exp.camera, exp.encoding, fbo, settle=settle)
            assert ms > 0
            with ctx:
                frames.append(np.frombuffer(fbo.read(components=3), dtype=np.uint8).copy())
                fbo.release()
        np.testing.assert_array_equal(frames[0], frames[1])
        rgb = frames[0].reshape(-1, 3)
        assert (rgb[:, 0] == rgb[:, 1]).all()  # grey everywhere: the red is gone
    finally:
        context.release()


def test_a_simulated_session_of_a_moving_scene_records_its_frames_and_resumes(tmp_path) -> None:
    from quadprobe.session.recording import read_on_disk
    from quadprobe.session.records import MOTION
    from tests.session_schema import assert_valid_session

    path = _moving_demo(tmp_path)
    out = tmp_path / "out"
    code, _, err = run("simulate", str(path), "--participant", "M02", "--out-dir", str(out))
    assert code == 0, err
    csv_path = out / "sub-M02_ses-1_task-demo.csv"
    assert_valid_session(csv_path, "motion")
    rows = [r for _, r in read_on_disk(csv_path).records]
    for r in rows:
        assert r.frames_shown >= 60  # one second of stimulus at 60 Hz, then the gauge
        if r.scene_id == "egg":
            assert r.worst_frame_ms is not None and r.worst_frame_ms > 0
        else:
            assert r.worst_frame_ms is None  # a still scene renders nothing per frame
        assert r.frames_dropped == 0  # the headless clock never drops one
    entry = json.loads(csv_path.with_suffix(".json").read_text())["starts"][-1]
    # every interval between two frames is a frame interval, except the one pause per trial
    # that held its stimulus preparation (before its first frame: never a dropped frame)
    assert entry["preparation_gaps_ms"]["n"] == len(rows)
    assert entry["frame_intervals_ms"]["n"] + len(rows) == entry["frames"] - 1
    assert entry["frame_intervals_ms"]["median"] == pytest.approx(1000 / 60, abs=1e-3)
    moving = entry["moving_frame_render_ms"]
    assert moving["n"] == sum(r.frames_shown for r in rows if r.scene_id == "egg")
    assert moving["max"] == pytest.approx(max(r.worst_frame_ms or 0 for r in rows), abs=1e-3)
    assert entry["stimuli_shown"]["egg"] == "rendered, moving"
    # a crash in the middle of a row: repaired and continued, in the motion layout
    lines = csv_path.read_bytes().splitlines(keepends=True)
    csv_path.write_bytes(b"".join(lines[:5]) + lines[5][:-30])
    code, _, err = run("simulate", str(path), "--participant", "M02", "--out-dir", str(out),
                       "--resume", "--no-draw")  # fmt: skip
    assert code == 0, err
    on_disk = read_on_disk(csv_path)
    assert on_disk.layout is MOTION and len(on_disk.records) == len(rows)


@pytest.mark.parametrize("mode", ["side_by_side", "interleaved_rows"])
def test_a_simulated_stereo_session_of_a_moving_scene_draws_each_eye_at_every_pose(
    tmp_path, mode: str
) -> None:
    """A moving scene on a stereo display: every frame draws each eye's image at its pose (in
    place on the display frame), and the session records it as the monocular one does, in the
    stereo-motion layout (each eye's probe image and disparity, the frames, the worst frame)."""
    from quadprobe.session.recording import read_on_disk
    from tests.session_schema import assert_valid_session

    path = _moving_demo(tmp_path)
    path.write_text(with_stereo(path.read_text(), f"{{mode: {mode}}}"))
    out = tmp_path / "out"
    code, _, err = run("simulate", str(path), "--participant", "M03", "--out-dir", str(out))
    assert code == 0, err
    csv_path = out / "sub-M03_ses-1_task-demo.csv"
    assert_valid_session(csv_path, "stereo-motion")
    rows = [r for _, r in read_on_disk(csv_path).records]
    moving = [r for r in rows if r.scene_id == "egg"]
    assert moving and all(r.frames_shown >= 60 and r.frames_dropped == 0 for r in rows)
    assert all(r.worst_frame_ms is not None and r.worst_frame_ms > 0 for r in moving)
    entry = json.loads(csv_path.with_suffix(".json").read_text())["starts"][-1]
    assert entry["stimuli_shown"]["egg/left"] == entry["stimuli_shown"]["egg/right"] == (
        "rendered, moving")  # fmt: skip
    assert entry["moving_frame_render_ms"]["n"] == sum(r.frames_shown for r in moving)


def test_motion_yaml_is_simulated_and_analysed(tmp_path) -> None:
    """The bundled structure-from-motion study: the VSS rocking conditions and the turning
    saddle, simulated (without drawing: the drawn frames are tested above) and analysed."""
    import csv

    motion = Path(__file__).resolve().parent.parent / "experiments" / "motion.yaml"
    code, _, err = run("validate", str(motion))
    assert code == 0, err
    code, _, err = run("simulate", str(motion), "--participant", "SIM01", "--out-dir",
                       str(tmp_path), "--no-draw")  # fmt: skip
    assert code == 0, err
    code, _, err = run("analyze", str(tmp_path / "sub-SIM01_ses-1_task-motion.csv"),
                         "--out", str(tmp_path / "analysis"))  # fmt: skip
    assert code == 0, err
    with (tmp_path / "analysis" / "reconstruction.csv").open() as f:
        recs = {r["scene_id"]: r for r in csv.DictReader(f)}
    assert set(recs) == {"rock2", "rock4", "rock8", "rock8_ortho", "saddle"}
    for r in recs.values():
        assert int(r["n_probes"]) >= 7 and float(r["affine_r2"]) > 0.99


@pytest.mark.gl
def test_preview_writes_each_moving_scenes_poses_as_a_strip_and_an_animation(tmp_path) -> None:
    from PIL import Image

    from quadprobe.config import build_experiment
    from quadprobe.preview import ANIMATION_FPS, motion_poses

    path = _moving_demo(tmp_path, EGG_ROCKING.replace("period_s: 1.0", "period_s: 1.0, "
                                                      "phase_deg: 90, frames_per_cycle: 4"))  # fmt: skip
    code, _, err = run("preview", str(path), "--out", str(tmp_path / "pv"))
    assert code == 0, err
    exp, _ = build_experiment(path, resolve=False)
    strip_times, anim_times = motion_poses(exp.scenes["egg"])
    assert strip_times == [0.0, 0.25, 0.5, 0.75]  # the held poses
    assert len(anim_times) == ANIMATION_FPS  # one 1 s cycle
    with Image.open(tmp_path / "pv" / "egg_motion.png") as f:
        strip = f.copy()
    assert strip.size == (4 * 480, 270)
    tiles = [np.asarray(strip.crop((k * 480, 30, (k + 1) * 480, 270))) for k in range(4)]
    assert (tiles[0] != tiles[1]).mean() > 0.01  # +25 and 0 degrees differ
    np.testing.assert_array_equal(tiles[1], tiles[3])  # 0 degrees twice a cycle
    # one cycle: 20 frames of 50 ms, the 5 frames of each held pose stored as one of 250 ms
    with Image.open(tmp_path / "pv" / "egg_motion.gif") as gif:
        assert gif.n_frames == 4
        durations = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
    assert durations == [250, 250, 250, 250]
    assert not (tmp_path / "pv" / "saddle_motion.png").exists()  # the saddle stands still


def test_validation_warns_when_the_motion_turns_a_probe_away(tmp_path) -> None:
    code, out, err = run("validate", str(_moving_demo(
        tmp_path, EGG_STATIC + "        motion: {axis: y, waveform: constant, period_s: 4}\n")))  # fmt: skip
    assert code == 0, err
    assert "probe 'centre': its motion turns it away from the eye at 33 of 64 poses" in out + err
    code, out, err = run("validate", str(_moving_demo(tmp_path)))  # 25 degrees: always in view
    assert code == 0 and "turns it away" not in out + err
