"""Whole sessions headless with the simulated observer: the CSV, the sidecar, crash and resume."""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from quadprobe.config import build_experiment
from quadprobe.schemas import SCHEMA_DIR
from quadprobe.session.observer import expected_mean_angle_deg
from quadprobe.session.recording import read_session
from quadprobe.session.schedule import ProbeRef, build_schedule, session_seed
from tests.cli_run import run
from tests.session_schema import assert_valid_session

ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "experiments" / "demo.yaml"


def experiment(tmp_path: Path, repetitions: int, name: str = "exp.yaml") -> Path:
    text = DEMO.read_text().replace(
        "design: {repetitions: 2, order: random, practice_trials: 2, break_every: 40}",
        f"design: {{repetitions: {repetitions}, order: random, practice_trials: 2, break_every: 40}}",
    )
    path = tmp_path / name
    path.write_text(text)
    return path


def expected_order(path: Path, participant: str, session: int) -> list[tuple[int, str]]:
    exp, resolved = build_experiment(path)
    d = exp.design
    trials = build_schedule([ProbeRef(r.spec.id, r.spec.scene) for r in resolved], repetitions=d.repetitions,
                            order=d.order, practice_trials=d.practice_trials, break_every=d.break_every,
                            seed=session_seed(exp.seed, participant, session))  # fmt: skip
    return [(t.index, t.probe_id) for t in trials]


def test_noise_free_session_records_the_truth(tmp_path: Path) -> None:
    code, _out, err = run("simulate", str(DEMO), "--participant", "P01", "--out-dir", str(tmp_path))
    assert code == 0, err
    csv_path = tmp_path / "sub-P01_ses-1_task-demo.csv"
    rows = read_session(csv_path)
    assert [(r.trial_index, r.probe_id) for r in rows] == expected_order(DEMO, "P01", 1)
    assert max(r.angular_error_deg for r in rows) < 1e-6
    schema = json.loads((SCHEMA_DIR / "trial.schema.json").read_text())
    for r in rows:
        jsonschema.validate(r.model_dump(mode="json"), schema)
    assert all(r.rt_s > 0 and r.response_s > r.stimulus_onset_s for r in rows)
    side = json.loads((tmp_path / "sub-P01_ses-1_task-demo.json").read_text())
    assert side["status"] == "completed" and side["trials_on_disk"] == len(rows)
    assert len(side["config_sha256"]) == 64 and side["config"] == DEMO.read_bytes().decode()
    entry = side["starts"][-1]
    # every scene was checked against the reference, and the window showed the checked images
    assert set(entry["stimulus_qa"]["scenes"]) == {"egg", "saddle"}
    assert entry["stimuli_shown"] == {"egg": "checked image", "saddle": "checked image"}
    up = entry["startup"]
    assert 0 < up["s_to_first_frame"] <= up["s_to_first_stimulus"] < 600
    first = datetime.fromisoformat(up["first_frame_utc"])
    assert first <= datetime.fromisoformat(up["first_stimulus_utc"])
    assert datetime.fromisoformat(entry["started_utc"]) <= first


def test_noisy_observer_error_matches_the_spread(tmp_path: Path) -> None:
    path = experiment(tmp_path, 40)
    code, _, err = run(
        "simulate",
        str(path),
        "--participant",
        "P02",
        "--out-dir",
        str(tmp_path),
        "--noise-deg",
        "5",
    )
    assert code == 0, err
    errs = np.array(
        [
            r.angular_error_deg
            for r in read_session(tmp_path / "sub-P02_ses-1_task-demo.csv")
            if not r.practice
        ]
    )
    assert errs.size == 240
    assert abs(errs.mean() - expected_mean_angle_deg(5.0)) <= 4 * errs.std() / math.sqrt(errs.size)


