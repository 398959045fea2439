"""The CLI's GLSL paths: render --backend glsl, auto precision, and preview."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from quadprobe.preview import REPORT_COLUMNS
from tests.cli_run import run

pytestmark = pytest.mark.gl
ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "experiments" / "demo.yaml"


def test_render_glsl_gbuffer_matches_numpy(tmp_path: Path) -> None:
    a, b = tmp_path / "glsl.npz", tmp_path / "numpy.npz"
    code, out, err = run("render", str(DEMO), "--scene", "egg", "--backend", "glsl", "--precision", "fp64",
                         "--gbuffer", str(a))  # fmt: skip
    assert code == 0, err
    assert "llvmpipe" in out or "OpenGL" in out
    assert run("render", str(DEMO), "--scene", "egg", "--gbuffer", str(b))[0] == 0
    ga, gb = np.load(a), np.load(b)
    assert set(ga.files) == set(gb.files)
    np.testing.assert_array_equal(ga["hit"], gb["hit"])
    np.testing.assert_array_equal(ga["surface"], gb["surface"])
    hit = gb["hit"]
    np.testing.assert_allclose(ga["t"][hit], gb["t"][hit], rtol=1e-9)
    np.testing.assert_allclose(ga["slant_deg"][hit], gb["slant_deg"][hit], atol=1e-6)


def test_render_glsl_auto_reports_its_choice(tmp_path: Path) -> None:
    png = tmp_path / "egg.png"
    code, out, err = run(
        "render", str(DEMO), "--scene", "egg", "--backend", "glsl", "--png", str(png)
    )
    assert code == 0, err
    assert "auto chose fp32" in out
    img = np.asarray(Image.open(png))
    assert img.shape == (1080, 1920) and img.dtype == np.uint8


def test_render_glsl_repeat_json_and_bad_combinations() -> None:
    code, out, err = run(
        "render", str(DEMO), "--scene", "egg", "--backend", "glsl", "--repeat", "3"
    )
    assert code == 0, err
    row = json.loads(out.strip().splitlines()[-1])
    assert row["backend"] == "glsl" and row["precision"] in ("fp32", "fp64") and row["repeat"] == 3
    code, _, err = run("render", str(DEMO), "--scene", "egg", "--precision", "auto")
    assert code == 2 and "--backend glsl" in err
    code, _, err = run("render", str(DEMO), "--scene", "egg", "--context", "egl")
    assert code == 2 and "--context applies" in err


def test_preview_writes_everything_it_names(tmp_path: Path) -> None:
    out_dir = tmp_path / "preview"
    code, out, err = run("preview", str(DEMO), "--out", str(out_dir), "--context", "osmesa")
    assert "wrote 2 scene preview(s)" in out
    assert code == 0, err
    for name in (
        "egg.png",
        "saddle.png",
        "contact_sheet.png",
        "probes.csv",
        "report.md",
        "report.csv",
        "egg_gauges.png",
        "saddle_gauges.png",
    ):
        assert (out_dir / name).is_file(), name
    assert "preview 4/4" in err  # progress: two scenes, and the gauge over each
    with (out_dir / "report.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == REPORT_COLUMNS
    assert {r["scene_id"] for r in rows} == {"egg", "saddle"}
    for r in rows:
        assert float(r["normal_err_max_deg"]) <= 0.01
        assert int(r["hit_mismatch"]) == 0
    report = (out_dir / "report.md").read_text()
    assert "llvmpipe" in report or "OpenGL" in report
    # probes are marked in colour on the scene image
    img = np.asarray(Image.open(out_dir / "egg.png"))
    assert img.ndim == 3 and np.any((img[..., 0] > 200) & (img[..., 1] < 80))
