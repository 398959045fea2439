"""Outputs beyond 8 bits: every encoder checked on EGL and OSMesa, the levels each gives
through an emulated DAC, what the formatting pass costs, and the smallest luminance step.

1. Per backend and output, `check_output`: the 65,536-level ramp at window offsets (0, 0),
   (1, 0), (0, 1) and (1, 1) (bits++: its indices and the T-Lock lines of 256 CLUTs that send
   all 65,536 values), and the NaN, negative and over-range values: mismatching pixels against
   the NumPy reference encoder.
2. The ramp's bytes read as the device reads them (`device_levels`), through the emulator's
   display model with the device's DAC (8 bits a channel for pseudo-grey, 10 for rgb10, 14 for
   CRS's Bits#, 16 for VPixx's; the VideoSwitcher's analogue mix counted at 16 bits): the
   distinct luminances.
3. A session's frame through each output (the demo's egg with its blinking probe, 1920 x
   1080, composed in drive values and formatted) against the same frame at rgb8, median ms,
   measured in turn on one context.
4. A plot: the luminance step of each output's next level, as a share of the luminance (dL/L),
   on a gamma-2.2 display of 100 cd/m^2 over its black.

    quadprobe bench --study output [--quick] [--out DIR]
"""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from quadprobe.benchmarks.machine import cpu_model
from quadprobe.markdown import markdown_table
from quadprobe.progress import Progress
from quadprobe.stimuli.output import OUTPUT_MODES, TYPICAL_DAC_BITS, OutputFormat, device_levels

#: The DAC each output's device has (bits), as the emulated display is given it.
DEVICE_DAC = TYPICAL_DAC_BITS


def _fmt(mode: str) -> OutputFormat:
    return OutputFormat(mode, columns="average" if mode == "c48" else "subsample")  # type: ignore[arg-type]


def distinct_luminances(dac: np.ndarray, dac_bits: int) -> int:
    """Distinct luminances a display model with this DAC shows for per-channel values 0..1."""
    from quadprobe.meters.emulator import DisplayModel

    model = DisplayModel(dac_bits=dac_bits)
    lum = set()
    for rgb in np.unique(dac.reshape(-1, 3), axis=0):
        model.show((float(rgb[0]), float(rgb[1]), float(rgb[2])))
        lum.add(round(float(model.true_xyz()[1]), 9))
    return len(lum)


def frame_ms(ctx: Any, fmt: OutputFormat, repeat: int) -> float:
    """Median ms of a session's frame through this output: the demo's egg with its probe
    blinking (the frames alternate, so each is composed anew) at 1920 x 1080, composed and
    formatted onto a window-sized target, finished."""
    from quadprobe.config import build_experiment
    from quadprobe.examples import example_path
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.gl.output import output_framebuffer

    exp, _ = build_experiment(example_path("demo.yaml"), resolve=False)
    composer = FrameComposer(ctx, scenes={"egg": exp.scenes["egg"]}, camera=exp.camera,
                             encoding=exp.encoding, background_luminance=0.05,
                             probe_luminance=1.0, dither=False, output=fmt)  # fmt: skip
    with ctx:
        target = output_framebuffer(ctx, fmt, composer.size)
    composer.prepare("egg")
    lit = FrameSpec(scene_id="egg", phase="stimulus", probe_xy=(960.0, 540.0), probe_radius_px=3.0)
    frames = [lit, FrameSpec(scene_id="egg", phase="stimulus")]
    times = []
    for k in range(repeat + 2):
        with ctx:
            ctx.finish()
            t = time.perf_counter()
            composer.compose(frames[k % 2], target)
            ctx.finish()
            times.append((time.perf_counter() - t) * 1000.0)
    with ctx:
        target.release()
    return float(np.median(times[2:]))  # the first two compile and allocate


