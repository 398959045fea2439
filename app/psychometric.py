"""The psychometric function of two-interval slant discrimination: QUEST+ procedures over it,
its maximum-likelihood fit, the Fisher information of a trial, and simulated runs.

P(the comparison is chosen) = lapse/2 + (1 - lapse) Phi((d - mu) / sigma) at difference d;
the procedures (`questplus`, minimum expected entropy) assume lapse/2 = `QP_LAPSE` on each side,
the fit frees the lapse. Pure numerics (NumPy, SciPy, questplus): the session runs the
procedures, the analysis fits, the bench simulates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Phi^-1(0.75): a just-noticeable difference (75 % from the 50 % point) is this times sigma.
JND_PER_SIGMA = 0.6744897501960817
#: The lapse on each side that the procedures' model assumes.
QP_LAPSE = 0.02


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
