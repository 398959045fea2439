"""Sessions as a BIDS dataset (Brain Imaging Data Structure, behavioural data).

`quadprobe export-bids CSV... --out DIR` writes, for the sessions given:

    DIR/dataset_description.json, README, participants.tsv, participants.json
    DIR/sub-<p>/ses-<n>/beh/sub-<p>_ses-<n>_task-<t>_beh.tsv   (the trial rows)
    DIR/sub-<p>/ses-<n>/beh/sub-<p>_ses-<n>_task-<t>_beh.json  (every column described)
    DIR/sourcedata/<the session CSV and its sidecar, as recorded>

BIDS labels are letters and digits only: a participant, session or experiment whose name has
other characters loses them in the file names (the TSV keeps the original values), and two
names that become one label are refused. Empty cells (an undefined tilt) are written "n/a".
The `_beh.json` gives each column its description, units and levels (from the trial record
types and the conventions of docs/design.md section 3), the task's description from the
experiment file, the stimulus presentation software, and the sidecar's provenance (the
experiment file's sha256, the display, every start of the session with its machine and
versions). Only complete rows are exported: a session whose file ends in a torn row is read as
`read_on_disk` reads it, the torn tail left out (and said so).

Into a folder that holds a BIDS dataset already, the sessions are added and nothing the
dataset holds is lost (app/bids_dataset.py: a lab's dataset_description keys, README and
participants.tsv columns stay; a label that names another participant, or a session file that
would be replaced by another session's, is refused before anything is written).
"""

from __future__ import annotations

import csv
import io
import json
import re
import shutil
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadprobe.bids_dataset import (
    DatasetError,
    DatasetMeta,
    check_replace,
    identity,
    merged_description,
    merged_participants,
    merged_participants_json,
    open_dataset,
    read_json,
    recorded_participants,
    tsv_bytes,
)
from quadprobe.nofollow import make_folders, refuse_links, replace_file
from quadprobe.session.recording import RecordingError, read_on_disk
from quadprobe.session.records import Layout
from quadprobe.session.verify import SessionFileError, check_session_file
from quadprobe.tasks import LAYOUTS

#: BIDS's version this exporter writes to.
BIDS_VERSION = "1.10.0"


class BidsError(ValueError):
    """The sessions cannot be exported; the message says which and why."""


def bids_label(value: str) -> str:
    """Return a BIDS label (letters and digits) of an id."""
    return re.sub(r"[^0-9A-Za-z]", "", value)


@dataclass(frozen=True)
class SessionFile:
    """One session CSV read for export."""

    csv: Path
    sidecar: Path | None
    layout: Layout
    header: list[str]
    rows: list[list[str]]
    participant: str
    session: str
    task: str
    torn: bool
    #: what the readers' checks said of it (being written, never ended, no sidecar)
    checked: tuple[str, ...] = ()


def _read(path: Path) -> SessionFile:
    if not path.is_file():
        raise BidsError(f"{path}: no such file")
    try:
        on_disk = read_on_disk(path, LAYOUTS)
    except RecordingError as exc:
        raise BidsError(f"{path}: not a quadprobe session file ({exc})") from None
    if on_disk.layout is None:
        raise BidsError(f"{path}: not a quadprobe session file (its header is not a layout's)")
    checked: list[str] = []
    if on_disk.records:  # the rows a resume would take, or the file refused as it would be
        try:
            said = check_session_file(path).notes
        except SessionFileError as exc:
            raise BidsError(str(exc)) from None
        checked = [n for n in said if "incomplete row" not in n and "no sidecar" not in n]
    try:  # the header and the complete rows only: a torn tail may be no CSV at all
        text = path.read_bytes()[: on_disk.keep_bytes].decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise BidsError(f"{path}: cannot read: {exc}") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader)
    rows = list(reader)
    if not rows:
        raise BidsError(f"{path}: no complete trial to export")
    first = on_disk.records[0][1]
    sidecar = path.with_suffix(".json")
    return SessionFile(path, sidecar if sidecar.is_file() else None, on_disk.layout, header,
                       rows, first.participant, str(first.session), first.experiment,
                       len(on_disk.tail) > 0, tuple(checked))  # fmt: skip


#: Units by the end of a column's name.
_UNITS = (("_per_px", "1/pixel"), ("_px", "pixel"), ("_deg", "degree"),
          ("_arcmin", "arcminute"), ("_ms", "ms"), ("_s", "s"))  # fmt: skip

