"""`quadprobe bench`: the error of each method against its run time, and the stiff-case table.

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
import math
import os
import platform
import statistics
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, TextIO

import numpy as np
from numpy.typing import NDArray

from quadprobe import library_versions
from quadprobe.markdown import markdown_table
from quadprobe.progress import Progress
from quadprobe.stimuli import truth
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.cases import LAB, STIFF_CASES, TYPE_CASES, Case, sample_gbuffer_pixels
from quadprobe.stimuli.colour import DisplayEncoding
from quadprobe.stimuli.comparison import GBufferErrors, array_errors, summarise_errors
from quadprobe.stimuli.geometry import make_surface
from quadprobe.stimuli.gl.context import GLContext, headless_context
from quadprobe.stimuli.gl.mesh import MeshDrawing, MeshError, MeshStyle, tessellate
from quadprobe.stimuli.gl.precision import choose_precision
from quadprobe.stimuli.gl.renderer import GLRenderer
from quadprobe.stimuli.orientation import angle_between_deg
from quadprobe.stimuli.reference import GBuffer, Precision, SceneTracer, render_gbuffer
from quadprobe.stimuli.scene import Material, Scene, SceneSurface, Texture

#: Columns of bench.csv, in order.
BENCH_COLUMNS = [
    "method", "family", "scene", "scene_kind", "width", "height", "triangles", "repeat",
    "ms_median", "ms_min", "truth", "normal_err_max_deg", "normal_err_p99_deg", "t_rel_err_max",
    "hit_mismatch", "mpmath_pixels", "mpmath_normal_err_max_deg", "mpmath_t_rel_err_max",
    "mpmath_wrong", "lum_err_mean",
]  # fmt: skip
#: Columns of stiff.csv, in order.
STIFF_COLUMNS = [
    "case", "method", "pixels", "normal_err_max_deg", "t_rel_err_max", "wrong_hit_miss",
    "hit_miss_correct", "status",
]  # fmt: skip
#: A method fails a stiff case with any wrong hit/miss or a normal error above this (the
#: accuracy asked of the float32 shader, issue 3).
FAIL_NORMAL_DEG = 0.1
#: Where a hit/miss disagreement with mpmath counts as wrong: farther than this from any edge.
EDGE_PX = 1e-3


# --------------------------------------------------------------------------------------------
# Methods and scenes
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Method:
    """One way of drawing a scene."""

    name: str
    family: Literal["numpy", "glsl", "mesh"]
    precision: Literal["fp64", "fp32", "auto"] = "fp32"
    solve: Literal["robust", "textbook"] = "robust"
    aa: int = 1
    mesh: tuple[MeshStyle, int] | None = None


RAY_METHODS = (
    Method("numpy-fp64", "numpy", "fp64"),
    Method("numpy-fp64-textbook", "numpy", "fp64", "textbook"),
    Method("numpy-fp32", "numpy", "fp32"),
    Method("numpy-fp32-textbook", "numpy", "fp32", "textbook"),
    Method("glsl-fp32-textbook", "glsl", "fp32", "textbook"),
    Method("glsl-fp32", "glsl", "fp32"),
    Method("glsl-fp64", "glsl", "fp64"),
    Method("glsl-auto", "glsl", "auto"),
)
SUPERSAMPLED = (
    Method("glsl-fp32-aa2", "glsl", "fp32", aa=2),
    Method("glsl-fp32-aa4", "glsl", "fp32", aa=4),
    Method("glsl-auto-aa2", "glsl", "auto", aa=2),
)
MESH_LEVELS: dict[MeshStyle, tuple[int, ...]] = {
    "uv": (8, 16, 32, 64, 128, 256),
    "ico": (1, 2, 3, 4, 5, 6),
    "grid": (4, 8, 16, 32, 64, 128, 256),
}
MESH_LEVELS_QUICK: dict[MeshStyle, tuple[int, ...]] = {
    "uv": (8, 32, 128),
    "ico": (2, 4),
    "grid": (8, 32, 128),
}


def mesh_methods(styles: Sequence[MeshStyle], quick: bool) -> list[Method]:
    """Return the mesh methods of the given tessellations, coarse to fine."""
    levels = MESH_LEVELS_QUICK if quick else MESH_LEVELS
    return [Method(f"mesh-{s}-{n}", "mesh", mesh=(s, n)) for s in styles for n in levels[s]]


@dataclass(frozen=True)
class BenchScene:
    """A named scene of the error-against-time study."""

    name: str
    kind: Literal["ordinary", "textured", "stiff"]
    scene: Scene
    camera: Camera
    truth: truth.TruthSurface
    meshes: tuple[MeshStyle, ...] = ()
    quick: bool = False


def _named(name: str, spec: dict[str, Any], kind: str) -> tuple[Scene, truth.TruthSurface]:
    q = make_surface(kind, **spec)
    ts = truth.truth_surface_from_spec(
        kind,
        spec["semi_axes"],
        spec.get("depth_scale"),
        spec.get("rotate_deg", ()),
        spec.get("translate", (0, 0, 0)),
        spec.get("clip"),
    )
    return Scene(name, (SceneSurface(q),)), ts


def _case(name: str) -> Case:
    return next(c for c in STIFF_CASES if c.name == name)


def bench_scenes() -> list[BenchScene]:
    """Return the scenes of the study: ordinary, textured and stiff (docs/design.md section 4)."""
    small = {"semi_axes": [100, 90, 80], "rotate_deg": [("z", 30)], "translate": [0, 0, 2400]}
    egg = {
        "semi_axes": [240, 180, 150],
        "rotate_deg": [("z", 30), ("x", 10)],
        "translate": [0, 0, 2400],
    }
    saddle = {
        "semi_axes": [200, 200],
        "depth_scale": 150,
        "rotate_deg": [("x", -60)],
        "translate": [0, 0, 2400],
        "clip": {"u": (-260, 260), "v": (-260, 260)},
    }
    sphere = {"semi_axes": [5000], "translate": [0, 0, 6000]}
    out = []
    sc, ts = _named("ellipsoid 200 px", small, "ellipsoid")
    out.append(BenchScene(sc.id, "ordinary", sc, LAB, ts, ("uv", "ico"), quick=True))
    sc, ts = _named("egg 480 px", egg, "ellipsoid")
    out.append(BenchScene(sc.id, "ordinary", sc, LAB, ts, ("uv", "ico")))
    sc, ts = _named("saddle, shaded", saddle, "hyperbolic_paraboloid")
    out.append(BenchScene(sc.id, "ordinary", sc, LAB, ts, ("grid",), quick=True))
    textured = SceneSurface(
        sc.surfaces[0].quadric, Material(0.75, 0.2, 30), Texture("checker", 40, 0.3)
    )
    out.append(
        BenchScene(
            "saddle, checker + highlight",
            "textured",
            Scene("saddle, checker + highlight", (textured,)),
            LAB,
            ts,
            quick=True,
        )
    )
    sc, ts = _named("full-screen sphere", sphere, "sphere")
    out.append(BenchScene(sc.id, "ordinary", sc, LAB, ts, ("uv",)))
    for name, label, quick in (
        ("far_sphere_1e4", "far sphere (distance 1e4 radii)", True),
        ("pancake_1e3", "pancake (axis ratio 1000)", True),
        ("huge_translation", "sphere translated 1e7 px", False),
    ):
        case = _case(name)
        scene = Scene(label, (SceneSurface(case.quadric()),))
        out.append(BenchScene(label, "stiff", scene, case.camera, case.truth(), ("uv",), quick))
    return out


SCALING_SIZES = ((320, 240), (640, 480), (1280, 720), (1920, 1080), (2560, 1440), (3840, 2160))


def scaling_scene(width: int, height: int) -> tuple[Scene, Camera]:
    """Return the scaling study's egg at a resolution: the same angular size on every screen."""
    camera = Camera.from_display((width, height), (52.7, 52.7 * height / width), 57.0)
    f = width / 1920.0
    q = make_surface(
        "ellipsoid",
        semi_axes=[240 * f, 180 * f, 150 * f],
        rotate_deg=[("z", 30), ("x", 10)],
        translate=[0, 0, 2400 * f],
    )
    return Scene(f"egg {width}x{height}", (SceneSurface(q),)), camera


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------


