"""Analysis of gauge settings: per-trial errors, summaries, plots, and surface reconstruction.

Errors per trial (view convention: slant from the line of sight, tilt in the picture plane):

* the angular error between the set and the true normal (degrees, atan2 form);
* the signed slant error, set minus true;
* the tilt error, set minus true, wrapped into (-180, 180]; undefined where either slant is 0.

Summaries (practice trials excluded) per probe, per scene, per participant and per participant
and scene: means and SDs (circular mean and circular SD, sqrt(-2 ln R), for tilt), and the
correlation and regression slope of set against true slant.

Reconstruction (Koenderink, van Doorn and Kappers 1992) for each participant and scene: the
probe positions are triangulated (Delaunay, keeping triangles whose centre shows the surface and
whose edges are not much longer than the grid's spacing), each edge gets the depth increment the
settings imply, and the depths follow by least squares with their mean fixed at 0. Depth is
integrated as log distance along the line of sight, which is exact under perspective: on the
ray p = t (X, Y, z_p) through screen point (X, Y) a surface with unit normal n has
d ln t / dX = -n_x / (n . d) and d ln t / dY = -n_y / (n . d). Depths are reported as relief in
pixels at the scene's true mean distance, zbar (ln t - mean ln t), for the settings and for the
true points alike, so both share one unit. The edge residuals of the fit, per triangle, are the
consistency map: how far the settings are from being the gradients of any surface.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from quadprobe.config import ConfigError, Experiment, build_experiment, build_experiment_text
from quadprobe.ids import PARTICIPANT_PATTERN, ROW_ID, SAFE_ID
from quadprobe.markdown import markdown_table
from quadprobe.session.gauge import normal_outline
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.orientation import angle_between_deg
from quadprobe.stimuli.reference import GBuffer, render_gbuffer

FloatArray = NDArray[np.float64]

#: Columns every trial CSV must have for the analysis.
REQUIRED = (
    "participant", "session", "scene_id", "probe_id", "practice", "probe_x_px", "probe_y_px",
    "true_normal_x", "true_normal_y", "true_normal_z", "true_slant_deg", "true_tilt_deg",
    "response_normal_x", "response_normal_y", "response_normal_z", "response_slant_deg",
    "response_tilt_deg", "config_sha256",
)  # fmt: skip
#: Triangles with an edge longer than this multiple of the median edge are dropped (they span
#: a gap in the grid: a fold of the surface, a concave outline, the convex hull's slivers).
MAX_EDGE_FACTOR = 1.6


class AnalysisError(ValueError):
    """Input the analysis cannot use: a missing file, a CSV that is not a trial file."""


# --------------------------------------------------------------------------------------------
# Trials and per-trial errors
# --------------------------------------------------------------------------------------------


#: Columns that must hold numbers in every row.
_NUMERIC = tuple(c for c in REQUIRED if c not in ("participant", "scene_id", "probe_id",
                                                   "practice", "config_sha256"))  # fmt: skip
#: Id columns and the pattern each must follow (no cell may start a spreadsheet formula).
_IDS = {"participant": PARTICIPANT_PATTERN, "scene_id": SAFE_ID, "probe_id": ROW_ID}


def _check_cells(df: pd.DataFrame, path: Path) -> None:
    """Raise AnalysisError naming the first cell that is not what its column holds."""
    for col in _NUMERIC:
        values = pd.to_numeric(df[col], errors="coerce")
        bad = values.isna() & df[col].notna()
        bad |= ~np.isfinite(values.fillna(0.0).to_numpy(np.float64))
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise AnalysisError(
                f"{path}:{i + 2}: {col}: {df[col].iloc[i]!r} is not a finite number"
            )
        df[col] = values
    practice = df["practice"].astype(str).str.lower()
    bad = ~practice.isin(["true", "false"])
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise AnalysisError(
            f"{path}:{i + 2}: practice: {df['practice'].iloc[i]!r} is not true or false"
        )
    df["practice"] = practice.eq("true")
    for col, pattern in _IDS.items():
        ok = df[col].astype(str).str.fullmatch(pattern[1:-1]) & df[col].notna()
        if not ok.all():
            i = int(np.flatnonzero(~ok.to_numpy())[0])
            raise AnalysisError(
                f"{path}:{i + 2}: {col}: {df[col].iloc[i]!r} is not an id quadprobe writes "
                "(letters, digits, '_', '.', '-', starting with a letter or digit)"
            )


def load_trials(paths: Sequence[Path], notes: list[str] | None = None) -> pd.DataFrame:
    """Return the trials of one or more session CSVs, with a `source` column naming the file.

    A file named twice is read once (noted in `notes`); two files holding the same session
    (participant, session and configuration) are refused, as are files without trials,
    cells that are not numbers where numbers belong, and ids that are not quadprobe's.
    """
    if not paths:
        raise AnalysisError("no trial CSV given")
    frames = []
    seen: list[Path] = []
    sessions: dict[tuple[str, str, str], Path] = {}
    for path in paths:
        if path.is_dir():
            raise AnalysisError(f"{path}: is a folder, not a trial CSV")
        if not path.is_file():
            raise AnalysisError(f"{path}: no such file")
        twice = next((p for p in seen if p.samefile(path)), None)
        if twice is not None:
            if notes is not None:
                notes.append(f"{path} is {twice}, given twice: its trials are counted once")
            continue
        seen.append(path)
        try:
            df = pd.read_csv(path, dtype=str, keep_default_na=False, na_values=[""])
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise AnalysisError(f"{path}: not a CSV file: {exc}") from None
        missing = [c for c in REQUIRED if c not in df.columns]
        if missing:
            raise AnalysisError(
                f"{path}: not a quadprobe trial file: missing column(s) {', '.join(missing)}"
            )
        if df.empty:
            raise AnalysisError(f"{path}: holds no trials (only its header)")
        _check_cells(df, path)
        for key, _ in df.groupby(["participant", "session", "config_sha256"]):
            ident = (str(key[0]), str(key[1]), str(key[2]))
            if ident in sessions:
                raise AnalysisError(
                    f"{path} and {sessions[ident]} both hold session {ident[1]} of participant "
                    f"{ident[0]} (configuration {ident[2][:12]}): analyse one of them"
                )
            sessions[ident] = path
        numeric = [c for c in df.columns if c not in _IDS and c not in (
            "practice", "config_sha256", "experiment", "timestamp_utc")]  # fmt: skip
        for col in numeric:
            if col not in _NUMERIC:
                df[col] = pd.to_numeric(df[col], errors="coerce")
        df["source"] = str(path)
        frames.append(df)
    out = pd.concat(frames, ignore_index=True)
    if not (~out["practice"]).any():
        raise AnalysisError(
            f"{', '.join(str(p) for p in seen)}: every trial is a practice trial; "
            "nothing to analyse"
        )
    return out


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


def _group_stats(g: pd.DataFrame) -> dict[str, float]:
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
            row.update(_group_stats(g))
            rows.append(row)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------
# Reconstruction
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Reconstruction:
    """The perceived and true depth of one participant's settings in one scene."""

    participant: str
    scene_id: str
    probe_ids: list[str]
    xy: FloatArray  # (N, 2) screen X right, Y up, from the optical axis (px)
    image_xy: FloatArray  # (N, 2) image coordinates
    triangles: NDArray[np.int64]  # (M, 3)
    z_true: FloatArray  # (N,) relief (px), mean 0
    z_perc: FloatArray  # (N,) relief (px), mean 0
    triangle_residual: FloatArray  # (M,) RMS edge residual of each triangle (px)
    n_dropped: int
    slope: float
    intercept: float
    r2: float
    affine: FloatArray  # a, b, c, d of z_perc = a z_true + b + c X + d Y
    affine_r2: float
    residual_sd: float
    consistency_rms: float