#: What the record types do not say of their columns, in the words of docs/design.md.
_FRAME = "eye frame: origin at the eye, x right, y up, z along the line of sight into the screen"
_DESCRIPTIONS = {
    "participant": "participant id as given to quadprobe",
    "session": "session number",
    "experiment": "the experiment's name (its YAML file's `name`)",
    "config_sha256": "sha256 of the experiment file's trial inputs (the session's identity)",
    "practice": "whether the trial is a practice trial",
    "scene_id": "the scene shown (an id of the experiment file)",
    "probe_id": "the probe (an id of the experiment file; grid points as <grid>_<k>)",
    "true_point_y_px": f"the probed surface point, y ({_FRAME})",
    "true_normal_x": f"true visible-side unit normal at the probe, x ({_FRAME})",
    "true_normal_y": f"true visible-side unit normal at the probe, y ({_FRAME})",
    "true_normal_z": f"true visible-side unit normal at the probe, z ({_FRAME})",
    "true_slant_deg": "true slant, view convention: angle between the normal and the direction "
    "to the eye, 0 to 90",
    "true_tilt_deg": "true tilt, view convention: screen direction in which the normal's tip "
    "moves from the point, counter-clockwise from screen-right, 0 to 360; n/a where the slant "
    "is 0",
    "true_slant_axis_deg": "true slant, axis convention: angle from the optical axis, "
    "atan2(hypot(n_x, n_y), -n_z)",
    "true_tilt_axis_deg": "true tilt, axis convention: atan2(n_y, n_x), 0 to 360; n/a where the "
    "slant is 0",
    "response_normal_x": f"the observer's setting as a unit normal, x ({_FRAME})",
    "response_normal_y": f"the observer's setting as a unit normal, y ({_FRAME})",
    "response_normal_z": f"the observer's setting as a unit normal, z ({_FRAME})",
    "response_slant_deg": "the setting's slant, view convention",
    "response_tilt_deg": "the setting's tilt, view convention; n/a where the slant is 0",
    "response_slant_axis_deg": "the setting's slant, axis convention",
    "response_tilt_axis_deg": "the setting's tilt, axis convention; n/a where the slant is 0",
    "angular_error_deg": "angle between the true normal and the setting",
    "timestamp_utc": "when the row was written (ISO 8601, UTC)",
}


#: The levels of the tasks' categorical columns.
_LEVELS = {
    "cup": "shape index below -0.75 (a hollow)", "rut": "shape index -0.75 to -0.25 (a trough)",
    "saddle": "shape index -0.25 to 0.25", "ridge": "shape index 0.25 to 0.75",
    "cap": "shape index above 0.75 (a dome)", "a": "the point labelled A",
    "b": "the point labelled B",
}  # fmt: skip


def column_descriptions(layout: Layout) -> dict[str, dict[str, Any]]:
    """Return the `_beh.json` entry of every column of a layout: description, units, levels."""
    fields = layout.record.model_fields
    out: dict[str, dict[str, Any]] = {}
    for name in layout.columns:
        info = fields[name]
        text = _DESCRIPTIONS.get(name) or info.description or name.replace("_", " ")
        if info.description and name in _DESCRIPTIONS:
            text = f"{_DESCRIPTIONS[name]} ({info.description})"
        entry: dict[str, Any] = {"Description": text}
        unit = next((u for suffix, u in _UNITS if name.endswith(suffix)), None)
        if unit is not None:
            entry["Units"] = unit
        values = [a for a in typing.get_args(info.annotation) if a is not type(None)]
        if info.annotation is bool or values == [bool]:
            entry["Levels"] = {"true": "yes", "false": "no"}
        elif typing.get_origin(info.annotation) is typing.Literal:
            entry["Levels"] = {str(v): _LEVELS.get(str(v), str(v)) for v in values}
        elif values and typing.get_origin(values[0]) is typing.Literal:  # optional
            entry["Levels"] = {str(v): _LEVELS.get(str(v), str(v))
                               for v in typing.get_args(values[0])}  # fmt: skip
        out[name] = entry
    return out


def _task_description(config: str) -> str:
    """Return the experiment file's opening comment (what it says it is), as one paragraph."""
    lines = []
    for line in config.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    return " ".join(x for x in lines if x)


#: What the export keeps of a session's sidecar, and of each of its starts.
_SESSION_KEYS = (
    "experiment",
    "config_file",
    "config_sha256",
    "display",
    "session_seed",
    "status",
    "trials_scheduled",
    "trials_on_disk",
    "refresh_hz_configured",
)
_START_KEYS = (
    "kind",
    "started_utc",
    "ended_utc",
    "status",
    "command",
    "host",
    "platform",
    "quadprobe",
    "versions",
    "window",
    "observer",
    "refresh_hz_measured",
    "frames_dropped",
    "trials_recorded",
    "stimulus_qa",
)


