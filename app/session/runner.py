"""Setting up, running and ending one participant's session: plan, lock, start, sidecar, outcome.

Shared by `quadprobe run` (the lab display) and `quadprobe simulate` (headless, simulated
observer); only the window differs. The order is what keeps data safe:

1. plan: the experiment, its probes and schedule, the file names (nothing touched);
2. lock the session (`quadprobe.session.lock`): a second process for it stops here;
3. decide how it starts (`quadprobe.session.resume`): afresh, or resuming rows that belong to it;
4. open the window (display, screen, GL context, observer): every check that can fail before
   the first trial runs here, before the CSV exists;
5. create or repair the CSV, write the sidecar, run the trials;
6. record how the session ended, however it ended, and count what is safe on disk.
"""

from __future__ import annotations

import hashlib
import math
import os
import platform
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType
from typing import Any

from quadprobe import __version__, library_versions
from quadprobe.config import (
    Experiment,
    ResolvedProbe,
    build_experiment_text,
    parse_experiment,
    read_experiment_text,
)
from quadprobe.session.machine import Session, SessionWindow
from quadprobe.session.recording import (
    DiskFullError,
    FrameLog,
    RecordingError,
    Repair,
    TrialWriter,
    frame_log_path,
    read_on_disk,
    read_session,
    repair,
    session_csv_path,
    write_sidecar,
)
from quadprobe.session.resume import StartState, prepare_start
from quadprobe.session.schedule import Trial
from quadprobe.session.task import Task
from quadprobe.session.verify import schedule_of
from quadprobe.tasks import task_of


class SessionSetupError(RuntimeError):
    """The session cannot start; the message says why (nothing was written)."""


class SessionInterruptedError(BaseException):
    """A signal (SIGTERM, SIGHUP) asks the session to stop; handled like Ctrl-C."""


@dataclass(frozen=True)
class SessionPlan:
    """Everything a session needs before its window opens."""

    source: Path
    exp: Experiment
    probes: list[ResolvedProbe]
    trials: tuple[Trial, ...]
    participant: str
    session: int
    config_sha256: str
    config_text: str
    seed: int
    csv_path: Path

    @property
    def task(self) -> Task:
        """What the session's trials ask (`quadprobe.tasks`)."""
        return task_of(self.exp.design.task)

    @property
    def fingerprint(self) -> dict[str, Any]:
        """What the session's trials depend on (`quadprobe.config.identity`)."""
        return self.exp.fingerprint

    @property
    def sidecar_path(self) -> Path:
        return self.csv_path.with_suffix(".json")


def versions() -> dict[str, str]:
    """Return the versions of Python, quadprobe and the libraries that shape the stimuli."""
    libraries = library_versions(("numpy", "moderngl", "pyglet", "pydantic", "colour-science"))
    return {"python": platform.python_version(), "quadprobe": __version__, **libraries}


def session_path(source: Path, *, participant: str, session: int, out_dir: str | None) -> Path:
    """Return the CSV of a session from the experiment's name alone (no probe is resolved yet).

    Cheap, so the session can be locked before the work of planning it.
    """
    model, _ = parse_experiment(source)
    directory = Path(out_dir) if out_dir else Path(model.output.dir)
    try:
        return session_csv_path(directory, model.name, participant, session)
    except RecordingError as exc:
        raise SessionSetupError(str(exc)) from None


def plan_session(
    source: Path, *, participant: str, session: int, out_dir: str | None
) -> SessionPlan:
    """Return a session's plan: the experiment, resolved probes, schedule and CSV path."""
    if session < 1:
        raise SessionSetupError("--session must be 1 or more")
    # read once: the hash recorded is that of the very text validated (bytes, no newline
    # translation, so a CRLF file hashes to its own sha256)
    text = read_experiment_text(source)
    exp, resolved = build_experiment_text(text, source=source, base_dir=source.parent)
    if not resolved and task_of(exp.design.task).needs_probes:
        raise SessionSetupError(
            f"{source}: the experiment has no probes, so a session has no trials"
        )
    seed, trials = schedule_of(exp, resolved, participant, session)
    directory = Path(out_dir) if out_dir else Path(exp.output_dir)
    try:
        path = session_csv_path(directory, exp.name, participant, session)
    except RecordingError as exc:
        raise SessionSetupError(str(exc)) from None
    sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    return SessionPlan(source, exp, resolved, trials, participant, session, sha, text, seed, path)


def decide_start(plan: SessionPlan, *, resume: bool) -> StartState:
    """Return how the planned session starts (call with its lock held)."""
    return prepare_start(
        csv_path=plan.csv_path, sidecar_path=plan.sidecar_path, resume=resume,
        experiment=plan.exp.name, participant=plan.participant, session=plan.session,
        config_sha256=plan.config_sha256, config_text=plan.config_text,
        fingerprint=plan.fingerprint, trials=plan.trials, probes=plan.probes, task=plan.task,
        exp=plan.exp,
    )  # fmt: skip