def log_depth_gradient(normal: FloatArray, xy: FloatArray, z_p: float) -> FloatArray:
    """Return (d ln t / dX, d ln t / dY) at screen points with unit normals (N, 2)."""
    d = np.column_stack([xy[:, 0], xy[:, 1], np.full(len(xy), z_p)])
    nd = np.sum(normal * d, axis=1)
    if np.any(nd == 0):
        raise AnalysisError("a normal is perpendicular to its line of sight: no depth gradient")
    out: FloatArray = -normal[:, :2] / nd[:, None]
    return out


def triangulate(xy: FloatArray, keep: Any = None) -> NDArray[np.int64]:
    """Return the Delaunay triangles of points that do not span a gap in the grid.

    `keep(centroids) -> bool array`, when given, also drops triangles whose centre is off the
    surface (a concave outline).
    """
    from scipy.spatial import Delaunay

    if len(xy) < 3:
        return np.zeros((0, 3), dtype=np.int64)
    tri = Delaunay(xy).simplices.astype(np.int64)
    edges = np.stack([xy[tri[:, 1]] - xy[tri[:, 0]], xy[tri[:, 2]] - xy[tri[:, 1]],
                      xy[tri[:, 0]] - xy[tri[:, 2]]], axis=1)  # fmt: skip
    lengths = np.linalg.norm(edges, axis=2)
    ok = lengths.max(axis=1) <= MAX_EDGE_FACTOR * np.median(lengths)
    if keep is not None:
        ok &= keep(xy[tri].mean(axis=1))
    kept: NDArray[np.int64] = tri[ok]
    return kept