def _provenance(sidecar: dict[str, Any]) -> dict[str, Any]:
    out = {k: sidecar[k] for k in _SESSION_KEYS if k in sidecar}
    out["starts"] = [{k: s[k] for k in _START_KEYS if k in s} for s in sidecar.get("starts", [])]
    return out


@dataclass(frozen=True)
class Exported:
    """What an export wrote."""

    root: Path
    files: list[Path]
    notes: list[str]


def export_bids(csv_paths: Sequence[Path], out: Path, meta: DatasetMeta | None = None) -> Exported:
    """Write the sessions as a BIDS dataset under `out`, or add them to the dataset there
    (module docstring; app/bids_dataset.py for the merge), with the lab's metadata `meta`.

    Raises
    ------
    BidsError
        For a file that is not a session, two sessions with the same BIDS names, a label that
        names another participant, a session file of the dataset that this export would
        replace by another's or a shorter one, or an existing non-empty `out` that is not a
        BIDS dataset. Nothing is written then.
    """
    from quadprobe import __version__

    sessions = [_read(Path(p)) for p in csv_paths]
    if not sessions:
        raise BidsError("give at least one session CSV")
    meta = meta or DatasetMeta()
    notes: list[str] = []
    seen: dict[tuple[str, str, str], Path] = {}
    ids: dict[str, SessionFile] = {}
    for s in sessions:
        key = (bids_label(s.participant), bids_label(s.session), bids_label(s.task))
        if not all(key):
            raise BidsError(f"{s.csv}: a participant, session or experiment name has no letter "
                            "or digit to make a BIDS label of")  # fmt: skip
        other = ids.setdefault(key[0], s)
        if other.participant != s.participant:
            raise BidsError(f"{s.csv} (participant {s.participant!r}) and {other.csv} "
                            f"(participant {other.participant!r}) would both be sub-{key[0]}: "
                            "give one of them another participant id")  # fmt: skip
        if key in seen:
            raise BidsError(f"{s.csv} and {seen[key]} are the same BIDS session "
                            f"sub-{key[0]}_ses-{key[1]}_task-{key[2]}")  # fmt: skip
        seen[key] = s.csv
        for what, value, label in (("participant", s.participant, key[0]),
                                   ("experiment", s.task, key[2])):  # fmt: skip
            if value != label:
                notes.append(f"{s.csv.name}: {what} {value!r} is labelled {label!r} in BIDS names")
        if s.torn:
            notes.append(f"{s.csv.name}: its torn last row (a crash during a write) is left out")
        notes += s.checked
    out = Path(out)
    try:
        plan, merge_notes = _plan(sessions, out, meta, __version__)
    except DatasetError as exc:
        raise BidsError(str(exc)) from None
    notes += merge_notes
    files: list[Path] = []
    out.mkdir(parents=True, exist_ok=True)
    for path, content in plan:  # every check made: write
        make_folders(out, path.parent)
        if isinstance(content, Path):
            replace_file(path, content.read_bytes())
            shutil.copystat(content, path, follow_symlinks=False)
        else:
            replace_file(path, content)
        files.append(path)
    return Exported(out, files, notes)


_README = (
    b"Gauge-figure settings on computer-rendered quadric surfaces, recorded by quadprobe.\n\n"
    b"Each beh.tsv has one row per completed trial; its beh.json describes every column.\n"
    b"Coordinates are screen pixels in the eye frame (origin at the eye, x right, y up, z\n"
    b"into the screen); slant and tilt are given in two conventions (view and axis).\n"
    b"sourcedata/ holds each session's CSV and JSON sidecar as recorded.\n"
)


def _json_bytes(data: dict[str, Any]) -> bytes:
    return (json.dumps(data, indent=2) + "\n").encode("utf-8")


