"""One participant's session run in a browser, recorded as a lab session is.

`OnlineSession` holds what `quadprobe run` holds for a lab session: the session's lock (one
writer), its plan (the experiment, the resolved probes, the schedule from the same seed), its
CSV writer (fsync per trial, the torn-row rules, resume) and its sidecar. The browser reports
each trial as it ends: the input the participant gave (the gauge's drags and keys, a keyed
task's answer key) and the times; the engine runs the task's own trial (`Task.run_trial`)
against `BrowserWindow`, which hands it that input at its response screen, so every truth and
response column is the engine's and the CSV reads as a lab session's (`analyze`, `export-bids`
work on it unchanged); the time columns are the page's.

A trial is accepted once: a repeat (a send retried after its answer was lost) is acknowledged
and ignored; a trial past the next one the schedule expects, or one the schedule does not hold,
is refused, so the page sends the ones before it first.

Tasks: those the registry gives a page runner (`Task.web_runner`); the others are refused,
with the task's reason (`Task.web_refusal`).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from quadprobe.session.lock import SessionLock
from quadprobe.session.machine import Drag, Event, FrameSpec, Key, Session
from quadprobe.session.recording import write_sidecar
from quadprobe.session.runner import (
    SessionPlan,
    SessionSetupError,
    decide_start,
    open_writer,
    plan_session,
    session_path,
    start_sidecar,
)
from quadprobe.session.task import timing_cells

#: The most input events one trial may report (a participant's drags and keys).
MAX_EVENTS = 100_000
#: The keys a page may report besides a task's answer keys: the gauge's arrows and its Space
#: or Enter (the page keeps Escape and the window's closing to itself).
ARROWS = ("left", "right", "up", "down")
PAGE_KEYS = (*ARROWS, "space", "enter")
#: Frames of a response screen drawn after the reported input ran out: the input did not end
#: the trial.
_IDLE_FRAMES = 3


class TrialRefusedError(ValueError):
    """A trial report the session does not take: why, for the page and the log."""


class BrowserWindow:
    """The participant's browser as the session's display: what the page measured. The page
    shows the frames; the engine runs the task's own trial against this window, each frame a
    refresh after the last, the trial's reported input arriving at its response screen
    (`load`), so that every cell but the times is what the lab's session would record."""

    stereo_output: str | None = None

    def __init__(self, refresh_hz: float) -> None:
        self.refresh_hz = refresh_hz
        self._t = 0.0
        self._input: list[Event] = []
        self._responding = False
        self._idle = 0

    def load(self, events: list[Event]) -> None:
        """The input of the next trial to replay."""
        self._input, self._responding, self._idle = list(events), False, 0

    def prepare(self, scene_id: str, dot_seeds: object = None, time_s: object = None) -> None:
        """The page prepares its stimuli itself (nothing to do here)."""

    def draw(self, frame: FrameSpec) -> float:
        self._responding = frame.phase in ("gauge", "response")
        if self._responding and not self._input:
            self._idle += 1
            if self._idle > _IDLE_FRAMES:
                raise TrialRefusedError("the input does not end the trial (no answer key)")
        self._t += 1.0 / self.refresh_hz
        return self._t

    def events(self) -> list[Event]:
        if not self._responding:
            return []
        out, self._input = self._input, []
        return out


def _finite(payload: dict[str, Any], name: str, lo: float = 0.0, hi: float = 1e7) -> float:
    value = payload.get(name)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TrialRefusedError(f"{name}: a finite number is needed")
    if not lo <= float(value) <= hi:
        raise TrialRefusedError(f"{name} {value}: from {lo:g} to {hi:g}")
    return float(value)


def input_events(events: object, keys: Iterable[str]) -> list[Event]:
    """A trial's reported input as the session's events: drags of (dx, dy) design pixels and
    key presses (`keys`: the names the task and the page take)."""
    if not isinstance(events, list) or len(events) > MAX_EVENTS:
        raise TrialRefusedError(f"events: a list of at most {MAX_EVENTS} input events is needed")
    allowed = set(keys)
    out: list[Event] = []
    for ev in events:
        if not isinstance(ev, list) or not ev:
            raise TrialRefusedError(
                "an input event is a list: ['drag', dx, dy] or ['key', name, shift]"
            )
        kind = ev[0]
        if kind == "drag" and len(ev) == 3 and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            and abs(v) <= 1e6 for v in ev[1:]
        ):  # fmt: skip
            out.append(Drag(float(ev[1]), float(ev[2])))
        elif kind == "key" and len(ev) == 3 and ev[1] in allowed and isinstance(ev[2], bool):
            out.append(Key(str(ev[1]), shift=ev[2]))
        else:
            raise TrialRefusedError(
                f"input event {ev!r}: not a drag or a key of {', '.join(sorted(allowed))}"
            )
    # the arrows adjust; any other key answers, and the answer ends the trial's input
    answers = [k for k, ev in enumerate(out) if isinstance(ev, Key) and ev.name not in ARROWS]
    if answers != [len(out) - 1]:
        raise TrialRefusedError("events: the input ends with its one answer key (Space or "
                                "Enter for the gauge, the task's key otherwise)")  # fmt: skip
    return out


