"""Deciding how a session starts: afresh, or resuming the rows on disk, and only if they belong.

Called with the session's lock held and before anything is written. A resume continues a file
only if every row on disk belongs to this session: its experiment, participant, session and
configuration hash; a trial index inside the schedule, recorded once, with the schedule's
block, practice flag, scene and probe (the task's unit of the schedule); and the truth
columns that the engine computes now for that probe, with the cells the row itself determines
(the task's `truth_differs`), and a procedure that learns across trials replayed to the rows.
The experiment itself must not have changed in anything its trials depend on (see
`quadprobe.config.identity`). Every refusal says what differs, where (line numbers), and
what to do.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from quadprobe.config.domain import Experiment, ResolvedProbe
from quadprobe.config.identity import fingerprint_changes
from quadprobe.session.recording import OnDisk, RecordingError, read_on_disk, read_sidecar
from quadprobe.session.records import MONOCULAR
from quadprobe.session.schedule import Trial
from quadprobe.session.task import Task

#: Problems listed before "and N more".
MAX_LISTED = 12


@dataclass
class StartState:
    """How the session starts, decided before its window opens."""

    kind: Literal["start", "resume"]
    on_disk: OnDisk | None
    sidecar: dict[str, Any] | None
    session_sha256: str
    config_text: str
    notes: list[str] = field(default_factory=list)


def listed(problems: Sequence[str]) -> list[str]:
    """Return problems as indented lines, the first `MAX_LISTED`, then how many more."""
    shown = [f"  {p}" for p in problems[:MAX_LISTED]]
    if len(problems) > MAX_LISTED:
        shown.append(f"  ... and {len(problems) - MAX_LISTED} more")
    return shown


def check_rows(
    path: Path,
    on_disk: OnDisk,
    *,
    experiment: str,
    participant: str,
    session: int,
    session_sha256: str,
    trials: Sequence[Trial],
    probes: Sequence[ResolvedProbe],
    task: Task,
    exp: Experiment | None = None,
) -> list[str]:
    """Return one line per row on disk that does not belong to this session (empty: all do).

    With `exp`, a stereo experiment's rows are checked in their stereo columns too."""
    problems: list[str] = []
    by_probe = {r.spec.id: r for r in probes}
    first_line: dict[int, int] = {}
    want = {"experiment": experiment, "participant": participant, "session": session,
            "config_sha256": session_sha256}  # fmt: skip
    for line, r in on_disk.records:
        where = f"{path.name}:{line}"
        wrong = [f"{k} {getattr(r, k)!r} (this session: {v!r})"
                 for k, v in want.items() if getattr(r, k) != v]  # fmt: skip
        if wrong:
            problems.append(f"{where}: not this session's row: {', '.join(wrong)}")
            continue
        if not 0 <= r.trial_index < len(trials):
            problems.append(
                f"{where}: trial_index {r.trial_index} is outside the schedule "
                f"(0 to {len(trials) - 1})"
            )
            continue
        if r.trial_index in first_line:
            problems.append(
                f"{where}: trial {r.trial_index} is recorded twice "
                f"(also on line {first_line[r.trial_index]})"
            )
            continue
        first_line[r.trial_index] = line
        t = trials[r.trial_index]
        have, planned = task.unit(r), task.planned(t)
        if have != planned:
            problems.append(
                f"{where}: trial {r.trial_index} is {task.unit_columns} {have} "
                f"on disk but {planned} in this session's schedule"
            )
            continue
        diff = task.truth_differs(r, by_probe, exp)
        if diff is not None:
            problems.append(f"{where}: {task.where(r)}: {diff}")
    if exp is not None and not problems:  # a procedure that learns across trials, replayed
        problems += [f"{path.name}:{p.removeprefix('line ')}"
                     for p in task.replay(exp, on_disk.records)]  # fmt: skip
    return problems


