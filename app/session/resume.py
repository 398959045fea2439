"""Deciding how a session starts: afresh, or resuming the rows on disk, and only if they belong.

Called with the session's lock held and before anything is written. A resume continues a file
only if every row on disk belongs to this session: its experiment, participant, session and
configuration hash; a trial index inside the schedule, recorded once, with the schedule's
block, practice flag, scene and probe; and the truth columns that the engine computes now for
that probe. The experiment itself must not have changed in anything its trials depend on (see
`quadprobe.config.identity`). Every refusal says what differs, where (line numbers), and
what to do.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from quadprobe.config import Experiment, ResolvedProbe
from quadprobe.config.identity import fingerprint_changes
from quadprobe.session.recording import (
    MONOCULAR,
    TASK_LAYOUTS,
    DepthPairTrialRecord,
    Layout,
    OnDisk,
    RecordingError,
    SlantTrialRecord,
    TrialRecord,
    layout_for,
    read_on_disk,
    read_sidecar,
    stereo_values,
)
from quadprobe.session.schedule import Trial

#: Problems listed before "and N more".
MAX_LISTED = 12
#: Truth columns on disk and recomputed now agree to this relative (and absolute, in px or unit
#: normal components) tolerance. The float64 reference reproduces them bit for bit on one
#: machine; another CPU or library build may differ in the last few bits (1e-13 relative), and
#: any change that matters to an observer is many orders larger.
TRUTH_RTOL = 1e-9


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


def session_layout(exp: Experiment) -> Layout:
    """Return the columns of this experiment's session files: stereo columns on a stereo
    display, motion columns when a scene moves (`quadprobe.session.recording.layout_for`)."""
    if exp.design.task != "gauge":
        return TASK_LAYOUTS[exp.design.task]
    moving = any(scene.animated for scene in exp.scenes.values())
    shadows = any(scene.light.cast_shadows for scene in exp.scenes.values())
    return layout_for(stereo=exp.display.stereo is not None, motion=moving, shadows=shadows)


def _truth_differs(
    record: TrialRecord, probe: ResolvedProbe, exp: Experiment | None = None
) -> str | None:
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
    return _angles_differ(record, p)


def _angles_differ(record: TrialRecord, p: Any) -> str | None:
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
        planned: tuple[object, ...] = (t.block, t.practice, t.scene_id, t.probe_id)
        have: tuple[object, ...]
        what = "(block, practice, scene, probe)"
        if isinstance(r, DepthPairTrialRecord):
            planned += (t.second_probe_id,)
            have = (r.block, r.practice, r.scene_id, r.probe_a_id, r.probe_b_id)
            what = "(block, practice, scene, probe A, probe B)"
        elif isinstance(r, SlantTrialRecord):
            have = (r.block, r.practice, r.scene_id, r.procedure_id)
            what = "(block, practice, scene, procedure)"
        else:
            have = (r.block, r.practice, r.scene_id, getattr(r, "probe_id", None))
        if have != planned:
            problems.append(
                f"{where}: trial {r.trial_index} is {what} {have} "
                f"on disk but {planned} in this session's schedule"
            )
            continue
        if isinstance(r, TrialRecord):
            diff = _truth_differs(r, by_probe[r.probe_id], exp)
        elif exp is not None:
            from quadprobe.session.tasks import task_truth_differs  # it imports the session

            diff = task_truth_differs(r, by_probe, exp)
        else:
            diff = None
        if diff is not None and isinstance(r, DepthPairTrialRecord):
            problems.append(f"{where}: pair ({r.probe_a_id!r}, {r.probe_b_id!r}): {diff}")
            continue
        if diff is not None:
            unit = (f"procedure {r.procedure_id!r}" if isinstance(r, SlantTrialRecord)
                    else f"probe {getattr(r, 'probe_id', None)!r}")  # fmt: skip
            problems.append(f"{where}: {unit}: {diff}")
    if exp is not None and exp.design.slant is not None and not problems:
        from quadprobe.session.slant2afc import SlantState  # the procedures, replayed

        state = SlantState(exp.design.slant, exp.scenes)
        problems += [f"{path.name}:{p.removeprefix('line ')}"
                     for p in state.replay(on_disk.records)]  # fmt: skip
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
    exp: Experiment | None = None,
) -> StartState:
    """Return how the session starts, or raise RecordingError saying why it cannot.

    `exp` (the experiment as validated now) gives the file's layout and the stereo columns to
    check; without it the session is monocular."""
    sidecar = read_sidecar(sidecar_path)
    on_disk = read_on_disk(csv_path) if csv_path.exists() else None
    layout = session_layout(exp) if exp is not None else MONOCULAR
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
        session_sha256=session_sha, trials=trials, probes=probes, exp=exp,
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
