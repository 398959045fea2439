"""The tasks other than the gauge figure: one trial of each, what its row records, and how a
resume checks a row against the engine.

Both show a still, monocular scene. A trial is a blank screen, then the stimulus with its
marks blinking for `trial.probe.duration_s`, then a response screen (the marks steady, the
question at the bottom) until the observer presses a response key; the response time counts
from that screen's first frame. Escape pauses; the window's closing ends the session as
interrupted.

* ``shape_index``: one probe; "what shape is the surface at the dot?", keys 1 cup, 2 rut,
  3 saddle, 4 ridge, 5 cap. The row holds the engine's principal curvatures at the point,
  its shape index and curvedness and their category (`quadprobe.stimuli.curvature`).
* ``depth_pairs``: two probes of one scene labelled A and B, blinking in turn (A first);
  "which point is closer to you?", keys 1 or A, 2 or B. Depth is the eye-frame z.
"""

from __future__ import annotations

import math
from dataclasses import replace
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

from quadprobe.config import ResolvedProbe
from quadprobe.session.machine import FrameSpec, Key, ObserverQuitError
from quadprobe.session.recording import (
    DepthPairTrialRecord,
    RecordBase,
    ShapeTrialRecord,
    SlantTrialRecord,
)
from quadprobe.session.schedule import Trial
from quadprobe.session.slant2afc import INSTRUCTIONS as SLANT_INSTRUCTIONS
from quadprobe.stimuli.curvature import (
    CATEGORIES,
    category_of,
    curvedness,
    principal_curvatures,
    shape_index,
)

if TYPE_CHECKING:
    from quadprobe.config import Experiment
    from quadprobe.session.machine import Session

#: Keys of the shape categories, cup to cap.
SHAPE_KEYS = {str(k + 1): c for k, c in enumerate(CATEGORIES)}
SHAPE_PROMPT = "   ".join(f"{k} {c}" for k, c in SHAPE_KEYS.items())
#: Keys of the depth pairs' answer: the closer point.
PAIR_KEYS = {"1": "a", "a": "a", "2": "b", "b": "b"}
PAIR_PROMPT = "Which point is closer to you?   1 or A: A     2 or B: B"
#: Depths closer than this (px) give a pair no true answer.
TIE_PX = 1e-9

TASK_INSTRUCTIONS = {
    "slant_2afc": SLANT_INSTRUCTIONS,
    "shape_index": (
        "Each trial shows a surface with a blinking dot. Then the dot stays and you say what\n"
        "shape the surface has there:\n"
        "1 cup (hollow)   2 rut (a trough)   3 saddle   4 ridge   5 cap (a dome)\n"
        "Escape pauses. Press Space to begin."
    ),
    "depth_pairs": (
        "Each trial shows a surface with two dots, A and B, blinking in turn. Then both stay\n"
        "and you say which of the two points of the surface is closer to you:\n"
        "1 or A for A, 2 or B for B. Answer even when you are unsure.\n"
        "Escape pauses. Press Space to begin."
    ),
}


