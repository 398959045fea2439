"""slant_2afc: adaptive discrimination of the slant of planar patches, two intervals, QUEST+.

Each scene of the experiment is a standard: its surface `design.slant_2afc.surface` is a
clipped plane (a patch), whose slant and tilt (view convention, at the patch's centre) are the
standard's. A comparison is the same patch turned about its centre, about the axis that keeps
its tilt, so that its slant is the standard's plus a difference from the procedure's domain
(`comparison_scene`); every comparison the domain allows is a scene of its own, made before the
session and checked by the stimulus QA like every other scene.

A trial shows the two patches one after the other, in random order, each for `interval_s`
with a blank `gap_s` between; then "which was more slanted?", keys 1 (the first) or 2 (the
second). The difference of each trial comes from one of `procedures` interleaved QUEST+
procedures per standard (`questplus`, minimum expected entropy), which learn the psychometric
function P(comparison chosen) = gamma + (1 - gamma - delta) Phi((d - mu) / sigma) over a grid of
mu and sigma, with gamma = delta = `QP_LAPSE` (the procedure's model; the analysis fits the
lapse rate freely). Catch trials and practice trials show the domain's largest difference, of
random sign, and do not inform a procedure.

What each procedure learnt is in every row (its posterior mean of mu and sigma after the
trial, and the difference it shows next). A resume replays the rows of each procedure through a
fresh QUEST+, in trial order, and requires the same differences and estimates: the procedure
then continues exactly where it stopped.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import Field

from quadprobe.ids import ROW_ID
from quadprobe.psychometric import Procedure, domain, grids
from quadprobe.session.machine import FrameSpec
from quadprobe.session.recording import read_on_disk
from quadprobe.session.records import ColumnGroup, Columns, RecordBase, compose
from quadprobe.session.schedule import ProbeRef, session_seed
from quadprobe.session.task import Task, cells_differ, record_base, respond, timing_cells
from quadprobe.stimuli.patches import patch_of

if TYPE_CHECKING:
    from collections.abc import Sequence

    from quadprobe.config import Experiment, ResolvedProbe
    from quadprobe.session.machine import Session
    from quadprobe.session.schedule import Trial
    from quadprobe.stimuli.scene import Scene

#: Keys of the answer: the interval that looked more slanted.
KEYS = {"1": 1, "2": 2}
PROMPT = "Which patch was more slanted?   1: the first     2: the second"
INSTRUCTIONS = (
    "Each trial shows two flat patches, one after the other. Say which of the two was more\n"
    "slanted (turned further away from facing you): 1 for the first, 2 for the second.\n"
    "Answer even when you are unsure. Escape pauses. Press Space to begin."
)


def procedure_id(standard: str, k: int) -> str:
    """Return the id of a standard's k-th procedure (from 1): `<standard>.q<k>`."""
    return f"{standard}.q{k}"


def catch_id(standard: str) -> str:
    return f"{standard}.catch"


def slant_refs(spec: Any) -> list[Any]:
    """Return the schedule's units of a slant_2afc session: per standard, each procedure's
    trials and the catch trials (the schedule interleaves them)."""
    out = []
    for standard in spec.standards:
        for k in range(1, spec.procedures + 1):
            out += [ProbeRef(procedure_id(standard, k), standard)] * spec.trials_per_procedure
        out += [ProbeRef(catch_id(standard), standard)] * spec.catch_trials
    return out


