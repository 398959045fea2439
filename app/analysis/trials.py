"""Session CSVs read for analysis: required columns, cells checked, files counted once."""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from quadprobe.ids import PARTICIPANT_PATTERN, ROW_ID, SAFE_ID

FloatArray = NDArray[np.float64]


#: Columns every trial CSV must have for the analysis.
REQUIRED = (
    "participant", "session", "scene_id", "probe_id", "practice", "probe_x_px", "probe_y_px",
    "true_normal_x", "true_normal_y", "true_normal_z", "true_slant_deg", "true_tilt_deg",
    "response_normal_x", "response_normal_y", "response_normal_z", "response_slant_deg",
    "response_tilt_deg", "config_sha256",
)  # fmt: skip


class AnalysisError(ValueError):
    """Input the analysis cannot use: a missing file, a CSV that is not a trial file."""


#: Columns that must hold numbers in every row.
_NUMERIC = tuple(c for c in REQUIRED if c not in ("participant", "scene_id", "probe_id",
                                                   "practice", "config_sha256"))  # fmt: skip
#: Id columns and the pattern each must follow (no cell may start a spreadsheet formula).
_IDS = {"participant": PARTICIPANT_PATTERN, "scene_id": SAFE_ID, "probe_id": ROW_ID}


def _shown(value: object, limit: int = 40) -> str:
    """Return a cell for a message: its repr, cut to `limit` characters."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(str(value))} characters)"


def _check_cells(df: pd.DataFrame, path: Path) -> None:
    """Raise AnalysisError naming the first cell that is not what its column holds."""
    for col in _NUMERIC:
        values = pd.to_numeric(df[col], errors="coerce")
        bad = values.isna() & df[col].notna()
        bad |= ~np.isfinite(values.fillna(0.0).to_numpy(np.float64))
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise AnalysisError(
                f"{path}:{i + 2}: {col}: {_shown(df[col].iloc[i])} is not a finite number"
            )
        df[col] = values
    practice = df["practice"].astype(str).str.lower()
    bad = ~practice.isin(["true", "false"])
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise AnalysisError(
            f"{path}:{i + 2}: practice: {_shown(df['practice'].iloc[i])} is not true or false"
        )
    df["practice"] = practice.eq("true")
    for col, pattern in _IDS.items():
        ok = df[col].astype(str).str.fullmatch(pattern[1:-1]) & df[col].notna()
        if not ok.all():
            i = int(np.flatnonzero(~ok.to_numpy())[0])
            raise AnalysisError(
                f"{path}:{i + 2}: {col}: {_shown(df[col].iloc[i])} is not an id quadprobe writes "
                "(letters, digits, '_', '.', '-', starting with a letter or digit)"
            )


def register_sessions(
    df: pd.DataFrame, path: Path, sessions: dict[tuple[str, str, str], Path]
) -> None:
    """Note the sessions (participant, session, configuration) a file holds in `sessions`;
    raise AnalysisError if another file already held one of them."""
    for key, _ in df.groupby(["participant", "session", "config_sha256"]):
        ident = (str(key[0]), str(key[1]), str(key[2]))
        if ident in sessions:
            raise AnalysisError(
                f"{path} and {sessions[ident]} both hold session {ident[1]} of participant "
                f"{ident[0]} (configuration {ident[2][:12]}): analyse one of them"
            )
        sessions[ident] = path


@dataclass(frozen=True)
class Study:
    """What makes sessions one study's: the experiment's name and what its trials depend on
    (a digest of the sidecar's trial inputs, so that an edit of comments or layout is the same
    study; None without a sidecar), and the configuration's sha256 the rows carry."""

    experiment: str
    inputs: str | None
    sha: str


def study_of(experiment: str, sidecar: dict[str, object] | None, sha: str) -> Study:
    import hashlib
    import json

    inputs = sidecar.get("trial_inputs") if sidecar is not None else None
    digest = None
    if isinstance(inputs, dict):
        digest = hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()
    return Study(experiment, digest, sha)