def _present(session: Session, trial: Trial, marks: list[FrameSpec]) -> float:
    """Show the blank, then the stimulus frames cycling through `marks` at the blink rate;
    return the stimulus onset (session clock)."""
    cfg = session.exp.trial
    session.prepare(trial.scene_id)
    for _ in range(session._frames(cfg.blank_s)):
        session._flip(FrameSpec(phase="blank"))
    half = max(1, round(session.window.refresh_hz / (2.0 * cfg.probe.blink_hz)))
    onset: float | None = None
    for k in range(max(1, session._frames(cfg.probe.duration_s))):
        t = session._flip(marks[(k // half) % len(marks)])
        onset = t if onset is None else onset
    assert onset is not None
    return onset


def respond(session: Session, frame: FrameSpec, keys: dict[str, str]) -> tuple[str, float, float]:
    """Show the response screen until one of `keys`; return its value, the screen's first
    frame and the key's time."""
    shown: float | None = None
    while True:
        t = session._flip(frame)
        shown = t if shown is None else shown
        batch = session.events()
        for i, ev in enumerate(batch):
            if not isinstance(ev, Key):
                continue
            if ev.name in keys:
                session.hand_on(batch[i + 1 :])
                return keys[ev.name], shown, ev.time if ev.time is not None else t
            if ev.name == "escape":
                session.pause(batch[i + 1 :])
                break  # the rest went to the pause; what it left comes next frame
            if ev.name == "close":
                raise ObserverQuitError(interrupted=True)


def record_base(session: Session, trial: Trial) -> dict[str, Any]:
    return {
        "participant": session.participant, "session": session.session,
        "experiment": session.exp.name, "config_sha256": session.sha,
        "trial_index": trial.index, "block": trial.block, "practice": trial.practice,
        "scene_id": trial.scene_id,
    }  # fmt: skip


def timing_cells(shown: float, onset: float, response: float, dropped: int) -> dict[str, Any]:
    return {"rt_s": max(0.0, response - shown), "stimulus_onset_s": onset,
            "response_s": response, "frames_dropped": dropped,
            "timestamp_utc": datetime.now(UTC).isoformat(timespec="milliseconds")}  # fmt: skip


def shape_truth(exp: Experiment, probe: ResolvedProbe) -> dict[str, Any]:
    """Return the shape columns of a probe: k1, k2, shape index, curvedness, category."""
    p = probe.point
    q = exp.scenes[probe.spec.scene].surfaces[p.surface].quadric
    k1, k2 = principal_curvatures(q, p.point, p.normal)
    s = shape_index(k1, k2)
    return {"k1_per_px": k1, "k2_per_px": k2, "shape_index": s,
            "curvedness_per_px": curvedness(k1, k2), "true_category": category_of(s)}  # fmt: skip


def _shape_trial(session: Session, trial: Trial) -> ShapeTrialRecord:
    cfg = session.exp.trial
    probe = session.probes[trial.probe_id]
    p = probe.point
    xy = (float(p.image_xy[0]), float(p.image_xy[1]))
    where = (float(p.point[0]), float(p.point[1]), float(p.point[2]))
    mark = FrameSpec(scene_id=trial.scene_id, probe_radius_px=cfg.probe.radius_px,
                     probe_id=trial.probe_id, probe_point=where, phase="stimulus")  # fmt: skip
    dropped = session.dropped
    onset = _present(session, trial, [replace(mark, probe_xy=xy), mark])
    answer, shown, response = respond(
        session, replace(mark, probe_xy=xy, phase="response", prompt=SHAPE_PROMPT), SHAPE_KEYS
    )
    truth = shape_truth(session.exp, probe)
    tilt = float(p.tilt_deg)
    return ShapeTrialRecord(
        **record_base(session, trial), probe_id=trial.probe_id, probe_x_px=xy[0], probe_y_px=xy[1],
        true_point_x_px=where[0], true_point_y_px=where[1], true_point_z_px=where[2],
        true_normal_x=float(p.normal[0]), true_normal_y=float(p.normal[1]),
        true_normal_z=float(p.normal[2]), true_slant_deg=float(p.slant_deg),
        true_tilt_deg=None if math.isnan(tilt) else tilt, **truth,
        response_category=answer, correct=answer == truth["true_category"],
        **timing_cells(shown, onset, response, session.dropped - dropped),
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


def _pair_trial(session: Session, trial: Trial) -> DepthPairTrialRecord:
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
    onset = _present(session, trial, [replace(mark, probe_xy=xy) for xy in (xa, xb)])
    answer, shown, response = respond(
        session,
        replace(mark, probe_xy=xa, extra_probes=(xb,), phase="response", prompt=PAIR_PROMPT),
        PAIR_KEYS,
    )
    truth = pair_truth(a, b)
    closer = truth["true_closer"]
    return DepthPairTrialRecord(
        **record_base(session, trial), probe_a_id=trial.probe_id, probe_b_id=trial.second_probe_id,
        **truth, response_closer=answer, correct=None if closer is None else answer == closer,
        **timing_cells(shown, onset, response, session.dropped - dropped),
    )  # fmt: skip


def run_task_trial(session: Session, trial: Trial) -> RecordBase:
    """Run one trial of the session's task (not the gauge) and return its record."""
    task = session.exp.design.task
    if task == "shape_index":
        return _shape_trial(session, trial)
    if task == "depth_pairs":
        return _pair_trial(session, trial)
    if task == "slant_2afc":
        from quadprobe.session.slant2afc import slant_trial

        record: RecordBase = slant_trial(session, trial)
        return record
    raise ValueError(f"no trial for task {task!r}")


def _slant_draws(record: SlantTrialRecord, exp: Experiment) -> dict[str, Any]:
    """Return what a slant_2afc trial drew from its seed (the session's and the trial index):
    which interval shows the comparison, and a catch trial's difference."""
    import numpy as np

    from quadprobe.psychometric import domain
    from quadprobe.session.schedule import session_seed

    sp = exp.design.slant
    assert sp is not None
    seed = session_seed(exp.seed, record.participant, record.session)
    rng = np.random.default_rng([seed, record.trial_index, 0x51A7])  # as the trial draws them
    out: dict[str, Any] = {}
    if record.catch:
        d = domain(sp.min_deg, sp.max_deg, sp.step_deg)
        out["difference_deg"] = float(d[-1] if rng.uniform() < 0.5 else d[0])
    out["comparison_first"] = bool(rng.uniform() < 0.5)
    return out


def task_truth_differs(
    record: RecordBase, probes: dict[str, ResolvedProbe], exp: Experiment
) -> str | None:
    """Return how a task row's truth columns differ from the engine's now (None: they agree to
    `quadprobe.session.resume.TRUTH_RTOL`)."""
    from quadprobe.session.resume import TRUTH_RTOL

    now: dict[str, Any]
    if isinstance(record, ShapeTrialRecord):
        r = probes[record.probe_id]
        p = r.point
        now = {"probe_x_px": p.image_xy[0], "probe_y_px": p.image_xy[1],
               "true_point_x_px": p.point[0], "true_point_y_px": p.point[1],
               "true_point_z_px": p.point[2], "true_normal_x": p.normal[0],
               "true_normal_y": p.normal[1], "true_normal_z": p.normal[2],
               **shape_truth(exp, r)}  # fmt: skip
    elif isinstance(record, DepthPairTrialRecord):
        now = pair_truth(probes[record.probe_a_id], probes[record.probe_b_id])
    elif isinstance(record, SlantTrialRecord):
        from quadprobe.stimuli.patches import patch_of

        sp = exp.design.slant
        assert sp is not None
        patch = patch_of(exp.scenes[record.scene_id].surfaces[sp.surface].quadric)
        if (record.scene_id, record.difference_deg) not in sp.comparisons:
            return f"difference_deg {record.difference_deg!r} is not one of the design's"
        now = {"standard_slant_deg": patch.slant_deg, "standard_tilt_deg": patch.tilt_deg,
               "comparison_slant_deg": patch.slant_deg + record.difference_deg,
               **_slant_draws(record, exp)}  # fmt: skip
    else:
        raise TypeError(f"not a task row: {type(record).__name__}")
    # the cells the row itself determines
    if isinstance(record, ShapeTrialRecord):
        now["correct"] = record.response_category == now["true_category"]
    elif isinstance(record, DepthPairTrialRecord):
        truth = now["true_closer"]
        now["correct"] = None if truth is None else record.response_closer == truth
    elif isinstance(record, SlantTrialRecord):
        first = bool(now["comparison_first"])
        chose = (record.response_interval == 1) == first
        now["chose_comparison"] = chose
        d = record.difference_deg
        now["correct"] = None if d == 0.0 else chose == (d > 0)
    for name, value in now.items():
        have = getattr(record, name)
        if isinstance(value, str) or value is None or isinstance(have, str) or have is None:
            if have != value:
                return f"{name} {have!r} on disk, {value!r} now"
        elif not math.isclose(have, float(value), rel_tol=TRUTH_RTOL, abs_tol=TRUTH_RTOL):
            return f"{name} {have!r} on disk, {float(value)!r} now"
    return None
