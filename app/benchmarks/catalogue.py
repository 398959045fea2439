"""What the accuracy study measures: its methods (NumPy, GLSL, meshes) and scenes, and the
columns of its tables."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

from quadprobe.benchmarks.cases import LAB, STIFF_CASES, Case
from quadprobe.benchmarks.mesh import MeshStyle
from quadprobe.stimuli import truth
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.geometry import make_surface
from quadprobe.stimuli.scene import Material, Scene, SceneSurface, Texture

#: Columns of bench.csv, in order.
BENCH_COLUMNS = [
    "method", "family", "scene", "scene_kind", "width", "height", "triangles", "repeat",
    "ms_median", "ms_min", "truth", "normal_err_max_deg", "normal_err_p99_deg", "t_rel_err_max",
    "hit_mismatch", "mpmath_pixels", "mpmath_normal_err_max_deg", "mpmath_t_rel_err_max",
    "mpmath_wrong", "lum_err_mean", "x_floor",
]  # fmt: skip
#: The floor's row in bench.csv: a constant-colour shader over the same rectangle as the
#: kernel (`GLRenderer.floor_ms`); x_floor of a GLSL method is its time over this one's.
FLOOR_METHOD = "glsl-floor"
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
