"""The gauge figure (Koenderink, van Doorn and Kappers 1992): the observer sets a disc and its
stick so that they look painted on the surface at the blinking probe.

A trial is a blank screen, the stimulus with the probe blinking for `trial.probe.duration_s`,
then the gauge at the probe until Space or Enter; the mouse drags it and the arrow keys turn it
(Shift: fine steps). A moving scene is drawn at every frame at the pose of the frame's
predicted flip: the probe is a point of its surface carried along, the gauge turned with it.
The row holds the engine's truth at the probe (its point and visible-side normal, slant and
tilt in both conventions; each eye's image on a stereo display; shadow and motion columns
where the scenes have them) beside the setting and its angular error.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from quadprobe.session.gauge import GaugeSetting, gauge_outline, normal_outline
from quadprobe.session.machine import Drag, Event, FrameSpec, ObserverQuitError
from quadprobe.session.observer import ObserverDriver, SimulatedObserver, truths_of
from quadprobe.session.records import (
    GAUGE_LAYOUTS,
    MOTION_GROUP,
    SHADOW_GROUP,
    STEREO_GROUP,
    Layout,
    RecordBase,
    layout_for,
    stereo_values,
)
from quadprobe.session.task import SHOWS, TRUTH_RTOL, Task, record_base, timing_cells
from quadprobe.stimuli.orientation import angle_between_deg, slant_tilt_axis, slant_tilt_view
from quadprobe.stimuli.scene import dot_seeds, resample_kind

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from quadprobe.config.domain import Experiment, ResolvedProbe
    from quadprobe.session.machine import Session
    from quadprobe.session.schedule import Trial

INSTRUCTIONS = (
    "Each trial shows a surface with a blinking dot. Then a gauge appears at the dot: set it so\n"
    "its disc lies flat on the surface and its stick points straight out of it.\n"
    "Drag the mouse or use the arrow keys (Shift: fine steps); Space or Enter confirms.\n"
    "Escape pauses. Press Space to begin."
)


def initial_setting(session: Session, trial: Trial) -> GaugeSetting:
    return initial_of(session.exp, session.seed, trial)


def initial_of(exp: Experiment, seed: int, trial: Trial) -> GaugeSetting:
    """The gauge's setting when a trial's gauge appears: fixed, or drawn from the session's
    seed and the trial's index."""
    g = exp.trial.gauge
    if g.initial == "fixed":
        return GaugeSetting(g.initial_slant_deg, g.initial_tilt_deg)
    rng = np.random.default_rng([seed, trial.index])
    return GaugeSetting(float(rng.uniform(10.0, 70.0)), float(rng.uniform(0.0, 360.0)))


