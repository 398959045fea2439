"""The session: one state machine from instructions to the end screen, frame by frame.

Window, clock and recorder are passed in, so the same loop runs on the lab display and headless
under a simulated observer. Per trial: a blank screen for `trial.blank_s`; the stimulus (rendered
off-screen before its onset by the window) with the probe blinking at `probe.blink_hz`, its on
and off phases counted in frames, for `probe.duration_s`; then the gauge figure at the probe,
which the observer adjusts (mouse drag and arrow keys, see `quadprobe.session.gauge`) and confirms
with Space or Enter; the trial is recorded (fsynced) before the next begins. Escape pauses;
Escape again, or Q, quits with every completed trial on disk.
"""

from __future__ import annotations

import gc
import time
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal, Protocol

import numpy as np

from quadprobe.config.domain import Experiment, ResolvedProbe
from quadprobe.session.gauge import GaugeSetting
from quadprobe.session.recording import FrameLog, TrialWriter
from quadprobe.session.records import Layout, RecordBase
from quadprobe.session.schedule import Trial

#: A frame later than this many refresh intervals after the previous one counts as dropped.
DROPPED_FRAME_FACTOR = 1.5

BREAK_TEXT = "Take a break. Press Space to continue."
PAUSE_TEXT = "Paused. Space continues; Escape or Q ends the session (completed trials are saved)."
END_TEXT = "Thank you: the session is complete. Press Space to close."


@dataclass(frozen=True)
class Key:
    """A key press: 'space', 'enter', 'escape', 'q', 'left', 'right', 'up', 'down'.

    'close' stands for the window being closed: it ends the session as interrupted.
    """

    name: str
    shift: bool = False
    time: float | None = None  # when it happened, on the session clock (None: now)


@dataclass(frozen=True)
class Drag:
    """A mouse drag of (dx, dy) image pixels (y down) since the previous event."""

    dx: float
    dy: float


Event = Key | Drag


@dataclass(frozen=True)
class FrameSpec:
    """What one frame shows; the window draws it."""

    scene_id: str | None = None
    probe_xy: tuple[float, float] | None = None
    probe_radius_px: float = 0.0
    gauge_circle: np.ndarray | None = None
    gauge_stick: np.ndarray | None = None
    text: str | None = None
    # for observers and logs: what the screen is asking for
    phase: Literal["text", "blank", "stimulus", "gauge", "response"] = "blank"
    probe_id: str | None = None
    gauge_setting: GaugeSetting | None = None
    # the probe's point (cyclopean eye frame) and the gauge's size: a stereo window draws the
    # probe and the gauge in each eye's view from them
    probe_point: tuple[float, float, float] | None = None
    gauge_radius_px: float = 0.0
    # a scene whose random dots are resampled: the texture seed of each surface at this frame
    # (`quadprobe.stimuli.scene.dot_seeds`); None: the scene's own
    dot_seeds: tuple[int, ...] | None = None
    # a moving scene: the motion's time at this frame (s from the stimulus onset, the frame's
    # predicted flip), and the gauge's normal as drawn (the setting turned with the surface)
    time_s: float | None = None
    gauge_normal: tuple[float, float, float] | None = None
    # the tasks other than the gauge (`quadprobe.tasks`): more probe dots, a label
    # beside a dot (its text and the dot's image position), a line of text at the bottom
    extra_probes: tuple[tuple[float, float], ...] = ()
    labels: tuple[tuple[str, float, float], ...] = ()
    prompt: str | None = None
    second_probe_id: str | None = None  # a depth pair's point B (`probe_id` is A)
    slants_deg: tuple[float, float] | None = None  # slant_2afc: the two intervals' patches
    # the trial a gauge or response screen asks about: a simulated observer draws its noise
    # from it and the seed, so that a resumed simulation answers as an uninterrupted one
    trial_index: int | None = None
    # a light-sensor check (`quadprobe check-timing`): the sensor's patch is lit, on a frame
    # of the background
    flash: bool = False


class SessionWindow(Protocol):
    """The display: prepares stimuli, draws frames, delivers input (lab window or headless)."""

    refresh_hz: float

    def prepare(
        self, scene_id: str, dot_seeds: tuple[int, ...] | None = None, time_s: float | None = None
    ) -> None:
        """Render a scene's stimulus off-screen, ready to be shown without delay (with these
        texture seeds, for a scene whose random dots are resampled; in the pose at this motion
        time, for a moving scene)."""

    def draw(self, frame: FrameSpec) -> float:
        """Show one frame and return the time it appeared (session clock, seconds)."""

    def events(self) -> list[Event]:
        """Return the input since the last call."""


