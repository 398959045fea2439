"""The JATOS path: `export-web --jatos` writes a study archive (``.jzip``) that JATOS imports,
and `import-jatos` turns JATOS's result data back into the lab's session files.

The archive holds what JATOS's own export holds: one folder of study assets (the page, its
scripts, the study file) and a ``.jas`` file describing the study in JATOS's serial format
(version 3: the study, its one component, its default batch). The component is reloadable, so a
reload or a reopened tab starts it again in the same study run; the page includes ``jatos.js``,
which JATOS serves beside every component.

In a JATOS study there is no quadprobe server to hold the schedule, so the study file carries
each listed participant's schedule (`page_schedule`: scenes, probes, the gauge's initial setting;
never a truth). The participant is named in the study link's query (``?participant=P01``),
which JATOS hands to the page as ``jatos.urlQueryParameters``.

The page appends one line of JSON per trial to the component's result data
(``jatos.appendResultData``) and, once JATOS confirms it, records the next trial in the study
session data (``jatos.setStudySessionData``), so a reload resumes there; a trial whose answer
was lost is sent again, so JATOS may hold a line twice. `import_results` reads JATOS's results
archive (``study_result_<id>/comp-result_<id>/data.txt``, as the GUI and the API export it),
its unpacked folder, or the plain-text export, and replays each participant's lines in order
through `OnlineSession`: the engine rebuilds every row, a repeat is acknowledged and ignored,
and a line the schedule does not hold is refused, as `quadprobe serve` does.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from quadprobe.nofollow import replace_file
from quadprobe.online.bundle import ExportError, index_html, study_of, web_file
from quadprobe.online.server import PARTICIPANT
from quadprobe.online.session import OnlineSession, TrialRefusedError, page_schedule

#: JATOS's serial version of a study (models/common/Study.SERIAL_VERSION), which its importer
#: reads as the current format.
JAS_VERSION = 3
#: The marker of quadprobe's lines in a component's result data, and their format.
LINE_MARK = "quadprobe"
LINE_FORMAT = 1
#: The worker types the default batch admits: the link types a lab hands out.
WORKER_TYPES = ["Jatos", "PersonalSingle", "PersonalMultiple", "GeneralSingle",
                "GeneralMultiple"]  # fmt: skip
_NAMESPACE = uuid.UUID("6f1d2c4e-8a3b-5e7f-9c0d-1a2b3c4d5e6f")
_RESULT_PATH = re.compile(r"(?:^|/)study_result_(\d+)/comp-result_(\d+)/data\.txt$")


def _uuid(*parts: str) -> str:
    """A UUID fixed by what it names, so exporting the same experiment again gives JATOS the
    same study to update."""
    return str(uuid.uuid5(_NAMESPACE, "\x1f".join(parts)))


def export_jatos(source: Path, out: Path, participants: list[str], session: int) -> Path:
    """Write ``OUT/<experiment>.jzip`` for these participants' sessions; return its path."""
    from quadprobe.session.runner import SessionSetupError, plan_session

    if not participants:
        raise ExportError("--jatos needs --participants: the study file carries each schedule")
    bad = [p for p in participants if not PARTICIPANT.match(p)]
    if bad:
        raise ExportError(f"participants {', '.join(map(repr, bad))}: letters and digits only")
    if len(set(participants)) != len(participants):
        raise ExportError("--participants: an id is listed twice")
    study = study_of(source)
    schedules: dict[str, Any] = {}
    sha = ""
    for p in participants:
        try:
            plan = plan_session(source, participant=p, session=session, out_dir=None)
        except SessionSetupError as exc:
            raise ExportError(str(exc)) from None
        sha = plan.config_sha256
        schedules[p] = page_schedule(plan)
    study["jatos"] = {"config_sha256": sha, "session": session, "schedules": schedules,
                      "line_mark": LINE_MARK, "line_format": LINE_FORMAT}  # fmt: skip
    name = study["experiment"]
    dir_name = "quadprobe_" + re.sub(r"[^A-Za-z0-9_]", "_", name)
    study_uuid = _uuid("study", name, sha)
    jas = {"version": str(JAS_VERSION), "data": {
        "uuid": study_uuid, "title": f"quadprobe: {name}",
        "description": f"quadprobe experiment {name} (sha256 {sha[:12]}), session {session}, "
                       f"for {len(participants)} participants: give each the study link with "
                       "?participant=ID",
        "groupStudy": False, "linearStudy": False, "allowPreview": False, "dirName": dir_name,
        "comments": "exported by quadprobe export-web --jatos", "studyInput": None,
        "endRedirectUrl": None, "studyEntryMsg": None,
        "componentList": [{"uuid": _uuid("component", name, sha), "title": name,
                           "htmlFilePath": "index.html", "reloadable": True, "active": True,
                           "comments": "", "componentInput": None}],
        "batchList": [{"uuid": _uuid("batch", name, sha), "title": "Default", "active": True,
                       "maxActiveMembers": None, "maxTotalMembers": None,
                       "maxTotalWorkers": None, "allowedWorkerTypes": WORKER_TYPES,
                       "comments": None, "batchInput": None}],
    }}  # fmt: skip
    assets = {
        "index.html": index_html(jatos=True).encode(),
        "kernel.js": web_file("kernel.js"),
        "runner.js": web_file("runner.js"),
        "study.json": (json.dumps(study, separators=(",", ":")) + "\n").encode(),
    }
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as z:
        entries = {f"{dir_name}/{file}": data for file, data in assets.items()}
        entries[f"{dir_name}.jas"] = (json.dumps(jas, indent=2) + "\n").encode()
        for entry, data in entries.items():
            # a fixed time and mode: the same experiment and participants give the same bytes
            info = zipfile.ZipInfo(entry, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, data)
    if out.exists() and not out.is_dir():
        raise ExportError(f"--out {out}: is a file; give a folder")
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.jzip"
    replace_file(path, buffer.getvalue())
    return path


