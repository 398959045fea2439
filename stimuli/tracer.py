"""Tracing a scene: the nearest hit over its surfaces at every pixel, by the NumPy kernel
(`quadprobe.stimuli.reference`), in blocks of pixels, into a G-buffer (`render_gbuffer`); and the
ray queries of single points (shadows, probes) through `SceneTracer`."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.gbuffer import GBuffer, ViewGeometry, filled_array
from quadprobe.stimuli.orientation import slant_tilt_axis, slant_tilt_view
from quadprobe.stimuli.prepare import (
    DTYPES,
    FloatArray,
    Method,
    Precision,
    Vec3,
    local_components,
    prepare_surface,
    take,
    vdot,
)
from quadprobe.stimuli.reference import (
    KernelConstants,
    SurfaceHits,
    intersect_surface,
    intersect_textbook,
    self_shadow,
    shadow_hits,
    surface_normal,
)
from quadprobe.stimuli.scene import Scene
from quadprobe.stimuli.shading import light_towards, shade

#: Rows per block of the G-buffer: blocks of about 64k pixels keep every temporary array of the
#: kernel in the second-level cache.
BLOCK_PIXELS = 1 << 16


@dataclass(frozen=True)
class RayHits:
    """Nearest hits of a scene for a flat set of rays given by image points (NaN where none)."""

    surface: NDArray[np.int64]
    t: NDArray[np.float64]
    normal: Vec3
    direction: Vec3
    local: Vec3
    luminance: NDArray[np.float64]
    #: where the rays start: the eye (zeros) or, orthographic, the eye's plane
    origin: Vec3 | None = None
    #: whether each hit is in cast shadow (False where none is cast, or no surface is hit)
    shadowed: NDArray[np.bool_] | None = None

    def point(self, m: int) -> NDArray[np.float64]:
        """Return the eye-frame hit point of ray m (float64; NaN where it missed)."""
        d = np.array([float(self.direction[c][m]) for c in range(3)])
        o = np.zeros(3) if self.origin is None else np.array([float(c[m]) for c in self.origin])
        out: NDArray[np.float64] = o + float(self.t[m]) * d
        return out


class SceneTracer:
    """Casts rays through image points into a scene with the reference kernel."""

    def __init__(
        self,
        scene: Scene,
        camera: Camera,
        *,
        precision: Precision = "fp64",
        method: Method = "robust",
    ) -> None:
        self.scene = scene
        camera = scene.camera_of(camera)
        self.camera = camera
        self.precision: Precision = precision
        self.method: Method = method
        if method == "textbook" and (scene.light.cast_shadows or scene.light.is_point):
            raise ValueError(
                "the textbook method is kept for error studies of a distant light without "
                "shadows; use the robust method for shadows and point lights"
            )
        self.dtype = DTYPES[precision]
        self.prepared = [prepare_surface(s.quadric, camera) for s in scene.surfaces]
        self.constants = [KernelConstants.of(p, camera, precision) for p in self.prepared]

    def _hits(
        self, idx: int, px: FloatArray, py: FloatArray
    ) -> tuple[FloatArray, SurfaceHits | tuple[FloatArray, Vec3]]:
        if self.method == "robust":
            hits = intersect_surface(px, py, self.constants[idx])
            return hits.t, hits
        tb = intersect_textbook(px, py, self.prepared[idx].quadric, self.camera, self.precision)
        return tb[0], tb

    def trace(
        self,
        px: FloatArray,
        py: FloatArray,
        *,
        shading: bool = True,
        rect: tuple[float, float, float, float] | None = None,
    ) -> RayHits:
        """Return the nearest hits of rays through image points (px, py), and their luminance.

        Geometry is computed for every surface whose screen bounds contain the ray; normals,
        local coordinates and shading only for the surface that is nearest. `rect` (x_lo, x_hi,
        y_lo, y_hi), when given, bounds the points and spares the per-ray bounds test.
        """
        dt = self.dtype
        px = np.asarray(px, dtype=dt)
        py = np.asarray(py, dtype=dt)
        n = px.shape[0]
        best_t, best, per_surface = self._nearest(px, py, rect)

        cx, cy = self.camera.axis_px
        origin: Vec3 | None = None
        if self.camera.orthographic:
            zero = np.zeros(n, dtype=dt)
            direction = (zero, zero, np.broadcast_to(dt(self.camera.z_p), (n,)))
            origin = (px - dt(cx), dt(cy) - py, zero)
        else:
            direction = (px - dt(cx), dt(cy) - py, np.broadcast_to(dt(self.camera.z_p), (n,)))
        normal = tuple(filled_array((n,), np.nan, dt) for _ in range(3))
        local = tuple(filled_array((n,), np.nan, dt) for _ in range(3))
        lum = np.empty(n, dtype=np.float64)
        lum.fill(self.scene.background_luminance)
        light = self.scene.light
        shadowed = np.zeros(n, dtype=bool)
        for idx, sel, hits in per_surface:
            won = best[sel] == idx
            if not won.any():
                continue
            won_local: NDArray[np.bool_] | slice
            if won.all():
                won_local, rows = slice(None), sel
            else:
                won_local = won
                rows = np.flatnonzero(won) if isinstance(sel, slice) else sel[won]
            if isinstance(hits, SurfaceHits):
                k = self.constants[idx]
                o = take(hits.o, won_local)
                d = take(hits.d, won_local)
                s = hits.s[won_local]
                nv = surface_normal(o, d, s, k)
                lp = tuple(o[i] + s * d[i] + k.u1[i] for i in range(3))
            else:
                g = take(hits[1], won_local)
                dd = take(direction, rows)
                with np.errstate(divide="ignore", invalid="ignore"):
                    inv = 1 / np.sqrt(vdot(g, g))
                inv = np.where(vdot(g, dd) > 0, -inv, inv)
                with np.errstate(invalid="ignore"):
                    nv = (g[0] * inv, g[1] * inv, g[2] * inv)
                q = self.prepared[idx].quadric
                tt = best_t[rows].astype(np.float64)
                pts = np.stack([tt * dd[i] for i in range(3)], axis=-1)
                if origin is not None:
                    pts = pts + np.stack(take(origin, rows), axis=-1)
                loc = q.to_local(pts).astype(dt)
                lp = (loc[:, 0], loc[:, 1], loc[:, 2])
            for i in range(3):
                normal[i][rows] = nv[i]
                local[i][rows] = lp[i]
            towards: FloatArray | None = None
            direct: FloatArray | None = None
            if light.is_point or light.cast_shadows:
                dd = take(direction, rows)
                t_rows = best_t[rows]
                x_eye = np.stack([t_rows * dd[i] for i in range(3)], axis=-1)
                if origin is not None:
                    x_eye = x_eye + np.stack(take(origin, rows), axis=-1)
                towards, direct = light_towards(light, x_eye)
                if light.cast_shadows and isinstance(hits, SurfaceHits):
                    sh = self._in_shadow(idx, hits, won_local, x_eye, towards)
                    shadowed[rows] = sh
                    direct = direct * ~sh
            if shading:
                surf = self.scene.surfaces[idx]
                view = -np.stack(take(direction, rows), axis=-1)
                lum[rows] = shade(
                    np.stack(nv, axis=-1),
                    view.astype(np.float64),
                    np.stack(lp, axis=-1),
                    light,
                    surf.material,
                    surf.texture,
                    towards=towards,
                    direct=direct,
                )
        with np.errstate(invalid="ignore"):
            t_out = np.where(best >= 0, best_t, np.nan).astype(np.float64)
        return RayHits(
            surface=best,
            t=t_out,
            normal=(normal[0], normal[1], normal[2]),
            direction=direction,
            local=(local[0], local[1], local[2]),
            luminance=lum,
            origin=origin,
            shadowed=shadowed,
        )

    def _nearest(
        self, px: FloatArray, py: FloatArray, rect: tuple[float, float, float, float] | None
    ) -> tuple[
        FloatArray,
        NDArray[np.int64],
        list[tuple[int, NDArray[np.intp] | slice, SurfaceHits | tuple[FloatArray, Vec3]]],
    ]:
        """Return each ray's nearest hit distance and surface (inf and -1: none), and each
        surface's hits over the rays its screen bounds hold (`trace`)."""
        dt = self.dtype
        n = px.shape[0]
        best_t = np.empty(n, dtype=dt)
        best_t.fill(np.inf)
        best = np.empty(n, dtype=np.int64)
        best.fill(-1)
        per_surface: list[
            tuple[int, NDArray[np.intp] | slice, SurfaceHits | tuple[FloatArray, Vec3]]
        ] = []
        for idx, prep in enumerate(self.prepared):
            i_lo, i_hi, j_lo, j_hi = prep.bounds
            sel: NDArray[np.intp] | slice
            if (
                rect is not None
                and rect[0] >= i_lo
                and rect[1] < i_hi
                and rect[2] >= j_lo
                and rect[3] < j_hi
            ):
                sel = slice(None)
            elif rect is not None and (
                rect[1] < i_lo or rect[0] >= i_hi or rect[3] < j_lo or rect[2] >= j_hi
            ):
                continue
            else:
                inside = (px >= i_lo) & (px < i_hi) & (py >= j_lo) & (py < j_hi)
                if inside.all():
                    sel = slice(None)
                else:
                    sel = np.flatnonzero(inside)
                    if sel.size == 0:
                        continue
            t, hits = self._hits(idx, px[sel], py[sel])
            with np.errstate(invalid="ignore"):
                nearer = t < best_t[sel]
            if isinstance(sel, slice):
                best_t[nearer] = t[nearer]
                best[nearer] = idx
            else:
                best_t[sel[nearer]] = t[nearer]
                best[sel[nearer]] = idx
            per_surface.append((idx, sel, hits))
        return best_t, best, per_surface

    def _in_shadow(
        self,
        idx: int,
        hits: SurfaceHits,
        won: NDArray[np.bool_] | slice,
        x_eye: FloatArray,
        towards: FloatArray,
    ) -> NDArray[np.bool_]:
        """Return whether the hits of surface idx that won (eye frame x_eye, light vectors
        `towards`) are in cast shadow: of their own surface (the other root of their shadow
        ray, `self_shadow`) or of any other surface of the scene, on screen or not."""
        k = self.constants[idx]
        point = self.scene.light.is_point
        o, d, s = take(hits.o, won), take(hits.d, won), hits.s[won]
        p = (o[0] + s * d[0], o[1] + s * d[1], o[2] + s * d[2])
        lv = (towards[:, 0], towards[:, 1], towards[:, 2])
        out = self_shadow(p, local_components(k.R, lv), point, k)
        for j, kj in enumerate(self.constants):
            if j == idx:
                continue
            assert kj.x1 is not None
            rel = (x_eye[:, 0] - kj.x1[0], x_eye[:, 1] - kj.x1[1], x_eye[:, 2] - kj.x1[2])
            out |= shadow_hits(local_components(kj.R, rel), local_components(kj.R, lv), point, kj)
        return out