def _largest_component(n: int, tri: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Return the vertices of the largest edge-connected component of a triangulation."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if len(tri) == 0:
        return np.zeros(n, dtype=bool)
    i = np.concatenate([tri[:, 0], tri[:, 1], tri[:, 2]])
    j = np.concatenate([tri[:, 1], tri[:, 2], tri[:, 0]])
    graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    used = np.zeros(n, dtype=bool)
    used[tri.ravel()] = True
    counts = np.bincount(labels[used], minlength=labels.max() + 1)
    largest: NDArray[np.bool_] = used & (labels == int(np.argmax(counts)))
    return largest


def integrate_depth(
    xy: FloatArray, grad: FloatArray, tri: NDArray[np.int64]
) -> tuple[FloatArray, FloatArray]:
    """Return log depths (mean 0) fitted to the edge increments, and each triangle's residual.

    Each edge (i, j) asks for L_j - L_i = (g_i + g_j) / 2 . (x_j - x_i) (trapezoid rule); the
    least-squares solution with mean 0 is unique on a connected triangulation.
    """
    n = len(xy)
    if len(tri) == 0 or len(np.unique(tri)) != n:
        raise AnalysisError("every point must belong to a triangle of the triangulation")
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    delta = np.sum(0.5 * (grad[e[:, 0]] + grad[e[:, 1]]) * (xy[e[:, 1]] - xy[e[:, 0]]), axis=1)
    A = np.zeros((len(e) + 1, n))
    A[np.arange(len(e)), e[:, 1]] = 1.0
    A[np.arange(len(e)), e[:, 0]] = -1.0
    A[-1, :] = 1.0  # the mean is fixed at 0
    rhs = np.concatenate([delta, [0.0]])
    L, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    resid = (L[e[:, 1]] - L[e[:, 0]]) - delta
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(e)}
    per_tri = np.empty(len(tri))
    for m, t in enumerate(tri):
        ks = [index[(min(int(t[a]), int(t[b])), max(int(t[a]), int(t[b])))]
              for a, b in ((0, 1), (1, 2), (2, 0))]  # fmt: skip
        per_tri[m] = math.sqrt(float(np.mean(resid[ks] ** 2)))
    return L - L.mean(), per_tri


def _r2(y: FloatArray, fit: FloatArray) -> float:
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - float(np.sum((y - fit) ** 2)) / ss_tot if ss_tot > 0 else math.nan