# -- reading JATOS's results --------------------------------------------------------------------


class ResultsError(ValueError):
    """Results that cannot be read, and why."""


def result_texts(path: Path) -> list[tuple[tuple[int, int], str]]:
    """Each component result's data in the order JATOS made them ((study result id, component
    result id), text): from a results archive (.zip, .jrzip), its unpacked folder, or the
    plain-text export (one text, in the order given)."""
    found: list[tuple[tuple[int, int], str]] = []
    if path.is_dir():
        for f in sorted(path.rglob("data.txt")):
            m = _RESULT_PATH.search(f.relative_to(path).as_posix())
            if m:
                found.append(
                    ((int(m[1]), int(m[2])), f.read_text(encoding="utf-8", errors="replace"))
                )
        if not found:
            raise ResultsError(f"{path}: no study_result_*/comp-result_*/data.txt in it")
    elif zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as z:
            for info in z.infolist():
                m = _RESULT_PATH.search(PurePosixPath(info.filename).as_posix())
                if m:
                    found.append(
                        ((int(m[1]), int(m[2])), z.read(info).decode("utf-8", errors="replace"))
                    )
        if not found:
            raise ResultsError(f"{path}: a zip without JATOS result data "
                               "(study_result_*/comp-result_*/data.txt)")  # fmt: skip
    elif path.is_file():
        found.append(((0, 0), path.read_text(encoding="utf-8", errors="replace")))
    else:
        raise ResultsError(f"{path}: no such file or folder")
    return sorted(found, key=lambda item: item[0])


@dataclass
class ImportSummary:
    """What an import found and did, per session and in all."""

    sessions: dict[str, dict[str, int]] = field(default_factory=dict)
    conflicts: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)
    skipped_lines: int = 0
    other_lines: int = 0
    #: sessions whose page sent no trial (a refused browser or link): what the page reported
    unstarted: dict[str, list[str]] = field(default_factory=dict)


def _lines(
    texts: list[tuple[tuple[int, int], str]], summary: ImportSummary
) -> list[dict[str, Any]]:
    """quadprobe's lines, in order; a line that is not JSON is counted and left."""
    out = []
    for (sr, cr), text in texts:
        for k, raw in enumerate(text.splitlines()):
            if not raw.strip():
                continue
            try:
                line = json.loads(raw)
            except ValueError:
                summary.skipped_lines += 1
                continue
            if not isinstance(line, dict) or LINE_MARK not in line:
                summary.other_lines += 1
                continue
            line["_where"] = f"study result {sr}, component result {cr}, line {k + 1}"
            out.append(line)
    return out