@dataclass
class FullArrays:
    """A G-buffer's hit, t, normal and luminance over the whole screen."""

    hit: NDArray[np.bool_]
    t: NDArray[np.float64]
    normal: NDArray[np.float64]
    luminance: NDArray[np.float64]

    @classmethod
    def of(cls, g: GBuffer) -> FullArrays:
        return cls(g.full("hit"), g.full("t"), g.full("normal"), g.full("luminance"))  # type: ignore[arg-type]


def compare_full(got: FullArrays, ref: FullArrays) -> GBufferErrors:
    """Return the errors of a G-buffer against the reference's, over every pixel."""
    return array_errors(got.hit, got.t, got.normal, ref.hit, ref.t, ref.normal)


class TruthSamples:
    """Sampled pixels of a scene with their mpmath hits (computed once, shared by methods)."""

    def __init__(self, surface: truth.TruthSurface, camera: Camera, ref: GBuffer) -> None:
        self.surface, self.camera = surface, camera
        self.px, self.py = sample_gbuffer_pixels(ref, np.random.default_rng(11))
        self.hits = [
            truth.hit(surface, camera, x, y) for x, y in zip(self.px, self.py, strict=True)
        ]
        self._edge: dict[int, bool] = {}

    def near_edge(self, m: int) -> bool:
        if m not in self._edge:
            self._edge[m] = truth.near_edge(
                self.surface, self.camera, self.px[m], self.py[m], EDGE_PX
            )
        return self._edge[m]

    def errors(
        self, hit: NDArray[np.bool_], t: NDArray[np.float64], normal: NDArray[np.float64]
    ) -> GBufferErrors:
        """Return the errors of per-sample (hit, t, normal) against mpmath; wrong = mismatch."""
        angs, trels, wrong = [], [], 0
        for m, th in enumerate(self.hits):
            if (th is not None) != bool(hit[m]):
                wrong += 0 if self.near_edge(m) else 1
                continue
            if th is None:
                continue
            trels.append(truth.relative_error(float(t[m]), th.t))
            n = normal[m]
            if not np.isnan(th.normal[0]) and np.all(np.isfinite(n)):
                angs.append(float(angle_between_deg(n, th.normal)))
        return summarise_errors(np.array(angs), np.array(trels), wrong)

    def errors_of(self, full: FullArrays) -> GBufferErrors:
        """Return the errors of a whole-screen G-buffer at the sampled pixel centres."""
        i = (self.px - 0.5).astype(int)
        j = (self.py - 0.5).astype(int)
        return self.errors(full.hit[j, i], full.t[j, i], full.normal[j, i])


