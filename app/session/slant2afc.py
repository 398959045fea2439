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
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.geometry import Quadric, make_general
from quadprobe.stimuli.orientation import slant_tilt_view

if TYPE_CHECKING:
    from quadprobe.stimuli.scene import Scene

FloatArray = NDArray[np.float64]

#: Phi^-1(0.75): a just-noticeable difference (75 % from the 50 % point) is this times sigma.
JND_PER_SIGMA = 0.6744897501960817
#: The lapse on each side that the procedures' model assumes.
QP_LAPSE = 0.02
#: Keys of the answer: the interval that looked more slanted.
KEYS = {"1": 1, "2": 2}
PROMPT = "Which patch was more slanted?   1: the first     2: the second"
INSTRUCTIONS = (
    "Each trial shows two flat patches, one after the other. Say which of the two was more\n"
    "slanted (turned further away from facing you): 1 for the first, 2 for the second.\n"
    "Answer even when you are unsure. Escape pauses. Press Space to begin."
)


class SlantTaskError(ValueError):
    """A scene cannot be a slant_2afc standard; the message says why."""


@dataclass(frozen=True)
class Patch:
    """A planar patch: its centre (eye frame, px), visible-side unit normal, view slant, tilt."""

    centre: FloatArray
    normal: FloatArray
    slant_deg: float
    tilt_deg: float


def patch_of(q: Quadric) -> Patch:
    """Return the patch of a clipped plane: its centre is the plane's point at the middle of
    the clip's x and y slabs (eye frame). Raises SlantTaskError for any other surface."""
    if q.kind != "plane":
        raise SlantTaskError(f"it is a {q.kind}, not a plane: slant_2afc turns planar patches")
    clip = q.clip
    if (
        clip is None
        or clip.frame != "eye"
        or not (np.all(np.isfinite(clip.lo[:2])) and np.all(np.isfinite(clip.hi[:2])))
    ):
        raise SlantTaskError("a patch needs clip slabs x and y (eye frame) to bound it")
    x, y = (clip.lo[:2] + clip.hi[:2]) / 2.0
    # the plane g . p + k = 0 (its quadratic part is 0): solve for z at (x, y)
    g = np.asarray(q.gradient(np.zeros(3)), dtype=np.float64)  # constant over a plane
    if abs(g[2]) < 1e-12 * np.linalg.norm(g):
        raise SlantTaskError("the plane is seen edge on")
    k = float(q.value(np.zeros(3)))
    z = -(k + g[0] * x + g[1] * y) / g[2]
    centre = np.array([x, y, z])
    if z <= 0:
        raise SlantTaskError("the patch's centre is behind the eye")
    n = g / np.linalg.norm(g)
    if float(n @ centre) > 0:  # face the eye
        n = -n
    s, t = slant_tilt_view(n, centre)
    return Patch(centre, n, float(s), float(t))


def turned_normal(patch: Patch, delta_deg: float) -> FloatArray:
    """Return the patch's normal turned about the axis (sight x normal) by delta: its view
    slant grows by delta, its tilt stays (for slant + delta in [0, 90))."""
    sight = -patch.centre / np.linalg.norm(patch.centre)
    n = patch.normal
    axis = np.cross(sight, n)
    norm = np.linalg.norm(axis)
    if norm < 1e-12:
        raise SlantTaskError("a frontal patch (slant 0) has no tilt to keep")
    axis /= norm
    a = math.radians(delta_deg)
    out: FloatArray = n * math.cos(a) + np.cross(axis, n) * math.sin(a)  # axis is normal to n
    return out


def comparison_quadric(q: Quadric, delta_deg: float) -> Quadric:
    """Return the plane of a comparison: q's patch turned about its centre by delta."""
    patch = patch_of(q)
    n = turned_normal(patch, delta_deg)
    c = patch.centre
    assert q.clip is not None
    coefficients = {
        "a11": 0.0,
        "a22": 0.0,
        "a33": 0.0,
        "a12": 0.0,
        "a13": 0.0,
        "a23": 0.0,
        "a14": n[0] / 2,
        "a24": n[1] / 2,
        "a34": n[2] / 2,
        "a44": -float(n @ c),
    }
    slabs = {name: (float(q.clip.lo[i]), float(q.clip.hi[i]))
             for i, name in enumerate("xyz") if np.isfinite(q.clip.lo[i]) or
             np.isfinite(q.clip.hi[i])}  # fmt: skip
    return make_general(coefficients, slabs)


