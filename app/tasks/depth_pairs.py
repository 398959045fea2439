"""depth_pairs: of two points of a surface, A and B, the observer says which is closer.

A still, monocular scene: a blank screen, then the stimulus with the two dots blinking in turn
(A first) for `trial.probe.duration_s`, then the response screen (both dots steady, labelled,
the question at the bottom) until a key: 1 or A, 2 or B. The trials are the ordered pairs of
each scene's probes (`quadprobe.session.schedule.pair_refs`, sampled with `design.pairs`).
Depth is the eye-frame z; a pair closer than `TIE_PX` has no true answer.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import Field

from quadprobe.config.domain import pair_count
from quadprobe.config.fields import Count, StrictModel
from quadprobe.config.limits import MAX_TRIALS
from quadprobe.ids import ROW_ID
from quadprobe.session.machine import FrameSpec
from quadprobe.session.records import ColumnGroup, Columns, RecordBase, compose
from quadprobe.session.schedule import ProbeRef, pair_refs
from quadprobe.session.task import (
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
DepthPairTrialRecord = DEPTH_PAIRS.record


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
