"""`quadprobe bench` (the accuracy study): every method's error against its run time, stiff cases.

One command, one directory of results (default ``bench-output/``):

* ``bench.csv``: one row per method, scene and resolution: median render time and the error
  against the float64 reference over every pixel (max and p99 normal error, max relative t
  error, hit/miss mismatches), the error against mpmath at sampled pixels, and the mean
  luminance error against a supersampled float64 image;
* ``stiff.csv``: every stiff case of docs/design.md section 4 under every method, against mpmath;
* ``scaling.csv``, ``leaveout.csv``: render time against resolution; what specialisation and
  bounds culling save;
* ``summary.md``, ``readme.md`` (the README's section), ``machine.json``, and the plots
  ``error_vs_time.png``, ``luminance_vs_time.png``, ``scaling.png``.

Truth. The float64 NumPy reference (robust method) is the truth over every pixel; it is itself
checked against mpmath at 60 digits on about 80 sampled pixels per scene (random hits,
silhouette and clip-edge hits, misses), and every method's error at those pixels is reported
too. The reference's own row carries its mpmath errors (``truth = mpmath``).

Times. NumPy: the whole G-buffer (threads: one per CPU). GLSL: one draw of the 8-bit display
image, ``ctx.finish()`` included, after a warm-up draw that compiles the program. Mesh: one
draw of its Lambert-shaded image, the mesh already uploaded. Medians of ``--repeat`` runs,
measured side by side in one process.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal, TextIO

from quadprobe.benchmarks.cases import STIFF_CASES, TYPE_CASES
from quadprobe.benchmarks.catalogue import (
    BENCH_COLUMNS,
    RAY_METHODS,
    SCALING_SIZES,
    STIFF_COLUMNS,
    SUPERSAMPLED,
    bench_scenes,
    mesh_methods,
)
from quadprobe.benchmarks.machine import machine_facts
from quadprobe.benchmarks.measure import Bench
from quadprobe.benchmarks.plots import plot_error_vs_time, plot_scaling
from quadprobe.benchmarks.report import update_readme, write_csv, write_report
from quadprobe.benchmarks.studies import (
    SCALING_METHODS,
    case_table,
    error_vs_time,
    leave_out,
    scaling,
    scaling_exponents,
)
from quadprobe.progress import Progress
from quadprobe.stimuli.gl.context import headless_context


@dataclass
class Options:
    out: Path = Path("bench-output")
    quick: bool = False
    repeat: int = 20
    numpy_repeat: int = 5
    context: Literal["egl", "osmesa"] | None = None
    update_readme: Path | None = None
    sizes: tuple[tuple[int, int], ...] = field(default=SCALING_SIZES)


@dataclass(frozen=True)
class BenchResult:
    """What `run_bench` wrote: the summary it prints and the files in its folder."""

    summary: str
    files: list[str]


def run_bench(opts: Options, stream: TextIO = sys.stderr) -> BenchResult:
    """Run every study, write the outputs into opts.out, and return what was written."""
    if opts.quick:
        opts = replace(
            opts,
            repeat=min(opts.repeat, 5),
            numpy_repeat=min(opts.numpy_repeat, 2),
            sizes=SCALING_SIZES[:3],
        )
    opts.out.mkdir(parents=True, exist_ok=True)
    scenes = [s for s in bench_scenes() if s.quick or not opts.quick]
    # odd, so that no luminance-truth ray coincides with a 2x2 or 4x4 supersampling ray
    lum_aa = 7 if opts.quick else 9
    context = headless_context(opts.context)
    bench = Bench(context, opts.repeat, opts.numpy_repeat)
    n_methods = len(RAY_METHODS) + len(SUPERSAMPLED)
    total = sum(n_methods + len(mesh_methods(s.meshes, opts.quick)) for s in scenes)
    total += (len(STIFF_CASES) + len(TYPE_CASES)) * (len(RAY_METHODS) + 1)
    total += len(opts.sizes) * len(SCALING_METHODS)
    total += len(scenes)
    progress = Progress(total, stream, label="bench")
    try:
        facts = machine_facts(context)
        rows = error_vs_time(bench, scenes, opts.quick, lum_aa, progress)
        stiff = case_table(bench, STIFF_CASES, progress)
        types = case_table(bench, TYPE_CASES, progress)
        scale_bench, scale = scaling(bench, opts.sizes, progress)
        leave = leave_out(bench, scenes, progress)
    finally:
        bench.release()
        context.release()
    rows += scale_bench
    exps = scaling_exponents(scale)
    out = opts.out
    write_csv(out / "bench.csv", rows, BENCH_COLUMNS)
    write_csv(out / "stiff.csv", stiff, STIFF_COLUMNS)
    write_csv(out / "types.csv", types, STIFF_COLUMNS)
    write_csv(out / "scaling.csv", scale)
    write_csv(out / "leaveout.csv", leave)
    facts["scaling_exponents"] = exps
    (out / "machine.json").write_text(json.dumps(facts, indent=2) + "\n")
    plot_error_vs_time(
        rows, out / "error_vs_time.png", "normal_err_p99_deg", "p99 normal error (deg)"
    )
    plot_error_vs_time(rows, out / "luminance_vs_time.png", "lum_err_mean", "mean luminance error")
    plot_scaling(scale, exps, out / "scaling.png")
    options = (
        f"{'quick' if opts.quick else 'full'}; GLSL and mesh medians of {opts.repeat}, "
        f"NumPy medians of {opts.numpy_repeat}; luminance truth {lum_aa}x{lum_aa} rays "
        "per pixel"
    )
    prefix = ""
    if opts.update_readme is not None:
        prefix = os.path.relpath(out.resolve(), opts.update_readme.resolve().parent) + "/"
    summary, readme = write_report(
        out, facts, rows, stiff, types, scale, exps, leave, options, prefix
    )
    if opts.update_readme is not None:
        update_readme(opts.update_readme, readme)
    return BenchResult(summary=summary, files=sorted(p.name for p in out.iterdir()))
