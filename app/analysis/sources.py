"""The experiment behind a session CSV (from its sidecar), for geometry, masks and images."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadprobe.config import ConfigError, Experiment, build_experiment, build_experiment_text
from quadprobe.stimuli.gbuffer import GBuffer

FloatArray = NDArray[np.float64]


def experiment_of(csv_path: Path, sha: str) -> tuple[Experiment | None, str]:
    """Return the experiment a session CSV was recorded with, from its JSON sidecar.

    The sidecar names the configuration file and holds its text; the file is used when its
    hash still matches, else the text (relative calibration paths resolved from the file's
    folder). Returns (None, why) when neither works.
    """
    side = csv_path.with_suffix(".json")
    if not side.is_file():
        return None, f"{csv_path}: no sidecar {side.name}"
    try:
        info = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        return None, f"{side}: unreadable sidecar: {exc}"
    cfg = Path(str(info.get("config_file", "")))
    try:
        if cfg.is_file() and hashlib.sha256(cfg.read_bytes()).hexdigest() == sha:
            return build_experiment(cfg, resolve=False)[0], ""
        text = info.get("config")
        if isinstance(text, str) and hashlib.sha256(text.encode("utf-8")).hexdigest() == sha:
            folder = cfg.parent if cfg.parent.is_dir() else side.parent
            exp, _ = build_experiment_text(text, source=side, base_dir=folder, resolve=False)
            return exp, ""
    except ConfigError as exc:
        return None, f"{side}: its configuration no longer builds: {'; '.join(exc.problems)}"
    except OSError as exc:
        return None, f"{side}: {exc}"
    return None, f"{side}: neither {cfg} nor the stored configuration matches sha256 {sha[:12]}"


def surface_mask_test(g: GBuffer) -> Any:
    """Return keep(image points) -> whether each shows a surface in a scene's G-buffer."""
    hit = g.full("hit")
    h, w = hit.shape

    def keep(pts: FloatArray) -> NDArray[np.bool_]:
        i = np.clip(np.floor(pts[:, 0]).astype(int), 0, w - 1)
        j = np.clip(np.floor(pts[:, 1]).astype(int), 0, h - 1)
        out: NDArray[np.bool_] = hit[j, i]
        return out

    return keep
