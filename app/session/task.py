"""What the session asks of a task, and the pieces the keyed-response tasks share.

The session machine runs any task through `Task`: the text of its instructions page, one trial
(`run_trial`, through the session's public interface: `flip`, `frames_for`, `next_flip`,
`prepare`, `events`, `hand_on`, `pause`, `dropped`), and what a resume checks of a row on
disk: which unit of the schedule it is (`unit`), whether its truth is the engine's now
(`truth_differs`), and whether a procedure that learns across trials replays to it (`replay`).
A task also says what it asks of the experiment file: its name and summary (the choices of
`design.task`), its section (`design.<key>`, a model of `quadprobe.config.fields`), what it can
show beyond a monocular, still, unshadowed scene (`shows`), its checks of a file (`check`,
`check_point`), the settings it builds from its section (`task_spec`) and how many trials a
repetition holds (`units`); `quadprobe.config.models` and `quadprobe.config.build` ask each
task for these. The tasks themselves are `quadprobe.tasks`, one module each, found by name in
its registry; the session core never imports them (the runner passes the task in).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

from quadprobe.session.machine import Event, FrameSpec, Key, ObserverQuitError
from quadprobe.session.observer import TaskDriver, TaskObserver, task_truths
from quadprobe.session.recording import utc_timestamp

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence
    from pathlib import Path

    import numpy as np
    import pandas as pd
    from numpy.typing import NDArray
    from pydantic import BaseModel

    from quadprobe.config.domain import Experiment, ProbeSpec, ResolvedProbe
    from quadprobe.config.locations import Loc
    from quadprobe.session.machine import Session
    from quadprobe.session.records import Layout, RecordBase
    from quadprobe.session.schedule import ProbeRef, Trial
    from quadprobe.stimuli.probes import ProbePoint
    from quadprobe.stimuli.scene import Scene

#: Truth columns on disk and recomputed now agree to this relative (and absolute, in px or unit
#: normal components) tolerance. The float64 reference reproduces them bit for bit on one
#: machine; another CPU or library build may differ in the last few bits (1e-13 relative), and
#: any change that matters to an observer is many orders larger.
TRUTH_RTOL = 1e-9


@dataclass(frozen=True)
class Section:
    """A task's section of the experiment file: `design.<key>`, validated by `model` (absent:
    None, and the task takes the model's defaults)."""

    key: str
    model: type[BaseModel]
    description: str


