"""shape_index: the observer names the shape of the surface at the dot, cup to cap.

A still, monocular scene: a blank screen, then the stimulus with the dot blinking for
`trial.probe.duration_s`, then the response screen (the dot steady, the question at the bottom)
until a key: 1 cup, 2 rut, 3 saddle, 4 ridge, 5 cap. The response time counts from that
screen's first frame. The row holds the engine's principal curvatures at the point, its shape
index and curvedness and their category (`quadprobe.stimuli.curvature`).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from pydantic import Field

from quadprobe.markdown import file_safe
from quadprobe.reports import frame_table, pyplot
from quadprobe.session.machine import FrameSpec
from quadprobe.session.records import Category, ColumnGroup, Columns, RecordBase, compose
from quadprobe.session.task import (
    AnalysisContext,
    Task,
    cells_differ,
    present,
    probe_cells,
    record_base,
    respond,
    timing_cells,
)
from quadprobe.stimuli.curvature import CATEGORIES, shape_at

if TYPE_CHECKING:
    import pandas as pd

    from quadprobe.config.domain import Experiment, ProbeSpec, ResolvedProbe
    from quadprobe.session.machine import Session
    from quadprobe.session.schedule import Trial
    from quadprobe.stimuli.probes import ProbePoint

#: Keys of the shape categories, cup to cap.
KEYS = {str(k + 1): c for k, c in enumerate(CATEGORIES)}
PROMPT = "   ".join(f"{k} {c}" for k, c in KEYS.items())
INSTRUCTIONS = (
    "Each trial shows a surface with a blinking dot. Then the dot stays and you say what\n"
    "shape the surface has there:\n"
    "1 cup (hollow)   2 rut (a trough)   3 saddle   4 ridge   5 cap (a dome)\n"
    "Escape pauses. Press Space to begin."
)


def shape_truth(exp: Experiment, probe: ResolvedProbe) -> dict[str, Any]:
    """Return the shape columns of a probe: k1, k2, shape index, curvedness, category."""
    p = probe.point
    at = shape_at(exp.scenes[probe.spec.scene].surfaces[p.surface].quadric, p.point, p.normal)
    return {"k1_per_px": at.k1_per_px, "k2_per_px": at.k2_per_px, "shape_index": at.shape_index,
            "curvedness_per_px": at.curvedness_per_px, "true_category": at.category}  # fmt: skip


class ShapeColumns(Columns):
    """One trial of the shape_index task: the shape category chosen for the surface at the
    probe, and the engine's exact curvatures there (`quadprobe.stimuli.curvature`)."""

    k1_per_px: float = Field(
        description="the larger principal curvature, signed by the side "
        "the eye sees: positive bending away from the eye (1/px)"
    )
    k2_per_px: float = Field(description="the smaller principal curvature (1/px)")
    shape_index: float = Field(
        ge=-1.0,
        le=1.0,
        description="(2/pi) atan2(k1 + k2, k1 - k2): 1 cap, 0.5 ridge, 0 saddle, -0.5 rut, -1 cup",
    )
    curvedness_per_px: float = Field(ge=0.0, description="sqrt((k1^2 + k2^2) / 2) (1/px)")
    true_category: Category = Field(description="the category of the true shape index")
    response_category: Category = Field(description="the category the observer chose")
    correct: bool = Field(description="response_category is true_category")


#: The rows of a shape_index session (the timing group first in its schema's `required` list,
#: as before the groups).
SHAPE_INDEX = compose("shape_index", ColumnGroup("shape_index", ShapeColumns),
                      record_name="ShapeTrialRecord", doc=ShapeColumns.__doc__ or "",
                      schema_order=("timing", "stamp", "base", "probe", "shape_index"))  # fmt: skip


