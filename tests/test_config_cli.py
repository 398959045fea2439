"""The experiment file, its schema, and the CLI's contracts (exit codes, messages, outputs)."""

from __future__ import annotations

import csv
import json
import textwrap
from pathlib import Path

import jsonschema
import numpy as np
import pytest
import yaml
from PIL import Image

from quadprobe.config import build_experiment
from quadprobe.probe_table import PROBE_COLUMNS, SHAPE_COLUMNS
from quadprobe.schemas import SCHEMA_DIR, experiment_schema, render
from tests.cli_run import edited_demo, run

ROOT = Path(__file__).resolve().parent.parent
EXPERIMENTS = sorted((ROOT / "experiments").glob("*.yaml"))
DEMO = ROOT / "experiments" / "demo.yaml"


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: p.name)
def test_every_bundled_experiment_validates(path: Path) -> None:
    code, out, err = run("validate", str(path))
    assert code == 0, err
    assert "valid" in out
    data = yaml.safe_load(path.read_text())
    jsonschema.validate(data, experiment_schema())


def test_bundled_experiments_exist() -> None:
    assert {p.name for p in EXPERIMENTS} >= {"demo.yaml", "figure2.yaml", "stiff.yaml"}


def test_schema_file_is_current() -> None:
    stored = (SCHEMA_DIR / "experiment.schema.json").read_text()
    assert stored == render(experiment_schema()), (
        "data_schema is stale: run `python -m quadprobe.schemas`"
    )


def test_general_surface_reports_its_class(tmp_path: Path) -> None:
    scene = textwrap.indent(
        textwrap.dedent("""\
        - id: quadric
          surfaces:
            - type: general
              coefficients: {a11: 1.5625e-4, a22: 2.7778e-4, a33: 4.0e-4, a12: 0, a13: 0, a23: 0,
                             a14: 0, a24: 0, a34: -1.2, a44: 3599.0}
        """),
        "  ",
    )
    p = edited_demo(tmp_path, "  - id: saddle\n", scene + "  - id: saddle\n")
    code, out, err = run("validate", str(p))
    assert code == 0, err
    assert "scene quadric: general (classified as ellipsoid, semi-axes" in out


BROKEN = [
    # (replace this, with this, message must contain)
    ("semi_axes_px: [240, 180, 150]", "semi_axes_px: [240, -180, 150]",
     "bad.yaml:21: scenes[0].surfaces[0].semi_axes_px[1]: Input should be greater than or equal to 0.001"),
    ("semi_axes_px: [240, 180, 150]", "semi_axes_px: [240, big, 150]", "scenes[0].surfaces[0].semi_axes_px[1]"),
    ("        texture: {kind: none}", "        texture: {kind: none}\n        colour: red", "scenes[0].surfaces[0].colour: unknown key"),
    ("  - {id: centre, scene: egg, pixel: [960, 540]}", "  - {id: centre, scene: eggs, pixel: [960, 540]}",
     "probes[0].scene: no scene 'eggs'"),
    ("  - {id: centre, scene: egg, pixel: [960, 540]}", "  - {id: centre, scene: egg, pixel: [10, 10]}",
     "probes[0]: probe 'centre': pixel [10, 10] shows the background"),
    ("  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}",
     "  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}, surface: 3}", "probes[2].surface: scene 'egg' has 1 surface"),
    ("  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}", "  - {id: A, scene: egg}",
     "probes[2]: a probe needs pixel: [i, j], normal"),
    ("  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}", "  - {id: A, scene: egg, grid: {spacing_px: 0}}",
     "probes[2].grid.spacing_px: Input should be greater than or equal to 1"),
    ("  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}",
     "  - {id: A, scene: egg, grid: {spacing_px: 40, pattern: triangle}}", "probes[2].grid.pattern: Input should be 'square' or 'hex'"),
    ("  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}",
     "  - {id: A, scene: egg, grid: {spacing_px: 40, margin_px: 1000}}", "probes[2]: probe 'A': no grid point"),
    ("  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}",
     "  - {id: A, scene: egg, grid: {spacing_px: 40}, surface: 2}", "probes[2]: scene 'egg' has 1 surface(s)"),
    ("  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}\n  - {id: B,",
     "  - {id: A, scene: egg, grid: {spacing_px: 100}}\n  - {id: A_0,", "probes[3].id: duplicate probe id 'A_0'"),
    ("  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}",
     "  - {id: A, scene: egg, normal: {slant_deg: 95, tilt_deg: 90}}", "probes[2].normal.slant_deg"),
    ("      - type: ellipsoid", "      - type: ellipse", "scenes[0].surfaces[0]: unknown type 'ellipse'"),
    ("    surfaces:\n      - type: ellipsoid", "    surfaces: []\n    unused:\n      - type: ellipsoid",
     "scenes[0].surfaces: List should have at least 1 item"),
    ("  size_cm: [52.7, 29.6]", "  size_cm: [52.7, 39.6]", "display.size_cm: pixels are not square"),
    ("  viewing_distance_cm: 57.0", "  viewing_distance_cm: 5.0e-324",
     "display.viewing_distance_cm: viewing distance 4.94066e-324 cm is 1.77864e-322 px at 36.4326 px/cm: the eye must be at least 1 px"),
    ("schema_version: 1", "schema_version: 2", "schema_version: Input should be 1"),
    ("scenes:\n  - id: egg", "scenes: []\nunused:\n  - id: egg", "scenes: List should have at least 1 item"),
    ("  - id: saddle", "  - id: egg", "scenes[1].id: duplicate scene id 'egg'"),
    ("  - {id: upper_left,", "  - {id: centre,", "probes[1].id: duplicate probe id 'centre'"),
    ("        clip: {u: [-260, 260], v: [-260, 260]}", "        clip: {u: [260, -260], v: [-260, 260]}",
     "scenes[1].surfaces[0]: clip u must be [lo, hi] with lo < hi"),
    ("  calibration: {eotf: sRGB}", "  calibration: {eotf: lut, lut_csv: missing.csv}", "calibration table"),
    ("  - {id: B, scene: egg, normal: {slant_deg: 50, tilt_deg: 200}}",
     "  - {id: B, scene: egg, normal: {slant_deg: 50, tilt_deg: 200}}\n  - {id: B2, scene: egg, pixel: [960, 540], pixel: [1, 1]}",
     "duplicate key"),
]  # fmt: skip


