"""depth_pairs: of two points of a surface, A and B, the observer says which is closer.

A still, monocular scene: a blank screen, then the stimulus with the two dots blinking in turn
(A first) for `trial.probe.duration_s`, then the response screen (both dots steady, labelled,
the question at the bottom) until a key: 1 or A, 2 or B. The trials are the ordered pairs of
each scene's probes (`quadprobe.session.schedule.pair_refs`, sampled with `design.pairs`).
Depth is the eye-frame z; a pair closer than `TIE_PX` has no true answer.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from quadprobe.config.domain import pair_count
from quadprobe.config.fields import Count, StrictModel
from quadprobe.config.limits import MAX_TRIALS
from quadprobe.ids import ROW_ID
from quadprobe.markdown import file_safe
from quadprobe.reports import frame_table, pyplot
from quadprobe.session.machine import FrameSpec
from quadprobe.session.records import ColumnGroup, Columns, RecordBase, compose
from quadprobe.session.schedule import ProbeRef, pair_refs
from quadprobe.session.task import (
    AnalysisContext,
    Section,
    Task,
    cells_differ,
    present,
    record_base,
    respond,
    timing_cells,
)

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    import pandas as pd

    from quadprobe.config.domain import Experiment, ProbeSpec, ResolvedProbe
    from quadprobe.config.locations import Loc
    from quadprobe.session.machine import Session
    from quadprobe.session.schedule import Trial
    from quadprobe.stimuli.scene import Scene

#: Keys of the answer: the closer point.
KEYS = {"1": "a", "a": "a", "2": "b", "b": "b"}
PROMPT = "Which point is closer to you?   1 or A: A     2 or B: B"
INSTRUCTIONS = (
    "Each trial shows a surface with two dots, A and B, blinking in turn. Then both stay\n"
    "and you say which of the two points of the surface is closer to you:\n"
    "1 or A for A, 2 or B for B. Answer even when you are unsure.\n"
    "Escape pauses. Press Space to begin."
)
FloatArray = NDArray[np.float64]

#: Depths closer than this (px) give a pair no true answer.
TIE_PX = 1e-9


class PairsModel(StrictModel):
    """Which pairs of a scene's probes a depth_pairs session shows, each in both orders."""

    sample: Annotated[Count, Field(ge=1, le=MAX_TRIALS)] | None = Field(
        default=None, description="pairs drawn per scene, the same for every participant (from "
        "the experiment's seed); default: every pair of the scene's probes",
    )  # fmt: skip


def pair_truth(a: ResolvedProbe, b: ResolvedProbe) -> dict[str, Any]:
    """Return the truth columns of a depth pair (A, B): points, depth difference, closer."""
    pa, pb = a.point.point, b.point.point
    diff = float(pb[2]) - float(pa[2])
    closer = None if abs(diff) <= TIE_PX else ("a" if diff > 0 else "b")
    return {
        "a_x_px": float(a.point.image_xy[0]), "a_y_px": float(a.point.image_xy[1]),
        "b_x_px": float(b.point.image_xy[0]), "b_y_px": float(b.point.image_xy[1]),
        "a_point_x_px": float(pa[0]), "a_point_y_px": float(pa[1]), "a_point_z_px": float(pa[2]),
        "b_point_x_px": float(pb[0]), "b_point_y_px": float(pb[1]), "b_point_z_px": float(pb[2]),
        "depth_difference_px": diff, "true_closer": closer,
    }  # fmt: skip


class DepthPairColumns(Columns):
    """One trial of the depth_pairs task: which of two points of a scene looked closer.

    Depth is the point's z in the eye frame (px, along the optical axis from the eye's plane);
    the closer point is the one of smaller depth."""

    probe_a_id: str = Field(pattern=ROW_ID, description="the point labelled A (blinks first)")
    probe_b_id: str = Field(pattern=ROW_ID, description="the point labelled B")
    a_x_px: float = Field(description="image x of A; the screen's left edge is 0")
    a_y_px: float = Field(description="image y of A; the screen's top edge is 0")
    b_x_px: float
    b_y_px: float
    a_point_x_px: float = Field(description="A's surface point, eye frame (px)")
    a_point_y_px: float
    a_point_z_px: float = Field(description="A's depth (px)")
    b_point_x_px: float
    b_point_y_px: float
    b_point_z_px: float = Field(description="B's depth (px)")
    depth_difference_px: float = Field(
        description="B's depth minus A's: positive where A is closer"
    )
    true_closer: Literal["a", "b"] | None = Field(
        description="the closer point; empty where both are at one depth (to 1e-9 px)"
    )
    response_closer: Literal["a", "b"] = Field(description="the point the observer chose")
    correct: bool | None = Field(
        description="response_closer is true_closer (empty: no true answer)"
    )


