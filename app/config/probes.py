"""The experiment's probes: specs from the file (grids expanded into pixel probes), and each
resolved to its surface point, with the checks of a resolved point (`quadprobe.config.build`
calls these).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quadprobe.config.domain import Experiment, ProbeSpec, ResolvedProbe, StereoSpec
from quadprobe.config.limits import MAX_PROBES
from quadprobe.config.models import (
    ExperimentModel,
    GridProbeModel,
    LikeProbeModel,
    PixelProbeModel,
)
from quadprobe.stimuli.cache import RENDERS
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.orientation import normal_from_slant_tilt_axis
from quadprobe.stimuli.prepare import screen_bounds
from quadprobe.stimuli.probes import (
    ProbeError,
    ProbePoint,
    grid_pixels,
    resolve_image_point,
    resolve_normal,
    resolve_pixel,
)
from quadprobe.stimuli.scene import Scene
from quadprobe.stimuli.stereo import unseen_by_an_eye
from quadprobe.stimuli.tracer import SceneTracer, union_bounds


def probe_specs(
    model: ExperimentModel, scenes: dict[str, Scene], view: Camera | None,
    stereo: StereoSpec | None, add: Any,
) -> list[ProbeSpec]:  # fmt: skip
    """Return the probe specs, grids expanded into pixel probes."""
    d = model.display
    specs: list[ProbeSpec] = []
    seen: set[str] = set()
    for pi, pm in enumerate(model.probes):
        if pm.id in seen:
            add(("probes", pi, "id"), f"duplicate probe id {pm.id!r}")
        seen.add(pm.id)
        if pm.scene not in scenes:
            known = ", ".join(repr(s) for s in scenes) or "none"
            add(("probes", pi, "scene"), f"no scene {pm.scene!r} (scenes: {known})")
            continue
        if isinstance(pm, PixelProbeModel):
            w, h = (view.width, view.height) if view is not None else d.resolution_px
            if not (pm.pixel[0] < w and pm.pixel[1] < h):
                where = "screen" if stereo is None else "screen of each eye"
                add(
                    ("probes", pi, "pixel"),
                    f"pixel {list(pm.pixel)} is outside the {w} x {h} {where}",
                )
                continue
            specs.append(ProbeSpec(pm.id, pm.scene, pixel=(pm.pixel[0], pm.pixel[1]),
                                   allow_shadow=pm.allow_shadow))  # fmt: skip
        elif isinstance(pm, LikeProbeModel):
            other = next((p for p in model.probes if p.id == pm.like), None)
            if other is None or isinstance(other, (GridProbeModel, LikeProbeModel)):
                why = ("no such probe" if other is None
                       else "a grid or like probe: name a pixel or normal probe")  # fmt: skip
                add(("probes", pi, "like"), f"probe {pm.like!r}: {why}")
                continue
            if other.scene == pm.scene:
                add(("probes", pi, "like"), f"probe {pm.like!r} is in the same scene, "
                                            f"{pm.scene!r}: it is its own point")  # fmt: skip
                continue
            specs.append(ProbeSpec(pm.id, pm.scene, like=pm.like, allow_shadow=pm.allow_shadow))
        elif isinstance(pm, GridProbeModel):
            grid_specs, grid_problems = _expand_grid(pm, scenes[pm.scene], view)
            for msg in grid_problems:
                add(("probes", pi), msg)
            for spec in grid_specs:
                if spec.id in seen:
                    add(
                        ("probes", pi, "id"),
                        f"grid point id {spec.id!r} is also another probe's id",
                    )
                seen.add(spec.id)
            specs.extend(grid_specs)
        else:
            n_surf = len(next(s for s in model.scenes if s.id == pm.scene).surfaces)
            if pm.surface >= n_surf:
                add(
                    ("probes", pi, "surface"),
                    f"scene {pm.scene!r} has {n_surf} surface(s); "
                    f"index {pm.surface} is out of range",
                )
                continue
            specs.append(
                ProbeSpec(
                    pm.id,
                    pm.scene,
                    slant_axis_deg=pm.normal.slant_deg,
                    tilt_axis_deg=pm.normal.tilt_deg,
                    surface=pm.surface,
                    near_px=pm.near_px,
                    allow_shadow=pm.allow_shadow,
                )
            )
    return specs


def resolved_probes(
    model: ExperimentModel, exp: Experiment, task: Any, stereo: StereoSpec | None, add: Any
) -> list[ResolvedProbe]:
    """Return every probe resolved to its point; report those without one, in cast shadow
    (unless allowed), refused by the task, or unseen by an eye."""
    resolved: list[ResolvedProbe] = []
    index = {p.id: i for i, p in enumerate(model.probes)}
    for spec, point in resolve_probes(exp):
        if isinstance(point, ProbeError):
            add(("probes", index[spec.grid or spec.id]), f"probe {spec.id!r}: {point}")
            continue
        if point.in_shadow and not spec.allow_shadow:
            add(("probes", index[spec.grid or spec.id]),
                f"probe {spec.id!r}: its point is in cast shadow (lit by the ambient term "
                f"only; {point.light_angle_deg:.1f} deg from the light): move it, or give "
                "allow_shadow: true")  # fmt: skip
            continue
        refused = task.check_point(exp, spec, point)
        if refused is not None:
            add(("probes", index[spec.grid or spec.id]), f"probe {spec.id!r}: {refused}")
            continue
        resolved.append(ResolvedProbe(spec, point))
    if stereo is not None:
        for r in resolved:
            scene, pt = exp.scenes[r.spec.scene], r.point
            for why in unseen_by_an_eye(scene, exp.view_camera, stereo.half_px, pt.point,
                                        pt.normal):  # fmt: skip
                add(("probes", index[r.spec.grid or r.spec.id]), f"probe {r.spec.id!r}: {why}")
    return resolved


def _grid_points_at_most(pm: GridProbeModel, scene: Scene, camera: Camera) -> int:
    """Return an upper bound of a grid's points: its lattice over the area the scene covers."""
    i_lo, i_hi, j_lo, j_hi = union_bounds(
        [screen_bounds(s.quadric, camera) for s in scene.surfaces]
    )
    step_y = pm.grid.spacing_px * (math.sqrt(3.0) / 2.0 if pm.grid.pattern == "hex" else 1.0)
    columns = math.floor(max(0, i_hi - i_lo) / pm.grid.spacing_px) + 2
    rows = math.floor(max(0, j_hi - j_lo) / step_y) + 2
    return columns * rows


