"""A session file as every reader takes it: the rows that a resume would accept, and nothing else.

`quadprobe analyze` and `quadprobe export-bids` read sessions through `check_session_file`,
which applies the resume's own row checks (`quadprobe.session.resume.check_rows`) against the
experiment the session was recorded with (the sidecar's configuration text, whose sha256 the
rows carry) and the schedule that experiment gives this participant and session:

- a torn last row (a write cut short) is left out, and said so, as a resume removes it;
- a row of another participant, session or configuration, a trial recorded twice, a trial index
  outside the schedule, a row whose block, practice flag, scene or probe is not the schedule's,
  and a truth column that differs from what the engine computes now: the file is refused, with
  every such row named (a resume refuses the same file);
- a damaged file (a line before the last that is no row, a sidecar that is no JSON object)
  is refused with one line, never a traceback;
- a session still being written (its lock held) or one whose last start never recorded its end
  (killed: the sidecar says `running`) is read as it is on disk, and said so.

Without a sidecar nothing tells the schedule: the rows are checked for their form and for one
session, and the note says what was not checked.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadprobe.config import ConfigError, Experiment, ResolvedProbe, build_experiment_text
from quadprobe.session.lock import holder_of
from quadprobe.session.recording import OnDisk, RecordingError, read_on_disk, read_sidecar
from quadprobe.session.records import RecordBase
from quadprobe.session.resume import check_rows, listed
from quadprobe.session.schedule import Trial
from quadprobe.tasks import LAYOUTS, task_of


class SessionFileError(ValueError):
    """A session file that no reader may use as it is; the message says why and where."""


@dataclass(frozen=True)
class CheckedSession:
    """A session file's rows that belong to its session, and what a reader should say."""

    path: Path
    on_disk: OnDisk
    sidecar: dict[str, Any] | None
    notes: list[str] = field(default_factory=list)


def schedule_of(
    exp: Experiment, resolved: list[ResolvedProbe], participant: str, session: int
) -> tuple[int, tuple[Trial, ...]]:
    """Return (seed, trials) of one participant's session of an experiment, as `run` plans it."""
    from quadprobe.session.schedule import ProbeRef, build_schedule, session_seed

    seed = session_seed(exp.seed, participant, session)
    d = exp.design
    refs = task_of(d.task).refs(exp, [ProbeRef(r.spec.id, r.spec.scene) for r in resolved])
    trials = build_schedule(
        refs, repetitions=d.repetitions, order=d.order, practice_trials=d.practice_trials,
        break_every=d.break_every, seed=seed,
    )  # fmt: skip
    return seed, trials


def _recorded_experiment(
    path: Path, sidecar: dict[str, Any], sha: str
) -> tuple[Experiment, list[ResolvedProbe]]:
    """Return the experiment (probes resolved) whose text the sidecar holds, checked by hash."""
    side = path.with_suffix(".json")
    text = sidecar.get("config")
    if not isinstance(text, str):
        raise SessionFileError(
            f'{side}: its "config" entry is not the experiment\'s text, so nothing tells '
            "what the rows were recorded with; restore the sidecar from a backup"
        )
    have = hashlib.sha256(text.encode("utf-8")).hexdigest()
    if have != sha:
        raise SessionFileError(
            f"{side}: its stored configuration has sha256 {have[:12]}, the rows "
            f"{sha[:12]}: the sidecar is not this session's"
        )
    cfg = sidecar.get("config_file")
    folder = Path(cfg).parent if isinstance(cfg, str) and Path(cfg).parent.is_dir() else side.parent
    try:
        return build_experiment_text(text, source=side, base_dir=folder)
    except ConfigError as exc:
        lines = [f"{side}: the session's experiment no longer builds:", *listed(exc.problems)]
        raise SessionFileError("\n".join(lines)) from None


def check_session_file(path: Path) -> CheckedSession:
    """Return a session file's rows as a resume would accept them, or raise SessionFileError."""
    if path.is_dir():
        raise SessionFileError(f"{path}: is a folder, not a session file")
    if not path.is_file():
        raise SessionFileError(f"{path}: no such file")
    try:
        on_disk = read_on_disk(path, LAYOUTS)
        sidecar = read_sidecar(path.with_suffix(".json"))
    except RecordingError as exc:
        raise SessionFileError(str(exc)) from None
    if on_disk.layout is None or not on_disk.records:
        raise SessionFileError(f"{path}: holds no complete trial")
    notes: list[str] = []
    if on_disk.tail:
        notes.append(
            f"{path.name}:{on_disk.tail_line}: {len(on_disk.tail)} byte(s) of an incomplete "
            "row (a write cut short) are left out, as a resume removes them"
        )
    holder = holder_of(path)
    if holder is not None:
        notes.append(f"{path.name} is being written now ({holder}): read as it is on disk")
    elif sidecar is not None and sidecar.get("status") == "running":
        notes.append(
            f"{path.name}: its last start never recorded its end (killed, crashed or still "
            "running elsewhere): read as it is on disk"
        )
    first = on_disk.records[0][1]
    if sidecar is None:
        notes.append(
            f"{path.name}: no sidecar {path.with_suffix('.json').name}, so the schedule and the "
            "truth columns are not checked; only the rows' form and that they are one session's"
        )
        problems = _one_session(path, on_disk, first)
    else:
        exp, resolved = _recorded_experiment(path, sidecar, first.config_sha256)
        _, trials = schedule_of(exp, resolved, first.participant, first.session)
        problems = check_rows(
            path, on_disk, experiment=first.experiment, participant=first.participant,
            session=first.session, session_sha256=first.config_sha256, trials=trials,
            probes=resolved, task=task_of(exp.design.task), exp=exp,
        )  # fmt: skip
    if problems:
        raise SessionFileError(
            "\n".join([
                f"{path}: {len(problems)} row(s) do not belong to the session its first row "
                f"names (participant {first.participant}, session {first.session}), so a "
                "resume would refuse the file, and so do the readers:",
                *listed(problems),
                "  Restore the file from a backup, or remove the rows named.",
            ])
        )  # fmt: skip
    return CheckedSession(path, on_disk, sidecar, notes)


def _one_session(path: Path, on_disk: OnDisk, first: RecordBase) -> list[str]:
    """The checks that need no schedule: one session's rows, each trial once."""
    problems = []
    seen: dict[int, int] = {}
    want = {k: getattr(first, k) for k in ("experiment", "participant", "session",
                                           "config_sha256")}  # fmt: skip
    for line, r in on_disk.records:
        wrong = [f"{k} {getattr(r, k)!r} (the session's: {v!r})"
                 for k, v in want.items() if getattr(r, k) != v]  # fmt: skip
        if wrong:
            problems.append(f"{path.name}:{line}: not this session's row: {', '.join(wrong)}")
        elif r.trial_index in seen:
            problems.append(f"{path.name}:{line}: trial {r.trial_index} is recorded twice "
                            f"(also on line {seen[r.trial_index]})")  # fmt: skip
        else:
            seen[r.trial_index] = line
    return problems