@pytest.mark.parametrize(("old", "new", "message"), BROKEN, ids=[m for _, _, m in BROKEN])
def test_broken_experiment_files(tmp_path: Path, old: str, new: str, message: str) -> None:
    path = edited_demo(tmp_path, old, new)
    code, _out, err = run("validate", str(path))
    assert code == 2
    assert message in err, err
    assert "Traceback" not in err
    for line in err.strip().splitlines():
        assert line.startswith(str(path)), line


def test_orientation_probe_that_faces_away_is_named(tmp_path: Path) -> None:
    path = edited_demo(tmp_path, "  - {id: A, scene: egg, normal: {slant_deg: 30, tilt_deg: 90}}",
                 "  - {id: A, scene: saddle, normal: {slant_deg: 85, tilt_deg: 0}}")  # fmt: skip
    code, _, err = run("validate", str(path))
    assert code == 2
    assert "probes[2]: probe 'A'" in err and "facing away from the eye" in err


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("scenes: [unclosed", "not valid YAML"),
        ("- just\n- a list\n", "must be a YAML mapping"),
        ("", "the file is empty (or holds only comments)"),
    ],
)
def test_non_experiment_text(tmp_path: Path, content: str, message: str) -> None:
    p = tmp_path / "x.yaml"
    p.write_text(content)
    code, _, err = run("validate", str(p))
    assert code == 2 and message in err


def test_missing_file_and_bad_arguments(tmp_path: Path) -> None:
    code, _, err = run("validate", str(tmp_path / "nope.yaml"))
    assert code == 2 and "no such file" in err
    code, _, err = run("render", str(DEMO), "--scene", "nope")
    assert code == 2 and "no such scene" in err
    code, _, _ = run("render", str(DEMO), "--scene", "egg", "--precision", "fp16")
    assert code == 2
    code, _, _ = run("frobnicate")
    assert code == 2


def test_render_writes_the_gbuffer_contract(tmp_path: Path) -> None:
    npz, png = tmp_path / "out" / "egg.npz", tmp_path / "out" / "egg.png"
    code, _out, err = run(
        "render", str(DEMO), "--scene", "egg", "--gbuffer", str(npz), "--png", str(png)
    )
    assert code == 0, err
    g = np.load(npz)
    H, W = 1080, 1920
    assert set(g.files) == {"hit", "surface", "t", "point", "normal", "slant_deg", "tilt_deg",
                            "slant_axis_deg", "tilt_axis_deg", "luminance", "render_ms"}  # fmt: skip
    assert g["hit"].shape == (H, W) and g["hit"].dtype == bool
    assert g["point"].shape == (H, W, 3) and g["normal"].shape == (H, W, 3)
    assert g["surface"].dtype.kind == "i" and g["surface"][0, 0] == -1
    hit = g["hit"]
    assert np.all(np.isnan(g["t"][~hit])) and np.all(np.isfinite(g["t"][hit]))
    assert np.all((g["slant_deg"][hit] >= 0) & (g["slant_deg"][hit] <= 90))
    assert np.all((g["luminance"] >= 0) & (g["luminance"] <= 1))
    assert g["luminance"][0, 0] == pytest.approx(0.05)
    # row 0 is the top: the egg is lit from the upper left, so its upper-left half is brighter
    ys, xs = np.nonzero(hit)
    cy, cx = ys.mean(), xs.mean()
    ul = g["luminance"][hit & (np.arange(H)[:, None] < cy) & (np.arange(W)[None, :] < cx)].mean()
    lr = g["luminance"][hit & (np.arange(H)[:, None] > cy) & (np.arange(W)[None, :] > cx)].mean()
    assert ul > lr
    img = np.asarray(Image.open(png))
    assert img.shape == (H, W)
    # sRGB encoding of the background 0.05: 12.92 * ... no, 1.055 * 0.05^(1/2.4) - 0.055 = 0.2474
    assert img[0, 0] == round(255 * (1.055 * 0.05 ** (1 / 2.4) - 0.055))