#: The rows of a depth_pairs session: no probe group (two points, each its own columns).
DEPTH_PAIRS = compose("depth_pairs", ColumnGroup("depth_pairs", DepthPairColumns), probe=False,
                      record_name="DepthPairTrialRecord", doc=DepthPairColumns.__doc__ or "",
                      schema_order=("timing", "stamp", "base", "depth_pairs"))  # fmt: skip


#: The L2 penalty of the Bradley-Terry fit (in units of the log-strength squared): enough to
#: keep a perfectly separated observer's scale finite, small against the data of any real pair.
BT_ALPHA = 0.01


def circular_triads(wins: FloatArray) -> int:
    """Return the number of circular triads (i > j > k > i) of the strict majorities in a
    matrix of win counts (wins[i, j]: times i beat j)."""
    w = (wins > wins.T).astype(np.int64)
    return int(np.trace(w @ w @ w)) // 3  # each triad is counted once from each corner


def thurstone_scale(wins: FloatArray) -> FloatArray:
    """Return Thurstone's case V scale (mean 0) by least squares on the compared pairs."""
    from scipy.stats import norm

    n = wins.shape[0]
    rows, rhs = [], []
    for i in range(n):
        for j in range(i + 1, n):
            total = wins[i, j] + wins[j, i]
            if total == 0:
                continue
            p = min(max(wins[i, j] / total, 1.0 / (2 * total)), 1.0 - 1.0 / (2 * total))
            r = np.zeros(n)
            r[i], r[j] = 1.0, -1.0
            rows.append(r)
            rhs.append(float(norm.ppf(p)))
    rows.append(np.ones(n))  # mean 0
    rhs.append(0.0)
    s, *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    out: FloatArray = s
    return out


def bradley_terry(wins: FloatArray) -> FloatArray:
    """Return the Bradley-Terry log-strengths (mean 0) of a win matrix (`choix`)."""
    import choix

    data = [(i, j) for i in range(wins.shape[0]) for j in range(wins.shape[0])
            for _ in range(int(wins[i, j]))]  # fmt: skip
    s = np.asarray(choix.ilsr_pairwise(wins.shape[0], data, alpha=BT_ALPHA), dtype=np.float64)
    out: FloatArray = s - s.mean()
    return out


def _kendall(a: FloatArray, b: FloatArray) -> float:
    from scipy.stats import kendalltau

    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3:
        return math.nan
    return float(kendalltau(a[ok], b[ok]).statistic)


def pair_scales(g: pd.DataFrame) -> tuple[pd.DataFrame, FloatArray]:
    """Return each point of one participant's scene (id, image xy, true depth, wins, scales),
    and the win matrix, from its main trials."""
    import pandas as pd

    a = g[["probe_a_id", "a_x_px", "a_y_px", "a_point_z_px"]].set_axis(
        ["id", "x", "y", "z"], axis=1
    )
    b = g[["probe_b_id", "b_x_px", "b_y_px", "b_point_z_px"]].set_axis(
        ["id", "x", "y", "z"], axis=1
    )
    points = pd.concat([a, b]).drop_duplicates("id").sort_values("id").reset_index(drop=True)
    index = {pid: k for k, pid in enumerate(points["id"])}
    wins = np.zeros((len(points), len(points)))
    for ra, rb, choice in zip(g["probe_a_id"], g["probe_b_id"], g["response_closer"], strict=True):
        i, j = index[ra], index[rb]
        if choice == "a":
            wins[i, j] += 1
        else:
            wins[j, i] += 1
    points["wins"] = wins.sum(axis=1)
    points["bt_scale"] = bradley_terry(wins)
    points["thurstone_scale"] = thurstone_scale(wins)
    return points, wins