def _expand_grid(
    pm: GridProbeModel, scene: Scene, camera: Camera | None
) -> tuple[list[ProbeSpec], list[str]]:
    """Return the pixel probes of a grid probe (`<id>_<k>`, row-major), or the problems."""
    if camera is None:  # the display is already reported as wrong
        return [], []
    camera = scene.camera_of(camera)
    n_surf = len(scene.surfaces)
    if pm.surface is not None and pm.surface >= n_surf:
        return [], [
            f"scene {pm.scene!r} has {n_surf} surface(s); index {pm.surface} is out of range"
        ]
    most = _grid_points_at_most(pm, scene, camera)
    if most > MAX_PROBES:
        return [], [
            f"probe {pm.id!r}: the grid has up to {most} points over the area its scene covers; "
            f"an experiment has at most {MAX_PROBES} probes: use a larger grid.spacing_px"
        ]
    g = RENDERS.reference(scene, camera)  # shared with the stimulus QA and the previews
    try:
        pixels = grid_pixels(
            g, camera, spacing_px=pm.grid.spacing_px, margin_px=pm.grid.margin_px,
            pattern=pm.grid.pattern, surface=pm.surface, lit_only=not pm.allow_shadow,
        )  # fmt: skip
    except ProbeError as exc:
        return [], [f"probe {pm.id!r}: {exc}"]
    # the lattice already left out shadowed points unless the grid allows them
    specs = [ProbeSpec(f"{pm.id}_{k}", pm.scene, pixel=p, grid=pm.id, allow_shadow=True)
             for k, p in enumerate(pixels)]  # fmt: skip
    return specs, []


def resolve_probes(exp: Experiment) -> list[tuple[ProbeSpec, ProbePoint | ProbeError]]:
    """Return each probe of an experiment (in order) with its point, or why it has none; a
    `like` probe takes the image position of the probe it names."""
    tracers: dict[str, SceneTracer] = {}
    found: dict[str, ProbePoint | ProbeError] = {}
    for spec in sorted(exp.probes, key=lambda s: s.like is not None):  # `like` ones last
        tracer = tracers.setdefault(spec.scene, exp.tracer(spec.scene))
        try:
            if spec.like is not None:
                other = found.get(spec.like)
                if not isinstance(other, ProbePoint):
                    raise ProbeError(
                        f"probe {spec.like!r}, whose line of sight it takes, has no point"
                    )
                found[spec.id] = resolve_image_point(tracer, other.image_xy)
            else:
                found[spec.id] = resolve_probe(tracer, spec)
        except ProbeError as exc:
            found[spec.id] = exc
    return [(spec, found[spec.id]) for spec in exp.probes]


def resolve_probe(tracer: SceneTracer, spec: ProbeSpec) -> ProbePoint:
    """Return the point of one probe in its scene (raises ProbeError)."""
    if spec.pixel is not None:
        return resolve_pixel(tracer, *spec.pixel)
    assert spec.slant_axis_deg is not None and spec.tilt_axis_deg is not None
    n = normal_from_slant_tilt_axis(spec.slant_axis_deg, spec.tilt_axis_deg)
    return resolve_normal(tracer, spec.surface, np.asarray(n), spec.near_px)