def reconstruct(group: pd.DataFrame, camera: Camera, keep: Any = None) -> Reconstruction | None:
    """Return the reconstruction of one participant's main trials in a scene (None: < 4 probes)."""
    main = group[~group["practice"]]
    if "true_point_z_px" not in main.columns or main["true_point_z_px"].isna().any():
        raise AnalysisError("the trials have no true_point_z_px column (the true depth)")
    per = main.groupby("probe_id", sort=True)
    ids = list(per.groups)
    if len(ids) < 4:
        return None
    resp = np.array(per[["response_normal_x", "response_normal_y", "response_normal_z"]].mean())
    resp = resp / np.linalg.norm(resp, axis=1, keepdims=True)  # mean setting: the mean unit vector
    true_n = per[["true_normal_x", "true_normal_y", "true_normal_z"]].first().to_numpy()
    img = per[["probe_x_px", "probe_y_px"]].first().to_numpy(np.float64)
    z = per["true_point_z_px"].first().to_numpy(np.float64)
    cx, cy = camera.axis_px
    xy = np.column_stack([img[:, 0] - cx, cy - img[:, 1]])
    tri_all = triangulate(img, keep)
    used = _largest_component(len(ids), tri_all)
    if used.sum() < 4:
        return None
    new_index = -np.ones(len(ids), dtype=np.int64)
    new_index[used] = np.arange(int(used.sum()))
    tri = new_index[tri_all]
    tri = tri[np.all(tri >= 0, axis=1)]
    xy, img, z, resp, true_n = xy[used], img[used], z[used], resp[used], true_n[used]
    L, per_tri = integrate_depth(xy, log_depth_gradient(resp, xy, camera.z_p), tri)
    zbar = float(np.exp(np.mean(np.log(z))))  # the true mean distance sets the unit
    z_perc = zbar * L
    z_true = zbar * (np.log(z) - np.mean(np.log(z)))
    a, b = np.polyfit(z_true, z_perc, 1)
    r2 = _r2(z_perc, a * z_true + b)
    X = np.column_stack([z_true, np.ones(len(z)), xy[:, 0], xy[:, 1]])
    coef, *_ = np.linalg.lstsq(X, z_perc, rcond=None)
    fit = X @ coef
    dof = max(1, len(z) - 4)
    return Reconstruction(
        participant=str(main["participant"].iloc[0]), scene_id=str(main["scene_id"].iloc[0]),
        probe_ids=[ids[k] for k in np.nonzero(used)[0]], xy=xy, image_xy=img, triangles=tri,
        z_true=z_true, z_perc=z_perc, triangle_residual=per_tri * zbar,
        n_dropped=len(ids) - int(used.sum()), slope=float(a), intercept=float(b), r2=r2,
        affine=coef, affine_r2=_r2(z_perc, fit),
        residual_sd=math.sqrt(float(np.sum((z_perc - fit) ** 2)) / dof),
        consistency_rms=float(math.sqrt(np.mean(per_tri**2))) * zbar if len(per_tri) else 0.0,
    )  # fmt: skip


#: Columns of reconstruction.csv, in order.
RECON_COLUMNS = [
    "participant", "scene_id", "n_probes", "n_dropped", "n_triangles", "slope", "intercept_px",
    "r2", "affine_slope", "affine_x_per_px", "affine_y_per_px", "affine_r2", "residual_sd",
    "consistency_rms_px",
]  # fmt: skip


def reconstruction_row(rec: Reconstruction) -> dict[str, Any]:
    return {
        "participant": rec.participant, "scene_id": rec.scene_id, "n_probes": len(rec.probe_ids),
        "n_dropped": rec.n_dropped, "n_triangles": len(rec.triangles), "slope": rec.slope,
        "intercept_px": rec.intercept, "r2": rec.r2, "affine_slope": float(rec.affine[0]),
        "affine_x_per_px": float(rec.affine[2]), "affine_y_per_px": float(rec.affine[3]),
        "affine_r2": rec.affine_r2, "residual_sd": rec.residual_sd,
        "consistency_rms_px": rec.consistency_rms,
    }  # fmt: skip