# --------------------------------------------------------------------------------------------
# Running methods
# --------------------------------------------------------------------------------------------


def median_ms(run: Callable[[], float], repeat: int, warmup: int = 1) -> tuple[float, float]:
    """Return the median and minimum of `repeat` timed runs after `warmup` untimed ones."""
    for _ in range(warmup):
        run()
    times = [run() for _ in range(repeat)]
    return statistics.median(times), min(times)


class Bench:
    """The GL context, renderer and options of one benchmark run."""

    def __init__(self, context: GLContext, repeat: int, numpy_repeat: int) -> None:
        self.context = context
        self.gl = GLRenderer(context.ctx)
        self.repeat, self.numpy_repeat = repeat, numpy_repeat
        self.encoding = DisplayEncoding("sRGB")
        self._fbos: dict[tuple[int, int], Any] = {}

    def fbo(self, camera: Camera) -> Any:
        key = (camera.width, camera.height)
        if key not in self._fbos:
            with self.context.ctx:
                self._fbos[key] = self.context.ctx.simple_framebuffer(key, components=4)
        return self._fbos[key]

    def precision(self, method: Method, scene: Scene, camera: Camera) -> Precision:
        if method.precision == "auto":
            return choose_precision(scene, camera)[0]
        return method.precision

    def run(
        self, method: Method, scene: Scene, camera: Camera, *, time_it: bool = True
    ) -> tuple[GBuffer, float, float, int]:
        """Return (G-buffer, median ms, min ms, triangles) of a method on a scene."""
        scene = replace(scene, antialias=method.aa)
        nan = math.nan
        if method.family == "numpy":
            prec: Precision = "fp64" if method.precision == "fp64" else "fp32"

            def numpy_once() -> GBuffer:
                return render_gbuffer(scene, camera, precision=prec, method=method.solve)

            g = numpy_once()
            if not time_it:
                return g, nan, nan, 0
            times = [g.render_ms] + [numpy_once().render_ms for _ in range(self.numpy_repeat - 1)]
            return g, statistics.median(times), min(times), 0
        if method.family == "glsl":
            prec = self.precision(method, scene, camera)
            g = self.gl.gbuffer(scene, camera, precision=prec, method=method.solve)
            if not time_it:
                return g, nan, nan, 0
            fbo = self.fbo(camera)

            def glsl_once() -> float:
                return self.gl.image(
                    scene, camera, self.encoding, precision=prec, method=method.solve, fbo=fbo
                ).render_ms

            med, low = median_ms(glsl_once, self.repeat)
            return g, med, low, 0
        assert method.mesh is not None
        style, n = method.mesh
        mesh = tessellate(scene.surfaces[0].quadric, style, n)
        drawing = MeshDrawing(self.context.ctx, mesh, scene, camera)
        try:
            g = drawing.gbuffer()
            med = low = nan
            if time_it:
                med, low = median_ms(drawing.image_ms, self.repeat)
        finally:
            drawing.release()
        return g, med, low, mesh.n_triangles

    def release(self) -> None:
        with self.context.ctx:
            for fbo in self._fbos.values():
                fbo.release()


