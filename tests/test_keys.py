"""No key is lost: keys that arrive together (between two frames, or while the probe blinks and
no input is read) are each handled, in order, by the screen that is current when its turn
comes. Escape then Q in one batch pauses, then quits, whichever screen the batch reached."""

from __future__ import annotations

from pathlib import Path

import pytest

from quadprobe.session.machine import PAUSE_TEXT, Key, Session
from quadprobe.session.recording import TrialWriter, read_session
from quadprobe.session.runner import plan_session
from quadprobe.session.windows import HeadlessWindow
from tests.cli_run import DEMO

ROOT = Path(__file__).resolve().parent.parent


#: Frames after which the window is closed: a session that loses a Q would loop forever.
MAX_FRAMES = 50_000


def _run(plan, source) -> tuple[object, HeadlessWindow]:
    frames = {"n": 0}

    def bounded(frame):
        frames["n"] += 1
        return [Key("close")] if frames["n"] > MAX_FRAMES else source(frame)

    window = HeadlessWindow(60.0, source=bounded)
    window.keep_frames = True
    with TrialWriter(plan.csv_path, layout=plan.task.layout(plan.exp)) as writer:
        result = Session(plan.exp, plan.probes, plan.trials, window, writer,
                         participant=plan.participant, session=plan.session,
                         config_sha256=plan.config_sha256, seed=plan.seed, task=plan.task).run()  # fmt: skip
    return result, window


@pytest.mark.parametrize("experiment", ["demo.yaml", "motion.yaml"])
def test_escape_then_q_in_one_batch_at_the_gauge_quits(tmp_path, experiment) -> None:
    """The observer presses Escape while the probe blinks (no input is read then) and Q 0.7 s
    later: both reach the session in the gauge's first batch. The pause must see the Q."""
    from quadprobe.session.observer import ObserverDriver, SimulatedObserver, truths_of

    plan = plan_session(ROOT / "experiments" / experiment, participant="K1", session=1,
                        out_dir=str(tmp_path))  # fmt: skip
    driver = ObserverDriver(SimulatedObserver(), truths_of(plan.probes))
    gauges = {"n": 0}

    def source(frame):
        if frame.phase == "gauge" and frame.gauge_setting is not None and driver._target is None:
            gauges["n"] += 1
            if gauges["n"] == 3:  # the third trial's gauge: Escape and Q together
                return [Key("escape", time=1.0), Key("q", time=1.7)]
        if frame.text == PAUSE_TEXT:
            return [Key("space")]  # would resume, were the Q lost
        return driver(frame)

    result, window = _run(plan, source)
    assert result.status == "quit", result
    assert [r.trial_index for r in read_session(plan.csv_path)] == [
        t.index for t in plan.trials[:2]]  # fmt: skip
    assert sum(f.text == PAUSE_TEXT for f in window.frames) == 1  # the pause was shown, once


def test_escape_then_q_in_one_batch_on_a_text_page_quits(tmp_path) -> None:
    plan = plan_session(DEMO, participant="K2", session=1, out_dir=str(tmp_path))

    def source(frame):
        if frame.phase == "text" and frame.text != PAUSE_TEXT:
            return [Key("escape"), Key("q")]
        return [Key("space")]

    result, _ = _run(plan, source)
    assert result.status == "quit" and result.recorded == 0


def test_space_then_escape_in_one_batch_on_the_pause_resumes_then_pauses(tmp_path) -> None:
    """Space on the pause page resumes; an Escape in the same batch pauses again at once."""
    plan = plan_session(DEMO, participant="K3", session=1, out_dir=str(tmp_path))
    pauses = {"n": 0}

    def source(frame):
        if frame.text == PAUSE_TEXT:
            pauses["n"] += 1
            return [Key("space"), Key("escape")] if pauses["n"] == 1 else [Key("q")]
        if frame.phase == "text":
            return [Key("escape")]
        return []

    result, _ = _run(plan, source)
    assert result.status == "quit" and result.recorded == 0
    assert pauses["n"] == 2


def test_escape_then_q_in_one_batch_at_a_task_answer_quits(tmp_path) -> None:
    """The tasks' response screens (depth pairs here) hand the rest of a batch on as well."""
    from quadprobe.session.observer import TaskDriver, TaskObserver, task_truths

    plan = plan_session(ROOT / "experiments" / "depth_pairs.yaml", participant="K4", session=1,
                        out_dir=str(tmp_path))  # fmt: skip
    driver = TaskDriver(TaskObserver(seed=1), task_truths(plan.exp, plan.probes), plan.task.keys)
    answers = {"n": 0}

    def source(frame):
        if frame.phase == "response":
            answers["n"] += 1
            if answers["n"] == 1:
                return [Key("escape"), Key("q")]
        if frame.text == PAUSE_TEXT:
            return [Key("space")]
        return driver(frame)

    result, _ = _run(plan, source)
    assert result.status == "quit" and result.recorded == 0