def union_bounds(rects: list[tuple[int, int, int, int]]) -> tuple[int, int, int, int]:
    """Return the smallest rectangle holding every non-empty one of `rects` (pixel bounds)."""
    live = [r for r in rects if r[0] < r[1] and r[2] < r[3]]
    if not live:
        return (0, 0, 0, 0)
    return (
        min(r[0] for r in live),
        max(r[1] for r in live),
        min(r[2] for r in live),
        max(r[3] for r in live),
    )


def render_gbuffer(
    scene: Scene,
    camera: Camera,
    *,
    precision: Precision = "fp64",
    method: Method = "robust",
    workers: int | None = None,
) -> GBuffer:
    """Return the G-buffer of a scene: the nearest visible hit of each pixel centre's ray.

    Only pixels inside the screen bounds of some surface are traced; the rest are misses.
    With ``antialias: n`` the luminance averages n x n rays per pixel; the geometry is that of
    the pixel centre. Blocks of rows are traced on `workers` threads (default: one per CPU);
    NumPy releases the interpreter lock inside its array operations.
    """
    start = time.perf_counter()
    tracer = SceneTracer(scene, camera, precision=precision, method=method)
    window = union_bounds([p.bounds for p in tracer.prepared])
    i_lo, i_hi, j_lo, j_hi = window
    h, w = j_hi - j_lo, i_hi - i_lo
    hit = np.zeros((h, w), dtype=bool)
    surface = np.empty((h, w), dtype=np.int64)
    t = np.empty((h, w))
    point = np.empty((h, w, 3))
    normal = np.empty((h, w, 3))
    angles = np.empty((4, h, w))
    lum = np.empty((h, w))
    shadowed = np.zeros((h, w), dtype=bool) if scene.light.cast_shadows else None
    n_aa = scene.antialias
    offsets = (np.arange(n_aa) + 0.5) / n_aa
    rows_per_block = max(1, BLOCK_PIXELS // max(1, w))

    def block(j0: int) -> None:
        j1 = min(j_hi, j0 + rows_per_block)
        bh = j1 - j0
        ii = np.tile(np.arange(i_lo, i_hi, dtype=np.float64), bh)
        jj = np.repeat(np.arange(j0, j1, dtype=np.float64), w)
        rect = (i_lo + 0.5, i_hi - 0.5, j0 + 0.5, j1 - 0.5)
        hits = tracer.trace(ii + 0.5, jj + 0.5, rect=rect)
        r = slice(j0 - j_lo, j1 - j_lo)
        hit[r] = (hits.surface >= 0).reshape(bh, w)
        surface[r] = hits.surface.reshape(bh, w)
        if shadowed is not None and hits.shadowed is not None:
            shadowed[r] = hits.shadowed.reshape(bh, w)
        t[r] = hits.t.reshape(bh, w)
        nrm = np.stack(hits.normal, axis=-1).astype(np.float64, copy=False)
        dirs = np.stack(hits.direction, axis=-1).astype(np.float64, copy=False)
        normal[r] = nrm.reshape(bh, w, 3)
        pts = hits.t[:, None] * dirs
        if hits.origin is not None:
            pts = pts + np.stack(hits.origin, axis=-1).astype(np.float64, copy=False)
        point[r] = pts.reshape(bh, w, 3)
        sv, tv = slant_tilt_view(nrm, dirs)
        sa, ta = slant_tilt_axis(nrm)
        for a_i, arr in enumerate((sv, tv, sa, ta)):
            angles[a_i, r] = arr.reshape(bh, w)
        if n_aa == 1:
            lum[r] = hits.luminance.reshape(bh, w)
        else:
            acc = np.zeros(ii.shape[0])
            for oy in offsets:
                for ox in offsets:
                    sub_rect = (i_lo + ox, i_hi - 1 + ox, j0 + oy, j1 - 1 + oy)
                    acc += tracer.trace(ii + ox, jj + oy, rect=sub_rect).luminance
            lum[r] = (acc / n_aa**2).reshape(bh, w)

    starts = list(range(j_lo, j_hi, rows_per_block))
    n_workers = workers if workers is not None else (os.cpu_count() or 1)
    if n_workers > 1 and len(starts) > 1:
        from concurrent.futures import ThreadPoolExecutor  # imported only where it is used

        with ThreadPoolExecutor(max_workers=n_workers) as pool:
            list(pool.map(block, starts))
    else:
        for j0 in starts:
            block(j0)
    elapsed = (time.perf_counter() - start) * 1000.0
    return GBuffer(
        width=camera.width,
        height=camera.height,
        window=window,
        hit=hit,
        surface=surface,
        t=t,
        normal=normal,
        luminance=lum,
        background_luminance=scene.background_luminance,
        render_ms=elapsed,
        derive=ViewGeometry(point, angles[0], angles[1], angles[2], angles[3]),
        shadowed=shadowed,
    )
