"""The accuracy study's parts: error against time, the stiff and type cases, scaling with
resolution, and what leaving code out saves."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadprobe.benchmarks.cases import Case
from quadprobe.benchmarks.catalogue import (
    FAIL_NORMAL_DEG,
    FLOOR_METHOD,
    RAY_METHODS,
    SUPERSAMPLED,
    BenchScene,
    Method,
    mesh_methods,
    scaling_scene,
)
from quadprobe.benchmarks.errors import FullArrays, TruthSamples, compare_full
from quadprobe.benchmarks.measure import Bench, median_ms
from quadprobe.benchmarks.mesh import MeshError
from quadprobe.progress import Progress
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.comparison import GBufferErrors
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.tracer import SceneTracer, render_gbuffer


def _row(
    method: Method,
    bs_name: str,
    kind: str,
    camera: Camera,
    triangles: int,
    repeat: int,
    ms: tuple[float, float],
    truth_name: str,
    full: GBufferErrors | None,
    sampled: GBufferErrors | None,
    n_samples: int,
    lum_err: float,
) -> dict[str, Any]:
    nan = math.nan
    return {
        "method": method.name,
        "family": method.family,
        "scene": bs_name,
        "scene_kind": kind,
        "width": camera.width,
        "height": camera.height,
        "triangles": triangles,
        "repeat": repeat,
        "ms_median": ms[0],
        "ms_min": ms[1],
        "truth": truth_name,
        "normal_err_max_deg": full.normal_max_deg if full else nan,
        "normal_err_p99_deg": full.normal_p99_deg if full else nan,
        "t_rel_err_max": full.t_rel_max if full else nan,
        "hit_mismatch": full.hit_mismatch if full else -1,
        "mpmath_pixels": n_samples,
        "mpmath_normal_err_max_deg": sampled.normal_max_deg if sampled else nan,
        "mpmath_t_rel_err_max": sampled.t_rel_max if sampled else nan,
        "mpmath_wrong": sampled.hit_mismatch if sampled else -1,
        "lum_err_mean": lum_err,
        "x_floor": nan,
    }


def _lum_err(full: FullArrays, ref: NDArray[np.float64], window: tuple[slice, slice]) -> float:
    """Return the mean absolute luminance error over a window of the screen."""
    return float(np.mean(np.abs(full.luminance[window] - ref[window])))


def error_vs_time(
    bench: Bench, scenes: list[BenchScene], quick: bool, lum_aa: int, progress: Progress
) -> list[dict[str, Any]]:
    """Return the bench.csv rows of every method on every scene at its resolution."""
    rows: list[dict[str, Any]] = []
    for bs in scenes:
        ref_method = RAY_METHODS[0]
        ref_g, *ref_ms = bench.run(ref_method, bs.scene, bs.camera)
        ref = FullArrays.of(ref_g)
        samples = TruthSamples(bs.truth, bs.camera, ref_g)
        lum_ref_g = render_gbuffer(replace(bs.scene, antialias=lum_aa), bs.camera)
        lum_ref: NDArray[np.float64] = lum_ref_g.full("luminance")  # type: ignore[assignment]
        i_lo, i_hi, j_lo, j_hi = ref_g.window
        window = (slice(j_lo, j_hi), slice(i_lo, i_hi))

        methods = list(RAY_METHODS) + list(SUPERSAMPLED) + mesh_methods(bs.meshes, quick)
        for method in methods:
            if method is ref_method:
                full_g, ms, triangles = ref, (ref_ms[0], ref_ms[1]), 0
            else:
                g, med, low, triangles = bench.run(method, bs.scene, bs.camera)
                full_g, ms = FullArrays.of(g), (med, low)
            sampled = samples.errors_of(full_g)
            if method is ref_method:
                full_err, truth_name = sampled, "mpmath"
            else:
                full_err, truth_name = compare_full(full_g, ref), "numpy-fp64"
            repeat = bench.numpy_repeat if method.family == "numpy" else bench.repeat
            rows.append(
                _row(
                    method,
                    bs.name,
                    bs.kind,
                    bs.camera,
                    triangles,
                    repeat,
                    ms,
                    truth_name,
                    full_err,
                    sampled,
                    len(samples.px),
                    _lum_err(full_g, lum_ref, window),
                )
            )
            progress.step(f"{bs.name}: {method.name}")
        floor = bench.floor(bs.scene, bs.camera)
        floor_row = _row(Method(FLOOR_METHOD, "glsl"), bs.name, bs.kind, bs.camera, 0,
                         bench.repeat, floor, "none (a constant colour)", None, None, 0,
                         math.nan)  # fmt: skip
        rows.append(floor_row)
        for r in rows:
            if r["scene"] == bs.name and r["family"] == "glsl":
                r["x_floor"] = r["ms_median"] / floor[0] if floor[0] > 0 else math.nan
    return rows


def case_table(bench: Bench, cases: Sequence[Case], progress: Progress) -> list[dict[str, Any]]:
    """Return one row per case and method (every ray method and a uv mesh), against mpmath."""
    rows: list[dict[str, Any]] = []
    for case in cases:
        scene = Scene(case.name, (SceneSurface(case.quadric()),))
        ref_g = render_gbuffer(scene, case.camera)
        samples = TruthSamples(case.truth(), case.camera, ref_g)
        methods = [*RAY_METHODS, Method("mesh-uv-64", "mesh", mesh=("uv", 64))]
        for method in methods:
            status = ""
            err: GBufferErrors | None = None
            if method.family == "numpy":
                tracer = SceneTracer(
                    scene,
                    case.camera,
                    precision=method.precision,  # type: ignore[arg-type]
                    method=method.solve,
                )
                hits = tracer.trace(samples.px, samples.py, shading=False)
                normal = np.stack(hits.normal, axis=-1).astype(np.float64)
                err = samples.errors(hits.surface >= 0, hits.t.astype(np.float64), normal)
            else:
                try:
                    g, *_ = bench.run(method, scene, case.camera, time_it=False)
                    err = samples.errors_of(FullArrays.of(g))
                except MeshError as exc:
                    status = f"not applicable: {exc}"
            if err is not None:
                failures = []
                if err.hit_mismatch:
                    failures.append(f"{err.hit_mismatch} wrong hit/miss")
                if err.normal_max_deg > FAIL_NORMAL_DEG:
                    failures.append(f"normal error {err.normal_max_deg:.2g} deg")
                status = "FAIL: " + ", ".join(failures) if failures else "ok"
            nan = math.nan
            rows.append(
                {
                    "case": case.name,
                    "method": method.name,
                    "pixels": len(samples.px),
                    "normal_err_max_deg": err.normal_max_deg if err else nan,
                    "t_rel_err_max": err.t_rel_max if err else nan,
                    "wrong_hit_miss": err.hit_mismatch if err else -1,
                    "hit_miss_correct": (err.hit_mismatch == 0) if err else None,
                    "status": status,
                }
            )
            progress.step(f"case {case.name}: {method.name}")
    return rows


SCALING_METHODS = (
    Method("numpy-fp64", "numpy", "fp64"),
    Method("glsl-fp32", "glsl", "fp32"),
    Method("glsl-fp64", "glsl", "fp64"),
    Method("mesh-uv-64", "mesh", mesh=("uv", 64)),
)


def scaling(
    bench: Bench, sizes: Sequence[tuple[int, int]], progress: Progress
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Return the bench.csv rows and the scaling.csv rows of the resolution study."""
    bench_rows, rows = [], []
    for w, h in sizes:
        scene, camera = scaling_scene(w, h)
        ref: FullArrays | None = None
        for method in SCALING_METHODS:
            g, med, low, triangles = bench.run(method, scene, camera)
            full = FullArrays.of(g)
            if ref is None:  # the first method is the reference
                ref, err, truth_name = full, None, "none"
            else:
                err, truth_name = compare_full(full, ref), "numpy-fp64"
            repeat = bench.numpy_repeat if method.family == "numpy" else bench.repeat
            bench_rows.append(
                _row(
                    method,
                    "scaling egg",
                    "ordinary",
                    camera,
                    triangles,
                    repeat,
                    (med, low),
                    truth_name,
                    err,
                    None,
                    0,
                    math.nan,
                )
            )
            rows.append(
                {
                    "method": method.name,
                    "width": w,
                    "height": h,
                    "pixels": w * h,
                    "ms_median": med,
                    "ms_min": low,
                }
            )
            progress.step(f"scaling {w}x{h}: {method.name}")
    return bench_rows, rows


