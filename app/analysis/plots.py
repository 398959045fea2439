"""The analysis figures: set against true slant, tilt errors, needle maps, reconstructions."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from quadprobe.analysis.reconstruction import Reconstruction
from quadprobe.analysis.summaries import circular_mean_deg, circular_sd_deg, group_stats
from quadprobe.config import Experiment
from quadprobe.reports import pyplot
from quadprobe.session.gauge import normal_outline
from quadprobe.stimuli.gbuffer import GBuffer

FloatArray = NDArray[np.float64]


def plot_slant(trials: pd.DataFrame, path: Path) -> None:
    """Set against true slant, one panel per scene, with the identity and the fitted line."""
    plt = pyplot()
    main = trials[~trials["practice"]]
    scenes = sorted(main["scene_id"].unique())
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.2 * len(scenes), 4.0), squeeze=False)
    for ax, scene in zip(axes[0], scenes, strict=True):
        g = main[main["scene_id"] == scene]
        for participant, gp in g.groupby("participant"):
            ax.scatter(gp["true_slant_deg"], gp["response_slant_deg"], s=10, alpha=0.6,
                       label=str(participant))  # fmt: skip
        ax.plot([0, 90], [0, 90], "k--", lw=0.8, label="veridical")
        stats = group_stats(g)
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
    plt = pyplot()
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
    plt = pyplot()
    main = trials[(~trials["practice"]) & (trials["scene_id"] == scene_id)]
    per = main.groupby("probe_id")
    img = per[["probe_x_px", "probe_y_px"]].first().to_numpy(np.float64)
    true_n = per[["true_normal_x", "true_normal_y", "true_normal_z"]].first().to_numpy()
    resp = np.array(per[["response_normal_x", "response_normal_y", "response_normal_z"]].mean())
    resp = resp / np.linalg.norm(resp, axis=1, keepdims=True)
    picture = stimulus_image(exp, g)
    # the view the probes are given in (an eye's screen in stereo), in the scene's projection
    cam = exp.scenes[scene_id].camera_of(exp.view_camera)
    pad = 4 * radius_px
    x0, x1 = max(0.0, img[:, 0].min() - pad), min(cam.width, img[:, 0].max() + pad)
    y0, y1 = max(0.0, img[:, 1].min() - pad), min(cam.height, img[:, 1].max() + pad)
    fig, axes = plt.subplots(1, 2, figsize=(11, 11 * (y1 - y0) / (2 * (x1 - x0)) + 0.8))
    for ax, normals, title, colour in ((axes[0], true_n, "true", "lime"),
                                       (axes[1], resp, "mean setting", "red")):  # fmt: skip
        ax.imshow(picture, cmap="gray", vmin=0, vmax=255, extent=(0, cam.width, cam.height, 0))
        for (px, py), n in zip(img, normals, strict=True):
            # on the screen: the gauge's projected shape
            point = cam.point_on_ray(np.array([px, py]), np.array(1.0))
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
    plt = pyplot()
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
