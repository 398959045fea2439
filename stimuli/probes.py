"""Probe points: the surface point under a pixel, or the visible point with a given normal.

The second is Mingolla & Todd's procedure (d): the points where the gradient is parallel to a
unit normal n satisfy A x + b = R n (Eq. 11), and then D1 = R^2 D2 (Eq. 9), with D1 the
determinant of Q and D2 the determinant bordered by n; for an ellipsoid this is Eq. 10. Where A
is singular the condition changes form: a paraboloid has one point (a linear condition), a
cylinder's or cone's points form a line, and the probe picks the visible point on it nearest a
`near_px` hint.

Visible means: on the side facing the eye (the visible-side normal is n), unclipped, the first
hit of its own eye ray, and on screen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.gbuffer import GBuffer
from quadprobe.stimuli.geometry import Quadric
from quadprobe.stimuli.orientation import slant_tilt_axis, slant_tilt_view
from quadprobe.stimuli.shading import light_towards
from quadprobe.stimuli.tracer import SceneTracer

FloatArray = NDArray[np.float64]

#: A requested normal counts as lying on the set a cylinder or cone can realise when its
#: constraint residual is below this (relative): slant/tilt given in degrees and converted in
#: float64 land within 1e-15 of the set when they are meant to be on it.
CONSTRAINT_TOLERANCE = 1e-9

#: A candidate point is the first hit of its own ray when the traced t agrees to this relative
#: tolerance; the reference kernel's t is good to about 1e-13 (tests/test_reference_truth.py).
SAME_HIT_TOLERANCE = 1e-7


class ProbeError(ValueError):
    """A probe has no visible point; the message says why."""


@dataclass(frozen=True)
class ProbePoint:
    """A resolved probe: the surface point, its image position and its orientation."""

    surface: int
    image_xy: tuple[float, float]
    point: FloatArray
    normal: FloatArray
    slant_deg: float
    tilt_deg: float
    slant_axis_deg: float
    tilt_axis_deg: float
    #: the line of sight through the point, from the eye's side: the point itself
    #: (perspective) or the optical axis (orthographic); the view convention measures from it
    sight: FloatArray | None = None
    #: whether the point is in cast shadow (the ray from it towards the light meets a surface)
    in_shadow: bool = False
    #: angle between the normal and the direction to the light (deg): 90 on the terminator
    light_angle_deg: float = math.nan

    @property
    def line_of_sight(self) -> FloatArray:
        """Return the line of sight through the point (the point itself if not recorded)."""
        return self.point if self.sight is None else self.sight


def _probe_point(
    surface: int, image_xy: tuple[float, float], point: FloatArray, normal: FloatArray, cam: Camera
) -> ProbePoint:
    sv, tv = slant_tilt_view(normal, cam.sight(point))
    sa, ta = slant_tilt_axis(normal)
    return ProbePoint(surface, image_xy, point, normal, float(sv), float(tv), float(sa), float(ta),
                      cam.sight(point))  # fmt: skip


def resolve_pixel(tracer: SceneTracer, i: int, j: int) -> ProbePoint:
    """Return the nearest hit at the centre of pixel (i, j).

    Raises
    ------
    ProbeError
        If the pixel is off screen, or its ray meets no surface.
    """
    cam = tracer.camera
    if not (0 <= i < cam.width and 0 <= j < cam.height):
        raise ProbeError(f"pixel [{i}, {j}] is outside the {cam.width} x {cam.height} screen")
    return _first_hit(tracer, (i + 0.5, j + 0.5), f"pixel [{i}, {j}]",
                      "shows the background: its ray meets no surface")  # fmt: skip


def resolve_image_point(tracer: SceneTracer, image_xy: tuple[float, float]) -> ProbePoint:
    """Return the nearest hit of the ray through an image point (sub-pixel): the point of this
    scene on the line of sight of another scene's probe.

    Raises
    ------
    ProbeError
        If the point is off screen, or its ray meets no surface of this scene.
    """
    cam = tracer.camera
    x, y = float(image_xy[0]), float(image_xy[1])
    if not (0 <= x < cam.width and 0 <= y < cam.height):
        raise ProbeError(f"image point ({x:.2f}, {y:.2f}) is off the screen")
    return _first_hit(tracer, (x, y), f"the line of sight through ({x:.2f}, {y:.2f})",
                      "meets no surface of this scene")  # fmt: skip


def _first_hit(tracer: SceneTracer, xy: tuple[float, float], where: str, missed: str) -> ProbePoint:
    """Return the probe point of the nearest hit of the ray through image point xy, its light
    included; `where` and `missed` word the errors."""
    hits = tracer.trace(np.array([xy[0]]), np.array([xy[1]]), shading=False)
    if hits.surface[0] < 0:
        raise ProbeError(f"{where} {missed}")
    n = np.array([hits.normal[c][0] for c in range(3)])
    if not np.all(np.isfinite(n)):
        raise ProbeError(f"{where} looks exactly at a cone's apex, where no normal exists")
    shadow = bool(hits.shadowed[0]) if hits.shadowed is not None else False
    found = _probe_point(int(hits.surface[0]), xy, hits.point(0), n, tracer.camera)
    return _lit(tracer, found, shadow)


def _lit(tracer: SceneTracer, p: ProbePoint, in_shadow: bool) -> ProbePoint:
    """Return the probe with its light: in cast shadow or not, and its normal's angle from the
    direction to the light (atan2 of the cross and dot products, accurate at any angle)."""
    lv, _ = light_towards(tracer.scene.light, p.point[None, :])
    lv = np.asarray(lv[0], dtype=np.float64)
    angle = math.degrees(math.atan2(float(np.linalg.norm(np.cross(p.normal, lv))),
                                    float(p.normal @ lv)))  # fmt: skip
    return replace(p, in_shadow=in_shadow, light_angle_deg=angle)


# --------------------------------------------------------------------------------------------
# Candidate points with a given normal
# --------------------------------------------------------------------------------------------


def tangent_scale_squared(Q: FloatArray, n: FloatArray) -> float:
    """Return R^2 = D1 / D2 of Eq. 9 for a quadric Q (4x4, eye frame) and unit normal n.

    D1 = det Q; D2 = det of A bordered by n. For a centred ellipsoid this equals
    1 / sum(n_i^2 / a_ii) (Eq. 10). Returns inf where D2 = 0 (the point is at infinity).
    """
    d1 = float(np.linalg.det(Q))
    bordered = np.zeros((4, 4))
    bordered[:3, :3] = Q[:3, :3]
    bordered[:3, 3] = n
    bordered[3, :3] = n
    d2 = float(np.linalg.det(bordered))
    return math.inf if d2 == 0.0 else d1 / d2


@dataclass(frozen=True)
class Candidates:
    """Points with the requested normal: isolated points, or lines p + s v (eye frame)."""

    points: list[FloatArray]
    lines: list[tuple[FloatArray, FloatArray]]
    reason: str = ""


def candidates_with_normal(q: Quadric, n: FloatArray) -> Candidates:
    """Return every point of q where the gradient is parallel to the unit normal n (eye frame)."""
    if q.kind in ("plane", "intersecting_planes", "parallel_planes"):
        return Candidates(
            [], [], f"a {q.kind.replace('_', ' ')} has one orientation per plane; use a pixel probe"
        )
    lam, g, k = q.canonical_form()
    nl = q.rotation.T @ n  # n in the local frame
    null = lam == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_lam = np.where(null, 0.0, 1.0 / np.where(null, 1.0, lam))
    if not null.any():
        # central quadric: Eq. 9 in the rotated (eye-frame) form, centred at x0
        if k == 0.0:
            return _cone_line(q, nl, lam)
        Qc = np.zeros((4, 4))
        Qc[:3, :3] = q.rotation @ q.A @ q.rotation.T
        Qc[3, 3] = k
        r2 = tangent_scale_squared(Qc, n)
        if not (math.isfinite(r2) and r2 > 0.0):
            return Candidates([], [], "no point of this surface has that orientation")
        pts = []
        for rho in (math.sqrt(r2), -math.sqrt(r2)):
            # Eq. 11 in the principal frame, where A is (nearly) diagonal: u = rho A^-1 n
            u = np.asarray(np.linalg.solve(q.A, rho * nl), dtype=np.float64)
            pts.append(q.to_eye(u))
        return Candidates(pts, [])
    linear = null & (g != 0.0)
    if linear.any():
        # paraboloids and the parabolic cylinder: the gradient's axial part is fixed
        w = int(np.flatnonzero(linear)[0])
        if abs(nl[w]) <= CONSTRAINT_TOLERANCE:
            return Candidates(
                [], [], "that orientation is reached only at infinity on this surface"
            )
        rho = g[w] / nl[w]
        free = null & ~linear
        if free.any() and abs(nl[free]).max() > CONSTRAINT_TOLERANCE:
            return Candidates([], [], "no point of this surface has that orientation")
        u = rho * nl * inv_lam
        u[w] = -(float(np.sum(lam * u * u)) + k) / (2.0 * g[w])
        if free.any():
            v = np.zeros(3)
            v[int(np.flatnonzero(free)[0])] = 1.0
            return Candidates([], [(q.to_eye(u), q.rotation @ v)])
        return Candidates([q.to_eye(u)], [])
    # cylinders: normals perpendicular to the axis only; the points form two lines
    w = int(np.flatnonzero(null)[0])
    if abs(nl[w]) > CONSTRAINT_TOLERANCE:
        return Candidates(
            [], [], "a cylinder's normals are perpendicular to its axis; this one is not"
        )
    nl = nl.copy()
    nl[w] = 0.0
    denom = float(np.sum(nl * nl * inv_lam))
    r2 = -k / denom if denom != 0.0 else math.inf
    if not (math.isfinite(r2) and r2 > 0.0):
        return Candidates([], [], "no point of this surface has that orientation")
    axis = q.rotation[:, w]
    lines = [(q.to_eye(rho * nl * inv_lam), axis) for rho in (math.sqrt(r2), -math.sqrt(r2))]
    return Candidates([], lines)


def _cone_line(q: Quadric, nl: FloatArray, lam: FloatArray) -> Candidates:
    terms = nl * nl / lam
    if abs(float(np.sum(terms))) > CONSTRAINT_TOLERANCE * float(np.sum(np.abs(terms))):
        return Candidates([], [], "no point of this cone has that orientation")
    direction = q.rotation @ (nl / lam)
    return Candidates([], [(q.center.copy(), direction / np.linalg.norm(direction))])


# --------------------------------------------------------------------------------------------
# Visibility and choice
# --------------------------------------------------------------------------------------------


def _visibility(
    tracer: SceneTracer, index: int, n: FloatArray, pts: FloatArray
) -> tuple[NDArray[np.bool_], list[str]]:
    """Return which candidate points are visible, and why each invisible one is not."""
    cam = tracer.camera
    q = tracer.scene.surfaces[index].quadric
    reasons = [""] * len(pts)
    ok = np.ones(len(pts), dtype=bool)
    img = cam.project(pts)
    for m, x in enumerate(pts):
        if x[2] <= 0:
            ok[m], reasons[m] = False, "behind the eye"
        elif float(n @ cam.sight(x)) >= 0:
            ok[m], reasons[m] = False, "on the side facing away from the eye"
        elif not bool(q.inside_clip(x)):
            ok[m], reasons[m] = False, "clipped away"
        elif not bool(cam.on_screen(img[m])):
            ok[m], reasons[m] = (
                False,
                f"off screen (at image x, y = {img[m][0]:.1f}, {img[m][1]:.1f})",
            )
    idx = np.flatnonzero(ok)
    if idx.size:
        hits = tracer.trace(img[idx, 0], img[idx, 1], shading=False)
        t_pt = pts[idx, 2] / cam.z_p
        for r, m in enumerate(idx.tolist()):
            s = int(hits.surface[r])
            same = s == index and abs(hits.t[r] - t_pt[r]) <= SAME_HIT_TOLERANCE * t_pt[r]
            if not same:
                ok[m] = False
                if s == index:
                    reasons[m] = "occluded by the surface itself (it faces the eye from behind)"
                elif s >= 0:
                    reasons[m] = f"occluded by surface {s}"
                else:
                    reasons[m] = "not hit by its own eye ray"
    return ok, reasons


def _line_samples(cam: Camera, p: FloatArray, v: FloatArray, hint: FloatArray) -> FloatArray:
    """Return points of the line p + s v whose images sample the on-screen part every 0.5 px,
    plus the point whose image is nearest the hint."""
    # image of the line: through the images of two points in front of the eye
    s_vals = np.linspace(-1.0, 1.0, 5) * max(1.0, float(np.linalg.norm(p)))
    pts = p + s_vals[:, None] * v
    front = pts[:, 2] > 0
    if front.sum() < 2:
        return np.empty((0, 3))
    img = cam.project(pts[front])
    a, b = img[0], img[-1]
    direc = b - a
    length = float(np.linalg.norm(direc))
    if length == 0.0:
        return pts[front][:1]
    u = direc / length
    # screen-spanning range along the image line, and the foot of the hint
    diag = math.hypot(cam.width, cam.height)
    foot = float((hint - a) @ u)
    c_img = np.array([cam.width / 2, cam.height / 2])
    mid = float((c_img - a) @ u)
    taus = np.concatenate([[foot], np.arange(mid - diag, mid + diag, 0.5)])
    targets = a + taus[:, None] * u
    # back-project each image point onto the 3D line: x ~ s v + p along the target's ray
    rays = cam.ray_through_image_point(targets)
    origins = cam.ray_origin_at_image_point(targets)
    out = []
    for o, r in zip(origins, rays, strict=True):
        # least squares for p + s v = o + t r: columns [v, -r]
        M = np.column_stack([v, -r])
        sol, *_ = np.linalg.lstsq(M, o - p, rcond=None)
        out.append(p + sol[0] * v)
    return np.array(out)


def resolve_normal(
    tracer: SceneTracer,
    index: int,
    normal: FloatArray,
    near_px: tuple[float, float] | None = None,
) -> ProbePoint:
    """Return the visible point of surface `index` whose visible-side normal is `normal`.

    Raises
    ------
    ProbeError
        If no such visible point exists; the message gives the reason.
    """
    if not 0 <= index < len(tracer.scene.surfaces):
        raise ProbeError(
            f"surface index {index} is out of range (the scene has {len(tracer.scene.surfaces)})"
        )
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    q = tracer.scene.surfaces[index].quadric
    cand = candidates_with_normal(q, n)
    cam = tracer.camera
    if cand.lines and near_px is None:
        raise ProbeError(
            f"on a {q.kind.replace('_', ' ')} the points with this orientation form a line; "
            "give near_px: [x, y] to choose one"
        )
    pts_list = list(cand.points)
    if cand.lines:
        hint = np.asarray(near_px, dtype=np.float64)
        for p, v in cand.lines:
            pts_list.extend(_line_samples(cam, p, v, hint))
    if not pts_list:
        raise ProbeError(cand.reason or "no point of this surface has that orientation")
    pts = np.array(pts_list)
    ok, reasons = _visibility(tracer, index, n, pts)
    if not ok.any():
        shown = sorted({r for r in reasons if r})
        raise ProbeError("the points with this orientation are not visible: " + "; ".join(shown))
    idx = np.flatnonzero(ok)
    if near_px is not None:
        img = cam.project(pts[idx])
        best = idx[int(np.argmin(np.linalg.norm(img - np.asarray(near_px), axis=1)))]
    else:
        best = idx[int(np.argmin(pts[idx, 2]))]
    x = pts[best]
    img_x = cam.project(x)
    found = _probe_point(index, (float(img_x[0]), float(img_x[1])), x, n, cam)
    shadow = False
    if tracer.scene.light.cast_shadows:
        hits = tracer.trace(np.array([img_x[0]]), np.array([img_x[1]]), shading=False)
        shadow = bool(hits.shadowed[0]) if hits.shadowed is not None else False
    return _lit(tracer, found, shadow)


# --------------------------------------------------------------------------------------------
# Probe grids
# --------------------------------------------------------------------------------------------

#: Within one surface, neighbouring pixels whose depths differ by more than this many pixel
#: footprints (z / z_p; 1 px at any depth for parallel rays) are split by a self-occluding
#: edge; a plane would need a view slant of atan(25) = 87.7 degrees to reach it.
DEPTH_JUMP_FOOTPRINTS = 25.0


#: Pixel lookups per step of `far_from_edges` (bounds its memory: a bool array this long).
_LOOKUPS_PER_STEP = 1 << 22


def far_from_edges(
    ok: NDArray[np.bool_], i: NDArray[np.int64], j: NDArray[np.int64], margin_px: float
) -> NDArray[np.bool_]:
    """Return, for each pixel (i[k], j[k]), whether it is usable and at least `margin_px` from
    every unusable pixel, the screen's border counting as unusable.

    Distances are between pixel centres less half a pixel: pixel p passes when every pixel q
    with |p - q| - 0.5 < margin_px is usable (and on the screen). This is the Euclidean distance
    transform's verdict (tests/test_grid_probes.py checks them against each other), computed
    only at the given pixels: a lattice has a few hundred, the screen millions.
    """
    h, w = ok.shape
    reach = max(0, math.ceil(margin_px + 0.5))
    d = np.arange(-reach, reach + 1)
    ox, oy = (a.ravel() for a in np.meshgrid(d, d))
    near = np.sqrt((ox * ox + oy * oy).astype(np.float64)) - 0.5 < margin_px
    ox, oy = ox[near], oy[near]
    padded = np.zeros((h + 2 * reach + 2, w + 2 * reach + 2), dtype=bool)
    pad = reach + 1
    padded[pad : pad + h, pad : pad + w] = ok
    flat = padded.ravel()
    offsets = oy * padded.shape[1] + ox
    centres = (np.asarray(j) + pad) * padded.shape[1] + (np.asarray(i) + pad)
    out = np.empty(centres.shape, dtype=bool)
    step = max(1, _LOOKUPS_PER_STEP // max(1, offsets.size))
    for a in range(0, centres.size, step):
        c = centres[a : a + step]
        out[a : a + step] = flat[c] & flat[c[:, None] + offsets[None, :]].all(axis=1)
    return out


def grid_pixels(
    g: GBuffer,
    camera: Camera,
    *,
    spacing_px: float,
    margin_px: float,
    pattern: Literal["square", "hex"],
    surface: int | None = None,
    lit_only: bool = False,
) -> list[tuple[int, int]]:
    """Return the pixels of a lattice that lie on the visible surface, away from its edges.

    The lattice is anchored at the optical axis: square, or hex (rows spacing * sqrt(3)/2
    apart, alternate rows shifted by half a spacing). A lattice point is kept when the pixel it
    falls in shows `surface` (any surface if None) and lies at least `margin_px` from every edge:
    the silhouette, a clip edge, another surface in front or behind, or a self-occluding edge
    (a depth jump of more than `DEPTH_JUMP_FOOTPRINTS` pixel footprints), and with `lit_only`
    the edge of a cast shadow, whose points are left out. Distances are between
    pixel centres, measured to the nearest pixel across the edge, less half a pixel. Points come
    in row-major order (top to bottom, left to right).

    Raises
    ------
    ProbeError
        For a spacing that is not positive, a negative margin, or no point left.
    """
    if not spacing_px > 0:
        raise ProbeError(f"grid spacing must be positive, not {spacing_px}")
    if not margin_px >= 0:
        raise ProbeError(f"grid margin must be 0 or more, not {margin_px}")
    surf: NDArray[np.int64] = g.full("surface")  # type: ignore[assignment]
    mask = surf >= 0 if surface is None else surf == surface
    if lit_only:  # a shadow's edge is an edge like the others
        mask &= ~g.full("shadowed").astype(bool)
    # self-occluding edges: depth jumps between neighbours on the same surface
    z = np.where(mask, g.full("t"), 0.0) * camera.z_p
    ok = mask.copy()
    whole = slice(None)
    for a, b in (((slice(None, -1), whole), (slice(1, None), whole)),
                 ((whole, slice(None, -1)), (whole, slice(1, None)))):  # fmt: skip
        za, zb = z[a], z[b]
        footprint = 1.0 if camera.orthographic else np.fmin(za, zb) / camera.z_p
        limit = DEPTH_JUMP_FOOTPRINTS * footprint
        cut = mask[a] & mask[b] & (surf[a] == surf[b]) & (np.abs(za - zb) > limit)
        ok[a] &= ~cut
        ok[b] &= ~cut
    cx, cy = camera.axis_px
    h, w = mask.shape
    dy = spacing_px * (math.sqrt(3.0) / 2.0 if pattern == "hex" else 1.0)
    rows = np.arange(math.floor(-cy / dy), math.ceil((h - cy) / dy) + 1)
    lattice: list[tuple[int, int]] = []
    for r in rows:
        y = cy + r * dy
        shift = 0.5 * spacing_px if (pattern == "hex" and r % 2) else 0.0
        ks = np.arange(
            math.floor((-cx - shift) / spacing_px), math.ceil((w - cx - shift) / spacing_px) + 1
        )
        for x in cx + shift + ks * spacing_px:
            i, j = math.floor(x), math.floor(y)
            if 0 <= i < w and 0 <= j < h and ok[j, i]:
                lattice.append((i, j))
    out: list[tuple[int, int]] = []
    if lattice:
        ii, jj = (np.array(c, dtype=np.int64) for c in zip(*lattice, strict=True))
        far = far_from_edges(ok, ii, jj, margin_px)
        out = [p for p, keep in zip(lattice, far.tolist(), strict=True) if keep]
    if not out:
        raise ProbeError(
            f"no grid point (spacing {spacing_px:g} px, {pattern}) lies on the visible surface at "
            f"least {margin_px:g} px from its edges"
        )
    return sorted(set(out), key=lambda p: (p[1], p[0]))