def refuse_mixed_studies(found: list[tuple[Path, Study]]) -> None:
    """Refuse sessions of different studies in one analysis: their scene and probe ids may be
    the same while their surfaces differ (grid.yaml's and stereo.yaml's `egg`). A session
    without a sidecar belongs to the study of a session with one and the same sha256."""
    known = {s.sha: s.inputs for _, s in found if s.inputs is not None}
    groups: dict[str, list[Path]] = {}
    for path, s in found:
        inputs = s.inputs if s.inputs is not None else known.get(s.sha)
        key = (f"{s.experiment} (trial inputs {inputs[:12]})" if inputs is not None
               else f"{s.experiment} (configuration {s.sha[:12]})")  # fmt: skip
        groups.setdefault(key, []).append(path)
    if len(groups) > 1:
        listed = "; ".join(f"{k}: {', '.join(p.name for p in v)}" for k, v in groups.items())
        raise AnalysisError(
            f"these sessions are of {len(groups)} different experiments ({listed}); their "
            "scenes and probes would be pooled by id. Analyse each experiment's sessions on "
            "their own"
        )


def _complete_part(path: Path) -> tuple[bytes, bool]:
    """Return the bytes of a trial CSV the analysis parses, and whether it is a session file of
    this quadprobe's layouts: of such a file, the header and the complete rows (a torn last row
    left out, as a resume removes it); of another CSV with the required columns (written by
    hand, or by an older quadprobe), or a damaged one, all of it."""
    from quadprobe.session.recording import RecordingError, read_on_disk
    from quadprobe.tasks import LAYOUTS

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise AnalysisError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not any(data.startswith(lay.header) for lay in LAYOUTS):
        return data, False
    try:
        return data[: read_on_disk(path).keep_bytes], True
    except RecordingError:  # damage before the last row: the cell checks, or the rows', name it
        return data, True


def _verified(path: Path, notes: list[str] | None) -> dict[str, object] | None:
    """Check a session file's rows as a resume would (`quadprobe.session.verify`, which refuses
    a file with rows that do not belong); return its sidecar."""
    from quadprobe.session.verify import SessionFileError, check_session_file

    try:
        checked = check_session_file(path)
    except SessionFileError as exc:
        raise AnalysisError(str(exc)) from None
    if notes is not None:
        notes += checked.notes
    return checked.sidecar


def load_trials(paths: Sequence[Path], notes: list[str] | None = None) -> pd.DataFrame:
    """Return the trials of one or more session CSVs, with a `source` column naming the file.

    A file named twice is read once (noted in `notes`); two files holding the same session
    (participant, session and configuration) are refused, as are files without trials,
    cells that are not numbers where numbers belong, and ids that are not quadprobe's.
    """
    if not paths:
        raise AnalysisError("no trial CSV given")
    frames = []
    seen: list[Path] = []
    sessions: dict[tuple[str, str, str], Path] = {}
    studies: list[tuple[Path, Study]] = []
    for path in paths:
        if path.is_dir():
            raise AnalysisError(f"{path}: is a folder, not a trial CSV")
        if not path.is_file():
            raise AnalysisError(f"{path}: no such file")
        twice = next((p for p in seen if p.samefile(path)), None)
        if twice is not None:
            if notes is not None:
                notes.append(f"{path} is {twice}, given twice: its trials are counted once")
            continue
        seen.append(path)
        try:
            data, layout = _complete_part(path)
            df = pd.read_csv(io.BytesIO(data), dtype=str, keep_default_na=False, na_values=[""])
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise AnalysisError(f"{path}: not a CSV file: {exc}") from None
        missing = [c for c in REQUIRED if c not in df.columns]
        if missing:
            raise AnalysisError(
                f"{path}: not a quadprobe trial file: missing column(s) {', '.join(missing)}"
            )
        if df.empty:
            raise AnalysisError(f"{path}: holds no trials (only its header)")
        _check_cells(df, path)
        sidecar = None
        if layout:
            sidecar = _verified(path, notes)
        elif notes is not None:
            notes.append(
                f"{path}: not a session file of this quadprobe's layouts (its header differs): "
                "its rows are read as a table, without the checks a resume makes"
            )
        register_sessions(df, path, sessions)
        name = str(df["experiment"].iloc[0]) if "experiment" in df.columns else "?"
        studies.append((path, study_of(name, sidecar, str(df["config_sha256"].iloc[0]))))
        # the checked columns are converted; ids, hashes and times stay text; the rest are numbers
        done = {*_IDS, *_NUMERIC, "practice", "config_sha256", "experiment", "timestamp_utc"}
        for col in (c for c in df.columns if c not in done):
            df[col] = pd.to_numeric(df[col], errors="coerce")
        df["source"] = str(path)
        frames.append(df)
    refuse_mixed_studies(studies)
    out = pd.concat(frames, ignore_index=True)
    if not (~out["practice"]).any():
        raise AnalysisError(
            f"{', '.join(str(p) for p in seen)}: every trial is a practice trial; "
            "nothing to analyse"
        )
    return out
