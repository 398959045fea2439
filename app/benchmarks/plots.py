"""The accuracy study's figures: error against time, luminance error, scaling."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from quadprobe.benchmarks.machine import FLOOR


def plot_error_vs_time(rows: list[dict[str, Any]], path: Path, value: str, label: str) -> None:
    """Small multiples, one per scene: `value` (log) against median ms (log), one point per
    method and resolution; meshes joined coarse to fine, so the Pareto front is visible."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    scenes = list(dict.fromkeys(r["scene"] for r in rows if r["scene"] != "scaling egg"))
    ncol = min(4, len(scenes))
    nrow = math.ceil(len(scenes) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.6 * nrow), squeeze=False)
    colours = {"numpy": "tab:blue", "glsl": "tab:red", "mesh": "tab:green"}
    markers = {"robust": "o", "textbook": "x", "aa": "s"}
    for ax, scene in zip(axes.flat, scenes, strict=False):
        sub = [r for r in rows if r["scene"] == scene]
        for r in sub:
            if r["method"] == "glsl-floor":  # no image to compare: its time, as a line
                ax.axvline(r["ms_median"], color="0.5", linestyle=":", linewidth=1.0)
                continue
            if r["family"] == "mesh":
                continue
            y = max(float(r[value]), FLOOR)
            kind = (
                "textbook"
                if "textbook" in r["method"]
                else ("aa" if "-aa" in r["method"] else "robust")
            )
            colour = colours[r["family"]]
            if kind == "textbook":  # an unfilled marker: one colour
                ax.scatter(r["ms_median"], y, marker="x", s=36, c=colour)
            else:
                face = colour if "fp64" not in r["method"] else "none"
                ax.scatter(r["ms_median"], y, marker=markers[kind], s=36, edgecolors=colour,
                           facecolors=face)  # fmt: skip
            ax.annotate(
                r["method"].replace("numpy-", "np-").replace("glsl-", "gl-"),
                (r["ms_median"], y),
                fontsize=6,
                xytext=(3, 2),
                textcoords="offset points",
            )
        for style in ("uv", "ico", "grid"):
            pts = [r for r in sub if r["method"].startswith(f"mesh-{style}-")]
            if pts:
                ax.plot(
                    [p["ms_median"] for p in pts],
                    [max(float(p[value]), FLOOR) for p in pts],
                    "-^",
                    color=colours["mesh"],
                    ms=4,
                    lw=1,
                    alpha=1.0 if style != "ico" else 0.6,
                    label=f"mesh {style}",
                )
                last = pts[-1]
                ax.annotate(
                    f"{style} {last['triangles']} tri",
                    (last["ms_median"], max(float(last[value]), FLOOR)),
                    fontsize=6,
                    xytext=(3, -8),
                    textcoords="offset points",
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(scene, fontsize=9)
        ax.set_xlabel("median render ms", fontsize=8)
        ax.set_ylabel(label, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, which="major", alpha=0.3)
    for ax in list(axes.flat)[len(scenes) :]:
        ax.axis("off")
    fig.suptitle(
        f"{label} against render time (blue NumPy, red GLSL, green meshes; hollow = float64, "
        f"x = textbook, square = supersampled; zero drawn at {FLOOR:g})",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_scaling(rows: list[dict[str, Any]], exps: dict[str, float], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for name, exponent in exps.items():
        pts = [r for r in rows if r["method"] == name]
        ax.plot(
            [p["pixels"] for p in pts],
            [p["ms_median"] for p in pts],
            "-o",
            ms=4,
            label=f"{name} (exponent {exponent:.2f})",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("screen pixels (the egg covers the same fraction of each screen)")
    ax.set_ylabel("median render ms")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Render time against resolution, 320x240 to 3840x2160", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
