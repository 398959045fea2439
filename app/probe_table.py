"""The probes table (docs/design.md section 5): one row per resolved probe, in full precision."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from typing import TextIO

from quadprobe.config import ResolvedProbe

PROBE_COLUMNS = (
    "probe_id", "scene_id", "pixel_x", "pixel_y", "point_x", "point_y", "point_z",
    "normal_x", "normal_y", "normal_z", "slant_deg", "tilt_deg", "slant_axis_deg",
    "tilt_axis_deg", "surface",
)  # fmt: skip


def write_probes_csv(resolved: Sequence[ResolvedProbe], stream: TextIO) -> None:
    """Write the probes table to a text stream (repr keeps every float64 digit)."""
    w = csv.writer(stream, lineterminator="\n")
    w.writerow(PROBE_COLUMNS)
    for r in resolved:
        p = r.point
        w.writerow([
            r.spec.id, r.spec.scene, repr(p.image_xy[0]), repr(p.image_xy[1]),
            *(repr(float(v)) for v in p.point), *(repr(float(v)) for v in p.normal),
            repr(p.slant_deg), repr(p.tilt_deg), repr(p.slant_axis_deg), repr(p.tilt_axis_deg),
            p.surface,
        ])  # fmt: skip
