"""The probes table (docs/design.md section 5): one row per resolved probe, in full precision."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from typing import TextIO

from quadprobe.config import Experiment, ResolvedProbe
from quadprobe.session.records import SHADOW_COLUMNS, STEREO_COLUMNS, stereo_values
from quadprobe.stimuli.curvature import shape_at

PROBE_COLUMNS = (
    "probe_id", "scene_id", "pixel_x", "pixel_y", "point_x", "point_y", "point_z",
    "normal_x", "normal_y", "normal_z", "slant_deg", "tilt_deg", "slant_axis_deg",
    "tilt_axis_deg", "surface",
)  # fmt: skip
#: The shape at the probe (`quadprobe.stimuli.curvature`): every probes table ends with them.
SHAPE_COLUMNS = ("k1_per_px", "k2_per_px", "shape_index", "curvedness_per_px", "shape_category")

__all__ = ["PROBE_COLUMNS", "SHAPE_COLUMNS", "STEREO_COLUMNS", "stereo_values", "write_probes_csv"]


def write_probes_csv(
    resolved: Sequence[ResolvedProbe], stream: TextIO, exp: Experiment | None = None
) -> None:
    """Write the probes table to a text stream (repr keeps every float64 digit).

    With a stereo experiment the rows gain `STEREO_COLUMNS`; pixel_x and pixel_y are then
    the cyclopean view's (docs/design.md, "Binocular stereo"). With a scene that casts
    shadows they gain `SHADOW_COLUMNS` (whether the point is in cast shadow, and its normal's
    angle from the light).
    """
    stereo = exp.display.stereo if exp is not None else None
    shadows = exp is not None and any(s.light.cast_shadows for s in exp.scenes.values())
    w = csv.writer(stream, lineterminator="\n")
    w.writerow(PROBE_COLUMNS + (STEREO_COLUMNS if stereo is not None else ())
               + (SHADOW_COLUMNS if shadows else ()) + SHAPE_COLUMNS)  # fmt: skip
    for r in resolved:
        p = r.point
        row: list[object] = [
            r.spec.id, r.spec.scene, repr(p.image_xy[0]), repr(p.image_xy[1]),
            *(repr(float(v)) for v in p.point), *(repr(float(v)) for v in p.normal),
            repr(p.slant_deg), repr(p.tilt_deg), repr(p.slant_axis_deg), repr(p.tilt_axis_deg),
            p.surface,
        ]  # fmt: skip
        if stereo is not None and exp is not None:
            row += [repr(v) for v in stereo_values(exp, p.point).values()]
        if shadows:
            row += [p.in_shadow, repr(p.light_angle_deg)]
        row += _shape(exp, r)
        w.writerow(row)


def _shape(exp: Experiment | None, r: ResolvedProbe) -> list[object]:
    """Return the shape columns of a probe (empty cells without the experiment's scenes)."""
    if exp is None:
        return [""] * len(SHAPE_COLUMNS)
    at = shape_at(exp.scenes[r.spec.scene].surfaces[r.point.surface].quadric, r.point.point,
                  r.point.normal)  # fmt: skip
    return [repr(at.k1_per_px), repr(at.k2_per_px), repr(at.shape_index),
            repr(at.curvedness_per_px), at.category]  # fmt: skip
