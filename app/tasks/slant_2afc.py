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
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from pydantic import Field

from quadprobe.config.fields import Count, Finite, Seconds, StrictModel
from quadprobe.config.limits import MAX_SURFACES, MAX_TRIALS
from quadprobe.ids import ROW_ID
from quadprobe.markdown import file_safe
from quadprobe.psychometric import Procedure, domain, grids
from quadprobe.reports import frame_table, pyplot
from quadprobe.session.machine import FrameSpec
from quadprobe.session.recording import read_on_disk
from quadprobe.session.records import ColumnGroup, Columns, RecordBase, compose
from quadprobe.session.schedule import ProbeRef, session_seed
from quadprobe.session.task import (
    AnalysisContext,
    Section,
    Task,
    cells_differ,
    record_base,
    respond,
    timing_cells,
)
from quadprobe.stimuli.patches import PatchError, comparison_scene, patch_of, variant_id

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    import pandas as pd

    from quadprobe.config.domain import Experiment, ProbeSpec, ResolvedProbe
    from quadprobe.config.locations import Loc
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


class Slant2afcModel(StrictModel):
    """Adaptive slant discrimination: each scene is a standard, its planar patch turned by the
    differences that interleaved QUEST+ procedures choose (`quadprobe.tasks.slant_2afc`)."""

    surface: Annotated[Count, Field(ge=0, le=MAX_SURFACES)] = Field(
        default=0, description="the index of each scene's patch: a plane clipped in x and y"
    )
    min_deg: Annotated[Finite, Field(ge=-45.0, le=0.0)] = Field(
        default=-12.0, description="the least slant difference, comparison minus standard"
    )
    max_deg: Annotated[Finite, Field(ge=0.0, le=45.0)] = Field(
        default=12.0, description="the greatest slant difference"
    )
    step_deg: Annotated[Finite, Field(ge=0.05, le=45.0)] = Field(
        default=1.5, description="the step of the differences between min_deg and max_deg"
    )
    procedures: Annotated[Count, Field(ge=1, le=16)] = Field(
        default=2, description="interleaved QUEST+ procedures per standard"
    )
    trials_per_procedure: Annotated[Count, Field(ge=1, le=MAX_TRIALS)] = 40
    catch_trials: Annotated[Count, Field(ge=0, le=MAX_TRIALS)] = Field(
        default=4, description="per standard: the largest difference, of random sign"
    )
    interval_s: Seconds = Field(default=1.0, description="how long each patch is shown")
    gap_s: Seconds = Field(default=0.5, description="the blank between the two patches")


@dataclass(frozen=True)
class SlantSpec:
    """slant_2afc's procedures (`quadprobe.tasks.slant_2afc`): each standard scene's patch,
    the differences, and each standard's comparison scenes by difference."""

    surface: int
    min_deg: float
    max_deg: float
    step_deg: float
    procedures: int
    trials_per_procedure: int
    catch_trials: int
    interval_s: float
    gap_s: float
    standards: tuple[str, ...] = ()
    #: (standard scene id, difference) -> the comparison scene's id (the standard at 0)
    comparisons: dict[tuple[str, float], str] = field(default_factory=dict, compare=False)


def check_slant(
    sp: Slant2afcModel, scenes: dict[str, Scene], specs: Sequence[ProbeSpec],
    add: Callable[[Loc, str], None],
) -> None:  # fmt: skip
    """Refuse standards slant_2afc cannot turn: no planar patch, or a slant that some
    difference would take below 0 or to 89 degrees and beyond."""
    loc: Loc = ("design", "slant_2afc")
    if specs:
        add(("probes",), "slant_2afc compares whole patches: its trials have no probes; "
                         "remove them")  # fmt: skip
    if sp.step_deg > sp.max_deg - sp.min_deg:
        add((*loc, "step_deg"), f"step_deg {sp.step_deg:g} is wider than the domain "
                                f"[{sp.min_deg:g}, {sp.max_deg:g}]")  # fmt: skip
    for sid, scene in scenes.items():
        if sp.surface >= len(scene.surfaces):
            add((*loc, "surface"), f"scene {sid!r} has {len(scene.surfaces)} surface(s); "
                                   f"index {sp.surface} is out of range")  # fmt: skip
            continue
        try:
            patch = patch_of(scene.surfaces[sp.surface].quadric)
        except PatchError as exc:
            add((*loc, "surface"), f"scene {sid!r}, surface {sp.surface}: {exc}")
            continue
        if patch.slant_deg + sp.min_deg < 0.5 or patch.slant_deg + sp.max_deg > 89.0:
            add(
                (*loc,),
                f"scene {sid!r}: its patch's slant is {patch.slant_deg:.2f} deg, so "
                f"the differences {sp.min_deg:g} to {sp.max_deg:g} would reach "
                f"{patch.slant_deg + sp.min_deg:.2f} to "
                f"{patch.slant_deg + sp.max_deg:.2f}; keep them within 0.5 to 89",
            )
        reserved = re.compile(re.escape(variant_id(sid, 0.0)[: -len("p0.00")]) + r"[pm]\d+\.\d\d")
        clash = [o for o in scenes if reserved.fullmatch(o)]
        if clash:
            add(("scenes",), f"scene id {clash[0]!r} is reserved for the comparisons of "
                             f"scene {sid!r} (slant_2afc): rename it")  # fmt: skip