def scaling_exponents(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Return, per method, the slope of log(ms) against log(pixels) (least squares)."""
    out = {}
    for name in dict.fromkeys(r["method"] for r in rows):
        pts = [(r["pixels"], r["ms_median"]) for r in rows if r["method"] == name]
        if len(pts) >= 2:
            x, y = np.log([p for p, _ in pts]), np.log([m for _, m in pts])
            out[name] = float(np.polyfit(x, y, 1)[0])
    return out


def leave_out(bench: Bench, scenes: list[BenchScene], progress: Progress) -> list[dict[str, Any]]:
    """Return the leaveout.csv rows: specialised vs all-features, culled vs unculled (fp32)."""
    rows = []
    gl, enc = bench.gl, bench.encoding
    for bs in scenes:
        fbo = bench.fbo(bs.camera)

        def timed(bs: BenchScene = bs, fbo: Any = fbo, **kw: Any) -> Callable[[], float]:
            return lambda: gl.image(bs.scene, bs.camera, enc, fbo=fbo, **kw).render_ms

        lean = median_ms(timed(), bench.repeat)[0]
        full = median_ms(timed(all_features=True), bench.repeat)[0]
        unculled = median_ms(timed(cull=False), bench.repeat)[0]
        base = gl.image(bs.scene, bs.camera, enc, fbo=fbo).codes.copy()
        same_full = np.array_equal(
            base, gl.image(bs.scene, bs.camera, enc, fbo=fbo, all_features=True).codes
        )
        same_cull = np.array_equal(
            base, gl.image(bs.scene, bs.camera, enc, fbo=fbo, cull=False).codes
        )
        rows.append(
            {
                "scene": bs.name,
                "width": bs.camera.width,
                "height": bs.camera.height,
                "specialised_ms": lean,
                "all_features_ms": full,
                "all_features_ratio": full / lean,
                "same_image_all_features": same_full,
                "culled_ms": lean,
                "unculled_ms": unculled,
                "unculled_ratio": unculled / lean,
                "same_image_unculled": same_cull,
            }
        )
        progress.step(f"leave-out {bs.name}")
    return rows
