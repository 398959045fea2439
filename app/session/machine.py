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
import math
import time
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from typing import Literal, Protocol, cast

import numpy as np

from quadprobe.config import Experiment, ResolvedProbe
from quadprobe.session.gauge import GaugeSetting, gauge_outline, normal_outline
from quadprobe.session.recording import (
    MOTION_COLUMNS,
    SHADOW_COLUMNS,
    STEREO_COLUMNS,
    FrameLog,
    RecordBase,
    TrialRecord,
    TrialWriter,
    stereo_values,
)
from quadprobe.session.resume import session_layout
from quadprobe.session.schedule import Trial
from quadprobe.stimuli.orientation import angle_between_deg, slant_tilt_axis, slant_tilt_view
from quadprobe.stimuli.scene import dot_seeds, resample_kind

#: A frame later than this many refresh intervals after the previous one counts as dropped.
DROPPED_FRAME_FACTOR = 1.5

INSTRUCTIONS = (
    "Each trial shows a surface with a blinking dot. Then a gauge appears at the dot: set it so\n"
    "its disc lies flat on the surface and its stick points straight out of it.\n"
    "Drag the mouse or use the arrow keys (Shift: fine steps); Space or Enter confirms.\n"
    "Escape pauses. Press Space to begin."
)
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
    # the tasks other than the gauge (`quadprobe.session.tasks`): more probe dots, a label
    # beside a dot (its text and the dot's image position), a line of text at the bottom
    extra_probes: tuple[tuple[float, float], ...] = ()
    labels: tuple[tuple[str, float, float], ...] = ()
    prompt: str | None = None
    second_probe_id: str | None = None  # a depth pair's point B (`probe_id` is A)
    slants_deg: tuple[float, float] | None = None  # slant_2afc: the two intervals' patches
    # the trial a gauge or response screen asks about: a simulated observer draws its noise
    # from it and the seed, so that a resumed simulation answers as an uninterrupted one
    trial_index: int | None = None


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
        frame_log: FrameLog | None = None,
    ) -> None:
        self.exp = exp
        #: every frame and the eye it showed (frame-sequential stereo), flushed before each row
        self.frame_log = frame_log
        self._trial_index: int | None = None
        self._stamped: tuple[FrameSpec, FrameSpec] | None = None  # a screen, and it with its trial
        self.layout = session_layout(exp)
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

    def _next_flip(self) -> float:
        """Return when the next frame is predicted to appear: a refresh after the last."""
        if self._last_flip is None:
            return 0.0
        return self._last_flip + 1.0 / self.window.refresh_hz

    def _flip(self, frame: FrameSpec) -> float:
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
            self._flip(FrameSpec(text=text, phase="text"))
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

    def _frames(self, seconds: float) -> int:
        return max(0, round(seconds * self.window.refresh_hz))

    def _initial_setting(self, trial: Trial) -> GaugeSetting:
        g = self.exp.trial.gauge
        if g.initial == "fixed":
            return GaugeSetting(g.initial_slant_deg, g.initial_tilt_deg)
        rng = np.random.default_rng([self.seed, trial.index])
        return GaugeSetting(float(rng.uniform(10.0, 70.0)), float(rng.uniform(0.0, 360.0)))

    def run_trial(self, trial: Trial) -> RecordBase:
        """Run one trial and return its record (not yet written)."""
        if self.exp.design.task != "gauge":
            from quadprobe.session.tasks import run_task_trial

            self._trial_index = trial.index
            return run_task_trial(self, trial)
        return self._gauge_trial(trial)

    def _gauge_trial(self, trial: Trial) -> TrialRecord:
        cfg = self.exp.trial
        self._trial_index = trial.index
        probe = self.probes[trial.probe_id]
        point = probe.point.point
        xy = probe.point.image_xy
        where = (float(point[0]), float(point[1]), float(point[2]))
        scene = self.exp.scenes[trial.scene_id]
        per_frame = resample_kind(scene) == "frame"
        shown = 0  # frames of this trial's scene so far: a per-frame pattern's number
        # a moving scene: every frame at the pose of its predicted flip, the probe a point of
        # its surface carried along, the gauge turned with it
        moving = scene.animated  # drawn at every frame: it moves, or its dots age
        motion = scene.surfaces[probe.point.surface].motion
        camera = scene.camera_of(self.exp.view_camera)
        sight = camera.sight(point)  # the view convention's line of sight at the probe
        onset_at: float | None = None  # the first stimulus frame's predicted flip
        worst_ms: float | None = None

        def seeds() -> tuple[int, ...] | None:
            return dot_seeds(scene, self.seed, trial.index, shown if per_frame else 0)

        def motion_time() -> float | None:
            if not moving:
                return None
            if onset_at is None:
                return 0.0
            return max(0.0, self._next_flip() - onset_at)

        def placed(tau: float | None) -> tuple[tuple[float, float, float], tuple[float, float]]:
            if motion is None or tau is None:
                return where, xy
            p = motion.move_points(point, tau)
            img = camera.project(p)
            return (float(p[0]), float(p[1]), float(p[2])), (float(img[0]), float(img[1]))

        def note_render() -> None:
            nonlocal worst_ms
            ms = getattr(self.window, "last_render_ms", None)
            if moving and ms is not None:
                worst_ms = ms if worst_ms is None else max(worst_ms, ms)
                self.render_times.append(ms)

        first = seeds()
        # before onset: the frames below only draw it (a moving scene: its first pose)
        if first is None and not moving:
            self.prepare(trial.scene_id)
        else:
            self.prepare(trial.scene_id, first, 0.0 if moving else None)
        dropped_before = self.dropped
        for _ in range(self._frames(cfg.blank_s)):
            self._flip(FrameSpec(phase="blank"))
        # stimulus with the blinking probe: on and off phases counted in frames
        half = max(1, round(self.window.refresh_hz / (2.0 * cfg.probe.blink_hz)))
        onset = None
        for k in range(max(1, self._frames(cfg.probe.duration_s))):
            on = (k // half) % 2 == 0
            if moving and onset_at is None:
                onset_at = self._next_flip()
            tau = motion_time()
            at, image_xy = placed(tau)
            t = self._flip(
                FrameSpec(
                    scene_id=trial.scene_id,
                    probe_xy=image_xy if on else None,
                    probe_radius_px=cfg.probe.radius_px,
                    phase="stimulus",
                    probe_id=trial.probe_id,
                    probe_point=at,
                    dot_seeds=seeds(),
                    time_s=tau,
                )
            )
            note_render()
            shown += 1
            onset = t if onset is None else onset
        assert onset is not None
        initial = self._initial_setting(trial)
        setting = initial
        gauge_shown = None
        response_time = None
        while response_time is None:
            tau = motion_time()
            at, _ = placed(tau)
            gauge_normal = None
            if motion is not None and tau is not None:  # the setting, turned with the surface
                n = motion.move_vectors(setting.normal(sight), tau)
                gauge_normal = (float(n[0]), float(n[1]), float(n[2]))
                circle, stick = normal_outline(n, np.array(at), camera, cfg.gauge.radius_px,
                                               stick_length=cfg.gauge.stick_length)  # fmt: skip
            else:
                circle, stick = gauge_outline(setting, point, camera, cfg.gauge.radius_px,
                                              stick_length=cfg.gauge.stick_length)  # fmt: skip
            t = self._flip(
                FrameSpec(
                    scene_id=trial.scene_id,
                    gauge_circle=circle,
                    gauge_stick=stick,
                    phase="gauge",
                    probe_id=trial.probe_id,
                    gauge_setting=setting,
                    probe_point=at,
                    gauge_radius_px=cfg.gauge.radius_px,
                    dot_seeds=seeds(),
                    time_s=tau,
                    gauge_normal=gauge_normal,
                )
            )
            note_render()
            shown += 1
            gauge_shown = t if gauge_shown is None else gauge_shown
            batch = self.events()
            for i, ev in enumerate(batch):
                if isinstance(ev, Drag):
                    setting = setting.drag(ev.dx, ev.dy)
                elif ev.name in ("left", "right", "up", "down"):
                    setting = setting.key(ev.name, fine=ev.shift)
                elif ev.name in ("space", "enter"):
                    response_time = ev.time if ev.time is not None else t
                    self.hand_on(batch[i + 1 :])
                    break
                elif ev.name == "escape":
                    self.pause(batch[i + 1 :])
                    break  # the rest went to the pause; what it left comes next frame
                elif ev.name == "close":
                    raise ObserverQuitError(interrupted=True)
        assert gauge_shown is not None
        return self._record(
            trial,
            probe,
            initial,
            setting,
            onset,
            gauge_shown,
            response_time,
            self.dropped - dropped_before,
            shown,
            worst_ms,
        )

    def _record(
        self,
        trial: Trial,
        probe: ResolvedProbe,
        initial: GaugeSetting,
        setting: GaugeSetting,
        onset: float,
        gauge_shown: float,
        response: float,
        dropped: int,
        frames_shown: int = 0,
        worst_frame_ms: float | None = None,
    ) -> TrialRecord:
        p = probe.point
        n_true = np.asarray(p.normal)
        n_resp = setting.normal(p.line_of_sight)
        sv, tv = slant_tilt_view(n_resp, p.line_of_sight)
        sa, ta = slant_tilt_axis(n_resp)
        error = float(angle_between_deg(n_true, n_resp))

        def opt(v: float) -> float | None:
            return None if math.isnan(v) else float(v)

        extra: dict[str, float | int | None] = {}
        if self.layout.has(STEREO_COLUMNS):
            extra.update(stereo_values(self.exp, p.point))
        if self.layout.has(SHADOW_COLUMNS):
            extra.update(probe_in_shadow=p.in_shadow, probe_light_angle_deg=p.light_angle_deg)
        if self.layout.has(MOTION_COLUMNS):
            extra.update(frames_shown=frames_shown, worst_frame_ms=worst_frame_ms)
        record = cast(type[TrialRecord], self.layout.record)  # a gauge layout's
        return record(
            **extra,
            participant=self.participant,
            session=self.session,
            experiment=self.exp.name,
            config_sha256=self.sha,
            trial_index=trial.index,
            block=trial.block,
            practice=trial.practice,
            scene_id=trial.scene_id,
            probe_id=trial.probe_id,
            probe_x_px=p.image_xy[0],
            probe_y_px=p.image_xy[1],
            true_point_x_px=float(p.point[0]),
            true_point_y_px=float(p.point[1]),
            true_point_z_px=float(p.point[2]),
            true_normal_x=float(n_true[0]),
            true_normal_y=float(n_true[1]),
            true_normal_z=float(n_true[2]),
            true_slant_deg=p.slant_deg,
            true_tilt_deg=opt(p.tilt_deg),
            true_slant_axis_deg=p.slant_axis_deg,
            true_tilt_axis_deg=opt(p.tilt_axis_deg),
            response_normal_x=float(n_resp[0]),
            response_normal_y=float(n_resp[1]),
            response_normal_z=float(n_resp[2]),
            response_slant_deg=float(sv),
            response_tilt_deg=opt(float(tv)),
            response_slant_axis_deg=float(sa),
            response_tilt_axis_deg=opt(float(ta)),
            angular_error_deg=error,
            gauge_initial_slant_deg=initial.slant_deg,
            gauge_initial_tilt_deg=initial.tilt_deg if initial.slant_deg > 0 else None,
            rt_s=max(0.0, response - gauge_shown),
            stimulus_onset_s=onset,
            response_s=response,
            frames_dropped=dropped,
            timestamp_utc=datetime.now(UTC).isoformat(timespec="milliseconds"),
        )

    # -- the whole session -----------------------------------------------------------------

    def _instructions(self) -> str:
        if self.exp.design.task == "gauge":
            return INSTRUCTIONS
        from quadprobe.session.tasks import TASK_INSTRUCTIONS

        return TASK_INSTRUCTIONS[self.exp.design.task]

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
            self._wait_for_space(self._instructions())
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