def _plan(sessions: list[SessionFile], out: Path, meta: DatasetMeta,
          version: str) -> tuple[list[tuple[Path, bytes | Path]], list[str]]:  # fmt: skip
    """Return every file to write (its bytes, or the file to copy) and the notes; check
    everything first (DatasetError, LinkRefusedError), so that a refusal writes nothing."""
    dataset = open_dataset(out)
    plan: list[tuple[Path, bytes | Path]] = []
    notes: list[str] = []
    for s in sessions:
        label = bids_label(s.participant)
        for pid, where in recorded_participants(out, label).items():
            if pid != s.participant:
                raise DatasetError(
                    f"{out}/sub-{label} is participant {pid!r} (as {where.name} records); "
                    f"{s.csv.name}'s participant {s.participant!r} would be filed as the same "
                    f"sub-{label}: give it another participant id: nothing was written"
                )
    for s in sessions:
        sub, ses, task = bids_label(s.participant), bids_label(s.session), bids_label(s.task)
        folder = out / f"sub-{sub}" / f"ses-{ses}" / "beh"
        stem = f"sub-{sub}_ses-{ses}_task-{task}_beh"
        tsv, bjson = folder / f"{stem}.tsv", folder / f"{stem}.json"
        for path in (tsv, bjson):
            refuse_links(out, path)
        table = tsv_bytes([s.header, *([c if c != "" else "n/a" for c in r] for r in s.rows)])
        said = check_replace(tsv, table, s.header, [c if c != "" else "n/a" for c in s.rows[0]])
        if said:
            notes.append(said)
        sidecar = json.loads(s.sidecar.read_text()) if s.sidecar is not None else {}
        mine = _meta(s, sidecar, meta, version)
        kept = {}  # what a lab added to the _beh.json of this session
        if said and bjson.is_file():
            kept = {k: v for k, v in read_json(bjson).items() if k not in mine}
        plan += [(tsv, table), (bjson, _json_bytes({**kept, **mine}))]
        if not sidecar:
            notes.append(f"{s.csv.name}: no sidecar beside it; its provenance is not exported")
        source = out / "sourcedata" / f"sub-{sub}" / f"ses-{ses}"
        for original in (s.csv, s.sidecar):
            if original is not None:
                dest = source / original.name
                refuse_links(out, dest)
                _check_source(dest, original, s)
                plan.append((dest, original))
    description, changed = merged_description(
        dataset, sorted({s.task for s in sessions}), meta, version, BIDS_VERSION
    )
    notes += changed
    plan.append((out / "dataset_description.json", _json_bytes(description)))
    if not dataset.has_readme:
        plan.append((out / "README", _README))
    labels = sorted({bids_label(s.participant) for s in sessions})
    participants, gained = merged_participants(dataset, labels)
    if participants is not None:
        plan.append((out / "participants.tsv", participants))
    pjson = merged_participants_json(dataset)
    if pjson is not None:
        plan.append((out / "participants.json", _json_bytes(pjson)))
    if dataset.existed:
        have = len(dataset.participants or [[]]) - 1
        new = ", ".join(gained) or "none"
        notes.append(f"{out}: added to the existing dataset (its {have} participant(s) and its "
                     f"own files kept; new participant(s): {new})")  # fmt: skip
    for path, _ in plan:
        refuse_links(out, path)
    return plan, notes


def _meta(s: SessionFile, sidecar: dict[str, Any], meta: DatasetMeta,
          version: str) -> dict[str, Any]:  # fmt: skip
    """Return a session's `_beh.json`."""
    out: dict[str, Any] = {
        "TaskName": s.task,
        "TaskDescription": _task_description(sidecar.get("config", ""))
        or f"quadprobe experiment {s.task!r}",
        "Instructions": "Set the gauge figure so that it looks like a circle painted on the "
        "surface at the blinking probe, its stick standing out along the surface's normal; "
        "drag with the mouse or use the arrow keys, confirm with Space or Enter.",
        **meta.institution,
        "StimulusPresentation": {"SoftwareName": "quadprobe", "SoftwareVersion": version},
        **column_descriptions(s.layout),
    }
    if sidecar:
        out["StimulusDescription"] = {
            "ExperimentFile": sidecar.get("config", ""),
            "Provenance": _provenance(sidecar),
        }
    return out


def _check_source(dest: Path, original: Path, s: SessionFile) -> None:
    """Refuse to replace a file of sourcedata/ that is another session's, or more of this one."""
    if not dest.is_file():
        return
    old, new = dest.read_bytes(), original.read_bytes()
    if old == new:
        return
    if original.suffix == ".csv":
        complete = old[: old.rfind(b"\n") + 1]
        rows = list(csv.reader(io.StringIO(complete.decode("utf-8", "replace"), newline="")))
        same = len(rows) > 1 and identity(rows[0], rows[1]) == identity(s.header, s.rows[0])
        if same and new.startswith(complete):
            return
        why = "another session's file, or more of this session than the file given"
    else:
        try:
            data = json.loads(old)
            mine = json.loads(new)
        except (json.JSONDecodeError, UnicodeDecodeError):
            data, mine = None, {}
        keys = ("participant", "session", "config_sha256")
        if isinstance(data, dict) and all(data.get(k) == mine.get(k) for k in keys):
            return
        why = "another session's sidecar"
    raise DatasetError(
        f"{dest}: is there and is {why}; move it, or export into another folder: "
        "nothing was written"
    )