def variant_id(scene_id: str, delta_deg: float) -> str:
    """Return the id of a standard's comparison scene: `<standard>.dp1.50` for +1.5 deg,
    `<standard>.dm3.00` for -3 (rows name the standard and the difference instead)."""
    return f"{scene_id}.d{'p' if delta_deg >= 0 else 'm'}{abs(delta_deg):.2f}"


def comparison_scene(scene: Scene, surface: int, delta_deg: float) -> Scene:
    """Return a standard scene with its patch turned by delta (`variant_id`)."""
    surfaces = list(scene.surfaces)
    s = surfaces[surface]
    surfaces[surface] = replace(s, quadric=comparison_quadric(s.quadric, delta_deg))
    return replace(scene, id=variant_id(scene.id, delta_deg), surfaces=tuple(surfaces))


def domain(min_deg: float, max_deg: float, step_deg: float) -> FloatArray:
    """Return the differences a procedure may show: min to max by step (both included)."""
    n = round((max_deg - min_deg) / step_deg)
    out: FloatArray = (min_deg + step_deg * np.arange(n + 1, dtype=np.float64)).round(10)
    return out


def probability(d: FloatArray, mu: float, sigma: float, lapse: float) -> FloatArray:
    """Return P(the comparison is chosen) at differences d: lapse/2 + (1 - lapse) Phi(.)."""
    from scipy.special import ndtr

    out: FloatArray = lapse / 2.0 + (1.0 - lapse) * ndtr((np.asarray(d) - mu) / sigma)
    return out


class Procedure:
    """One QUEST+ procedure over (mu, sigma) of the comparison's psychometric function."""

    def __init__(self, differences: FloatArray, mu: FloatArray, sigma: FloatArray) -> None:
        import questplus

        self.qp = questplus.QuestPlus(
            stim_domain={"intensity": np.asarray(differences, dtype=np.float64)},
            param_domain={"mean": np.asarray(mu, dtype=np.float64),
                          "sd": np.asarray(sigma, dtype=np.float64),
                          "lower_asymptote": QP_LAPSE, "lapse_rate": QP_LAPSE},
            outcome_domain={"response": ["yes", "no"]},  # yes: the comparison was chosen
            func="norm_cdf", stim_scale="linear", stim_selection_method="min_entropy",
            param_estimation_method="mean",
        )  # fmt: skip
        self.trials = 0

    def next_difference(self) -> float:
        """Return the difference the procedure shows next (minimum expected entropy)."""
        return float(self.qp.next_stim["intensity"])

    def update(self, difference: float, chose_comparison: bool) -> None:
        self.qp.update(stim={"intensity": difference},
                       outcome={"response": "yes" if chose_comparison else "no"})  # fmt: skip
        self.trials += 1

    def estimate(self) -> tuple[float, float]:
        """Return the posterior means of mu and sigma (degrees)."""
        e = self.qp.param_estimate
        return float(e["mean"]), float(e["sd"])