def prepare_start(
    *,
    csv_path: Path,
    sidecar_path: Path,
    resume: bool,
    experiment: str,
    participant: str,
    session: int,
    config_sha256: str,
    config_text: str,
    fingerprint: dict[str, Any],
    trials: Sequence[Trial],
    probes: Sequence[ResolvedProbe],
    task: Task,
    exp: Experiment | None = None,
) -> StartState:
    """Return how the session starts, or raise RecordingError saying why it cannot.

    `exp` (the experiment as validated now) gives the file's layout and the stereo columns to
    check; without it the session is monocular."""
    sidecar = read_sidecar(sidecar_path)
    on_disk = read_on_disk(csv_path) if csv_path.exists() else None
    layout = task.layout(exp) if exp is not None else MONOCULAR
    if on_disk is None or not on_disk.has_trials:
        if resume and on_disk is None:
            raise RecordingError(f"{csv_path} does not exist: there is no session to resume")
        fresh: list[str] = []
        if on_disk is not None:
            fresh.append(
                f"{csv_path.name} holds no trials (an earlier start ended before its first "
                "trial): the session starts from its first trial"
            )
        return StartState("start", None, sidecar, config_sha256, config_text, fresh)
    if not resume:
        raise RecordingError(
            f"{csv_path} already exists: this participant and session have data "
            f"({len(on_disk.records)} trial(s)). Use --resume to continue it, or another "
            "--session number; nothing was changed."
        )
    if on_disk.layout is not layout:
        raise RecordingError(
            f"cannot resume {csv_path}: it is a {on_disk.layout.name if on_disk.layout else '?'} "
            f"session file, and this experiment records {layout.name} sessions (its display "
            "changed). Nothing was changed; restore the experiment file, or start a new --session."
        )
    notes: list[str] = []
    stored = sidecar or {}
    if isinstance(stored.get("trial_inputs"), dict) and isinstance(stored.get("config"), str):
        session_sha = str(stored.get("config_sha256"))
        started_text = str(stored["config"])
        changes = fingerprint_changes(stored["trial_inputs"], fingerprint)
        if changes:
            raise RecordingError(
                "\n".join([
                    f"cannot resume {csv_path}: the experiment has changed since the session "
                    "started, in what its trials depend on:",
                    *listed(changes),
                    "  Nothing was changed. Restore the experiment file the session started "
                    f"with (its text is the \"config\" entry of {sidecar_path.name}), or start "
                    "a new --session.",
                ])
            )  # fmt: skip
        if session_sha != config_sha256:
            notes.append(
                "the experiment file differs from the one this session started with only in "
                "comments or layout; the session keeps its configuration "
                f"(sha256 {session_sha[:12]})"
            )
    else:
        session_sha = on_disk.records[0][1].config_sha256
        started_text = config_text
        if session_sha != config_sha256:
            raise RecordingError(
                f"cannot resume {csv_path}: its rows were recorded with configuration sha256 "
                f"{session_sha[:12]}, the experiment file is {config_sha256[:12]}, and without "
                f"the sidecar {sidecar_path.name} nothing tells what changed. Nothing was "
                "changed; restore the experiment file, or start a new --session."
            )
        if sidecar is None:
            notes.append(
                f"{sidecar_path.name} was missing: a new sidecar is written, its history "
                "starting with this resume"
            )
    problems = check_rows(
        csv_path, on_disk, experiment=experiment, participant=participant, session=session,
        session_sha256=session_sha, trials=trials, probes=probes, task=task, exp=exp,
    )  # fmt: skip
    if problems:
        raise RecordingError(
            "\n".join([
                f"cannot resume {csv_path}: {len(problems)} row(s) do not belong to this "
                "session as the experiment defines it now:",
                *listed(problems),
                "  Nothing was changed. Restore the file or the experiment from a backup, or "
                "start a new --session.",
            ])
        )  # fmt: skip
    return StartState("resume", on_disk, sidecar, session_sha, started_text, notes)
