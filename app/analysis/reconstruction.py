"""The perceived surface reconstructed from the settings (Koenderink, van Doorn and Kappers
1992): a triangulation of the probes, depth increments from the settings, least squares."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from quadprobe.analysis.trials import AnalysisError
from quadprobe.stimuli.camera import Camera

FloatArray = NDArray[np.float64]


#: Triangles with an edge longer than this multiple of the median edge are dropped (they span
#: a gap in the grid: a fold of the surface, a concave outline, the convex hull's slivers).
MAX_EDGE_FACTOR = 1.6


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


def depth_gradient_orthographic(normal: FloatArray) -> FloatArray:
    """Return (dz / dX, dz / dY) = -(n_x, n_y) / n_z at points with unit normals (N, 2): the
    depth gradient along parallel lines of sight (orthographic scenes)."""
    nz = normal[:, 2]
    if np.any(nz == 0):
        raise AnalysisError("a normal is perpendicular to its line of sight: no depth gradient")
    out: FloatArray = -normal[:, :2] / nz[:, None]
    return out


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
    """Return the reconstruction of one participant's main trials in a scene (None: < 4 probes).

    Perspective: the log depth ln t integrated from the settings, scaled by the true mean
    distance. Orthographic (`camera.orthographic`): the depth z itself, whose gradient along
    parallel rays is -(n_x, n_y) / n_z, in pixels without a scale.
    """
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
    if camera.orthographic:
        z_perc, per_tri = integrate_depth(xy, depth_gradient_orthographic(resp), tri)
        z_true = z - z.mean()
        zbar = 1.0  # relief in pixels as it is
    else:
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
        affine=np.asarray(coef, dtype=np.float64), affine_r2=_r2(z_perc, fit),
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