# --------------------------------------------------------------------------------------------
# The studies
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# Machine facts, plots and the report
# --------------------------------------------------------------------------------------------


def cpu_model() -> str:
    """Return the CPU's model name."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_facts(context: GLContext | None) -> dict[str, Any]:
    """Return where the figures come from: CPU, cores, GL renderer and version, libraries."""
    libs = library_versions(
        ("quadprobe", "numpy", "moderngl", "mpmath", "pandas", "matplotlib", "pyglet")
    )
    facts: dict[str, Any] = {
        "cpu": cpu_model(),
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "libraries": libs,
    }
    if context is not None:
        info = context.ctx.info
        facts["gl_renderer"] = info.get("GL_RENDERER", "unknown")
        facts["gl_version"] = info.get("GL_VERSION", "unknown")
        facts["gl_vendor"] = info.get("GL_VENDOR", "unknown")
        facts["gl_context"] = context.backend
    return facts


def machine_line(facts: dict[str, Any]) -> str:
    libs = ", ".join(f"{k} {v}" for k, v in facts["libraries"].items())
    return (
        f"CPU {facts['cpu']} ({facts['cpus']} CPUs), {facts['platform']}, Python "
        f"{facts['python']}; GL {facts.get('gl_renderer')} ({facts.get('gl_version')}, through "
        f"{facts.get('gl_context')}); {libs}"
    )


_FLOOR = 1e-12  # log-axis floor for exact zeros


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
            if r["family"] == "mesh":
                continue
            y = max(float(r[value]), _FLOOR)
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
                    [max(float(p[value]), _FLOOR) for p in pts],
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
                    (last["ms_median"], max(float(last[value]), _FLOOR)),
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
        f"x = textbook, square = supersampled; zero drawn at {_FLOOR:g})",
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


def _g(x: float, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}" if abs(x) < 1e-3 or abs(x) >= 1e4 else f"{x:.{digits + 1}g}"


def scene_table(rows: list[dict[str, Any]], scene: str) -> list[str]:
    body = []
    for r in rows:
        if r["scene"] != scene:
            continue
        tri = f" ({r['triangles']} tri)" if r["triangles"] else ""
        body.append([
            f"{r['method']}{tri}", _g(r["ms_median"]), _g(r["normal_err_max_deg"]),
            _g(r["normal_err_p99_deg"]), _g(r["t_rel_err_max"]), str(r["hit_mismatch"]),
            _g(r["mpmath_normal_err_max_deg"]), str(r["mpmath_wrong"]), _g(r["lum_err_mean"]),
        ])  # fmt: skip
    head = [
        "method",
        "ms",
        "normal max deg",
        "normal p99 deg",
        "t rel max",
        "hit/miss diff",
        "mpmath normal max deg",
        "mpmath wrong",
        "lum err mean",
    ]
    return markdown_table(head, body)


def stiff_matrix(rows: list[dict[str, Any]]) -> list[str]:
    methods = list(dict.fromkeys(r["method"] for r in rows))
    body = []
    for case in dict.fromkeys(r["case"] for r in rows):
        cells = [case]
        for m in methods:
            r = next(x for x in rows if x["case"] == case and x["method"] == m)
            if r["status"].startswith("not applicable"):
                cells.append("n/a")
            elif r["status"] == "ok":
                cells.append(f"{_g(r['normal_err_max_deg'])} ok")
            else:
                cells.append(f"**FAIL** {_g(r['normal_err_max_deg'])}, {r['wrong_hit_miss']} wrong")
        body.append(cells)
    return markdown_table(["case", *methods], body, left_columns=1 + len(methods))


def scaling_table(scale: list[dict[str, Any]], exps: dict[str, float]) -> list[str]:
    body = []
    for w, h in dict.fromkeys((r["width"], r["height"]) for r in scale):
        cells = [f"{w}x{h}"]
        for m in exps:
            r = next((x for x in scale if x["method"] == m and x["width"] == w), None)
            cells.append(_g(r["ms_median"]) if r else "-")
        body.append(cells)
    exps_row = ["fitted exponent", *(f"{v:.2f}" for v in exps.values())]
    return markdown_table(["resolution (ms)", *exps], [*body, exps_row])


def leave_out_table(leave: list[dict[str, Any]]) -> list[str]:
    body = [
        [r["scene"], _g(r["specialised_ms"]), _g(r["all_features_ms"]),
         f"{r['all_features_ratio']:.2f}", _g(r["unculled_ms"]), f"{r['unculled_ratio']:.2f}",
         "yes" if r["same_image_all_features"] and r["same_image_unculled"] else "NO"]
        for r in leave
    ]  # fmt: skip
    head = ["scene", "specialised ms", "all-features ms", "all / specialised", "unculled ms",
            "unculled / culled", "same image"]  # fmt: skip
    return markdown_table(head, body)


def write_report(
    out: Path,
    facts: dict[str, Any],
    rows: list[dict[str, Any]],
    stiff: list[dict[str, Any]],
    types: list[dict[str, Any]],
    scale: list[dict[str, Any]],
    exps: dict[str, float],
    leave: list[dict[str, Any]],
    options: str,
    image_prefix: str = "",
) -> tuple[str, str]:
    """Write summary.md (everything) and readme.md (the README's section); return both.

    `image_prefix` is the path from the README to `out`, for the README's image links.
    """
    machine = machine_line(facts)
    scenes = list(dict.fromkeys(r["scene"] for r in rows if r["scene"] != "scaling egg"))
    n_px = rows[0]["mpmath_pixels"] if rows else 0
    legend = [
        "Columns: median render ms; normal max/p99 and t against the float64 NumPy reference over "
        "every pixel where both hit (for the reference itself: against mpmath at the sampled "
        "pixels); hit/miss diff = pixels where the method and the reference disagree; mpmath "
        f"columns at {n_px} sampled pixels (wrong = disagreements farther than {EDGE_PX:g} px "
        "from an edge); lum err = mean absolute relative-luminance error over the traced window "
        "against a supersampled float64 image.", "",
    ]  # fmt: skip
    case_legend = [
        f"Cell: worst normal error in degrees against mpmath at {n_px} sampled pixels; **FAIL** = "
        f"any wrong hit/miss or a normal error above {FAIL_NORMAL_DEG} deg; n/a = no such "
        "tessellation.", "",
    ]  # fmt: skip

    def heading(scene: str) -> str:
        first = next(r for r in rows if r["scene"] == scene)
        return f"{scene} ({first['scene_kind']}, {first['width']}x{first['height']})"

    lines = ["# quadprobe bench", "", f"Machine: {machine}.", "", f"Options: {options}.", ""]
    lines += ["![error against time](error_vs_time.png)", "",
              "![luminance error against time](luminance_vs_time.png)", "", *legend]  # fmt: skip
    for scene in scenes:
        lines += [f"## {heading(scene)}", "", *scene_table(rows, scene)]
    lines += ["## Stiff cases (docs/design.md section 4)", "", *case_legend, *stiff_matrix(stiff)]
    lines += ["## One case per surface type", "", *case_legend, *stiff_matrix(types)]
    lines += ["## Scaling", "", "![scaling](scaling.png)", "", *scaling_table(scale, exps)]
    lines += ["## Leave-out (GLSL float32, display image)", "", *leave_out_table(leave)]
    summary = "\n".join(lines)
    (out / "summary.md").write_text(summary + "\n")

    headline = [s for s in scenes if s.startswith("egg")][:1] or scenes[:1]
    headline += [s for s in scenes if "pancake" in s or "checker" in s]
    readme = [f"Measured by `quadprobe bench` ({options}) on {machine}.", "",
              f"![error against time]({image_prefix}error_vs_time.png)", "", *legend]  # fmt: skip
    for scene in headline:
        readme += [f"**{heading(scene)}**", "", *scene_table(rows, scene)]
    readme += [
        "**Stiff cases** (docs/design.md section 4):",
        "",
        *case_legend,
        *stiff_matrix(stiff),
    ]
    readme += ["**One case per surface type:**", "", *stiff_matrix(types)]
    readme += [f"**Scaling** ([plot]({image_prefix}scaling.png)): the egg at the same angular "
               "size on each screen.", "", *scaling_table(scale, exps)]  # fmt: skip
    readme += ["**Leave-out**: the specialised program against one with every optional feature "
               "compiled in, and bounds culling against drawing the whole screen (GLSL float32).",
               "", *leave_out_table(leave)]  # fmt: skip
    readme_text = "\n".join(readme).rstrip()
    (out / "readme.md").write_text(readme_text + "\n")
    return summary, readme_text


README_BEGIN = "<!-- bench:begin (generated by quadprobe bench --update-readme) -->"
README_END = "<!-- bench:end -->"


def update_readme(readme: Path, section: str) -> None:
    """Replace the README's text between the bench markers with a new section."""
    text = readme.read_text(encoding="utf-8")
    if README_BEGIN not in text or README_END not in text:
        raise ValueError(f"{readme}: no '{README_BEGIN}' ... '{README_END}' markers to replace")
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    readme.write_text(f"{head}{README_BEGIN}\n{section}\n{README_END}{tail}", encoding="utf-8")


def _write_csv(path: Path, rows: list[dict[str, Any]], columns: list[str] | None = None) -> None:
    import pandas as pd

    frame = pd.DataFrame(rows, columns=columns)
    frame.to_csv(path, index=False, float_format="%.6g")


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
    _write_csv(out / "bench.csv", rows, BENCH_COLUMNS)
    _write_csv(out / "stiff.csv", stiff, STIFF_COLUMNS)
    _write_csv(out / "types.csv", types, STIFF_COLUMNS)
    _write_csv(out / "scaling.csv", scale)
    _write_csv(out / "leaveout.csv", leave)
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