class TrialTask(Protocol):
    """What the session needs of its task (`quadprobe.session.task.Task` gives it)."""

    @property
    def instructions(self) -> str:
        """The instructions page."""

    def layout(self, exp: Experiment) -> Layout:
        """Return the columns of the experiment's session files."""

    def run_trial(self, session: Session, trial: Trial) -> RecordBase:
        """Run one trial through the session's public interface; return its record."""


@dataclass
class SessionResult:
    """How a session ended, and what it recorded."""

    status: Literal["completed", "quit", "interrupted"]
    recorded: int
    reason: str = ""
    frames: int = 0
    frames_dropped: int = 0
    frame_intervals_ms: array[float] = field(default_factory=lambda: array("f"))


class ObserverQuitError(Exception):
    """The observer ended the session (Q), or the window was closed (`interrupted`)."""

    def __init__(self, *, interrupted: bool = False) -> None:
        super().__init__("window closed" if interrupted else "quit by the observer")
        self.interrupted = interrupted


class Session:
    """Runs the trials of one participant's session on a window, recording each one."""

    def __init__(
        self,
        exp: Experiment,
        probes: Sequence[ResolvedProbe],
        trials: Sequence[Trial],
        window: SessionWindow,
        writer: TrialWriter,
        *,
        participant: str,
        session: int,
        config_sha256: str,
        seed: int,
        task: TrialTask,
        frame_log: FrameLog | None = None,
    ) -> None:
        self.exp = exp
        #: what a trial asks (`quadprobe.tasks`): its instructions, its trial, its columns
        self.task = task
        #: every frame and the eye it showed (frame-sequential stereo), flushed before each row
        self.frame_log = frame_log
        self._trial_index: int | None = None
        self._stamped: tuple[FrameSpec, FrameSpec] | None = None  # a screen, and it with its trial
        self.layout = task.layout(exp)
        self.probes = {p.spec.id: p for p in probes}
        self.trials = trials
        self.window = window
        self.writer = writer
        self.participant = participant
        self.session = session
        self.sha = config_sha256
        self.seed = seed
        self.frames = 0
        self.dropped = 0
        self.intervals = array("f")  # frame intervals in ms: 4 bytes each, a session holds many
        self.render_times = array("f")  # a moving scene's frames: render and overlay, ms
        #: intervals, ms, that held a trial's stimulus preparation (the frame before it stayed
        #: on screen meanwhile): not frame intervals of a trial, so never counted as dropped
        self.preparation_gaps = array("f")
        self._preparing = False
        self._last_flip: float | None = None
        # wall-clock times (time.time()) of this start's first frame and first stimulus frame
        self.first_frame_wall: float | None = None
        self.first_stimulus_wall: float | None = None
        #: called with each row once it is on disk (the console's progress and dropped frames)
        self.on_recorded: Callable[[RecordBase], None] | None = None
        #: input a screen left unread when it ended, for the next (`events`, `hand_on`)
        self._pending: list[Event] = []

    # -- frames and input ------------------------------------------------------------------

    def next_flip(self) -> float:
        """Return when the next frame is predicted to appear: a refresh after the last."""
        if self._last_flip is None:
            return 0.0
        return self._last_flip + 1.0 / self.window.refresh_hz

    def flip(self, frame: FrameSpec) -> float:
        if frame.phase in ("gauge", "response") and frame.trial_index is None:
            if self._stamped is None or self._stamped[0] is not frame:  # one copy a screen: a
                self._stamped = (frame, replace(frame, trial_index=self._trial_index))  # screen
            frame = self._stamped[1]  # shown again is the same object to its observer
        t = self.window.draw(frame)
        if self.first_stimulus_wall is None:
            now = time.time()
            if self.first_frame_wall is None:
                self.first_frame_wall = now
            if frame.scene_id is not None:
                self.first_stimulus_wall = now
        if self._last_flip is not None and self._preparing:
            self.preparation_gaps.append((t - self._last_flip) * 1000.0)
        elif self._last_flip is not None:
            interval = t - self._last_flip
            self.intervals.append(interval * 1000.0)
            if interval > DROPPED_FRAME_FACTOR / self.window.refresh_hz:
                self.dropped += 1
        self._preparing = False
        self._last_flip = t
        if self.frame_log is not None:
            # no single eye: a quad-buffered frame holds both
            eye = getattr(self.window, "last_eye", None) or "both"
            self.frame_log.add(self.frames, getattr(self.window, "last_refresh", None),
                               self._trial_index, frame.phase, eye, t)  # fmt: skip
        self.frames += 1
        return t

    def prepare(
        self, scene_id: str, dot_seeds: tuple[int, ...] | None = None, time_s: float | None = None
    ) -> None:
        """Make a trial's stimulus ready (`SessionWindow.prepare`) between two frames: the
        interval that holds it is a pause before the trial's first frame, recorded among the
        preparation gaps, not a frame interval that could count as dropped."""
        if dot_seeds is None and time_s is None:
            self.window.prepare(scene_id)
        else:
            self.window.prepare(scene_id, dot_seeds, time_s)
        self._preparing = True

    def events(self) -> list[Event]:
        """Return the input not yet handled: what a screen left when it ended, then the
        window's new input.

        Keys arrive in batches (all since the last frame; during the probe's blink, which reads
        none, all since the stimulus began). A screen that ends inside a batch (a response, a
        Space, an Escape that opens the pause) hands the rest on with `hand_on`, so that each
        key is handled, in order, by the screen current when its turn comes: Escape then Q in
        one batch pauses, then quits.
        """
        out, self._pending = [*self._pending, *self.window.events()], []
        return out

    def hand_on(self, rest: list[Event]) -> None:
        """Give the events after the one that ended a screen to whatever screen comes next."""
        self._pending = [*rest, *self._pending]

    def _wait_for_space(self, text: str, *, paused: bool = False) -> None:
        """Show a text page until Space or Enter; Escape pauses (quits when paused); Q quits."""
        while True:
            self.flip(FrameSpec(text=text, phase="text"))
            batch = self.events()
            for i, ev in enumerate(batch):
                if not isinstance(ev, Key):
                    continue
                if ev.name == "close":
                    raise ObserverQuitError(interrupted=True)
                if ev.name in ("space", "enter"):
                    self.hand_on(batch[i + 1 :])
                    return
                if ev.name == "q" or (ev.name == "escape" and paused):
                    raise ObserverQuitError
                if ev.name == "escape":
                    self.pause(batch[i + 1 :])
                    break  # back on this page after the pause

    def pause(self, rest: list[Event]) -> None:
        """Show the pause page; `rest`, the input after the Escape, is read there first."""
        self.hand_on(rest)
        self._wait_for_space(PAUSE_TEXT, paused=True)

    # -- one trial -------------------------------------------------------------------------

    def frames_for(self, seconds: float) -> int:
        return max(0, round(seconds * self.window.refresh_hz))

    def run_trial(self, trial: Trial) -> RecordBase:
        """Run one trial of the session's task and return its record (not yet written)."""
        self._trial_index = trial.index
        return self.task.run_trial(self, trial)

    # -- the whole session -----------------------------------------------------------------

    def _timed_trial(self, trial: Trial) -> RecordBase:
        """Run one trial with Python's cyclic garbage collector held off: a collection
        between two frames could make a frame late. It runs again, and catches up, as soon as
        the trial's response is in (objects in cycles wait until then; the rest are freed as
        they always are, when their last reference goes)."""
        enabled = gc.isenabled()
        gc.disable()
        try:
            return self.run_trial(trial)
        finally:
            if enabled:
                gc.enable()

    def run(self) -> SessionResult:
        """Run every trial not yet on disk; return how the session ended."""
        gc.freeze()  # what the session set up stays: later collections need not walk it
        try:
            return self._run()
        finally:
            gc.unfreeze()

    def _run(self) -> SessionResult:
        done = {r.trial_index for r in self.writer.completed}
        recorded = 0
        try:
            self._wait_for_space(self.task.instructions)
            for trial in self.trials:
                if trial.index in done:
                    continue
                if trial.break_before and recorded > 0:
                    self._wait_for_space(BREAK_TEXT)
                row = self._timed_trial(trial)
                if self.frame_log is not None:  # before the row: a recorded trial has its frames
                    self.frame_log.flush()
                self.writer.append(row)
                if self.on_recorded is not None:
                    self.on_recorded(row)
                self._trial_index = None
                recorded += 1
            self._wait_for_space(END_TEXT)
            status: Literal["completed", "quit", "interrupted"] = "completed"
            reason = ""
        except ObserverQuitError as exc:
            status = "interrupted" if exc.interrupted else "quit"
            reason = str(exc)
        if self.frame_log is not None:
            self.frame_log.flush()
        return SessionResult(status, recorded, reason, self.frames, self.dropped, self.intervals)