def import_results(results: Path, experiment: Path, out_dir: Path) -> ImportSummary:
    """Record every participant's session found in JATOS's results (module docstring)."""
    from quadprobe.config import read_experiment_text

    summary = ImportSummary()
    lines = _lines(result_texts(results), summary)
    by_session: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for line in lines:
        if line.get("format") != LINE_FORMAT:
            summary.refused.append(f"{line['_where']}: line format {line.get('format')!r}, "
                                   f"this quadprobe reads {LINE_FORMAT}")  # fmt: skip
            continue
        kind = line[LINE_MARK]
        if kind not in ("trial", "report") or not isinstance(line.get(kind), dict):
            summary.refused.append(f"{line['_where']}: not a trial or a report line")
            continue
        p, s = line.get("participant"), line.get("session")
        if not isinstance(p, str) or not PARTICIPANT.match(p) or not isinstance(s, int):
            summary.refused.append(f"{line['_where']}: no participant and session")
            continue
        by_session.setdefault((p, s), []).append(line)
    started = {}
    for (p, s), own in sorted(by_session.items()):
        if any(ln.get(LINE_MARK) == "trial" for ln in own):
            started[(p, s)] = own
        else:
            summary.unstarted[f"{p}/{s}"] = [
                "; ".join(str(v) for v in (ln.get("report") or {}).get("problems", []))
                or str((ln.get("report") or {}).get("kind")) for ln in own
            ]  # fmt: skip
    # every session's experiment text checked before any is recorded
    sha = hashlib.sha256(read_experiment_text(experiment).encode("utf-8")).hexdigest()
    for (p, s), own in started.items():
        wrong = {ln.get("config_sha256") for ln in own} - {sha}
        if wrong:
            raise ResultsError(
                f"participant {p} session {s}: exported from another text of the experiment "
                f"(sha256 {', '.join(sorted(str(w)[:12] for w in wrong))}, {experiment} is "
                f"{sha[:12]}): give the experiment file the study was exported from"
            )
    for (p, s), own in started.items():
        summary.sessions[f"{p}/{s}"] = _record(experiment, p, s, out_dir, own, summary)
    return summary


def _record(experiment: Path, participant: str, session: int, out_dir: Path,
            lines: list[dict[str, Any]], summary: ImportSummary) -> dict[str, int]:  # fmt: skip
    counts = {"lines": len(lines), "recorded": 0, "duplicate": 0, "reports": 0}
    first: dict[int, str] = {}
    s = OnlineSession(experiment, participant=participant, session=session, out_dir=str(out_dir),
                      browser={"window": "a participant's browser, through JATOS"})  # fmt: skip
    try:
        known = {json.dumps(r.get("line")) for start in s.info.get("starts", [])
                 for r in start.get("browser_reports", [])}  # fmt: skip
        for line in lines:
            where = line.pop("_where")
            if line[LINE_MARK] == "report":
                key = json.dumps([line.get("load"), line.get("seq")])
                if key not in known:
                    known.add(key)
                    s.note_browser({**line["report"], "line": [line.get("load"),
                                   line.get("seq")], "jatos": line.get("jatos")})  # fmt: skip
                    counts["reports"] += 1
                continue
            trial = dict(line["trial"])
            index = trial.get("trial_index")
            body = json.dumps(trial, sort_keys=True)
            try:
                status = s.record(trial)
            except TrialRefusedError as exc:
                summary.refused.append(f"{where}: {participant} session {session}: {exc}")
                continue
            counts[status] += 1
            if status == "recorded" and isinstance(index, int):
                first[index] = body
            elif isinstance(index, int) and index in first and first[index] != body:
                summary.conflicts.append(
                    f"{where}: {participant} session {session} trial {index} sent again with "
                    "other content (the first is kept)"
                )
    finally:
        s.close("imported from JATOS")
    return counts
