"""`quadprobe demo`: the README's first command, end to end, headless (issue 6)."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

from tests.cli_run import run

pytestmark = [pytest.mark.gl, pytest.mark.slow]


def test_demo_writes_the_files_it_names(tmp_path: Path) -> None:
    out_dir = tmp_path / "demo"
    code, out, err = run("demo", "--out", str(out_dir))
    assert code == 0, err
    named = re.findall(r"(/\S+\.(?:md|csv))", out)
    assert len(named) >= 3, out
    for path in named:
        assert Path(path).is_file(), path
    analysis = out_dir / "analysis"
    for name in ("report.md", "summary.csv", "reconstruction.csv", "slant.png",
                 "tilt_error_polar.png", "needles_egg.png", "needles_saddle.png",
                 "reconstruction_SIM01_egg.png", "reconstruction_SIM01_saddle.png"):  # fmt: skip
        assert (analysis / name).stat().st_size > 0, name
    assert (out_dir / "preview" / "report.md").is_file()
    recon = pd.read_csv(analysis / "reconstruction.csv")
    # the demo's observer flattens slant (gain 0.8) and is noisy (8 deg): both show
    assert set(recon["scene_id"]) == {"egg", "saddle"}
    assert (recon["slope"] < 1.0).all() and (recon["affine_r2"] > 0.8).all()
    # a second run starts a fresh session instead of refusing to overwrite the first
    code, _, err = run("demo", "--out", str(out_dir))
    assert code == 0, err


def test_demo_without_its_experiment_is_a_clear_error(tmp_path: Path) -> None:
    code, _, err = run("demo", "--experiment", str(tmp_path / "none.yaml"), "--out", str(tmp_path))
    assert code == 2 and "--experiment" in err and "no such file" in err