def page_schedule(plan: SessionPlan) -> list[dict[str, Any]]:
    """What the page shows of each trial of a planned session: its scene and probe, practice
    and breaks, and what the task adds (`Task.web_trial`: the marks' image points, a gauge's
    initial setting); never a truth value it could compute from."""
    probes = {p.spec.id: p for p in plan.probes}
    return [{"index": trial.index, "scene_id": trial.scene_id, "probe_id": trial.probe_id,
             "practice": trial.practice, "break_before": trial.break_before,
             **plan.task.web_trial(plan.exp, probes, trial, plan.seed)}
            for trial in plan.trials]  # fmt: skip


class OnlineSession:
    """A browser session's recording (module docstring); `close` ends it."""

    def __init__(self, source: Path, *, participant: str, session: int, out_dir: str | None,
                 browser: dict[str, Any] | None = None) -> None:  # fmt: skip
        self.lock = SessionLock(session_path(source, participant=participant, session=session,
                                             out_dir=out_dir)).acquire()  # fmt: skip
        try:
            self.plan = plan_session(source, participant=participant, session=session,
                                     out_dir=out_dir)  # fmt: skip
            task = self.plan.task
            if task.web_runner is None:
                raise SessionSetupError(f"task {task.name}: {task.web_refusal}")
            # the first contact starts the session; any later one (a reload, another tab, the
            # server restarted) resumes it
            state = decide_start(self.plan, resume=self.plan.csv_path.exists())
            self.writer, fixed = open_writer(self.plan, state)
            info = browser or {}
            refresh = float(info.get("refresh_hz", self.plan.exp.display.refresh_hz))
            self.window = BrowserWindow(refresh)
            self.info = start_sidecar(self.plan, state, self.writer, fixed, self.window,
                                      {"window": "a participant's browser", **info})  # fmt: skip
            write_sidecar(self.plan.sidecar_path, self.info)
        except BaseException:
            self.lock.release()
            raise
        p = self.plan
        self.session = Session(p.exp, p.probes, p.trials, self.window, self.writer,
                               participant=p.participant, session=p.session,
                               config_sha256=self.info["config_sha256"], seed=p.seed,
                               task=p.task)  # fmt: skip
        self.keys = (*PAGE_KEYS, *self.plan.task.keys)
        self._mutex = threading.Lock()

    @property
    def next_index(self) -> int:
        """The trial the schedule expects next: after every one on disk."""
        return len(self.writer.completed)

    def schedule(self) -> list[dict[str, Any]]:
        """What the page shows of each trial (`page_schedule`)."""
        return page_schedule(self.plan)

    def record(self, payload: dict[str, Any]) -> str:
        """Record one trial the page reports; return "recorded" or "duplicate" (already on
        disk: acknowledged, not written again). Raises TrialRefusedError for a report the schedule
        does not take."""
        index = payload.get("trial_index")
        if isinstance(index, bool) or not isinstance(index, int):
            raise TrialRefusedError("trial_index: a whole number is needed")
        with self._mutex:
            if not 0 <= index < len(self.plan.trials):
                raise TrialRefusedError(
                    f"trial {index}: the schedule has trials 0 to {len(self.plan.trials) - 1}"
                )
            if index < self.next_index:
                return "duplicate"
            if index > self.next_index:
                raise TrialRefusedError(f"trial {index}: trial {self.next_index} comes first")
            trial = self.plan.trials[index]
            if payload.get("probe_id") != trial.probe_id:
                raise TrialRefusedError(
                    f"trial {index}: probe {payload.get('probe_id')!r} is not the schedule's "
                    f"({trial.probe_id})"
                )
            onset = _finite(payload, "stimulus_onset_s")
            shown = _finite(payload, "response_shown_s")
            response = _finite(payload, "response_s")
            dropped = int(_finite(payload, "frames_dropped", 0, 1e7))
            self.window.load(input_events(payload.get("events"), self.keys))
            # the task's own trial, replayed: the engine's truths, the lab's response rules
            row = self.session.run_trial(trial)
            cells = {**row.model_dump(), **timing_cells(shown, onset, response, dropped)}
            self.writer.append(type(row)(**cells))
            frames = payload.get("frames")
            if isinstance(frames, dict):
                self.info["starts"][-1].setdefault("trial_frames", {})[str(index)] = frames
            self.info["trials_on_disk"] = self.next_index
            write_sidecar(self.plan.sidecar_path, self.info)
            return "recorded"

    def note_browser(self, what: dict[str, Any]) -> None:
        """Add what the page reports of itself (checks, geometry, a reload) to this start."""
        with self._mutex:
            entry = dict(what)
            entry["received_utc"] = datetime.now(UTC).isoformat()
            self.info["starts"][-1].setdefault("browser_reports", []).append(entry)
            write_sidecar(self.plan.sidecar_path, self.info)

    def close(self, status: str = "left") -> None:
        """End the recording: the sidecar says how many trials are on disk."""
        with self._mutex:
            done = self.next_index == len(self.plan.trials)
            entry = self.info["starts"][-1]
            entry.update(status="completed" if done else status,
                         ended_utc=datetime.now(UTC).isoformat(),
                         trials_on_disk_at_end=self.next_index)  # fmt: skip
            self.info.update(status="completed" if done else status, trials_on_disk=self.next_index)
            write_sidecar(self.plan.sidecar_path, self.info)
            self.writer.close()
            self.lock.release()
