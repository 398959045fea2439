"""What the trials of a session depend on, and how two versions of an experiment differ in it.

A resumed session must run the trials it started with. The fingerprint of an experiment is its
validated model, defaults filled in, as flat key paths (``seed``, ``design.repetitions``,
``scene egg: surfaces[0].semi_axes_px``, ``probe A: normal.slant_deg``) plus the contents of
any file it reads (a calibration table). It leaves out what cannot change a trial or its truth
columns: comments, formatting, key order, quoting, and ``output.dir``. So a file whose comments
or layout changed may resume; any other change is refused and listed.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

#: Keys of the experiment that do not change what a trial shows or records.
_NOT_TRIAL_INPUTS = ("output",)
_MISSING = object()
#: The marks' settings at their defaults, left out of the fingerprint (as before they existed).
_MARK_DEFAULTS: dict[str, dict[str, float]] = {
    "gauge": {"luminance": 1.0, "line_width_px": 1.5, "stick_length": 1.0, "outline_px": 1.0,
              "outline_luminance": 0.0},
    "probe": {"outline_px": 1.0, "outline_luminance": 0.0},
}  # fmt: skip


def _flatten(value: Any, path: str, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(v, f"{path}.{k}" if path else str(k), out)
    elif isinstance(value, list) and any(isinstance(v, dict) for v in value):
        for i, v in enumerate(value):
            _flatten(v, f"{path}[{i}]", out)
    else:
        out[path] = value


def trial_fingerprint(model: Any, base_dir: Path) -> dict[str, Any]:
    """Return the experiment's trial inputs as {key path: JSON value}.

    Scenes and probes are keyed by id (their order in the file does not matter, except the
    probes' order, which the schedule follows: it is one entry of its own). A calibration
    table's path is taken from `base_dir`, the experiment file's folder.
    """
    data = model.model_dump(mode="json")
    for key in _NOT_TRIAL_INPUTS:
        data.pop(key, None)
    if data.get("display", {}).get("output", 0) is None:  # as before outputs beyond 8 bits
        del data["display"]["output"]
    if data.get("display", {}).get("stereo", 0) is None:  # monocular: as before stereo existed
        del data["display"]["stereo"]
    elif (data.get("display", {}).get("stereo") or {}).get("quad_buffer") == "auto":
        del data["display"]["stereo"]["quad_buffer"]  # as before the option existed
    for mark, defaults in _MARK_DEFAULTS.items():  # as before the marks could be set
        held = (data.get("trial") or {}).get(mark) or {}
        for key, mark_default in defaults.items():
            if held.get(key, _MISSING) == mark_default:
                del held[key]
    for cal in calibration_sections(data.get("display") or {}):
        for key in ("record", "max_age_days"):  # as before calibration records existed; the
            if cal.get(key, 0) is None:  # record names a table, whose sha256 is an input
                del cal[key]
    design = data.get("design") or {}
    if design.get("task") == "gauge":  # as before tasks existed
        del design["task"]
    for key in [k for k, v in design.items() if v is None]:  # a task's section not given:
        del design[key]  # as before the tasks' sections existed (none of design's own is None)
    out: dict[str, Any] = {}
    scenes = data.pop("scenes")
    probes = data.pop("probes")
    _flatten(data, "", out)
    for scene in scenes:
        if scene.get("motion", 0) is None:  # as before motion existed
            del scene["motion"]
        if scene.get("projection") == "perspective":  # as before the option existed
            del scene["projection"]
        light = scene.get("light") or {}
        unset: tuple[tuple[str, object], ...] = (
            ("cast_shadows", False),
            ("position_px", None),
            ("falloff_reference_px", None),
        )
        for key, default in unset:
            if key in light and light[key] == default:  # as before shadows and point lights
                del light[key]
        for surface in scene.get("surfaces", []):
            if surface.get("motion", 0) is None:
                del surface["motion"]
            texture = surface.get("texture") or {}
            if texture.get("kind") != "random_dots":  # as before random dots existed
                texture.pop("seed", None)
            if texture.get("resample") == "never":  # as before resampling existed
                texture.pop("resample", None)
            if texture.get("lifetime_s", 0) is None:  # as before lifetimes existed
                texture.pop("lifetime_s", None)
        sid = scene.pop("id")
        flat: dict[str, Any] = {}
        _flatten(scene, "", flat)
        out.update({f"scene {sid}: {k}": v for k, v in flat.items()})
    for probe in probes:
        pid = probe.pop("id")
        flat = {}
        _flatten(probe, "", flat)
        out.update({f"probe {pid}: {k}": v for k, v in flat.items()})
    out["probe order"] = [p["id"] for p in model.model_dump(mode="json")["probes"]]
    display = data.get("display", {})
    tables = {"display.calibration": display.get("calibration", {})}
    anaglyph = (display.get("stereo") or {}).get("anaglyph") or {}
    for channel, cal in (anaglyph.get("calibration") or {}).items():
        tables[f"display.stereo.anaglyph.calibration.{channel}"] = cal or {}
    for key, cal in tables.items():
        if cal.get("eotf") == "lut":
            table = (base_dir / str(cal["lut_csv"])).resolve()
            try:
                digest = hashlib.sha256(table.read_bytes()).hexdigest()
            except OSError:
                digest = "unreadable"
            out[f"{key} table sha256"] = digest
    return out


def _short(value: Any) -> str:
    text = "(absent)" if value is _MISSING else json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def fingerprint_changes(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Return one line per key path whose value differs (`seed 1 -> 2`), in a stable order."""
    lines = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key, _MISSING), new.get(key, _MISSING)
        if a != b:
            lines.append(f"{key}: {_short(a)} -> {_short(b)}")
    return lines


def calibration_sections(display: dict[str, Any]) -> list[dict[str, Any]]:
    """The display's calibration sections (a dump of the display section): its own and each
    anaglyph channel's."""
    out = [display.get("calibration") or {}]
    anaglyph = (display.get("stereo") or {}).get("anaglyph") or {}
    out += [c for c in (anaglyph.get("calibration") or {}).values() if isinstance(c, dict)]
    return [c for c in out if isinstance(c, dict)]
