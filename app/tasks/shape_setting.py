"""shape_setting: the observer sets the shape index at the dot on a scale from cup to cap.

A still, monocular scene: a blank screen, then the stimulus with the dot blinking for
`trial.probe.duration_s`, then the response screen: the dot steady and, across the lower part
of the screen, a scale of the shape index from -1 (cup) through -0.5 (rut), 0 (saddle) and 0.5
(ridge) to 1 (cap), each category named at its tick, with a marker at the setting. The marker
starts at a random value (drawn from the session's seed and the trial index, and recorded);
Left and Right move it by 0.05 (with Shift by 0.01), a drag of the mouse moves it with the
pointer, Space or Enter confirms. The response time counts from the scale's first frame.

The row holds the engine's principal curvatures at the point, its exact shape index and
curvedness and their category (`quadprobe.stimuli.curvature`), the setting, its category and
its error (setting minus truth). The analysis gives, per participant, the error's mean, RMS and
mean absolute value, the Pearson and Spearman correlations of setting with truth and the
regression of one on the other, with a plot of settings against the truth.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from quadprobe.markdown import file_safe
from quadprobe.reports import frame_table, pyplot
from quadprobe.session.machine import Drag, Event, FrameSpec, Key, ObserverQuitError
from quadprobe.session.records import Category, ColumnGroup, Columns, RecordBase, compose
from quadprobe.session.schedule import session_seed
from quadprobe.session.task import (
    AnalysisContext,
    cells_differ,
    probe_cells,
    record_base,
    timing_cells,
)
from quadprobe.stimuli.curvature import CATEGORIES, category_of
from quadprobe.tasks.shape_index import ShapeIndex, blink_probe, shape_truth

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    import pandas as pd

    from quadprobe.config.domain import Experiment, ResolvedProbe
    from quadprobe.session.machine import Session
    from quadprobe.session.schedule import Trial

INSTRUCTIONS = (
    "Each trial shows a surface with a blinking dot. Then a scale appears, from cup (hollow)\n"
    "through rut (a trough), saddle and ridge to cap (a dome). Move its marker to the shape\n"
    "the surface has at the dot: Left and Right move it (with Shift, finer steps), or drag it\n"
    "with the mouse. Space or Enter confirms. Escape pauses. Press Space to begin."
)
PROMPT = "Left/Right (Shift: finer) or drag the mouse to set; Space or Enter to confirm"
#: How far a key moves the marker (shape index units): plain, and with Shift.
STEP, FINE_STEP = 0.05, 0.01
#: No key gives an answer by itself: the scale takes Left, Right, Space and Enter (`set_on_scale`).
NO_ANSWER_KEYS: dict[str, Any] = {}
#: The scale's ticks: every quarter, the categories' centres named.
TICKS = tuple(k / 4.0 - 1.0 for k in range(9))
#: Where the marker starts is drawn from the session's seed, the trial index and this tag.
_START_TAG = 0x5E77


class Scale:
    """The scale on a screen of this size: its ends, its row, and the value at a point."""

    def __init__(self, width_px: int, height_px: int) -> None:
        self.left = 0.2 * width_px
        self.right = 0.8 * width_px
        self.y = 0.84 * height_px
        self.tick_px = max(6.0, height_px / 90.0)

    def x_of(self, value: float) -> float:
        return self.left + (value + 1.0) / 2.0 * (self.right - self.left)

    def value_at(self, x: float) -> float:
        return (x - self.left) / (self.right - self.left) * 2.0 - 1.0

    def per_px(self) -> float:
        """Shape index units per pixel of the scale (a drag of the mouse)."""
        return 2.0 / (self.right - self.left)

    def track(self) -> NDArray[np.float64]:
        """The scale as one closed line: along its row, up at each tick and back, then home."""
        pts = []
        for v in TICKS:
            x = self.x_of(v)
            pts += [(x, self.y), (x, self.y - self.tick_px), (x, self.y)]
        return np.asarray([*pts, (self.right, self.y + 1.0), (self.left, self.y + 1.0)])

    def marker(self, value: float) -> NDArray[np.float64]:
        """The marker at a value: a bar across the scale, as (x0, y0), (x1, y1)."""
        x = self.x_of(value)
        return np.asarray([(x, self.y - 2.5 * self.tick_px), (x, self.y + 2.5 * self.tick_px)])

    def labels(self) -> tuple[tuple[str, float, float], ...]:
        """Each category's name beside its tick (its centre: -1, -0.5, 0, 0.5, 1)."""
        return tuple((c, self.x_of(v), self.y) for c, v in zip(CATEGORIES, TICKS[::2],
                                                                strict=True))  # fmt: skip


