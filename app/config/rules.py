"""The schema's checks that one field's bounds cannot say, in plain Python: each is called by
the validator of the same name (less its leading ``_``) in `quadprobe.config.models`. A check reads
its model's attributes and ``model_fields_set`` and raises ValueError; a ``before`` rule takes a
field's raw value and returns the value to validate.
"""

from __future__ import annotations

import math
from typing import Any

#: A motion axis given as a direction is normalised; shorter than this, its square underflows.
MIN_AXIS_LENGTH = 1e-9


def quad_buffer_is_frame_sequential(st: Any) -> None:
    """display.stereo: quad_buffer only with mode frame_sequential."""
    if "quad_buffer" in st.model_fields_set and st.mode != "frame_sequential":
        raise ValueError(f"quad_buffer applies to mode frame_sequential, not {st.mode}")


def output_settings(out: Any) -> None:
    """display.output: each setting only with the mode it belongs to; the VideoSwitcher's
    ratio given."""
    if "columns" in out.model_fields_set and out.mode not in ("color++", "c48"):
        raise ValueError(f"columns applies to color++ and c48, not {out.mode}")
    if out.mode == "videoswitcher" and out.blue_to_red is None:
        raise ValueError(
            "videoswitcher needs blue_to_red: the box's blue-to-red ratio, measured for it "
            "(see its manual; about 128)"
        )
    if out.blue_to_red is not None and out.mode != "videoswitcher":
        raise ValueError(f"blue_to_red applies to videoswitcher, not {out.mode}")


def output_fits_the_display(d: Any) -> None:
    """display: an output beyond 8 bits has its own precision (no dither) and draws grey (no
    anaglyph; color++/c48 pair the columns an interleaved_columns display gives the eyes)."""
    mode = d.output.mode if d.output is not None else "rgb8"
    if mode == "rgb8":
        return
    if d.dither:
        raise ValueError(
            f"dither rounds to 8 bits; output {mode} rounds at its own depth: remove dither"
        )
    stereo = d.stereo.mode if d.stereo is not None else None
    if stereo == "anaglyph":
        raise ValueError(f"an anaglyph's channels carry the eyes: it is drawn at rgb8, not {mode}")
    if stereo == "interleaved_columns" and mode in ("color++", "c48"):
        raise ValueError(f"{mode} pairs the columns that interleaved_columns gives the eyes")


def point_or_distant(light: Any) -> None:
    """A point light has no direction; a falloff needs a point light."""
    if light.position_px is not None:
        given = sorted({"slant_deg", "tilt_deg"} & light.model_fields_set)
        if given:
            raise ValueError(
                f"a point light (position_px) has no direction: remove {', '.join(given)}"
            )
    elif light.falloff_reference_px is not None:
        raise ValueError("falloff_reference_px is for a point light: give position_px too")


def random_dots_fit_their_cells(tex: Any) -> None:
    """The options of random dots only on random dots; a dot smaller than half its cell."""
    if tex.lifetime_s is not None and tex.resample == "frame":
        raise ValueError(
            "lifetime_s and resample: frame: a pattern drawn anew every frame has no "
            "lifetime; give one of them"
        )
    if tex.kind != "random_dots":
        for key in ("seed", "resample", "lifetime_s"):
            if key in tex.model_fields_set:
                raise ValueError(f"{key} applies to random_dots, not to a {tex.kind} texture")
        return
    radius = tex.dot_radius_px if tex.dot_radius_px is not None else tex.size_px / 4
    if radius > tex.size_px / 2:
        raise ValueError(
            f"random_dots: dot_radius_px {radius:g} is more than half of size_px "
            f"{tex.size_px:g}, the cell that holds each dot"
        )


def moves(motion: Any) -> None:
    """A sine or triangle motion has an amplitude; an axis has a direction."""
    if motion.waveform != "constant" and motion.amplitude_deg == 0.0:
        raise ValueError(f"a {motion.waveform} motion needs amplitude_deg above 0")
    if not isinstance(motion.axis, str) and math.hypot(*motion.axis) < MIN_AXIS_LENGTH:
        shown = ", ".join(f"{c:g}" for c in motion.axis)
        raise ValueError(
            f"axis [{shown}] has no direction: its length is below {MIN_AXIS_LENGTH:g} "
            "(a direction's scale does not matter: write it with components near 1)"
        )


def contour_match_entries(value: Any) -> Any:
    """scenes[].surfaces (before): accept a relative written `{contour_match: {of, depth_scale,
    shear_deg}, material, texture}` as well as `{type: contour_match, of, ...}`."""
    if not isinstance(value, list):
        return value
    out = []
    for entry in value:
        if isinstance(entry, dict) and "contour_match" in entry and "type" not in entry:
            inner = entry["contour_match"]
            if isinstance(inner, dict):
                rest = {k: v for k, v in entry.items() if k != "contour_match"}
                entry = {"type": "contour_match", **inner, **rest}
        out.append(entry)
    return out


def one_motion_per_surface(scene: Any) -> None:
    """A scene's motion moves all its surfaces: none with its own, none general."""
    if scene.motion is not None:
        own = [i for i, s in enumerate(scene.surfaces) if getattr(s, "motion", None)]
        if own:
            raise ValueError(
                f"scene {scene.id}: surfaces {own} have their own motion and the scene has "
                "one too; give it either to the scene or to its surfaces"
            )
        if any(s.type in ("general", "contour_match") for s in scene.surfaces):
            raise ValueError(
                f"scene {scene.id}: a general quadric (or a contour match) cannot move"
            )


def probe_kind(value: Any) -> str | None:
    """Which kind of probe an entry is: the key it has (pixel, normal, grid, like), or for a
    validated probe the field it has; None when it has none."""
    if isinstance(value, dict):
        for kind in ("pixel", "normal", "grid", "like"):
            if kind in value:
                return kind
        return None
    for kind in ("grid", "like", "pixel"):
        if hasattr(value, kind):
            return kind
    return "normal"


def version_is_a_number(value: Any) -> Any:
    """schema_version (before): the number 1, never a boolean (True == 1 in Python)."""
    if isinstance(value, bool):
        raise ValueError("schema_version is the number 1, not a boolean")
    return value


def age_needs_a_record(cal: Any) -> None:
    """A calibration's max_age_days is the age of its record: give the record too."""
    if cal.max_age_days is not None and cal.record is None:
        raise ValueError("max_age_days is the age of the calibration's record: give record too")