def confusion(main: pd.DataFrame) -> pd.DataFrame:
    """Return the confusion counts of main trials: rows true category, columns chosen."""
    import pandas as pd

    table = pd.crosstab(main["true_category"], main["response_category"])
    return table.reindex(index=list(CATEGORIES), columns=list(CATEGORIES), fill_value=0)


def cohen_kappa(table: pd.DataFrame) -> float:
    """Return Cohen's kappa of a square confusion table (NaN where chance agreement is 1)."""
    m = table.to_numpy(np.float64)
    n = m.sum()
    if n == 0:
        return math.nan
    po = np.trace(m) / n
    pe = float((m.sum(axis=1) @ m.sum(axis=0)) / n**2)
    return math.nan if pe >= 1.0 else float((po - pe) / (1.0 - pe))


def plot_confusion(table: pd.DataFrame, title: str, path: Path) -> None:
    """The confusion matrix, rows normalised (shade), counts written in each cell."""
    plt = pyplot()
    m = table.to_numpy(np.float64)
    rows = m.sum(axis=1, keepdims=True)
    p = np.divide(m, rows, out=np.zeros_like(m), where=rows > 0)
    fig, ax = plt.subplots(figsize=(5.2, 4.6))
    im = ax.imshow(p, cmap="Blues", vmin=0.0, vmax=1.0)
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            if rows[i, 0] > 0:
                ax.text(j, i, f"{int(m[i, j])}", ha="center", va="center",
                        color="white" if p[i, j] > 0.6 else "black", fontsize=10)  # fmt: skip
    ax.set_xticks(range(len(CATEGORIES)), CATEGORIES)
    ax.set_yticks(range(len(CATEGORIES)), CATEGORIES)
    ax.set_xlabel("chosen category")
    ax.set_ylabel("true category (engine)")
    ax.set_title(title)
    fig.colorbar(im, ax=ax, label="proportion of the row")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def analyze_shapes(
    trials: pd.DataFrame, out: Path, notes: list[str]
) -> tuple[list[Path], list[str]]:
    """Write the shape_index analysis; return the files and the console lines."""
    import pandas as pd

    files: list[Path] = []
    lines: list[str] = []
    main = trials[~trials["practice"]]
    trials.drop(columns=["source"]).to_csv(out / "trials.csv", index=False)
    files.append(out / "trials.csv")
    rows, long = [], []
    report = ["# quadprobe analysis: shape categories", ""]
    for participant, g in main.groupby("participant", sort=True):
        table = confusion(g)
        for t in CATEGORIES:
            for c in CATEGORIES:
                long.append({"participant": participant, "true_category": t,
                             "response_category": c, "count": int(table.loc[t, c])})  # fmt: skip
        row: dict[str, Any] = {"participant": participant, "n_trials": len(g),
                               "proportion_correct": float(g["correct"].mean()),
                               "cohen_kappa": cohen_kappa(table)}  # fmt: skip
        for c in CATEGORIES:
            n = int(table.loc[c].sum())
            row[f"hit_rate_{c}"] = float(table.loc[c, c] / n) if n else math.nan
        rows.append(row)
        path = out / f"confusion_{file_safe(str(participant))}.png"
        plot_confusion(table, f"{participant}: {len(g)} trials, "
                       f"{row['proportion_correct']:.0%} correct", path)  # fmt: skip
        files.append(path)
        lines.append(f"{participant}: {len(g)} trials, {row['proportion_correct']:.1%} correct, "
                     f"kappa {row['cohen_kappa']:.3f}")  # fmt: skip
        named = table.reset_index().rename(columns={"true_category": "true \\ chosen"})
        report += [f"## {participant}", "", f"![confusion]({path.name})", "",
                   *frame_table(named, ["true \\ chosen", *CATEGORIES]), ""]  # fmt: skip
    summary = pd.DataFrame(rows)
    summary.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    pd.DataFrame(long).to_csv(out / "confusion.csv", index=False)
    files += [out / "summary.csv", out / "confusion.csv"]
    report[2:2] = ["Main trials only. Rows: the engine's category of the true shape index at the "
                   "probe; columns: the observer's choice.", "",
                   *frame_table(summary, list(summary.columns)), ""]  # fmt: skip
    report += [f"- note: {n}" for n in notes]
    (out / "report.md").write_text("\n".join(report) + "\n", encoding="utf-8")
    files.append(out / "report.md")
    return files, lines