def start_value(seed: int, trial_index: int) -> float:
    """Return where a trial's marker starts: uniform on [-1, 1], rounded to the fine step."""
    rng = np.random.default_rng([seed, trial_index, _START_TAG])
    return round(float(rng.uniform(-1.0, 1.0)) / FINE_STEP) * FINE_STEP


def _clip(v: float) -> float:
    return min(1.0, max(-1.0, v))


def set_on_scale(
    session: Session, frame: FrameSpec, scale: Scale, value: float
) -> tuple[float, float, float]:
    """Show the scale until the setting is confirmed; return it, the scale's first frame and
    the confirming key's time."""
    shown: float | None = None
    while True:
        t = session.flip(replace(frame, gauge_circle=scale.track(),
                                 gauge_stick=scale.marker(value),
                                 prompt=f"shape index {value:+.2f}    {PROMPT}"))  # fmt: skip
        shown = t if shown is None else shown
        batch = session.events()
        for i, ev in enumerate(batch):
            if isinstance(ev, Drag):
                value = _clip(value + ev.dx * scale.per_px())
            elif ev.name in ("left", "right"):
                step = FINE_STEP if ev.shift else STEP
                value = _clip(round((value + (step if ev.name == "right" else -step)) / FINE_STEP)
                              * FINE_STEP)  # fmt: skip
            elif ev.name in ("space", "enter"):
                session.hand_on(batch[i + 1 :])
                return value, shown, ev.time if ev.time is not None else t
            elif ev.name == "escape":
                session.pause(batch[i + 1 :])
                break  # the rest went to the pause; what it left comes next frame
            elif ev.name == "close":
                raise ObserverQuitError(interrupted=True)


class ShapeSettingColumns(Columns):
    """One trial of the shape_setting task: the shape index set on a scale for the surface at
    the probe, against the engine's exact curvatures there (`quadprobe.stimuli.curvature`)."""

    k1_per_px: float = Field(
        description="the larger principal curvature, signed by the side "
        "the eye sees: positive bending away from the eye (1/px)"
    )
    k2_per_px: float = Field(description="the smaller principal curvature (1/px)")
    shape_index: float = Field(
        ge=-1.0, le=1.0,
        description="(2/pi) atan2(k1 + k2, k1 - k2): 1 cap, 0.5 ridge, 0 saddle, -0.5 rut, -1 cup",
    )  # fmt: skip
    curvedness_per_px: float = Field(ge=0.0, description="sqrt((k1^2 + k2^2) / 2) (1/px)")
    true_category: Category = Field(description="the category of the true shape index")
    initial_shape_index: float = Field(
        ge=-1.0, le=1.0, description="where the marker started (from the seed and trial index)"
    )
    response_shape_index: float = Field(ge=-1.0, le=1.0, description="the setting confirmed")
    response_category: Category = Field(description="the category of the setting")
    shape_index_error: float = Field(
        ge=-2.0, le=2.0, description="response_shape_index minus shape_index"
    )


#: The rows of a shape_setting session.
SHAPE_SETTING = compose("shape_setting", ColumnGroup("shape_setting", ShapeSettingColumns),
                        record_name="ShapeSettingTrialRecord",
                        doc=ShapeSettingColumns.__doc__ or "")  # fmt: skip