# --------------------------------------------------------------------------------------------
# The experiment behind a CSV (for the display geometry, the surface mask and the images)
# --------------------------------------------------------------------------------------------


def experiment_of(csv_path: Path, sha: str) -> tuple[Experiment | None, str]:
    """Return the experiment a session CSV was recorded with, from its JSON sidecar.

    The sidecar names the configuration file and holds its text; the file is used when its
    hash still matches, else the text (relative calibration paths resolved from the file's
    folder). Returns (None, why) when neither works.
    """
    side = csv_path.with_suffix(".json")
    if not side.is_file():
        return None, f"{csv_path}: no sidecar {side.name}"
    try:
        info = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        return None, f"{side}: unreadable sidecar: {exc}"
    cfg = Path(str(info.get("config_file", "")))
    try:
        if cfg.is_file() and hashlib.sha256(cfg.read_bytes()).hexdigest() == sha:
            return build_experiment(cfg, resolve=False)[0], ""
        text = info.get("config")
        if isinstance(text, str) and hashlib.sha256(text.encode("utf-8")).hexdigest() == sha:
            folder = cfg.parent if cfg.parent.is_dir() else side.parent
            exp, _ = build_experiment_text(text, source=side, base_dir=folder, resolve=False)
            return exp, ""
    except ConfigError as exc:
        return None, f"{side}: its configuration no longer builds: {'; '.join(exc.problems)}"
    except OSError as exc:
        return None, f"{side}: {exc}"
    return None, f"{side}: neither {cfg} nor the stored configuration matches sha256 {sha[:12]}"


def surface_mask_test(g: GBuffer) -> Any:
    """Return keep(image points) -> whether each shows a surface in a scene's G-buffer."""
    hit = g.full("hit")
    h, w = hit.shape

    def keep(pts: FloatArray) -> NDArray[np.bool_]:
        i = np.clip(np.floor(pts[:, 0]).astype(int), 0, w - 1)
        j = np.clip(np.floor(pts[:, 1]).astype(int), 0, h - 1)
        out: NDArray[np.bool_] = hit[j, i]
        return out

    return keep


# --------------------------------------------------------------------------------------------
# Plots
# --------------------------------------------------------------------------------------------


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_slant(trials: pd.DataFrame, path: Path) -> None:
    """Set against true slant, one panel per scene, with the identity and the fitted line."""
    plt = _pyplot()
    main = trials[~trials["practice"]]
    scenes = sorted(main["scene_id"].unique())
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.2 * len(scenes), 4.0), squeeze=False)
    for ax, scene in zip(axes[0], scenes, strict=True):
        g = main[main["scene_id"] == scene]
        for participant, gp in g.groupby("participant"):
            ax.scatter(gp["true_slant_deg"], gp["response_slant_deg"], s=10, alpha=0.6,
                       label=str(participant))  # fmt: skip
        ax.plot([0, 90], [0, 90], "k--", lw=0.8, label="veridical")
        stats = _group_stats(g)
        if math.isfinite(stats["slant_slope"]):
            a, b = np.polyfit(g["true_slant_deg"], g["response_slant_deg"], 1)
            ax.plot([0, 90], [b, a * 90 + b], "r-", lw=1, label=f"fit, slope {a:.2f}")
        ax.set_title(f"{scene}: r = {stats['slant_r']:.2f}", fontsize=10)
        ax.set_xlim(0, 90)
        ax.set_ylim(0, 90)
        ax.set_aspect("equal")
        ax.set_xlabel("true slant (deg)")
        ax.set_ylabel("set slant (deg)")
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_tilt_polar(trials: pd.DataFrame, path: Path) -> None:
    """Tilt errors as a polar histogram (10-degree bins), one panel per scene."""
    plt = _pyplot()
    main = trials[~trials["practice"]]
    scenes = sorted(main["scene_id"].unique())
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.0 * len(scenes), 4.2), squeeze=False,
                             subplot_kw={"projection": "polar"})  # fmt: skip
    edges = np.radians(np.arange(-180, 181, 10))
    for ax, scene in zip(axes[0], scenes, strict=True):
        err = main.loc[main["scene_id"] == scene, "tilt_error_deg"].to_numpy(np.float64)
        err = err[np.isfinite(err)]
        counts, _ = np.histogram(np.radians(err), bins=edges)
        ax.bar(edges[:-1], counts, width=np.diff(edges), align="edge", color="tab:blue",
               edgecolor="white", alpha=0.8)  # fmt: skip
        ax.set_title(f"{scene}: tilt error, circular mean {circular_mean_deg(err):.1f}, "
                     f"SD {circular_sd_deg(err):.1f} deg", fontsize=9)  # fmt: skip
        # zero error at the top; positive (the set tilt turned counter-clockwise on the screen,
        # as tilt is counted) to the left
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(1)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def stimulus_image(exp: Experiment, g: GBuffer) -> NDArray[np.uint8]:
    """Return a scene's reference G-buffer as the display shows it (8-bit codes)."""
    lum = g.full("luminance").astype(np.float64)
    codes = np.asarray(exp.encoding.shader_code(lum.ravel()), dtype=np.uint8)
    return codes.reshape(lum.shape)