def spec_of(exp: Experiment) -> SlantSpec:
    """Return a slant_2afc experiment's procedures (its `design.task_spec`)."""
    spec = exp.design.task_spec
    if not isinstance(spec, SlantSpec):
        raise ValueError(f"experiment {exp.name!r} is not a slant_2afc experiment")
    return spec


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
        state = SlantState(spec_of(session.exp), session.exp.scenes)
        path = session.writer.path
        if path.exists():
            state.replay(read_on_disk(path).records)
        session.slant_state = state
    return state


def slant_trial(session: Session, trial: Trial) -> RecordBase:
    """Run one slant_2afc trial (module docstring) and return its record."""
    spec = spec_of(session.exp)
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
    sp = spec_of(exp)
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


def plot_psychometric(g: pd.DataFrame, fit: Any, title: str, path: Path) -> None:
    """The proportion of comparison choices at each difference (area: trials there), the
    fitted function, the PSE and the JND."""
    from quadprobe.psychometric import probability

    plt = pyplot()
    per = g.groupby("difference_deg")["chose_comparison"].agg(["mean", "size"]).reset_index()
    fig, ax = plt.subplots(figsize=(6.0, 4.4))
    ax.scatter(per["difference_deg"], per["mean"], s=12 + 8 * per["size"], alpha=0.6,
               label="choices (area: trials)")  # fmt: skip
    x = np.linspace(float(g["difference_deg"].min()), float(g["difference_deg"].max()), 300)
    ax.plot(x, probability(x, fit.pse_deg, fit.sigma_deg, fit.lapse), color="black",
            label=f"fit: PSE {fit.pse_deg:.2f} +- {fit.pse_se_deg:.2f}, JND {fit.jnd_deg:.2f} "
            f"+- {fit.jnd_se_deg:.2f} deg, lapse {fit.lapse:.3f}")  # fmt: skip
    ax.axvline(fit.pse_deg, color="grey", lw=0.8)
    ax.axvspan(fit.pse_deg, fit.pse_deg + fit.jnd_deg, color="grey", alpha=0.15)
    ax.set_xlabel("comparison slant minus standard slant (deg)")
    ax.set_ylabel("P(comparison judged more slanted)")
    ax.set_ylim(-0.03, 1.03)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def analyze_slant(
    trials: pd.DataFrame, out: Path, notes: list[str]
) -> tuple[list[Path], list[str]]:
    """Write the slant_2afc analysis: per participant and standard, the psychometric function
    fitted by maximum likelihood to every main trial (procedures and catch trials alike)."""
    import pandas as pd

    from quadprobe.psychometric import fit_psychometric

    files: list[Path] = []
    lines: list[str] = []
    trials.drop(columns=["source"]).to_csv(out / "trials.csv", index=False)
    files.append(out / "trials.csv")
    main = trials[~trials["practice"]]
    rows = []
    report = ["# quadprobe analysis: slant discrimination", ""]
    for (participant, scene_id), g in main.groupby(["participant", "scene_id"], sort=True):
        fit = fit_psychometric(g["difference_deg"].to_numpy(np.float64),
                               g["chose_comparison"].to_numpy(bool))  # fmt: skip
        catch = g[g["catch"]]
        last = g[~g["catch"]].sort_values("trial_index").groupby("procedure_id").last()
        row = {
            "participant": participant, "scene_id": scene_id,
            "standard_slant_deg": float(g["standard_slant_deg"].iloc[0]), "n_trials": len(g),
            "pse_deg": fit.pse_deg, "pse_se_deg": fit.pse_se_deg, "jnd_deg": fit.jnd_deg,
            "jnd_se_deg": fit.jnd_se_deg, "lapse": fit.lapse, "lapse_se": fit.lapse_se,
            "catch_correct": float(catch["correct"].mean()) if len(catch) else math.nan,
            "procedures_pse_deg": "; ".join(f"{v:.3g}" for v in last["posterior_pse_deg"]),
        }  # fmt: skip
        rows.append(row)
        path = out / f"psychometric_{file_safe(str(participant))}_{file_safe(str(scene_id))}.png"
        plot_psychometric(
            g,
            fit,
            f"{participant}, {scene_id} (standard "
            f"{row['standard_slant_deg']:.1f} deg): {len(g)} trials",
            path,
        )
        files.append(path)
        lines.append(f"{participant}, {scene_id}: PSE {fit.pse_deg:.2f} +- {fit.pse_se_deg:.2f} "
                     f"deg, JND {fit.jnd_deg:.2f} +- {fit.jnd_se_deg:.2f} deg, lapse "
                     f"{fit.lapse:.3f} ({len(g)} trials)")  # fmt: skip
        report += [f"## {participant}, {scene_id}", "", f"![psychometric]({path.name})", ""]
    summary = pd.DataFrame(rows)
    summary.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    files.append(out / "summary.csv")
    intro = (
        "Main trials only. P(comparison judged more slanted) = lapse/2 + (1 - lapse) "
        "Phi((d - PSE) / sigma), fitted by maximum likelihood; JND = 0.674 sigma (from 50 % "
        "to 75 %); +- one standard error from the observed Fisher information."
    )
    report[2:2] = [intro, "", *frame_table(summary, list(summary.columns)), ""]
    report += [f"- note: {n}" for n in notes]
    (out / "report.md").write_text("\n".join(report) + "\n", encoding="utf-8")
    files.append(out / "report.md")
    return files, lines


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
    summary = "which of two patches is more slanted"
    section = Section("slant_2afc", Slant2afcModel,
                      "slant_2afc only: the procedures (default: their defaults)")  # fmt: skip

    web_refusal = ("its QUEST+ procedures choose each trial's comparison from the answers before "
                   "it; a page runs a schedule fixed in advance")  # fmt: skip

    def check(
        self, model: Any, scenes: dict[str, Scene], specs: Sequence[ProbeSpec],
        add: Callable[[Loc, str], None],
    ) -> None:  # fmt: skip
        check_slant(self.section_of(model), scenes, specs, add)

    def task_spec(self, model: Any, scenes: dict[str, Scene]) -> tuple[Any, dict[str, Scene]]:
        """The procedures, and the scenes with every comparison added."""
        sp: Slant2afcModel = self.section_of(model)
        out = dict(scenes)
        comparisons: dict[tuple[str, float], str] = {}
        for sid, scene in scenes.items():
            for delta in domain(sp.min_deg, sp.max_deg, sp.step_deg):
                if delta == 0.0:
                    comparisons[(sid, 0.0)] = sid
                    continue
                c = comparison_scene(scene, sp.surface, float(delta))
                out[c.id] = c
                comparisons[(sid, float(delta))] = c.id
        spec = SlantSpec(sp.surface, sp.min_deg, sp.max_deg, sp.step_deg, sp.procedures,
                         sp.trials_per_procedure, sp.catch_trials, sp.interval_s, sp.gap_s,
                         tuple(scenes), comparisons)  # fmt: skip
        return spec, out

    def units(self, model: Any, specs: Sequence[ProbeSpec]) -> tuple[int, str]:
        sp: Slant2afcModel = self.section_of(model)
        per = sp.procedures * sp.trials_per_procedure + sp.catch_trials
        return len(model.scenes) * per, "procedure and catch trials"

    def describe(self, exp: Experiment) -> list[str]:
        sp = spec_of(exp)
        return [f"slant_2afc: {len(sp.standards)} standard(s), each with "
                f"{len(sp.comparisons) // len(sp.standards) - 1} comparison scenes "
                f"(differences {sp.min_deg:g} to {sp.max_deg:g} by {sp.step_deg:g} deg), "
                f"{sp.procedures} QUEST+ procedure(s) of {sp.trials_per_procedure} trials "
                f"and {sp.catch_trials} catch trials each"]  # fmt: skip

    def describe_scene(self, exp: Experiment, scene_id: str) -> str:
        patch = patch_of(exp.scenes[scene_id].surfaces[spec_of(exp).surface].quadric)
        return f"; standard patch: slant {patch.slant_deg:.2f}, tilt {patch.tilt_deg:.2f}"

    def added_scenes(self, exp: Experiment) -> set[str]:
        sp = spec_of(exp)
        return set(sp.comparisons.values()) - set(sp.standards)

    def refs(self, exp: Experiment, refs: list[ProbeRef]) -> list[ProbeRef]:
        """Per standard, each procedure's trials and the catch trials (no probe needed)."""
        return slant_refs(spec_of(exp))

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
        sp = spec_of(exp)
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

    def analyze(
        self, trials: pd.DataFrame, out: Path, context: AnalysisContext
    ) -> tuple[list[Path], list[str]]:
        return analyze_slant(trials, out, context.notes)

    def replay(self, exp: Experiment, records: Sequence[tuple[int, Any]]) -> list[str]:
        return SlantState(spec_of(exp), exp.scenes).replay(records)


TASK = Slant2afc()
