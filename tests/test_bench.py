"""`quadprobe bench --quick`: its outputs, and what its numbers must show (issue 5).

The quick accuracy run took 61 s on two CPUs with llvmpipe; it runs once per module.
Timings are not asserted (shared machines are noisy); errors are, because they are exact
properties of the methods.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pandas as pd
import pytest

from quadprobe.benchmarks.accuracy import Options, run_bench
from quadprobe.benchmarks.cases import STIFF_CASES
from quadprobe.benchmarks.catalogue import BENCH_COLUMNS, STIFF_COLUMNS
from quadprobe.benchmarks.report import README_BEGIN, README_END, update_readme
from quadprobe.benchmarks.studies import scaling_exponents
from tests.cli_run import run

pytestmark = [pytest.mark.gl, pytest.mark.slow]

#: Float64 methods: every error below this, on every scene and stiff case (issue 5).
FP64_MAX_DEG = 1e-6


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bench")
    readme = out / "README.md"
    readme.write_text(f"# x\n\nbefore\n{README_BEGIN}\nold table\n{README_END}\nafter\n")
    run_bench(Options(out=out, quick=True, update_readme=readme))
    return out


def test_outputs_have_the_documented_files_and_columns(report: Path) -> None:
    for name in ("bench.csv", "stiff.csv", "scaling.csv", "leaveout.csv", "summary.md",
                 "readme.md", "machine.json", "error_vs_time.png", "luminance_vs_time.png",
                 "scaling.png"):  # fmt: skip
        assert (report / name).stat().st_size > 0, name
    bench = pd.read_csv(report / "bench.csv")
    assert list(bench.columns) == BENCH_COLUMNS
    required = ["method", "scene", "width", "height", "ms_median", "normal_err_max_deg",
                "normal_err_p99_deg", "t_rel_err_max", "hit_mismatch"]  # fmt: skip
    assert set(required) <= set(bench.columns)
    stiff = pd.read_csv(report / "stiff.csv")
    assert list(stiff.columns) == STIFF_COLUMNS
    # one row per stiff case and method: nothing left out, failures included
    assert set(stiff["case"]) == {c.name for c in STIFF_CASES}
    assert stiff.groupby("case").size().nunique() == 1
    assert (stiff["status"].str.len() > 0).all()
    assert (bench["ms_median"] > 0).all()
    # every ray method ran on every scene of the error-against-time study
    main = bench[bench["scene"] != "scaling egg"]
    assert main.groupby("scene")["method"].apply(set).map(lambda m: "glsl-fp32-textbook" in m).all()
    # the floor (a constant colour over the same rectangle) on every scene, and every GLSL
    # method's time over it. Not asserted above 1: on a scene of a few pixels (the far sphere)
    # both times are a draw's fixed cost, about 0.12 ms, and the machine's noise orders them
    floors = main[main["method"] == "glsl-floor"].set_index("scene")["ms_median"]
    assert set(floors.index) == set(main["scene"])
    glsl = main[(main["family"] == "glsl") & (main["method"] != "glsl-floor")]
    ratio = glsl["ms_median"] / glsl["scene"].map(floors)
    # bench.csv keeps 6 significant digits of each time and ratio
    assert (abs(glsl["x_floor"] - ratio) <= 2e-5 * ratio).all()
    assert main[main["family"] != "glsl"]["x_floor"].isna().all()
    assert "x floor" in (report / "summary.md").read_text()


def test_machine_facts_are_reported(report: Path) -> None:
    facts = json.loads((report / "machine.json").read_text())
    for key in ("cpu", "cpus", "platform", "python", "gl_renderer", "gl_version", "libraries"):
        assert facts[key], key
    assert facts["libraries"]["numpy"] != "not installed"
    summary = (report / "summary.md").read_text()
    assert facts["gl_renderer"] in summary and facts["cpu"] in summary


def test_robust_float32_beats_textbook_where_textbook_fails(report: Path) -> None:
    stiff = pd.read_csv(report / "stiff.csv").set_index(["case", "method"])
    failed_somewhere = 0
    for robust, textbook in (("numpy-fp32", "numpy-fp32-textbook"),
                             ("glsl-fp32", "glsl-fp32-textbook")):  # fmt: skip
        for case in {c.name for c in STIFF_CASES}:
            tb, rb = stiff.loc[(case, textbook)], stiff.loc[(case, robust)]
            if not tb["status"].startswith("FAIL"):
                continue
            failed_somewhere += 1
            assert rb["status"] == "ok", (case, robust, rb["status"])
            assert rb["wrong_hit_miss"] <= tb["wrong_hit_miss"]
            assert rb["normal_err_max_deg"] < tb["normal_err_max_deg"], case
    # the stiff set exists to break the textbook formula: it must break somewhere
    assert failed_somewhere >= 4


def test_float64_errors_are_below_1e_6_degrees(report: Path) -> None:
    bench = pd.read_csv(report / "bench.csv")
    fp64 = bench[bench["method"].isin(["numpy-fp64", "glsl-fp64"])]
    assert len(fp64) > 0
    for col in ("normal_err_max_deg", "mpmath_normal_err_max_deg"):
        vals = fp64[col].dropna()
        assert (vals < FP64_MAX_DEG).all(), fp64[["method", "scene", col]]
    assert (fp64["mpmath_wrong"].fillna(0) <= 0).all()
    stiff = pd.read_csv(report / "stiff.csv")
    s64 = stiff[stiff["method"].isin(["numpy-fp64", "glsl-fp64"])]
    assert (s64["normal_err_max_deg"] < FP64_MAX_DEG).all()
    assert (s64["status"] == "ok").all()


def test_mesh_normal_error_falls_as_its_resolution_rises(report: Path) -> None:
    bench = pd.read_csv(report / "bench.csv")
    checked = 0
    for scene in ("ellipsoid 200 px", "saddle, shaded"):
        sub = bench[(bench["scene"] == scene) & (bench["family"] == "mesh")]
        for style in ("uv", "ico", "grid"):
            rows = sub[sub["method"].str.startswith(f"mesh-{style}-")].sort_values("triangles")
            if len(rows) < 2:
                continue
            p99 = rows["normal_err_p99_deg"].to_numpy()
            assert (p99[1:] < p99[:-1]).all(), (scene, style, p99)
            # and the silhouette: fewer pixels where the mesh and the surface disagree
            mism = rows["hit_mismatch"].to_numpy()
            assert (mism[1:] < mism[:-1]).all(), (scene, style, mism)
            checked += 1
    assert checked >= 3


def test_supersampling_lowers_the_luminance_error(report: Path) -> None:
    bench = pd.read_csv(report / "bench.csv").set_index(["scene", "method"])
    for scene in ("ellipsoid 200 px", "saddle, checker + highlight"):
        one = bench.loc[(scene, "glsl-fp32"), "lum_err_mean"]
        two = bench.loc[(scene, "glsl-fp32-aa2"), "lum_err_mean"]
        four = bench.loc[(scene, "glsl-fp32-aa4"), "lum_err_mean"]
        assert four < two < one, (scene, one, two, four)


def test_leave_out_draws_the_same_images(report: Path) -> None:
    leave = pd.read_csv(report / "leaveout.csv")
    assert leave["same_image_all_features"].all() and leave["same_image_unculled"].all()
    assert (leave["all_features_ratio"] > 0).all() and (leave["unculled_ratio"] > 0).all()


def test_the_readme_section_is_replaced_between_its_markers(report: Path) -> None:
    text = (report / "README.md").read_text()
    assert "old table" not in text
    assert text.startswith("# x\n\nbefore\n") and text.endswith(f"{README_END}\nafter\n")
    assert (report / "readme.md").read_text().strip() in text


def test_update_readme_without_markers_is_an_error(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("no markers here\n")
    with pytest.raises(ValueError, match="markers"):
        update_readme(readme, "table")
    assert readme.read_text() == "no markers here\n"


def test_scaling_exponent_is_the_log_log_slope() -> None:
    rows = [{"method": "m", "pixels": p, "ms_median": 3.0 * p**0.75} for p in (1e4, 1e5, 1e6)]
    assert math.isclose(scaling_exponents(rows)["m"], 0.75, rel_tol=1e-12)


def test_bench_cli_rejects_bad_arguments(tmp_path: Path) -> None:
    code, _, err = run("bench", "--repeat", "0", "--out", str(tmp_path))
    assert code == 2 and "--repeat" in err
    code, _, err = run("bench", "--update-readme", str(tmp_path / "missing.md"))
    assert code == 2 and "no such file" in err


@pytest.mark.gl
def test_the_other_studies_write_their_reports(tmp_path: Path) -> None:
    """reference, session and validation (quick variants) as `quadprobe bench --study`."""
    for study in ("reference", "session", "validation", "startup", "stereo", "motion", "kernel",
                  "shadows", "slant", "output", "web"):  # fmt: skip
        code, out, err = run("bench", "--study", study, "--quick", "--out", str(tmp_path))
        assert code == 0, err
        assert (tmp_path / f"{study}.md").read_text() == out.rstrip("\n") + "\n"
    reference = (tmp_path / "reference.md").read_text()
    assert "| full-screen sphere |" in reference and "| 200 px ellipsoid |" in reference
    session = (tmp_path / "session.md").read_text()
    assert "-trial simulated session:" in session and "growth" in session
    validation = (tmp_path / "validation.md").read_text().splitlines()
    hostile = [ln for ln in validation if ln.startswith("| 1 MB hostile")]
    assert len(hostile) == 4 and all("| exit 2 |" in ln for ln in hostile)
    readme = Path(__file__).resolve().parent.parent / "README.md"
    startup = (tmp_path / "startup.md").read_text()
    assert "| quadprobe --help |" in startup and "| quadprobe validate demo.yaml |" in startup
    assert "| quadprobe render demo.yaml --scene egg --backend glsl --png |" in startup
    assert "Time to the first trial" in startup and "| egg |" in startup and "| saddle |" in startup
    stereo = (tmp_path / "stereo.md").read_text()
    assert "| monocular |" in stereo and "| interleaved_columns |" in stereo
    assert "| frame_sequential |" in stereo and "| two_windows |" in stereo
    assert "| monocular, moving |" in stereo and "| anaglyph, moving |" in stereo
    web = (tmp_path / "web.md").read_text()
    assert "| demo/egg |" in web and "0 lost, 0 stored twice" in web
    assert "each tab closed at a random trial and reopened: 0 trials lost, 0 stored twice" in web
    output = (tmp_path / "output.md").read_text()
    assert "| mono++ | 264,240 | 0 | 0 | 16,384 | 14 |" in output  # every level, both backends
    assert "| pseudo_gray | 264,240 | 0 | 0 | 1,786 | 8 |" in output
    assert (tmp_path / "output_steps.png").stat().st_size > 10_000
    motion = (tmp_path / "motion.md").read_text()
    for row in ("| egg | 1280 x 720 |", "| screen-filling | 1920 x 1080 |"):
        assert row in motion
    assert "The egg at 1920 x 1080:" in motion and "of 100 frames over the 60 Hz budget" in motion
    assert (
        "| kernel x floor | lean textbook ms | kernel x lean textbook | fragment-shader "
        "kernel ms | its x floor |"
    ) in motion
    from quadprobe.benchmarks.kernel import (
        FLOOR,
        KERNEL,
        KERNEL_FRAGMENT,
        LEAN,
        LEAN_FRAGMENT,
        TEXTBOOK,
        VARIANTS,
        YARDSTICKS,
    )

    kernel = (tmp_path / "kernel.md").read_text()
    for row in (f"| {KERNEL} |", f"| {TEXTBOOK} |", f"| {FLOOR} | ", "| without the LUT encode",
                f"| {KERNEL_FRAGMENT} |", f"| {LEAN_FRAGMENT} |",
                *(f"| {name} |" for name in YARDSTICKS)):  # fmt: skip
        assert row in kernel
    assert sum(ln.startswith("| without ") for ln in kernel.splitlines()) == len(VARIANTS)
    threaded = kernel.split("llvmpipe's own threads")[1].splitlines()
    for lean in (LEAN, LEAN_FRAGMENT):  # each its own yardstick, for its own path
        assert next(ln for ln in threaded if ln.startswith(f"| {lean} |")).endswith("| 1.00 |")
    assert sum(ln.startswith(f"| {KERNEL} |") for ln in threaded) == 1
    assert sum(ln.startswith(f"| {KERNEL_FRAGMENT} |") for ln in threaded) == 1
    slant = (tmp_path / "slant.md").read_text()
    assert "| 2.5 | 6 | 150 |" in slant and (tmp_path / "slant_jnd.png").is_file()
    shadows = (tmp_path / "shadows.md").read_text()
    for row in (
        "| egg | point light |",
        "| flatter | distant light |",
        "| sheared | point light |",
    ):
        assert row in shadows
    assert "Shadows multiply a frame's draw by" in shadows
    if shutil.which("povray"):  # the comparison with POV-Ray, and its outline check
        assert "One-image render against POV-Ray:" in startup
        assert "differs from quadprobe's hit mask at 0 of" in startup
    code, _, err = run("bench", "--study", "session", "--update-readme", str(readme))
    assert code == 2 and "--update-readme applies to --study accuracy" in err


def test_the_lean_textbook_yardstick_draws_the_textbook_image() -> None:
    """The kernel study's lean textbook shader is a renderer of the same image as the textbook
    solve, not a cheaper stand-in: on the study's screen-filling ellipsoid and on the egg (a
    third of 1920 x 1080), the same pixels show the background, and the codes differ by at most
    1 at no more than 0.01% of the pixels. Its near root comes from the stable c / q where the
    textbook takes (-b - root) / a, so float32 rounding can carry a luminance across a code
    boundary, never further; the study's own 1920 x 1080 images measured 9 and 4 such pixels."""
    import numpy as np

    from quadprobe.benchmarks.kernel import LEAN, yardstick_source
    from quadprobe.benchmarks.moving_scenes import moving_scenes
    from quadprobe.config import build_experiment
    from quadprobe.examples import example_path
    from quadprobe.stimuli.camera import Camera
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.program import shader_source
    from quadprobe.stimuli.gl.renderer import GLRenderer

    exp, _ = build_experiment(example_path("demo.yaml"), resolve=False)
    scale = 1.0 / 3.0
    camera = Camera(640, 360, exp.camera.z_p * scale)
    context = headless_context()
    try:
        textbook = GLRenderer(context.ctx)
        lean = GLRenderer(context.ctx, yardstick_source(shader_source("quadric.frag"), LEAN))
        for name, scene in moving_scenes(scale, exp.scenes["egg"]).items():
            pose = scene.at(0.25)
            a, b = (r.image(pose, camera, exp.encoding, method="textbook").codes.astype(int)
                    for r in (textbook, lean))  # fmt: skip
            bg = int(exp.encoding.shader_code(np.array([pose.background_luminance]))[0])
            assert np.array_equal(a == bg, b == bg), name
            assert 0 < int(np.sum(a != bg)) < a.size, name  # both hit and background shown
            assert int(np.abs(a - b).max()) <= 1, name
            assert int(np.sum(a != b)) <= a.size // 10_000, name
    finally:
        context.release()


def test_each_kernel_variant_leaves_out_one_step_of_todays_kernel() -> None:
    """The kernel study's edits each find their line in quadric.frag once and change it: a
    kernel whose text moved on makes the study fail, not measure the kernel twice."""
    from quadprobe.benchmarks.kernel import VARIANTS, _without
    from quadprobe.stimuli.gl.program import shader_source

    base = shader_source("quadric.frag")
    edited = {name: edit(base) for name, edit in VARIANTS.items()}
    assert all(text != base for text in edited.values())
    assert len(set(edited.values())) == len(VARIANTS)
    with pytest.raises(ValueError, match="the kernel's text has changed"):
        _without("no such line", "")(base)
    from quadprobe.benchmarks.kernel import YARDSTICKS, yardstick_source

    sticks = {yardstick_source(base, name) for name in YARDSTICKS}
    assert len(sticks) == len(YARDSTICKS) and base not in sticks