def plot_needles(
    trials: pd.DataFrame,
    exp: Experiment,
    scene_id: str,
    g: GBuffer,
    path: Path,
    radius_px: float = 18.0,
) -> None:
    """Each probe's true gauge figure and mean setting, drawn over the stimulus, side by side."""
    plt = _pyplot()
    main = trials[(~trials["practice"]) & (trials["scene_id"] == scene_id)]
    per = main.groupby("probe_id")
    img = per[["probe_x_px", "probe_y_px"]].first().to_numpy(np.float64)
    true_n = per[["true_normal_x", "true_normal_y", "true_normal_z"]].first().to_numpy()
    resp = np.array(per[["response_normal_x", "response_normal_y", "response_normal_z"]].mean())
    resp = resp / np.linalg.norm(resp, axis=1, keepdims=True)
    picture = stimulus_image(exp, g)
    cam = exp.camera
    pad = 4 * radius_px
    x0, x1 = max(0.0, img[:, 0].min() - pad), min(cam.width, img[:, 0].max() + pad)
    y0, y1 = max(0.0, img[:, 1].min() - pad), min(cam.height, img[:, 1].max() + pad)
    fig, axes = plt.subplots(1, 2, figsize=(11, 11 * (y1 - y0) / (2 * (x1 - x0)) + 0.8))
    for ax, normals, title, colour in ((axes[0], true_n, "true", "lime"),
                                       (axes[1], resp, "mean setting", "red")):  # fmt: skip
        ax.imshow(picture, cmap="gray", vmin=0, vmax=255, extent=(0, cam.width, cam.height, 0))
        for (px, py), n in zip(img, normals, strict=True):
            point = cam.ray_through_image_point(np.array([px, py]))
            point = point / point[2] * cam.z_p  # on the screen: the gauge's projected shape
            circle, stick = normal_outline(n, point, cam, radius_px)
            ax.plot(*np.vstack([circle, circle[:1]]).T, color=colour, lw=0.8)
            ax.plot(*stick.T, color=colour, lw=1.2)
            ax.plot(px, py, ".", color=colour, ms=2)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y1, y0)
        ax.set_title(f"{scene_id}: {title} ({len(img)} probes)", fontsize=10)
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_reconstruction(rec: Reconstruction, path: Path) -> None:
    """True and perceived relief, the consistency map, and perceived against true depth."""
    plt = _pyplot()
    from matplotlib.tri import Triangulation

    tri = Triangulation(rec.image_xy[:, 0], rec.image_xy[:, 1], rec.triangles)
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.2))
    lim = float(max(np.abs(rec.z_true).max(), np.abs(rec.z_perc).max()))
    for ax, z, title in ((axes[0], rec.z_true, "true relief"),
                         (axes[1], rec.z_perc, "perceived relief")):  # fmt: skip
        m = ax.tripcolor(tri, z, shading="gouraud", cmap="viridis", vmin=-lim, vmax=lim)
        ax.triplot(tri, color="white", lw=0.3, alpha=0.5)
        ax.set_title(f"{title} (px; far = positive)", fontsize=9)
        fig.colorbar(m, ax=ax, shrink=0.8)
    m = axes[2].tripcolor(tri, facecolors=rec.triangle_residual, cmap="magma")
    axes[2].set_title(f"consistency: RMS edge residual (px), overall {rec.consistency_rms:.2f}",
                      fontsize=9)  # fmt: skip
    fig.colorbar(m, ax=axes[2], shrink=0.8)
    for ax in axes[:3]:
        ax.set_aspect("equal")
        ax.invert_yaxis()
        ax.set_xticks([])
        ax.set_yticks([])
    ax = axes[3]
    ax.scatter(rec.z_true, rec.z_perc, s=12)
    zz = np.array([rec.z_true.min(), rec.z_true.max()])
    ax.plot(zz, zz, "k--", lw=0.8, label="veridical")
    ax.plot(zz, rec.slope * zz + rec.intercept, "r-", lw=1,
            label=f"slope {rec.slope:.2f}, R2 {rec.r2:.3f}")  # fmt: skip
    ax.set_xlabel("true relief (px)")
    ax.set_ylabel("perceived relief (px)")
    ax.set_title(f"affine R2 {rec.affine_r2:.3f}, residual SD {rec.residual_sd:.2f} px",
                 fontsize=9)  # fmt: skip
    ax.legend(fontsize=7)
    fig.suptitle(f"{rec.participant}, {rec.scene_id}: {len(rec.probe_ids)} probes, "
                 f"{len(rec.triangles)} triangles", fontsize=10)  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------------------------
