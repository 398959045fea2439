"""The whole analysis of a set of session CSVs: tables, plots and the Markdown report."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from quadprobe.analysis.plots import plot_needles, plot_reconstruction, plot_slant, plot_tilt_polar
from quadprobe.analysis.reconstruction import (
    RECON_COLUMNS,
    Reconstruction,
    reconstruct,
    reconstruction_row,
)
from quadprobe.analysis.sources import experiment_of, surface_mask_test
from quadprobe.analysis.summaries import summarise, trial_errors
from quadprobe.analysis.trials import AnalysisError, load_trials
from quadprobe.config import Experiment, build_experiment
from quadprobe.markdown import cell_text, file_safe, markdown_table
from quadprobe.stimuli.cache import RENDERS

FloatArray = NDArray[np.float64]


def _md_table(df: pd.DataFrame, cols: list[str]) -> list[str]:
    rows = [[cell_text(r[c]) for c in cols] for _, r in df.iterrows()]
    return markdown_table(cols, rows, left_columns=len(cols))


@dataclass(frozen=True)
class AnalysisResult:
    """What `analyze` wrote and found."""

    files: list[Path]
    notes: list[str]
    summary: pd.DataFrame
    reconstruction: pd.DataFrame
    task: str = "gauge"
    lines: tuple[str, ...] = ()  # what the console shows of the results
    #: the files it names on the console
    outputs: str = "report.md, summary.csv and the plots"


def _analyze_tasks(
    paths: Sequence[Path], tasks: list[str], out: Path, experiment: Path | None
) -> AnalysisResult:
    """Analyse the sessions of one task other than the gauge, through the task's own analysis
    (`Task.analyze`), with any gauge sessions given beside them where the task compares with
    the gauge (`Task.compared_with_gauge`)."""
    from quadprobe.analysis.tasks import TaskContext, load_task_trials
    from quadprobe.tasks import TASKS

    kinds = sorted(set(tasks) - {"gauge"})
    task = TASKS[kinds[0]]
    if len(kinds) > 1 or ("gauge" in tasks and not task.compared_with_gauge):
        takes = [t.name for t in TASKS.values() if t.compared_with_gauge]
        raise AnalysisError(
            f"these CSVs hold sessions of the tasks {', '.join(sorted(set(tasks)))}: analyse "
            f"each task's sessions on their own ({' and '.join(takes)} sessions may come with "
            "gauge sessions of the same scenes, to compare with)"
        )
    notes: list[str] = []
    if experiment is not None:
        notes.append("--experiment is not needed by the task analyses: the rows hold the truth")
    own = [p for p, t in zip(paths, tasks, strict=True) if t == task.name]
    gauge = [p for p, t in zip(paths, tasks, strict=True) if t not in kinds]
    trials = load_task_trials(own, notes)
    out.mkdir(parents=True, exist_ok=True)
    files, lines = task.analyze(trials, out, TaskContext(gauge, notes))
    summary = pd.read_csv(out / "summary.csv")
    return AnalysisResult(files, notes, summary, pd.DataFrame(columns=RECON_COLUMNS),
                          task=task.name, lines=tuple(lines))  # fmt: skip


def _check_given(experiment: Path, recorded: set[str]) -> None:
    """Refuse an --experiment file that is not the one the sessions were recorded with (by the
    sha256 every row carries): its geometry and scenes would be another stimulus's."""
    import hashlib

    try:
        sha = hashlib.sha256(experiment.read_bytes()).hexdigest()
    except OSError as exc:
        raise AnalysisError(
            f"--experiment {experiment}: cannot read: {exc.strerror or exc}"
        ) from None
    other = sorted(recorded - {sha})
    if other:
        raise AnalysisError(
            f"--experiment {experiment} has sha256 {sha[:12]}, but the sessions were recorded "
            f"with {', '.join(o[:12] for o in other)}: its scenes and geometry are not theirs. "
            "Give the file they were recorded with, or leave --experiment out to use the "
            "experiment each session's sidecar holds"
        )


