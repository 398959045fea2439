"""The kernel in the participant's browser: headless Chromium (Debian's, driven by Playwright,
WebGL2 on SwiftShader) draws every example scene's G-buffer with the WebGL2 dialect of
quadric.frag; at sampled pixels it is within 1e-5 relative depth and 0.05 deg of the engine's
float64 values, hits and misses alike (samples off silhouettes and steeper than 80 deg, where
float32 is not meant to agree: `reference_samples`). A page told its highp has 10 bits refuses.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from quadprobe.config import build_experiment
from quadprobe.examples import example_files
from quadprobe.stimuli.gl.webgl import (
    DEPTH_TOLERANCE,
    NORMAL_TOLERANCE_DEG,
    reference_samples,
    web_drawable,
)
from quadprobe.web.browser import gbuffer_check

ROOT = Path(__file__).resolve().parent.parent
KERNEL_JS = (ROOT / "app" / "web" / "kernel.js").read_text()


@pytest.fixture(scope="module")
def browser():
    from quadprobe.web.browser import chromium

    with chromium() as b:
        yield b


@pytest.fixture(scope="module")
def page(browser):
    from quadprobe.web.browser import kernel_page

    yield kernel_page(browser)


def _scenes(drawable: bool):
    out = []
    for path in example_files():
        if path.suffix != ".yaml":
            continue
        exp, _ = build_experiment(path, resolve=False)
        out += [(f"{path.stem}/{sid}", exp, scene) for sid, scene in exp.scenes.items()
                if (web_drawable(scene, exp.camera) is None) == drawable]  # fmt: skip
    return out


SCENES = _scenes(True)
REFUSED = _scenes(False)


def test_the_scenes_float32_cannot_draw_are_the_stiff_ones_and_say_why() -> None:
    """The browser has float32 alone: the scenes for which the lab's `auto` picks float64 (the
    stiff cases, made to need it) are refused, with their predicted error; every other
    example scene is drawn."""
    assert {label.split("/")[0] for label, *_ in REFUSED} == {"stiff"}
    assert len(REFUSED) == 8 and len(SCENES) >= 60
    for label, exp, scene in REFUSED:
        why = web_drawable(scene, exp.camera)
        assert why is not None and "float32 would draw it" in why and "float64" in why, label


@pytest.mark.parametrize(("label", "exp", "scene"), SCENES, ids=[s[0] for s in SCENES])
def test_every_example_scene_in_the_browser_matches_the_engine(page, label, exp, scene) -> None:
    camera = scene.camera_of(exp.camera)
    samples = reference_samples(scene, camera, count=1500)
    got = gbuffer_check(page, scene, camera, samples)
    assert got["samples"] == len(samples) >= 500, label
    assert got["wrong"] == 0, (label, got)
    assert got["depth"] <= DEPTH_TOLERANCE, (label, got)
    assert got["normal"] <= NORMAL_TOLERANCE_DEG, (label, got)


@pytest.mark.parametrize("scale", [0.8, 1.37])
@pytest.mark.parametrize(
    "label", ["demo/egg", "demo/saddle", "shapes/column", "contours/sheared", "motion/rock8_ortho"]
)
def test_a_scaled_image_shows_the_designs_points(page, label, scale) -> None:
    """Drawn `scale` times its size (a participant's screen and distance), each target pixel
    shows the design's image point p / scale: the engine's float64 values there, within the
    same tolerances (the perspective, and so every angle and truth, is the design's)."""
    found = [(lb, e, sc) for lb, e, sc in SCENES if lb == label]
    if not found:
        pytest.fail(f"{label}: no such example scene (the examples changed?)")
    _, exp, scene = found[0]
    camera = scene.camera_of(exp.camera)
    samples = reference_samples(scene, camera, count=1500, scale=scale)
    got = gbuffer_check(page, scene, camera, samples, scale)
    assert got["samples"] >= 500 and got["wrong"] == 0, (label, got)
    assert got["depth"] <= DEPTH_TOLERANCE and got["normal"] <= NORMAL_TOLERANCE_DEG, got


def test_the_participants_geometry_from_the_card_and_the_blind_spot(page) -> None:
    """Hand-derived: a card drawn 323.5 CSS px wide at devicePixelRatio 2 is 647 device px over
    85.60 mm, 7.5584 px/mm; a dot that vanished 140.0 device px from fixation at that density
    is 18.523 mm off, so the eye is 18.523 / tan(13.5 deg) = 77.16 mm... for 5 such readings
    of 1051, 1049, 1050, 1052, 1048 px the mean distance is 1050 / 7.5584 / tan(13.5 deg);
    the demo's eye (z_p 2076.66 design px) is then drawn at that distance x density / z_p."""
    import math

    got = page.evaluate("""() => {
        const K = window.QuadprobeKernel;
        const ppmm = K.cardPixelsPerMm(323.5, 2);
        const bs = K.blindSpotDistance([1051, 1049, 1050, 1052, 1048], ppmm);
        return [ppmm, bs, K.stimulusScale(2076.66, ppmm, bs.distanceMm), K.CARD_MM];
    }""")
    ppmm = 647 / 85.6
    distance = 1050 / ppmm / math.tan(math.radians(13.5))
    assert abs(got[0] - ppmm) < 1e-12
    assert abs(got[1]["distanceMm"] - distance) < 1e-9 and got[1]["n"] == 5
    sd = math.sqrt(sum((v - 1050) ** 2 for v in (1051, 1049, 1050, 1052, 1048)) / 4)
    assert abs(got[1]["sdMm"] - sd / ppmm / math.tan(math.radians(13.5))) < 1e-9
    assert abs(got[2] - distance * ppmm / 2076.66) < 1e-12
    assert got[3] == [85.6, 53.98]


def test_the_browser_reports_highp_as_float32(page) -> None:
    got = page.evaluate("""() => {
        const gl = document.getElementById('c').getContext('webgl2');
        return [window.QuadprobeKernel.highpPrecision(gl), gl.getParameter(gl.VERSION)];
    }""")
    assert got[0] == {"precision": 23, "rangeMin": 127, "rangeMax": 127}
    assert got[1].startswith("WebGL 2.0")


#: A script run before the page's: the browser answers that highp floats have 10 mantissa bits
#: (as mediump has on many phones), its other answers unchanged.
TEN_BIT_HIGHP = """
const real = WebGL2RenderingContext.prototype.getShaderPrecisionFormat;
WebGL2RenderingContext.prototype.getShaderPrecisionFormat = function (shader, kind) {
    const f = real.call(this, shader, kind);
    return kind === this.HIGH_FLOAT ? {precision: 10, rangeMin: 15, rangeMax: 15} : f;
};"""


def test_a_browser_whose_highp_has_10_bits_is_refused(browser) -> None:
    """A page told (by a stand-in for the browser's answer) that highp has 10 mantissa bits, as
    mediump has on many phones: the kernel's check names the problem; the real answer passes."""
    ask = """() => window.QuadprobeKernel.browserProblems(
        document.getElementById('c').getContext('webgl2'))"""
    honest = browser.new_page()
    honest.set_content("<canvas id=c></canvas>")
    honest.add_script_tag(content=KERNEL_JS)
    assert honest.evaluate(ask) == []
    told = browser.new_page()
    told.set_content("<canvas id=c></canvas>")
    told.evaluate(f"() => {{ {TEN_BIT_HIGHP} }}")
    told.add_script_tag(content=KERNEL_JS)
    problems = told.evaluate(ask)
    assert len(problems) == 1 and "10 mantissa bits" in problems[0] and "float32" in problems[0]