class SlantState:
    """A session's procedures, one per (standard, k), and each standard's patch."""

    def __init__(self, spec: Any, scenes: dict[str, Scene]) -> None:
        self.spec = spec
        self.differences, mu, sigma = grids(spec)
        self.procedures = {
            procedure_id(s, k): Procedure(self.differences, mu, sigma)
            for s in spec.standards
            for k in range(1, spec.procedures + 1)
        }
        self.patches = {s: patch_of(scenes[s].surfaces[spec.surface].quadric)
                        for s in spec.standards}  # fmt: skip

    def replay(self, records: Any) -> list[str]:
        """Feed the rows on disk (in trial order) to the procedures; return one line per row
        whose difference or estimates the replayed procedure does not reproduce."""
        problems: list[str] = []
        for line, r in sorted(records, key=lambda lr: lr[1].trial_index):
            if r.catch:
                continue
            proc = self.procedures.get(r.procedure_id)
            if proc is None:
                problems.append(f"line {line}: no procedure {r.procedure_id!r} in this design")
                continue
            if r.procedure_trial != proc.trials:
                problems.append(f"line {line}: procedure_trial {r.procedure_trial} on disk, "
                                f"{proc.trials} by the rows before it")  # fmt: skip
                continue
            want = proc.next_difference()
            if want != r.difference_deg:
                problems.append(
                    f"line {line}: difference_deg {r.difference_deg!r} on disk; "
                    f"{r.procedure_id} chooses {want!r} after the rows before it"
                )
            proc.update(r.difference_deg, r.chose_comparison)
            pse, sigma = proc.estimate()
            for name, have, now in (
                ("posterior_pse_deg", r.posterior_pse_deg, pse),
                ("posterior_sigma_deg", r.posterior_sigma_deg, sigma),
            ):
                if have is None or not math.isclose(have, now, rel_tol=1e-9, abs_tol=1e-9):
                    problems.append(f"line {line}: {name} {have!r} on disk, {now!r} replayed")
        return problems


def state_of(session: Any) -> SlantState:
    """Return a session's procedures: made at its first trial and replayed from the rows
    already in its file (checked by the resume before the window opened)."""
    state: SlantState | None = getattr(session, "slant_state", None)
    if state is None:
        state = SlantState(session.exp.design.slant, session.exp.scenes)
        path = session.writer.path
        if path.exists():
            state.replay(read_on_disk(path).records)
        session.slant_state = state
    return state


def slant_trial(session: Session, trial: Trial) -> RecordBase:
    """Run one slant_2afc trial (module docstring) and return its record."""
    spec = session.exp.design.slant
    assert spec is not None
    state = state_of(session)
    rng = np.random.default_rng([session.seed, trial.index, 0x51A7])
    catch = trial.practice or trial.probe_id == catch_id(trial.scene_id)
    proc = None if catch else state.procedures[trial.probe_id]
    d = state.differences
    if proc is None:
        delta = float(d[-1] if rng.uniform() < 0.5 else d[0])
        k = None
    else:
        delta, k = proc.next_difference(), proc.trials
    comparison_first = bool(rng.uniform() < 0.5)
    patch = state.patches[trial.scene_id]
    standard, comparison = patch.slant_deg, patch.slant_deg + delta
    other = spec.comparisons[(trial.scene_id, delta)]
    first, second = (other, trial.scene_id) if comparison_first else (trial.scene_id, other)
    slants = (comparison, standard) if comparison_first else (standard, comparison)
    session.prepare(first)
    session.prepare(second)
    dropped = session.dropped
    cfg = session.exp.trial
    for _ in range(session.frames_for(cfg.blank_s)):
        session.flip(FrameSpec(phase="blank"))
    onset = None
    for scene_id, gap in ((first, True), (second, False)):
        for _ in range(max(1, session.frames_for(spec.interval_s))):
            t = session.flip(FrameSpec(scene_id=scene_id, phase="stimulus"))
            onset = t if onset is None else onset
        for _ in range(session.frames_for(spec.gap_s) if gap else 0):
            session.flip(FrameSpec(phase="blank"))
    assert onset is not None
    answer, shown, response = respond(
        session, FrameSpec(phase="response", prompt=PROMPT, probe_id=trial.probe_id,
                           slants_deg=slants), {key: key for key in KEYS},
    )  # fmt: skip
    interval = KEYS[answer]
    chose = (interval == 1) == comparison_first
    pse = sigma = None
    if proc is not None:
        proc.update(delta, chose)
        pse, sigma = proc.estimate()
    return SLANT_2AFC.row(
        **record_base(session, trial), procedure_id=trial.probe_id, procedure_trial=k, catch=catch,
        standard_slant_deg=standard, standard_tilt_deg=patch.tilt_deg, difference_deg=delta,
        comparison_slant_deg=comparison, comparison_first=comparison_first,
        response_interval=interval, chose_comparison=chose,
        correct=None if delta == 0.0 else chose == (delta > 0), posterior_pse_deg=pse,
        posterior_sigma_deg=sigma,
        **timing_cells(shown, onset, response, session.dropped - dropped),
    )  # fmt: skip


def slant_draws(record: Any, exp: Experiment) -> dict[str, Any]:
    """Return what a slant_2afc trial drew from its seed (the session's and the trial index):
    which interval shows the comparison, and a catch trial's difference."""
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