def test_slant_gain_shows_in_the_responses(tmp_path: Path) -> None:
    code, _, err = run(
        "simulate",
        str(DEMO),
        "--participant",
        "P03",
        "--out-dir",
        str(tmp_path),
        "--slant-gain",
        "0.7",
    )
    assert code == 0, err
    for r in read_session(tmp_path / "sub-P03_ses-1_task-demo.csv"):
        assert r.response_slant_deg == pytest.approx(0.7 * r.true_slant_deg, abs=1e-6)


def test_existing_session_is_refused_and_other_participants_differ(tmp_path: Path) -> None:
    assert run("simulate", str(DEMO), "--participant", "P04", "--out-dir", str(tmp_path))[0] == 0
    code, _, err = run("simulate", str(DEMO), "--participant", "P04", "--out-dir", str(tmp_path))
    assert code == 2 and "already exists" in err and "--resume" in err
    assert expected_order(DEMO, "P04", 1) != expected_order(DEMO, "P05", 1)


def test_kill_minus_9_then_resume_records_every_trial_once(tmp_path: Path) -> None:
    path = experiment(tmp_path, 300)  # 1802 trials: long enough to kill in the middle
    csv_path = tmp_path / "sub-P09_ses-1_task-demo.csv"
    cmd = [
        sys.executable,
        "-m",
        "app",
        "simulate",
        str(path),
        "--participant",
        "P09",
        "--out-dir",
        str(tmp_path),
        "--no-draw",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.time() + 120
    while time.time() < deadline:
        if csv_path.exists() and csv_path.read_bytes().count(b"\n") > 200:
            break
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    first = read_session(csv_path) if csv_path.read_bytes().endswith(b"\n") else None
    n_before = csv_path.read_bytes().count(b"\n") - 1
    assert 200 <= n_before < 1802, "the kill came too late to test a resume"
    code, _out, err = run(
        "simulate",
        str(path),
        "--participant",
        "P09",
        "--out-dir",
        str(tmp_path),
        "--resume",
        "--no-draw",
    )
    assert code == 0, err
    rows = read_session(csv_path)
    assert [(r.trial_index, r.probe_id) for r in rows] == expected_order(path, "P09", 1)
    assert len({r.trial_index for r in rows}) == len(rows) == 1802
    assert_valid_session(csv_path)
    if first is not None:
        assert rows[: len(first)] == first  # nothing already on disk changed


def _demo_composer(exp):
    """Return a headless context and a frame composer of the demo (no dithering)."""
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.stimuli.gl.context import headless_context

    context = headless_context()
    composer = FrameComposer(context.ctx, scenes=exp.scenes, camera=exp.camera, encoding=exp.encoding,
                             background_luminance=0.05, probe_luminance=1.0,
                             dither=False)  # fmt: skip
    return context, composer


@pytest.mark.gl
def test_the_headless_window_draws_the_probe_and_the_gauge() -> None:
    """Frames drawn off screen: the probe dot when it is on, the gauge figure, the stimulus."""
    from quadprobe.session.machine import FrameSpec
    from quadprobe.session.windows import HeadlessWindow

    exp, resolved = build_experiment(DEMO)
    context, composer = _demo_composer(exp)
    window = HeadlessWindow(60.0, composer=composer)
    w, h = exp.camera.width, exp.camera.height

    def pixel(x: int, y: int) -> int:
        rows = np.frombuffer(window.read(), dtype=np.uint8).reshape(h, w)[::-1]
        return int(rows[y, x])

    window.prepare("egg")
    window.draw(FrameSpec(scene_id="egg", phase="stimulus"))
    off = pixel(960, 540)
    window.draw(
        FrameSpec(scene_id="egg", probe_xy=(960.5, 540.5), probe_radius_px=4, phase="stimulus")
    )
    assert pixel(960, 540) == 255 and off < 250  # the probe, at luminance 1, over the egg
    from quadprobe.session.gauge import GaugeSetting, gauge_outline

    probe = next(r for r in resolved if r.spec.id == "centre")
    circle, stick = gauge_outline(GaugeSetting(0.0, 0.0), probe.point.point, exp.camera, 30.0)
    window.draw(FrameSpec(scene_id="egg", gauge_circle=circle, gauge_stick=stick, phase="gauge"))
    rows = np.frombuffer(window.read(), dtype=np.uint8).reshape(h, w)[::-1]
    ring = rows[540 - 32 : 540 + 33, 960 - 32 : 960 + 33]
    assert (ring == 255).sum() > 100  # the gauge's circle, 30 px around the probe
    context.release()


@pytest.mark.gl
def test_the_marks_are_drawn_as_configured_with_an_outline_of_their_own() -> None:
    """A gauge's line at its luminance's code, flanked by its outline's; without the outline,
    the stimulus shows beside the line; a dot's ring likewise; the stick's length follows."""
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.session.gauge import GaugeSetting, Marks, gauge_outline
    from quadprobe.session.machine import FrameSpec
    from quadprobe.session.windows import HeadlessWindow
    from quadprobe.stimuli.gl.context import headless_context

    exp, resolved = build_experiment(DEMO)
    probe = next(r for r in resolved if r.spec.id == "centre")
    w, h = exp.camera.width, exp.camera.height
    context = headless_context()
    try:
        for marks in (Marks(gauge_luminance=0.5, gauge_width_px=3.0, gauge_outline_px=2.0,
                            gauge_outline_luminance=0.0, probe_outline_px=2.0),
                      Marks(gauge_outline_px=0.0, probe_outline_px=0.0)):  # fmt: skip
            composer = FrameComposer(context.ctx, scenes=exp.scenes, camera=exp.camera,
                                     encoding=exp.encoding, background_luminance=0.05,
                                     probe_luminance=1.0, dither=False, marks=marks)  # fmt: skip
            window = HeadlessWindow(60.0, composer=composer)
            window.prepare("egg")
            window.draw(FrameSpec(scene_id="egg", phase="stimulus"))
            plain = np.frombuffer(window.read(), dtype=np.uint8).reshape(h, w)[::-1].copy()
            circle, stick = gauge_outline(GaugeSetting(0.0, 0.0), probe.point.point, exp.camera,
                                          30.0)  # fmt: skip
            window.draw(FrameSpec(scene_id="egg", gauge_circle=circle, gauge_stick=stick,
                                  probe_xy=(960.5, 540.5), probe_radius_px=4, phase="gauge"))  # fmt: skip
            rows = np.frombuffer(window.read(), dtype=np.uint8).reshape(h, w)[::-1]
            # the circle's topmost point, straight above the probe: along the column through it
            top = round(float(circle[:, 1].min()))
            column = rows[top - 6 : top + 7, 960].astype(int)
            line = composer.overlay.code(marks.gauge_luminance) * 255
            assert np.abs(column - line).min() <= 1  # the line itself
            dark = composer.overlay.code(0.0) * 255
            if marks.gauge_outline_px > 0:
                assert np.abs(column - dark).min() <= 1  # the outline beside it
            else:  # the stimulus right beside the line, unchanged
                assert rows[top - 4, 960] == plain[top - 4, 960]
            ring = rows[540, 960 + 5]  # just outside the 4 px dot
            if marks.probe_outline_px > 0:
                assert abs(int(ring) - dark) <= 1
            else:
                assert ring == plain[540, 960 + 5]
    finally:
        context.release()
    # the stick is stick_length times the radius
    setting = GaugeSetting(60.0, 0.0)
    _, one = gauge_outline(setting, probe.point.point, exp.camera, 30.0)
    _, two = gauge_outline(setting, probe.point.point, exp.camera, 30.0, stick_length=2.0)
    np.testing.assert_allclose(two[0], one[0])
    assert np.linalg.norm(two[1] - two[0]) == pytest.approx(
        2 * np.linalg.norm(one[1] - one[0]), rel=0.02
    )  # perspective: the longer stick reaches a little deeper


def test_the_marks_are_set_in_the_experiment_and_recorded_in_the_sidecar(tmp_path) -> None:
    import json

    text = DEMO.read_text().replace("  gauge: {radius_px: 30}", "  gauge: {radius_px: 30, "
                                    "luminance: 0.8, line_width_px: 2.5, stick_length: 1.5, "
                                    "outline_px: 1.5, outline_luminance: 0.02}")  # fmt: skip
    assert text != DEMO.read_text()
    path = tmp_path / "marked.yaml"
    path.write_text(text)
    code, _, err = run("simulate", str(path), "--participant", "M1", "--out-dir", str(tmp_path),
                       "--no-draw")  # fmt: skip
    assert code == 0, err
    entry = json.loads((tmp_path / "sub-M1_ses-1_task-demo.json").read_text())["starts"][-1]
    assert entry["marks"] == {
        "gauge_luminance": 0.8, "gauge_width_px": 2.5, "gauge_outline_px": 1.5,
        "gauge_outline_luminance": 0.02, "stick_length": 1.5, "probe_outline_px": 1.0,
        "probe_outline_luminance": 0.0,
    }  # fmt: skip
    from quadprobe.config import build_experiment as build

    plain, _ = build(DEMO, resolve=False)
    defaults = DEMO.read_text().replace("  gauge: {radius_px: 30}", "  gauge: {radius_px: 30, "
                                        "luminance: 1.0, outline_px: 1.0}")  # fmt: skip
    (tmp_path / "defaults.yaml").write_text(defaults)
    same, _ = build(tmp_path / "defaults.yaml", resolve=False)
    assert same.fingerprint == plain.fingerprint  # defaults given: sessions still resume
    bad = DEMO.read_text().replace("  gauge: {radius_px: 30}", "  gauge: {radius_px: 30, "
                                   "line_width_px: 0}")  # fmt: skip
    (tmp_path / "bad.yaml").write_text(bad)
    code, _, err = run("validate", str(tmp_path / "bad.yaml"))
    assert code == 2 and "line_width_px" in err


@pytest.mark.gl
def test_a_repeated_frame_is_not_redrawn_and_looks_the_same() -> None:
    """The off-screen target keeps its pixels: skipping a frame equal to the last changes
    nothing that is read back, and a changed frame is always drawn."""
    from quadprobe.session.machine import FrameSpec
    from quadprobe.session.windows import HeadlessWindow

    exp, _ = build_experiment(DEMO)
    context, composer = _demo_composer(exp)
    window = HeadlessWindow(60.0, composer=composer)
    window.prepare("egg")
    on = FrameSpec(scene_id="egg", probe_xy=(960.5, 540.5), probe_radius_px=4, phase="stimulus")
    off = FrameSpec(scene_id="egg", phase="stimulus")
    window.draw(on)
    first_on = window.read()
    window.draw(off)
    first_off = window.read()
    assert first_on != first_off
    for frame in (off, off, on, on, on, off, FrameSpec(text="a page"), FrameSpec(), off):
        window.draw(frame)
    # the same frame drawn from scratch on a second window
    fresh = HeadlessWindow(60.0, composer=composer)
    fresh.draw(off)
    assert window.read() == fresh.read() == first_off
    assert window.composed == 7  # on, off, on, off, text, background, off: repeats skipped
    assert window.clock.now() == pytest.approx(11 / 60.0)  # every frame still takes its refresh
    context.release()


@pytest.mark.gl
def test_the_window_shows_the_image_the_stimulus_qa_checked(tmp_path: Path) -> None:
    """The QA's image is the one drawn (uploaded, not rendered again), dithered as configured;
    without a QA the window renders it with the same settings, to the same pixels."""
    from quadprobe.preview import stimulus_qa
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.session.machine import FrameSpec
    from quadprobe.session.windows import HeadlessWindow
    from quadprobe.stimuli.cache import RENDERS
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.renderer import GLRenderer

    path = tmp_path / "dithered.yaml"
    path.write_text(
        DEMO.read_text().replace(
            "background_luminance: 0.05", "background_luminance: 0.05\n  dither: true"
        )
    )
    exp, _ = build_experiment(path)
    assert exp.display.dither
    w, h = exp.camera.width, exp.camera.height
    context = headless_context()

    def shown() -> tuple[bytes, dict[str, str]]:
        composer = FrameComposer(context.ctx, scenes=exp.scenes, camera=exp.camera,
                                 encoding=exp.encoding, background_luminance=0.05,
                                 probe_luminance=1.0, dither=True)  # fmt: skip
        window = HeadlessWindow(60.0, composer=composer)
        window.prepare("egg")
        window.draw(FrameSpec(scene_id="egg", phase="stimulus"))
        return window.read(), window.stimulus_sources

    RENDERS.clear()
    rendered, source = shown()
    assert source == {"egg": "rendered"}
    RENDERS.clear()
    qa = stimulus_qa(exp, GLRenderer(context.ctx))
    uploaded, source = shown()
    assert source == {"egg": "checked image"}
    assert uploaded == rendered  # uploading the QA's image draws the very same pixels
    codes = np.frombuffer(uploaded, dtype=np.uint8).reshape(h, w)[::-1]
    digest = hashlib.sha256(np.ascontiguousarray(codes).tobytes()).hexdigest()
    assert digest == qa["egg"]["image_sha256"] and qa["egg"]["dither"] is True
    # dithering is on: the undithered image differs in some pixels of the shaded egg
    plain = GLRenderer(context.ctx).image(exp.scenes["egg"], exp.camera, exp.encoding,
                                          precision=str(qa["egg"]["precision"]))  # fmt: skip
    assert (plain.codes != codes).any()
    context.release()


def test_breaks_pause_and_quit_keep_every_completed_trial(tmp_path: Path) -> None:
    """Escape pauses and Q ends the session: the completed trials are on disk, the rest are not."""
    from quadprobe.session.machine import BREAK_TEXT, PAUSE_TEXT, Key, Session
    from quadprobe.session.observer import ObserverDriver, SimulatedObserver, truths_of
    from quadprobe.session.recording import TrialWriter
    from quadprobe.session.runner import plan_session
    from quadprobe.session.windows import HeadlessWindow

    text = DEMO.read_text().replace(
        "practice_trials: 2, break_every: 40", "practice_trials: 0, break_every: 2"
    )
    path = tmp_path / "breaks.yaml"
    path.write_text(text)
    plan = plan_session(path, participant="Q01", session=1, out_dir=str(tmp_path))
    truths = truths_of(plan.probes)
    driver = ObserverDriver(SimulatedObserver(), truths)
    gauges = {"n": 0}

    def source(frame):
        if frame.phase == "gauge" and frame.gauge_setting is not None and driver._target is None:
            gauges["n"] += 1
            if gauges["n"] == 3:  # at the third trial's gauge: pause, then quit
                return [Key("escape")]
        if frame.text == PAUSE_TEXT:
            return [Key("q")]
        return driver(frame)

    window = HeadlessWindow(60.0, source=source)
    window.keep_frames = True
    with TrialWriter(plan.csv_path) as writer:
        result = Session(plan.exp, plan.probes, plan.trials, window, writer, participant="Q01", session=1,
                         config_sha256=plan.config_sha256, seed=plan.seed, task=plan.task).run()  # fmt: skip
    assert result.status == "quit" and result.recorded == 2
    rows = read_session(plan.csv_path)
    assert [r.trial_index for r in rows] == [0, 1]
    assert any(f.text == BREAK_TEXT for f in window.frames)  # a break after the first two trials
    assert any(f.text == PAUSE_TEXT for f in window.frames)


def test_escape_and_q_work_on_every_text_screen(tmp_path: Path) -> None:
    """At the instructions Escape pauses and Q quits (closing the window sends both)."""
    from quadprobe.session.machine import PAUSE_TEXT, Key, Session
    from quadprobe.session.recording import TrialWriter
    from quadprobe.session.runner import plan_session
    from quadprobe.session.windows import HeadlessWindow
    from quadprobe.tasks.gauge import INSTRUCTIONS

    plan = plan_session(DEMO, participant="Q02", session=1, out_dir=str(tmp_path))

    def source(frame):
        if frame.text == INSTRUCTIONS:
            return [Key("escape")]
        if frame.text == PAUSE_TEXT:
            return [Key("q")]
        return []

    window = HeadlessWindow(60.0, source=source)
    with TrialWriter(plan.csv_path) as writer:
        result = Session(plan.exp, plan.probes, plan.trials, window, writer, participant="Q02", session=1,
                         config_sha256=plan.config_sha256, seed=plan.seed, task=plan.task).run()  # fmt: skip
    assert result.status == "quit" and result.recorded == 0
    assert read_session(plan.csv_path) == []


def test_a_slow_preparation_is_no_dropped_frame_but_a_late_stimulus_frame_is(
    tmp_path: Path,
) -> None:
    """The pause that holds a trial's stimulus preparation (the last frame stays on screen) is
    recorded as a preparation gap, not as a dropped frame of the trial; a frame of the trial
    shown two refreshes late counts as dropped, in its own trial only. The cyclic garbage
    collector is held off while a trial runs, and back on between trials."""
    import gc

    from quadprobe.session.machine import Session
    from quadprobe.session.observer import ObserverDriver, SimulatedObserver, truths_of
    from quadprobe.session.recording import TrialWriter
    from quadprobe.session.runner import plan_session
    from quadprobe.session.windows import HeadlessWindow

    plan = plan_session(DEMO, participant="G01", session=1, out_dir=str(tmp_path))
    driver = ObserverDriver(SimulatedObserver(), truths_of(plan.probes))
    collector: list[bool] = []

    class SlowWindow(HeadlessWindow):
        stimulus_frames = 0

        def prepare(self, scene_id, dot_seeds=None, time_s=None):
            collector.append(gc.isenabled())
            super().prepare(scene_id, dot_seeds, time_s)
            self.clock.advance(0.25)  # a quarter second to get the stimulus ready

        def draw(self, frame):
            if frame.phase == "stimulus":
                SlowWindow.stimulus_frames += 1
                if SlowWindow.stimulus_frames == 90:  # in the second trial: two refreshes late
                    self.clock.advance(2.0 / self.refresh_hz)
            return super().draw(frame)

    window = SlowWindow(60.0, source=driver)
    with TrialWriter(plan.csv_path) as writer:
        session = Session(plan.exp, plan.probes, plan.trials, window, writer, participant="G01",
                          session=1, config_sha256=plan.config_sha256, seed=plan.seed, task=plan.task)  # fmt: skip
        result = session.run()
    assert result.status == "completed"
    rows = read_session(plan.csv_path)
    assert len(rows) == len(plan.trials) >= 3
    per_trial = 60  # duration_s 1.0 at 60 Hz: the 90th stimulus frame is the second trial's
    assert plan.exp.trial.probe.duration_s * 60.0 == per_trial
    assert [r.frames_dropped for r in rows] == [0, 1] + [0] * (len(rows) - 2)
    assert result.frames_dropped == 1
    assert len(session.preparation_gaps) == len(rows)
    assert min(session.preparation_gaps) >= 250.0
    assert max(session.intervals) < 1.5 * 1000.0 / 60.0 + 2.0 * 1000.0 / 60.0
    assert collector == [False] * len(rows)  # held off in every trial
    assert gc.isenabled()  # and on again after the session