class ScaleObserver:
    """A simulated observer for the scale: it perceives the true shape index with Gaussian
    noise of sd `shape_noise` (clipped to [-1, 1]; with probability `lapse` a uniform guess),
    drags the marker there on the scale's first frame, and confirms on the next. Its noise comes
    from the seed and the trial index alone, so a resumed simulation answers as one that ran on.
    """

    def __init__(self, truths: dict[str, float], *, shape_noise: float = 0.0,
                 lapse: float = 0.0, seed: int = 0) -> None:  # fmt: skip
        if not (math.isfinite(shape_noise) and shape_noise >= 0):
            raise ValueError("the shape noise must be a number of at least 0")
        if not (math.isfinite(lapse) and 0.0 <= lapse <= 1.0):
            raise ValueError("the lapse rate must be within [0, 1]")
        self.truths, self.noise, self.lapse, self.seed = truths, shape_noise, lapse, seed
        self._moved: FrameSpec | None = None

    def target(self, probe_id: str, trial_index: int) -> float:
        rng = np.random.default_rng([self.seed, trial_index])
        if self.lapse > 0 and rng.uniform() < self.lapse:
            return float(rng.uniform(-1.0, 1.0))
        noise = float(rng.normal(0.0, self.noise)) if self.noise > 0 else 0.0
        return _clip(self.truths[probe_id] + noise)

    def __call__(self, frame: FrameSpec) -> list[Event]:
        if frame.phase == "text":
            return [Key("space")]
        if frame.phase != "response" or frame.probe_id is None or frame.gauge_stick is None:
            self._moved = None
            return []
        if self._moved is None:  # the scale's first frame: the marker where it starts
            assert frame.trial_index is not None
            x = float(frame.gauge_stick[0][0])
            goal = self.target(frame.probe_id, frame.trial_index)
            self._moved = frame
            return [Drag(self._x_of(frame, goal) - x, 0.0)]
        self._moved = None
        return [Key("enter")]

    @staticmethod
    def _x_of(frame: FrameSpec, value: float) -> float:
        """The scale's x of a value, from the track drawn (its first and last ticks)."""
        track = frame.gauge_circle
        assert track is not None
        left, right = float(track[0][0]), float(track[3 * (len(TICKS) - 1)][0])
        return left + (value + 1.0) / 2.0 * (right - left)


def analyze_settings(
    trials: pd.DataFrame, out: Path, notes: list[str]
) -> tuple[list[Path], list[str]]:
    """Write the shape_setting analysis; return the files and the console lines."""
    import pandas as pd
    from scipy.stats import linregress, pearsonr, spearmanr

    files: list[Path] = []
    lines: list[str] = []
    trials.drop(columns=["source"]).to_csv(out / "trials.csv", index=False)
    files.append(out / "trials.csv")
    main = trials[~trials["practice"]]
    rows = []
    report = ["# quadprobe analysis: shape index settings", ""]
    for participant, g in main.groupby("participant", sort=True):
        err = g["shape_index_error"].to_numpy(np.float64)
        true = g["shape_index"].to_numpy(np.float64)
        set_ = g["response_shape_index"].to_numpy(np.float64)
        varied = len(g) > 2 and np.ptp(true) > 0 and np.ptp(set_) > 0
        fit = linregress(true, set_) if varied else None
        row = {
            "participant": participant, "n_trials": len(g),
            "mean_error": float(err.mean()), "rms_error": float(np.sqrt(np.mean(err**2))),
            "mean_abs_error": float(np.abs(err).mean()),
            "pearson_r": float(pearsonr(true, set_).statistic) if varied else math.nan,
            "spearman_rho": float(spearmanr(true, set_).statistic) if varied else math.nan,
            "slope": float(fit.slope) if fit else math.nan,
            "intercept": float(fit.intercept) if fit else math.nan,
            "category_agreement": float((g["response_category"] == g["true_category"]).mean()),
        }  # fmt: skip
        if not varied:
            notes.append(f"{participant}: the settings or the true shape indices do not vary: "
                         "no correlation or regression")  # fmt: skip
        rows.append(row)
        path = out / f"settings_{file_safe(str(participant))}.png"
        plot_settings(g, row, f"{participant}: {len(g)} trials", path)
        files.append(path)
        lines.append(f"{participant}: {len(g)} trials, RMS error {row['rms_error']:.3f}, "
                     f"mean error {row['mean_error']:+.3f}, "
                     f"Pearson r {row['pearson_r']:.3f}")  # fmt: skip
        report += [f"## {participant}", "", f"![settings]({path.name})", ""]
    summary = pd.DataFrame(rows)
    summary.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    files.append(out / "summary.csv")
    intro = ("Main trials only. The error is the setting minus the engine's shape index at the "
             "probe; the regression is of the setting on the truth.")  # fmt: skip
    report[2:2] = [intro, "", *frame_table(summary, list(summary.columns)), ""]
    report += [f"- note: {n}" for n in notes]
    (out / "report.md").write_text("\n".join(report) + "\n", encoding="utf-8")
    files.append(out / "report.md")
    return files, lines


