"""Times the float64 reference G-buffer at 1920 x 1080.

Scenes: a sphere that covers the whole screen (no culling possible), and a 200 px ellipsoid
(semi-axes 100, 90, 80 px) where bounds culling applies. Reports the median and minimum of N
renders after one warm-up, the traced window, and the extra cost of expanding the window into
the full-screen arrays of the .npz contract. Timings on shared machines are noisy: compare
medians measured side by side in one run.

    quadprobe bench --study reference [--out DIR]
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.geometry import make_surface
from quadprobe.stimuli.prepare import Precision
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.tracer import render_gbuffer

CAMERA = Camera.from_display((1920, 1080), (52.7, 29.6), 57.0)
SCENES = {
    "full-screen sphere": make_surface("sphere", semi_axes=[5000.0], translate=[0.0, 0.0, 6000.0]),
    "200 px ellipsoid": make_surface(
        "ellipsoid",
        semi_axes=[100.0, 90.0, 80.0],
        rotate_deg=[("z", 30.0)],
        translate=[0.0, 0.0, 2400.0],
    ),
}


def run(
    out: Path, *, repeat: int = 10, precision: Precision = "fp64", workers: int | None = None
) -> str:
    """Time the reference G-buffer of each scene; write out/reference.md and return its text."""
    rows = []
    for name, q in SCENES.items():
        scene = Scene(name, (SceneSurface(q),))
        render_gbuffer(scene, CAMERA, precision=precision, workers=workers)  # warm-up
        times, expand = [], []
        g = None
        for k in range(repeat):
            g = render_gbuffer(scene, CAMERA, precision=precision, workers=workers)
            times.append(g.render_ms)
            t0 = time.perf_counter()
            g.arrays()
            expand.append((time.perf_counter() - t0) * 1e3)
            print(f"\r{name}: {k + 1}/{repeat}", end="", file=sys.stderr, flush=True)
        print(file=sys.stderr)
        assert g is not None
        i_lo, i_hi, j_lo, j_hi = g.window
        rows.append(
            (
                name,
                statistics.median(times),
                min(times),
                (i_hi - i_lo) * (j_hi - j_lo),
                int(g.hit.sum()),
                statistics.median(expand),
            )
        )
    header = (
        f"Reference G-buffer, 1920 x 1080, {precision}, median of {repeat} "
        f"on {cpu_model()} ({os.cpu_count()} CPUs), numpy {np.__version__}, "
        f"Python {platform.python_version()}"
    )
    lines = [
        header,
        "",
        "| scene | median ms | min ms | traced pixels | hit pixels | + full-screen arrays ms |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, med, mn, traced, hit, exp in rows:
        lines.append(f"| {name} | {med:.1f} | {mn:.1f} | {traced} | {hit} | {exp:.1f} |")
    text = "\n".join(lines) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    (out / "reference.md").write_text(text)
    return text