# The whole analysis
# --------------------------------------------------------------------------------------------


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return "-" if math.isnan(x) else f"{x:.3g}"
    return str(x)


def _md_table(df: pd.DataFrame, cols: list[str]) -> list[str]:
    rows = [[_fmt(r[c]) for c in cols] for _, r in df.iterrows()]
    return markdown_table(cols, rows, left_columns=len(cols))


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


@dataclass(frozen=True)
class AnalysisResult:
    """What `analyze` wrote and found."""

    files: list[Path]
    notes: list[str]
    summary: pd.DataFrame
    reconstruction: pd.DataFrame


def analyze(paths: Sequence[Path], out: Path, experiment: Path | None = None) -> AnalysisResult:
    """Analyse trial CSVs into `out`; return the files written, the notes and the tables."""
    notes: list[str] = []
    trials = trial_errors(load_trials(paths, notes))
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    # the experiment of each configuration hash (display geometry, masks, images)
    experiments: dict[str, Experiment] = {}
    if experiment is not None:
        given = build_experiment(experiment, resolve=False)[0]
        for sha in trials["config_sha256"].unique():
            experiments[str(sha)] = given
    else:
        for (source, sha), _ in trials.groupby(["source", "config_sha256"]):
            if sha in experiments:
                continue
            exp_or_none, why = experiment_of(Path(str(source)), str(sha))
            if exp_or_none is None:
                notes.append(f"no experiment for {source} ({why}); pass --experiment EXP.yaml "
                             "for needle maps and reconstructions")  # fmt: skip
            else:
                experiments[str(sha)] = exp_or_none
    trials.drop(columns=["source"]).to_csv(out / "trials.csv", index=False)
    written.append(out / "trials.csv")
    summary = summarise(trials)
    summary.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    written.append(out / "summary.csv")
    plot_slant(trials, out / "slant.png")
    plot_tilt_polar(trials, out / "tilt_error_polar.png")
    written += [out / "slant.png", out / "tilt_error_polar.png"]
    recs: list[Reconstruction] = []
    for (sha, scene_id), g in trials.groupby(["config_sha256", "scene_id"], sort=True):
        exp = experiments.get(str(sha))
        if exp is None or str(scene_id) not in exp.scenes:
            continue
        path = out / f"needles_{_safe(str(scene_id))}.png"
        g_ref = render_gbuffer(exp.scenes[str(scene_id)], exp.camera)
        plot_needles(trials[trials["config_sha256"] == sha], exp, str(scene_id), g_ref, path)
        written.append(path)
        keep = surface_mask_test(g_ref)
        for participant, gp in g.groupby("participant", sort=True):
            try:
                rec = reconstruct(gp, exp.camera, keep)
            except AnalysisError as exc:  # e.g. a CSV written before true points were recorded
                notes.append(f"{participant}, {scene_id}: no reconstruction: {exc}")
                continue
            if rec is None:
                notes.append(f"{participant}, {scene_id}: fewer than 4 connected probes; "
                             "no reconstruction")  # fmt: skip
                continue
            recs.append(rec)
            path = out / f"reconstruction_{_safe(str(participant))}_{_safe(str(scene_id))}.png"
            plot_reconstruction(rec, path)
            written.append(path)
    recon = pd.DataFrame([reconstruction_row(r) for r in recs], columns=RECON_COLUMNS)
    recon.to_csv(out / "reconstruction.csv", index=False, float_format="%.6g")
    written.append(out / "reconstruction.csv")
    report = _report(trials, summary, recon, written, notes, out)
    (out / "report.md").write_text(report + "\n", encoding="utf-8")
    written.append(out / "report.md")
    return AnalysisResult(files=written, notes=notes, summary=summary, reconstruction=recon)