def open_writer(plan: SessionPlan, state: StartState) -> tuple[TrialWriter, Repair | None]:
    """Create the session CSV, or repair and reopen the one being resumed."""
    layout = plan.task.layout(plan.exp)
    if state.kind == "start":
        writer = TrialWriter(plan.csv_path, layout=layout)
        return writer, writer.set_aside
    assert state.on_disk is not None
    fixed = repair(plan.csv_path, state.on_disk)
    on_disk = read_on_disk(plan.csv_path) if fixed is not None else state.on_disk
    return TrialWriter(plan.csv_path, on_disk=on_disk, layout=layout), fixed


@dataclass(frozen=True)
class SessionOutcome:
    """How a session ended, for the console and the exit status."""

    status: str  # completed | quit | interrupted | failed | disk_full
    message: str
    recorded: int
    on_disk: int
    scheduled: int
    mean_error_deg: float
    main_trials: int
    csv_path: Path
    sidecar_path: Path
    sidecar_note: str
    task: str = "gauge"
    proportion_correct: float = float("nan")  # the tasks with a true answer
    answered: int = 0  # main trials with a true answer

    @property
    def exit_code(self) -> int:
        """0 for an ending by the observer; 130 interrupted; 2 disk full; 1 failed."""
        if self.status in ("completed", "quit"):
            return 0
        if self.status == "interrupted":
            return 0 if self.message == "window closed" else 130
        return 2 if self.status == "disk_full" else 1

    def summary(self) -> str:
        """Return the console lines: how it ended and how many trials are safe, where."""
        ended = {
            "completed": "session completed",
            "quit": "session ended by the observer",
            "interrupted": f"session interrupted ({self.message})",
            "failed": f"session failed: {self.message}",
            "disk_full": f"session stopped: {self.message}",
        }[self.status]
        safe = f"{self.on_disk} of {self.scheduled} trial(s) are safe in {self.csv_path}"
        tail = ""
        if self.status == "completed":
            tail = task_of(self.task).completed_summary(self)
        elif self.on_disk < self.scheduled:
            tail = "; continue with --resume"
        lines = [f"{ended}: {self.recorded} trial(s) recorded now; {safe}{tail}; "
                 f"sidecar {self.sidecar_path}"]  # fmt: skip
        if self.sidecar_note:
            lines.append(self.sidecar_note)
        return "\n".join(lines)


def _host_entry(state: StartState, plan: SessionPlan, writer: TrialWriter) -> dict[str, Any]:
    return {
        "kind": state.kind,
        "started_utc": datetime.now(UTC).isoformat(),
        "quadprobe": __version__,
        "versions": versions(),
        "host": platform.node(),
        "platform": platform.platform(),
        "pid": os.getpid(),
        "command": " ".join(sys.argv),
        "config_file": str(plan.source),
        "config_file_sha256": plan.config_sha256,
        "trials_on_disk_at_start": len(writer.completed),
        "notes": list(state.notes),
        "status": "running",
    }


def start_sidecar(
    plan: SessionPlan,
    state: StartState,
    writer: TrialWriter,
    fixed: Repair | None,
    window: SessionWindow,
    extra: dict[str, Any],
) -> dict[str, Any]:
    """Return the sidecar at this start: the earlier starts kept, this one appended."""
    old = state.sidecar or {}
    starts = [dict(s) for s in old.get("starts", []) if isinstance(s, dict)]
    previous_end = None
    if starts:
        last = starts[-1]
        if last.get("status") == "running":  # it never recorded its end
            last["status"] = "killed"
            last["end"] = "the process ended without recording how (killed, crashed or power lost)"
        previous_end = last.get("status")
    entry = _host_entry(state, plan, writer)
    entry.update(previous_end=previous_end, refresh_hz_measured=window.refresh_hz, **extra)
    output = getattr(window, "stereo_output", None)  # a stereo display: how the eyes are shown
    if output is not None:
        entry["stereo_output"] = output
    if fixed is not None:
        entry["repair"] = fixed.as_json()
    starts.append(entry)
    resumed = state.kind == "resume"
    return {
        "experiment": plan.exp.name,
        "participant": plan.participant,
        "session": plan.session,
        "session_seed": plan.seed,
        "config_file": str(plan.source),
        "config_sha256": state.session_sha256,
        "config": state.config_text,
        "trial_inputs": old.get("trial_inputs", plan.fingerprint) if resumed else plan.fingerprint,
        "display": plan.exp.display.record,
        **(
            {"calibration_records": plan.exp.display.calibration_records}
            if plan.exp.display.calibration_records
            else {}
        ),
        "refresh_hz_configured": plan.exp.display.refresh_hz,
        "task": plan.task.name,
        "layout": {"name": writer.layout.name, "groups": list(writer.layout.group_names)},
        "trials_scheduled": len(plan.trials),
        "trials_on_disk": len(writer.completed),
        "status": "running",
        "starts": starts,
    }