def plot_depth(points: pd.DataFrame, title: str, path: Path) -> None:
    """The choices' scales against true depth, and the gauge depth where there is one."""
    plt = pyplot()
    gauge = "gauge_depth_px" in points and points["gauge_depth_px"].notna().any()
    fig, axes = plt.subplots(1, 2 if gauge else 1, figsize=(10 if gauge else 5.2, 4.4),
                             squeeze=False)  # fmt: skip
    ax = axes[0, 0]
    ax.scatter(points["z"], points["bt_scale"], s=22, label="Bradley-Terry")
    ax.scatter(points["z"], points["thurstone_scale"], s=16, marker="x", label="Thurstone V")
    ax.set_xlabel("true depth z (px)")
    ax.set_ylabel("closeness scale from the choices")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    if gauge:
        ax = axes[0, 1]
        ax.scatter(points["z"], points["gauge_depth_px"], s=22, color="tab:green")
        ax.set_xlabel("true depth z (px)")
        ax.set_ylabel("gauge reconstruction, affine-corrected (px)")
        ax.set_title("the same points from the gauge settings", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def analyze_depth_pairs(
    trials: pd.DataFrame, out: Path, context: AnalysisContext
) -> tuple[list[Path], list[str]]:
    """Write the depth_pairs analysis; return the files and the console lines (gauge sessions
    given beside it are compared through `context.gauge_depths`)."""
    import pandas as pd

    notes = context.notes
    files: list[Path] = []
    lines: list[str] = []
    trials.drop(columns=["source"]).to_csv(out / "trials.csv", index=False)
    files.append(out / "trials.csv")
    main = trials[~trials["practice"]]
    rows, scales = [], []
    report = ["# quadprobe analysis: depth pairs", ""]
    for (participant, scene_id), g in main.groupby(["participant", "scene_id"], sort=True):
        points, wins = pair_scales(g)
        closeness = -points["z"].to_numpy(np.float64)
        bt = points["bt_scale"].to_numpy(np.float64)
        th = points["thurstone_scale"].to_numpy(np.float64)
        true_order = list(points["id"].iloc[np.argsort(closeness, kind="stable")])
        order = list(points["id"].iloc[np.argsort(bt, kind="stable")])
        row: dict[str, Any] = {
            "participant": participant, "scene_id": scene_id, "n_points": len(points),
            "n_trials": len(g), "proportion_correct": float(g["correct"].dropna().mean()),
            "kendall_tau_true": _kendall(bt, closeness), "order_exact": order == true_order,
            "intransitive_triads": circular_triads(wins),
            "thurstone_r_true": float(np.corrcoef(th, points["z"])[0, 1]) if len(points) > 2
            else math.nan,
            "kendall_tau_gauge": math.nan, "gauge_kendall_tau_true": math.nan,
        }  # fmt: skip
        gz = context.gauge_depths(str(participant), str(scene_id), str(g["source"].iloc[0]),
                                  str(g["config_sha256"].iloc[0]),
                                  points[["x", "y"]].to_numpy(np.float64))  # fmt: skip
        if gz is not None:
            points["gauge_depth_px"] = gz
            row["kendall_tau_gauge"] = _kendall(bt, -gz)
            row["gauge_kendall_tau_true"] = _kendall(-gz, closeness)
        rows.append(row)
        points.insert(0, "scene_id", scene_id)
        points.insert(0, "participant", participant)
        scales.append(points)
        path = out / f"depth_{file_safe(str(participant))}_{file_safe(str(scene_id))}.png"
        plot_depth(points, f"{participant}, {scene_id}: tau {row['kendall_tau_true']:.3f}, "
                   f"{row['intransitive_triads']} circular triads", path)  # fmt: skip
        files.append(path)
        lines.append(
            f"{participant}, {scene_id}: {len(points)} points, {len(g)} choices, "
            f"{row['proportion_correct']:.1%} correct, Kendall tau {row['kendall_tau_true']:.3f}"
            f" with the true depth (order {'exact' if row['order_exact'] else 'not exact'}), "
            f"{row['intransitive_triads']} circular triads"
            + (f"; tau with the gauge {row['kendall_tau_gauge']:.3f}"
               if not math.isnan(row["kendall_tau_gauge"]) else "")
        )  # fmt: skip
        report += [f"## {participant}, {scene_id}", "", f"![depth]({path.name})", ""]
    summary = pd.DataFrame(rows)
    summary.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    pd.concat(scales).to_csv(out / "depth_scales.csv", index=False, float_format="%.6g")
    files += [out / "summary.csv", out / "depth_scales.csv"]
    intro = (
        "Main trials only. Depth is the eye-frame z; closeness is -z. The scales are the "
        "Bradley-Terry log-strengths and Thurstone case V values of being chosen as closer."
    )
    report[2:2] = [intro, "", *frame_table(summary, list(summary.columns)), ""]
    report += [f"- note: {n}" for n in notes]
    (out / "report.md").write_text("\n".join(report) + "\n", encoding="utf-8")
    files.append(out / "report.md")
    return files, lines


class DepthPairs(Task):
    """Which of two points is closer (module docstring)."""

    name = "depth_pairs"
    instructions = INSTRUCTIONS
    keys = KEYS
    record_layout = DEPTH_PAIRS
    demo_example = "depth_pairs.yaml"
    demo_options = ("depth_noise_px",)
    demo_plots = "scales of closeness against the true and the gauge depth"
    demo_compared_with = "grid.yaml"  # the same egg set with the gauge
    unit_columns = "(block, practice, scene, probe A, probe B)"
    summary = "which of two points is closer"
    section = Section("pairs", PairsModel, "depth_pairs only: the pairs shown (default: all pairs)")
    web_runner = "keyed"

    def web_trial(self, exp: Experiment, probes: dict[str, ResolvedProbe], trial: Trial,
                  seed: int) -> dict[str, Any]:  # fmt: skip
        """A and B, labelled, blinking in turn (A first); both steady on the response screen."""
        assert trial.second_probe_id is not None
        a, b = probes[trial.probe_id].point, probes[trial.second_probe_id].point
        return {"second_probe_id": trial.second_probe_id,
                "marks": [[float(a.image_xy[0]), float(a.image_xy[1])],
                          [float(b.image_xy[0]), float(b.image_xy[1])]],
                "labels": ["A", "B"], "blink": [[0], [1]]}  # fmt: skip

    def web_settings(self, exp: Experiment) -> dict[str, Any]:
        return {"prompt": PROMPT, "keys": list(KEYS)}

    def check(
        self, model: Any, scenes: dict[str, Scene], specs: Sequence[ProbeSpec],
        add: Callable[[Loc, str], None],
    ) -> None:  # fmt: skip
        """A scene with fewer than two probes has no pair."""
        for sid, n in Counter(s.scene for s in specs).items():
            if n < 2:
                add(("design", "task"), f"depth_pairs compares two points of one scene; scene "
                                        f"{sid!r} has {n} probe")  # fmt: skip

    def task_spec(self, model: Any, scenes: dict[str, Scene]) -> tuple[Any, dict[str, Scene]]:
        """The pairs drawn per scene (None: every pair)."""
        return self.section_of(model).sample, scenes

    def units(self, model: Any, specs: Sequence[ProbeSpec]) -> tuple[int, str]:
        sample = self.section_of(model).sample
        counts = Counter(s.scene for s in specs)
        return sum(2 * pair_count(n, sample) for n in counts.values()), "ordered pairs"

    compared_with_gauge = True

    def analyze(
        self, trials: pd.DataFrame, out: Path, context: AnalysisContext
    ) -> tuple[list[Path], list[str]]:
        return analyze_depth_pairs(trials, out, context)

    def refs(self, exp: Experiment, refs: list[ProbeRef]) -> list[ProbeRef]:
        """The ordered pairs of each scene's probes (sampled as `design.pairs` says)."""
        return pair_refs(refs, sample=exp.design.task_spec, seed=exp.seed)

    def unit(self, record: Any) -> tuple[object, ...]:
        return (record.block, record.practice, record.scene_id, record.probe_a_id,
                record.probe_b_id)  # fmt: skip

    def planned(self, trial: Trial) -> tuple[object, ...]:
        return (trial.block, trial.practice, trial.scene_id, trial.probe_id,
                trial.second_probe_id)  # fmt: skip

    def where(self, record: Any) -> str:
        return f"pair ({record.probe_a_id!r}, {record.probe_b_id!r})"

    def run_trial(self, session: Session, trial: Trial) -> RecordBase:
        cfg = session.exp.trial
        assert trial.second_probe_id is not None
        a, b = session.probes[trial.probe_id], session.probes[trial.second_probe_id]
        xa = (float(a.point.image_xy[0]), float(a.point.image_xy[1]))
        xb = (float(b.point.image_xy[0]), float(b.point.image_xy[1]))
        labels = (("A", *xa), ("B", *xb))
        mark = FrameSpec(scene_id=trial.scene_id, probe_radius_px=cfg.probe.radius_px,
                         probe_id=trial.probe_id, second_probe_id=trial.second_probe_id,
                         labels=labels, phase="stimulus")  # fmt: skip
        dropped = session.dropped
        onset = present(session, trial, [replace(mark, probe_xy=xy) for xy in (xa, xb)])
        answer, shown, response = respond(
            session,
            replace(mark, probe_xy=xa, extra_probes=(xb,), phase="response", prompt=PROMPT),
            KEYS,
        )
        truth = pair_truth(a, b)
        closer = truth["true_closer"]
        return DEPTH_PAIRS.row(
            **record_base(session, trial), probe_a_id=trial.probe_id,
            probe_b_id=trial.second_probe_id, **truth, response_closer=answer,
            correct=None if closer is None else answer == closer,
            **timing_cells(shown, onset, response, session.dropped - dropped),
        )  # fmt: skip

    def truth_differs(
        self, record: Any, probes: dict[str, ResolvedProbe], exp: Experiment | None
    ) -> str | None:
        if exp is None:
            return None
        now = pair_truth(probes[record.probe_a_id], probes[record.probe_b_id])
        truth = now["true_closer"]
        now["correct"] = None if truth is None else record.response_closer == truth
        return cells_differ(record, now)


TASK = DepthPairs()
