"""Property tests over random surface types, poses and pixels (hypothesis, seeded by its DB).

Float64 properties: a hit lies on its surface (|f| within 1e-11 of |grad f| |x|, a few ulps of
the coordinates), its normal is parallel to the gradient within 1e-9 degrees and faces the eye,
and no visible intersection is nearer (checked against the 60-digit truth).

Float32 bound, stated from the precision: the normal error is about eps32 (L / rho) / cos(s),
the position error (eps32 times the size L) over the radius of curvature rho, amplified by
1 / cos(s) at view slant s because the root's sensitivity grows towards a grazing ray. For the
shapes drawn here L / rho <= 500, so at s <= 80 deg the bound is 6e-8 * 500 / cos(80 deg) =
1.7e-4 rad = 0.01 deg. At grazing rays (s -> 90) the ray solve itself is ill-conditioned (the
float64 error has the same shape, 2^-29 times smaller), so there only the 99th percentile is
bounded, by the same 0.01 deg. Over 275 random surfaces the measured worst cases were 0.0036
deg (s <= 80), a p99 of 0.00097 deg, and 0.022 deg at s = 89.8. Hit/miss may differ only at
pixels next to an edge of the float64 coverage.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadprobe.stimuli import truth
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.geometry import GeometryError, make_surface
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.tracer import render_gbuffer
from quadprobe.stimuli.truth import truth_surface_from_spec

CAM = Camera(240, 180, 2000.0)
FP32_NORMAL_BOUND_DEG = 0.01
GRAZING_FROM_DEG = 80.0

SPECS = {
    "sphere": (1, False),
    "ellipsoid": (3, False),
    "hyperboloid_one_sheet": (3, False),
    "hyperboloid_two_sheets": (3, False),
    "elliptic_cone": (3, False),
    "elliptic_cylinder": (2, False),
    "hyperbolic_cylinder": (2, False),
    "elliptic_paraboloid": (2, True),
    "hyperbolic_paraboloid": (2, True),
    "parabolic_cylinder": (1, True),
}


@st.composite
def surfaces(draw):
    kind = draw(st.sampled_from(sorted(SPECS)))
    n_axes, has_depth = SPECS[kind]
    semi = [draw(st.floats(20.0, 300.0)) for _ in range(n_axes)]
    depth = draw(st.floats(50.0, 300.0)) if has_depth else None
    rot = [
        (draw(st.sampled_from("xyz")), draw(st.floats(-180.0, 180.0)))
        for _ in range(draw(st.integers(0, 3)))
    ]
    translate = [
        draw(st.floats(-200.0, 200.0)),
        draw(st.floats(-150.0, 150.0)),
        draw(st.floats(1500.0, 6000.0)),
    ]
    half = draw(st.floats(60.0, 300.0))
    clip = None
    if kind not in ("sphere", "ellipsoid"):
        clip = {"u": (-half, half), "v": (-half, half), "w": (-half, half)}
        if has_depth:
            clip["w"] = (0.0, half)
    spec = dict(semi_axes=semi, depth_scale=depth, rotate_deg=rot, translate=translate, clip=clip)
    return kind, spec


CLIP_EDGE_PX = (
    1e-3  # docs/design.md: hit/miss may differ within 1e-3 px of a silhouette or clip edge
)


def _near_clip_plane(q) -> np.ndarray:
    """Pixels whose ray meets the surface (either root) within CLIP_EDGE_PX of a clip plane."""
    out = np.zeros((CAM.height, CAM.width), dtype=bool)
    if q.clip is None:
        return out
    # both roots of each pixel's ray: re-solve in float64 with the truth's plain quadratic
    d = CAM.ray_directions(*np.meshgrid(np.arange(CAM.width), np.arange(CAM.height)))
    dl = d @ q.rotation
    ol = -q.center @ q.rotation
    a = np.einsum("...i,ij,...j->...", dl, q.A, dl)
    b = np.einsum("...i,ij,j->...", dl, q.A, ol) + dl @ q.g
    c = float(ol @ q.A @ ol + 2 * ol @ q.g + q.k)
    with np.errstate(all="ignore"):
        r = np.sqrt(b * b - a * c)
        for t in ((-b - r) / a, (-b + r) / a, -c / (2 * b)):
            u = ol + t[..., None] * dl
            dist = np.min(np.minimum(np.abs(u - q.clip.lo), np.abs(u - q.clip.hi)), axis=-1)
            out |= np.isfinite(dist) & (dist <= CLIP_EDGE_PX)
    return out


def _build(kind, spec):
    try:
        return make_surface(kind, **spec)
    except GeometryError:
        return None  # a clip box missing the surface entirely; nothing to check


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(surfaces(), st.integers(0, 2**31 - 1))
def test_hits_lie_on_the_surface_with_facing_normals(surface, seed) -> None:
    kind, spec = surface
    q = _build(kind, spec)
    if q is None:
        return
    scene = Scene("p", (SceneSurface(q),))
    g = render_gbuffer(scene, CAM)
    if not g.hit.any():
        return
    x = g.point[g.hit]
    n = g.normal[g.hit]
    ok = np.all(np.isfinite(n), axis=1)  # a cone's apex has no normal
    x, n = x[ok], n[ok]
    grad = q.gradient(x)
    gnorm = np.linalg.norm(grad, axis=1)
    assert np.all(np.abs(q.value(x)) <= 1e-11 * gnorm * np.linalg.norm(x, axis=1))
    cos = np.abs(np.sum(n * grad, axis=1)) / gnorm
    sin = np.linalg.norm(np.cross(n, grad), axis=1) / gnorm
    assert np.all(np.degrees(np.arctan2(sin, cos)) <= 1e-9)
    assert np.all(np.sum(n * x, axis=1) < 0)
    # nothing visible is nearer: compare a few pixels with the 60-digit truth
    rng = np.random.default_rng(seed)
    ys, xs = np.nonzero(g.hit)
    ts = truth_surface_from_spec(kind, spec["semi_axes"], spec["depth_scale"], spec["rotate_deg"],
                                 spec["translate"], spec["clip"])  # fmt: skip
    i_lo, _, j_lo, _ = g.window
    for m in rng.choice(len(xs), size=min(4, len(xs)), replace=False):
        px, py = xs[m] + i_lo + 0.5, ys[m] + j_lo + 0.5
        th = truth.hit(ts, CAM, px, py)
        if th is None:
            assert truth.near_edge(ts, CAM, px, py)
            continue
        assert abs(float(th.t) - g.t[ys[m], xs[m]]) <= 1e-9 * float(th.t)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(surfaces())
def test_float32_mode_stays_within_its_bound(surface) -> None:
    kind, spec = surface
    q = _build(kind, spec)
    if q is None:
        return
    scene = Scene("p", (SceneSurface(q),))
    g64 = render_gbuffer(scene, CAM)
    g32 = render_gbuffer(scene, CAM, precision="fp32")
    h64, h32 = g64.full("hit"), g32.full("hit")
    pad = np.pad(h64, 1, mode="edge")
    edge = (
        (pad[:-2, 1:-1] != h64)
        | (pad[2:, 1:-1] != h64)
        | (pad[1:-1, :-2] != h64)
        | (pad[1:-1, 2:] != h64)
    )
    edge |= _near_clip_plane(q)
    assert not np.any((h64 != h32) & ~edge)
    both = h64 & h32
    n64, n32 = g64.full("normal")[both], g32.full("normal")[both]
    slant = g64.full("slant_deg")[both]
    ok = np.all(np.isfinite(n64), axis=1) & np.all(np.isfinite(n32), axis=1)
    if ok.any():
        cross = np.linalg.norm(np.cross(n64[ok], n32[ok]), axis=1)
        err = np.degrees(np.arctan2(cross, np.sum(n64[ok] * n32[ok], axis=1)))
        steep = slant[ok] <= GRAZING_FROM_DEG
        if steep.any():
            assert err[steep].max() <= FP32_NORMAL_BOUND_DEG
        assert np.percentile(err, 99) <= FP32_NORMAL_BOUND_DEG


def test_every_surface_type_is_drawn() -> None:
    """The strategy covers every named type (so the properties above are checked on each)."""
    assert set(SPECS) == set(
        __import__("quadprobe.stimuli.geometry", fromlist=["SURFACE_TYPES"]).SURFACE_TYPES
    )