def test_render_repeat_prints_json() -> None:
    code, out, err = run(
        "render", str(DEMO), "--scene", "egg", "--repeat", "2", "--precision", "fp32"
    )
    assert code == 0, err
    row = json.loads(out.strip().splitlines()[-1])
    assert row["repeat"] == 2 and row["precision"] == "fp32" and row["median_ms"] > 0


def test_probes_csv(tmp_path: Path) -> None:
    path = tmp_path / "probes.csv"
    code, _out, err = run("probes", str(DEMO), "--out", str(path))
    assert code == 0, err
    with path.open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0].keys()) == PROBE_COLUMNS + SHAPE_COLUMNS
    by_id = {r["probe_id"]: r for r in rows}
    assert by_id["centre"]["pixel_x"] == "960.5" and by_id["centre"]["pixel_y"] == "540.5"
    # the orientation probe's row carries the requested axis slant and tilt
    assert float(by_id["A"]["slant_axis_deg"]) == pytest.approx(30.0, abs=1e-9)
    assert float(by_id["A"]["tilt_axis_deg"]) == pytest.approx(90.0, abs=1e-9)
    exp, resolved = build_experiment(DEMO)
    assert len(rows) == len(resolved) == len(exp.probes)


def test_unwritable_output_is_a_clear_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = run("probes", str(DEMO), "--out", str(blocker / "probes.csv"))
    assert code == 2 and "cannot" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("0,0.5\n128,60\n200,55\n255,100\n", "must rise with code value"),
        (
            "0,0.5\n128,30\n255,80\n",
            "reaches 80 cd/m^2 at most, below the display's max_luminance_cd_m2 of 100",
        ),
        # a 10-bit meter's scale: the CPU path wrapped codes modulo 256, the shader clipped
        ("0,0.5\n512,30\n1023,100\n", "code value 512 is not from 0 to 255"),
        ("-1,0.5\n128,30\n255,100\n", "code value -1 is not from 0 to 255"),
        ("0,0.5\n128,30\n128,31\n255,100\n", "code value 128 appears twice"),
        ("0,-0.5\n128,30\n255,100\n", "luminance -0.5 cd/m^2 is negative"),
        ("0,0.5\n128,nan\n255,100\n", "must be a finite number"),
    ],
)
def test_bad_calibration_tables(tmp_path: Path, table: str, message: str) -> None:
    (tmp_path / "display.csv").write_text(table)
    path = edited_demo(
        tmp_path, "  calibration: {eotf: sRGB}", "  calibration: {eotf: lut, lut_csv: display.csv}"
    )
    code, _, err = run("validate", str(path))
    assert code == 2
    assert "display.calibration.lut_csv" in err and message in err


def test_measured_calibration_table_is_used(tmp_path: Path) -> None:
    codes = np.arange(0, 256, 5)
    rows = "\n".join(f"{int(c)},{float(0.3 + 99.7 * (c / 255) ** 2.3)!r}" for c in codes)
    (tmp_path / "display.csv").write_text("# code, cd/m^2\n" + rows + "\n")
    path = edited_demo(
        tmp_path, "  calibration: {eotf: sRGB}", "  calibration: {eotf: lut, lut_csv: display.csv}"
    )
    code, out, err = run("validate", str(path))
    assert code == 0, err
    assert "calibration lut" in out


def test_grid_probes_expand_into_numbered_pixel_probes() -> None:
    grid = ROOT / "experiments" / "grid.yaml"
    exp, resolved = build_experiment(grid)
    by_grid: dict[str, list[str]] = {}
    for spec in exp.probes:
        assert spec.grid is not None and spec.pixel is not None
        by_grid.setdefault(spec.grid, []).append(spec.id)
    assert set(by_grid) == {"egg", "saddle"}
    for name, ids in by_grid.items():
        assert ids == [f"{name}_{k}" for k in range(len(ids))]
        assert len(ids) >= 20
    # every point resolved on its scene's surface
    assert len(resolved) == len(exp.probes)
    code, out, _ = run("validate", str(grid))
    assert code == 0
    assert f"{len(exp.probes)} probe(s) ({len(exp.probes)} from grid(s) egg, saddle)" in out
