"""Analysis of the tasks other than the gauge (`quadprobe.tasks`).

shape_index: the confusion matrix of true against chosen category per participant (main
trials), the proportion correct, each category's hit rate and Cohen's kappa; a plot of each
matrix (rows normalised, counts written in).

depth_pairs, per participant and scene: each choice is a comparison won by the point chosen as
closer. From them:

* the Bradley-Terry scale of closeness (`choix.ilsr_pairwise`, with a small L2 penalty so a
  perfectly consistent observer still has a finite scale), and its order;
* Thurstone's case V scale by least squares on the choice proportions (Mosteller 1951):
  s_i - s_j = Phi^-1(P(i closer than j)), proportions kept within [1/2n, 1 - 1/2n] (with
  few trials a pair, those bounds compress the scale: only its correlation with the true
  depth is reported);
* the intransitive (circular) triads of the majority choices: trace(W^3) / 3 for the matrix W
  of strict majorities;
* Kendall's tau of the Bradley-Terry scale with the true closeness (-z), and whether the order
  is the true one exactly;
* given gauge sessions of the same participant and the same scene (the same surfaces, light and
  view), the gauge reconstruction (`quadprobe.analysis.reconstruction`) after its affine
  correction, interpolated at the pair probes: Kendall's tau of the choices' scale with it,
  and of it with the truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from quadprobe.analysis.trials import (
    AnalysisError,
    Study,
    refuse_mixed_studies,
    register_sessions,
    study_of,
)
from quadprobe.markdown import cell_text, markdown_table
from quadprobe.session.recording import RecordingError, read_on_disk
from quadprobe.session.verify import SessionFileError, check_session_file
from quadprobe.tasks import TASKS

FloatArray = NDArray[np.float64]

#: The L2 penalty of the Bradley-Terry fit (in units of the log-strength squared): enough to
#: keep a perfectly separated observer's scale finite, small against the data of any real pair.
BT_ALPHA = 0.01


def task_of(path: Path) -> str:
    """Return the task of a session CSV from its header ("gauge" for every gauge layout)."""
    try:
        with path.open("rb") as f:
            head = f.readline()
    except OSError as exc:
        raise AnalysisError(f"{path}: cannot read: {exc.strerror or exc}") from None
    cut = bool(head) and not head.endswith(b"\n")  # a header cut short while the file was made
    for task in TASKS.values():
        for lay in task.layouts:
            if head == lay.header or (cut and lay.header.startswith(head)):
                return task.name
    return "gauge"  # not a quadprobe file at all: the gauge reader says what is missing


def load_task_trials(paths: Sequence[Path], notes: list[str]) -> pd.DataFrame:
    """Return the rows of task session CSVs (each row validated by its record type), with a
    `source` column; refuse two files holding one session, and files without main trials."""
    frames = []
    seen: list[Path] = []
    sessions: dict[tuple[str, str, str], Path] = {}
    studies: list[tuple[Path, Study]] = []
    for path in paths:
        if not path.is_file():
            raise AnalysisError(f"{path}: no such file")
        if any(p.samefile(path) for p in seen):
            notes.append(f"{path} is given twice: its trials are counted once")
            continue
        seen.append(path)
        try:
            disk = read_on_disk(path)
        except RecordingError as exc:
            raise AnalysisError(str(exc)) from None
        if disk.records:  # the rows a resume would take, or the file refused as it would be
            try:
                checked = check_session_file(path)
            except SessionFileError as exc:
                raise AnalysisError(str(exc)) from None
            notes += checked.notes
            first = disk.records[0][1]
            study = study_of(first.experiment, checked.sidecar, first.config_sha256)
            studies.append((path, study))
        if not disk.records:
            cut = (
                " (its header is cut short: the session ended as it began)"
                if (disk.layout is None)
                else " (only its header)"
            )
            raise AnalysisError(f"{path}: holds no trials{cut}")
        df = pd.DataFrame([r.model_dump() for _, r in disk.records])
        register_sessions(df, path, sessions)
        df["source"] = str(path)
        frames.append(df)
    refuse_mixed_studies(studies)
    out = pd.concat(frames, ignore_index=True)
    if out["practice"].all():
        raise AnalysisError("every trial is a practice trial; nothing to analyse")
    return out


def _table(df: pd.DataFrame, cols: list[str]) -> list[str]:
    return markdown_table(cols, [[cell_text(r[c]) for c in cols] for _, r in df.iterrows()],
                          left_columns=1)  # fmt: skip


# -- what an analysis is given besides its rows ------------------------------------------------


class TaskContext:
    """The notes of an analysis, and the gauge sessions given beside a task's
    (`quadprobe.session.task.AnalysisContext`): each compared through the experiment in its
    own sidecar, and only with the same scene (its surfaces, light and display)."""

    def __init__(self, gauge_paths: Sequence[Path], notes: list[str]) -> None:
        self.notes = notes
        self._paths = list(gauge_paths)
        self._gauges: dict[tuple[str, str], tuple[Any, dict[str, Any]]] | None = None
        self._inputs: dict[str, dict[str, Any]] = {}

    def gauge_depths(
        self, participant: str, scene_id: str, source: str, sha256: str, xy: FloatArray
    ) -> FloatArray | None:
        from scipy.interpolate import LinearNDInterpolator

        from quadprobe.analysis.sources import experiment_of

        if self._gauges is None:
            self._gauges = _gauge_depths(self._paths, self.notes)
        found = self._gauges.get((participant, scene_id))
        if found is None:
            return None
        rec, gauge_inputs = found
        if source not in self._inputs:
            exp, why = experiment_of(Path(source), sha256)
            self._inputs[source] = {} if exp is None else _scene_inputs(exp, scene_id)
            if exp is None:
                self.notes.append(f"no experiment for {source} ({why}): not compared with "
                                  "the gauge")  # fmt: skip
        if not self._inputs[source] or self._inputs[source] != gauge_inputs:
            if self._inputs[source]:
                self.notes.append(f"{participant}, {scene_id}: the gauge session's scene "
                                  f"{scene_id!r} is not this one (surfaces, light or display "
                                  "differ): not compared")  # fmt: skip
            return None
        a, b, c, d = (float(v) for v in rec.affine)
        corrected = (rec.z_perc - b - c * rec.xy[:, 0] - d * rec.xy[:, 1]) / a
        gz = np.asarray(LinearNDInterpolator(rec.image_xy, corrected)(xy), dtype=np.float64)
        outside = int(np.isnan(gz).sum())
        if outside:
            self.notes.append(f"{participant}, {scene_id}: {outside} point(s) outside the gauge "
                              "probes' triangulation are left out of its comparison")  # fmt: skip
        return gz


def _gauge_depths(
    gauge_paths: Sequence[Path], notes: list[str]
) -> dict[tuple[str, str], tuple[Any, dict[str, Any]]]:
    """Return gauge reconstructions by (participant, scene id), with the scene's trial
    inputs (what the scene is) from their experiment."""
    from quadprobe.analysis.reconstruction import reconstruct
    from quadprobe.analysis.sources import experiment_of, surface_mask_test
    from quadprobe.analysis.summaries import trial_errors
    from quadprobe.analysis.trials import load_trials
    from quadprobe.stimuli.cache import RENDERS

    if not gauge_paths:
        return {}
    trials = trial_errors(load_trials(gauge_paths, notes))
    out: dict[tuple[str, str], tuple[Any, dict[str, Any]]] = {}
    for (source, sha, scene_id), g in trials.groupby(["source", "config_sha256", "scene_id"]):
        exp, why = experiment_of(Path(str(source)), str(sha))  # the gauge session's own
        if exp is None:
            notes.append(f"no experiment for {source} ({why}): its gauge settings are not "
                         "compared")  # fmt: skip
            continue
        scene = exp.scenes[str(scene_id)]
        keep = surface_mask_test(RENDERS.reference(scene, exp.view_camera))
        for participant, gp in g.groupby("participant"):
            rec = reconstruct(gp, scene.camera_of(exp.view_camera), keep)
            if rec is not None:
                out[(str(participant), str(scene_id))] = (rec, _scene_inputs(exp, str(scene_id)))
    return out


def _scene_inputs(exp: Any, scene_id: str) -> dict[str, Any]:
    """Return what a scene is, for comparing two experiments' scenes: its trial inputs and
    the display's geometry."""
    keep = ("display.resolution_px", "display.size_cm", "display.viewing_distance_cm",
            "display.eye_offset_px")  # fmt: skip
    prefix = f"scene {scene_id}: "
    inputs = {k: v for k, v in exp.fingerprint.items() if k.startswith(prefix) or k in keep}
    return {k.removeprefix(prefix): v for k, v in inputs.items()}