def analyze(paths: Sequence[Path], out: Path, experiment: Path | None = None) -> AnalysisResult:
    """Analyse trial CSVs into `out`; return the files written, the notes and the tables."""
    from quadprobe.analysis.tasks import task_of

    tasks = [task_of(p) if p.is_file() else "gauge" for p in paths]
    if any(t != "gauge" for t in tasks):
        return _analyze_tasks(paths, tasks, out, experiment)
    notes: list[str] = []
    trials = trial_errors(load_trials(paths, notes))
    if experiment is not None:
        _check_given(experiment, {str(sha) for sha in trials["config_sha256"].unique()})
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    # the experiment of each configuration hash (display geometry, masks, images)
    experiments: dict[str, Experiment] = {}
    if experiment is not None:
        given = build_experiment(experiment, resolve=False)[0]
        for sha in trials["config_sha256"].unique():
            experiments[str(sha)] = given
    else:
        for (source, sha), _ in trials.groupby(["source", "config_sha256"]):
            if sha in experiments:
                continue
            exp_or_none, why = experiment_of(Path(str(source)), str(sha))
            if exp_or_none is None:
                notes.append(f"no experiment for {source} ({why}); pass --experiment EXP.yaml "
                             "for needle maps and reconstructions")  # fmt: skip
            else:
                experiments[str(sha)] = exp_or_none
    trials.drop(columns=["source"]).to_csv(out / "trials.csv", index=False)
    written.append(out / "trials.csv")
    summary = summarise(trials)
    summary.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    written.append(out / "summary.csv")
    plot_slant(trials, out / "slant.png")
    plot_tilt_polar(trials, out / "tilt_error_polar.png")
    written += [out / "slant.png", out / "tilt_error_polar.png"]
    recs: list[Reconstruction] = []
    for (sha, scene_id), g in trials.groupby(["config_sha256", "scene_id"], sort=True):
        exp = experiments.get(str(sha))
        if exp is None or str(scene_id) not in exp.scenes:
            continue
        path = out / f"needles_{file_safe(str(scene_id))}.png"
        g_ref = RENDERS.reference(exp.scenes[str(scene_id)], exp.view_camera)
        plot_needles(trials[trials["config_sha256"] == sha], exp, str(scene_id), g_ref, path)
        written.append(path)
        keep = surface_mask_test(g_ref)
        for participant, gp in g.groupby("participant", sort=True):
            try:
                rec = reconstruct(gp, exp.scenes[str(scene_id)].camera_of(exp.view_camera), keep)
            except AnalysisError as exc:  # e.g. a CSV written before true points were recorded
                notes.append(f"{participant}, {scene_id}: no reconstruction: {exc}")
                continue
            if rec is None:
                notes.append(f"{participant}, {scene_id}: fewer than 4 connected probes; "
                             "no reconstruction")  # fmt: skip
                continue
            recs.append(rec)
            path = (
                out / f"reconstruction_{file_safe(str(participant))}_{file_safe(str(scene_id))}.png"
            )
            plot_reconstruction(rec, path)
            written.append(path)
    recon = pd.DataFrame([reconstruction_row(r) for r in recs], columns=RECON_COLUMNS)
    recon.to_csv(out / "reconstruction.csv", index=False, float_format="%.6g")
    written.append(out / "reconstruction.csv")
    report = _report(trials, summary, recon, written, notes, out)
    (out / "report.md").write_text(report + "\n", encoding="utf-8")
    written.append(out / "report.md")
    lines = tuple(
        f"{r['participant']}, {r['scene_id']}: {r['n_probes']} probes, depth slope "
        f"{r['slope']:.3f} (R2 {r['r2']:.3f}), affine R2 {r['affine_r2']:.3f}"
        for _, r in recon.iterrows()
    )
    named = "report.md, summary.csv, reconstruction.csv and the plots"
    return AnalysisResult(files=written, notes=notes, summary=summary, reconstruction=recon,
                          lines=lines, outputs=named)  # fmt: skip


def _report(
    trials: pd.DataFrame, summary: pd.DataFrame, recon: pd.DataFrame, written: list[Path],
    notes: list[str], out: Path,
) -> str:  # fmt: skip
    n_prac = int(trials["practice"].sum())
    parts = sorted(trials["participant"].unique())
    lines = [
        "# quadprobe analysis", "",
        f"{len(trials) - n_prac} main trials ({n_prac} practice trials excluded) from "
        f"{trials['source'].nunique()} file(s), participant(s) {', '.join(map(str, parts))}.", "",
        "Errors in degrees, view convention: angular error between set and true normal; slant "
        "error = set - true; tilt error = set - true in (-180, 180], circular mean and SD.", "",
    ]  # fmt: skip
    cols = ["participant", "scene_id", "n", "angular_error_mean_deg", "angular_error_sd_deg",
            "slant_error_mean_deg", "slant_error_sd_deg", "tilt_error_mean_deg",
            "tilt_error_sd_deg", "slant_r", "slant_slope"]  # fmt: skip
    lines += ["## Per participant and scene", ""]
    lines += _md_table(summary[summary["level"] == "participant_scene"], cols)
    lines += ["## Per participant", ""]
    lines += _md_table(
        summary[summary["level"] == "participant"], [c for c in cols if c != "scene_id"]
    )
    if len(recon):
        lines += ["## Reconstruction", "",
                  "Relief integrated from the mean settings over a Delaunay triangulation of the "
                  "probes (least squares, mean 0), against the true relief: straight regression "
                  "(slope, R2) and affine regression z_perc = a z_true + b + c x + d y (R2, "
                  "residual SD in px); consistency = RMS edge residual of the fit.",
                  ""]  # fmt: skip
        lines += _md_table(recon, ["participant", "scene_id", "n_probes", "n_triangles", "slope",
                                   "r2", "affine_slope", "affine_r2", "residual_sd",
                                   "consistency_rms_px"])  # fmt: skip
    lines += ["## Files", ""]
    lines += [f"- [{p.name}]({p.name})" for p in written if p.parent == out]
    lines += ["- [report.md](report.md)"]
    for p in written:
        if p.suffix == ".png":
            lines += ["", f"![{p.stem}]({p.name})"]
    if notes:
        lines += ["", "## Notes", "", *[f"- {n}" for n in notes]]
    return "\n".join(lines)