@contextmanager
def _signals_interrupt() -> Iterator[None]:
    """Turn SIGTERM and SIGHUP into SessionInterruptedError while the session runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        raise SessionInterruptedError(signal.Signals(signum).name)

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def run_session(
    plan: SessionPlan,
    state: StartState,
    make_window: Callable[[SessionPlan], SessionWindow],
    describe: Callable[[SessionPlan], dict[str, Any]],
    *,
    notify: Callable[[str], None],
    writer_factory: Callable[[SessionPlan, StartState], tuple[TrialWriter, Repair | None]] = (
        open_writer
    ),
    started: float | None = None,
) -> SessionOutcome:
    """Run a session whose start is decided, recording how it ends; return the outcome.

    `started` is the time.time() at which the command began: the sidecar then records how many
    seconds it took to show the first frame and the first stimulus.

    `describe` returns what the sidecar records of this start (window, observer, stimulus QA);
    it and `make_window` run before the CSV is touched, and whatever they raise leaves the
    session's files as they were.
    """
    extra = describe(plan)
    window = make_window(plan)
    try:
        writer, fixed = writer_factory(plan, state)
        try:
            for note in state.notes:
                notify(f"note: {note}")
            if fixed is not None:
                notify(f"note: {fixed.describe(plan.csv_path)}")
            info = start_sidecar(plan, state, writer, fixed, window, extra)
            write_sidecar(plan.sidecar_path, info)
            return _run_and_record(plan, window, writer, info, started, notify)
        finally:
            writer.close()
    finally:
        close = getattr(window, "close", None)
        if close is not None:
            close()


def distribution(values: Sequence[float]) -> dict[str, float | int] | None:
    """Return a distribution's summary for the sidecar: count, min, median, 95th and 99th
    percentiles (nearest rank) and max, in the values' unit (None for no values)."""
    if not values:
        return None
    v = sorted(values)
    n = len(v)

    def rank(q: float) -> float:
        return round(float(v[min(n - 1, max(0, math.ceil(q * n) - 1))]), 3)

    return {"n": n, "min": round(float(v[0]), 3), "median": rank(0.5), "p95": rank(0.95),
            "p99": rank(0.99), "max": round(float(v[-1]), 3)}  # fmt: skip


def _startup(session: Session, started: float | None) -> dict[str, Any]:
    """Return when this start showed its first frame and first stimulus (and how long after
    the command began, when `started`, its time.time(), is known)."""

    def at(wall: float | None) -> str | None:
        return None if wall is None else datetime.fromtimestamp(wall, UTC).isoformat()

    out: dict[str, Any] = {
        "first_frame_utc": at(session.first_frame_wall),
        "first_stimulus_utc": at(session.first_stimulus_wall),
    }
    if started is not None:
        for name, wall in (("first_frame", session.first_frame_wall),
                           ("first_stimulus", session.first_stimulus_wall)):  # fmt: skip
            out[f"s_to_{name}"] = None if wall is None else round(wall - started, 4)
    return out


#: The console reports progress at most this often (s), and at each block's end.
REPORT_EVERY_S = 10.0
#: A trial that drops more frames than this is named on the console as it ends.
WARN_DROPPED = 3