class _GaugeTrial:
    """One gauge trial's frames: the scene and probe it shows, and what it counted so far.

    A moving scene draws every frame at the pose of its predicted flip, the probe a point of
    its surface carried along, the gauge turned with it; a scene whose dots are resampled per
    frame numbers its patterns by the frames shown.
    """

    def __init__(self, session: Session, trial: Trial) -> None:
        self.session, self.trial = session, trial
        self.cfg = session.exp.trial
        self.probe = session.probes[trial.probe_id]
        self.point = self.probe.point.point
        self.xy = self.probe.point.image_xy
        self.where = (float(self.point[0]), float(self.point[1]), float(self.point[2]))
        self.scene = session.exp.scenes[trial.scene_id]
        self.per_frame = resample_kind(self.scene) == "frame"
        self.shown = 0  # frames of this trial's scene so far: a per-frame pattern's number
        self.moving = self.scene.animated  # drawn at every frame: it moves, or its dots age
        self.motion = self.scene.surfaces[self.probe.point.surface].motion
        self.camera = self.scene.camera_of(session.exp.view_camera)
        self.sight = self.camera.sight(self.point)  # the view convention's line of sight
        self.onset_at: float | None = None  # the first stimulus frame's predicted flip
        self.worst_ms: float | None = None
        self.dropped_before = session.dropped

    def seeds(self) -> tuple[int, ...] | None:
        return dot_seeds(self.scene, self.session.seed, self.trial.index,
                         self.shown if self.per_frame else 0)  # fmt: skip

    def motion_time(self) -> float | None:
        if not self.moving:
            return None
        if self.onset_at is None:
            return 0.0
        return max(0.0, self.session.next_flip() - self.onset_at)

    def placed(self, tau: float | None) -> tuple[tuple[float, float, float], tuple[float, float]]:
        if self.motion is None or tau is None:
            return self.where, self.xy
        p = self.motion.move_points(self.point, tau)
        img = self.camera.project(p)
        return (float(p[0]), float(p[1]), float(p[2])), (float(img[0]), float(img[1]))

    def flip(self, frame: FrameSpec) -> float:
        """Show a frame of the scene; note a moving frame's render time."""
        t = self.session.flip(frame)
        ms = getattr(self.session.window, "last_render_ms", None)
        if self.moving and ms is not None:
            self.worst_ms = ms if self.worst_ms is None else max(self.worst_ms, ms)
            self.session.render_times.append(ms)
        self.shown += 1
        return t

    def stimulus(self) -> float:
        """Prepare the scene, show the blank and the stimulus with the blinking probe (on and
        off phases counted in frames); return the onset."""
        session, cfg, trial = self.session, self.cfg, self.trial
        first = self.seeds()
        # before onset: the frames below only draw it (a moving scene: its first pose)
        if first is None and not self.moving:
            session.prepare(trial.scene_id)
        else:
            session.prepare(trial.scene_id, first, 0.0 if self.moving else None)
        self.dropped_before = session.dropped  # frames dropped from the blank on
        for _ in range(session.frames_for(cfg.blank_s)):
            session.flip(FrameSpec(phase="blank"))
        half = max(1, round(session.window.refresh_hz / (2.0 * cfg.probe.blink_hz)))
        onset = None
        for k in range(max(1, session.frames_for(cfg.probe.duration_s))):
            on = (k // half) % 2 == 0
            if self.moving and self.onset_at is None:
                self.onset_at = session.next_flip()
            tau = self.motion_time()
            at, image_xy = self.placed(tau)
            t = self.flip(FrameSpec(scene_id=trial.scene_id, probe_xy=image_xy if on else None,
                                    probe_radius_px=cfg.probe.radius_px, phase="stimulus",
                                    probe_id=trial.probe_id, probe_point=at,
                                    dot_seeds=self.seeds(), time_s=tau))  # fmt: skip
            onset = t if onset is None else onset
        assert onset is not None
        return onset

    def gauge_frame(self, setting: GaugeSetting) -> FrameSpec:
        """The gauge at a setting (a moving scene: turned with the surface, at its pose)."""
        cfg, trial = self.cfg, self.trial
        tau = self.motion_time()
        at, _ = self.placed(tau)
        gauge_normal = None
        if self.motion is not None and tau is not None:  # the setting, turned with the surface
            n = self.motion.move_vectors(setting.normal(self.sight), tau)
            gauge_normal = (float(n[0]), float(n[1]), float(n[2]))
            circle, stick = normal_outline(n, np.array(at), self.camera, cfg.gauge.radius_px,
                                           stick_length=cfg.gauge.stick_length)  # fmt: skip
        else:
            circle, stick = gauge_outline(setting, self.point, self.camera, cfg.gauge.radius_px,
                                          stick_length=cfg.gauge.stick_length)  # fmt: skip
        return FrameSpec(scene_id=trial.scene_id, gauge_circle=circle, gauge_stick=stick,
                         phase="gauge", probe_id=trial.probe_id, gauge_setting=setting,
                         probe_point=at, gauge_radius_px=cfg.gauge.radius_px,
                         dot_seeds=self.seeds(), time_s=tau,
                         gauge_normal=gauge_normal)  # fmt: skip

    def set_gauge(self, setting: GaugeSetting) -> tuple[GaugeSetting, float, float]:
        """Show the gauge until a setting is confirmed; return it, the gauge's first frame and
        the confirming key's time."""
        session = self.session
        gauge_shown = None
        while True:
            t = self.flip(self.gauge_frame(setting))
            gauge_shown = t if gauge_shown is None else gauge_shown
            batch = session.events()
            for i, ev in enumerate(batch):
                if isinstance(ev, Drag):
                    setting = setting.drag(ev.dx, ev.dy)
                elif ev.name in ("left", "right", "up", "down"):
                    setting = setting.key(ev.name, fine=ev.shift)
                elif ev.name in ("space", "enter"):
                    session.hand_on(batch[i + 1 :])
                    return setting, gauge_shown, ev.time if ev.time is not None else t
                elif ev.name == "escape":
                    session.pause(batch[i + 1 :])
                    break  # the rest went to the pause; what it left comes next frame
                elif ev.name == "close":
                    raise ObserverQuitError(interrupted=True)


def gauge_trial(session: Session, trial: Trial) -> RecordBase:
    """Run one gauge trial (module docstring) and return its record."""
    run = _GaugeTrial(session, trial)
    onset = run.stimulus()
    initial = initial_setting(session, trial)
    setting, gauge_shown, response_time = run.set_gauge(initial)
    return gauge_record(session, trial, run.probe, initial, setting, onset, gauge_shown,
                        response_time, session.dropped - run.dropped_before, run.shown,
                        run.worst_ms)  # fmt: skip


def gauge_record(
    session: Session,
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
) -> RecordBase:
    p = probe.point
    n_true = np.asarray(p.normal)
    n_resp = setting.normal(p.line_of_sight)
    sv, tv = slant_tilt_view(n_resp, p.line_of_sight)
    sa, ta = slant_tilt_axis(n_resp)
    error = float(angle_between_deg(n_true, n_resp))

    def opt(v: float) -> float | None:
        return None if math.isnan(v) else float(v)

    extra: dict[str, float | int | None] = {}
    if session.layout.has(STEREO_GROUP):
        extra.update(stereo_values(session.exp, p.point))
    if session.layout.has(SHADOW_GROUP):
        extra.update(probe_in_shadow=p.in_shadow, probe_light_angle_deg=p.light_angle_deg)
    if session.layout.has(MOTION_GROUP):
        extra.update(frames_shown=frames_shown, worst_frame_ms=worst_frame_ms)
    return session.layout.row(
        **extra,
        **record_base(session, trial),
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
        **timing_cells(gauge_shown, onset, response, dropped),
    )


def truth_differs(record: Any, probe: ResolvedProbe, exp: Experiment | None = None) -> str | None:
    p = probe.point
    pairs = {
        "probe_x_px": (record.probe_x_px, p.image_xy[0]),
        "probe_y_px": (record.probe_y_px, p.image_xy[1]),
        "true_point_x_px": (record.true_point_x_px, float(p.point[0])),
        "true_point_y_px": (record.true_point_y_px, float(p.point[1])),
        "true_point_z_px": (record.true_point_z_px, float(p.point[2])),
        "true_normal_x": (record.true_normal_x, float(p.normal[0])),
        "true_normal_y": (record.true_normal_y, float(p.normal[1])),
        "true_normal_z": (record.true_normal_z, float(p.normal[2])),
    }
    if exp is not None and exp.display.stereo is not None:
        pairs.update({c: (getattr(record, c), v) for c, v in stereo_values(exp, p.point).items()})
    shadow = getattr(record, "probe_in_shadow", None)
    if shadow is not None:
        if shadow != p.in_shadow:
            return f"probe_in_shadow {shadow!r} on disk, {p.in_shadow!r} now"
        angle = float(record.model_dump()["probe_light_angle_deg"])
        pairs["probe_light_angle_deg"] = (angle, p.light_angle_deg)
    for name, (have, now) in pairs.items():
        if not math.isclose(have, now, rel_tol=TRUTH_RTOL, abs_tol=TRUTH_RTOL):
            return f"{name} {have!r} on disk, {now!r} now"
    return angles_differ(record, p)


def angles_differ(record: Any, p: Any) -> str | None:
    """Return how a gauge row's angles differ from what its normals give (None: they agree):
    the true slant and tilt (both conventions) from the engine's point, and the setting's and
    the angular error from the row's own response normal."""
    from quadprobe.stimuli.orientation import angle_between_deg, slant_tilt_axis, slant_tilt_view

    resp = (record.response_normal_x, record.response_normal_y, record.response_normal_z)
    rv = slant_tilt_view(resp, p.line_of_sight)
    ra = slant_tilt_axis(resp)
    error = float(angle_between_deg(p.normal, resp))
    angles = {
        "true_slant_deg": (record.true_slant_deg, p.slant_deg, False),
        "true_tilt_deg": (record.true_tilt_deg, p.tilt_deg, True),
        "true_slant_axis_deg": (record.true_slant_axis_deg, p.slant_axis_deg, False),
        "true_tilt_axis_deg": (record.true_tilt_axis_deg, p.tilt_axis_deg, True),
        "response_slant_deg": (record.response_slant_deg, float(rv[0]), False),
        "response_tilt_deg": (record.response_tilt_deg, float(rv[1]), True),
        "response_slant_axis_deg": (record.response_slant_axis_deg, float(ra[0]), False),
        "response_tilt_axis_deg": (record.response_tilt_axis_deg, float(ra[1]), True),
        "angular_error_deg": (record.angular_error_deg, error, False),
    }
    for name, (have, now, tilt) in angles.items():
        undefined = math.isnan(now)  # a tilt where the slant is 0: an empty cell
        if have is None or undefined:
            if (have is None) != undefined:
                return f"{name} {have!r} on disk, {None if undefined else now!r} now"
            continue
        gap = abs(have - now)
        if tilt:  # 0 and 360 are one tilt
            gap = min(gap, 360.0 - gap)
        if gap > TRUTH_RTOL * max(1.0, abs(now)):
            return f"{name} {have!r} on disk, {now!r} now"
    return None


class Gauge(Task):
    """The gauge figure (module docstring)."""

    name = "gauge"
    summary = "set the gauge figure"
    shows = frozenset(SHOWS)  # stereo, moving and shadowed scenes: their column groups
    instructions = INSTRUCTIONS
    demo_example = "grid.yaml"
    demo_options = ("noise_deg", "slant_gain")
    demo_plots = "slant, tilt error, needle maps, reconstructions"

    observer_options = ("noise_deg", "slant_gain", "pointer_scale")

    web_runner = "gauge"

    def web_trial(self, exp: Experiment, probes: dict[str, ResolvedProbe], trial: Trial,
                  seed: int) -> dict[str, Any]:  # fmt: skip
        """The dot's image point, the eye-frame point the gauge stands on (to draw it), the
        gauge's initial setting."""
        point = probes[trial.probe_id].point
        initial = initial_of(exp, seed, trial)
        return {"probe_xy": [float(point.image_xy[0]), float(point.image_xy[1])],
                "probe_point": [float(v) for v in point.point],
                "initial": [initial.slant_deg, initial.tilt_deg]}  # fmt: skip

    def completed_summary(self, outcome: Any) -> str:
        """The mean angular error of the main trials."""
        return (f"; mean angular error {outcome.mean_error_deg:.3g} deg over "
                f"{outcome.main_trials} main trials")  # fmt: skip

    def simulated_source(
        self, exp: Experiment, probes: Sequence[ResolvedProbe], options: dict[str, float],
        seed: int,
    ) -> Callable[[FrameSpec], list[Event]]:  # fmt: skip
        """A `SimulatedObserver` setting the gauge from the true normal (its gain and noise;
        with `pointer_scale`, its mouse moving in whole pixels of that screen)."""
        given = dict(options)
        pointer = given.pop("pointer_scale", None)
        observer = SimulatedObserver(**given, seed=seed)
        return ObserverDriver(observer, truths_of(probes), pointer_scale=pointer)

    def layout(self, exp: Experiment) -> Layout:
        """Stereo columns on a stereo display, motion columns when a scene moves, shadow
        columns when a scene casts shadows (`quadprobe.session.recording.layout_for`)."""
        moving = any(scene.animated for scene in exp.scenes.values())
        shadows = any(scene.light.cast_shadows for scene in exp.scenes.values())
        return layout_for(stereo=exp.display.stereo is not None, motion=moving, shadows=shadows)

    @property
    def layouts(self) -> tuple[Layout, ...]:
        return GAUGE_LAYOUTS

    def run_trial(self, session: Session, trial: Trial) -> RecordBase:
        return gauge_trial(session, trial)

    def truth_differs(
        self, record: Any, probes: dict[str, ResolvedProbe], exp: Experiment | None
    ) -> str | None:
        return truth_differs(record, probes[record.probe_id], exp)


TASK = Gauge()
