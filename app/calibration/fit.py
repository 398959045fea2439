"""Models of a display channel's luminance against its code value, fitted to measurements and
chosen by cross-validation.

Codes V are normalised (0..1). The gamma forms are PsychoPy's three (its `GammaCalculator`
equations 1, 2 and 4), fitted by least squares on relative errors (each residual over the
measured luminance, floored at 1 % of the maximum: a meter's noise grows with the luminance,
and an absolute fit would sacrifice the dim end to the bright one), with gamma bounded to
0.5..6 (wider than PsychoPy's 0.8..5, which a display can reach the edge of):

    gamma_1:  L = a + (k V)^gamma
    gamma_2:  L = (a + k V)^gamma
    gamma_4:  L = a + (b + k V)^gamma

and two that follow the measurements themselves: `spline`, the monotone cubic (PCHIP) through
them, and `table`, straight lines between them. Each model's cross-validated error is the RMS
of leave-one-out predictions at the interior levels (the ends stay: the interpolants cannot
extrapolate), each error taken relative to the measured luminance with a floor of 1 % of the
maximum (so that the dim end, where an error shows most, counts as much as the bright end);
the model with the least is chosen, and its table of 256 codes written.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
MODELS = ("gamma_1", "gamma_2", "gamma_4", "spline", "table")
#: Gamma's bounds in the fits.
GAMMA_BOUNDS = (0.5, 6.0)


@dataclass(frozen=True)
class Fit:
    """A model fitted to one channel's measurements."""

    model: str
    #: the fitted parameters (a gamma form's a, k, gamma, b), empty for the interpolants
    params: dict[str, float]
    #: the RMS of the leave-one-out prediction errors at the interior levels, each relative to
    #: the measured luminance (floor: 1 % of the maximum)
    cv_rms_relative: float
    #: the RMS of the fit's residuals at every level (cd/m^2)
    rms_cd_m2: float
    predict: Callable[[FloatArray], FloatArray]

    def table(self, codes: int = 256) -> FloatArray:
        """Return the luminance at every code 0..codes-1, made strictly increasing (a step of
        1e-9 of the maximum where the model is flat), as `display.calibration` needs."""
        lum = np.asarray(self.predict(np.arange(codes) / (codes - 1)), dtype=np.float64)
        lum = np.maximum.accumulate(np.maximum(lum, 0.0))
        step = 1e-9 * max(float(lum[-1]), 1e-12)
        for i in range(1, codes):
            if lum[i] <= lum[i - 1]:
                lum[i] = lum[i - 1] + step
        return lum


Predictor = Callable[[FloatArray], FloatArray]


def _gamma_fit(model: str, v: FloatArray, lum: FloatArray) -> tuple[dict[str, float], Predictor]:
    from scipy.optimize import least_squares

    lo_l, hi_l = float(lum.min()), float(lum.max())
    span = max(hi_l - lo_l, 1e-9)

    def curve(p: FloatArray, x: FloatArray) -> FloatArray:
        if model == "gamma_1":
            a, k, g = p
            return np.asarray(a + np.power(np.maximum(k * x, 0.0), g))
        if model == "gamma_2":
            a, k, g = p
            return np.asarray(np.power(np.maximum(a + k * x, 0.0), g))
        a, k, g, b = p
        return np.asarray(a + np.power(np.maximum(b + k * x, 0.0), g))

    g0 = 2.2
    names: tuple[str, ...]
    if model == "gamma_1":
        x0 = [lo_l, span ** (1 / g0), g0]
        bounds = ([-span, 0.0, GAMMA_BOUNDS[0]], [hi_l, np.inf, GAMMA_BOUNDS[1]])
        names = ("a", "k", "gamma")
    elif model == "gamma_2":
        x0 = [max(lo_l, 0.0) ** (1 / g0), hi_l ** (1 / g0) - max(lo_l, 0.0) ** (1 / g0), g0]
        bounds = ([0.0, 0.0, GAMMA_BOUNDS[0]], [np.inf, np.inf, GAMMA_BOUNDS[1]])
        names = ("a", "k", "gamma")
    else:
        x0 = [lo_l, span ** (1 / g0), g0, 0.0]
        bounds = ([-span, 0.0, GAMMA_BOUNDS[0], 0.0], [hi_l, np.inf, GAMMA_BOUNDS[1], np.inf])
        names = ("a", "k", "gamma", "b")
    x0 = [min(max(x, lo), hi) for x, lo, hi in zip(x0, bounds[0], bounds[1], strict=True)]
    scale = np.maximum(lum, 0.01 * hi_l)  # relative errors, floored: the dim end counts too
    res = least_squares(lambda p: (curve(p, v) - lum) / scale, x0, bounds=bounds,
                        x_scale="jac")  # fmt: skip
    p = np.asarray(res.x, dtype=np.float64)
    return dict(zip(names, (float(x) for x in p), strict=True)), lambda x: curve(p, x)


def _interp(model: str, v: FloatArray, lum: FloatArray) -> Predictor:
    if model == "table":
        return lambda x: np.interp(x, v, lum)
    from scipy.interpolate import PchipInterpolator

    mono = np.maximum.accumulate(lum)  # noise can dent a rising curve: it is not a feature
    f = PchipInterpolator(v, mono, extrapolate=True)
    return lambda x: np.asarray(f(np.clip(x, v[0], v[-1])), dtype=np.float64)


def fit_one(model: str, v: FloatArray, lum: FloatArray) -> tuple[dict[str, float], Predictor]:
    """Return a model's parameters and predictor fitted to levels `v` (0..1) and luminances."""
    if model not in MODELS:
        raise ValueError(f"model {model!r}: one of {', '.join(MODELS)}")
    if model.startswith("gamma"):
        return _gamma_fit(model, v, lum)
    return {}, _interp(model, v, lum)


def fit_channel(levels: Sequence[float], luminances: Sequence[float],
                models: Sequence[str] = MODELS) -> list[Fit]:  # fmt: skip
    """Return every model fitted to one channel's measurements, the cross-validated best
    first. `levels` are normalised codes (each once, the ends 0 and 1 among them)."""
    v = np.asarray(levels, dtype=np.float64)
    lum = np.asarray(luminances, dtype=np.float64)
    order = np.argsort(v)
    v, lum = v[order], lum[order]
    if v.size < 5 or np.unique(v).size != v.size or v[0] != 0.0 or v[-1] != 1.0:
        raise ValueError("a channel's fit needs 5 or more distinct levels, 0 and 1 among them")
    fits = []
    for model in models:
        params, predict = fit_one(model, v, lum)
        errors = []
        floor = 0.01 * float(lum.max())
        for i in range(1, v.size - 1):
            keep = np.arange(v.size) != i
            _, f = fit_one(model, v[keep], lum[keep])
            errors.append((float(f(v[i : i + 1])[0]) - float(lum[i])) / max(float(lum[i]), floor))
        cv = math.sqrt(float(np.mean(np.square(errors))))
        rms = math.sqrt(float(np.mean(np.square(predict(v) - lum))))
        fits.append(Fit(model, params, cv, rms, predict))
    return sorted(fits, key=lambda f: f.cv_rms_relative)
