"""Per-trial errors (angular, slant, tilt) and summaries per probe, scene and participant,
with circular statistics for tilt."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from quadprobe.stimuli.orientation import angle_between_deg

FloatArray = NDArray[np.float64]


def wrap180(deg: Any) -> Any:
    """Return angles wrapped into (-180, 180] degrees (NaN stays NaN)."""
    x = np.asarray(deg, dtype=np.float64)
    w = np.mod(x + 180.0, 360.0) - 180.0
    w = np.where(w == -180.0, 180.0, w)
    return w if w.ndim else float(w)


def trial_errors(df: pd.DataFrame) -> pd.DataFrame:
    """Return the trials with angular_error_deg, slant_error_deg and tilt_error_deg."""
    out = df.copy()
    true = out[["true_normal_x", "true_normal_y", "true_normal_z"]].to_numpy(np.float64)
    resp = out[["response_normal_x", "response_normal_y", "response_normal_z"]].to_numpy(np.float64)
    out["angular_error_deg"] = angle_between_deg(true, resp)
    out["slant_error_deg"] = out["response_slant_deg"] - out["true_slant_deg"]
    out["tilt_error_deg"] = wrap180(out["response_tilt_deg"] - out["true_tilt_deg"])
    return out


def circular_mean_deg(deg: Any) -> float:
    """Return the circular mean in (-180, 180] of angles in degrees (NaN ignored)."""
    x = np.radians(np.asarray(deg, dtype=np.float64))
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan
    return float(wrap180(math.degrees(math.atan2(np.mean(np.sin(x)), np.mean(np.cos(x))))))


def circular_sd_deg(deg: Any) -> float:
    """Return the circular standard deviation sqrt(-2 ln R) in degrees (NaN ignored)."""
    x = np.radians(np.asarray(deg, dtype=np.float64))
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan
    # R can exceed 1 by a rounding error when every angle is equal
    r = min(1.0, math.hypot(float(np.mean(np.sin(x))), float(np.mean(np.cos(x)))))
    return math.degrees(math.sqrt(-2.0 * math.log(r))) if r > 0 else math.inf


def _sd(v: Any) -> float:
    """Return the sample standard deviation (NaN for fewer than two values)."""
    x = np.asarray(v, dtype=np.float64)
    return float(np.std(x, ddof=1)) if x.size > 1 else math.nan


def group_stats(g: pd.DataFrame) -> dict[str, float]:
    true_s, resp_s = g["true_slant_deg"].to_numpy(), g["response_slant_deg"].to_numpy()
    r = slope = math.nan
    if len(g) >= 3 and np.ptp(true_s) > 0 and np.ptp(resp_s) > 0:
        r = float(np.corrcoef(true_s, resp_s)[0, 1])
        slope = float(np.polyfit(true_s, resp_s, 1)[0])
    return {
        "n": len(g),
        "angular_error_mean_deg": float(g["angular_error_deg"].mean()),
        "angular_error_sd_deg": _sd(g["angular_error_deg"]),
        "slant_error_mean_deg": float(g["slant_error_deg"].mean()),
        "slant_error_sd_deg": _sd(g["slant_error_deg"]),
        "tilt_error_mean_deg": circular_mean_deg(g["tilt_error_deg"]),
        "tilt_error_sd_deg": circular_sd_deg(g["tilt_error_deg"]),
        "true_slant_mean_deg": float(np.mean(true_s)),
        "response_slant_mean_deg": float(np.mean(resp_s)),
        "slant_r": r,
        "slant_slope": slope,
    }


LEVELS = {
    "probe": ["scene_id", "probe_id"],
    "scene": ["scene_id"],
    "participant": ["participant"],
    "participant_scene": ["participant", "scene_id"],
}


def summarise(trials: pd.DataFrame) -> pd.DataFrame:
    """Return the summary rows of the main (non-practice) trials at every level of `LEVELS`."""
    main = trials[~trials["practice"]]
    rows = []
    for level, keys in LEVELS.items():
        for key, g in main.groupby(keys, sort=True):
            values = key if isinstance(key, tuple) else (key,)
            row: dict[str, Any] = {
                "level": level,
                "participant": "",
                "scene_id": "",
                "probe_id": "",
            }
            row.update(dict(zip(keys, values, strict=True)))
            row.update(group_stats(g))
            rows.append(row)
    return pd.DataFrame(rows)