class AnalysisContext(Protocol):
    """What `quadprobe analyze` gives a task's analysis (`Task.analyze`) besides its rows."""

    #: notes for the report and the console (append to them)
    notes: list[str]

    def gauge_depths(
        self, participant: str, scene_id: str, source: str, sha256: str, xy: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        """Return the depth (px) that gauge sessions of the same participant and scene give at
        these image points (the reconstruction, affine-corrected; NaN outside its probes), or
        None where no gauge session of that scene was given (a note says why)."""


#: What a task may show beyond a monocular, still, unshadowed scene (`Task.shows`).
SHOWS = ("stereo", "motion", "shadows")


class Task:
    """A task: one subclass per module of `quadprobe.tasks` (module docstring)."""

    #: the value of `design.task` that chooses it
    name: ClassVar[str]
    #: what it asks of the observer, in a few words (the schema's description of design.task)
    summary: ClassVar[str]
    #: its section of the experiment file, if it has one
    section: ClassVar[Section | None] = None
    #: what it can show of `SHOWS`; a file asking for more is refused
    shows: ClassVar[frozenset[str]] = frozenset()
    #: the instructions page
    instructions: ClassVar[str]
    #: the columns of its session files, where they do not depend on the experiment
    record_layout: ClassVar[Layout | None] = None
    #: the response keys and the answer each gives (the simulated observer presses them)
    keys: ClassVar[dict[str, Any]] = {}
    #: how the resume names a row's unit of the schedule, and what the row holds of it
    unit_columns: ClassVar[str] = "(block, practice, scene, probe)"
    #: whether its trials are the experiment's probes (an experiment without one has none)
    needs_probes: ClassVar[bool] = True
    #: `quadprobe demo --task NAME`: the bundled example it runs, the simulated observer's
    #: options it passes on (`simulate`'s, by their argument names), and what its plots show
    demo_example: ClassVar[str]
    demo_options: ClassVar[tuple[str, ...]] = ()
    demo_plots: ClassVar[str]
    #: a bundled gauge experiment of the same scenes that the demo also simulates, for the
    #: task's analysis to compare with (None: none)
    demo_compared_with: ClassVar[str | None] = None
    #: the simulated observer's parameters (`simulate`'s options, by their argument names,
    #: in the order the sidecar records them)
    observer_options: ClassVar[tuple[str, ...]] = (
        "depth_noise_px", "shape_noise", "slant_jnd_deg", "lapse",
    )  # fmt: skip

    #: the page's trial runner that runs it in a participant's browser (runner.js: "gauge",
    #: or "keyed": marks blinking, then a response screen and a key), None where a browser does
    #: not run it; `web_refusal` says why
    web_runner: ClassVar[str | None] = None
    web_refusal: ClassVar[str] = "its trials are not run in a browser"

    def web_trial(self, exp: Experiment, probes: dict[str, ResolvedProbe], trial: Trial,
                  seed: int) -> dict[str, Any]:  # fmt: skip
        """Return what the page needs to show a trial beyond its index, scene and probe (the
        marks' image points, a gauge's initial setting): never a truth it could answer from."""
        return {}

    def web_settings(self, exp: Experiment) -> dict[str, Any]:
        """Return the page's settings of the task's screens (a keyed task: its prompt and the
        keys that answer)."""
        return {}

    def check(
        self, model: Any, scenes: dict[str, Scene], specs: Sequence[ProbeSpec],
        add: Callable[[Loc, str], None],
    ) -> None:  # fmt: skip
        """Report (`add(key path, message)`) what this task cannot run of a validated file
        (`model`, its scenes and probe specs); by default nothing."""

    def check_point(self, exp: Experiment, spec: ProbeSpec, point: ProbePoint) -> str | None:
        """Return why this task cannot ask about a probe's resolved point (None: it can)."""
        return None

    def task_spec(self, model: Any, scenes: dict[str, Scene]) -> tuple[Any, dict[str, Scene]]:
        """Return the settings the task builds from its section (`DesignSpec.task_spec`) and
        the scenes with any it adds; by default none, and the scenes as they are."""
        return None, scenes

    def units(self, model: Any, specs: Sequence[ProbeSpec]) -> tuple[int, str]:
        """Return how many trials one repetition holds, and what they are: by default one per
        probe."""
        return len(specs), "probes"

    def describe(self, exp: Experiment) -> list[str]:
        """Return what `quadprobe validate` says of the task's settings (default: nothing)."""
        return []

    def describe_scene(self, exp: Experiment, scene_id: str) -> str:
        """Return what `quadprobe validate` adds to a scene's line (default: nothing)."""
        return ""

    def added_scenes(self, exp: Experiment) -> set[str]:
        """Return the ids of the scenes the task added to the file's (`task_spec`)."""
        return set()

    def section_of(self, model: Any) -> Any:
        """Return this task's section of a validated file: as given, or the model's defaults."""
        if self.section is None:
            return None
        given = getattr(model.design, self.section.key)
        return given if given is not None else self.section.model()

    #: whether `quadprobe analyze` takes gauge sessions beside this task's, to compare with
    compared_with_gauge: ClassVar[bool] = False

    def analyze(
        self, trials: pd.DataFrame, out: Path, context: AnalysisContext
    ) -> tuple[list[Path], list[str]]:
        """Write the analysis of this task's sessions (`trials`: their rows, validated, with a
        `source` column) into `out`; return the files written and the console's lines."""
        raise NotImplementedError(f"task {self.name} has no analysis")

    def refs(self, exp: Experiment, refs: list[ProbeRef]) -> list[ProbeRef]:
        """Return the units the schedule orders: by default one per probe."""
        return refs

    def simulated_source(
        self, exp: Experiment, probes: Sequence[ResolvedProbe], options: dict[str, float],
        seed: int,
    ) -> Callable[[FrameSpec], list[Event]]:  # fmt: skip
        """Return the simulated observer's input for a session (`quadprobe simulate`): by
        default a `TaskObserver` answering with this task's keys. Raises ValueError for a
        parameter out of range."""
        answers = TaskObserver(**options, seed=seed)
        return TaskDriver(answers, task_truths(exp, probes), self.keys)

    def completed_summary(self, outcome: Any) -> str:
        """Return what the console adds to a completed session's line (`SessionOutcome`): by
        default the share of correct answers among the main trials with a true answer."""
        return (f"; {outcome.proportion_correct:.1%} correct over {outcome.answered} main "
                "trials with a true answer")  # fmt: skip

    def layout(self, exp: Experiment) -> Layout:
        """Return the columns of this experiment's session files: by default the task's one
        layout (`record_layout`)."""
        if self.record_layout is None:
            raise NotImplementedError(f"{self.name}: no record layout")
        return self.record_layout

    @property
    def layouts(self) -> tuple[Layout, ...]:
        """Every layout this task's session files can have: by default its one."""
        return () if self.record_layout is None else (self.record_layout,)

    def run_trial(self, session: Session, trial: Trial) -> RecordBase:
        """Run one trial and return its record (not yet written)."""
        raise NotImplementedError

    def unit(self, record: Any) -> tuple[object, ...]:
        """Return the schedule's unit a row holds: (block, practice, scene, probe)."""
        return (record.block, record.practice, record.scene_id, record.probe_id)

    def planned(self, trial: Trial) -> tuple[object, ...]:
        """Return the schedule's unit of a trial, as `unit` gives a row's."""
        return (trial.block, trial.practice, trial.scene_id, trial.probe_id)

    def where(self, record: Any) -> str:
        """Return how a problem names the row's unit."""
        return f"probe {record.probe_id!r}"

    def truth_differs(
        self, record: Any, probes: dict[str, ResolvedProbe], exp: Experiment | None
    ) -> str | None:
        """Return how a row's truth and derived cells differ from what the engine and the row
        give now (None: they agree); without the experiment, nothing is checked."""
        return None

    def replay(self, exp: Experiment, records: Sequence[tuple[int, Any]]) -> list[str]:
        """Return one line per row that a procedure learning across trials does not replay to
        (`line N: ...`); a task without one has none."""
        return []


def present(session: Session, trial: Trial, marks: list[FrameSpec]) -> float:
    """Show the blank, then the stimulus frames cycling through `marks` at the blink rate;
    return the stimulus onset (session clock)."""
    cfg = session.exp.trial
    session.prepare(trial.scene_id)
    for _ in range(session.frames_for(cfg.blank_s)):
        session.flip(FrameSpec(phase="blank"))
    half = max(1, round(session.window.refresh_hz / (2.0 * cfg.probe.blink_hz)))
    onset: float | None = None
    for k in range(max(1, session.frames_for(cfg.probe.duration_s))):
        t = session.flip(marks[(k // half) % len(marks)])
        onset = t if onset is None else onset
    assert onset is not None
    return onset


def respond(session: Session, frame: FrameSpec, keys: dict[str, str]) -> tuple[str, float, float]:
    """Show the response screen until one of `keys`; return its value, the screen's first
    frame and the key's time."""
    shown: float | None = None
    while True:
        t = session.flip(frame)
        shown = t if shown is None else shown
        batch = session.events()
        for i, ev in enumerate(batch):
            if not isinstance(ev, Key):
                continue
            if ev.name in keys:
                session.hand_on(batch[i + 1 :])
                return keys[ev.name], shown, ev.time if ev.time is not None else t
            if ev.name == "escape":
                session.pause(batch[i + 1 :])
                break  # the rest went to the pause; what it left comes next frame
            if ev.name == "close":
                raise ObserverQuitError(interrupted=True)


def record_base(session: Session, trial: Trial) -> dict[str, Any]:
    """Return the identity and schedule cells every row begins with."""
    return {
        "participant": session.participant, "session": session.session,
        "experiment": session.exp.name, "config_sha256": session.sha,
        "trial_index": trial.index, "block": trial.block, "practice": trial.practice,
        "scene_id": trial.scene_id,
    }  # fmt: skip


def probe_cells(probe_id: str, point: Any) -> dict[str, Any]:
    """Return the probe group's cells of a resolved probe's point (`ProbePoint`): its image
    position and the engine's truth there (a tilt is empty where the slant is 0)."""
    tilt = float(point.tilt_deg)
    return {
        "probe_id": probe_id, "probe_x_px": float(point.image_xy[0]),
        "probe_y_px": float(point.image_xy[1]), "true_point_x_px": float(point.point[0]),
        "true_point_y_px": float(point.point[1]), "true_point_z_px": float(point.point[2]),
        "true_normal_x": float(point.normal[0]), "true_normal_y": float(point.normal[1]),
        "true_normal_z": float(point.normal[2]), "true_slant_deg": float(point.slant_deg),
        "true_tilt_deg": None if math.isnan(tilt) else tilt,
    }  # fmt: skip


def timing_cells(shown: float, onset: float, response: float, dropped: int) -> dict[str, Any]:
    """Return the timing cells every row ends with (the timestamp last)."""
    return {"rt_s": max(0.0, response - shown), "stimulus_onset_s": onset,
            "response_s": response, "frames_dropped": dropped,
            "timestamp_utc": utc_timestamp()}  # fmt: skip


def cells_differ(record: Any, now: dict[str, Any]) -> str | None:
    """Return the first cell of a row that differs from its value now (texts, booleans and
    empty cells exactly, numbers to `TRUTH_RTOL`), or None."""
    for name, value in now.items():
        have = getattr(record, name)
        if isinstance(value, str) or value is None or isinstance(have, str) or have is None:
            if have != value:
                return f"{name} {have!r} on disk, {value!r} now"
        elif not math.isclose(have, float(value), rel_tol=TRUTH_RTOL, abs_tol=TRUTH_RTOL):
            return f"{name} {have!r} on disk, {float(value)!r} now"
    return None