def _steps_plot(path: Path) -> None:
    """dL/L of the next level against L, per output, on the emulator's gamma-2.2 display."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from quadprobe.meters.emulator import DisplayModel

    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    for mode, bits, levels in (("rgb8", 8, 255), ("pseudo_gray", 8, 1785), ("rgb10", 10, 1023),
                               ("mono++ (Bits#, 14-bit DAC)", 14, 16383),
                               ("m16 (VPixx, 16-bit DAC)", 16, 65535)):  # fmt: skip
        model = DisplayModel(dac_bits=bits, black_cd_m2=0.3, flare_cd_m2=0.0)
        if mode == "pseudo_gray":
            from quadprobe.stimuli.output import pack_level

            rgb = pack_level(np.arange(levels + 1), "pseudo_gray") / 255.0
        else:
            rgb = np.repeat((np.arange(levels + 1) / levels)[:, None], 3, axis=1)
        lum = np.empty(len(rgb))
        for k, v in enumerate(rgb):
            model.show((float(v[0]), float(v[1]), float(v[2])))
            lum[k] = model.true_xyz()[1]
        lum = np.unique(lum)
        step = np.diff(lum) / lum[:-1]
        if mode == "pseudo_gray":  # its 7 steps a grey level are uneven: the largest of each 7
            n = step.size // 7 * 7
            step = np.repeat(step[:n].reshape(-1, 7).max(axis=1), 7)
            lum, mode = lum[: n + 1], "pseudo_gray (largest of each 7 steps)"
        ax.loglog(lum[:-1], step, label=mode, lw=1.2)
    ax.set_xlabel("luminance (cd/m$^2$)")
    ax.set_ylabel("step to the next level, $\\Delta L / L$")
    ax.set_title("The smallest luminance step of each output (gamma 2.2, black 0.3 cd/m$^2$)")
    ax.axhline(0.01, color="0.5", lw=0.8, ls="--")
    ax.text(60.0, 0.0108, "1 %", color="0.4", fontsize=8)
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(out: Path, *, quick: bool = False) -> str:
    """Run the four parts; write out/output.md, output.csv, output_steps.png; return the text."""
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.output_check import check_output

    out.mkdir(parents=True, exist_ok=True)
    modes = [m for m in OUTPUT_MODES if m != "rgb8"]
    rows: list[dict[str, Any]] = []
    repeat = 6 if quick else 40
    progress = Progress(2 * len(modes), sys.stderr, label="output encoders")
    for backend in ("egl", "osmesa"):
        context = headless_context(backend)
        try:
            for mode in modes:
                fmt = _fmt(mode)
                found = check_output(context.ctx, fmt)
                row: dict[str, Any] = {
                    "backend": backend, "renderer": context.renderer, "output": mode,
                    "pixels": sum(found.pixels.values()),
                    "mismatches": sum(found.mismatches.values()),
                }  # fmt: skip
                if backend == "egl":
                    if found.ramp_rgb is not None:
                        dac = device_levels(found.ramp_rgb, fmt)
                        row["levels"] = distinct_luminances(dac, DEVICE_DAC[mode])
                    row["frame_ms"] = frame_ms(context.ctx, fmt, repeat)
                    row["rgb8_frame_ms"] = frame_ms(context.ctx, OutputFormat(), repeat)
                rows.append(row)
                progress.step(f"{backend} {mode}")
        finally:
            context.release()
    _steps_plot(out / "output_steps.png")
    with (out / "output.csv").open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=sorted({k for r in rows for k in r}))
        writer.writeheader()
        writer.writerows(rows)
    egl = {r["output"]: r for r in rows if r["backend"] == "egl"}
    osm = {r["output"]: r for r in rows if r["backend"] == "osmesa"}
    table = [[m, f"{egl[m]['pixels']:,}", str(egl[m]["mismatches"]), str(osm[m]["mismatches"]),
              f"{egl[m]['levels']:,}" if "levels" in egl[m] else "256 of 16,384 a frame",
              f"{DEVICE_DAC[m]}", f"{egl[m]['frame_ms']:.1f}", f"{egl[m]['rgb8_frame_ms']:.1f}"]
             for m in modes]  # fmt: skip
    header = ["output", "pixels checked", "mismatches EGL", "mismatches OSMesa",
              "distinct levels", "DAC bits", "frame ms", "rgb8 frame ms"]  # fmt: skip
    lines = [
        f"CPU {cpu_model()}; EGL: {rows[0]['renderer']}.",
        "",
        *markdown_table(header, table),
        "",
        "Pixels checked: the 65,536-level ramp at 4 window offsets and the NaN, negative and "
        "over-range values (bits++: its indices, the T-Lock lines of 256 CLUTs and the special "
        "values). Distinct levels: the ramp's bytes read as the device reads them, through the "
        "emulated display with that DAC. Frame ms: a session's frame (the demo's egg, its "
        "probe blinking, 1920 x 1080) composed and formatted, against the same frame at rgb8, "
        f"measured in turn on the same context (median of {repeat}).",
        "",
        "![dL/L per output](output_steps.png)",
    ]
    text = "\n".join(lines) + "\n"
    (out / "output.md").write_text(text, encoding="utf-8")
    return text