class ConsoleReport:
    """What the console says while a session runs: trials done of all, the time left, each
    block's and the session's dropped frames, and a warning for a trial that drops more than
    `WARN_DROPPED` frames."""

    def __init__(
        self, trials: Sequence[Trial], done: int, notify: Callable[[str], None],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:  # fmt: skip
        self.total = len(trials)
        self.done = done
        self.notify = notify
        self.clock = clock
        self.start = clock()
        self.start_done = done
        self.last_report: float | None = None
        self.dropped = 0
        self.block_dropped = 0
        #: block -> the index of its last trial in the schedule
        self.last_in_block = {t.block: t.index for t in trials}

    def __call__(self, row: Any) -> None:
        self.done += 1
        dropped = int(getattr(row, "frames_dropped", 0) or 0)
        self.dropped += dropped
        self.block_dropped += dropped
        if dropped > WARN_DROPPED:
            self.notify(f"warning: trial {row.trial_index} dropped {dropped} frames (later than "
                        "1.5 refresh intervals); the row records it")  # fmt: skip
        now = self.clock()
        end_of_block = self.last_in_block.get(row.block) == row.trial_index
        due = self.last_report is None or now - self.last_report >= REPORT_EVERY_S
        if due or end_of_block or self.done == self.total:
            self.last_report = now
            elapsed = now - self.start
            made = self.done - self.start_done
            left = (self.total - self.done) * elapsed / made if made else 0.0
            line = (f"trials {self.done}/{self.total} ({100 * self.done / self.total:.0f} %), "
                    f"{elapsed:.0f} s, about {_duration(left)} left; "
                    f"{self.dropped} frame(s) dropped")  # fmt: skip
            if end_of_block:
                what = "practice" if row.block == 0 else f"block {row.block}"
                line += f"; {what} done, {self.block_dropped} dropped in it"
                self.block_dropped = 0
            self.notify(line)


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _run_and_record(
    plan: SessionPlan,
    window: SessionWindow,
    writer: TrialWriter,
    info: dict[str, Any],
    started: float | None,
    notify: Callable[[str], None] | None = None,
) -> SessionOutcome:
    st = plan.exp.display.stereo
    frame_log = None
    session = Session(
        plan.exp, plan.probes, plan.trials, window, writer, participant=plan.participant,
        session=plan.session, config_sha256=info["config_sha256"], seed=plan.seed,
        task=plan.task,
    )  # fmt: skip
    before = len(writer.completed)
    if notify is not None:
        session.on_recorded = ConsoleReport(plan.trials, before, notify)
    status: str
    message = ""
    try:
        if st is not None and st.mode == "frame_sequential":
            # which eye each frame showed: opened before the first frame, appended on resume
            frame_log = FrameLog(frame_log_path(plan.csv_path), start=len(info["starts"]))
            session.frame_log = frame_log
            info["starts"][-1]["frame_log_start"] = frame_log.start
            missing = sorted({r.trial_index for r in writer.completed} - frame_log.logged_trials)
            if missing:  # lost by an older version (frames after the row) or by an edit
                info["starts"][-1]["frame_log_missing_trials"] = missing
                if notify is not None:
                    more = " ..." if len(missing) > 20 else ""
                    listed = ", ".join(map(str, missing[:20])) + more
                    notify(f"warning: the frame log has no frames of recorded trial(s) {listed}; "
                           "their rows are kept; which eye their frames showed is not "
                           "known")  # fmt: skip
        with _signals_interrupt():
            result = session.run()
        status, message = result.status, result.reason
    except KeyboardInterrupt:
        status, message = "interrupted", "Ctrl-C"
    except SessionInterruptedError as exc:
        status, message = "interrupted", str(exc)
    except DiskFullError as exc:
        status, message = "disk_full", str(exc)
    except RecordingError as exc:
        status, message = "failed", str(exc)
    except Exception as exc:  # an internal failure: recorded, then reported with its traceback
        status, message = "failed", f"{type(exc).__name__}: {exc}"
        traceback.print_exc()
    if frame_log is not None:
        try:  # the frames after the last row (an interruption's, a failure's)
            frame_log.flush()
        except RecordingError as exc:
            message += f" (and {exc})"
        finally:
            frame_log.close()
    # what is safe is what the file holds now, counted from the file itself
    try:
        on_disk = len(read_session(plan.csv_path))
    except RecordingError:
        on_disk = len(writer.completed)
    entry = info["starts"][-1]
    entry.update(
        status=status, message=message, ended_utc=datetime.now(UTC).isoformat(),
        trials_recorded=len(writer.completed) - before, trials_on_disk_at_end=on_disk,
        frames=session.frames, frames_dropped=session.dropped,
        startup=_startup(session, started),
        frame_intervals_ms=distribution(session.intervals),
    )  # fmt: skip
    if session.preparation_gaps:  # the pauses that held each trial's stimulus preparation
        entry["preparation_gaps_ms"] = distribution(session.preparation_gaps)
    if session.render_times:  # moving scenes: each frame rendered live
        entry["moving_frame_render_ms"] = distribution(session.render_times)
    sources = getattr(window, "stimulus_sources", None)  # the windows that draw record this
    if sources:
        entry["stimuli_shown"] = dict(sources)
    info.update(status=status, trials_on_disk=on_disk)
    note = ""
    try:
        write_sidecar(plan.sidecar_path, info)
    except RecordingError as exc:
        note = f"warning: the sidecar still says 'running': {exc}"
    errors = [r.angular_error_deg for r in writer.completed
              if not r.practice and r.angular_error_deg is not None]  # fmt: skip
    answers = [r.correct for r in writer.completed if not r.practice and r.correct is not None]
    return SessionOutcome(
        task=plan.exp.design.task,
        proportion_correct=sum(answers) / len(answers) if answers else float("nan"),
        answered=len(answers),
        status=status, message=message, recorded=len(writer.completed) - before, on_disk=on_disk,
        scheduled=len(plan.trials),
        mean_error_deg=sum(errors) / len(errors) if errors else float("nan"),
        main_trials=len(errors), csv_path=plan.csv_path, sidecar_path=plan.sidecar_path,
        sidecar_note=note,
    )  # fmt: skip