def blink_probe(session: Session, trial: Trial) -> tuple[FrameSpec, float]:
    """Show a trial's blank and its probe blinking on the stimulus; return the stimulus frame
    with the probe steady (for the response screen to build on) and the onset."""
    p = session.probes[trial.probe_id].point
    xy = (float(p.image_xy[0]), float(p.image_xy[1]))
    where = (float(p.point[0]), float(p.point[1]), float(p.point[2]))
    mark = FrameSpec(scene_id=trial.scene_id, probe_radius_px=session.exp.trial.probe.radius_px,
                     probe_id=trial.probe_id, probe_point=where, phase="stimulus")  # fmt: skip
    steady = replace(mark, probe_xy=xy)
    return steady, present(session, trial, [steady, mark])


class ShapeIndex(Task):
    """The shape category at a probe (module docstring)."""

    name = "shape_index"
    summary = "the shape category at the probe"
    instructions = INSTRUCTIONS
    keys = KEYS
    record_layout = SHAPE_INDEX
    demo_example = "shapes.yaml"
    demo_options = ("shape_noise",)
    demo_plots = "confusion matrices"

    web_runner: ClassVar[str | None] = "keyed"

    def web_trial(self, exp: Experiment, probes: dict[str, ResolvedProbe], trial: Trial,
                  seed: int) -> dict[str, Any]:  # fmt: skip
        """The dot, blinking, then steady on the response screen."""
        p = probes[trial.probe_id].point
        return {"marks": [[float(p.image_xy[0]), float(p.image_xy[1])]], "labels": [None],
                "blink": [[0], []]}  # fmt: skip

    def web_settings(self, exp: Experiment) -> dict[str, Any]:
        return {"prompt": PROMPT, "keys": list(KEYS)}

    def check_point(self, exp: Experiment, spec: ProbeSpec, point: ProbePoint) -> str | None:
        """A flat point has no shape index, so no category."""
        q = exp.scenes[spec.scene].surfaces[point.surface].quadric
        if math.isnan(shape_at(q, point.point, point.normal).shape_index):
            return ("the surface is flat there, so it has no shape category (design.task "
                    "shape_index): probe a curved surface")  # fmt: skip
        return None

    def analyze(
        self, trials: pd.DataFrame, out: Path, context: AnalysisContext
    ) -> tuple[list[Path], list[str]]:
        return analyze_shapes(trials, out, context.notes)

    def run_trial(self, session: Session, trial: Trial) -> RecordBase:
        probe = session.probes[trial.probe_id]
        p = probe.point
        dropped = session.dropped
        steady, onset = blink_probe(session, trial)
        answer, shown, response = respond(
            session, replace(steady, phase="response", prompt=PROMPT), KEYS
        )
        truth = shape_truth(session.exp, probe)
        return SHAPE_INDEX.row(
            **record_base(session, trial), **probe_cells(trial.probe_id, p),
            **truth, response_category=answer, correct=answer == truth["true_category"],
            **timing_cells(shown, onset, response, session.dropped - dropped),
        )  # fmt: skip

    def truth_differs(
        self, record: Any, probes: dict[str, ResolvedProbe], exp: Experiment | None
    ) -> str | None:
        if exp is None:
            return None
        r = probes[record.probe_id]
        p = r.point
        now = {**probe_cells(record.probe_id, p), **shape_truth(exp, r)}  # fmt: skip
        now["correct"] = record.response_category == now["true_category"]
        return cells_differ(record, now)


TASK = ShapeIndex()
