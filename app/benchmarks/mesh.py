"""Tessellated quadrics drawn as triangle meshes: what a general-purpose toolkit would offer.

The comparison for the benchmark: the same surface as a triangle mesh with vertex normals taken
from the exact gradient, rasterised by moderngl with the normals interpolated across each
triangle (Gouraud-style geometry, Phong-style normal interpolation, Lambert shading per pixel).
Three tessellations:

* ``uv``: latitude-longitude grid of an ellipsoid (n latitude bands, 2n longitudes);
* ``ico``: an icosahedron subdivided `n` times, pushed onto the ellipsoid;
* ``grid``: an n x n grid over the (u, v) clip rectangle of a surface that is a graph over
  u, v (paraboloids: the local equation is linear in w).

Only the geometry of the pixel-centre hit is produced (float32 targets), in the `GBuffer` terms
of the reference, so the errors of a mesh are measured exactly like those of the ray solvers.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

import moderngl
import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.gbuffer import GBuffer, ViewGeometry
from quadprobe.stimuli.geometry import Quadric
from quadprobe.stimuli.gl.program import shader_source, specialise
from quadprobe.stimuli.scene import Scene
from quadprobe.stimuli.shading import light_direction

MeshStyle = Literal["uv", "ico", "grid"]


class MeshError(ValueError):
    """A surface that the requested tessellation cannot represent."""


@dataclass(frozen=True)
class Mesh:
    """Triangles of a tessellated surface, in the eye frame (px)."""

    style: MeshStyle
    resolution: int
    positions: NDArray[np.float32]  # (N, 3)
    normals: NDArray[np.float32]  # (N, 3), unit gradient direction at each vertex
    triangles: NDArray[np.uint32]  # (M, 3)

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])


def _finish(
    q: Quadric, style: MeshStyle, n: int, local: NDArray[np.float64], tris: NDArray[np.int64]
) -> Mesh:
    """Return the mesh of local-frame vertices: eye-frame positions and exact vertex normals.

    Each triangle is wound so that its geometric normal points the way of the gradient at its
    vertices; the fragment shader then knows from its facing which side the eye sees.
    """
    grad = local @ q.A.T + q.g
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    eye = local @ q.rotation.T + q.center
    p0, p1, p2 = (local[tris[:, k]] for k in range(3))
    face = np.cross(p1 - p0, p2 - p0)
    along = np.sum(face * (grad[tris[:, 0]] + grad[tris[:, 1]] + grad[tris[:, 2]]), axis=1)
    tris = np.where((along < 0)[:, None], tris[:, [0, 2, 1]], tris)
    return Mesh(
        style=style,
        resolution=n,
        positions=eye.astype(np.float32),
        normals=(grad @ q.rotation.T).astype(np.float32),
        triangles=tris.astype(np.uint32),
    )


def _semi_axes(q: Quadric) -> NDArray[np.float64]:
    """Return the semi-axes of an unclipped sphere or ellipsoid (the uv and ico meshes)."""
    if q.kind not in ("sphere", "ellipsoid") or q.clip is not None:
        raise MeshError(f"uv and ico meshes need an unclipped sphere or ellipsoid, not {q.kind}")
    axes: NDArray[np.float64] = 1.0 / np.sqrt(np.diag(q.A) / -q.k)
    return axes


def uv_mesh(q: Quadric, n: int) -> Mesh:
    """Return a latitude-longitude mesh of an unclipped ellipsoid: n bands, 2n longitudes."""
    if n < 2:
        raise MeshError(f"a uv mesh needs at least 2 latitude bands, not {n}")
    axes = _semi_axes(q)
    theta = np.linspace(0.0, math.pi, n + 1)
    phi = np.linspace(0.0, 2.0 * math.pi, 2 * n + 1)[:-1]
    th, ph = np.meshgrid(theta[1:-1], phi, indexing="ij")
    ring = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1)
    unit = np.concatenate([[[0.0, 0.0, 1.0]], ring.reshape(-1, 3), [[0.0, 0.0, -1.0]]])
    m = 2 * n
    south = len(unit) - 1

    def v(r: int, c: int) -> int:  # ring r (0 .. n-2), column c
        return 1 + r * m + c % m

    tris = [(0, v(0, c), v(0, c + 1)) for c in range(m)]
    for r in range(n - 2):
        for c in range(m):
            tris += [
                (v(r, c), v(r + 1, c), v(r + 1, c + 1)),
                (v(r, c), v(r + 1, c + 1), v(r, c + 1)),
            ]
    tris += [(v(n - 2, c), south, v(n - 2, c + 1)) for c in range(m)]
    return _finish(q, "uv", n, unit * axes, np.array(tris))


def ico_mesh(q: Quadric, level: int) -> Mesh:
    """Return an icosahedron subdivided `level` times (20 * 4^level triangles) on an ellipsoid."""
    if not 0 <= level <= 8:
        raise MeshError(f"ico subdivision level must be 0..8, not {level}")
    axes = _semi_axes(q)
    p = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [
        (-1, p, 0), (1, p, 0), (-1, -p, 0), (1, -p, 0), (0, -1, p), (0, 1, p),
        (0, -1, -p), (0, 1, -p), (p, 0, -1), (p, 0, 1), (-p, 0, -1), (-p, 0, 1),
    ]  # fmt: skip
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
        (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
        (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]  # fmt: skip
    pts = [np.array(v, dtype=np.float64) / np.linalg.norm(v) for v in verts]
    midpoint: dict[tuple[int, int], int] = {}  # edge -> its midpoint, for one level

    def mid(a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in midpoint:
            m = pts[a] + pts[b]
            pts.append(m / np.linalg.norm(m))
            midpoint[key] = len(pts) - 1
        return midpoint[key]

    for _ in range(level):
        midpoint.clear()
        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return _finish(q, "ico", level, np.array(pts) * axes, np.array(faces))


def grid_mesh(q: Quadric, n: int) -> Mesh:
    """Return an n x n grid over the (u, v) clip rectangle of a graph surface w = w(u, v)."""
    if n < 1:
        raise MeshError(f"a grid mesh needs at least 1 cell per side, not {n}")
    diag = np.diag(np.diag(q.A))
    graph = np.array_equal(q.A, diag) and q.A[2, 2] == 0.0 and q.g[2] != 0.0
    clip = q.clip
    if not graph or clip is None or clip.frame != "local":
        raise MeshError(f"a grid mesh needs a paraboloid clipped in u and v, not {q.kind}")
    lo, hi = clip.lo, clip.hi
    if not (np.all(np.isfinite(lo[:2])) and np.all(np.isfinite(hi[:2]))) or np.isfinite(
        lo[2]
    ) | np.isfinite(hi[2]):
        raise MeshError("a grid mesh needs finite u and v clip ranges and no w clip")
    u, v = np.meshgrid(np.linspace(lo[0], hi[0], n + 1), np.linspace(lo[1], hi[1], n + 1))
    a, g = np.diag(q.A), q.g
    w = -(a[0] * u * u + a[1] * v * v + 2 * g[0] * u + 2 * g[1] * v + q.k) / (2 * g[2])
    local = np.stack([u, v, w], axis=-1).reshape(-1, 3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a0, a1, b0, b1 = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    tris = np.concatenate(
        [np.stack([a0, b0, b1], -1).reshape(-1, 3), np.stack([a0, b1, a1], -1).reshape(-1, 3)]
    )
    return _finish(q, "grid", n, local, tris)


def tessellate(q: Quadric, style: MeshStyle, n: int) -> Mesh:
    """Return the mesh of a surface in one of the tessellations of the module docstring."""
    if style == "uv":
        return uv_mesh(q, n)
    if style == "ico":
        return ico_mesh(q, n)
    if style == "grid":
        return grid_mesh(q, n)
    raise MeshError(f"unknown tessellation {style!r}; known: uv, ico, grid")


class MeshDrawing:
    """A mesh uploaded once to a context, drawn as a G-buffer or a luminance image."""

    def __init__(self, ctx: moderngl.Context, mesh: Mesh, scene: Scene, camera: Camera) -> None:
        if len(scene.surfaces) != 1:
            raise MeshError("a mesh drawing holds one surface")
        surf = scene.surfaces[0]
        if surf.texture.kind != "none" or surf.material.specular > 0:
            raise MeshError("mesh drawings are Lambert-shaded only (no texture, no highlight)")
        self.ctx, self.mesh, self.scene, self.camera = ctx, mesh, scene, camera
        # a closed surface seen from outside is drawn as a solid (back faces culled); from
        # inside (f(eye) < 0) or for an open patch, both sides are drawn
        eye_inside = float(surf.quadric.homogeneous[3, 3]) < 0.0
        self.closed = mesh.style in ("uv", "ico") and not eye_inside
        z = mesh.positions[:, 2].astype(np.float64)
        far = float(z.max()) * 1.01 + 1.0
        near = max(float(z.min()) * 0.99, 1e-3 * far, 0.5)
        self._image_fbo: moderngl.Framebuffer | None = None
        self._image_targets: list[moderngl.Renderbuffer] = []
        self._programs: dict[bool, moderngl.Program] = {}
        self._vaos: dict[bool, moderngl.VertexArray] = {}
        data = np.hstack([mesh.positions, mesh.normals]).astype(np.float32)
        with ctx:
            self._vbo = ctx.buffer(data.tobytes())
            self._ibo = ctx.buffer(mesh.triangles.astype(np.uint32).tobytes())
            for gbuffer in (True, False):
                defines = {"OUTPUT_GBUFFER": gbuffer}
                prog = ctx.program(
                    vertex_shader=specialise(shader_source("mesh.vert"), defines),
                    fragment_shader=specialise(shader_source("mesh.frag"), defines),
                )
                light = scene.light
                values = {
                    "u_camera": (*camera.axis_px, camera.z_p),
                    "u_screen": (camera.width, camera.height),
                    "u_depth": (near, far),
                    "u_light": tuple(light_direction(light)),
                    "u_ambient": light.ambient,
                    "u_intensity": light.intensity,
                    "u_albedo": surf.material.albedo,
                    "u_zp": camera.z_p,
                }
                for name, value in values.items():
                    if name in prog:
                        uniform = prog[name]
                        assert isinstance(uniform, moderngl.Uniform), name
                        uniform.value = value
                self._programs[gbuffer] = prog
                self._vaos[gbuffer] = ctx.vertex_array(
                    prog, [(self._vbo, "3f 3f", "in_pos", "in_normal")], self._ibo
                )

    def _render(self, fbo: moderngl.Framebuffer, gbuffer: bool) -> float:
        ctx = self.ctx
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.front_face = "cw"
        flags = moderngl.DEPTH_TEST | (moderngl.CULL_FACE if self.closed else 0)
        ctx.enable(flags)
        start = time.perf_counter()
        self._vaos[gbuffer].render(moderngl.TRIANGLES)
        ctx.finish()
        ms = (time.perf_counter() - start) * 1000.0
        ctx.disable(flags)
        ctx.front_face = "ccw"
        return ms

    def image_ms(self) -> float:
        """Return the time of one draw of the luminance image (8-bit target), finish included."""
        cam = self.camera
        with self.ctx:
            if self._image_fbo is None:  # made once: the targets of every timed draw
                size = (cam.width, cam.height)
                self._image_targets = [
                    self.ctx.renderbuffer(size, 4), self.ctx.depth_renderbuffer(size)
                ]  # fmt: skip
                self._image_fbo = self.ctx.framebuffer(
                    color_attachments=[self._image_targets[0]],
                    depth_attachment=self._image_targets[1],
                )
            return self._render(self._image_fbo, gbuffer=False)

    def gbuffer(self) -> GBuffer:
        """Return the pixel-centre geometry of the mesh in the reference's terms."""
        cam = self.camera
        with self.ctx:
            targets = [self.ctx.texture((cam.width, cam.height), 4, dtype="f4") for _ in range(2)]
            depth = self.ctx.depth_renderbuffer((cam.width, cam.height))
            fbo = self.ctx.framebuffer(color_attachments=targets, depth_attachment=depth)
            ms = self._render(fbo, gbuffer=True)
            out = [
                np.frombuffer(fbo.read(components=4, attachment=k, dtype="f4"), np.float32)
                .reshape(cam.height, cam.width, 4)[::-1]
                .astype(np.float64)
                for k in range(2)
            ]
            fbo.release()
            depth.release()
            for tex in targets:
                tex.release()
        hit = out[0][..., 1] > 0.5
        t = np.where(hit, out[0][..., 0], np.nan)
        normal = np.where(hit[..., None], out[1][..., :3], np.nan)
        normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
        jj, ii = np.mgrid[0 : cam.height, 0 : cam.width]
        geometry = ViewGeometry.of(t, normal, cam.ray_directions(ii, jj))
        bg = self.scene.background_luminance
        return GBuffer(
            width=cam.width, height=cam.height, window=(0, cam.width, 0, cam.height), hit=hit,
            surface=np.where(hit, 0, -1), t=t, normal=normal,
            luminance=np.where(hit, out[0][..., 2], bg), background_luminance=bg, render_ms=ms,
            derive=geometry,
        )  # fmt: skip

    def release(self) -> None:
        """Free the mesh's buffers, programs and targets on its context."""
        with self.ctx:
            if self._image_fbo is not None:
                self._image_fbo.release()
                for target in self._image_targets:
                    target.release()
            for vao in self._vaos.values():
                vao.release()
            for prog in self._programs.values():
                prog.release()
            self._vbo.release()
            self._ibo.release()
