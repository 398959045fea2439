"""Named surfaces for the tests and the benchmark: one per type, and the stiff cases of docs/design.md section 4."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.gbuffer import GBuffer
from quadprobe.stimuli.geometry import Quadric, make_general, make_surface
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.tracer import render_gbuffer
from quadprobe.stimuli.truth import TruthSurface, truth_surface_from_spec

#: The lab display of the demo: 1920 x 1080 on 52.7 x 29.6 cm at 57 cm (z_p = 2076.66 px).
LAB = Camera.from_display((1920, 1080), (52.7, 29.6), 57.0)
#: A display seen from 10 m: z_p = 40000 px exactly, optical axis on a pixel centre, so that far
#: surfaces cover pixels and an exact asymptotic ray (a = 0) exists at pixel (1585, 539).
FAR = Camera.from_display((1920, 1080), (48.0, 27.0), 1000.0, (0.5, 0.5))

DEMO_GENERAL = {
    "a11": 1.5625e-4, "a22": 2.7778e-4, "a33": 4.0e-4, "a12": 0.0, "a13": 0.0, "a23": 0.0,
    "a14": 0.0, "a24": 0.0, "a34": -1.2, "a44": 3599.0,
}  # fmt: skip
WIDE_GENERAL = {
    "a11": 1e-6, "a22": 4e-6, "a33": 1e-4, "a12": 0.0, "a13": 0.0, "a23": 0.0,
    "a14": 0.0, "a24": 0.0, "a34": -10.0, "a44": 999999.0,
}  # fmt: skip


@dataclass(frozen=True)
class Case:
    name: str
    camera: Camera
    kind: str
    spec: dict[str, Any] = field(default_factory=dict)
    stiff: bool = False

    def quadric(self) -> Quadric:
        if self.kind == "general":
            return make_general(self.spec["coefficients"], self.spec.get("clip"))
        return make_surface(self.kind, **self.spec)

    def truth(self) -> TruthSurface:
        if self.kind == "general":
            return TruthSurface(general=self.spec["coefficients"], clip_eye=self.spec.get("clip"))
        s = self.spec
        return truth_surface_from_spec(
            self.kind,
            s["semi_axes"],
            s.get("depth_scale"),
            s.get("rotate_deg", ()),
            s.get("translate", (0, 0, 0)),
            s.get("clip"),
        )


def _c(name: str, kind: str, camera: Camera = LAB, stiff: bool = False, **spec: Any) -> Case:
    return Case(name, camera, kind, spec, stiff)


TYPE_CASES = [
    _c("sphere", "sphere", semi_axes=[100], translate=[50, -30, 2400]),
    _c("ellipsoid", "ellipsoid", semi_axes=[80, 60, 50], rotate_deg=[("z", 30), ("x", 10)], translate=[0, 0, 2400]),
    _c("hyperboloid_one_sheet", "hyperboloid_one_sheet", semi_axes=[60, 60, 80], rotate_deg=[("x", 70)],
       translate=[0, 0, 2400], clip={"w": (-150, 150)}),
    _c("hyperboloid_two_sheets", "hyperboloid_two_sheets", semi_axes=[60, 60, 80], rotate_deg=[("y", 20)],
       translate=[0, 0, 2400], clip={"w": (-300, 300)}),
    _c("elliptic_cone", "elliptic_cone", semi_axes=[60, 60, 100], rotate_deg=[("x", 60)], translate=[0, 0, 2400],
       clip={"w": (-200, 200)}),
    _c("elliptic_cylinder", "elliptic_cylinder", semi_axes=[80, 50], rotate_deg=[("x", 90), ("z", 20)],
       translate=[0, 0, 2400], clip={"w": (-300, 300)}),
    _c("hyperbolic_cylinder", "hyperbolic_cylinder", semi_axes=[60, 80], rotate_deg=[("y", 30)],
       translate=[0, 0, 2400], clip={"v": (-200, 200), "w": (-200, 200)}),
    _c("elliptic_paraboloid", "elliptic_paraboloid", semi_axes=[80, 60], depth_scale=100.0,
       rotate_deg=[("x", -70)], translate=[0, -50, 2400], clip={"w": (0, 150)}),
    _c("hyperbolic_paraboloid", "hyperbolic_paraboloid", semi_axes=[80, 80], depth_scale=120.0,
       rotate_deg=[("x", -60)], translate=[0, 0, 2400], clip={"u": (-150, 150), "v": (-150, 150)}),
    _c("parabolic_cylinder", "parabolic_cylinder", semi_axes=[80], depth_scale=100.0, rotate_deg=[("x", -60)],
       translate=[0, 0, 2400], clip={"v": (-150, 150), "w": (0, 200)}),
    _c("general", "general", coefficients=DEMO_GENERAL),
]  # fmt: skip

STIFF_CASES = [
    _c("far_sphere_1e4", "sphere", FAR, True, semi_axes=[40], translate=[0, 0, 4e5]),
    _c("pancake_1e3", "ellipsoid", FAR, True, semi_axes=[400, 400, 0.4], rotate_deg=[("x", 60)], translate=[0, 0, 4e4]),
    _c("needle_1e3", "ellipsoid", FAR, True, semi_axes=[0.4, 0.4, 400], rotate_deg=[("y", 80), ("x", 10)],
       translate=[0, 0, 4e4]),
    _c("eye_near_huge_sphere", "sphere", FAR, True, semi_axes=[1e6], translate=[0, 0, 1e6 + 10]),
    _c("asymptote_a0", "hyperboloid_one_sheet", FAR, True, semi_axes=[512, 512, 32768], translate=[0, 0, 8e4]),
    _c("cylinder_axial", "elliptic_cylinder", FAR, True, semi_axes=[300, 300], clip={"w": (1000, 1e8)}),
    _c("eye_inside_ellipsoid", "ellipsoid", FAR, True, semi_axes=[500, 400, 300], translate=[10, 20, 100]),
    _c("huge_translation", "sphere", FAR, True, semi_axes=[2000], translate=[2e5, 1e5, 1e7]),
    _c("general_wide_coefficients", "general", FAR, True, coefficients=WIDE_GENERAL),
    _c("cone_apex", "elliptic_cone", FAR, True, semi_axes=[100, 100, 300], rotate_deg=[("x", 30)],
       translate=[0, 0, 4e4], clip={"w": (-500, 500)}),
]  # fmt: skip

ALL_CASES = TYPE_CASES + STIFF_CASES


def sample_pixels(
    case: Case, rng: np.random.Generator, n_inside: int = 40, n_edge: int = 30, n_miss: int = 10
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return image points: random hits, silhouette/clip-edge hits, and misses in the window."""
    g = render_gbuffer(Scene(case.name, (SceneSurface(case.quadric()),)), case.camera)
    return sample_gbuffer_pixels(g, rng, n_inside, n_edge, n_miss)


def sample_gbuffer_pixels(
    g: GBuffer, rng: np.random.Generator, n_inside: int = 40, n_edge: int = 30, n_miss: int = 10
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return pixel centres of a G-buffer: random hits, silhouette/clip-edge hits, misses."""
    i_lo, _, j_lo, _ = g.window
    hit = g.hit
    pts = []
    ys, xs = np.nonzero(hit)
    assert len(xs) > 0, "no pixel hits the surface"
    for idx in rng.choice(len(xs), size=min(n_inside, len(xs)), replace=False):
        pts.append((xs[idx], ys[idx]))
    pad = np.pad(hit, 1)
    edge = hit & ~(pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:])
    ys, xs = np.nonzero(edge)
    if len(xs):
        for idx in rng.choice(len(xs), size=min(n_edge, len(xs)), replace=False):
            pts.append((xs[idx], ys[idx]))
    ys, xs = np.nonzero(~hit)
    if len(xs):
        for idx in rng.choice(len(xs), size=min(n_miss, len(xs)), replace=False):
            pts.append((xs[idx], ys[idx]))
    arr = np.array(pts, dtype=np.float64)
    return arr[:, 0] + i_lo + 0.5, arr[:, 1] + j_lo + 0.5