def _report(
    trials: pd.DataFrame, summary: pd.DataFrame, recon: pd.DataFrame, written: list[Path],
    notes: list[str], out: Path,
) -> str:  # fmt: skip
    n_prac = int(trials["practice"].sum())
    parts = sorted(trials["participant"].unique())
    lines = [
        "# quadprobe analysis", "",
        f"{len(trials) - n_prac} main trials ({n_prac} practice trials excluded) from "
        f"{trials['source'].nunique()} file(s), participant(s) {', '.join(map(str, parts))}.", "",
        "Errors in degrees, view convention: angular error between set and true normal; slant "
        "error = set - true; tilt error = set - true in (-180, 180], circular mean and SD.", "",
    ]  # fmt: skip
    cols = ["participant", "scene_id", "n", "angular_error_mean_deg", "angular_error_sd_deg",
            "slant_error_mean_deg", "slant_error_sd_deg", "tilt_error_mean_deg",
            "tilt_error_sd_deg", "slant_r", "slant_slope"]  # fmt: skip
    lines += ["## Per participant and scene", ""]
    lines += _md_table(summary[summary["level"] == "participant_scene"], cols)
    lines += ["## Per participant", ""]
    lines += _md_table(
        summary[summary["level"] == "participant"], [c for c in cols if c != "scene_id"]
    )
    if len(recon):
        lines += ["## Reconstruction", "",
                  "Relief integrated from the mean settings over a Delaunay triangulation of the "
                  "probes (least squares, mean 0), against the true relief: straight regression "
                  "(slope, R2) and affine regression z_perc = a z_true + b + c x + d y (R2, "
                  "residual SD in px); consistency = RMS edge residual of the fit.",
                  ""]  # fmt: skip
        lines += _md_table(recon, ["participant", "scene_id", "n_probes", "n_triangles", "slope",
                                   "r2", "affine_slope", "affine_r2", "residual_sd",
                                   "consistency_rms_px"])  # fmt: skip
    lines += ["## Files", ""]
    lines += [f"- [{p.name}]({p.name})" for p in written if p.parent == out]
    lines += ["- [report.md](report.md)"]
    for p in written:
        if p.suffix == ".png":
            lines += ["", f"![{p.stem}]({p.name})"]
    if notes:
        lines += ["", "## Notes", "", *[f"- {n}" for n in notes]]
    return "\n".join(lines)