class SlantColumns(Columns):
    """One trial of the slant_2afc task: the standard and a comparison patch, one after the
    other; which looked more slanted. `scene_id` is the standard's scene; slants and tilts are
    the patches' at their centres (view convention)."""

    procedure_id: str = Field(
        pattern=ROW_ID,
        description="<standard>.q<k>: the k-th QUEST+ "
        "procedure of the standard; <standard>.catch: a catch trial",
    )
    procedure_trial: int | None = Field(
        ge=0, description="the trial's place in its procedure, from 0 (empty: catch or practice)"
    )
    catch: bool = Field(
        description="a catch or practice trial: the largest difference, of "
        "random sign, informing no procedure"
    )
    standard_slant_deg: float = Field(ge=0.0, lt=90.0)
    standard_tilt_deg: float
    difference_deg: float = Field(description="the comparison's slant minus the standard's")
    comparison_slant_deg: float = Field(ge=0.0, lt=90.0)
    comparison_first: bool = Field(description="the comparison was shown in the first interval")
    response_interval: int = Field(
        ge=1, le=2, description="the interval (1 or 2) chosen as more slanted"
    )
    chose_comparison: bool = Field(description="the comparison was chosen as more slanted")
    correct: bool | None = Field(
        description="the more slanted patch was chosen (empty: equal slants)"
    )
    posterior_pse_deg: float | None = Field(
        description="the procedure's posterior mean of the point of subjective equality after "
        "this trial (empty: catch or practice)"
    )
    posterior_sigma_deg: float | None = Field(
        gt=0.0, description="the procedure's posterior mean of sigma (the JND is 0.674 sigma)"
    )


#: The rows of a slant_2afc session: no probe group (the patches' centres are the truth).
SLANT_2AFC = compose("slant_2afc", ColumnGroup("slant_2afc", SlantColumns), probe=False,
                     record_name="SlantTrialRecord", doc=SlantColumns.__doc__ or "",
                     schema_order=("timing", "stamp", "base", "slant_2afc"))  # fmt: skip
SlantTrialRecord = SLANT_2AFC.record


class Slant2afc(Task):
    """Two-interval slant discrimination with QUEST+ (module docstring)."""

    name = "slant_2afc"
    instructions = INSTRUCTIONS
    keys = KEYS
    record_layout = SLANT_2AFC
    demo_example = "slant.yaml"
    demo_options = ("slant_jnd_deg", "lapse")
    demo_plots = "psychometric functions"
    unit_columns = "(block, practice, scene, procedure)"
    needs_probes = False  # the trials are the procedures' and the catch trials

    def refs(self, exp: Experiment, refs: list[ProbeRef]) -> list[ProbeRef]:
        """Per standard, each procedure's trials and the catch trials (no probe needed)."""
        assert exp.design.slant is not None
        return slant_refs(exp.design.slant)

    def unit(self, record: Any) -> tuple[object, ...]:
        return (record.block, record.practice, record.scene_id, record.procedure_id)

    def where(self, record: Any) -> str:
        return f"procedure {record.procedure_id!r}"

    def run_trial(self, session: Session, trial: Trial) -> RecordBase:
        return slant_trial(session, trial)

    def truth_differs(
        self, record: Any, probes: dict[str, ResolvedProbe], exp: Experiment | None
    ) -> str | None:
        if exp is None:
            return None
        sp = exp.design.slant
        assert sp is not None
        patch = patch_of(exp.scenes[record.scene_id].surfaces[sp.surface].quadric)
        if (record.scene_id, record.difference_deg) not in sp.comparisons:
            return f"difference_deg {record.difference_deg!r} is not one of the design's"
        now = {"standard_slant_deg": patch.slant_deg, "standard_tilt_deg": patch.tilt_deg,
               "comparison_slant_deg": patch.slant_deg + record.difference_deg,
               **slant_draws(record, exp)}  # fmt: skip
        first = bool(now["comparison_first"])
        chose = (record.response_interval == 1) == first
        now["chose_comparison"] = chose
        d = record.difference_deg
        now["correct"] = None if d == 0.0 else chose == (d > 0)
        return cells_differ(record, now)

    def replay(self, exp: Experiment, records: Sequence[tuple[int, Any]]) -> list[str]:
        assert exp.design.slant is not None
        return SlantState(exp.design.slant, exp.scenes).replay(records)


TASK = Slant2afc()