def plot_settings(g: pd.DataFrame, row: dict[str, Any], title: str, path: Path) -> None:
    """The settings against the true shape index: the identity, the fitted line, and the
    categories' bands (each an eighth of the scale either side of its centre)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.4, 5.0))
    for k, c in enumerate(CATEGORIES):
        lo, hi = max(-1.0, k / 2.0 - 1.25), min(1.0, k / 2.0 - 0.75)
        ax.axhspan(lo, hi, color="0.92" if k % 2 else "0.97", zorder=0)
        ax.text(1.07, k / 2.0 - 1.0, c, va="center", fontsize=8)
    ax.plot([-1, 1], [-1, 1], color="grey", lw=0.8, label="identity")
    ax.scatter(g["shape_index"], g["response_shape_index"], s=16, label="settings")
    if not math.isnan(row["slope"]):
        x = np.linspace(-1.0, 1.0, 3)
        ax.plot(x, row["intercept"] + row["slope"] * x, color="black",
                label=f"fit: slope {row['slope']:.2f}, r {row['pearson_r']:.2f}")  # fmt: skip
    ax.set_xlim(-1.05, 1.05)
    ax.set_ylim(-1.05, 1.05)
    ax.set_xlabel("true shape index (engine)")
    ax.set_ylabel("setting")
    ax.set_title(f"{title}, RMS error {row['rms_error']:.3f}", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


class ShapeSetting(ShapeIndex):
    """The shape index set on a scale (module docstring); its probes and their checks are
    shape_index's."""

    name = "shape_setting"
    summary = "set the shape index at the probe on a scale from cup to cap"
    instructions = INSTRUCTIONS
    keys = NO_ANSWER_KEYS
    record_layout = SHAPE_SETTING
    demo_example = "shape_setting.yaml"
    demo_options = ("shape_noise",)
    demo_plots = "settings against the true shape index"
    observer_options = ("shape_noise", "lapse")
    web_runner = None  # not shape_index's: its answer is a setting on a scale
    web_refusal = "the page does not draw its scale of the shape index (a lab session does)"

    def simulated_source(
        self, exp: Experiment, probes: Sequence[ResolvedProbe], options: dict[str, float],
        seed: int,
    ) -> Callable[[FrameSpec], list[Event]]:  # fmt: skip
        truths = {r.spec.id: float(shape_truth(exp, r)["shape_index"]) for r in probes}
        return ScaleObserver(truths, **options, seed=seed)

    def completed_summary(self, outcome: Any) -> str:
        return ""

    def analyze(
        self, trials: pd.DataFrame, out: Path, context: AnalysisContext
    ) -> tuple[list[Path], list[str]]:
        return analyze_settings(trials, out, context.notes)

    def run_trial(self, session: Session, trial: Trial) -> RecordBase:
        probe = session.probes[trial.probe_id]
        p = probe.point
        dropped = session.dropped
        steady, onset = blink_probe(session, trial)
        scale = Scale(session.exp.camera.width, session.exp.camera.height)
        start = start_value(session.seed, trial.index)
        frame = replace(steady, phase="response", labels=scale.labels(),
                        trial_index=trial.index)  # fmt: skip
        value, shown, response = set_on_scale(session, frame, scale, start)
        truth = shape_truth(session.exp, probe)
        return SHAPE_SETTING.row(
            **record_base(session, trial), **probe_cells(trial.probe_id, p),
            **truth, initial_shape_index=start, response_shape_index=value,
            response_category=category_of(value), shape_index_error=value - truth["shape_index"],
            **timing_cells(shown, onset, response, session.dropped - dropped),
        )  # fmt: skip

    def truth_differs(
        self, record: Any, probes: dict[str, ResolvedProbe], exp: Experiment | None
    ) -> str | None:
        if exp is None:
            return None
        r = probes[record.probe_id]
        p = r.point
        now = {**probe_cells(record.probe_id, p), **shape_truth(exp, r),
               "initial_shape_index": start_value(
                   session_seed(exp.seed, record.participant, record.session),
                   record.trial_index),
               "response_category": category_of(record.response_shape_index)}  # fmt: skip
        now["shape_index_error"] = record.response_shape_index - now["shape_index"]
        return cells_differ(record, now)


TASK = ShapeSetting()
