"""A simulated session killed and resumed equals the uninterrupted one in every column but the
times: each trial's randomness comes from the seed and the trial index, for every task (a
slant_2afc session resumed from trial 13 used to differ from there on)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from tests.cli_run import run

ROOT = Path(__file__).resolve().parent.parent
#: the columns that record when, not what
TIMES = {"rt_s", "stimulus_onset_s", "response_s", "timestamp_utc", "frames_dropped"}

CASES = {
    "gauge": ("grid.yaml", ["--noise-deg", "6", "--slant-gain", "0.8"], 40),
    "slant_2afc": ("slant.yaml", ["--slant-jnd-deg", "3", "--lapse", "0.05"], 13),
    "shape_index": ("shapes.yaml", ["--shape-noise", "0.3"], 9),
    "depth_pairs": ("depth_pairs.yaml", ["--depth-noise-px", "20"], 11),
}


def _simulate(exp: Path, out: Path, noise: list[str], *extra: str) -> Path:
    code, _, err = run("simulate", str(exp), "--participant", "R1", "--out-dir", str(out),
                       "--no-draw", *noise, *extra)  # fmt: skip
    assert code == 0, err
    (csv_path,) = out.glob("sub-R1_*.csv")
    return csv_path


def _experiment(tmp_path: Path, name: str) -> Path:
    """The bundled experiment; slant.yaml with a domain of 5 differences (-6 to 6 by 3, so 10
    scenes for each start's stimulus QA to draw, not 34) and procedures of 12 trials:
    2 standards x (2 x 12 + 4) + 4 practice = 60 trials."""
    path = ROOT / "experiments" / name
    if name != "slant.yaml":
        return path
    text = path.read_text()
    edits = (("min_deg: -12, max_deg: 12, step_deg: 1.5", "min_deg: -6, max_deg: 6, step_deg: 3"),
             ("trials_per_procedure: 40", "trials_per_procedure: 12"))  # fmt: skip
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    short = tmp_path / name
    short.write_text(text)
    return short


@pytest.mark.parametrize("task", list(CASES))
def test_a_resumed_simulation_equals_an_uninterrupted_one(tmp_path: Path, task: str) -> None:
    name, noise, cut = CASES[task]
    exp = _experiment(tmp_path, name)
    whole = _simulate(exp, tmp_path / "whole", noise)
    broken = _simulate(exp, tmp_path / "broken", noise)
    lines = broken.read_bytes().split(b"\n")
    broken.write_bytes(b"\n".join(lines[: cut + 1]) + b"\n")  # killed after `cut` trials
    _simulate(exp, tmp_path / "broken", noise, "--resume")
    a, b = pd.read_csv(whole), pd.read_csv(broken)
    kept = [c for c in a.columns if c not in TIMES]
    assert len(a) == len(b) > cut
    pd.testing.assert_frame_equal(a[kept], b[kept])
    # and the noise is there: the observer is not exact
    if task == "gauge":
        assert (a["angular_error_deg"] > 1.0).mean() > 0.5
