"""The probes table (docs/design.md section 5): one row per resolved probe, in full precision."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from typing import TextIO

from quadprobe.config import Experiment, ResolvedProbe
from quadprobe.stimuli.stereo import disparity

PROBE_COLUMNS = (
    "probe_id", "scene_id", "pixel_x", "pixel_y", "point_x", "point_y", "point_z",
    "normal_x", "normal_y", "normal_z", "slant_deg", "tilt_deg", "slant_axis_deg",
    "tilt_axis_deg", "surface",
)  # fmt: skip


#: Added for a stereo display: each eye's image of the probe point on its screen, and the
#: disparities (`quadprobe.stimuli.stereo`: right minus left; positive = uncrossed, behind
#: the screen).
STEREO_COLUMNS = (
    "left_x_px", "left_y_px", "right_x_px", "right_y_px", "disparity_x_px", "disparity_y_px",
    "disparity_x_arcmin", "disparity_y_arcmin",
)  # fmt: skip


def write_probes_csv(
    resolved: Sequence[ResolvedProbe], stream: TextIO, exp: Experiment | None = None
) -> None:
    """Write the probes table to a text stream (repr keeps every float64 digit).

    With a stereo experiment the rows gain `STEREO_COLUMNS`; pixel_x and pixel_y are then
    the cyclopean view's (docs/design.md, "Binocular stereo").
    """
    stereo = exp.display.stereo if exp is not None else None
    w = csv.writer(stream, lineterminator="\n")
    w.writerow(PROBE_COLUMNS + (STEREO_COLUMNS if stereo is not None else ()))
    for r in resolved:
        p = r.point
        row: list[object] = [
            r.spec.id, r.spec.scene, repr(p.image_xy[0]), repr(p.image_xy[1]),
            *(repr(float(v)) for v in p.point), *(repr(float(v)) for v in p.normal),
            repr(p.slant_deg), repr(p.tilt_deg), repr(p.slant_axis_deg), repr(p.tilt_axis_deg),
            p.surface,
        ]  # fmt: skip
        if stereo is not None and exp is not None:
            d = disparity(p.point, exp.view_camera, stereo.half_px)
            row += [repr(v) for v in (*d.left_xy, *d.right_xy, d.x_px, d.y_px,
                                      d.x_arcmin, d.y_arcmin)]  # fmt: skip
        w.writerow(row)