def grids(spec: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return a design's difference domain and the procedures' grids of mu and sigma."""
    d = domain(spec.min_deg, spec.max_deg, spec.step_deg)
    half = max(abs(spec.min_deg), abs(spec.max_deg))
    mu = np.linspace(-half / 2.0, half / 2.0, 17)
    sigma = np.geomspace(spec.step_deg / 2.0, half, 14)
    return d, mu, sigma


@dataclass(frozen=True)
class PsychometricFit:
    """The psychometric function fitted by maximum likelihood, with standard errors."""

    pse_deg: float
    sigma_deg: float
    lapse: float
    pse_se_deg: float
    jnd_se_deg: float
    lapse_se: float
    n: int

    @property
    def jnd_deg(self) -> float:
        return JND_PER_SIGMA * self.sigma_deg


def fit_psychometric(
    d: FloatArray, chose: NDArray[np.bool_], max_lapse: float = 0.2
) -> PsychometricFit:
    """Fit P(comparison chosen) = lapse/2 + (1 - lapse) Phi((d - mu) / sigma) to choices by
    maximum likelihood (lapse in [0, max_lapse]); standard errors from the observed Fisher
    information (the inverse Hessian of the negative log-likelihood, by finite differences)."""
    from scipy.optimize import minimize

    d = np.asarray(d, dtype=np.float64)
    y = np.asarray(chose, dtype=bool)
    spread = max(float(np.ptp(d)), 1e-3)

    def unpack(x: FloatArray) -> tuple[float, float, float]:
        from scipy.special import expit

        sigma = math.exp(min(max(float(x[1]), -20.0), 20.0))
        return float(x[0]), sigma, max_lapse * float(expit(float(x[2])))

    def nll(x: FloatArray) -> float:
        mu, sigma, lapse = unpack(x)
        p = np.clip(probability(d, mu, sigma, lapse), 1e-12, 1 - 1e-12)
        return -float(np.sum(np.where(y, np.log(p), np.log1p(-p))))

    best = None
    for s0 in (spread / 8.0, spread / 3.0):
        for l0 in (-3.0, 0.0):
            r = minimize(nll, np.array([0.0, math.log(s0), l0]), method="Nelder-Mead",
                         options={"xatol": 1e-7, "fatol": 1e-9, "maxiter": 4000})  # fmt: skip
            if best is None or r.fun < best.fun:
                best = r
    assert best is not None
    mu, sigma, lapse = unpack(best.x)
    # standard errors in (mu, sigma, lapse) from the Hessian in those parameters
    theta = np.array([mu, sigma, max(min(lapse, max_lapse - 1e-6), 1e-6)])

    def nll_direct(t: FloatArray) -> float:
        p = np.clip(probability(d, t[0], max(t[1], 1e-9), t[2]), 1e-12, 1 - 1e-12)
        return -float(np.sum(np.where(y, np.log(p), np.log1p(-p))))

    h = np.array([1e-3 * max(sigma, 1e-3), 1e-3 * max(sigma, 1e-3), 1e-4])
    H = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            ei, ej = np.eye(3)[i] * h[i], np.eye(3)[j] * h[j]
            H[i, j] = (
                nll_direct(theta + ei + ej)
                - nll_direct(theta + ei - ej)
                - nll_direct(theta - ei + ej)
                + nll_direct(theta - ei - ej)
            ) / (4 * h[i] * h[j])
    try:
        cov = np.linalg.inv(H)
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        se = np.full(3, math.nan)
    jnd_se = float(JND_PER_SIGMA * se[1])
    return PsychometricFit(mu, sigma, lapse, float(se[0]), jnd_se, float(se[2]), len(d))


def fisher_per_trial(
    d: FloatArray, mu: float, sigma: float, lapse: float, *, with_lapse: bool = False
) -> FloatArray:
    """Return the expected Fisher information of one trial at each difference d about (mu,
    sigma), or (mu, sigma, lapse): a (len(d), k, k) array, (dP/dtheta)(dP/dtheta)^T /
    (P (1 - P))."""
    from scipy.stats import norm

    d = np.asarray(d, dtype=np.float64)
    z = (d - mu) / sigma
    p = probability(d, mu, sigma, lapse)
    dens = (1.0 - lapse) * norm.pdf(z)
    parts = [-dens / sigma, -dens * z / sigma]
    if with_lapse:
        parts.append(0.5 - norm.cdf(z))
    grad = np.stack(parts, axis=-1)
    out: FloatArray = grad[:, :, None] * grad[:, None, :] / (p * (1 - p))[:, None, None]
    return out


@dataclass(frozen=True)
class StudyResult:
    """Simulated runs of one procedure: the fitted JND of each run against the observer's."""

    true_jnd_deg: float
    fitted_jnd_deg: FloatArray
    trials: int
    within: float  # the share of runs whose fitted JND is within `tolerance` of the truth
    tolerance: float
    trials_needed: int  # by the Fisher information of the design the runs placed, lapse known

    def percentiles(self) -> dict[str, float]:
        q = np.percentile(self.fitted_jnd_deg / self.true_jnd_deg, [5, 25, 50, 75, 95])
        return dict(zip(("p5", "p25", "median", "p75", "p95"), (float(v) for v in q),
                        strict=True))  # fmt: skip


def simulate_runs(
    *, runs: int, trials: int, jnd_deg: float, pse_deg: float = 0.0, lapse: float = 0.0,
    spec: Any, seed: int = 0, tolerance: float = 0.25, progress: Any = None,
) -> StudyResult:  # fmt: skip
    """Run `runs` QUEST+ procedures of `trials` trials each against an observer with this JND
    (perceived slants with Gaussian noise: P = lapse/2 + (1 - lapse) Phi((d - pse) / sigma),
    sigma = jnd / Phi^-1(0.75)), fit each run's choices, and count the runs whose fitted JND
    is within `tolerance` (relative) of the observer's.

    The trials needed: the expected Fisher information per trial about sigma, averaged over
    the differences the procedures placed, gives the trials at which the JND's standard error
    is tolerance / z_0.8 of it (a normal estimate then lands within `tolerance` in 80 % of
    runs)."""
    from scipy.stats import norm

    differences, mu, sigma_grid = grids(spec)
    sigma = jnd_deg / JND_PER_SIGMA
    rng = np.random.default_rng(seed)
    fitted = np.empty(runs)
    placed: list[float] = []
    for k in range(runs):
        proc = Procedure(differences, mu, sigma_grid)
        d, y = [], []
        for _ in range(trials):
            x = proc.next_difference()
            chose = bool(rng.uniform() < probability(np.array([x]), pse_deg, sigma, lapse)[0])
            proc.update(x, chose)
            d.append(x)
            y.append(chose)
        placed += d
        fitted[k] = fit_psychometric(np.array(d), np.array(y)).jnd_deg
        if progress is not None:
            progress(k + 1, runs)
    rel = tolerance / float(norm.ppf(0.9))  # two-sided 80 %: |error| < 1.2816 SE
    # (mu, sigma) with the lapse known: where the observer has no lapse the fitted lapse sits
    # on its bound 0, where the three-parameter asymptotics do not hold (they ask for over
    # 1000 trials, while the bounded fit does far better)
    info = fisher_per_trial(np.array(placed), pse_deg, sigma, lapse).mean(axis=0)
    var_sigma_one = float(np.linalg.inv(info)[1, 1])  # per trial, mu estimated too
    needed = math.ceil(var_sigma_one / (rel * sigma) ** 2)
    ratio = fitted / jnd_deg
    within = float(np.mean(np.abs(ratio - 1.0) <= tolerance))
    return StudyResult(jnd_deg, fitted, trials, within, tolerance, needed)


def procedure_id(standard: str, k: int) -> str:
    """Return the id of a standard's k-th procedure (from 1): `<standard>.q<k>`."""
    return f"{standard}.q{k}"


def catch_id(standard: str) -> str:
    return f"{standard}.catch"


def slant_refs(spec: Any) -> list[Any]:
    """Return the schedule's units of a slant_2afc session: per standard, each procedure's
    trials and the catch trials (the schedule interleaves them)."""
    from quadprobe.session.schedule import ProbeRef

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
    from quadprobe.session.recording import read_on_disk

    state: SlantState | None = getattr(session, "slant_state", None)
    if state is None:
        state = SlantState(session.exp.design.slant, session.exp.scenes)
        path = session.writer.path
        if path.exists():
            state.replay(read_on_disk(path).records)
        session.slant_state = state
    return state


def slant_trial(session: Any, trial: Any) -> Any:
    """Run one slant_2afc trial (module docstring) and return its record."""
    from quadprobe.session.machine import FrameSpec
    from quadprobe.session.recording import SlantTrialRecord
    from quadprobe.session.tasks import _base, _respond, _timing

    spec = session.exp.design.slant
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
    for _ in range(session._frames(cfg.blank_s)):
        session._flip(FrameSpec(phase="blank"))
    onset = None
    for scene_id, gap in ((first, True), (second, False)):
        for _ in range(max(1, session._frames(spec.interval_s))):
            t = session._flip(FrameSpec(scene_id=scene_id, phase="stimulus"))
            onset = t if onset is None else onset
        for _ in range(session._frames(spec.gap_s) if gap else 0):
            session._flip(FrameSpec(phase="blank"))
    assert onset is not None
    answer, shown, response = _respond(
        session, FrameSpec(phase="response", prompt=PROMPT, probe_id=trial.probe_id,
                           slants_deg=slants), {key: key for key in KEYS},
    )  # fmt: skip
    interval = KEYS[answer]
    chose = (interval == 1) == comparison_first
    pse = sigma = None
    if proc is not None:
        proc.update(delta, chose)
        pse, sigma = proc.estimate()
    return SlantTrialRecord(
        **_base(session, trial), procedure_id=trial.probe_id, procedure_trial=k, catch=catch,
        standard_slant_deg=standard, standard_tilt_deg=patch.tilt_deg, difference_deg=delta,
        comparison_slant_deg=comparison, comparison_first=comparison_first,
        response_interval=interval, chose_comparison=chose,
        correct=None if delta == 0.0 else chose == (delta > 0), posterior_pse_deg=pse,
        posterior_sigma_deg=sigma, **_timing(shown, onset, response, session.dropped - dropped),
    )  # fmt: skip
